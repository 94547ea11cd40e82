"""A simulated dataset: its settings, its plan of runs and the generator that writes the store.

* :mod:`.settings` - :class:`~.settings.GeneratorConfig`, the typed, validated settings of a
  dataset (built once from the configuration);
* :mod:`.plan` - which gear set, fault, speed, load and start angle each run gets;
* :mod:`.context` - what the runs share (tables, solver, settling time, anti-alias filter) and
  where a run's segments start;
* :mod:`.generator` - simulation of the planned runs (in worker processes) and streaming of the
  segments into an HDF5 signal store.

Floor 4 of :mod:`gearnet.physics`: imports every sub-package below it, never :mod:`..twin`.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "GeneratorConfig": "gearnet.physics.dataset.settings",
    "CHANNEL_NAMES": "gearnet.physics.dataset.settings",
    "RunSpec": "gearnet.physics.dataset.plan",
    "UnitModels": "gearnet.physics.dataset.plan",
    "build_plan": "gearnet.physics.dataset.plan",
    "generate": "gearnet.physics.dataset.generator",
    "simulate_runs": "gearnet.physics.dataset.generator",
}

__all__ = [
    "GeneratorConfig", "CHANNEL_NAMES", "RunSpec", "UnitModels", "build_plan", "generate", "simulate_runs",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
