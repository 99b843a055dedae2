"""Measured vs simulated statistics per section, wheel and model."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal as sps

from pipeline.analysis.compare import (
    DurabilitySettings,
    agreement,
    comparison_table,
    drive_metrics,
    load_spectra,
    load_statistics,
    measured_static_loads,
)
from pipeline.analysis.rainflow import miner_damage, rainflow
from pipeline.quality import measured_row, quality_frame

RATE_HZ = 200.0
WHEELS = ("FL", "FR", "RL", "RR")


def test_load_statistics_use_the_given_static_load():
    rng = np.random.default_rng(0)
    load = 4000.0 + rng.normal(0.0, 400.0, size=200_000)
    stats = load_statistics(load, "measured", static_N=5000.0)
    assert stats["measured_static_N"] == 5000.0
    assert stats["measured_dlc"] == pytest.approx(load.std() / 5000.0, rel=1e-12)
    assert stats["measured_mean_N"] == pytest.approx(load.mean(), rel=1e-12)
    assert stats["measured_p95_N"] == pytest.approx(np.percentile(load, 95), rel=1e-12)
    # without a static load the section mean is used; Gaussian fourth-power factor
    own = load_statistics(load, "simulated")
    dlc = own["simulated_dlc"]
    assert own["simulated_static_N"] == pytest.approx(load.mean(), rel=1e-12)
    assert own["simulated_fourth_power"] == pytest.approx(1 + 6 * dlc**2 + 3 * dlc**4, rel=2e-3)
    assert own["simulated_contact_loss_fraction"] == 0.0
    durability = DurabilitySettings(sn_slope=5.0, reference_range_N=500.0, reference_cycles=1e6)
    damaged = load_statistics(load, "m", durability=durability)
    assert damaged["m_damage"] == pytest.approx(miner_damage(rainflow(load), 5.0, 500.0, 1e6))
    assert np.isnan(load_statistics(np.full(5, np.nan), "m")["m_dlc"])


def test_contact_loss_is_the_fraction_at_or_below_zero():
    load = np.array([100.0, 0.0, -5.0, 50.0])
    assert load_statistics(load, "m")["m_contact_loss_fraction"] == 0.5


def test_spectra_match_scipy_and_parseval():
    rng = np.random.default_rng(1)
    t = np.arange(40_000) / RATE_HZ
    measured = 3000 + 200 * np.sin(2 * np.pi * 5.0 * t) + rng.normal(0, 50, t.size)
    simulated = 3000 + 180 * np.sin(2 * np.pi * 5.0 * t + 0.2) + rng.normal(0, 50, t.size)
    spectra = load_spectra(measured, simulated, RATE_HZ)
    f_ref, coh_ref = sps.coherence(measured, simulated, fs=RATE_HZ, nperseg=800)
    np.testing.assert_allclose(spectra.frequency_hz, f_ref)
    np.testing.assert_allclose(spectra.coherence, coh_ref, rtol=1e-10, atol=1e-12)
    peak = spectra.frequency_hz[np.argmax(spectra.psd_measured_N2_per_hz)]
    assert peak == pytest.approx(5.0)
    df = spectra.frequency_hz[1]
    assert np.sum(spectra.psd_measured_N2_per_hz) * df == pytest.approx(measured.var(), rel=0.02)
    out = agreement(measured, simulated, RATE_HZ)
    assert out["psd_peak_hz_measured"] == pytest.approx(5.0)
    assert out["correlation"] == pytest.approx(np.corrcoef(measured, simulated)[0, 1])


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(16, 3000),
    rate=st.sampled_from([50.0, 100.0, 200.0, 250.0, 1000.0]),
    seed=st.integers(0, 2**32 - 1),
    shared=st.booleans(),
)
def test_spectra_are_scipys_welch_and_csd_to_the_bit(n, rate, seed, shared):
    # each record is transformed once, and the measured one kept for the next combination;
    # the numbers must stay scipy's own (odd and even segments, one segment, records with
    # gaps)
    rng = np.random.default_rng(seed)
    measured = 3000 + np.cumsum(rng.normal(0, 20, n))
    cache = {"budget": [0]} if shared else None
    for _ in range(3 if shared else 1):  # the later calls read the kept measured spectra
        simulated = measured + rng.normal(0, 30, n)
        if rng.random() < 0.3:
            simulated[rng.integers(0, n, 3)] = np.nan
        spectra = load_spectra(measured, simulated, rate, cache)
        ok = np.isfinite(measured) & np.isfinite(simulated)
        m, s = measured[ok], simulated[ok]
        segment = int(min(m.size, max(64, round(rate * 4))))
        f, pm = sps.welch(m, fs=rate, nperseg=segment)
        _, ps = sps.welch(s, fs=rate, nperseg=segment)
        _, pms = sps.csd(m, s, fs=rate, nperseg=segment)
        assert _bits(spectra.frequency_hz) == _bits(f)
        assert _bits(spectra.psd_measured_N2_per_hz) == _bits(pm)
        assert _bits(spectra.psd_simulated_N2_per_hz) == _bits(ps)
        with np.errstate(divide="ignore", invalid="ignore"):
            assert _bits(spectra.coherence) == _bits(np.abs(pms) ** 2 / (pm * ps))


def test_measured_spectra_are_kept_within_the_budget(monkeypatch):
    import pipeline.analysis.compare as compare

    rng = np.random.default_rng(3)
    records = [3000 + rng.normal(0, 50, 4000) for _ in range(3)]
    budget = [0]
    caches = [{"budget": budget} for _ in records]
    one = compare.segment_spectra(records[0], compare.welch_transform(RATE_HZ, 800)).nbytes
    monkeypatch.setattr(compare, "KEPT_SPECTRA_BYTES", 2 * one)
    first = [load_spectra(m, m + 1.0, RATE_HZ, c) for m, c in zip(records, caches, strict=True)]
    assert budget == [2 * one]
    assert [c["welch"][3] is not None for c in caches] == [True, True, False]
    again = [load_spectra(m, m + 1.0, RATE_HZ, c) for m, c in zip(records, caches, strict=True)]
    for a, b in zip(first, again, strict=True):
        assert _bits(a.coherence) == _bits(b.coherence)


def test_agreement_of_identical_records():
    rng = np.random.default_rng(2)
    load = 3000 + np.cumsum(rng.normal(0, 5, 4000))
    out = agreement(load, load.copy(), RATE_HZ)
    assert out["rmse_N"] == 0.0 and out["nrmse"] == 0.0
    assert out["correlation"] == pytest.approx(1.0)
    assert out["peak_ratio"] == 1.0
    assert out["coherence"] == pytest.approx(1.0, abs=1e-9)
    assert np.isnan(agreement(load[:10], load[:10], RATE_HZ)["rmse_N"])


def _tables(rng):
    n = 4000
    time = np.arange(n) / RATE_HZ
    smoothed = pd.DataFrame({"time_s": time, "distance_m": time * 20})
    sims = []
    for model in ("quarter_car", "full_car"):
        sim = pd.DataFrame({"time_s": time, "model": model, "tyre_model": "point"})
        for wheel in WHEELS:
            sim[f"{wheel}_load_N"] = 3000 + rng.normal(0, 300, n)
            sim[f"{wheel}_airborne"] = np.arange(n) % 10 == 0
        sims.append(sim)
    for wheel in WHEELS:
        smoothed[f"{wheel}_load_N"] = 3100 + rng.normal(0, 250, n)
    sections = pd.DataFrame(
        {
            "section_id": [0, 1],
            "start_index": [0, 2000],
            "end_index": [2000, 4000],
            "nominal_speed_kmh": [60.0, 80.0],
            "mean_speed_kmh": [59.0, 81.0],
            "steady": [True, True],
        }
    )
    roughness = pd.DataFrame(
        {
            "section_id": [0, 0, 1, 1],
            "track": ["left", "right", "left", "right"],
            "iri_m_per_km": [2.0, 2.5, 3.0, 3.5],
        }
    )
    return smoothed, pd.concat(sims, ignore_index=True), sections, roughness


def test_comparison_table_rows_and_static_loads():
    smoothed, simulated, sections, roughness = _tables(np.random.default_rng(3))
    table = comparison_table(
        smoothed,
        simulated,
        sections,
        roughness,
        measured_static_N={"FL": 3500.0},
        simulated_static_N={w: 2900.0 for w in WHEELS},
    )
    assert len(table) == 2 * 2 * 4
    assert table.groupby(["model", "section_id", "wheel"]).size().eq(1).all()
    fl = table[(table["wheel"] == "FL") & (table["section_id"] == 1)].iloc[0]
    segment = smoothed["FL_load_N"].to_numpy()[2000:4000]
    assert fl["measured_static_N"] == 3500.0
    assert fl["measured_dlc"] == pytest.approx(segment.std() / 3500.0, rel=1e-12)
    fr = table[(table["wheel"] == "FR") & (table["section_id"] == 1)].iloc[0]
    assert fr["measured_static_N"] == pytest.approx(smoothed["FR_load_N"][2000:4000].mean())
    assert (table["simulated_static_N"] == 2900.0).all()
    assert fr["iri_m_per_km"] == 3.5 and fl["iri_m_per_km"] == 3.0
    assert table["simulated_airborne_fraction"].eq(0.1).all()
    np.testing.assert_allclose(
        table["damage_ratio"], table["simulated_damage"] / table["measured_damage"]
    )
    # columns the report and the fleet scan read
    for column in (
        "model",
        "tyre_model",
        "steady",
        "nominal_speed_kmh",
        "mean_speed_kmh",
        "iri_m_per_km",
        "measured_dlc",
        "simulated_dlc",
        "measured_peak_N",
        "rmse_N",
        "correlation",
        "nrmse",
        "peak_ratio",
        "coherence",
        "measured_fourth_power",
    ):
        assert column in table
    metrics = drive_metrics(table, "full_car", "point")
    assert set(metrics["speed_classes"]) == {"60_kmh", "80_kmh"}
    chosen = table[(table["model"] == "full_car") & (table["section_id"] == 0)]
    assert metrics["speed_classes"]["60_kmh"]["dlc_measured"] == pytest.approx(
        chosen["measured_dlc"].mean(), abs=1e-6
    )


def test_static_loads_are_read_from_the_loads_quality_rows():
    frame = quality_frame(
        [
            measured_row("loads", "static load", "FL_load_N", 4500.0),
            measured_row("loads", "zero drift removed", "FL_load_N", -10.0),
            measured_row("loads", "static load", "RR_load_N", 3100.0),
            measured_row("loads", "static load", "RL_load_N", float("nan")),
        ]
    )
    assert measured_static_loads(frame) == {"FL": 4500.0, "RR": 3100.0}


def _with_a_standstill(rng):
    """Three sections; the last (samples 4000-4400) is a partial standstill."""
    smoothed, simulated, sections, roughness = _tables(rng)
    n_extra = 400
    time = np.arange(4000 + n_extra) / RATE_HZ
    extra = pd.DataFrame({"time_s": time[4000:], "distance_m": 80000.0})
    for wheel in WHEELS:
        extra[f"{wheel}_load_N"] = 3100.0
    smoothed = pd.concat([smoothed, extra], ignore_index=True)
    sims = []
    for (model, tyre), sim in simulated.groupby(["model", "tyre_model"], sort=True):
        tail = extra.assign(model=model, tyre_model=tyre)
        for wheel in WHEELS:
            tail[f"{wheel}_airborne"] = False
        sims.append(pd.concat([sim, tail], ignore_index=True))
    simulated = pd.concat(sims, ignore_index=True)
    sections = pd.concat(
        [
            sections.assign(length_m=2000.0, regime="steady", partial=False),
            pd.DataFrame(
                {
                    "section_id": [2],
                    "start_index": [4000],
                    "end_index": [4000 + n_extra],
                    "nominal_speed_kmh": [np.nan],
                    "mean_speed_kmh": [0.0],
                    "steady": [False],
                    "length_m": [0.4],
                    "regime": ["standstill"],
                    "partial": [True],
                }
            ),
        ],
        ignore_index=True,
    )
    roughness = pd.concat(
        [
            roughness,
            pd.DataFrame({"section_id": [2, 2], "track": ["left", "right"], "iri_m_per_km": 13.9}),
        ],
        ignore_index=True,
    )
    return smoothed, simulated, sections, roughness


STATIC = {w: 2900.0 for w in WHEELS}


def test_no_statistic_comes_from_a_standstill_or_partial_section():
    smoothed, simulated, sections, roughness = _with_a_standstill(np.random.default_rng(4))
    table = comparison_table(smoothed, simulated, sections, roughness, simulated_static_N=STATIC)
    excluded = table[table["section_id"] == 2]
    assert len(excluded) == 2 * 4 and not excluded["included"].any()
    assert (excluded["exclusion_reason"].str.startswith("standstill; partial")).all()
    numbers = [c for c in table.columns if c.startswith(("measured_", "simulated_"))] + [
        "rmse_N",
        "bias_N",
        "bias_pct",
        "rmse_unbiased_N",
        "correlation",
        "coherence",
        "damage_ratio",
        "iri_m_per_km",
        "n_samples",
    ]
    assert excluded[numbers].isna().all().all()
    # whatever the excluded section holds (a wild load, a huge IRI), nothing else changes
    wild = smoothed.copy()
    wild.loc[4000:, [f"{w}_load_N" for w in WHEELS]] = -1e6
    rough = roughness.assign(
        iri_m_per_km=np.where(roughness["section_id"] == 2, 999.0, roughness["iri_m_per_km"])
    )
    again = comparison_table(wild, simulated, sections, rough, simulated_static_N=STATIC)
    pd.testing.assert_frame_equal(table, again)
    metrics = drive_metrics(table, "full_car", "point")
    assert metrics == drive_metrics(again, "full_car", "point")
    assert set(metrics["speed_classes"]) == {"60_kmh", "80_kmh"}
    from pipeline.analysis.statistics import speed_class_tests, steady_rows

    assert set(steady_rows(table, "full_car", "point")["section_id"]) == {0, 1}
    # a steady but excluded section (e.g. not covered by the road) is left out too
    flagged = table.assign(included=table["section_id"] == 0)
    assert set(steady_rows(flagged, "full_car", "point")["section_id"]) == {0}
    tests = speed_class_tests(flagged, "full_car", "point")
    assert set(tests["nominal_speed_kmh"]) == {60.0}


def test_bias_and_bias_removed_rmse_against_a_direct_computation():
    rng = np.random.default_rng(5)
    n = 6000
    measured = 4000 + 300 * np.sin(np.arange(n) / 7.0) + rng.normal(0, 40, n)
    simulated = 0.92 * measured + 50 + rng.normal(0, 60, n)  # a model 8 % light
    out = agreement(measured, simulated, RATE_HZ)
    error = simulated - measured
    assert out["bias_N"] == pytest.approx(error.mean(), rel=1e-12)
    assert out["rmse_unbiased_N"] == pytest.approx(
        np.sqrt(np.sum((error - error.mean()) ** 2) / n), rel=1e-12
    )
    assert out["rmse_N"] ** 2 == pytest.approx(out["bias_N"] ** 2 + out["rmse_unbiased_N"] ** 2)
    assert out["bias_N"] < 0  # the light model is below the measurement


def test_dlc_over_the_vehicle_static_load_is_one_reference_for_both():
    smoothed, simulated, sections, roughness = _tables(np.random.default_rng(6))
    table = comparison_table(
        smoothed,
        simulated,
        sections,
        roughness,
        measured_static_N={w: 3300.0 for w in WHEELS},
        simulated_static_N=STATIC,
    )
    assert (table["vehicle_static_N"] == 2900.0).all()
    np.testing.assert_allclose(table["measured_dlc_vehicle_static"], table["measured_std_N"] / 2900)
    np.testing.assert_allclose(
        table["simulated_dlc_vehicle_static"], table["simulated_std_N"] / 2900
    )
    np.testing.assert_allclose(table["measured_dlc"], table["measured_std_N"] / 3300)
    fl = table[(table["wheel"] == "FL") & (table["section_id"] == 0)].iloc[0]
    segment = smoothed["FL_load_N"].to_numpy()[:2000]
    assert fl["measured_min_N"] == segment.min()
    assert fl["bias_pct"] == pytest.approx(100 * fl["bias_N"] / segment.mean())
