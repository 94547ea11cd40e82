"""IndicatorDataset / compute_split_features over a signal store; standardiser; config."""

from __future__ import annotations

import logging
import os

import numpy as np
import pytest
import scipy.stats
import torch
from omegaconf import OmegaConf

from gearnet.features import (
    FeatureCache,
    IndicatorDataset,
    IndicatorSettings,
    InvalidSegmentError,
    Standardizer,
    compute_indicators,
    compute_split_features,
    rank_features,
    select_features,
)
from gearnet.store import SignalStore, SignalStoreWriter

CH = ["acc_x", "acc_y"]


def _make_store(path, n=24, samples=300, seed=0, bad=None, zero=None):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, 2, samples)).astype(np.float32)
    labels = np.arange(n) % 3
    x[:, 1] *= 1 + labels[:, None]  # acc_y std grows with the class
    if bad is not None:
        for seg, ch, value in bad:
            x[seg, ch, 5] = value
    if zero is not None:
        x[zero] = 0.0
    with SignalStoreWriter(path, fs_hz=10_000.0, class_names=["healthy", "crack", "broken"],
                           channel_names=CH, segment_samples=samples, overwrite=True) as w:
        w.append(x, label=labels, fault=[["healthy", "crack", "broken"][i] for i in labels],
                 run_id=np.arange(n) // 4)
    return x, labels


@pytest.fixture()
def store(tmp_path):
    x, labels = _make_store(tmp_path / "s.h5")
    return SignalStore(tmp_path / "s.h5"), x, labels


def test_split_features_match_direct_computation(store):
    s, x, _ = store
    idx = np.array([7, 2, 2, 19, 0])
    F = compute_split_features(s, idx, batch_size=2, cache=False)
    assert F.shape == (5, 2, 13) and F.dtype == np.float64
    # identical up to last-bit rounding of vectorised vs scalar elementwise kernels
    np.testing.assert_allclose(F, compute_indicators(torch.from_numpy(x[idx])).numpy(), rtol=1e-13)
    # an independent check of two entries
    assert F[0, 1, 4] == pytest.approx(scipy.stats.kurtosis(x[7, 1].astype(float), fisher=False), rel=1e-9)
    assert F[3, 0, 1] == pytest.approx(np.std(x[19, 0].astype(float), ddof=1), rel=1e-9)


def test_dataset_equals_batched_path_with_mask_and_scaler(store):
    s, _, labels = store
    train = np.arange(0, 24, 2)
    F_train = compute_split_features(s, train, cache=False)
    ranking = rank_features(F_train, labels[train], channels=s.channel_names)
    sel = select_features(ranking, k=4)
    scaler = Standardizer().fit(sel.apply(F_train))
    ds = IndicatorDataset(s, train, mask=sel, scaler=scaler)
    X, y = ds.full_batch(batch_size=5, cache=False)
    assert X.shape == (12, 4) and X.dtype == torch.float32 and y.dtype == torch.int64
    items = [ds[i] for i in range(len(ds))]
    # float32 outputs: equal, up to one float32 rounding step where the float64 values differ in the last bit
    torch.testing.assert_close(torch.stack([f for f, _ in items]), X, rtol=1.2e-7, atol=1e-12)
    assert [int(lbl) for _, lbl in items] == labels[train].tolist()
    expected = scaler.transform(sel.apply(F_train)).astype(np.float32)
    np.testing.assert_allclose(X.numpy(), expected, rtol=1.2e-7, atol=1e-12)
    # scaler fitted on all 26 candidates is applied before the mask: same numbers
    scaler_all = Standardizer().fit(F_train.reshape(12, -1))
    X_all, _ = IndicatorDataset(s, train, mask=sel, scaler=scaler_all).full_batch(cache=False)
    np.testing.assert_allclose(X_all.numpy(), expected, rtol=1e-6)


def test_dataloader_with_two_workers_matches(store):
    s, _, _ = store
    ds = IndicatorDataset(s, np.arange(24))
    X, y = ds.full_batch(cache=False)
    assert X.shape == (24, 26)
    loader = torch.utils.data.DataLoader(ds, batch_size=5, num_workers=2, shuffle=False)
    got = torch.cat([f for f, _ in loader])
    labels = torch.cat([lbl for _, lbl in loader])
    torch.testing.assert_close(got, X, rtol=1.2e-7, atol=0)
    torch.testing.assert_close(labels, y)


def test_label_override(store):
    s, _, labels = store
    merged = (labels > 0).astype(np.int64)  # detection: healthy vs faulty
    ds = IndicatorDataset(s, [0, 1, 2], labels=merged)
    assert [int(ds[i][1]) for i in range(3)] == [0, 1, 1]
    with pytest.raises(ValueError, match="one entry per store segment"):
        IndicatorDataset(s, [0, 1], labels=[0, 1])


def test_cache_hits_and_invalidation(tmp_path):
    path = tmp_path / "c.h5"
    _make_store(path, seed=1)
    cache = FeatureCache()
    s = SignalStore(path)
    a = compute_split_features(s, [1, 2, 3], cache=cache)
    b = compute_split_features(s, [1, 2, 3], cache=cache)
    assert cache.hits == 1 and cache.misses == 1
    np.testing.assert_array_equal(a, b)
    compute_split_features(s, [1, 2, 3], IndicatorSettings(entropy="histogram"), cache=cache)
    compute_split_features(s, [1, 2], cache=cache)
    assert cache.misses == 3
    a[:] = 0  # the cache hands out copies
    np.testing.assert_array_equal(compute_split_features(s, [1, 2, 3], cache=cache), b)
    s.close()
    x_new, _ = _make_store(path, seed=2)  # rewrite the file: new mtime
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    c = compute_split_features(SignalStore(path), [1, 2, 3], cache=cache)
    np.testing.assert_allclose(c, compute_indicators(torch.from_numpy(x_new[[1, 2, 3]])).numpy(), rtol=1e-13)


def test_nan_inf_raise_names_store_segment_channel(tmp_path):
    path = tmp_path / "bad.h5"
    _make_store(path, bad=[(5, 1, np.nan), (9, 0, np.inf)])
    s = SignalStore(path)
    with pytest.raises(InvalidSegmentError, match=r"bad\.h5: segment 5, channel 1 \('acc_y'\) contains NaN or inf"):
        compute_split_features(s, np.arange(24), cache=False)
    ds = IndicatorDataset(s, [4, 9])
    ds[0]
    with pytest.raises(InvalidSegmentError, match=r"segment 9, channel 0 \('acc_x'\)"):
        ds[1]


def test_nan_inf_drop_logs_count(tmp_path, caplog):
    path = tmp_path / "bad.h5"
    x, labels = _make_store(path, bad=[(5, 1, np.nan), (9, 0, -np.inf)])
    s = SignalStore(path)
    with caplog.at_level(logging.WARNING):
        F, kept = compute_split_features(s, np.arange(24), on_invalid="drop", cache=False, return_kept=True)
    assert "dropped 2 of 24" in caplog.text
    assert kept.tolist() == [i for i in range(24) if i not in (5, 9)]
    np.testing.assert_allclose(F, compute_indicators(torch.from_numpy(x[kept])).numpy(), rtol=1e-13)
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        ds = IndicatorDataset(s, np.arange(12), on_invalid="drop")
    assert "dropped 2 of 12" in caplog.text and len(ds) == 10
    X, y = ds.full_batch(cache=False)
    assert torch.isfinite(X).all() and y.tolist() == labels[[i for i in range(12) if i not in (5, 9)]].tolist()


def test_all_zero_segment_is_finite(tmp_path):
    path = tmp_path / "z.h5"
    _make_store(path, zero=3)
    F = compute_split_features(SignalStore(path), [3], cache=False)
    assert np.isfinite(F).all()
    np.testing.assert_array_equal(F[0, 0], [0, 0, 0, 0, 0, 1, np.log(300), 1, 0, 1, 1, 0, 0])


def test_standardizer():
    rng = np.random.default_rng(0)
    F = rng.standard_normal((50, 4)) * [1, 2, 3, 0] + [0, 1, 2, 7]
    sc = Standardizer().fit(F)
    Z = sc.transform(F)
    np.testing.assert_allclose(Z[:, :3].mean(0), 0, atol=1e-12)
    np.testing.assert_allclose(Z[:, :3].std(0), 1, rtol=1e-12)
    assert sc.scale_[3] == 1.0 and np.all(Z[:, 3] == 0)  # constant feature: scale 1, never NaN
    np.testing.assert_allclose(sc.transform(torch.from_numpy(F)).numpy(), Z)
    sc2 = Standardizer.from_state_dict(sc.state_dict())
    np.testing.assert_array_equal(sc2.transform(F), Z)
    with pytest.raises(ValueError, match="not fitted"):
        Standardizer().transform(F)
    with pytest.raises(ValueError, match="fitted on"):
        sc.transform(F[:, :3])
    with pytest.raises(ValueError, match="NaN or inf"):
        Standardizer().fit(np.array([[1.0], [np.nan]]))


def test_bad_arguments(store):
    s, _, _ = store
    with pytest.raises(ValueError, match=r"on_invalid must be one of \['raise', 'drop'\]"):
        compute_split_features(s, [0], on_invalid="skip")
    with pytest.raises(ValueError, match=r"indices must be in \[0, 23\]"):
        compute_split_features(s, [0, 24])
    with pytest.raises(ValueError, match=r"mask must have shape \[2, 13\]"):
        IndicatorDataset(s, [0], mask=np.ones((1, 13), bool))
    with pytest.raises(ValueError, match="scaler was fitted on 3 features"):
        IndicatorDataset(s, [0], scaler=Standardizer().fit(np.zeros((2, 3))))


def test_config_file_builds_settings(repo_root):
    cfg = OmegaConf.load(repo_root / "configs" / "features" / "default.yaml")
    assert cfg.k == 3 and cfg.criterion == "pairwise" and cfg.names is None and cfg.channels is None
    assert cfg.on_invalid == "raise" and cfg.cache is True
    s = IndicatorSettings.from_mapping(OmegaConf.to_container(cfg.variants))
    assert s == IndicatorSettings()
