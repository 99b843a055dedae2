"""``import``: an MDF4 and a TDMS file (written here by asammdf's and npTDMS's writers) plus a
road CSV are listed, registered with a guessed drive.yaml that ``validate`` refuses until the
guesses are confirmed, and then ingest to the same signals as the CSV original."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from asammdf import MDF, Signal
from nptdms import ChannelObject, TdmsWriter

from pipeline.cli import main
from pipeline.commands.import_ import wheel_of
from pipeline.config import IngestSettings, load_config
from pipeline.ingestion.drive import ingest_drive
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan

ROOT = Path(__file__).resolve().parents[1]
#: The shipped params.yaml's speed plan (the test repositories copy it).
PLAN = speed_plan(load_config(ROOT / "params.yaml"))
BASE = ROOT / "tests" / "bad_inputs" / "base"
WHEELS = ("FL", "FR", "RL", "RR")


def _repo(tmp_path: Path) -> Path:
    root = tmp_path / "repo"
    root.mkdir()
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = ["tiny"]
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    shutil.copytree(ROOT / "raw" / "vehicles", root / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", root / "raw" / "calibration")
    shutil.copytree(BASE, root / "raw" / "drives" / "tiny")
    return root


def _mdf(path: Path) -> None:
    strain = pd.read_csv(BASE / "strain.csv")
    speed = pd.read_csv(BASE / "speed.csv")
    mdf = MDF(version="4.10")
    t = strain["time_s"].to_numpy()
    mdf.append(
        [Signal(strain[f"{w}_V"].to_numpy(), t, name=f"strain_{w}", unit="V") for w in WHEELS],
        comment="strain",
    )
    mdf.append(
        [
            Signal(
                speed["speed_kmh"].to_numpy(),
                speed["time_s"].to_numpy(),
                name="vehicle_speed",
                unit="km/h",
            )
        ],
        comment="CAN",
    )
    mdf.save(path, overwrite=True)
    mdf.close()


def _tdms(path: Path) -> None:
    strain = pd.read_csv(BASE / "strain.csv")
    speed = pd.read_csv(BASE / "speed.csv")
    objects = [ChannelObject("strain", "time", strain["time_s"].to_numpy())]
    names = {"FL": "front left", "FR": "front right", "RL": "rear left", "RR": "rear right"}
    for w in WHEELS:
        props = {"unit_string": "V"}
        objects.append(ChannelObject("strain", names[w], strain[f"{w}_V"].to_numpy(), props))
    objects.append(ChannelObject("gps", "time", speed["time_s"].to_numpy()))
    objects.append(
        ChannelObject("gps", "Speed", speed["speed_kmh"].to_numpy(), {"unit_string": "km/h"})
    )
    with TdmsWriter(path) as writer:
        writer.write_segment(objects)


def test_wheel_names():
    assert [wheel_of(n) for n in ("FL_V", "strain_fr", "Rear Left", "hr_mV", "speed")] == [
        "FL",
        "FR",
        "RL",
        "RR",
        None,
    ]


@pytest.mark.parametrize("kind", ["mdf", "tdms"])
def test_import_lists_guesses_and_after_confirmation_ingests(tmp_path, capsys, kind):
    root = _repo(tmp_path)
    source = tmp_path / ("logger.mf4" if kind == "mdf" else "logger.tdms")
    (_mdf if kind == "mdf" else _tdms)(source)
    argv = ["--root", str(root), "import", str(source), str(BASE / "road.csv"), "--drive", "imp"]
    assert main([*argv, "--vehicle", "sample-sedan", "--date", "2026-12-01"]) == 0
    out = capsys.readouterr().out
    # the listing: channels with unit, rate and length
    assert "vehicle_speed" in out or "gps/Speed" in out
    assert "km/h" in out and "200" in out and "5355" in out
    assert "added imp to" in out
    params = yaml.safe_load((root / "params.yaml").read_text())
    assert params["drives"] == ["tiny", "imp"]
    drive_yaml = root / "raw" / "drives" / "imp" / "drive.yaml"
    meta = yaml.safe_load(drive_yaml.read_text())
    assert meta["strain"]["gauges"] == {w: f"G-{w}-01" for w in WHEELS}
    assert "strain.gauges" in meta["guessed"]
    assert meta["road"]["tracks"] == {"left": "left_mm", "right": "right_mm"}

    # validate says what is still to check
    validate = ["--root", str(root), "validate", str(drive_yaml.parent)]
    assert main(validate) == 2
    err = capsys.readouterr().err
    assert "drive.yaml, key guessed" in err and "strain.gauges" in err

    # the user confirms the guesses: the drive validates and ingests as the CSV original does
    meta.pop("guessed")
    drive_yaml.write_text(yaml.safe_dump(meta, sort_keys=False))
    assert main(validate) == 0, capsys.readouterr().err
    paths = Paths.at(root)
    ours = ingest_drive(paths, "imp", IngestSettings(), plan=PLAN)
    reference = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    pd.testing.assert_frame_equal(ours.signals, reference.signals)
    pd.testing.assert_frame_equal(ours.profile, reference.profile)
    assert main(["--root", str(root), "stage", "ingest"]) == 0
    assert (root / "processed" / "signals" / "imp.parquet").is_file()


@pytest.mark.slow
def test_imported_mdf_drive_runs_end_to_end(tmp_path, capsys):
    root = _repo(tmp_path)
    source = tmp_path / "logger.mf4"
    _mdf(source)
    argv = ["--root", str(root), "import", str(source), str(BASE / "road.csv"), "--drive", "imp"]
    assert main([*argv, "--vehicle", "sample-sedan", "--date", "2026-12-01"]) == 0
    drive_yaml = root / "raw" / "drives" / "imp" / "drive.yaml"
    meta = yaml.safe_load(drive_yaml.read_text())
    meta.pop("guessed")
    drive_yaml.write_text(yaml.safe_dump(meta, sort_keys=False))
    assert main(["--root", str(root), "run", "--drive", "imp"]) == 0, capsys.readouterr().err
    metrics = root / "processed" / "metrics" / "imp.json"
    assert metrics.is_file()
    assert np.isfinite(
        pd.read_parquet(root / "processed" / "loads" / "imp.parquet")["FL_load_N"]
    ).all()


def test_import_list_only_writes_nothing(tmp_path, capsys):
    root = _repo(tmp_path)
    source = tmp_path / "logger.mf4"
    _mdf(source)
    argv = ["--root", str(root), "import", str(source), "--drive", "x", "--list"]
    assert main(argv) == 0
    assert "strain_FL" in capsys.readouterr().out
    assert not (root / "raw" / "drives" / "x").exists()


def test_import_finds_iso8601_time_columns(tmp_path, capsys):
    root = _repo(tmp_path)
    start = np.datetime64("2026-12-01T08:30:00.000", "ms")
    for name in ("strain", "speed"):
        frame = pd.read_csv(BASE / f"{name}.csv")
        ms = np.rint(frame["time_s"].to_numpy() * 1000).astype("int64").astype("timedelta64[ms]")
        frame["time_s"] = [f"{s}Z" for s in np.datetime_as_string(start + ms, unit="ms")]
        frame.rename(columns={"time_s": "timestamp"}).to_csv(tmp_path / f"{name}.csv", index=False)
    files = [str(tmp_path / "strain.csv"), str(tmp_path / "speed.csv"), str(BASE / "road.csv")]
    argv = ["--root", str(root), "import", *files, "--drive", "imp"]
    assert main([*argv, "--vehicle", "sample-sedan", "--date", "2026-12-01"]) == 0
    out = capsys.readouterr().out
    # the strain rate from the parsed timestamps (epoch seconds in float64 resolve 0.24 us)
    line = next(x for x in out.splitlines() if x.split()[:1] == ["FL_V"])
    assert abs(float(line.split()[2]) - 200.0) < 0.01
    drive_yaml = root / "raw" / "drives" / "imp" / "drive.yaml"
    meta = yaml.safe_load(drive_yaml.read_text())
    for key in ("strain", "speed"):
        assert meta[key]["time"] == "timestamp"
        assert meta[key]["time_format"] == "iso8601"
        assert "time_unit" not in meta[key]
    meta.pop("guessed")
    drive_yaml.write_text(yaml.safe_dump(meta, sort_keys=False))
    assert main(["--root", str(root), "validate", str(drive_yaml.parent)]) == 0
    paths = Paths.at(root)
    ours = ingest_drive(paths, "imp", IngestSettings(), plan=PLAN)
    reference = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    pd.testing.assert_frame_equal(ours.signals, reference.signals, rtol=0, atol=1e-5)
