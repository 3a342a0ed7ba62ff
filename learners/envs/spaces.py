"""Finite Gymnasium spaces numbered ``0 .. n - 1``, so that a Q-table can be indexed by their elements.

``Discrete(n, start)`` numbers ``start + k`` as ``k``; ``MultiDiscrete``, ``Tuple`` and ``Dict`` of
such spaces number their components in mixed radix, the first component (a ``Dict``'s first key
in its order) most significant, as :func:`numpy.ravel_multi_index`. Anything else (``Box``,
``Text``, ``Sequence``, ...) has no finite numbering and is refused by name.

Example:
    >>> from gymnasium import spaces
    >>> index = space_index(spaces.Tuple((spaces.Discrete(3), spaces.MultiDiscrete([2, 4]))))
    >>> index.n, index.index((2, np.array([1, 3]))), index.value(7)
    (24, 23, (np.int64(0), array([1, 3])))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from tlkit.errors import SpaceError

__all__ = ["SpaceIndex", "space_index"]


@dataclass(frozen=True, slots=True)
class SpaceIndex:
    """A numbering of a finite space.

    Attributes:
        space: the space.
        sizes: the radix of each scalar component, most significant first.
        n: the number of elements, ``prod(sizes)``.
    """

    space: spaces.Space
    sizes: tuple[int, ...]
    n: int

    def index(self, value: Any) -> int:
        """The number of an element of the space."""
        if isinstance(self.space, spaces.Discrete):  # the common case, kept cheap
            return int(value) - int(self.space.start)
        out = 0
        for digit, size in zip(_digits(self.space, value), self.sizes, strict=True):
            out = out * size + digit
        return out

    def value(self, number: int) -> Any:
        """The element numbered ``number`` (inverse of :meth:`index`)."""
        if isinstance(self.space, spaces.Discrete) and 0 <= number < self.n:
            return np.int64(number + int(self.space.start))
        if not 0 <= number < self.n:
            raise IndexError(f"{number} is not in 0..{self.n - 1}")
        digits = []
        for size in reversed(self.sizes):
            number, digit = divmod(number, size)
            digits.append(digit)
        return _build(self.space, iter(reversed(digits)))


def space_index(space: spaces.Space, what: str = "observation") -> SpaceIndex:
    """Number ``space``.

    Raises:
        SpaceError: the space (or a part of it) is not Discrete, MultiDiscrete, or a Tuple/Dict of them.
    """
    sizes = _sizes(space, space, what)
    n = 1
    for size in sizes:
        n *= size
    return SpaceIndex(space, tuple(sizes), n)


def _sizes(space: spaces.Space, whole: spaces.Space, what: str) -> list[int]:
    if isinstance(space, spaces.Discrete):
        return [int(space.n)]
    if isinstance(space, spaces.MultiDiscrete):
        return [int(n) for n in np.asarray(space.nvec).reshape(-1)]
    if isinstance(space, spaces.Tuple):
        return [size for part in space.spaces for size in _sizes(part, whole, what)]
    if isinstance(space, spaces.Dict):
        return [size for part in space.spaces.values() for size in _sizes(part, whole, what)]
    found = f"{space}" if space is whole else f"{space} inside {whole}"
    raise SpaceError(f"a Q-table needs a finite {what} space to index (Discrete, MultiDiscrete, or a Tuple/Dict "
                     f"of them), found {found}")


def _digits(space: spaces.Space, value: Any) -> list[int]:
    if isinstance(space, spaces.Discrete):
        return [int(value) - int(space.start)]
    if isinstance(space, spaces.MultiDiscrete):
        return (np.asarray(value).reshape(-1) - np.asarray(space.start).reshape(-1)).tolist()
    if isinstance(space, spaces.Tuple):
        return [d for part, v in zip(space.spaces, value, strict=True) for d in _digits(part, v)]
    assert isinstance(space, spaces.Dict)  # _sizes accepts these four kinds only
    return [d for key, part in space.spaces.items() for d in _digits(part, value[key])]


def _build(space: spaces.Space, digits) -> Any:
    if isinstance(space, spaces.Discrete):
        return np.int64(next(digits) + int(space.start))
    if isinstance(space, spaces.MultiDiscrete):
        count = int(np.prod(space.nvec.shape))
        flat = np.array([next(digits) for _ in range(count)], dtype=space.dtype)
        return (flat + np.asarray(space.start, dtype=space.dtype).reshape(-1)).reshape(space.nvec.shape)
    if isinstance(space, spaces.Tuple):
        return tuple(_build(part, digits) for part in space.spaces)
    assert isinstance(space, spaces.Dict)  # _sizes accepts these four kinds only
    return {key: _build(part, digits) for key, part in space.spaces.items()}
