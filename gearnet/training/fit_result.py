"""What fitting one model on one split hands back to the experiment: the test predictions, the
training time and model-specific extras (best epoch, tuned parameters, ...).

It lives below both :mod:`gearnet.training.experiment` (which evaluates it) and the runners that
produce it (:mod:`gearnet.training.anfis_runner`), so neither imports the other for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FitResult:
    #: predicted test labels (indices into the task's class names)
    y_pred: np.ndarray
    #: wall-clock training time, s
    train_time_s: float
    extra: dict = field(default_factory=dict)
