"""Learned features from the windows themselves (docs/deep.md).

* :mod:`.cnn` - the WDCNN trunk, its softmax classifier and the CNN-ANFIS;
* :mod:`.lightning_module` - the LightningModule of ``model=cnn`` and ``model=cnn_anfis``;
* :mod:`.feature_naming` - naming learned features by the indicator they track.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "WDCNNTrunk": "gearnet.models.deep.cnn",
    "CNNClassifier": "gearnet.models.deep.cnn",
    "CNNANFIS": "gearnet.models.deep.cnn",
    "build_network": "gearnet.models.deep.cnn",
    "network_to_dict": "gearnet.models.deep.cnn",
    "network_from_dict": "gearnet.models.deep.cnn",
    "SignalModule": "gearnet.models.deep.lightning_module",
    "name_features": "gearnet.models.deep.feature_naming",
    "format_feature_names": "gearnet.models.deep.feature_naming",
    "format_signal_rules": "gearnet.models.deep.feature_naming",
}

__all__ = [
    "WDCNNTrunk", "CNNClassifier", "CNNANFIS", "build_network", "network_to_dict", "network_from_dict",
    "SignalModule", "name_features", "format_feature_names", "format_signal_rules",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
