"""ANFIS models: the layer, hybrid learning, scikit-learn estimators and the Lightning module."""

from gearnet.models.anfis.hybrid import GradientTrainer, HybridTrainer, MatlabStepSize
from gearnet.models.anfis.layer import ANFISLayer
from gearnet.models.estimators import ANFISClassifier, ANFISRegressor

__all__ = [
    "ANFISLayer",
    "ANFISClassifier",
    "ANFISRegressor",
    "ANFISModule",
    "HybridTrainer",
    "GradientTrainer",
    "MatlabStepSize",
]


def __getattr__(name):  # Lightning is imported only when the module is asked for
    if name == "ANFISModule":
        from gearnet.models.lightning_module import ANFISModule

        return ANFISModule
    raise AttributeError(f"module 'gearnet.models' has no attribute {name!r}")
