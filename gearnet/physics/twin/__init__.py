"""A simulated twin of a real gearbox, and the comparisons of simulation with recordings.

* :mod:`.calibration` - ``gearnet twin calibrate``: a twin's settings from healthy recordings;
* :mod:`.envelope` - the transfer-path envelope of a recording (housing modes fitted to its spectrum);
* :mod:`.healthy_stats` - the healthy statistics both sides are compared by;
* :mod:`.compare` - ``gearnet twin compare``: the simulated-vs-rig indicator table;
* :mod:`.compare_twin` - the twin-vs-rig table per channel;
* :mod:`.probes` - ``gearnet twin probe``: short probes of the physics (the
  speed the drive holds, broken-tooth indicators per height loss).

Floor 5 of :mod:`gearnet.physics`, the top: may import every other sub-package.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "calibrate": "gearnet.physics.twin.calibration",
    "twin_stats": "gearnet.physics.twin.compare_twin",
    "rig_stats": "gearnet.physics.twin.compare_twin",
    "format_twin_table": "gearnet.physics.twin.compare_twin",
}

__all__ = [
    "calibrate", "twin_stats", "rig_stats", "format_twin_table",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
