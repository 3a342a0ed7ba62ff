"""Charts written as SVG text: two axes in data coordinates, and lines, bands, boxes and labels on them.

A run's figures (learning curves, a trajectory on the grid, an agent's states by step) are drawn
with this module rather than matplotlib, whose import alone takes longer than ``tlkit train paper``
takes to train. Nothing here imports more than numpy: a chart is a set of immutable layers handed
to :func:`render`, which returns the document as a string, the same bytes for the same data.

Geometry: the plot area is ``width x height`` pixels; :class:`Axis` maps data to it (``down``:
values grow downwards, as a grid's rows). Text widths are estimated (:data:`CHAR`: a share of the
font size per character), enough to place the margins, the title and an outside legend.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import floor, log10

import numpy as np

__all__ = ["Axis", "Line", "Band", "Box", "Label", "nice_ticks", "render", "FONT", "CHAR"]

#: The font of every text; viewers without the first use the next.
FONT = "DejaVu Sans, Verdana, Arial, sans-serif"

#: Estimated width of one character, as a share of the font size (DejaVu Sans' average is about 0.6).
CHAR = 0.6

_TICK, _LABEL, _TITLE, _LEGEND = 11, 12, 13, 11  # font sizes in pixels


def escape(text: str) -> str:
    """``text`` as XML character data (``xml.sax.saxutils.escape``, whose import costs 30 ms: it loads urllib)."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def quoteattr(text: str) -> str:
    """``text`` as a double-quoted XML attribute value."""
    return '"' + escape(text).replace('"', "&quot;") + '"'


def nice_ticks(low: float, high: float, count: int = 6) -> tuple[float, ...]:
    """Round values from ``low`` to ``high``, at most ``count``: the step is the least of 1, 2, 5 or 10 times a
    power of ten not below ``(high - low) / (count - 1)``."""
    if not np.isfinite(low) or not np.isfinite(high) or high <= low:
        return (float(low),) if np.isfinite(low) else ()
    raw = (high - low) / max(count - 1, 1)
    power = 10.0 ** floor(log10(raw))
    step = next(power * m for m in (1.0, 2.0, 5.0, 10.0) if power * m >= raw)
    decimals = max(0, -floor(log10(step))) + 1  # written back to the step's digits: 3 x 0.2 is 0.6, not 0.6000000000000001
    first, last = int(np.ceil(low / step - 1e-9)), int(np.floor(high / step + 1e-9))
    return tuple(round(k * step, decimals) for k in range(first, last + 1))


def _tick_text(value: float) -> str:
    return f"{value:g}" if value != 0 else "0"


@dataclass(frozen=True)
class Axis:
    """One axis: the data range shown, its ticks (value and text) and its label.

    ``ticks`` None: :func:`nice_ticks` of the range, written with ``%g``; ``down`` (a y axis only): values
    grow downwards.
    """

    low: float
    high: float
    label: str = ""
    ticks: Sequence[float] | None = None
    tick_labels: Sequence[str] | None = None
    down: bool = False

    def positions(self) -> tuple[tuple[float, ...], tuple[str, ...]]:
        """The ticks inside the range and their texts."""
        values = tuple(float(v) for v in (self.ticks if self.ticks is not None else nice_ticks(self.low, self.high)))
        texts = tuple(self.tick_labels) if self.tick_labels is not None else tuple(_tick_text(v) for v in values)
        kept = [(v, t) for v, t in zip(values, texts, strict=True) if self.low - 1e-9 <= v <= self.high + 1e-9]
        return tuple(v for v, _ in kept), tuple(t for _, t in kept)

    def share(self, values: np.ndarray) -> np.ndarray:
        """Where ``values`` fall between ``low`` (0) and ``high`` (1)."""
        span = self.high - self.low if self.high > self.low else 1.0
        return (np.asarray(values, dtype=np.float64) - self.low) / span


@dataclass(frozen=True)
class Line:
    """A polyline through ``(xs, ys)``, broken where a value is not finite; ``step``: horizontal then vertical
    (each value held until the next x); ``marker``: ``circle`` or ``square`` at each point, of ``marker_size``
    pixels radius; ``label``: its legend entry."""

    xs: np.ndarray
    ys: np.ndarray
    color: str
    width: float = 1.5
    marker: str | None = None
    marker_size: float = 2.5
    label: str | None = None
    step: bool = False


@dataclass(frozen=True)
class Band:
    """The area between ``low`` and ``high`` along ``xs``, filled with ``color`` at ``opacity``."""

    xs: np.ndarray
    low: np.ndarray
    high: np.ndarray
    color: str
    opacity: float = 0.25


@dataclass(frozen=True)
class Box:
    """A rectangle from ``(x0, y0)`` to ``(x1, y1)`` in data coordinates, with an optional centred ``text``."""

    x0: float
    y0: float
    x1: float
    y1: float
    fill: str
    stroke: str = "#808080"
    text: str = ""
    text_color: str = "black"


@dataclass(frozen=True)
class Label:
    """``text`` at ``(x, y)`` in data coordinates, moved by ``(dx, dy)`` pixels (``dy`` down)."""

    x: float
    y: float
    text: str
    color: str = "black"
    dx: float = 0.0
    dy: float = 0.0
    bold: bool = False
    size: float = _TICK


Layer = Line | Band | Box | Label


@dataclass(frozen=True)
class _Frame:
    """Where the plot area sits in the document, and the two axes' mappings into it."""

    left: float
    top: float
    width: float
    height: float
    x: Axis
    y: Axis

    def px(self, xs: np.ndarray) -> np.ndarray:
        return self.left + self.x.share(xs) * self.width

    def py(self, ys: np.ndarray) -> np.ndarray:
        share = self.y.share(ys)
        return self.top + (share if self.y.down else 1.0 - share) * self.height


def _points(xs: np.ndarray, ys: np.ndarray) -> str:
    return " ".join(f"{x:.1f},{y:.1f}" for x, y in zip(xs.tolist(), ys.tolist(), strict=True))


def _runs(mask: np.ndarray) -> list[slice]:
    """The maximal runs of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return [slice(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _text(x: float, y: float, text: str, size: float, *, anchor: str = "start", color: str = "black",
          bold: bool = False, rotate: bool = False) -> str:
    extra = ' font-weight="bold"' if bold else ""
    turn = f' transform="rotate(-90 {x:.1f} {y:.1f})"' if rotate else ""
    return (f'<text x="{x:.1f}" y="{y:.1f}" font-size="{size:g}" text-anchor="{anchor}" '
            f'dominant-baseline="central" fill={quoteattr(color)}{extra}{turn}>{escape(text)}</text>')


def _width(text: str, size: float) -> float:
    return len(text) * size * CHAR


def _line(frame: _Frame, line: Line) -> list[str]:
    xs, ys = np.asarray(line.xs, dtype=np.float64), np.asarray(line.ys, dtype=np.float64)
    out = []
    for run in _runs(np.isfinite(xs) & np.isfinite(ys)):
        px, py = frame.px(xs[run]), frame.py(ys[run])
        if line.step and len(px) > 1:
            px, py = np.repeat(px, 2)[1:], np.repeat(py, 2)[:-1]
        if line.width > 0 and len(px) > 1:
            out.append(f'<polyline points="{_points(px, py)}" fill="none" stroke="{line.color}" '
                       f'stroke-width="{line.width:g}" stroke-linejoin="round"/>')
        if line.marker:
            out.extend(_marker(line.marker, x, y, line.marker_size, line.color)
                       for x, y in zip(frame.px(xs[run]).tolist(), frame.py(ys[run]).tolist(), strict=True))
    return out


def _marker(kind: str, x: float, y: float, size: float, color: str) -> str:
    if kind == "square":
        return f'<rect x="{x - size:.1f}" y="{y - size:.1f}" width="{2 * size:.1f}" height="{2 * size:.1f}" fill="{color}"/>'
    return f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{size:g}" fill="{color}"/>'


def _band(frame: _Frame, band: Band) -> list[str]:
    xs = np.asarray(band.xs, dtype=np.float64)
    low, high = np.asarray(band.low, dtype=np.float64), np.asarray(band.high, dtype=np.float64)
    out = []
    for run in _runs(np.isfinite(xs) & np.isfinite(low) & np.isfinite(high)):
        px = frame.px(np.concatenate((xs[run], xs[run][::-1])))
        py = frame.py(np.concatenate((high[run], low[run][::-1])))
        out.append(f'<polygon points="{_points(px, py)}" fill="{band.color}" fill-opacity="{band.opacity:g}" '
                   f'stroke="none"/>')
    return out


def _box(frame: _Frame, box: Box) -> list[str]:
    xs, ys = frame.px(np.array([box.x0, box.x1])), frame.py(np.array([box.y0, box.y1]))
    x, y, w, h = xs.min(), ys.min(), abs(xs[1] - xs[0]), abs(ys[1] - ys[0])
    out = [f'<rect x="{x:.1f}" y="{y:.1f}" width="{w:.1f}" height="{h:.1f}" fill="{box.fill}" stroke="{box.stroke}"/>']
    if box.text:
        out.append(_text(x + w / 2, y + h / 2, box.text, _LABEL, anchor="middle", color=box.text_color))
    return out


def _label(frame: _Frame, label: Label) -> list[str]:
    x, y = float(frame.px(np.array([label.x]))[0]), float(frame.py(np.array([label.y]))[0])
    return [_text(x + label.dx, y + label.dy, label.text, label.size, color=label.color, bold=label.bold)]


def _legend(entries: Sequence[Line], x: float, y: float) -> list[str]:
    out = []
    for k, entry in enumerate(entries):
        row = y + 8 + 16 * k
        out.append(f'<line x1="{x:.1f}" y1="{row:.1f}" x2="{x + 22:.1f}" y2="{row:.1f}" stroke="{entry.color}" '
                   f'stroke-width="{max(entry.width, 1):g}"/>')
        if entry.marker:
            out.append(_marker(entry.marker, x + 11, row, entry.marker_size, entry.color))
        out.append(_text(x + 28, row, entry.label or "", _LEGEND))
    return out


def render(x: Axis, y: Axis, layers: Sequence[Layer], *, width: float = 560.0, height: float = 340.0,
           title: str = "", legend: str | None = "outside") -> str:
    """The SVG document of a chart whose plot area is ``width x height`` pixels.

    Args:
        x, y: the axes.
        layers: drawn in order (later ones on top), clipped to the plot area except labels.
        title: written above the plot area.
        legend: ``outside`` (right of the plot area), ``inside`` (its lower right corner) or None; its
            entries are the lines with a label, in order.

    Returns:
        The document, a UTF-8 string.
    """
    xticks, xtexts = x.positions()
    yticks, ytexts = y.positions()
    entries = [layer for layer in layers if isinstance(layer, Line) and layer.label]
    legend_width = 36 + max((_width(e.label or "", _LEGEND) for e in entries), default=0.0)
    left = 14 + (_LABEL + 6 if y.label else 0) + max((_width(t, _TICK) for t in ytexts), default=0.0) + 6
    top = 12 + (_TITLE + 10 if title else 0)
    bottom = 8 + _TICK + 6 + (_LABEL + 8 if x.label else 0)
    right = max(12.0, _width(xtexts[-1], _TICK) / 2 + 4 if xtexts else 0.0) \
        + (legend_width + 12 if entries and legend == "outside" else 0)
    total_width = max(left + width + right, _width(title, _TITLE) + 24)
    total_height = top + max(height, 16 * len(entries) + 8 if legend == "outside" else 0) + bottom
    frame = _Frame(left, top, width, height, x, y)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{total_width:.0f}" height="{total_height:.0f}" '
           f'viewBox="0 0 {total_width:.0f} {total_height:.0f}" font-family={quoteattr(FONT)}>',
           '<rect width="100%" height="100%" fill="white"/>',
           f'<defs><clipPath id="plot"><rect x="{left:.1f}" y="{top:.1f}" width="{width:.1f}" '
           f'height="{height:.1f}"/></clipPath></defs>']
    if title:
        centre = total_width / 2 if _width(title, _TITLE) > width else left + width / 2
        out.append(_text(centre, 12 + _TITLE / 2, title, _TITLE, anchor="middle"))
    # light grid lines at the ticks
    out.extend(f'<line x1="{px:.1f}" y1="{top:.1f}" x2="{px:.1f}" y2="{top + height:.1f}" stroke="black" '
               f'stroke-opacity="0.12"/>' for px in frame.px(np.array(xticks)).tolist())
    out.extend(f'<line x1="{left:.1f}" y1="{py:.1f}" x2="{left + width:.1f}" y2="{py:.1f}" stroke="black" '
               f'stroke-opacity="0.12"/>' for py in frame.py(np.array(yticks)).tolist())
    out.append('<g clip-path="url(#plot)">')
    labels = []
    for layer in layers:
        if isinstance(layer, Line):
            out.extend(_line(frame, layer))
        elif isinstance(layer, Band):
            out.extend(_band(frame, layer))
        elif isinstance(layer, Box):
            out.extend(_box(frame, layer))
        else:
            labels.extend(_label(frame, layer))
    out.append("</g>")
    out.extend(labels)
    out.append(f'<rect x="{left:.1f}" y="{top:.1f}" width="{width:.1f}" height="{height:.1f}" fill="none" '
               f'stroke="black" stroke-width="0.8"/>')
    for px, text in zip(frame.px(np.array(xticks)).tolist(), xtexts, strict=True):
        out.append(f'<line x1="{px:.1f}" y1="{top + height:.1f}" x2="{px:.1f}" y2="{top + height + 4:.1f}" '
                   f'stroke="black" stroke-width="0.8"/>')
        out.append(_text(px, top + height + 6 + _TICK / 2, text, _TICK, anchor="middle"))
    for py, text in zip(frame.py(np.array(yticks)).tolist(), ytexts, strict=True):
        out.append(f'<line x1="{left - 4:.1f}" y1="{py:.1f}" x2="{left:.1f}" y2="{py:.1f}" stroke="black" '
                   f'stroke-width="0.8"/>')
        out.append(_text(left - 6, py, text, _TICK, anchor="end"))
    if x.label:
        out.append(_text(left + width / 2, top + height + 10 + _TICK + _LABEL / 2, x.label, _LABEL, anchor="middle"))
    if y.label:
        out.append(_text(12 + _LABEL / 2, top + height / 2, y.label, _LABEL, anchor="middle", rotate=True))
    if entries and legend == "outside":
        out.extend(_legend(entries, left + width + 12, top))
    elif entries and legend == "inside":
        lx = left + width - legend_width - 4
        ly = top + height - 16 * len(entries) - 8
        out.append(f'<rect x="{lx - 4:.1f}" y="{ly - 2:.1f}" width="{legend_width + 4:.1f}" '
                   f'height="{16 * len(entries) + 4:.1f}" fill="white" fill-opacity="0.8" stroke="#cccccc"/>')
        out.extend(_legend(entries, lx, ly))
    out.append("</svg>")
    return "\n".join(out) + "\n"
