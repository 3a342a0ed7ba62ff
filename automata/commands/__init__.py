"""The automata package's subcommands: ``tlkit compile`` and ``tlkit render``."""

from __future__ import annotations

from tlkit.errors import CommandError  # defined with every other tlkit error; importable from here too

__all__ = ["CommandError"]
