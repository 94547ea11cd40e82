"""The studies' classifiers from ``_target_`` mappings, without Hydra.

A classifier in a study's config (``study.classifier`` of the detectability study, the
``estimator`` of a ``configs/model`` option in the sim-to-real evaluation) is a mapping whose
``_target_`` names the class and whose other entries are its constructor's arguments, as Hydra's
``instantiate`` reads it.  :func:`build_estimator` builds it from the plain mapping, so nothing
below a study's entry needs Hydra.  (``gearnet.training.model_settings.build_estimator`` does the
same for the experiment; the two packages stand on one floor and do not import each other.)
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

__all__ = ["locate", "build_estimator"]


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


def build_estimator(spec: Mapping[str, Any], key: str = "classifier") -> Any:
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
    >>> build_estimator({"_target_": "sklearn.neighbors.KNeighborsClassifier", "n_neighbors": 3})
    KNeighborsClassifier(n_neighbors=3)
    """
    spec = dict(spec)
    target = spec.pop("_target_", None)
    if not isinstance(target, str):
        raise ValueError(f"{key}={spec!r}: expected a mapping with a _target_ (e.g. sklearn.svm.SVC)")
    kwargs = {k: build_estimator(v, f"{key}.{k}") if isinstance(v, Mapping) and "_target_" in v else v
              for k, v in spec.items()}
    try:
        cls = locate(target)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"{key}._target_={target!r}: cannot be imported ({exc})") from None
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ValueError(f"{key}: {target} refuses its arguments {sorted(kwargs)} ({exc})") from None
