"""What ``train.py`` prints after a run: the test metrics in one short block, and plain warnings.

The one module of :mod:`gearnet.training` that prints (:func:`emit`); the others return text or
log to ``logging.getLogger("gearnet.train")``.

Accuracy alone misleads on unbalanced test sets: the detection task's test split is 5/6 faulty,
so a model that calls everything "faulty" scores 0.83 while recognising no healthy gear.  The
block therefore puts next to the accuracy the balanced accuracy (mean recall), the macro-F1, the
*majority rate* (the accuracy of always answering the most frequent test class), the *chance
level* (1 / number of classes, the balanced accuracy of guessing) and each class's recall, and
warns when the model does not beat the majority rate or never recognises a class.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["emit", "summarise_test", "result_block", "warnings_for", "thin_test_split"]


def emit(lines: str | Iterable[str], *, err: bool = False) -> None:
    """Print ``lines`` (one string or several) to stdout, or to stderr with ``err``.

    Parameters
    ----------
    lines : str or iterable of str
        The text, one line per item.
    err : bool
        Write to stderr (warnings, errors) instead of stdout.
    """
    stream = sys.stderr if err else sys.stdout
    for line in [lines] if isinstance(lines, str) else lines:
        print(line, file=stream)


def summarise_test(cm: np.ndarray, class_names: Sequence[str]) -> dict:
    """Chance level, majority class and per-class recall from a confusion matrix [true, pred]."""
    cm = np.asarray(cm, dtype=np.int64)
    support = cm.sum(axis=1)
    n = int(support.sum())
    recall = {name: (float(cm[i, i] / support[i]) if support[i] else None) for i, name in enumerate(class_names)}
    major = int(np.argmax(support))
    return {
        "chance_level": 1.0 / len(class_names),
        "majority_class": class_names[major],
        "majority_rate": float(support[major] / n) if n else 0.0,
        "recall": recall,
        "support": {name: int(s) for name, s in zip(class_names, support, strict=True)},
    }


def result_block(title: str, test: dict, class_names: Sequence[str], cm: np.ndarray) -> list[str]:
    """The lines ``train.py`` prints for one run's test metrics (see the module docstring)."""
    cm = np.asarray(cm, dtype=np.int64)
    s = summarise_test(cm, class_names)
    n = int(cm.sum())
    recalls = ", ".join(
        f"{name} {r:.3f} ({int(cm[i, i])}/{s['support'][name]})" if r is not None else f"{name} - (0/0)"
        for i, (name, r) in enumerate(s["recall"].items()))
    lines = [
        f"[gearnet] {title}: {n} test windows, {len(class_names)} classes",
        f"          accuracy {test['accuracy']:.4f} | balanced accuracy {test['balanced_accuracy']:.4f} | "
        f"macro-F1 {test['macro_f1']:.4f}",
        f"          majority rate {s['majority_rate']:.4f} (always \"{s['majority_class']}\") | chance level "
        f"{s['chance_level']:.4f} (1/{len(class_names)})",
        f"          recall per class: {recalls}",
    ]
    return lines + warnings_for(test, s)


def warnings_for(test: dict, summary: dict) -> list[str]:
    """Plain warnings: at (or below) the majority rate, classes never recognised."""
    out = []
    if test["accuracy"] <= summary["majority_rate"] + 1e-12:
        out.append(
            f"[gearnet] warning: the model is no better than always answering \"{summary['majority_class']}\" "
            f"(accuracy {test['accuracy']:.4f} <= majority rate {summary['majority_rate']:.4f}; balanced "
            f"accuracy {test['balanced_accuracy']:.4f}, chance {summary['chance_level']:.4f}): judge it by the "
            "balanced accuracy and the recalls, not by the accuracy")
    never = [name for name, r in summary["recall"].items() if r == 0.0]
    if never:
        out.append(f"[gearnet] warning: class(es) {never} never recognised in the test split (recall 0)")
    return out


def thin_test_split(labels: np.ndarray, runs: np.ndarray, test_idx: np.ndarray,
                    class_names: Sequence[str]) -> str | None:
    """A warning when some class has at most one run (realisation, recording block) in the test
    split: its test metrics then rest on one run; None otherwise."""
    labels, runs = np.asarray(labels)[test_idx], np.asarray(runs)[test_idx]
    per = {name: int(np.unique(runs[labels == c]).size) for c, name in enumerate(class_names)}
    thin = [name for name, k in per.items() if k <= 1]
    if not thin:
        return None
    return (f"[gearnet] warning: the test split holds one run of class(es) {thin} (runs per class: {per}): "
            "their test metrics rest on a single realisation; use more data (e.g. data.segments_per_class) "
            "or evaluation.repeats for an interval")
