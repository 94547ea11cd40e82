"""Time-domain indicators, Fisher feature selection and the torch Dataset over the signal store.

Typical use (what ``train.py`` does)::

    from gearnet.features import (IndicatorSettings, compute_split_features, rank_features,
                                  select_features, Standardizer)
    settings = IndicatorSettings.from_mapping(cfg.features.variants)
    F_train = compute_split_features(store, train_idx, settings)       # [n, C, 13] float64
    F_test = compute_split_features(store, test_idx, settings)
    ranking = rank_features(F_train, y_train, channels=store.channel_names,
                            criterion=cfg.features.criterion)          # training split only
    sel = select_features(ranking, k=cfg.features.k, names=cfg.features.names,
                          channels=cfg.features.channels)
    scaler = Standardizer().fit(sel.apply(F_train))
    X_train, X_test = scaler.transform(sel.apply(F_train)), scaler.transform(sel.apply(F_test))

``features.set=gear|all`` adds the TSA gear metrics (``GEAR_METRICS``, :mod:`gearnet.features.angle`,
:mod:`gearnet.features.gear_metrics`, :mod:`gearnet.features.feature_sets`): pass
``feature_set=..., gear=GearSettings(...), shaft_hz=...`` to :func:`compute_split_features`.

See ``docs/features.md`` for every formula and policy.
"""

from gearnet.features.dataset import (
    FeatureCache,
    IndicatorDataset,
    InvalidSegmentError,
    compute_split_features,
)
from gearnet.features.feature_sets import FEATURE_SETS, compute_feature_set, feature_names
from gearnet.features.fisher import FisherRanking, fisher_scores, plot_ranking, rank_features
from gearnet.features.gear_metrics import GEAR_METRICS, GearSettings, compute_gear_metrics
from gearnet.features.indicators import (
    INDICATORS,
    IndicatorSettings,
    compute_indicators,
)
from gearnet.features.selection import FeatureSelection, select_features
from gearnet.features.standardize import Standardizer

__all__ = [
    "FEATURE_SETS",
    "GEAR_METRICS",
    "INDICATORS",
    "GearSettings",
    "compute_feature_set",
    "compute_gear_metrics",
    "feature_names",
    "FeatureCache",
    "FeatureSelection",
    "FisherRanking",
    "IndicatorDataset",
    "IndicatorSettings",
    "InvalidSegmentError",
    "Standardizer",
    "compute_indicators",
    "compute_split_features",
    "fisher_scores",
    "plot_ranking",
    "rank_features",
    "select_features",
]
