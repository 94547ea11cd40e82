"""From the motion of the gear bodies to the signal an analyser records.

* :mod:`.acquisition` - the acquisition chain (triangle average, anti-alias FIR and decimation,
  measurement noise), the tachometer, the transmission path through the housing (modal model);
* :mod:`.background` - background vibration of an installation (shaft-order lines, broadband
  structure-borne vibration);
* :mod:`.sensors` - the sensors of an installation: which channels a store holds (the pinion, housing
  accelerometers through the path) and how each is read.

Floor 1 of :mod:`gearnet.physics` (docs/architecture.md): imports nothing of the other physics
sub-packages.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "record_acceleration": "gearnet.physics.sensing.acquisition",
    "antialias_decimate": "gearnet.physics.sensing.acquisition",
    "add_measurement_noise": "gearnet.physics.sensing.acquisition",
    "tachometer_pulses": "gearnet.physics.sensing.acquisition",
    "StructuralPath": "gearnet.physics.sensing.acquisition",
    "draw_path": "gearnet.physics.sensing.acquisition",
    "path_response": "gearnet.physics.sensing.acquisition",
    "BackgroundSettings": "gearnet.physics.sensing.background",
    "broadband": "gearnet.physics.sensing.background",
    "shaft_lines": "gearnet.physics.sensing.background",
    "SensorSettings": "gearnet.physics.sensing.sensors",
    "SensorLevels": "gearnet.physics.sensing.sensors",
    "sensor_signals": "gearnet.physics.sensing.sensors",
}

__all__ = [
    "record_acceleration", "antialias_decimate", "add_measurement_noise", "tachometer_pulses",
    "StructuralPath", "draw_path", "path_response", "BackgroundSettings", "broadband", "shaft_lines",
    "SensorSettings", "SensorLevels", "sensor_signals",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
