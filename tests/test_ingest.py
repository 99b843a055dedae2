"""Ingest: validation of raw drives (one-line errors, exit code 2, no partial output) and the
conversion to SI signals and profiles."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from pipeline.cli import main
from pipeline.config import IngestSettings, load_config
from pipeline.errors import InputError
from pipeline.ingestion.drive import ingest_drive
from pipeline.io.raw_writer import write_raw_drive
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan
from pipeline.synth.drive import DriveSpec, synthesize_drive

ROOT = Path(__file__).resolve().parents[1]
#: The shipped params.yaml's speed plan (the test repositories copy it).
PLAN = speed_plan(load_config(ROOT / "params.yaml"))


def _tiny(tmp_path: Path, **spec) -> tuple[Paths, object]:
    """A repository with one short synthetic drive (two 150 m sections) and its inputs."""
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    paths = Paths.at(tmp_path)
    options = dict(
        drive_id="tiny",
        seed=5,
        section_length_m=150.0,
        speeds_kmh=(40.0, 60.0),
        standstill_s=2.0,
        survey_offset_m=0.0,
    )
    options.update(spec)
    drive = synthesize_drive(DriveSpec(**options), read_vehicle(paths, "sample-sedan"))
    write_raw_drive(paths, drive)
    return paths, drive


def _validate(paths: Paths, capsys) -> tuple[int, str]:
    code = main(["--root", str(paths.root), "validate", str(paths.drive_dir("tiny"))])
    captured = capsys.readouterr()
    return code, captured.err.strip()


def _edit_csv(path: Path, edit) -> None:
    lines = path.read_text().splitlines()
    edit(lines)
    path.write_text("\n".join(lines) + "\n")


def test_clean_drive_validates(tmp_path, capsys):
    paths, _ = _tiny(tmp_path)
    code, err = _validate(paths, capsys)
    assert code == 0, err


def test_signals_are_si_and_distance_integrates_speed(tmp_path):
    paths, drive = _tiny(tmp_path)
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    signals = result.signals
    assert list(signals.columns) == [
        "time_s",
        "speed_mps",
        "distance_m",
        "FL_volt_V",
        "FR_volt_V",
        "RL_volt_V",
        "RR_volt_V",
    ]
    truth = drive.truth
    n = len(signals)
    # strain samples after the last GPS sample have no speed: dropped, and counted
    dropped = result.quality[result.quality["check"] == "outside speed record"]
    assert int(dropped["n_affected"].iloc[0]) == len(drive.strain) - n
    assert 0 <= len(drive.strain) - n < 200 / 10  # less than one GPS interval of samples
    # GPS noise 0.05 m/s at 10 Hz, integrated: distance within 0.5 % of the truth at the end
    np.testing.assert_allclose(signals["distance_m"].iloc[-1], truth.distance_m[n - 1], rtol=5e-3)
    np.testing.assert_allclose(signals["speed_mps"], truth.speed_mps[:n], atol=0.25)
    # the CSV holds 5 decimals (10 uV)
    np.testing.assert_allclose(signals["FL_volt_V"], drive.strain["FL_V"][:n], atol=5.1e-6)


def test_millivolts_are_converted(tmp_path):
    paths, drive = _tiny(tmp_path)
    strain = paths.drive_file("tiny", "strain.csv")
    frame = pd.read_csv(strain)
    for wheel in ("FL", "FR", "RL", "RR"):
        frame[f"{wheel}_V"] *= 1000.0
    frame.to_csv(strain, index=False)
    meta_path = paths.drive_yaml("tiny")
    meta = yaml.safe_load(meta_path.read_text())
    meta["strain"]["unit"] = "mV"
    meta_path.write_text(yaml.safe_dump(meta))
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    n = len(result.signals)
    np.testing.assert_allclose(result.signals["FL_volt_V"], drive.strain["FL_V"][:n], atol=5.1e-6)


def test_onboard_heights_are_mapped_to_distance(tmp_path):
    paths, drive = _tiny(tmp_path, road_source="onboard")
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    profile = result.profile
    x = profile["distance_m"].to_numpy()
    assert np.all(np.diff(x) > 0)
    np.testing.assert_allclose(np.diff(x), 0.1, atol=1e-9)
    truth = np.interp(x, drive.truth.profile_distance_m, drive.truth.profile_m["left"])
    error = profile["left_height_m"].to_numpy() - truth
    # sensor noise 0.3 mm plus the GPS-integrated distance error on a class B road
    assert np.sqrt(np.mean(error**2)) < 1.5e-3
    standstill = result.quality[result.quality["check"] == "not advancing"]
    assert int(standstill["n_affected"].iloc[0]) > 0


def test_onboard_heights_keep_the_wheel_hop_band_on_the_distance_grid():
    """Heights sampled in time at 200 Hz, a 12 Hz (wheel-hop) road component at 25 m/s: on the
    0.1 m grid its amplitude is kept to 0.05 % (linear interpolation between samples would lose
    sinc^2(12/200) - 1 = -1.2 %), checked against the analytic profile at the grid points."""
    from pipeline.ingestion.preprocess import profile_from_time_axis

    speed_mps, rate_hz, hop_hz, amplitude_m = 25.0, 200.0, 12.0, 2e-3
    time_s = np.arange(0.0, 60.0, 1e-3)
    signals = pd.DataFrame({"time_s": time_s, "distance_m": speed_mps * time_s})
    height_time_s = np.arange(0.0, 60.0, 1.0 / rate_hz) + 0.37e-3  # not on the strain clock
    height_time_s = height_time_s[height_time_s <= time_s[-1]]
    wavenumber = 2 * np.pi * hop_hz / speed_mps  # rad/m
    heights = {
        "left": amplitude_m * np.sin(wavenumber * speed_mps * height_time_s),
        "right": amplitude_m * np.cos(wavenumber * speed_mps * height_time_s),
    }
    result = profile_from_time_axis(height_time_s, heights, signals, sample_interval_m=0.1)
    x = result.profile["distance_m"].to_numpy()
    inner = (x > 5.0) & (x < x[-1] - 5.0)
    for track, exact in (("left", np.sin), ("right", np.cos)):
        got = result.profile[f"{track}_height_m"].to_numpy()[inner]
        truth = amplitude_m * exact(wavenumber * x[inner])
        gain = float(np.dot(got, truth) / np.dot(truth, truth))
        assert abs(gain - 1.0) < 5e-4
        assert np.max(np.abs(got - truth)) < 5e-4 * amplitude_m * 10


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("missing_file", ["strain.csv", "no such file"]),
        ("misnamed_column", ["strain.csv", "column FL_V", "found columns"]),
        ("text_cell", ["strain.csv", "row 12, column RR_V", "expected a number", "'abc'"]),
        ("backwards", ["strain.csv", "row 40, column time_s", "backwards"]),
        ("duplicate_time", ["strain.csv", "row 40, column time_s", "repeated time"]),
        ("unknown_unit", ["drive.yaml", "key strain.unit", "'volts'"]),
        ("unknown_key", ["drive.yaml", "key strain.colour", "one of"]),
        ("unknown_vehicle", ["drive.yaml", "key vehicle", "'no-such-car'"]),
        ("kmh_declared_as_mps", ["speed.csv", "column speed_kmh", "within [0, 55.6]"]),
        ("semicolon", ["strain.csv", "delimiter"]),
        ("infinite", ["road.csv", "row 7, column left_mm", "finite"]),
        ("rate_jump", ["strain.csv", "row 501, column time_s", "sample-rate jump"]),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(tmp_path, capsys, case, expected):
    paths, _ = _tiny(tmp_path)
    folder = paths.drive_dir("tiny")
    strain, meta_path = folder / "strain.csv", folder / "drive.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    if case == "missing_file":
        strain.unlink()
    elif case == "misnamed_column":
        _edit_csv(strain, lambda lines: lines.__setitem__(0, lines[0].replace("FL_V", "FL_v")))
    elif case == "text_cell":
        _edit_csv(strain, lambda lines: lines.__setitem__(11, lines[11].rsplit(",", 1)[0] + ",abc"))
    elif case in ("backwards", "duplicate_time"):

        def swap(lines):
            previous = lines[38].split(",")[0]
            shift = "-0.001" if case == "backwards" else "0"
            value = float(previous) + float(shift)
            fields = lines[39].split(",")
            fields[0] = f"{value:.6f}"
            lines[39] = ",".join(fields)

        _edit_csv(strain, swap)
    elif case == "unknown_unit":
        meta["strain"]["unit"] = "volts"
    elif case == "unknown_key":
        meta["strain"]["colour"] = "red"
    elif case == "unknown_vehicle":
        meta["vehicle"] = "no-such-car"
    elif case == "kmh_declared_as_mps":
        meta["speed"]["unit"] = "m/s"  # the file holds km/h
    elif case == "semicolon":
        strain.write_text(strain.read_text().replace(",", ";"))
    elif case == "infinite":
        _edit_csv(
            folder / "road.csv",
            lambda lines: lines.__setitem__(
                6, lines[6].split(",")[0] + ",inf," + lines[6].split(",")[2]
            ),
        )
    elif case == "rate_jump":
        frame = pd.read_csv(strain)
        frame.loc[499:, "time_s"] += 0.5
        frame.to_csv(strain, index=False)
    meta_path.write_text(yaml.safe_dump(meta))
    code, err = _validate(paths, capsys)
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for fragment in expected:
        assert fragment in err, (fragment, err)


def test_failed_stage_writes_no_output(tmp_path, capsys):
    paths, _ = _tiny(tmp_path)
    params = yaml.safe_load(paths.params.read_text())
    params["drives"] = ["tiny"]
    paths.params.write_text(yaml.safe_dump(params))
    _edit_csv(
        paths.drive_file("tiny", "strain.csv"),
        lambda lines: lines.__setitem__(20, lines[20].rsplit(",", 1)[0] + ",x"),
    )
    code = main(["--root", str(paths.root), "stage", "ingest"])
    assert code == 2
    assert "row 21" in capsys.readouterr().err
    assert not (paths.processed / "signals").exists() or not any(
        (paths.processed / "signals").iterdir()
    )
    assert not any(paths.processed.rglob("*.tmp"))


def test_erd_road_input_gives_the_same_profile_as_csv(tmp_path):
    from pipeline.io.erd import write_erd

    paths, drive = _tiny(tmp_path)
    from_csv = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN).profile
    road = drive.road
    write_erd(
        paths.drive_file("tiny", "road.erd"),
        road["distance_m"].to_numpy(),
        {"LEFT": road["left_mm"].to_numpy() * 1e-3, "RIGHT": road["right_mm"].to_numpy() * 1e-3},
        title="tiny survey",
    )
    meta_path = paths.drive_yaml("tiny")
    meta = yaml.safe_load(meta_path.read_text())
    meta["road"] = {
        "file": "road.erd",
        "axis": "distance",
        "unit": "m",
        "tracks": {"left": "LEFT", "right": "RIGHT"},
    }
    meta_path.write_text(yaml.safe_dump(meta))
    from_erd = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN).profile
    np.testing.assert_allclose(from_erd["distance_m"], from_csv["distance_m"], atol=1e-6)
    # the ERD holds heights in mm with its own precision
    np.testing.assert_allclose(from_erd["left_height_m"], from_csv["left_height_m"], atol=1e-6)
    meta["road"]["tracks"]["left"] = "L"
    meta_path.write_text(yaml.safe_dump(meta))
    with pytest.raises(InputError, match=r"key road\.tracks\.left"):
        ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
