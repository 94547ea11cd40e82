"""What a sweep or a repeated evaluation reports.

* :mod:`.intervals` - mean, sample standard deviation and Student-t intervals over repeats;
* :mod:`.sweep` - ``gearnet report``: a Hydra multirun folder into tables (markdown, CSV) and a plot.
"""

__all__: list[str] = []
