"""A simulated dataset: its settings, its plan of runs and the generator that writes the store.

* :mod:`.settings` - :class:`~.settings.GeneratorConfig`, the typed, validated settings of a
  dataset (built once from the configuration);
* :mod:`.plan` - which gear set, fault, speed, load and start angle each run gets;
* :mod:`.generator` - simulation of the planned runs (in worker processes) and streaming of the
  segments into an HDF5 signal store.

Floor 4 of :mod:`gearnet.physics`: imports every sub-package below it, never :mod:`..twin`.
"""
