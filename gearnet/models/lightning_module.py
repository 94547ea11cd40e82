"""LightningModule around :class:`ANFISLayer` (hybrid or pure-gradient training).

Hybrid learning is full batch: the training dataloader must yield the whole training split as one
batch (``batch_size=len(train)``), because the least-squares step is global; every
``training_step`` is one :meth:`HybridTrainer.step` (``automatic_optimization = False``).  Pure
gradient learning uses mini-batches and Adam on every parameter via ``manual_backward``.

Batches are ``(x [B, n_inputs], y [B] class indices)``.  Metrics (torchmetrics): accuracy, macro
F1 and the confusion matrix; logged keys ``train/loss``, ``train/acc``, ``val/loss``, ``val/acc``,
``val/f1``, ``test/loss``, ``test/acc``, ``test/f1``.  The loss is the training objective: mean
squared error on the targets (one-hot or class code) for hybrid and for gradient/regression,
cross-entropy on the outputs for gradient/classification.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytorch_lightning as pl
import torch
import torch.nn.functional as F

from gearnet.models import targets as tgt
from gearnet.models.anfis.hybrid import HybridTrainer
from gearnet.models.anfis.layer import DEFAULT_MAX_RULES, ANFISLayer
from gearnet.models.estimators import CLASSIFIER_RIDGE
from gearnet.models.eval_metrics import EvalMetricsMixin

__all__ = ["ANFISModule"]


def _tensorboard(logger) -> Any | None:
    """The SummaryWriter of a TensorBoardLogger, else None."""
    try:
        from pytorch_lightning.loggers import TensorBoardLogger
    except ImportError:  # pragma: no cover
        return None
    if isinstance(logger, TensorBoardLogger):
        return logger.experiment
    return None


class ANFISModule(EvalMetricsMixin, pl.LightningModule):
    """ANFIS classifier for Lightning.

    Parameters
    ----------
    n_inputs, n_classes: input width and class count.
    output_mode: ``"classification"`` (one output per class) or ``"regression"`` (one output
        regressing ``class_codes``; default 2/10 for two classes, else 1..M).
    learning: ``"hybrid"`` or ``"gradient"``.  epochs: informational (the Trainer's max_epochs
        runs it); stored in hparams.
    step_rule: premise step of hybrid learning, ``"adam"`` (default) or ``"matlab"``
        (Jang's normalised gradient with adaptive step; see :class:`HybridTrainer`).  Note that
        the defaults differ from :class:`HybridTrainer`'s (``"matlab"``, lr 0.01, ridge 1e-10).
    step_size: initial MATLAB step size (default 0.01), used with ``step_rule="matlab"``.
    lr: Adam learning rate, default **0.1**: the premise step with ``step_rule="adam"`` in
        hybrid learning, and the optimiser of all parameters for ``learning="gradient"``.
    ridge: relative ridge of the least-squares step (``lambda_j = ridge * (Phi^T Phi)_jj``);
        default None, which means **0.1** (``CLASSIFIER_RIDGE``, the classifiers' tuned
        default), not HybridTrainer's 1e-10.
    n_mfs, rules, n_rules, cluster_method, max_rules: as :class:`ANFISLayer`.
    metadata: dict stored in checkpoints under ``checkpoint["gearnet"]`` next to the layer
        (feature_names, feature_mean, feature_scale, class_names, fs_hz, ...).
    """

    def __init__(
        self,
        n_inputs: int,
        n_classes: int,
        output_mode: str = "classification",
        class_codes: list[float] | None = None,
        learning: str = "hybrid",
        epochs: int = 200,
        step_rule: str = "adam",
        step_size: float = 0.01,
        lr: float = 0.1,
        ridge: float | None = None,
        n_mfs: int | list[int] = 2,
        rules: str = "grid",
        n_rules: int | None = None,
        cluster_method: str = "kmeans",
        max_rules: int = DEFAULT_MAX_RULES,
        random_state: int | None = 0,
        metadata: dict | None = None,
    ) -> None:
        super().__init__()
        if learning not in ("hybrid", "gradient"):
            raise ValueError(f"learning: got {learning!r}; expected 'hybrid' or 'gradient'")
        if int(n_classes) < 2:
            raise ValueError(f"n_classes: got {n_classes!r}; expected >= 2")
        self.save_hyperparameters(ignore=["metadata"])
        self.automatic_optimization = False
        self.n_classes = int(n_classes)
        self.output_mode = output_mode
        n_out = tgt.n_outputs_for(output_mode, self.n_classes)
        self.class_codes = (
            tgt.check_codes(class_codes, self.n_classes) if output_mode == "regression" else None
        )
        self.learning = learning
        self.metadata = dict(metadata or {})
        self.layer = ANFISLayer(
            n_inputs, n_out, n_mfs=n_mfs, rules=rules, n_rules=n_rules,
            cluster_method=cluster_method, max_rules=max_rules, random_state=random_state,
        )
        self._hybrid: HybridTrainer | None = None
        self._init_eval_metrics(self.n_classes)  # train/val/test accuracy and F1, test confusion
        #: test confusion matrix [true, predicted] as a NumPy int array, set after ``test``
        self.test_confusion_matrix: np.ndarray | None = None
        self.test_metrics: dict[str, float] = {}
        #: log the module's hyperparameters with hp/test_acc after test (False when the training
        #: script logs a run-level hparams entry itself, as train.py does)
        self.log_hparams_at_test = True
        #: the inverse of the feature scaling (model inputs [n, k] -> the features' units) and the
        #: training (min, max) per feature in those units, for the figures and rules (set by the
        #: training script: the scaling lives in gearnet.features)
        self.to_units = None
        self.train_range = None
        #: True when the training script logs the "after training" figure and rules itself, from
        #: the checkpoint it keeps (:meth:`log_final`), instead of from the last epoch
        self.final_from_checkpoint = False
        #: epoch of the last checkpoint written (with save_top_k=1: the best one)
        self.saved_epoch: int | None = None

    # ------------------------------------------------------------------------------------
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The ANFIS layer's outputs ``[B, n_outputs]`` for scaled features ``x [B, n_inputs]``
        (class scores, or the regressed class code)."""
        return self.layer(x)

    def predict_classes(self, x: torch.Tensor) -> torch.Tensor:
        """Class indices ``[B]`` of features ``x``: the largest score, or the nearest class code
        in regression (:func:`gearnet.models.targets.decode`)."""
        return tgt.decode(self.layer(x), self.output_mode, self.class_codes)

    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """Class probabilities ``[B, n_classes]`` of features ``x``
        (:func:`gearnet.models.targets.probabilities`: a softmax of the scores or of the code
        distances)."""
        return tgt.probabilities(self.layer(x), self.output_mode, self.class_codes)

    def init_from_data(self, X) -> ANFISModule:
        """Place the layer's membership functions on training inputs ``X [n, n_inputs]``
        (:meth:`ANFISLayer.init_from_data`); returns the module."""
        self.layer.init_from_data(X)
        return self

    def _targets(self, y: torch.Tensor) -> torch.Tensor:
        return tgt.encode(y, self.output_mode, self.n_classes, self.class_codes,
                          dtype=self.layer.centres.dtype)

    def _loss(self, out: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        if self.learning == "gradient" and self.output_mode == "classification":
            return F.cross_entropy(out, y.long())
        return F.mse_loss(out, self._targets(y))

    # ------------------------------------------------------------------------------------
    def on_train_start(self) -> None:
        """Lightning hook: place the MFs on the training data unless already placed, create the
        :class:`HybridTrainer` for ``learning="hybrid"`` and log the MF figure before training."""
        xs = [b[0] for b in self.trainer.train_dataloader]
        #: the training inputs (z units), for the rules' variance shares stored with each checkpoint
        self.train_inputs = torch.cat(xs).detach().cpu().numpy()
        if not bool(self.layer.initialised):
            self.layer.init_from_data(self.train_inputs)
        if self.learning == "hybrid":
            hp = self.hparams
            self._hybrid = HybridTrainer(
                self.layer, step_rule=hp.step_rule, step_size=hp.step_size, lr=hp.lr,
                ridge=hp.ridge, keep_best=False, default_ridge=CLASSIFIER_RIDGE,
            )
        self._log_figures("before")

    def on_train_end(self) -> None:
        """Lightning hook: log the "after training" figure and rules of the last epoch, unless
        the training script logs them from the best checkpoint (``final_from_checkpoint``)."""
        if not self.final_from_checkpoint:
            self.log_final(self.current_epoch, "last epoch")

    def log_final(self, epoch: int, which: str) -> None:
        """The "after training" MF figure and rule text of the layer as it is now (the training
        script calls this once the best checkpoint is loaded back), at TensorBoard step ``epoch``."""
        self._log_figures("after", epoch, f"membership functions after training ({which})")
        writer = _tensorboard(self.logger)
        if writer is not None:
            from gearnet.models.anfis.rules_text import format_rules

            text = format_rules(self.checkpoint_payload(), to_units=self.to_units, train_range=self.train_range)
            writer.add_text("anfis/rules", f"{which}\n\n```\n" + text + "\n```", epoch)

    def _log_figures(self, tag: str, step: int | None = None, title: str | None = None) -> None:
        writer = _tensorboard(self.logger)
        if writer is None:
            return
        from gearnet.models.plots import plot_membership_functions

        fig = plot_membership_functions(
            self.layer, feature_names=self.metadata.get("feature_names"),
            feature_mean=self.metadata.get("feature_mean"),
            feature_scale=self.metadata.get("feature_scale"),
            title=title or f"membership functions {tag} training", to_units=self.to_units,
            percentiles=(self.metadata.get("feature_stats") or {}).get("percentiles"),
            train_range=self.train_range,
        )
        writer.add_figure(f"anfis/membership_functions_{tag}", fig, self.current_epoch if step is None else step)

    def training_step(self, batch, batch_idx):
        """Lightning hook (manual optimisation): one hybrid step on the full training batch, or one
        Adam step for ``learning="gradient"``; logs ``train/loss`` and ``train/acc``.

        Raises
        ------
        ValueError
            Hybrid learning given more than one batch per epoch (it is full batch).
        """
        x, y = batch
        x = x.to(self.layer.centres.dtype)
        if self.learning == "hybrid":
            if batch_idx > 0:
                raise ValueError(
                    "hybrid learning is full batch: the training dataloader yielded more than one "
                    "batch; set its batch_size to the size of the training split"
                )
            Y = self._targets(y)
            self._hybrid.step(x, Y)
            self.optimizers().step()  # no-op; advances global_step
            with torch.no_grad():
                out = self.layer(x)
                loss = F.mse_loss(out, Y)
        else:
            opt = self.optimizers()
            opt.zero_grad()
            out = self.layer(x)
            loss = self._loss(out, y)
            self.manual_backward(loss)
            opt.step()
            out = out.detach()
        preds = tgt.decode(out, self.output_mode, self.class_codes)
        self.train_acc(preds, y)
        self.log("train/loss", loss.detach(), on_step=False, on_epoch=True, prog_bar=True,
                 batch_size=x.shape[0])
        self.log("train/acc", self.train_acc, on_step=False, on_epoch=True, prog_bar=True)
        return loss.detach()

    def _shared_eval(self, batch, stage: str) -> torch.Tensor:
        x, y = batch
        out = self.layer(x.to(self.layer.centres.dtype))
        loss = self._loss(out, y)
        preds = tgt.decode(out, self.output_mode, self.class_codes)
        self._log_eval(stage, loss, preds, y, x.shape[0])
        return loss

    def on_test_epoch_end(self) -> None:
        """Lightning hook: keep the test confusion matrix and accuracy (``test_confusion_matrix``,
        ``test_metrics``); with a TensorBoard logger, log the matrix figure and (with
        ``log_hparams_at_test``) the hyperparameters with ``hp/test_acc``."""
        cm = self.test_cm.compute().cpu().numpy().astype(np.int64)
        self.test_confusion_matrix = cm
        total = cm.sum()
        acc = float(np.trace(cm) / total) if total else float("nan")
        self.test_metrics = {"test/acc": acc}
        writer = _tensorboard(self.logger)
        if writer is not None:
            from gearnet.models.plots import plot_confusion_matrix

            fig = plot_confusion_matrix(cm, self.metadata.get("class_names"))
            writer.add_figure("anfis/confusion_matrix", fig, self.current_epoch)
            hp = {k: (v if isinstance(v, (int, float, str, bool)) else str(v))
                  for k, v in self.hparams.items()}
            if self.log_hparams_at_test:
                self.logger.log_hyperparams(hp, {"hp/test_acc": acc})

    def configure_optimizers(self):
        """Lightning hook: Adam (``lr``) for ``learning="gradient"``; for ``hybrid`` a no-op SGD
        (lr 0), stepped once per epoch so that ``global_step`` advances."""
        if self.learning == "gradient":
            return torch.optim.Adam(self.layer.parameters(), lr=self.hparams.lr)
        # hybrid: HybridTrainer updates the parameters itself.  A no-op optimizer (no gradients
        # are ever set, lr 0) is stepped once per epoch so that Lightning's global_step advances
        # (ModelCheckpoint and step-based logging rely on it).
        return torch.optim.SGD(self.layer.parameters(), lr=0.0)

    # ------------------------------------------------------------------------------------
    def checkpoint_payload(self) -> dict[str, Any]:
        """What ``checkpoint["gearnet"]`` holds: the layer plus the training script's metadata,
        and, once training has started, ``rule_inputs``: each rule's firing-weighted input mean
        and covariance on the training inputs (:func:`gearnet.models.anfis.diagnostics.rule_input_moments`,
        for the variance shares that ``gearnet rules`` prints)."""
        payload = {
            "anfis": self.layer.to_dict(),
            "output_mode": self.output_mode,
            "class_codes": self.class_codes,
            **self.metadata,
        }
        if getattr(self, "train_inputs", None) is not None and bool(self.layer.initialised):
            from gearnet.models.anfis.diagnostics import rule_input_moments

            payload["rule_inputs"] = rule_input_moments(self.layer, self.train_inputs)
        return payload

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Lightning hook: add :meth:`checkpoint_payload` as ``"gearnet"`` and remember the
        epoch saved (``saved_epoch``)."""
        checkpoint["gearnet"] = self.checkpoint_payload()
        self.saved_epoch = int(checkpoint.get("epoch", self.current_epoch))

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Lightning hook: restore the metadata from ``checkpoint["gearnet"]`` (the layer's
        weights come from the state dict)."""
        payload = checkpoint.get("gearnet")
        if payload:
            self.metadata = {k: v for k, v in payload.items()
                             if k not in ("anfis", "output_mode", "class_codes", "rule_inputs")}
