"""Imported first by ``tlkit/__init__.py``: when the process is the ``tlkit`` program, Ctrl-C or SIGTERM while
it starts (its imports take a fraction of a second, numpy's among them) is one line and exit 130 (143), not a
traceback (:func:`tlkit.interrupts.quiet_start`). Any other program importing tlkit is left as it is."""

from tlkit.interrupts import quiet_start

quiet_start()
