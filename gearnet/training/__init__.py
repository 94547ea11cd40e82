"""One experiment end to end (``train.py``), and the reports of a sweep.

Start at :mod:`.experiment` (``run``: the config turned into settings objects once, then
``run_experiment``).  :mod:`.model_settings` and :mod:`.prepare` hold the settings objects,
:mod:`.runners` the model kinds, :mod:`.deep` the signal models' runner, :mod:`.reports` the
sweep reports and their confidence intervals.
"""

__all__: list[str] = []
