"""Label views of a dataset for the two tasks (detection merges every fault into one class)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["TASKS", "task_labels"]

TASKS = ("detection", "diagnosis")


def task_labels(
    task_name: str,
    data_class_names: Sequence[str],
    labels: np.ndarray,
    healthy_class: str | None = "healthy",
    expected_classes: Sequence[str] | None = None,
    source: str = "the data",
) -> tuple[np.ndarray, list[str]]:
    """Map the store's labels to the task's labels; returns ``(y, class_names)``.

    ``detection``: ``healthy_class`` → 0 ("healthy"), every other class → 1 ("faulty").
    ``diagnosis``: labels unchanged.
    """
    names = list(data_class_names)
    labels = np.asarray(labels, dtype=np.int64)
    if expected_classes is not None and list(expected_classes) != names:
        raise ValueError(
            f"{source} has classes {names}, but task {task_name!r} expects {list(expected_classes)}"
        )
    if task_name == "diagnosis":
        if len(names) < 2:
            raise ValueError(f"{source} has classes {names}; diagnosis needs at least 2")
        return labels, names
    if task_name == "detection":
        if healthy_class not in names:
            raise ValueError(
                f"{source} has classes {names}; detection needs the healthy class "
                f"task.healthy_class={healthy_class!r} among them"
            )
        if len(names) < 2:
            raise ValueError(f"{source} has only class {names}; detection needs at least one fault class")
        healthy = names.index(healthy_class)
        return (labels != healthy).astype(np.int64), ["healthy", "faulty"]
    raise ValueError(f"unknown task {task_name!r}; valid: {list(TASKS)}")
