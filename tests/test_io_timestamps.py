"""ISO 8601 text timestamps in CSV time columns (drive.yaml ``time_format: iso8601``).

The truth is computed here from the calendar fields with :func:`calendar.timegm`, independent
of the parser; the drive test writes the base drive's strain and speed records with Python's
own ``datetime.isoformat`` (which drops the fraction on whole seconds) in two zones and
checks that ingest gives the numeric drive's signals."""

from __future__ import annotations

import calendar
import datetime as dt
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.config import IngestSettings, load_config
from pipeline.errors import InputError
from pipeline.ingestion.drive import ingest_drive
from pipeline.io.timestamps import _fixed_width, parse_iso8601, zone_offset_s
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "tests" / "bad_inputs" / "base"
PLAN = speed_plan(load_config(ROOT / "params.yaml"))


@st.composite
def stamps(draw):
    """A column of timestamps in one format, with their Unix times."""
    separator = draw(st.sampled_from(["T", " "]))
    zone_style = draw(st.sampled_from([None, "Z", "+hh:mm", "+hhmm", "+hh"]))
    fixed_zone = draw(st.floats(-12 * 3600, 14 * 3600)) if zone_style is None else 0.0
    n = draw(st.integers(1, 8))
    # one layout for every cell (a logger's fixed-width output, the fast path) or not
    layout = draw(st.booleans())
    fixed_digits, fixed_zh, fixed_zm = (
        draw(st.integers(0, 9)),
        draw(st.integers(-12, 13)),
        draw(st.sampled_from([0, 30, 45])),
    )
    cells, truth = [], []
    for _ in range(n):
        year = draw(st.integers(1971, 2100))
        month = draw(st.integers(1, 12))
        day = draw(st.integers(1, calendar.monthrange(year, month)[1]))
        h, m, s = draw(st.integers(0, 23)), draw(st.integers(0, 59)), draw(st.integers(0, 59))
        digits = fixed_digits if layout else draw(st.integers(0, 9))
        fraction = draw(st.integers(0, 10**digits - 1)) if digits else 0
        text = f"{year:04d}-{month:02d}-{day:02d}{separator}{h:02d}:{m:02d}:{s:02d}"
        if digits:
            text += "." + str(fraction).zfill(digits)
        offset = fixed_zone
        if zone_style == "Z":
            text += "Z"
        elif zone_style is not None:
            zh, zm = draw(st.integers(-12, 14)), draw(st.sampled_from([0, 30, 45]))
            if layout:
                zh, zm = fixed_zh, fixed_zm
            if zh == 14:
                zm = 0
            sign = "-" if zh < 0 else "+"
            offset = (1 if zh >= 0 else -1) * (abs(zh) * 3600 + zm * 60)
            if zone_style == "+hh:mm":
                text += f"{sign}{abs(zh):02d}:{zm:02d}"
            elif zone_style == "+hhmm":
                text += f"{sign}{abs(zh):02d}{zm:02d}"
            else:
                text += f"{sign}{abs(zh):02d}"
                offset = (1 if zh >= 0 else -1) * abs(zh) * 3600
        cells.append(text)
        seconds = calendar.timegm((year, month, day, h, m, s))
        truth.append(seconds - offset + (fraction / 10**digits if digits else 0.0))
    return np.array(cells, dtype=object), np.array(truth), fixed_zone, layout


@settings(max_examples=200, deadline=None)
@given(stamps())
def test_iso8601_cells_give_their_unix_time(data):
    cells, truth, zone, layout = data
    found = parse_iso8601(cells, source="f.csv", column="t", rows=2, key="k", zone_s=zone)
    np.testing.assert_allclose(found, truth, rtol=0, atol=1e-6)
    fast = _fixed_width(cells, zone)
    if layout:  # one layout: the byte-arithmetic path answers, and gives the same times
        assert fast is not None
    if fast is not None:
        np.testing.assert_allclose(fast, truth, rtol=0, atol=1e-6)


def test_zone_offsets():
    assert zone_offset_s("UTC") == 0.0
    assert zone_offset_s("+01:00") == 3600.0
    assert zone_offset_s("-0330") == -12600.0
    assert zone_offset_s("+05") == 18000.0
    assert zone_offset_s("CET") is None
    assert zone_offset_s("+25:00") is None


def test_a_daylight_saving_switch_inside_a_column_is_kept_continuous():
    cells = np.array(
        [
            "2026-10-25T02:59:59.5+02:00",
            "2026-10-25T02:00:00.0+01:00",
            "2026-10-25T02:00:00.5+01:00",
        ],
        dtype=object,
    )
    found = parse_iso8601(cells, source="f.csv", column="t", rows=2, key="k")
    np.testing.assert_allclose(np.diff(found), [0.5, 0.5])


@pytest.mark.parametrize(
    ("cells", "fragments"),
    [
        (["2026-12-01T10:00:00Z", "2026-12-01T10:00:01"], ["row 3", "mixing formats"]),
        (["2026-12-01T10:00:00", "2026-12-01 10:00:01"], ["row 3", "'T' before the time"]),
        (["2026-12-01T10:00:00", "10:00:01"], ["row 3", "an ISO 8601 timestamp", "'10:00:01'"]),
        (["2026-12-01T10:00:00", "2026-02-30T10:00:01"], ["row 3", "no such date"]),
        (["2026-12-01T10:00:00+15:00"], ["row 2", "within +-14:00"]),
    ],
)
def test_a_bad_cell_is_named_by_its_row(cells, fragments):
    with pytest.raises(InputError) as caught:
        parse_iso8601(np.array(cells, dtype=object), source="f.csv", column="t", rows=2, key="k")
    message = str(caught.value)
    for fragment in ["f.csv", "column t", *fragments]:
        assert fragment in message, message


def _repository(tmp_path: Path) -> Paths:
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    shutil.copytree(BASE, tmp_path / "raw" / "drives" / "tiny")
    return Paths.at(tmp_path)


def test_a_drive_with_iso_timestamps_in_two_zones_gives_the_numeric_drive(tmp_path):
    paths = _repository(tmp_path)
    reference = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    folder = paths.drive_dir("tiny")
    # the strain logger writes UTC with a zone; the speed logger local time (UTC+1) without
    # one, and its clock runs 0.25 s behind (the offset then added back)
    start = dt.datetime(2026, 12, 1, 8, 30, 0, tzinfo=dt.UTC)
    strain = pd.read_csv(folder / "strain.csv")
    strain["time_s"] = [
        (start + dt.timedelta(seconds=round(t, 6))).isoformat() for t in strain["time_s"]
    ]
    strain.to_csv(folder / "strain.csv", index=False)
    speed = pd.read_csv(folder / "speed.csv")
    local = start.astimezone(dt.timezone(dt.timedelta(hours=1))).replace(tzinfo=None)
    speed["time_s"] = [
        (local + dt.timedelta(seconds=round(t - 0.25, 6))).isoformat(
            sep=" ", timespec="milliseconds"
        )
        for t in speed["time_s"]
    ]
    speed.to_csv(folder / "speed.csv", index=False)
    meta = yaml.safe_load(paths.drive_yaml("tiny").read_text())
    for key in ("strain", "speed"):
        meta[key]["time_format"] = "iso8601"
        del meta[key]["time_unit"]
    meta["speed"]["time_zone"] = "+01:00"
    meta["speed"]["time_offset_s"] = 0.25
    paths.drive_yaml("tiny").write_text(yaml.safe_dump(meta, sort_keys=False))
    assert "T08:30:00+00:00" in (folder / "strain.csv").read_text().splitlines()[1]
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    ours, truth = result.signals, reference.signals
    assert len(ours) == len(truth)
    np.testing.assert_allclose(ours["time_s"], truth["time_s"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours["speed_mps"], truth["speed_mps"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours["distance_m"], truth["distance_m"], rtol=0, atol=1e-5)
    np.testing.assert_array_equal(ours["FL_volt_V"], truth["FL_volt_V"])
