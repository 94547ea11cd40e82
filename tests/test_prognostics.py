"""Prognostic metrics (gearnet.monitoring.prognostics) against hand-worked cases.

Every expected value below is worked by hand from the definitions of Saxena et al. (2008-2010)
and the PHM08 challenge (d = -13 costs e - 1, d = 10 costs e - 1), or computed with plain numpy.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gearnet.monitoring.prognostics import (
    UnitPrediction,
    alpha_lambda,
    phm08_score,
    prognostic_horizon_h,
    prognostic_summary,
    relative_accuracy,
    rul_rmse_h,
)

E = math.e


# ---------------------------------------------------------------- PHM08 score, RMSE, RA


def test_phm08_hand_worked_branches():
    # d = pred - true: -13 (early) costs e^1 - 1, +10 (late) costs e^1 - 1, 0 costs 0
    assert phm08_score([87.0], [100.0]) == pytest.approx(E - 1, rel=1e-15)
    assert phm08_score([110.0], [100.0]) == pytest.approx(E - 1, rel=1e-15)
    assert phm08_score([100.0], [100.0]) == 0.0
    # d = -26 -> e^2 - 1; d = 20 -> e^2 - 1
    assert phm08_score([74.0], [100.0]) == pytest.approx(E**2 - 1, rel=1e-15)
    assert phm08_score([120.0], [100.0]) == pytest.approx(E**2 - 1, rel=1e-15)


def test_phm08_is_a_sum_and_mean_divides_by_n():
    pred, true = [87.0, 110.0, 50.0], [100.0, 100.0, 50.0]
    assert phm08_score(pred, true) == pytest.approx(2 * (E - 1), rel=1e-15)
    assert phm08_score(pred, true, mean=True) == pytest.approx(2 * (E - 1) / 3, rel=1e-15)


def test_phm08_late_costs_more_than_early():
    # |d| = 5: late e^0.5 - 1 = 0.6487..., early e^(5/13) - 1 = 0.46905...
    late, early = phm08_score([105.0], [100.0]), phm08_score([95.0], [100.0])
    assert late == pytest.approx(0.6487212707001282, rel=1e-12)
    assert early == pytest.approx(math.exp(5 / 13) - 1, rel=1e-15)
    assert late > early


def test_rmse_against_numpy():
    rng = np.random.default_rng(3)
    true = rng.uniform(0, 200, 50)
    pred = true + rng.normal(0, 7, 50)
    assert rul_rmse_h(pred, true) == pytest.approx(np.linalg.norm(pred - true) / np.sqrt(50), rel=1e-13)
    assert rul_rmse_h([3.0, 7.0], [0.0, 3.0]) == pytest.approx(math.sqrt((9 + 16) / 2), rel=1e-15)


def test_relative_accuracy_hand_worked():
    assert relative_accuracy(40.0, 50.0) == pytest.approx(0.8, rel=1e-15)
    assert relative_accuracy(60.0, 50.0) == pytest.approx(0.8, rel=1e-15)
    assert isinstance(relative_accuracy(50.0, 50.0), float)
    np.testing.assert_allclose(relative_accuracy([0.0, 150.0, 25.0], [100.0, 100.0, 100.0]), [0.0, 0.5, 0.25])


# ---------------------------------------------------------------- alpha-lambda


def _unit_0_to_100(row_draws: dict[int, list[float]], n_draws: int = 4):
    """Predictions at 0, 10, .., 90 h of a unit failing at 100 h; perfect except the rows given."""
    t = np.arange(0.0, 100.0, 10.0)
    true = 100.0 - t
    draws = np.repeat(true[:, None], n_draws, axis=1)
    for i, d in row_draws.items():
        draws[i] = d
    return t, true, draws


@pytest.mark.parametrize("low, expected", [(40.001, True), (40.0, True), (39.999, False)])
def test_alpha_lambda_flips_at_lower_cone_edge(low, expected):
    # lam = 0.5 -> t_lambda = 50 h, row 5, r* = 50, cone [40, 60]; half the draws at `low`,
    # half far outside: the mass is 0.5 (>= beta) only if `low` is inside
    t, true, draws = _unit_0_to_100({5: [low, low, 500.0, 500.0]})
    assert alpha_lambda(t, true, draws, alpha=0.2, lam=0.5, beta=0.5) is expected


@pytest.mark.parametrize("high, expected", [(59.999, True), (60.0, True), (60.001, False)])
def test_alpha_lambda_flips_at_upper_cone_edge(high, expected):
    t, true, draws = _unit_0_to_100({5: [high, high, -5.0, -5.0]})
    assert alpha_lambda(t, true, draws, alpha=0.2, lam=0.5, beta=0.5) is expected


def test_alpha_lambda_beta_threshold():
    # 3 of 4 draws inside the cone [40, 60]: true for beta = 0.75, false for beta = 0.76
    t, true, draws = _unit_0_to_100({5: [45.0, 50.0, 55.0, 61.0]})
    assert alpha_lambda(t, true, draws, beta=0.75)
    assert not alpha_lambda(t, true, draws, beta=0.76)


def test_alpha_lambda_uses_last_prediction_at_or_before_t_lambda():
    # t_P = 20, t_EoL = 100: t_lambda = 20 + 0.5 * 80 = 60 h.  Predictions at 20, 45, 58, 63 h:
    # the one judged is at 58 h, r* = 42, cone [33.6, 50.4]
    t = np.array([20.0, 45.0, 58.0, 63.0])
    true = 100.0 - t
    good_58 = np.array([[80.0], [55.0], [50.0], [99.0]])  # 58 h inside, 63 h outside
    good_63 = np.array([[80.0], [55.0], [51.0], [37.0]])  # 58 h outside, 63 h inside
    assert alpha_lambda(t, true, good_58, lam=0.5)
    assert not alpha_lambda(t, true, good_63, lam=0.5)
    # a prediction exactly at t_lambda is the one judged: lam = 0.5375 -> t_lambda = 63 h
    assert alpha_lambda(t, true, good_63, lam=0.5375)
    # the cone is centred on r* at the prediction's own time (58 h -> 42), not at t_lambda (40):
    # 33.0 is inside (1 +- 0.2) * 40 = [32, 48] but outside [33.6, 50.4]
    assert not alpha_lambda(t, true, np.array([[80.0], [55.0], [33.0], [37.0]]), lam=0.5)


def test_alpha_lambda_point_predictions_1d():
    t, true, _ = _unit_0_to_100({})
    pred = true * 1.1  # 10 % late everywhere: inside alpha = 0.2, outside alpha = 0.05
    assert alpha_lambda(t, true, pred, alpha=0.2)
    assert not alpha_lambda(t, true, pred, alpha=0.05)


# ---------------------------------------------------------------- prognostic horizon


def test_horizon_hand_worked_must_stay_inside():
    # t_EoL = 100 h, alpha = 0.2: band r* +- 20 h.  r* = 100, 80, 60, 40, 20 at t = 0 .. 80;
    # errors +30 (out), +15 (in), +25 (out), +15 (in), +10 (in): the predictions enter the band
    # for good at t = 60 h, so PH = 100 - 60 = 40 h (entering first at 20 h does not count)
    t = np.array([0.0, 20.0, 40.0, 60.0, 80.0])
    true = 100.0 - t
    pred = true + np.array([30.0, 15.0, 25.0, 15.0, 10.0])
    assert prognostic_horizon_h(t, true, pred, alpha=0.2) == pytest.approx(40.0, abs=1e-12)
    # alpha = 0.3 (band +- 30 h, edges inside): every prediction is in -> PH = 100 h
    assert prognostic_horizon_h(t, true, pred, alpha=0.3) == pytest.approx(100.0, abs=1e-12)
    # the last prediction out of the band: no horizon
    pred_bad_end = pred.copy()
    pred_bad_end[-1] = true[-1] + 21.0
    assert prognostic_horizon_h(t, true, pred_bad_end, alpha=0.2) == 0.0


def test_horizon_with_draw_mass():
    # band +- 20 h; row 1 has 1 of 2 draws inside (mass 0.5): in for beta = 0.5, out for beta = 0.6
    t = np.array([0.0, 20.0, 40.0])
    true = 100.0 - t
    draws = np.array([[150.0, 150.0], [80.0, 200.0], [60.0, 60.0]])
    assert prognostic_horizon_h(t, true, draws, beta=0.5) == pytest.approx(80.0, abs=1e-12)
    assert prognostic_horizon_h(t, true, draws, beta=0.6) == pytest.approx(60.0, abs=1e-12)


def test_perfect_predictor():
    t = np.array([12.0, 30.0, 47.5, 70.0, 88.0, 99.0])
    true = 120.0 - t
    draws = np.repeat(true[:, None], 7, axis=1)
    assert prognostic_horizon_h(t, true, draws) == pytest.approx(120.0 - 12.0, abs=1e-12)
    for lam in (0.0, 0.25, 0.5, 0.75, 1.0):
        assert alpha_lambda(t, true, draws, lam=lam, alpha=0.01, beta=1.0)


# ---------------------------------------------------------------- summary


def _summary_units():
    a = UnitPrediction(np.array([0.0, 50.0]), np.array([100.0, 50.0]), np.array([[100.0], [50.0]]))
    b_t = np.array([0.0, 40.0, 80.0])
    b_point = np.array([130.0, 66.0, 30.0])
    b = UnitPrediction(b_t, 100.0 - b_t, np.stack([b_point - 1.0, b_point, b_point + 5.0], axis=1))
    c = UnitPrediction(np.empty(0), np.empty(0), np.empty((0, 3)))
    return [a, b, c]


def test_summary_hand_worked():
    # A: perfect, PH = 100, alpha-lambda true everywhere, RA_0.5 = 1.
    # B: r* = 100, 60, 20, medians 130, 66, 30 (draws median-1, median, median+5).
    #    lam 0.25 -> t = 25 -> row 0, cone [80, 120]: false; lam 0.5 / 0.75 -> row 1, cone [48, 72]: true.
    #    band +- 20: row 0 out, rows 1 and 2 in -> PH = 60.  RA_0.5 = 1 - 6 / 60 = 0.9.
    # C: no prediction: alpha-lambda false, PH = 0.
    s = prognostic_summary(_summary_units())
    assert set(s) == {"rul_rmse_h", "alpha_lambda", "alpha_lambda_by_lambda", "phm08_score",
                      "prognostic_horizon_h", "relative_accuracy_0.5", "n_units", "n_predictions"}
    assert s["n_units"] == 3 and s["n_predictions"] == 5
    assert s["alpha_lambda"] == pytest.approx(2 / 3)
    assert s["alpha_lambda_by_lambda"] == pytest.approx({"0.25": 1 / 3, "0.5": 2 / 3, "0.75": 2 / 3})
    assert s["prognostic_horizon_h"] == pytest.approx(60.0)
    assert s["relative_accuracy_0.5"] == pytest.approx(0.95)
    assert s["rul_rmse_h"] == pytest.approx(math.sqrt((30**2 + 6**2 + 10**2) / 5))
    assert s["phm08_score"] == pytest.approx(((E**3 - 1) + (E**0.6 - 1) + (E - 1)) / 5)
    json.loads(json.dumps(s))  # JSON-ready: plain Python numbers


def test_summary_accepts_dicts_like_dataclasses():
    units = _summary_units()
    as_dicts = [{"times_h": u.times_h, "rul_true_h": u.rul_true_h, "rul_draws_h": u.rul_draws_h} for u in units]
    assert prognostic_summary(as_dicts) == prognostic_summary(units)


def test_summary_with_no_prediction_at_all():
    s = prognostic_summary([{"times_h": [], "rul_true_h": [], "rul_draws_h": []}])
    assert s["n_units"] == 1 and s["n_predictions"] == 0
    assert s["alpha_lambda"] == 0.0 and s["prognostic_horizon_h"] == 0.0
    assert s["rul_rmse_h"] is None and s["phm08_score"] is None and s["relative_accuracy_0.5"] is None


# ---------------------------------------------------------------- bad input


def test_bad_point_inputs():
    with pytest.raises(ValueError, match=r"rul_pred_h has shape \(2,\) and rul_true_h \(3,\)"):
        phm08_score([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"rul_true_h holds a negative value \(-1\.0\)"):
        rul_rmse_h([1.0, 2.0], [1.0, -1.0])
    with pytest.raises(ValueError, match="rul_pred_h is empty"):
        rul_rmse_h([], [])
    with pytest.raises(ValueError, match="rul_pred_h holds a non-finite value"):
        phm08_score([np.nan], [1.0])
    with pytest.raises(ValueError, match="rul_true_h holds 0"):
        relative_accuracy([1.0], [0.0])


def test_bad_unit_inputs():
    t, true, draws = _unit_0_to_100({})
    with pytest.raises(ValueError, match=r"rul_draws_h has shape \(9, 4\); expected \[n_times, n_draws\]"):
        alpha_lambda(t, true, draws[:-1])
    with pytest.raises(ValueError, match=r"rul_true_h has shape \(9,\) and times_h \(10,\)"):
        prognostic_horizon_h(t, true[:-1], draws)
    with pytest.raises(ValueError, match="rul_true_h holds a negative value"):
        alpha_lambda(t, true - 95.0, draws)
    with pytest.raises(ValueError, match="times_h is empty"):
        alpha_lambda([], [], np.empty((0, 1)))
    with pytest.raises(ValueError, match="times_h is not strictly increasing"):
        alpha_lambda(t[::-1], true[::-1], draws)
    with pytest.raises(ValueError, match="times_h \\+ rul_true_h is not one end of life"):
        alpha_lambda(t, true * 1.0001, draws)
    with pytest.raises(ValueError, match="rul_draws_h holds NaN"):
        prognostic_horizon_h(t, true, np.full_like(draws, np.nan))
    with pytest.raises(ValueError, match=r"alpha=0\.0; expected a number in \(0, 1\]"):
        alpha_lambda(t, true, draws, alpha=0.0)
    with pytest.raises(ValueError, match=r"lam=1\.5; expected a number in \[0, 1\]"):
        alpha_lambda(t, true, draws, lam=1.5)
    with pytest.raises(ValueError, match=r"beta=0; expected a number in \(0, 1\]"):
        prognostic_horizon_h(t, true, draws, beta=0)


def test_bad_summary_inputs():
    with pytest.raises(ValueError, match="units is empty"):
        prognostic_summary([])
    with pytest.raises(ValueError, match=r"units\[0\] lacks the key\(s\) \['rul_draws_h'\]"):
        prognostic_summary([{"times_h": [0.0], "rul_true_h": [1.0]}])
    with pytest.raises(ValueError, match=r"units\[1\]: rul_true_h holds a negative value"):
        prognostic_summary([_summary_units()[0], {"times_h": [0.0], "rul_true_h": [-1.0], "rul_draws_h": [1.0]}])
    with pytest.raises(ValueError, match=r"units\[0\]: the median of rul_draws_h\[0\] is inf"):
        prognostic_summary([{"times_h": [0.0], "rul_true_h": [10.0], "rul_draws_h": [[np.inf, np.inf, 1.0]]}])
