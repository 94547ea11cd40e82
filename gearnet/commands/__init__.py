"""Subcommands of the ``gearnet`` CLI, one module each (see :mod:`gearnet.cli`)."""
