"""LightningModule of the signal models: ``model=cnn`` (WDCNN) and ``model=cnn_anfis``.

Batches are ``(x [B, C, L] float32 model inputs, y [B] class indices)``; training is mini-batch
Adam under automatic optimisation, so ``trainer.accelerator=auto`` puts it on a GPU when there is
one (the ANFIS head stays float64 there too).

Learning (``hybrid``):

* ``False`` (default): end to end by gradient; cross-entropy on the outputs (WDCNN logits, or the
  ANFIS class scores taken as logits), every parameter by Adam.
* ``True`` (``cnn_anfis`` only): Jang's hybrid rule lifted to the network.  At the start of every
  epoch the consequents are the least-squares solution (:class:`~gearnet.models.anfis.hybrid.HybridTrainer`,
  the existing step, relative ridge ``ridge``) for one-hot targets on the whole training split's
  features (trunk in eval mode); during the epoch the gradient of the squared error to the same
  targets moves the trunk and the premise MFs, the consequents stay as solved.

Before training, :meth:`SignalModule.prepare` primes the batch-normalisation statistics on the
training inputs and places the ANFIS MFs on the training features (``ANFISLayer.init_from_data``).

Logged: ``train/loss``, ``train/acc``, ``val/loss``, ``val/acc``, ``val/f1``, ``test/loss``,
``test/acc``, ``test/f1``.  ``checkpoint["gearnet"]`` holds ``{"signal_model":
network_to_dict(net), **metadata}``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytorch_lightning as pl
import torch
import torch.nn.functional as F

from gearnet.models.anfis.hybrid import HybridTrainer
from gearnet.models.deep.cnn import CNNANFIS, build_network, network_to_dict
from gearnet.models.estimators import CLASSIFIER_RIDGE
from gearnet.models.eval_metrics import EvalMetricsMixin

__all__ = ["SignalModule"]

#: windows per forward pass when the module runs over a whole split itself
CHUNK = 512


class SignalModule(EvalMetricsMixin, pl.LightningModule):
    """``arch`` = ``"cnn"`` or ``"cnn_anfis"``; ``net_config`` = the network's arguments
    (:func:`gearnet.models.deep.cnn.build_network`)."""

    def __init__(self, arch: str, net_config: dict[str, Any], lr: float = 1e-3, weight_decay: float = 0.0,
                 hybrid: bool = False, ridge: float | None = None, metadata: dict | None = None) -> None:
        super().__init__()
        if hybrid and arch != "cnn_anfis":
            raise ValueError(f"model.hybrid=true needs model=cnn_anfis (its ANFIS consequents); {arch} has none")
        if not (float(lr) > 0):
            raise ValueError(f"model.lr: got {lr!r}; expected a number > 0")
        self.save_hyperparameters(ignore=["metadata"])
        self.net = build_network(arch, dict(net_config))
        self.n_classes = int(net_config["n_classes"])
        self.hybrid = bool(hybrid)
        self.metadata = dict(metadata or {})
        if self.hybrid:
            self.net.head.consequents.requires_grad_(False)
        self._train_x: torch.Tensor | None = None
        self._train_y: torch.Tensor | None = None
        self._lse: HybridTrainer | None = None
        self._init_eval_metrics(self.n_classes)  # train/val/test accuracy and F1, test confusion
        self.test_confusion_matrix: np.ndarray | None = None

    # ------------------------------------------------------------------------------------
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The network's outputs ``[B, n_classes]`` for model inputs ``x [B, C, L]``: WDCNN logits or
        the CNN-ANFIS class scores (float64)."""
        return self.net(x)

    @torch.no_grad()
    def run_eval(self, x: torch.Tensor, what: str = "outputs") -> torch.Tensor:
        """Outputs (or ``what="features"``: the head's inputs) of a whole tensor in eval mode,
        chunked, on the module's device; the result is on the CPU."""
        was = self.net.training
        self.net.eval()
        fn = self.net.features if what == "features" else self.net
        try:
            parts = [fn(x[i : i + CHUNK].to(self.device)).cpu() for i in range(0, x.shape[0], CHUNK)]
        finally:
            self.net.train(was)
        return torch.cat(parts) if parts else torch.empty(0)

    def predict_classes(self, x: torch.Tensor) -> torch.Tensor:
        """Class indices ``[B]`` (CPU) of model inputs ``x [B, C, L]``: the largest output, in
        eval mode and in chunks (:meth:`run_eval`)."""
        return self.run_eval(x).argmax(1)

    def _targets(self, y: torch.Tensor) -> torch.Tensor:
        return F.one_hot(y.long(), self.n_classes).to(torch.float64)

    def _loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        if self.hybrid:
            return F.mse_loss(out, self._targets(y).to(out.device))
        return F.cross_entropy(out, y.long())

    # -- before training ------------------------------------------------------------------
    @torch.no_grad()
    def prepare(self, x_train: torch.Tensor, y_train: torch.Tensor, batch_size: int = 64) -> SignalModule:
        """Batch-norm statistics from the training inputs (cumulative average over batches), the
        ANFIS MFs on the training features, and with ``hybrid`` the first least-squares step."""
        self._train_x, self._train_y = x_train, y_train
        bns = [m for m in self.net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
        momenta = [m.momentum for m in bns]
        for m in bns:
            m.reset_running_stats()
            m.momentum = None  # cumulative moving average over the priming pass
        self.net.train()
        for i in range(0, x_train.shape[0], max(2, int(batch_size))):
            chunk = x_train[i : i + max(2, int(batch_size))]
            if chunk.shape[0] > 1:  # batch norm needs two windows for a batch variance
                self.net.features(chunk.to(self.device))
        for m, mom in zip(bns, momenta, strict=True):
            m.momentum = mom
        if isinstance(self.net, CNNANFIS):
            self.net.head.init_from_data(self.run_eval(x_train, "features"))
            if self.hybrid:
                self.solve_consequents()
        return self

    @torch.no_grad()
    def solve_consequents(self) -> float:
        """The least-squares consequents for the current trunk and premises (hybrid step)."""
        if self._train_x is None:
            raise RuntimeError("solve_consequents needs the training inputs: call prepare() first")
        if self._lse is None:
            self._lse = HybridTrainer(self.net.head, ridge=self.hparams.ridge, keep_best=False,
                                      default_ridge=CLASSIFIER_RIDGE)
        z = self.run_eval(self._train_x, "features").to(self.device)
        return self._lse.solve_consequents(z, self._targets(self._train_y).to(self.device))

    def on_train_epoch_start(self) -> None:
        """Lightning hook: with ``hybrid``, the least-squares consequents for this epoch
        (:meth:`solve_consequents`); nothing otherwise."""
        if self.hybrid:
            self.solve_consequents()

    # -- steps ----------------------------------------------------------------------------
    def training_step(self, batch, batch_idx):
        """Lightning hook: the loss of one batch ``(x, y)`` (cross-entropy, or with ``hybrid``
        the squared error to one-hot targets), logging ``train/loss`` and ``train/acc``."""
        x, y = batch
        out = self.net(x)
        loss = self._loss(out, y)
        self.train_acc(out.detach().argmax(1), y)
        self.log("train/loss", loss.detach(), on_step=False, on_epoch=True, prog_bar=True, batch_size=x.shape[0])
        self.log("train/acc", self.train_acc, on_step=False, on_epoch=True, prog_bar=True)
        return loss

    def _shared_eval(self, batch, stage: str) -> torch.Tensor:
        x, y = batch
        out = self.net(x)
        loss = self._loss(out, y)
        preds = out.argmax(1)
        self._log_eval(stage, loss, preds, y, x.shape[0])
        return loss

    def on_test_epoch_end(self) -> None:
        """Lightning hook: keep the test confusion matrix as ``test_confusion_matrix`` (int64,
        rows true class, columns predicted)."""
        self.test_confusion_matrix = self.test_cm.compute().cpu().numpy().astype(np.int64)

    def configure_optimizers(self):
        """Lightning hook: Adam (``lr``, ``weight_decay``) on every trainable parameter (without
        the consequents under ``hybrid``, which the least-squares step sets)."""
        params = [p for p in self.net.parameters() if p.requires_grad]
        return torch.optim.Adam(params, lr=float(self.hparams.lr), weight_decay=float(self.hparams.weight_decay))

    # -- checkpoints ----------------------------------------------------------------------
    def checkpoint_payload(self) -> dict[str, Any]:
        """``checkpoint["gearnet"]``: the network as plain values and tensors (``signal_model``,
        :func:`~gearnet.models.deep.cnn.network_to_dict`) and the inference metadata."""
        return {"signal_model": network_to_dict(self.net), **self.metadata}

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Lightning hook: add :meth:`checkpoint_payload` to the checkpoint as ``"gearnet"``."""
        checkpoint["gearnet"] = self.checkpoint_payload()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Lightning hook: restore the inference metadata from ``checkpoint["gearnet"]`` (the
        weights come from the state dict)."""
        payload = checkpoint.get("gearnet")
        if payload:
            self.metadata = {k: v for k, v in payload.items() if k != "signal_model"}
