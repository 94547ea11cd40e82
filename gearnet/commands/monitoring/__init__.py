"""Subcommands of condition monitoring over a gear's life: ``gearnet monitor``
(:mod:`.monitor`)."""

__all__: list[str] = []
