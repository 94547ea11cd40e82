"""ANFIS models: the layer, hybrid learning, scikit-learn estimators and the Lightning module."""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "ANFISLayer": "gearnet.models.anfis.layer",
    "HybridTrainer": "gearnet.models.anfis.hybrid",
    "GradientTrainer": "gearnet.models.anfis.hybrid",
    "MatlabStepSize": "gearnet.models.anfis.hybrid",
    "ANFISClassifier": "gearnet.models.estimators",
    "ANFISRegressor": "gearnet.models.estimators",
    "ANFISModule": "gearnet.models.lightning_module",
    "CNNClassifier": "gearnet.models.deep.cnn",
    "CNNANFIS": "gearnet.models.deep.cnn",
    "build_network": "gearnet.models.deep.cnn",
    "SignalModule": "gearnet.models.deep.lightning_module",
    "format_rules": "gearnet.models.anfis.rules_text",
}

__all__ = [
    "ANFISLayer", "HybridTrainer", "GradientTrainer", "MatlabStepSize", "ANFISClassifier", "ANFISRegressor",
    "ANFISModule", "CNNClassifier", "CNNANFIS", "build_network", "SignalModule", "format_rules",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
