"""Subcommands of the ``jointgym`` command, one module each."""
