"""One experiment end to end (``train.py``), and the reports of a sweep.

Start at :mod:`.experiment` (``run``).  :mod:`.deep` holds the signal models' runner,
:mod:`.reports` the sweep reports and their confidence intervals.
"""
