"""Sections of a drive: partition, nominal classes against a known speed plan, stops."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.errors import InputError
from pipeline.segmentation.distance import distance_from_speed
from pipeline.segmentation.sections import SECTION_COLUMNS, SectionSettings, split_sections

KMH = 1.0 / 3.6
RATE_HZ = 50.0


@dataclass
class Drive:
    time_s: np.ndarray
    distance_m: np.ndarray
    speed_mps: np.ndarray
    #: (time_s, speed_mps, distance_m) at the plan's breakpoints.
    breakpoints: np.ndarray

    def distance_at_speed_crossing(self, phase: int, speed_mps: float) -> float:
        """Analytic distance where the speed of ramp ``phase`` passes ``speed_mps``."""
        t0, v0, d0 = self.breakpoints[phase]
        t1, v1, _ = self.breakpoints[phase + 1]
        accel = (v1 - v0) / (t1 - t0)
        return float(d0 + (speed_mps**2 - v0**2) / (2.0 * accel))


def plan_drive(start_kmh: float, phases: list[tuple[str, float, float]]) -> Drive:
    """A drive from a speed plan, sampled at RATE_HZ.

    Phases: ("cruise", _, until_m), ("ramp", to_kmh, accel_mps2), ("stand", _, duration_s).
    """
    t, v, d = 0.0, start_kmh * KMH, 0.0
    points = [(t, v, d)]
    for kind, value, argument in phases:
        if kind == "cruise":
            t += (argument - d) / v
            d = argument
        elif kind == "ramp":
            target = value * KMH
            duration = abs(target - v) / argument
            d += 0.5 * (v + target) * duration
            t += duration
            v = target
        else:
            t += argument
        points.append((t, v, d))
    breakpoints = np.asarray(points)
    time_s = np.arange(0.0, breakpoints[-1, 0], 1.0 / RATE_HZ)
    speed = np.interp(time_s, breakpoints[:, 0], breakpoints[:, 1])
    return Drive(time_s, distance_from_speed(time_s, speed), speed, breakpoints)


#: The reference experiment's plan: 2000 m at 40, 60, 80, 100 km/h, then a stop.
SPEED_PLAN = [
    ("cruise", 0.0, 1960.0),
    ("ramp", 60.0, 1.0),
    ("cruise", 0.0, 3960.0),
    ("ramp", 80.0, 1.0),
    ("cruise", 0.0, 5960.0),
    ("ramp", 100.0, 1.0),
    ("cruise", 0.0, 8010.0),
    ("ramp", 0.0, 1.5),
    ("stand", 0.0, 5.0),
]


def split(drive: Drive, **overrides: object) -> pd.DataFrame:
    return split_sections(
        drive.time_s, drive.distance_m, drive.speed_mps, SectionSettings(**overrides)
    )


def assert_partition(table: pd.DataFrame, time_s: np.ndarray, distance_m: np.ndarray) -> None:
    n = time_s.size
    assert list(table["section_id"]) == list(range(len(table)))
    assert table["start_index"].iloc[0] == 0
    assert table["end_index"].iloc[-1] == n
    np.testing.assert_array_equal(table["start_index"].iloc[1:], table["end_index"].iloc[:-1])
    assert np.all(table["end_index"] > table["start_index"])
    np.testing.assert_array_equal(table["start_m"].iloc[1:], table["end_m"].iloc[:-1])
    np.testing.assert_array_equal(table["start_s"].iloc[1:], table["end_s"].iloc[:-1])
    assert table["start_m"].iloc[0] == distance_m[0]
    assert table["end_m"].iloc[-1] == distance_m[-1]
    assert table["start_s"].iloc[0] == time_s[0]
    assert table["end_s"].iloc[-1] == time_s[-1]
    assert np.all(table["length_m"] >= 0.0)
    assert np.all(np.diff(table["start_s"]) > 0.0)
    np.testing.assert_allclose(table["length_m"].sum(), distance_m[-1] - distance_m[0], rtol=1e-12)


def test_columns_are_exactly_the_contract() -> None:
    drive = plan_drive(40.0, SPEED_PLAN)
    table = split(drive)
    assert list(table.columns) == [
        "section_id", "start_m", "end_m", "length_m", "start_s", "end_s", "start_index",
        "end_index", "nominal_speed_kmh", "median_speed_kmh", "mean_speed_kmh", "min_speed_kmh",
        "max_speed_kmh", "steady_fraction", "steady", "regime", "partial",
    ]  # fmt: skip
    assert list(table.columns) == list(SECTION_COLUMNS)
    assert table["section_id"].dtype == np.int64
    assert table["start_index"].dtype == np.int64
    assert table["steady"].dtype == bool
    assert table["partial"].dtype == bool


def test_fixed_length_sections_match_the_speed_plan() -> None:
    drive = plan_drive(40.0, SPEED_PLAN)
    table = split(drive)
    assert_partition(table, drive.time_s, drive.distance_m)
    assert len(table) == 5
    np.testing.assert_array_equal(table["start_m"], [0.0, 2000.0, 4000.0, 6000.0, 8000.0])
    np.testing.assert_array_equal(table["nominal_speed_kmh"].iloc[:4], [40.0, 60.0, 80.0, 100.0])
    assert table["steady"].iloc[:4].all()
    assert list(table["regime"]) == ["steady"] * 4 + ["decelerating"]
    assert list(table["partial"]) == [False] * 4 + [True]
    assert not table["steady"].iloc[4]
    # The whole plan: 8010 m + braking 100 km/h at 1.5 m/s^2 (257.2 m); trapezoid error ~ 1 mm.
    assert table["end_m"].iloc[-1] == pytest.approx(8010.0 + (100 * KMH) ** 2 / 3.0, abs=0.01)
    # 2000 m is reached in the 40 -> 60 ramp that starts at 1960 m (t = 176.4 s).
    t_ramp, v_ramp = 1960.0 / (40 * KMH), 40 * KMH
    t_2000 = t_ramp + (-v_ramp + math.sqrt(v_ramp**2 + 2.0 * 1.0 * 40.0)) / 1.0
    assert table["start_s"].iloc[1] == pytest.approx(t_2000, abs=1e-3)
    # Steady share of section 0: all samples except the ramp above 45 km/h (from 1960 m on).
    ramp_45_m = drive.distance_at_speed_crossing(1, 45 * KMH)
    assert ramp_45_m < 2000.0
    seg = drive.speed_mps[: table["end_index"].iloc[0]]
    assert table["steady_fraction"].iloc[0] == pytest.approx(np.mean(seg <= 45 * KMH), abs=1e-12)
    assert table["steady_fraction"].iloc[0] > 0.98
    assert table["min_speed_kmh"].iloc[0] == pytest.approx(40.0, abs=1e-9)
    assert table["max_speed_kmh"].iloc[3] == pytest.approx(100.0, abs=1e-9)
    assert table["min_speed_kmh"].iloc[4] == pytest.approx(0.0, abs=1e-9)


def test_speed_class_mode_finds_the_runs_of_the_plan() -> None:
    drive = plan_drive(40.0, SPEED_PLAN)
    table = split(drive, mode="speed_class")
    assert_partition(table, drive.time_s, drive.distance_m)
    assert list(table["regime"]) == [
        "steady", "accelerating", "steady", "accelerating", "steady", "accelerating", "steady",
        "decelerating", "standstill",
    ]  # fmt: skip
    runs = table[table["regime"] == "steady"]
    np.testing.assert_array_equal(runs["nominal_speed_kmh"], [40.0, 60.0, 80.0, 100.0])
    assert runs["steady_fraction"].eq(1.0).all()
    # A class run ends where the ramp leaves the class band (class + 5 km/h), to one sample.
    spacing_m = drive.speed_mps.max() / RATE_HZ
    for run, (phase, leave_kmh) in zip(
        runs.itertuples(), [(1, 45.0), (3, 65.0), (5, 85.0), (7, 95.0)], strict=True
    ):
        expected = drive.distance_at_speed_crossing(phase, leave_kmh * KMH)
        assert run.end_m == pytest.approx(expected, abs=spacing_m)
    assert table["partial"].eq(False).all()
    assert np.isnan(table["nominal_speed_kmh"].iloc[-1])


STOP_IN_MIDDLE = [
    ("cruise", 0.0, 3000.0),
    ("ramp", 0.0, 1.5),
    ("stand", 0.0, 60.0),
    ("ramp", 60.0, 1.5),
    ("cruise", 0.0, 6100.0),
]


def test_stop_in_the_middle_fixed_length() -> None:
    drive = plan_drive(60.0, STOP_IN_MIDDLE)
    table = split(drive)
    assert_partition(table, drive.time_s, drive.distance_m)
    # The stop covers no distance: as many sections as without it.
    assert len(table) == 4
    assert list(table["regime"]) == ["steady", "mixed", "steady", "steady"]
    assert list(table["steady"]) == [True, False, True, True]
    assert table["nominal_speed_kmh"].iloc[1] == 60.0
    assert 0.4 < table["steady_fraction"].iloc[1] < 0.7
    assert table["min_speed_kmh"].iloc[1] == 0.0
    assert list(table["partial"]) == [False, False, False, True]


def test_long_stop_makes_its_section_a_standstill() -> None:
    plan = [(kind, value, 600.0 if kind == "stand" else arg) for kind, value, arg in STOP_IN_MIDDLE]
    drive = plan_drive(60.0, plan)
    table = split(drive)
    assert_partition(table, drive.time_s, drive.distance_m)
    assert len(table) == 4
    assert table["regime"].iloc[1] == "standstill"
    assert np.isnan(table["nominal_speed_kmh"].iloc[1])
    assert not table["steady"].iloc[1]


def test_stop_in_the_middle_breaks_a_speed_class_run() -> None:
    drive = plan_drive(60.0, STOP_IN_MIDDLE)
    table = split(drive, mode="speed_class")
    assert_partition(table, drive.time_s, drive.distance_m)
    assert list(table["regime"]) == [
        "steady", "decelerating", "standstill", "accelerating", "steady",
    ]  # fmt: skip
    np.testing.assert_array_equal(table["nominal_speed_kmh"].iloc[[0, 4]], [60.0, 60.0])
    standstill = table.iloc[2]
    # Below the standstill speed v0 (0.3 m/s) while braking and starting at 1.5 m/s^2:
    # 2 * v0^2 / (2 * 1.5) m.
    v0 = SectionSettings().standstill_speed_mps
    assert v0 == 0.3
    assert standstill["length_m"] == pytest.approx(v0**2 / 1.5, abs=0.01)
    assert standstill["end_s"] - standstill["start_s"] == pytest.approx(60.0, abs=1.0)


@pytest.mark.parametrize("speed_kmh", [25.0, 130.0])
def test_a_drive_that_never_reaches_a_class(speed_kmh: float) -> None:
    drive = plan_drive(speed_kmh, [("cruise", 0.0, 3000.0)])
    table = split(drive)
    assert_partition(table, drive.time_s, drive.distance_m)
    assert len(table) == 2
    assert table["nominal_speed_kmh"].isna().all()
    assert table["steady_fraction"].isna().all()
    assert not table["steady"].any()
    assert table["regime"].eq("mixed").all()
    np.testing.assert_allclose(table["mean_speed_kmh"], speed_kmh, rtol=1e-12)
    by_class = split(drive, mode="speed_class")
    assert len(by_class) == 1
    assert by_class["regime"].iloc[0] == "mixed"


def test_nominal_class_rule_at_the_tolerance() -> None:
    # Median 51 km/h: nearest class 60 is 9 km/h away (<= 10): nominal 60, not steady.
    drive = plan_drive(51.0, [("cruise", 0.0, 1000.0)])
    table = split(drive)
    assert table["nominal_speed_kmh"].iloc[0] == 60.0
    assert table["steady_fraction"].iloc[0] == 0.0
    assert table["regime"].iloc[0] == "mixed"
    table = split(drive, class_tolerance_kmh=5.0)
    assert np.isnan(table["nominal_speed_kmh"].iloc[0])


def test_a_car_that_never_moves() -> None:
    time_s = np.arange(100) / RATE_HZ
    zeros = np.zeros(100)
    for mode in ("fixed_length", "speed_class"):
        table = split_sections(time_s, zeros, zeros, SectionSettings(mode=mode))
        assert_partition(table, time_s, zeros)
        assert len(table) == 1
        assert table["regime"].iloc[0] == "standstill"
        assert table["length_m"].iloc[0] == 0.0
        assert np.isnan(table["nominal_speed_kmh"].iloc[0])
    assert bool(split_sections(time_s, zeros, zeros)["partial"].iloc[0])


def test_short_spike_is_bridged_long_interruption_is_not() -> None:
    def spiky(duration_s: float) -> Drive:
        drive = plan_drive(60.0, [("cruise", 0.0, 3000.0)])
        spike = (drive.time_s >= 90.0) & (drive.time_s < 90.0 + duration_s)
        drive.speed_mps[spike] = 70.0 * KMH
        drive.distance_m = distance_from_speed(drive.time_s, drive.speed_mps)
        return drive

    short = spiky(0.5)
    table = split(short, mode="speed_class")
    assert len(table) == 1
    assert table["regime"].iloc[0] == "steady"
    long = spiky(5.0)
    table = split(long, mode="speed_class")
    assert_partition(table, long.time_s, long.distance_m)
    assert list(table["regime"]) == ["steady", "mixed", "steady"]
    assert table["end_s"].iloc[1] - table["start_s"].iloc[1] == pytest.approx(5.0, abs=0.03)
    assert len(split(long, mode="speed_class", max_interruption_s=6.0)) == 1


def test_class_run_shorter_than_min_length_is_not_a_class_section() -> None:
    plan = [
        ("cruise", 0.0, 1000.0),
        ("ramp", 60.0, 2.0),
        ("cruise", 0.0, 1400.0),
        ("ramp", 40.0, 2.0),
        ("cruise", 0.0, 2400.0),
    ]
    drive = plan_drive(40.0, plan)
    table = split(drive, mode="speed_class")  # the 60 km/h run is about 330 m < 500 m
    assert_partition(table, drive.time_s, drive.distance_m)
    assert len(table) == 3
    assert list(table["nominal_speed_kmh"].iloc[[0, 2]]) == [40.0, 40.0]
    # Ramp up, 330 m at 60 km/h, ramp down: mostly 60 km/h but below the steady share.
    assert table["nominal_speed_kmh"].iloc[1] == 60.0
    assert 0.8 < table["steady_fraction"].iloc[1] < 0.9
    assert table["regime"].iloc[1] == "mixed"
    assert len(split(drive, mode="speed_class", min_length_m=200.0)) == 5


@settings(max_examples=150, deadline=None)
@given(
    steps=st.lists(
        st.one_of(st.just(0.0), st.floats(0.0, 50.0), st.floats(0.0, 2000.0)),
        min_size=0,
        max_size=80,
    ),
    start_m=st.floats(-1000.0, 1000.0),
    length_m=st.floats(1.0, 500.0),
    mode=st.sampled_from(["fixed_length", "speed_class"]),
    seed=st.integers(0, 2**16),
)
def test_sections_partition_any_monotone_drive(
    steps: list[float], start_m: float, length_m: float, mode: str, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    distance = start_m + np.concatenate(([0.0], np.cumsum(steps)))
    time_s = np.cumsum(rng.uniform(0.01, 1.0, distance.size))
    speed = rng.choice([0.0, 0.3, 11.1, 12.0, 16.7, 22.2, 27.8, 35.0], distance.size)
    choice = SectionSettings(mode=mode, section_length_m=length_m, min_length_m=length_m / 4)
    table = split_sections(time_s, distance, speed, choice)
    assert_partition(table, time_s, distance)
    assert set(table["regime"]) <= {"steady", "accelerating", "decelerating", "mixed", "standstill"}
    if mode == "fixed_length":
        starts = table["start_index"].to_numpy()
        ends = table["end_index"].to_numpy()
        # Every sample lies in its section's distance interval; edges are on the L grid.
        for k in range(len(table)):
            inside = distance[starts[k] : ends[k]]
            assert inside.min() >= table["start_m"].iloc[k]
            if k + 1 < len(table):
                assert inside.max() < table["end_m"].iloc[k]
        multiples = (table["start_m"].iloc[1:] - distance[0]) / length_m
        np.testing.assert_allclose(multiples, np.round(multiples), atol=1e-9)
        assert table["partial"].iloc[:-1].eq(False).all()


def test_settings_accept_lists_and_sort_classes() -> None:
    choice = SectionSettings(speed_classes_kmh=[100, 40, 60], section_length_m=1000)
    assert choice.speed_classes_kmh == (40.0, 60.0, 100.0)
    assert isinstance(choice.section_length_m, float)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mode", "by_time"),
        ("section_length_m", 0.0),
        ("section_length_m", "2000"),
        ("section_length_m", math.nan),
        ("speed_classes_kmh", []),
        ("speed_classes_kmh", [40, 40]),
        ("speed_classes_kmh", [40, -60]),
        ("steady_min_fraction", 1.5),
        ("standstill_speed_mps", -1.0),
    ],
)
def test_settings_reject_impossible_values(field: str, value: object) -> None:
    with pytest.raises(InputError, match=f"segmentation.{field}"):
        SectionSettings(**{field: value})


def test_split_rejects_bad_signals() -> None:
    t = np.arange(5.0)
    with pytest.raises(InputError, match="distance_m"):
        split_sections(t, [0.0, 1.0, 0.5, 2.0, 3.0], np.ones(5))
    with pytest.raises(InputError, match="time_s"):
        split_sections([0.0, 1.0, 1.0, 2.0, 3.0], t, np.ones(5))
    with pytest.raises(InputError, match="speed_mps"):
        split_sections(t, t, [1.0, np.nan, 1.0, 1.0, 1.0])
    with pytest.raises(InputError):
        split_sections(t, t[:4], np.ones(5))
    with pytest.raises(InputError):
        split_sections([], [], [])


def test_standstill_partial_and_uncovered_sections_are_excluded_with_their_reason() -> None:
    from pipeline.segmentation.sections import road_coverage, section_inclusion

    drive = plan_drive(40.0, SPEED_PLAN)
    table = split(drive)
    # the plan ends with a stop: the last, partial section is the standstill remainder
    coverage = road_coverage(table["start_m"], table["end_m"], 0.0, 7000.0)
    flags = section_inclusion(table, coverage)
    assert list(flags["section_id"]) == list(table["section_id"])
    last = flags.iloc[-1]
    assert not last["included"] and "partial" in last["exclusion_reason"]
    assert len(table) == 5 and table["length_m"].iloc[-1] < 2000.0
    # the profile ends halfway through section 3
    fourth = flags.iloc[3]
    assert fourth["road_coverage"] == pytest.approx(0.5)
    assert not fourth["included"]
    assert fourth["exclusion_reason"] == "road profile covers 50.0 % of it"
    assert flags["included"].iloc[:3].all()
    assert (flags["exclusion_reason"].iloc[:3] == "").all()
    # a standstill and a zero-length section, independently of coverage
    made = pd.DataFrame(
        {
            "section_id": [0, 1, 2],
            "length_m": [2000.0, 0.0, 300.0],
            "regime": ["steady", "standstill", "standstill"],
            "partial": [False, True, False],
        }
    )
    flags = section_inclusion(made)
    assert list(flags["included"]) == [True, False, False]
    assert flags["exclusion_reason"].iloc[1] == "standstill; zero length"
    assert flags["exclusion_reason"].iloc[2] == "standstill"
    assert np.isnan(flags["road_coverage"]).all()


def test_sections_over_a_gps_gap_beyond_the_limit_are_excluded(tmp_path) -> None:
    """A GPS gap range (signals metadata, written and read back through Parquet) excludes
    exactly the sections it overlaps, with its range in the reason."""
    from pipeline import schema
    from pipeline.io.parquet import table_metadata, write_table
    from pipeline.segmentation.sections import section_inclusion

    table = split(plan_drive(40.0, SPEED_PLAN))
    path = tmp_path / "signals.parquet"
    gaps = ((2500.0, 2712.25), (5999.5, 6000.5))
    write_table(
        path, pd.DataFrame({"time_s": [0.0]}), {schema.GPS_GAPS_KEY: schema.encode_ranges_m(gaps)}
    )
    read_back = schema.decode_ranges_m(table_metadata(path)[schema.GPS_GAPS_KEY])
    assert read_back == gaps
    flags = section_inclusion(table, gps_gaps_m=read_back)
    over = [
        any(a < e and b > s for a, b in gaps)
        for s, e in zip(table["start_m"], table["end_m"], strict=True)
    ]
    assert sum(over) >= 2
    for k, hit in enumerate(over):
        reason = flags["exclusion_reason"].iloc[k]
        assert ("GPS gap beyond limit" in reason) == hit
        if hit:
            assert not flags["included"].iloc[k]
    assert "GPS gap beyond limit at 2500-2712 m" in set(flags["exclusion_reason"])
    assert section_inclusion(table)["exclusion_reason"].str.contains("GPS").sum() == 0


@given(
    st.lists(
        st.tuples(st.floats(0.0, 1e7, allow_nan=False), st.floats(0.0, 1e7, allow_nan=False)),
        max_size=5,
    )
)
def test_gps_gap_ranges_survive_their_metadata_text(ranges) -> None:
    from pipeline import schema

    decoded = schema.decode_ranges_m(schema.encode_ranges_m(ranges))
    assert len(decoded) == len(ranges)
    for (a, b), (c, d) in zip(ranges, decoded, strict=True):
        assert c == pytest.approx(a, abs=1e-6) and d == pytest.approx(b, abs=1e-6)


def test_road_coverage_is_the_covered_share() -> None:
    from pipeline.segmentation.sections import road_coverage

    share = road_coverage(
        [-50.0, 0.0, 900.0, 1200.0, 5.0], [50.0, 100.0, 1100.0, 1300.0, 5.0], 0.0, 1000.0
    )
    np.testing.assert_allclose(share[:4], [0.5, 1.0, 0.5, 0.0])
    assert np.isnan(share[4])
