"""gearnet: gearbox fault detection from vibration (simulation, features, ANFIS and CNN models, deployment).

The root package holds only the version, so that ``gearnet --help`` and ``gearnet --version`` load
neither torch nor Hydra; the API lives in the sub-packages (docs/architecture.md): e.g.
:mod:`gearnet.physics`, :mod:`gearnet.store`, :mod:`gearnet.io`, :mod:`gearnet.features`,
:mod:`gearnet.models` and :mod:`gearnet.deploy`.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
