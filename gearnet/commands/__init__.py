"""Subcommands of the ``gearnet`` CLI, one module each (see :mod:`gearnet.cli`).

The package exports nothing: :mod:`gearnet.cli` imports a subcommand's module by name when that
subcommand runs, and each module offers ``add_parser`` and ``run``.
"""

__all__: list[str] = []
