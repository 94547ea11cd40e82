"""Studies built on the library: the detectability study (:mod:`.detectability`, with the learned
set in :mod:`.learned` and its outputs in :mod:`.detectability_outputs`) and the sim-to-real
evaluation (:mod:`.transfer`); their classifiers come from ``_target_`` mappings
(:func:`gearnet.utils.targets.build_from_target`).  Each study's entry function takes settings
objects or plain values: the commands compose the config and convert it.
"""

__all__: list[str] = []
