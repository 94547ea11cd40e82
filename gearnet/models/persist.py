"""scikit-learn models inside gearnet checkpoints, without pickle.

A checkpoint is a file people pass around, so the baselines (SVM, k-NN, random forest) are
stored with `skops <https://skops.readthedocs.io>`_, whose loader builds only the types it is
told to trust, as ``bytes`` inside the checkpoint dict (which itself loads with
``torch.load(weights_only=True)``).  :func:`load_sklearn` trusts skops' default set plus
:data:`TRUSTED_TYPES` (the Cython helper types the three baselines hold) and refuses anything
else with a one-line error naming the types.
"""

from __future__ import annotations

from typing import Any

__all__ = ["class_path", "dump_sklearn", "load_sklearn", "write_sklearn_checkpoint"]

FORMAT = "skops"

#: types beyond skops' defaults that the gearnet baselines contain (random-forest trees, k-NN
#: search trees and their distance metrics)
TRUSTED_TYPES = frozenset({
    "sklearn.tree._tree.Tree",
    "sklearn.neighbors._kd_tree.KDTree",
    "sklearn.neighbors._ball_tree.BallTree",
    "sklearn.metrics._dist_metrics.EuclideanDistance64",
    "sklearn.metrics._dist_metrics.ManhattanDistance64",
    "sklearn.metrics._dist_metrics.MinkowskiDistance64",
    "sklearn.metrics._dist_metrics.ChebyshevDistance64",
})


def class_path(obj: Any) -> str:
    """The full name ``module.QualName`` of the class of ``obj``.

    Parameters
    ----------
    obj : object
        Any object.

    Returns
    -------
    str
        The module and qualified name of ``type(obj)``.

    Examples
    --------
    >>> class_path(1.5)
    'builtins.float'
    """
    return f"{type(obj).__module__}.{type(obj).__qualname__}"


def dump_sklearn(estimator) -> dict[str, Any]:
    """``{"format", "class", "sklearn_version", "skops_version", "data": bytes}`` for a fitted estimator."""
    import sklearn
    import skops
    import skops.io as sio

    return {"format": FORMAT, "class": class_path(estimator), "sklearn_version": sklearn.__version__,
            "skops_version": skops.__version__, "data": sio.dumps(estimator)}


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def load_sklearn(entry: Any, source: str = "checkpoint"):
    """The estimator stored by :func:`dump_sklearn`; ``ValueError`` (one line) if it cannot be read."""
    if not isinstance(entry, dict) or entry.get("format") != FORMAT or not isinstance(entry.get("data"), bytes):
        raise ValueError(f"{source}: the 'sklearn' entry is not a skops-serialised model "
                         f"(expected {{'format': 'skops', 'data': bytes}})")
    import skops.io as sio

    name = entry.get("class", "scikit-learn model")
    try:
        untrusted = sio.get_untrusted_types(data=entry["data"])
    except Exception as exc:  # corrupt bytes: zip or schema errors of any kind
        raise ValueError(f"{source}: the {name} model cannot be read ({_one_line(exc)})") from None
    refused = sorted(set(untrusted) - TRUSTED_TYPES)
    if refused:
        raise ValueError(f"{source}: the {name} model holds types outside gearnet's allow-list: {refused}")
    try:
        estimator = sio.loads(entry["data"], trusted=list(untrusted))
    except Exception as exc:
        raise ValueError(f"{source}: the {name} model cannot be read ({_one_line(exc)})") from None
    return _check_loaded(estimator, name, source)


def _check_loaded(estimator, name: str, source: str):
    """The loaded estimator is the type the entry names and predicts: a model whose stored type
    was swapped for another trusted one loads, then fails on first use (AttributeError)."""
    import numpy as np

    got = class_path(estimator)
    if got != name:
        raise ValueError(f"{source}: the model is stored as a {got}, but the checkpoint says {name}: the "
                         "entry was altered; retrain or use another checkpoint")
    n = getattr(estimator, "n_features_in_", None)
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise ValueError(f"{source}: the {name} model is not fitted (no n_features_in_)")
    probe = np.zeros((1, int(n)))
    try:
        estimator.predict(probe)
        if hasattr(estimator, "predict_proba") and getattr(estimator, "probability", True):
            estimator.predict_proba(probe)
    except Exception as exc:  # noqa: BLE001 - any failure of a damaged model: one line
        raise ValueError(f"{source}: the {name} model does not work as stored ({_one_line(exc)}); retrain "
                         "or use another checkpoint") from None
    return estimator


def write_sklearn_checkpoint(path, estimator, metadata: dict[str, Any]) -> None:
    """``torch.save({"gearnet": {"sklearn": ..., **metadata}})`` to ``path``, via a temporary file in
    the same folder (an existing checkpoint is replaced only by a complete one)."""
    import torch

    from gearnet.utils.atomic import atomic_path

    payload = {"sklearn": dump_sklearn(estimator), **metadata, "output_mode": "classification",
               "class_codes": None}
    # the run folder's own checkpoint: replaced only by a complete one
    with atomic_path(path, overwrite=True, what="checkpoint") as tmp:
        torch.save({"gearnet": payload, "gearnet_format": 1}, tmp)
