"""The six-class diagnosis of the detectability study (configs/detectability.yaml) at one load, with
the confusion matrix and the Fisher top k chosen in each split kept: what the study's
``diagnosis.md`` summarises as one accuracy.

Usage::

    python scripts/detectability_confusion.py LOAD_NM [OVERRIDE ...]
    python scripts/detectability_confusion.py 139.2 data.iso_grade=null   # docs/results.md block 3d

It runs the study's own steps (:func:`gearnet.studies.detectability.simulate_cell`, the noise of
``study.diagnosis.snr_db``, :func:`~gearnet.studies.detectability.features_all`, the grouped
splits and :func:`~gearnet.studies.detectability.fit_predict` on the Fisher top
``study.diagnosis.k`` of ``all``), so its accuracy equals the study's for the same settings, and
prints the summed confusion matrix (rows: true class, columns: predicted) and the feature sets
chosen, with their counts.
"""

from __future__ import annotations

import collections
import pathlib
import sys
import tempfile

import numpy as np


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[4], file=sys.stderr)
        return 2
    from sklearn.metrics import confusion_matrix

    from gearnet.config import compose, plain
    from gearnet.features.gear_metrics import GearSettings
    from gearnet.studies import detectability as study

    load = float(argv[0])
    overrides = [f"data.load_nm={load}", "study.progress=false", *argv[1:]]
    cfg = study.DetectabilitySettings.from_mapping(plain(compose(overrides, config_name="detectability")))
    classes = {k: dict(v or {}) for k, v in cfg.data["classes"].items()}
    diag = cfg.diagnosis
    with tempfile.TemporaryDirectory() as tmp:
        x, y, runs, units, angle = study.simulate_cell(cfg, classes, int(diag["segments_per_class"]),
                                                       pathlib.Path(tmp))
    xn = study.add_measurement_noise(x, y == 0, diag["snr_db"], seed=cfg.seed * 1000 + 999)
    features = study.features_all(xn, float(cfg.data["fs_hz"]), angle, GearSettings.from_mapping(cfg.gear))
    cols, names = study.set_columns("all")
    groups, what = study.split_groups(cfg.data.get("protocol"), runs, units)
    n = len(classes)
    total = np.zeros((n, n), dtype=int)
    chosen: collections.Counter = collections.Counter()
    for train, test in study.grouped_splits(y, groups, cfg.repeats, cfg.n_folds, cfg.seed, what):
        pred, selected = study.fit_predict(features[:, cols], y, train, test, names, int(diag["k"]), cfg.classifier)
        chosen[", ".join(selected)] += 1
        total += confusion_matrix(y[test], pred, labels=range(n))
    print(f"{load:g} N m, {' '.join(argv[1:]) or 'default gears'}: six-class accuracy "
          f"{np.trace(total) / total.sum():.4f} over {cfg.repeats} splits ({diag['snr_db']} dB, `all`, "
          f"Fisher top {diag['k']})")
    print("true \\ predicted: " + ", ".join(classes))
    for name, row in zip(classes, total, strict=True):
        print(f"{name:>8s} " + " ".join(f"{v:4d}" for v in row))
    for feats, count in chosen.most_common():
        print(f"{count} split(s): {feats}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
