"""The same drive written as CSV, Parquet, MDF4 (asammdf's writer) and TDMS (npTDMS's writer),
and as CSVs the way loggers write them (semicolons, decimal commas, unit rows, comments,
Latin-1, clock offsets, epoch times, scaled and inverted channels): ingest gives the same
signals and profile from every one."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from asammdf import MDF, Signal
from nptdms import ChannelObject, TdmsWriter

from pipeline.config import IngestSettings, load_config
from pipeline.errors import InputError
from pipeline.ingestion.drive import ingest_drive
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan

ROOT = Path(__file__).resolve().parents[1]
#: The shipped params.yaml's speed plan (the test repositories copy it).
PLAN = speed_plan(load_config(ROOT / "params.yaml"))
BASE = ROOT / "tests" / "bad_inputs" / "base"
WHEELS = ("FL", "FR", "RL", "RR")


def _repo(tmp_path: Path) -> Paths:
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    shutil.copytree(BASE, tmp_path / "raw" / "drives" / "tiny")
    return Paths.at(tmp_path)


def _frames():
    return (
        pd.read_csv(BASE / "strain.csv"),
        pd.read_csv(BASE / "speed.csv"),
        pd.read_csv(BASE / "road.csv"),
    )


def _meta(paths: Paths) -> dict:
    return yaml.safe_load(paths.drive_yaml("tiny").read_text())


def _write_meta(paths: Paths, meta: dict) -> None:
    paths.drive_yaml("tiny").write_text(yaml.safe_dump(meta, sort_keys=False))


def _ingest(paths: Paths):
    return ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return _ingest(_repo(tmp_path_factory.mktemp("csv")))


def _same(result, reference, exact=True, atol=1e-9):
    if exact:
        pd.testing.assert_frame_equal(result.signals, reference.signals)
        pd.testing.assert_frame_equal(result.profile, reference.profile)
    else:
        pd.testing.assert_frame_equal(result.signals, reference.signals, rtol=0, atol=atol)
        pd.testing.assert_frame_equal(result.profile, reference.profile, rtol=0, atol=atol)
    pd.testing.assert_frame_equal(result.quality, reference.quality)


#: What a logger leaves in a sample it marks invalid (``_write_mdf``'s ``invalid``): never read.
INVALID_FILL = {"strain": 99.0, "speed": -1.0}


def _marked(values: np.ndarray, invalid, kind: str):
    """``values`` with the samples of the bool mask ``invalid`` overwritten, and the mask."""
    if invalid is None or not np.any(invalid):
        return values, None
    values = values.copy()
    values[invalid] = INVALID_FILL[kind]
    return values, invalid


def _write_mdf(
    path: Path, strain, speed, road, *, units=None, version="4.10", invalid=None
) -> None:
    """The drive as one MDF file (strain, speed and road in their own groups); ``invalid``
    maps a wheel or ``"speed"`` to a bool mask of samples written with invalidation bits."""
    units, invalid = units or {}, invalid or {}
    mdf = MDF(version=version)
    t = strain["time_s"].to_numpy()
    signals = []
    for w in WHEELS:
        values, bits = _marked(strain[f"{w}_V"].to_numpy(), invalid.get(w), "strain")
        signals.append(
            Signal(values, t, name=f"{w}_V", unit=units.get("strain", "V"), invalidation_bits=bits)
        )
    mdf.append(signals, comment="strain")
    kmh, bits = _marked(speed["speed_kmh"].to_numpy(), invalid.get("speed"), "speed")
    mdf.append(
        [
            Signal(
                kmh,
                speed["time_s"].to_numpy(),
                name="speed",
                unit=units.get("speed", "km/h"),
                invalidation_bits=bits,
            )
        ],
        comment="speed",
    )
    index = np.arange(len(road), dtype=float)
    mdf.append(
        [
            Signal(road["distance_m"].to_numpy(), index, name="distance", unit="m"),
            Signal(road["left_mm"].to_numpy(), index, name="left", unit="mm"),
            Signal(road["right_mm"].to_numpy(), index, name="right", unit="mm"),
        ],
        comment="road",
    )
    mdf.save(path, overwrite=True)
    mdf.close()


def _mdf_meta(meta: dict, file: str) -> dict:
    meta["strain"] = {
        "file": file,
        "unit": "V",
        "channels": {w: f"{w}_V" for w in WHEELS},
        "gauges": meta["strain"]["gauges"],
    }
    meta["speed"] = {"file": file, "column": "speed", "unit": "km/h"}
    meta["road"] = {
        "file": file,
        "axis": "distance",
        "axis_unit": "m",
        "unit": "mm",
        "tracks": {"left": "left", "right": "right"},
    }
    return meta


def test_parquet_gives_the_same_outputs(tmp_path, reference):
    paths = _repo(tmp_path)
    strain, speed, road = _frames()
    folder = paths.drive_dir("tiny")
    for name, frame in (("strain", strain), ("speed", speed), ("road", road)):
        frame.to_parquet(folder / f"{name}.parquet")
    meta = _meta(paths)
    for key in ("strain", "speed", "road"):
        meta[key]["file"] = f"{key}.parquet"
    _write_meta(paths, meta)
    _same(_ingest(paths), reference)


@pytest.mark.parametrize("version", ["4.10", "3.30"], ids=["mdf4", "mdf3"])
def test_mdf_written_by_asammdf_gives_the_same_outputs(tmp_path, reference, version):
    paths = _repo(tmp_path)
    name = "drive.mf4" if version.startswith("4") else "drive.mdf"
    _write_mdf(paths.drive_dir("tiny") / name, *_frames(), version=version)
    _write_meta(paths, _mdf_meta(_meta(paths), name))
    _same(_ingest(paths), reference)


def test_tdms_on_car_heights_on_the_waveform_time_axis(tmp_path):
    """Road heights measured on the car, as TDMS waveforms: the profile is the CSV's."""
    paths = _repo(tmp_path)
    t = np.arange(0.0, 26.0, 0.01)
    rng = np.random.default_rng(1)
    left, right = rng.normal(0, 3, t.size), rng.normal(0, 3, t.size)
    folder = paths.drive_dir("tiny")
    pd.DataFrame({"time_s": t, "left_mm": left, "right_mm": right}).to_csv(
        folder / "heights.csv", index=False, float_format="%.17g"
    )
    meta = _meta(paths)
    meta["road"] = {
        "file": "heights.csv",
        "axis": "time_s",
        "axis_unit": "s",
        "unit": "mm",
        "tracks": {"left": "left_mm", "right": "right_mm"},
    }
    _write_meta(paths, meta)
    reference = _ingest(paths)
    timing = {"wf_start_offset": 0.0, "wf_increment": 0.01, "unit_string": "mm"}
    with TdmsWriter(folder / "heights.tdms") as writer:
        writer.write_segment(
            [
                ChannelObject("heights", "left", left, properties=timing),
                ChannelObject("heights", "right", right, properties=timing),
            ]
        )
    meta["road"] = {
        "file": "heights.tdms",
        "axis_unit": "s",
        "unit": "mm",
        "tracks": {"left": "heights/left", "right": "heights/right"},
    }
    _write_meta(paths, meta)
    # waveform times are k * 0.01, the CSV's the same numbers printed: equal to 1e-12 s
    _same(_ingest(paths), reference, exact=False, atol=1e-9)


def test_mdf4_unit_in_channel_metadata_must_match_drive_yaml(tmp_path):
    paths = _repo(tmp_path)
    _write_mdf(paths.drive_dir("tiny") / "drive.mf4", *_frames(), units={"speed": "m/s"})
    _write_meta(paths, _mdf_meta(_meta(paths), "drive.mf4"))
    with pytest.raises(InputError) as error:
        _ingest(paths)
    text = str(error.value)
    assert "drive.mf4, channel speed" in text and "key speed.unit" in text
    assert "'m/s' in the file's channel metadata (set speed.unit: m/s" in text


def test_mdf4_channel_in_two_groups_needs_a_group(tmp_path, reference):
    paths = _repo(tmp_path)
    strain, speed, road = _frames()
    path = paths.drive_dir("tiny") / "drive.mf4"
    _write_mdf(path, strain, speed, road)
    mdf = MDF(path)
    other = speed.copy()
    mdf.append(
        [Signal(other["speed_kmh"].to_numpy() * 0, other["time_s"].to_numpy(), name="speed")]
    )
    mdf.save(path, overwrite=True)
    mdf.close()
    meta = _mdf_meta(_meta(paths), "drive.mf4")
    _write_meta(paths, meta)
    with pytest.raises(InputError, match=r"in groups \[1, 3\] \(set .* key speed.group\)"):
        _ingest(paths)
    meta["speed"]["group"] = "speed"  # the channel group's comment
    _write_meta(paths, meta)
    _same(_ingest(paths), reference)


def _write_tdms(path: Path, strain, speed, road, *, waveform: bool) -> None:
    objects = []
    t = strain["time_s"].to_numpy()
    if waveform:
        timing = {"wf_start_offset": float(t[0]), "wf_increment": 0.005}
    else:
        timing = {}
        objects.append(ChannelObject("strain", "time", t, properties={"unit_string": "s"}))
    for w in WHEELS:
        props = {"unit_string": "V", **timing}
        objects.append(ChannelObject("strain", f"{w}_V", strain[f"{w}_V"].to_numpy(), props))
    objects.append(ChannelObject("speed", "time", speed["time_s"].to_numpy()))
    objects.append(
        ChannelObject(
            "speed", "speed", speed["speed_kmh"].to_numpy(), properties={"unit_string": "km/h"}
        )
    )
    for name, column in (("distance", "distance_m"), ("left", "left_mm"), ("right", "right_mm")):
        objects.append(
            ChannelObject("road", name, road[column].to_numpy(), properties={"wf_increment": 1.0})
        )
    with TdmsWriter(path) as writer:
        writer.write_segment(objects)


@pytest.mark.parametrize("waveform", [False, True], ids=["time-channel", "waveform-timing"])
def test_tdms_written_by_nptdms_gives_the_same_outputs(tmp_path, reference, waveform):
    paths = _repo(tmp_path)
    _write_tdms(paths.drive_dir("tiny") / "drive.tdms", *_frames(), waveform=waveform)
    meta = _meta(paths)
    meta["strain"] = {
        "file": "drive.tdms",
        "group": "strain",
        "unit": "V",
        "channels": {w: f"{w}_V" for w in WHEELS},
        "gauges": meta["strain"]["gauges"],
    }
    if not waveform:
        meta["strain"]["time"] = "time"
    meta["speed"] = {"file": "drive.tdms", "time": "speed/time", "column": "speed/speed"}
    meta["speed"]["unit"] = "km/h"
    meta["road"] = {
        "file": "drive.tdms",
        "axis": "road/distance",
        "axis_unit": "m",
        "unit": "mm",
        "tracks": {"left": "road/left", "right": "road/right"},
    }
    _write_meta(paths, meta)
    # waveform times are start + k * increment, the CSV's are rounded decimals: 1e-12 s apart
    _same(_ingest(paths), reference, exact=not waveform)


def test_logger_csv_dialect_gives_the_same_outputs(tmp_path, reference):
    """Semicolons, decimal commas, a preamble, a unit row, comment lines, Latin-1."""
    paths = _repo(tmp_path)
    folder = paths.drive_dir("tiny")
    lines = (folder / "strain.csv").read_text().splitlines()
    body = [line.replace(",", ";").replace(".", ",") for line in lines[1:]]
    body.insert(1000, "# marker: Messstelle Süd")
    text = "\n".join(
        [
            "Logger: DAQ-9 Süd",
            "Start: 2026-12-01 10:00:00",
            lines[0].replace(",", ";"),
            "s;V;V;V;V",
            *body,
        ]
    )
    (folder / "strain.csv").write_bytes(text.encode("latin-1"))
    meta = _meta(paths)
    meta["strain"]["csv"] = {
        "delimiter": ";",
        "decimal": ",",
        "header_line": 3,
        "units_line": 4,
        "comment": "#",
        "encoding": "latin-1",
    }
    _write_meta(paths, meta)
    _same(_ingest(paths), reference)


def test_logger_csv_errors_name_the_file_line(tmp_path):
    paths = _repo(tmp_path)
    folder = paths.drive_dir("tiny")
    lines = (folder / "strain.csv").read_text().splitlines()
    lines[10] = lines[10].replace("3.", "x", 1)  # line 11 of the original data
    text = "\n".join(["# preamble", "# more", lines[0], *lines[1:6], "# note", *lines[6:]])
    (folder / "strain.csv").write_text(text + "\n")
    meta = _meta(paths)
    meta["strain"]["csv"] = {"header_line": 3, "comment": "#"}
    _write_meta(paths, meta)
    with pytest.raises(InputError, match=r"strain.csv, row 14, column FL_V: expected a number"):
        _ingest(paths)


def test_unit_row_must_match_the_declared_unit(tmp_path):
    paths = _repo(tmp_path)
    folder = paths.drive_dir("tiny")
    lines = (folder / "strain.csv").read_text().splitlines()
    (folder / "strain.csv").write_text("\n".join([lines[0], "s,mV,mV,mV,mV", *lines[1:]]) + "\n")
    meta = _meta(paths)
    meta["strain"]["csv"] = {"units_line": 2}
    _write_meta(paths, meta)
    with pytest.raises(InputError, match=r"channel FL_V: expected the unit 'V' .* strain.unit"):
        _ingest(paths)


def test_clock_offset_epoch_times_gain_offset_sign(tmp_path, reference):
    paths = _repo(tmp_path)
    folder = paths.drive_dir("tiny")
    strain, speed, _ = _frames()
    epoch = 1_796_112_000.0  # 2026-12-01 (Unix s)
    strain["time_s"] = strain["time_s"] * 1000 + epoch * 1000  # epoch ms
    strain["FR_V"] = -1000.0 * strain["FR_V"] + 12.0  # an inverted mV channel with an offset
    speed["time_s"] = speed["time_s"] + epoch + 2.5  # the GPS clock is 2.5 s ahead
    strain.to_csv(folder / "strain.csv", index=False, float_format="%.6f")
    speed.to_csv(folder / "speed.csv", index=False)
    meta = _meta(paths)
    meta["strain"].update(time_unit="ms", epoch=True)
    meta["strain"]["channels"]["FR"] = {"name": "FR_V", "gain": 0.001, "offset": -0.012, "sign": -1}
    meta["speed"].update(epoch=True, time_offset_s=-2.5)
    _write_meta(paths, meta)
    result = _ingest(paths)
    # epoch times in float64 are quantised to 0.24 us (at 1.8e9 s); distances then by ~1e-6 m
    _same(result, reference, exact=False, atol=1e-5)


def test_epoch_in_one_source_only_is_refused(tmp_path):
    paths = _repo(tmp_path)
    meta = _meta(paths)
    meta["speed"]["epoch"] = True
    _write_meta(paths, meta)
    with pytest.raises(InputError, match=r"key speed.epoch: expected epoch times in the strain"):
        _ingest(paths)


def test_static_load_check_runs_on_an_ingest_result(tmp_path):
    """What `validate` can call once the gauges are fitted: V declared as mV is refused."""
    from pipeline.cli import main
    from pipeline.stages.loads import drive_loads

    paths = _repo(tmp_path)
    assert main(["--root", str(tmp_path), "stage", "calibrate"]) == 0
    meta = _meta(paths)
    meta["strain"]["unit"] = "mV"
    _write_meta(paths, meta)
    result = _ingest(paths)
    with pytest.raises(InputError, match=r"-117 %\) \(voltages in V declared as mV\? set strain"):
        drive_loads(
            paths, "tiny", 0.3, max_static_load_error=0.25, meta=result.meta, signals=result.signals
        )


def test_two_mdf_files_on_their_start_times(tmp_path, reference):
    """Strain and speed from two loggers' MDF4 files whose clocks started 2.5 s apart:
    ``epoch: true`` puts both on the file start time plus the master channel."""
    import datetime as dt

    paths = _repo(tmp_path)
    strain, speed, _ = _frames()
    folder = paths.drive_dir("tiny")
    start = dt.datetime(2026, 12, 1, 9, 30, tzinfo=dt.UTC)
    for name, frame, columns, offset in (
        ("strain.mf4", strain, [f"{w}_V" for w in WHEELS], 0.0),
        ("speed.mf4", speed, ["speed_kmh"], 2.5),
    ):
        mdf = MDF(version="4.10")
        mdf.header.start_time = start + dt.timedelta(seconds=offset)
        t = frame["time_s"].to_numpy() - offset
        mdf.append([Signal(frame[c].to_numpy(), t, name=c) for c in columns])
        mdf.save(folder / name, overwrite=True)
        mdf.close()
    meta = _meta(paths)
    meta["strain"] = {**meta["strain"], "file": "strain.mf4", "epoch": True}
    del meta["strain"]["time"], meta["strain"]["time_unit"]
    meta["speed"] = {"file": "speed.mf4", "epoch": True, "column": "speed_kmh", "unit": "km/h"}
    _write_meta(paths, meta)
    _same(_ingest(paths), reference, exact=False, atol=1e-5)


def test_drive_folder_outside_the_repository(tmp_path, reference):
    """read_drive_yaml with a folder: a drive fresh from the car, checked where it lies."""
    from pipeline.io.drive import read_drive_yaml

    (tmp_path / "repo").mkdir()
    paths = _repo(tmp_path / "repo")
    outside = tmp_path / "usb" / "tiny"
    shutil.copytree(BASE, outside)
    meta = read_drive_yaml(paths, "tiny", outside / "drive.yaml", folder=outside)
    assert meta.strain.file == (outside / "strain.csv").resolve()
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN, meta=meta)
    _same(result, reference)
    (outside / "drive.yaml").write_text(
        (outside / "drive.yaml")
        .read_text()
        .replace("file: road.csv", "file: ../../repo/params.yaml")
    )
    with pytest.raises(
        InputError, match=r"key road\.file: expected a file inside the drive folder"
    ):
        read_drive_yaml(paths, "tiny", outside / "drive.yaml", folder=outside)
