from tlkit.cli import entry

entry()
