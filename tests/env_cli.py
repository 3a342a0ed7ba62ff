"""What the tests of ``tlkit verify --env`` share: user modules written on the fly, and the check of a refusal."""

import textwrap
from itertools import count

from tlkit.cli import main

_names = count()


def user_module(folder, source: str) -> str:
    """A uniquely named module in ``folder`` (imports are cached by name); its name."""
    name = f"user_mod_{next(_names)}"
    (folder / f"{name}.py").write_text(textwrap.dedent(source))
    return name


def refused(capsys, argv, *needles) -> str:
    """Run ``tlkit ARGV``: exit 2, one ``tlkit verify: error:`` line holding every needle, no traceback, no output."""
    code = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("tlkit verify: error: "), captured.err
    assert "Traceback" not in captured.err and captured.out == ""
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]

