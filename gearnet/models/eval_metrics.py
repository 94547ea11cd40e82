"""The classification metrics both Lightning modules log (ANFIS on indicators,
:class:`gearnet.models.lightning_module.ANFISModule`, and the signal models,
:class:`gearnet.models.deep.lightning_module.SignalModule`): torchmetrics accuracy and macro-F1 for
train, validation and test, and the test confusion matrix, logged under ``{stage}/loss``,
``{stage}/acc`` and ``{stage}/f1`` per epoch."""

from __future__ import annotations

import torch
from torchmetrics.classification import (
    MulticlassAccuracy,
    MulticlassConfusionMatrix,
    MulticlassF1Score,
)

__all__ = ["EvalMetricsMixin"]


class EvalMetricsMixin:
    """Mixed into a ``pl.LightningModule`` (listed before it) that defines ``_shared_eval(batch,
    stage)``; ``_init_eval_metrics`` creates the metric modules, ``_log_eval`` logs one batch."""

    def _init_eval_metrics(self, n_classes: int) -> None:
        self.train_acc = MulticlassAccuracy(n_classes, average="micro")
        self.val_acc = MulticlassAccuracy(n_classes, average="micro")
        self.val_f1 = MulticlassF1Score(n_classes, average="macro")
        self.test_acc = MulticlassAccuracy(n_classes, average="micro")
        self.test_f1 = MulticlassF1Score(n_classes, average="macro")
        self.test_cm = MulticlassConfusionMatrix(n_classes)

    def _log_eval(self, stage: str, loss: torch.Tensor, preds: torch.Tensor, y: torch.Tensor,
                  batch_size: int) -> None:
        """Loss, accuracy and macro-F1 of one validation or test batch (epoch means), and the
        test confusion matrix."""
        self.log(f"{stage}/loss", loss, on_step=False, on_epoch=True, prog_bar=True, batch_size=batch_size)
        acc, f1 = (self.val_acc, self.val_f1) if stage == "val" else (self.test_acc, self.test_f1)
        acc(preds, y)
        f1(preds, y)
        self.log(f"{stage}/acc", acc, on_step=False, on_epoch=True, prog_bar=True)
        self.log(f"{stage}/f1", f1, on_step=False, on_epoch=True)
        if stage == "test":
            self.test_cm.update(preds, y)

    def validation_step(self, batch, batch_idx):
        """Lightning hook: the module's ``_shared_eval`` on a validation batch (logs ``val/*``);
        returns its loss."""
        return self._shared_eval(batch, "val")

    def test_step(self, batch, batch_idx):
        """Lightning hook: the module's ``_shared_eval`` on a test batch (logs ``test/*`` and
        updates the confusion matrix); returns its loss."""
        return self._shared_eval(batch, "test")

    def on_test_epoch_start(self) -> None:
        """Lightning hook: empty the test confusion matrix before a test run."""
        self.test_cm.reset()
