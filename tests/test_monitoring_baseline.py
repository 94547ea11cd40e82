"""Baseline-referenced features (gearnet.monitoring.baseline) on synthetic histories whose change
is known, and the alarm metrics (gearnet.monitoring.alarms) on hand-worked tracks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gearnet.features.gear_metrics import GearSettings, tsa_components
from gearnet.features.tacho import pulse_tsa
from gearnet.monitoring.alarms import UnitTrack, alarm_summary, first_detection
from gearnet.monitoring.baseline import TSA_CHANGE_NAMES, baseline_referenced, inspection_tsa

L = 512
GEAR = GearSettings(teeth=19, samples_per_rev=L)


def _history(rng, n=40, b=10, sigma=1.0):
    """A healthy pattern (mesh harmonics) plus white noise of std ``sigma`` per angle sample."""
    ang = 2 * np.pi * np.arange(L) / L
    pattern = 20 * np.sin(19 * ang) + 5 * np.sin(38 * ang + 0.3)
    tsa = pattern + sigma * rng.standard_normal((n, L))
    feats = rng.standard_normal((n, 3))
    return tsa, feats


def test_a_healthy_history_reads_as_unchanged_and_a_known_change_as_its_energy():
    rng = np.random.default_rng(0)
    tsa, feats = _history(rng, n=400)
    out = baseline_referenced(feats, tsa, 10, GEAR)
    later = out[10:]
    # healthy: E[m2(t_k - tbar_B)] / v_B = 1 (the leave-one-out rescaling makes it unbiased)
    assert np.mean(later[:, 0]) == pytest.approx(1.0, abs=0.08)
    # Gaussian change: kurtosis-type ratio ~3
    assert np.median(later[:, 1]) == pytest.approx(3.0, abs=0.3)
    # add a change of known energy c^2 (a unit-power sinusoid at a non-mesh order times c):
    ang = 2 * np.pi * np.arange(L) / L
    c = 2.0
    changed = tsa.copy()
    changed[10:] += c * math.sqrt(2) * np.sin(7 * ang)
    out2 = baseline_referenced(feats, changed, 10, GEAR)
    expect = (1.0 + c**2) * (1 + 1 / 10) / (1 + 1 / 10)  # energy sigma^2 + c^2 over sigma^2
    assert np.mean(out2[10:, 0]) == pytest.approx(expect, rel=0.1)


def test_na4_star_freezes_the_baseline_variance():
    rng = np.random.default_rng(1)
    tsa, feats = _history(rng, n=14)
    # every baseline record has the same residual: the same TSA (no noise) -> m2(r_j) all equal
    tsa[:] = tsa[0]
    tsa[12] = 2 * tsa[0]  # twice the baseline: residual x 2 -> m4 x 16 over the frozen m2^2
    out = baseline_referenced(feats + np.arange(14)[:, None], tsa, 10, GEAR)
    _, res, dif = tsa_components(torch.from_numpy(tsa[:1]), GEAR)
    r = res.numpy()[0] - res.numpy()[0].mean()
    kurt = np.mean(r**4) / np.mean(r**2) ** 2
    i = TSA_CHANGE_NAMES.index("na4_star")
    assert out[12, i] == pytest.approx(16 * kurt, rel=1e-9)
    assert out[11, i] == pytest.approx(kurt, rel=1e-9)
    d = dif.numpy()[0] - dif.numpy()[0].mean()
    assert out[12, TSA_CHANGE_NAMES.index("fm4_star")] == pytest.approx(16 * np.mean(d**4) / np.mean(d**2) ** 2,
                                                                         rel=1e-9)


def test_z_scores_and_the_load_conditioned_baseline():
    rng = np.random.default_rng(2)
    n, b = 300, 12
    load = 70 * (1 + 0.1 * rng.uniform(-1, 1, n))
    feats = np.column_stack([3.0 + 0.5 * load + rng.standard_normal(n), rng.standard_normal(n)])
    ang = 2 * np.pi * np.arange(L) / L
    # the TSA's mesh response scales with load, as a gear's does
    tsa = (load[:, None] / 70) * 20 * np.sin(19 * ang) + 0.5 * rng.standard_normal((n, L))
    plain = baseline_referenced(feats, tsa, b, GEAR)
    cond = baseline_referenced(feats, tsa, b, GEAR, covariates=load[:, None])
    z = len(TSA_CHANGE_NAMES)  # the first z column
    # conditioned on load: the load-driven feature reads N(0, 1) (t with b - 2 df), the TSA unchanged
    assert np.std(cond[b:, z]) == pytest.approx(1.0, abs=0.25)
    assert np.mean(cond[b:, 0]) == pytest.approx(1.0, abs=0.15)
    assert np.mean(plain[b:, 0]) == pytest.approx(1.0, abs=0.3)
    # a change of energy 1 (noise energy 0.25 per sample): 1 + 1 / 0.25 = 5 conditioned; without
    # the covariate the baseline's change energy holds the load-driven mesh response too
    # ((20 x 0.1)^2 / 3 / 2 = 0.67), so the same change reads 1 + 1 / 0.92 ~ 2.1
    changed = tsa.copy()
    changed[b:] += math.sqrt(2) * np.sin(7 * ang)
    assert np.mean(baseline_referenced(feats, changed, b, GEAR, load[:, None])[b:, 0]) == pytest.approx(5, rel=0.15)
    assert np.mean(baseline_referenced(feats, changed, b, GEAR)[b:, 0]) < 3.0
    # a step of +3 noise sigmas on the load-driven feature: z ~ 3 conditioned, ~3 / 2.2 without
    # (the plain baseline's spread holds the load's spread, 0.5 x 70 x 0.1 / sqrt(3) = 2.0, too)
    stepped = feats.copy()
    stepped[60:, 0] += 3.0
    assert np.median(baseline_referenced(stepped, tsa, 60, GEAR, load[:, None])[60:, z]) == pytest.approx(3, abs=0.5)
    assert np.median(baseline_referenced(stepped, tsa, 60, GEAR)[60:, z]) < 2.0
    # a known step of +6 sigma on the second feature reads as z ~ 6 (a 60-record baseline: its
    # spread estimated within a few per cent)
    feats2 = feats.copy()
    feats2[60:, 1] += 6.0
    assert np.median(baseline_referenced(feats2, tsa, 60, GEAR, load[:, None])[60:, z + 1]) == pytest.approx(6, abs=0.6)
    with pytest.raises(ValueError, match="n_baseline"):
        baseline_referenced(feats, tsa, 3, GEAR, covariates=np.column_stack([load, load]))


def test_inspection_tsa_starts_at_the_pulse_whatever_the_recording_start():
    fs, f_rot = 51200.0, 20.0
    n = int(fs * 0.6)
    tsas = []
    for start in (0.0, 0.013, 0.031):  # recordings started at different shaft angles
        t = start + np.arange(n) / fs
        x = np.sin(2 * np.pi * 19 * f_rot * t) + 0.3 * np.sin(2 * np.pi * 3 * f_rot * t + 0.4)
        first = (np.ceil(start * f_rot) / f_rot) - start  # pulses at shaft angle 0 (t = k / f_rot)
        pulses = first + np.arange(-1, 14) / f_rot
        tsas.append(inspection_tsa(x[None], fs, [pulses], 4096)[0])
        # pulse_tsa alone starts at the first sample's angle: it differs between the recordings
        raw = pulse_tsa(torch.from_numpy(x[None, None]), fs, [pulses], 1, 4096, 12)[0, 0].numpy()
        if start:
            assert np.max(np.abs(raw - tsas[0])) > 0.1
    ang = 2 * np.pi * np.arange(4096) / 4096
    truth = np.sin(19 * ang) + 0.3 * np.sin(3 * ang + 0.4)
    for tsa in tsas:
        assert np.max(np.abs(tsa - truth)) < 5e-3


def test_alarm_summary_on_hand_worked_tracks():
    t = np.arange(6) * 0.1
    a = UnitTrack(0, "crack", t, np.array([0, 1, 0, 0, 1, 1], bool), np.array([1, 1, 1, 0, 0, 0], bool),
                  np.array([0, 0, 0, 0.3, 0.5, 0.8]), 0.55)
    b = UnitTrack(1, None, t, np.array([0, 0, 0, 0, 0, 1], bool), np.ones(6, bool), np.zeros(6), math.nan)
    c = UnitTrack(2, "wear", t, np.zeros(6, bool), np.array([1, 1, 0, 0, 0, 0], bool), np.linspace(0, 1, 6), 0.52)
    assert first_detection(a) == 4 and first_detection(c) is None
    s = alarm_summary([a, b, c])
    assert s["false_alarm_rate"] == pytest.approx(2 / 11)  # 1 + 1 false alarms on 3 + 6 + 2 healthy
    assert s["units_failed"] == 2 and s["units_alarmed_before_failure"] == 1
    assert s["detection_lead_h"] == pytest.approx(0.55 - 0.4)
    assert s["severity_at_alarm"] == {"crack": 0.5}
