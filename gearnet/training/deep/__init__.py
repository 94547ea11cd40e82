"""The signal models (``model=cnn_anfis``, ``model=cnn``) inside one experiment.

* :mod:`.data` - windows as model inputs;
* :mod:`.runner` - training and evaluation under Lightning;
* :mod:`.saliency` - occlusion maps of the learned features over the shaft angle.
"""

__all__: list[str] = []
