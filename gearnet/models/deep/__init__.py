"""Learned features from the windows themselves (docs/deep.md).

* :mod:`.cnn` - the WDCNN trunk, its softmax classifier and the CNN-ANFIS;
* :mod:`.lightning_module` - the LightningModule of ``model=cnn`` and ``model=cnn_anfis``;
* :mod:`.feature_naming` - naming learned features by the indicator they track.
"""
