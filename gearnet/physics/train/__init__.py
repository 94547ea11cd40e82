"""Gear trains: any number of spur stages on shafts in series in the 6-DOF pair's place.

* :mod:`.settings` - the stages, shafts and train settings (``physics.train``), validated once;
* :mod:`.model` - the train's equations of motion: the Python right-hand side (the reference; each
  mesh the single pair's one-way contact model), statics, the ``solve_ivp`` run;
* :mod:`.fast` - the fast path's entry point (numba, Dormand-Prince 5, up to 8 runs side by side);
* :mod:`.kernel` - the compiled kernel of the fast path;
* :mod:`.record` - sensors on a train: the transmission path from every bearing's force, a
  tachometer on any shaft at any pulses per revolution.

Floor 4 of :mod:`gearnet.physics`: imports :mod:`..mesh`, :mod:`..sensing`, :mod:`..dynamics` and
:mod:`..contact`.
See docs/physics.md, "Gear trains".
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "StageSpec": "gearnet.physics.train.settings",
    "TrainShaft": "gearnet.physics.train.settings",
    "TrainSettings": "gearnet.physics.train.settings",
    "TrainModel": "gearnet.physics.train.model",
    "simulate_train_reference": "gearnet.physics.train.model",
    "simulate_train_batch": "gearnet.physics.train.fast",
    "TrainRun": "gearnet.physics.train.fast",
    "TrainRecording": "gearnet.physics.train.record",
    "record_train": "gearnet.physics.train.record",
    "bearing_inputs": "gearnet.physics.train.record",
}

__all__ = ["StageSpec", "TrainShaft", "TrainSettings", "TrainModel", "simulate_train_reference",
           "simulate_train_batch", "TrainRun", "TrainRecording", "record_train", "bearing_inputs"]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
