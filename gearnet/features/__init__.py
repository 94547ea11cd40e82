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

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "FeatureCache": "gearnet.features.dataset",
    "IndicatorDataset": "gearnet.features.dataset",
    "InvalidSegmentError": "gearnet.features.dataset",
    "compute_split_features": "gearnet.features.dataset",
    "FEATURE_SETS": "gearnet.features.feature_sets",
    "compute_feature_set": "gearnet.features.feature_sets",
    "feature_names": "gearnet.features.feature_sets",
    "FisherRanking": "gearnet.features.fisher",
    "fisher_scores": "gearnet.features.fisher",
    "plot_ranking": "gearnet.features.fisher",
    "rank_features": "gearnet.features.fisher",
    "GEAR_METRICS": "gearnet.features.gear_metrics",
    "GearSettings": "gearnet.features.gear_metrics",
    "compute_gear_metrics": "gearnet.features.gear_metrics",
    "INDICATORS": "gearnet.features.indicators",
    "compute_indicators": "gearnet.features.indicators",
    "IndicatorSettings": "gearnet.features.indicator_settings",
    "FeatureSelection": "gearnet.features.selection",
    "select_features": "gearnet.features.selection",
    "Standardizer": "gearnet.features.standardize",
    "FeatureScaler": "gearnet.features.standardize",
    "training_feature_stats": "gearnet.features.standardize",
    "resample_to_angle": "gearnet.features.angle",
    "synchronous_average": "gearnet.features.angle",
    "estimate_shaft_hz": "gearnet.features.angle",
    "pulse_tsa": "gearnet.features.tacho",
    "INPUT_KINDS": "gearnet.features.signal_inputs",
    "compute_inputs": "gearnet.features.signal_inputs",
    "InputTransform": "gearnet.features.signal_inputs",
}

__all__ = [
    "FeatureCache", "IndicatorDataset", "InvalidSegmentError", "compute_split_features", "FEATURE_SETS",
    "compute_feature_set", "feature_names", "FisherRanking", "fisher_scores", "plot_ranking", "rank_features",
    "GEAR_METRICS", "GearSettings", "compute_gear_metrics", "INDICATORS", "compute_indicators",
    "IndicatorSettings", "FeatureSelection", "select_features", "Standardizer", "FeatureScaler",
    "training_feature_stats", "resample_to_angle", "synchronous_average", "estimate_shaft_hz", "pulse_tsa",
    "INPUT_KINDS", "compute_inputs", "InputTransform",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
