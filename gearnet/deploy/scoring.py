"""Scoring predictions against known labels: ``gearnet predict --labels manifest.csv``.

The manifest is the one ``gearnet import --manifest`` reads (:func:`gearnet.io.importer.read_manifest`):
a CSV with a header holding ``file`` and ``label`` (further columns ``load_pct``, ``load_nm``,
``speed_rpm`` are allowed and ignored here); relative file paths are taken relative to the
manifest's folder.  Every window of a file has the file's label.

A label must be one of the checkpoint's classes, except for a detection checkpoint (classes
``healthy``/``faulty``): there every label other than ``healthy`` counts as ``faulty``, as in
training (``task=detection`` merges every fault class).

:class:`LabelScorer` adds ``label`` and ``accuracy`` to each file's summary and gives the overall
score: windows, files, accuracy, macro-F1 and the confusion matrix (rows: true class, columns:
predicted class, in the checkpoint's class order).
"""

from __future__ import annotations

import os
import pathlib
from typing import Any

import numpy as np

__all__ = ["DETECTION_CLASSES", "task_label", "LabelScorer"]

DETECTION_CLASSES = ["healthy", "faulty"]


def task_label(label: str, class_names: list[str], where: str) -> str:
    """The checkpoint class a manifest label stands for (see the module docstring)."""
    if label in class_names:
        return label
    if list(class_names) == DETECTION_CLASSES:
        return "faulty"  # label != "healthy" here
    if list(class_names) == ["healthy", "anomalous"]:  # a novelty checkpoint (task=novelty)
        return "anomalous"
    raise ValueError(f"{where}: label {label!r} is not a class of the checkpoint; expected one of {class_names}")


class LabelScorer:
    """Known labels of recordings and the running score of their predicted windows."""

    def __init__(self, labels: dict[pathlib.Path, str], class_names: list[str], source: str = "labels"):
        self.labels = dict(labels)  # resolved path -> checkpoint class
        self.class_names = list(class_names)
        self.source = source
        self.y_true: list[int] = []
        self.y_pred: list[int] = []
        self.n_files = 0

    @classmethod
    def from_manifest(cls, manifest: str | os.PathLike, class_names: list[str]) -> LabelScorer:
        """A scorer for the files and labels of a manifest (:func:`gearnet.io.importer.read_manifest`).

        Parameters
        ----------
        manifest : str or os.PathLike
            CSV with the columns ``file`` and ``label`` (relative paths: from its folder).
        class_names : list of str
            The checkpoint's classes; each label becomes one of them (:func:`task_label`).

        Returns
        -------
        LabelScorer

        Raises
        ------
        ValueError
            A label that is no class of the checkpoint, a file listed twice with two labels, or
            a manifest :func:`~gearnet.io.importer.read_manifest` refuses.
        """
        from gearnet.io.importer import read_manifest

        labels: dict[pathlib.Path, str] = {}
        for spec in read_manifest(manifest):
            key = spec.path.resolve()
            lab = task_label(spec.label, list(class_names), spec.where)
            if key in labels and labels[key] != lab:
                raise ValueError(f"{spec.where}: {spec.path} is listed twice with labels "
                                 f"{labels[key]!r} and {lab!r}")
            labels[key] = lab
        return cls(labels, class_names, source=str(manifest))

    @property
    def files(self) -> list[str]:
        """The manifest's files (resolved paths), in its order."""
        return [str(p) for p in self.labels]

    def label_of(self, path: str | os.PathLike) -> str:
        """The checkpoint class of a recording.

        Parameters
        ----------
        path : str or os.PathLike
            A recording; matched to the manifest by its resolved path.

        Returns
        -------
        str

        Raises
        ------
        ValueError
            ``path`` is not in the manifest.

        Examples
        --------
        >>> LabelScorer({pathlib.Path("a.csv").resolve(): "healthy"}, ["healthy", "faulty"]).label_of("a.csv")
        'healthy'
        """
        key = pathlib.Path(path).resolve()
        if key not in self.labels:
            raise ValueError(f"{path}: not listed in the labels manifest {self.source}")
        return self.labels[key]

    def add(self, path: str | os.PathLike, records: list[dict[str, Any]], summary: dict[str, Any]) -> None:
        """Score one file's window records; adds ``label`` and ``accuracy`` to its summary."""
        label = self.label_of(path)
        true = self.class_names.index(label)
        pred = [self.class_names.index(r["prediction"]) for r in records]
        self.y_true += [true] * len(pred)
        self.y_pred += pred
        self.n_files += 1
        summary["summary"]["label"] = label
        summary["summary"]["accuracy"] = float(np.mean([p == true for p in pred])) if pred else float("nan")

    def result(self) -> dict[str, Any]:
        """The overall score line ``{"labels": manifest, "score": {...}}``."""
        from sklearn.metrics import accuracy_score, confusion_matrix, f1_score

        idx = list(range(len(self.class_names)))
        if self.y_true:
            acc = float(accuracy_score(self.y_true, self.y_pred))
            f1 = float(f1_score(self.y_true, self.y_pred, labels=idx, average="macro", zero_division=0))
            cm = confusion_matrix(self.y_true, self.y_pred, labels=idx).tolist()
        else:
            acc, f1, cm = None, None, [[0] * len(idx) for _ in idx]
        return {"labels": self.source, "score": {
            "files": self.n_files, "windows": len(self.y_true), "accuracy": acc, "macro_f1": f1,
            "class_names": self.class_names, "confusion_matrix": cm,
        }}
