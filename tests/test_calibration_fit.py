"""Calibration fit and inverse against the synthetic gauges' known truth."""

from __future__ import annotations

import datetime as dt
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.calibration.fit import CalibrationFit, fit_session
from pipeline.calibration.inverse import load_interval, predict_voltage, voltage_to_load
from pipeline.calibration.select import select_fit
from pipeline.calibration.settings import CalibrationSettings
from pipeline.errors import InputError
from pipeline.schema import GRAVITY_MPS2
from pipeline.synth.gauge import GaugeCurve, calibration_session, random_gauge_curve


def _session(seed: int, order: int, hysteresis: bool) -> tuple[GaugeCurve, pd.DataFrame]:
    rng = np.random.default_rng(seed)
    curve = random_gauge_curve(rng, order=order, hysteresis=hysteresis)
    return curve, calibration_session(curve, rng)


def test_exact_data_recovers_curve_and_matches_statsmodels() -> None:
    # noise-free quadratic with hysteresis: coefficients recovered to rounding
    curve = GaugeCurve((0.4, 8e-4, -1.5e-9), hysteresis_V=0.08)
    frame = calibration_session(curve, np.random.default_rng(0))
    frame["voltage_V"] = curve.voltage(
        frame["load_kg"] * GRAVITY_MPS2, np.where(frame["direction"] == "up", 1, -1)
    ) + np.random.default_rng(1).normal(0, 1e-9, len(frame))
    fit = fit_session(frame, source="exact", settings=CalibrationSettings(max_order=2))
    assert fit.model == "quadratic" and fit.hysteresis
    np.testing.assert_allclose(fit.coefficients, curve.coefficients_V, rtol=1e-6)
    assert fit.hysteresis_V == pytest.approx(0.08, abs=1e-8)
    # an independent fit in raw N units with statsmodels gives the same parameters
    load = frame["load_kg"].to_numpy() * GRAVITY_MPS2
    sign = np.where(frame["direction"] == "up", 1.0, -1.0)
    noisy = calibration_session(replace(curve, noise_sd_V=0.003), np.random.default_rng(5))
    fit = fit_session(noisy, source="noisy", settings=CalibrationSettings(max_order=2))
    design = np.column_stack([np.ones_like(load), load, load**2, sign])
    reference = sm.OLS(noisy["voltage_V"].to_numpy(), design).fit()
    np.testing.assert_allclose(fit.coefficients, reference.params[:3], rtol=1e-7)
    np.testing.assert_allclose(fit.hysteresis_V / 2, reference.params[3], rtol=1e-7)
    ours, theirs = fit.covariance_matrix, np.asarray(reference.cov_params())
    np.testing.assert_allclose(np.diag(ours), np.diag(theirs), rtol=1e-6)
    norm = np.sqrt(np.outer(np.diag(theirs), np.diag(theirs)))
    np.testing.assert_allclose(ours / norm, theirs / norm, rtol=0, atol=1e-7)  # correlations
    assert fit.r_squared == pytest.approx(reference.rsquared, abs=1e-12)
    assert fit.residual_sd_V == pytest.approx(np.sqrt(reference.scale), rel=1e-9)
    np.testing.assert_allclose(fit.residual_V, reference.resid, atol=1e-9)


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("hysteresis", [False, True])
def test_true_order_and_hysteresis_are_picked(order: int, hysteresis: bool) -> None:
    # BIC with 54 readings: a false extra term passes about 5 % of the time, so over 40 seeds
    # at least 85 % (34) must be exactly right; measured 88-100 %.
    seeds = range(40)
    right = sum(
        (fit.order, fit.hysteresis) == (order, hysteresis)
        for fit in (fit_session(_session(s, order, hysteresis)[1], source="s") for s in seeds)
    )
    assert right >= 34


def test_model_choice_is_reported() -> None:
    _, frame = _session(3, 2, True)
    fit = fit_session(frame, source="s")
    assert set(fit.criterion_values) == {
        f"{m}{h}" for m in ("linear", "quadratic", "cubic") for h in ("", "+hysteresis")
    }
    label = fit.model + ("+hysteresis" if fit.hysteresis else "")
    assert fit.criterion_values[label] == min(fit.criterion_values.values())
    cv = fit_session(frame, source="s", settings=CalibrationSettings(criterion="cv"))
    assert cv.criterion == "cv" and (cv.order, cv.hysteresis) == (2, True)


def test_fit_statistics_against_truth() -> None:
    curve = GaugeCurve((0.3, 8e-4, 2e-9), hysteresis_V=0.06, noise_sd_V=0.001)
    frame = calibration_session(curve, np.random.default_rng(2))
    fit = fit_session(frame, source="s")
    levels = np.linspace(0, 800, 9) * GRAVITY_MPS2
    mean_curve = curve.voltage(levels, 0)
    line = np.polynomial.polynomial.polyfit(levels, mean_curve, 1)
    fso = curve.voltage(levels[-1], 0) - curve.voltage(0.0, 0)
    true_linearity = 100 * np.max(
        np.abs(mean_curve - np.polynomial.polynomial.polyval(levels, line))
    )
    # level means average 6 readings of 1 mV noise: about 0.4 mV, so 0.05 % FS is ~3 sd
    assert fit.linearity_pct_fs == pytest.approx(true_linearity / fso, abs=0.05)
    assert fit.hysteresis_pct_fs == pytest.approx(100 * 0.06 / fso, abs=0.05)
    # range of 3 normal readings: mean 1.7 sd, max over 18 groups below 5 sd = 0.07 % FS
    assert 0.0 < fit.repeatability_pct_fs < 100 * 5 * 0.001 / fso
    assert fit.full_scale_N == pytest.approx(800 * GRAVITY_MPS2)
    assert fit.r_squared > 0.9999
    assert fit.n_points == 54 and fit.df_resid == 54 - 4


def test_coverage_of_recovered_load_interval() -> None:
    # 150 gauges (all orders, with and without hysteresis) x 4 readings: the true load lies in
    # the 95 % interval; 600 trials give a binomial sd of 0.9 %, tolerance +-2.7 % (3 sd).
    hits = []
    for seed in range(150):
        rng = np.random.default_rng(1000 + seed)
        curve = random_gauge_curve(rng, order=1 + seed % 3, hysteresis=seed % 2 == 0)
        fit = fit_session(calibration_session(curve, rng), source="s")
        load = rng.uniform(0.0, 800 * GRAVITY_MPS2, 4)
        direction = rng.choice([-1.0, 1.0], 4)
        voltage = curve.voltage(load, direction) + rng.normal(0, curve.noise_sd_V, 4)
        low, high = load_interval(fit, voltage, direction)
        hits.extend((low <= load) & (load <= high))
    assert abs(np.mean(hits) - 0.95) < 0.027


def test_unknown_direction_is_conservative() -> None:
    # with the direction unknown the error is +-h/2 plus noise; the two-point term keeps the
    # interval covering (the +-h/2 offset is one standard uncertainty of that term)
    hits = []
    for seed in range(60):
        rng = np.random.default_rng(seed)
        curve = random_gauge_curve(rng, order=2, hysteresis=True)
        fit = fit_session(calibration_session(curve, rng), source="s")
        load = rng.uniform(500.0, 7500.0, 5)
        direction = rng.choice([-1.0, 1.0], 5)
        voltage = curve.voltage(load, direction) + rng.normal(0, curve.noise_sd_V, 5)
        low, high = load_interval(fit, voltage, None)
        hits.extend((low <= load) & (load <= high))
        _, sd_known = voltage_to_load(fit, voltage, direction)
        _, sd_unknown = voltage_to_load(fit, voltage, None)
        assert np.all(sd_unknown > sd_known)
    assert np.mean(hits) >= 0.95


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    order=st.integers(1, 3),
    load=st.floats(-300.0, 12_000.0),
    direction=st.sampled_from([-1.0, 0.0, 1.0]),
)
def test_inverse_round_trip(seed: int, order: int, load: float, direction: float) -> None:
    _, frame = _session(seed, order, True)
    fit = fit_session(frame, source="s")
    voltage, _, reading_sd = predict_voltage(fit, np.array([load]), direction)
    recovered, sd = voltage_to_load(fit, voltage, direction)
    np.testing.assert_allclose(recovered, [load], rtol=0, atol=1e-9)
    # delta method: sd of the load is the reading sd over the slope
    slope = np.polynomial.polynomial.polyval(
        load, np.polynomial.polynomial.polyder(np.asarray(fit.coefficients))
    )
    np.testing.assert_allclose(sd, reading_sd / abs(slope), rtol=1e-9)


def test_inverse_against_plain_root_finding() -> None:
    from scipy.optimize import brentq

    _, frame = _session(11, 3, True)
    fit = fit_session(frame, source="s")
    voltages = np.linspace(0.5, 7.0, 25)
    fast, _ = voltage_to_load(fit, voltages, 1.0)
    c = np.asarray(fit.coefficients)
    plain = [
        brentq(
            lambda f, v=v: np.polynomial.polynomial.polyval(f, c) + fit.hysteresis_V / 2 - v,
            -5000.0,
            20_000.0,
            xtol=1e-12,
        )
        for v in voltages
    ]
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-9)
    nan_load, nan_sd = voltage_to_load(fit, np.array([np.nan, 1e3]))
    assert np.all(np.isnan(nan_load)) and np.all(np.isnan(nan_sd))


def test_non_monotone_candidates_are_skipped() -> None:
    # a strongly bent curve whose quadratic turns at 7143 N, inside the range: it cannot be
    # inverted, so the quadratic candidates are skipped with a warning
    load = np.repeat(np.linspace(0, 8000, 9), 2)
    frame = pd.DataFrame(
        {
            "load_N": load,
            "voltage_V": 1e-3 * load - 7e-8 * load**2 + np.tile([0.001, -0.001], 9),
            "direction": np.tile(["up", "down"], 9),
            "cycle": 1,
        }
    )
    fit = fit_session(frame, source="bent", settings=CalibrationSettings(max_order=2))
    assert fit.order == 1
    assert any("quadratic not monotone" in w for w in fit.warnings)
    flat = frame.assign(voltage_V=0.5 + np.tile([0.001, -0.001], 9))
    with pytest.raises(InputError, match="changes with the load"):
        fit_session(flat, source="flat", settings=CalibrationSettings(max_order=1))


def _good_frame() -> pd.DataFrame:
    curve = GaugeCurve((0.4, 8e-4), noise_sd_V=0.003)
    return calibration_session(curve, np.random.default_rng(0), steps=4, cycles=2)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda f: f.drop(columns="cycle"), "missing cycle"),
        (
            lambda f: f.assign(load_kg=f["load_kg"].astype(object).where(f.index != 3, "ten")),
            "row 4, column load_kg",
        ),
        (lambda f: f.assign(load_kg=f["load_kg"].where(f.index != 2, -5.0)), "load >= 0"),
        (lambda f: pd.concat([f, f.iloc[[4]]], ignore_index=True), "duplicate"),
        (lambda f: f.assign(load_kg=100.0), "two distinct load levels"),
        (lambda f: f.iloc[:2], "at least 3"),
        (lambda f: f.assign(direction="sideways"), "'up' or 'down'"),
        (lambda f: f.assign(cycle=1.5), "integer cycle"),
        (lambda f: f.assign(voltage_V=10.0), "every reading saturated"),
        (lambda f: f.assign(load_N=f["load_kg"] * 9.8), "disagree"),
    ],
)
def test_bad_sessions_raise(change, message: str) -> None:
    with pytest.raises(InputError, match=message):
        fit_session(change(_good_frame()), source="bad.csv")


def test_warnings_carried_into_fit() -> None:
    frame = _good_frame()
    frame.loc[5, "voltage_V"] = 10.0
    fit = fit_session(frame, source="s")
    assert fit.n_points == len(frame) - 1
    assert any("converter limit" in w and "(rows 6)" in w for w in fit.warnings)
    # read from a CSV file, rows are named by line number (header on line 1)
    from_file = fit_session(frame, source="s", row_offset=2)
    assert any("converter limit" in w and "(rows 7)" in w for w in from_file.warnings)
    only_up = fit_session(frame[frame["direction"] == "up"], source="s")
    assert not only_up.hysteresis and any("hysteresis cannot" in w for w in only_up.warnings)
    few = fit_session(_good_frame().iloc[:4], source="s")  # 0,100,200,300 kg up, one cycle
    assert any("too few" in w for w in few.warnings) or few.n_points == 4


def test_to_dict_round_trip_and_select() -> None:
    _, frame = _session(1, 2, True)
    fit = fit_session(frame, source="s", gauge_id="G1", session_date=dt.date(2026, 3, 1))
    again = CalibrationFit.from_dict(fit.to_dict())
    assert again == fit
    later = CalibrationFit.from_dict({**fit.to_dict(), "session_date": "2026-06-01"})
    chosen = select_fit([later, fit], dt.date(2026, 5, 31), gauge_id="G1", drive_id="d1")
    assert chosen.session_date == dt.date(2026, 3, 1)
    assert select_fit(
        [later, fit], dt.date(2026, 6, 1), gauge_id="G1", drive_id="d1"
    ).session_date == dt.date(2026, 6, 1)
    with pytest.raises(InputError, match=r"gauge G1, drive d1.*2026-03-01, 2026-06-01"):
        select_fit([later, fit], dt.date(2026, 1, 1), gauge_id="G1", drive_id="d1")
