"""The calibration page: sensitivity, zero, limits and drift against a gauge made here."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandas as pd
import pytest

from pipeline.calibration.fit import fit_session
from pipeline.config import ReportSettings
from pipeline.report.calibration import build_calibration_page, drift_table, session_table


def _session(zero_V: float, sensitivity_V_per_N: float, rng, hysteresis_V: float = 0.0):
    """A straight gauge (independent of pipeline.synth): up and down, three cycles."""
    loads = np.linspace(0.0, 8000.0, 9)
    rows = []
    for cycle in (1, 2, 3):
        for direction, sign in (("up", 1.0), ("down", -1.0)):
            for load in loads if sign > 0 else loads[::-1]:
                voltage = zero_V + sensitivity_V_per_N * load + sign * hysteresis_V / 2
                rows.append(
                    {
                        "load_N": load,
                        "voltage_V": voltage + rng.normal(0.0, 2e-5),
                        "direction": direction,
                        "cycle": cycle,
                    }
                )
    return pd.DataFrame(rows)


def _fits():
    rng = np.random.default_rng(3)
    first = fit_session(
        _session(0.40, 0.70e-3, rng), source="a", gauge_id="G1", session_date=dt.date(2026, 1, 1)
    )
    # 3 % more sensitive and 8 mV higher zero half a year later, with 2 % FS hysteresis
    second = fit_session(
        _session(0.408, 0.721e-3, rng, hysteresis_V=0.02 * 0.721e-3 * 8000),
        source="b",
        gauge_id="G1",
        session_date=dt.date(2026, 7, 1),
    )
    return {"G1": [first, second]}


def test_sensitivity_zero_and_full_scale_of_a_straight_gauge():
    table = session_table(_fits(), ReportSettings())
    first, second = table.iloc[0], table.iloc[1]
    assert first["sensitivity [mV/kN]"] == pytest.approx(700.0, rel=2e-3)
    assert first["zero [mV]"] == pytest.approx(400.0, abs=0.1)
    assert first["within limits"] == "pass"
    assert second["hysteresis [% FS]"] == pytest.approx(2.0, abs=0.1)
    assert second["within limits"] == "FAIL: hysteresis"


def test_drift_between_sessions_is_judged_against_the_limits():
    drift = drift_table(_fits(), ReportSettings())
    row = drift.iloc[0]
    assert row["sensitivity change [%]"] == pytest.approx(3.0, abs=0.1)
    assert row["zero change [mV]"] == pytest.approx(8.0, abs=0.2)
    assert row["within limits"] == "FAIL"
    lenient = drift_table(
        _fits(), ReportSettings(max_sensitivity_drift_pct=5, max_zero_drift_mV=10)
    )
    assert lenient["within limits"].iloc[0] == "pass"


def test_page_in_house_style_with_one_figure_and_data_per_session():
    page, files = build_calibration_page(_fits(), links={"fleet page": "../fleet/index.html"})
    assert page.count("<img") == 2
    assert "(mV)" not in page and "[mV/kN]" in page
    assert ">-<" not in page and ">none<" not in page
    assert set(files) == {
        "G1_2026-01-01.png",
        "G1_2026-07-01.png",
        "data/G1_2026-01-01.parquet",
        "data/G1_2026-01-01.csv",
        "data/G1_2026-07-01.parquet",
        "data/G1_2026-07-01.csv",
    }
    assert 'id="g1-2026-07-01"' in page  # the drive pages link to each session
    assert "2 outside the acceptance limits" not in page and "1 outside" in page
