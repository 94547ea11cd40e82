"""Objects from ``_target_`` mappings, as Hydra's ``instantiate`` reads them, without Hydra.

A classifier in a config (the ``estimator`` of a ``configs/model`` option, ``study.classifier``
of the detectability study) is a mapping whose ``_target_`` names the class and whose other
entries are its constructor's arguments.  :func:`build_from_target` builds it from the plain
mapping, so that nothing below the commands and ``train.py`` needs Hydra; the experiment and the
studies both use it.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

__all__ = ["build_from_target", "locate"]


def locate(path: str) -> Any:
    """The object at a dotted import path.

    Parameters
    ----------
    path : str
        ``package.module.Name`` (``sklearn.svm.SVC``), attributes after the module allowed.

    Returns
    -------
    object

    Raises
    ------
    ImportError
        No module of the path can be imported.
    AttributeError
        The module lacks the named attribute.

    Examples
    --------
    >>> locate("sklearn.svm.SVC").__name__
    'SVC'
    """
    parts = path.split(".")
    for i in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(f"no module in {path!r}")


def build_from_target(spec: Mapping[str, Any], key: str = "estimator") -> Any:
    """The object a ``_target_`` mapping describes: ``_target_`` called with the other entries
    (nested ``_target_`` mappings built first).

    Parameters
    ----------
    spec : mapping
        ``{"_target_": "sklearn.ensemble.RandomForestClassifier", "n_estimators": 60, ...}``.
    key : str
        The config key ``spec`` came from (for the error message).

    Returns
    -------
    object
        The constructed, unfitted estimator.

    Raises
    ------
    ValueError
        No ``_target_``, a target that cannot be imported, or one that refuses the arguments.

    Examples
    --------
    >>> build_from_target({"_target_": "sklearn.neighbors.KNeighborsClassifier", "n_neighbors": 3})
    KNeighborsClassifier(n_neighbors=3)
    """
    spec = dict(spec)
    target = spec.pop("_target_", None)
    if not isinstance(target, str):
        raise ValueError(f"{key}={spec!r}: expected a mapping with a _target_ (e.g. sklearn.svm.SVC)")
    kwargs = {k: build_from_target(v, f"{key}.{k}") if isinstance(v, Mapping) and "_target_" in v else v
              for k, v in spec.items()}
    try:
        cls = locate(target)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"{key}._target_={target!r}: cannot be imported ({exc})") from None
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ValueError(f"{key}: {target} refuses its arguments {sorted(kwargs)} ({exc})") from None
