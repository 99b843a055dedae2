"""The ``iri`` subcommand on CSV, whitespace text and ERD files."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.commands import iri as iri_command
from pipeline.errors import InputError
from pipeline.io.erd import write_erd
from pipeline.road.iri import iri

REFERENCE = Path(__file__).resolve().parent / "data" / "road"


def _run(argv: list[str], capsys) -> tuple[int, str]:
    parser = argparse.ArgumentParser(prog="pipeline")
    iri_command.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["iri", *argv])
    code = args.func(args)
    return code, capsys.readouterr().out


def test_sorel_text_file_json(capsys):
    code, out = _run([str(REFERENCE / "sorel_profile_1.txt"), "--json"], capsys)
    assert code == 0
    result = json.loads(out)
    assert list(result) == ["tracks"] and list(result["tracks"]) == ["height"]
    track = result["tracks"]["height"]
    assert track["overall_m_per_km"] == pytest.approx(3.3355, abs=1e-4)
    (segment,) = track["segments"]
    assert (segment["start_m"], segment["end_m"]) == (478.0, 1022.0)
    assert segment["iri_m_per_km"] == pytest.approx(track["overall_m_per_km"], rel=1e-12)
    assert out == json.dumps(result, indent=2, sort_keys=True) + "\n"


def test_csv_two_tracks_segments_start_and_units(tmp_path, capsys):
    rng = np.random.default_rng(0)
    distance = 0.1 * np.arange(3001)
    left = np.cumsum(rng.standard_normal(distance.size)) * 0.3
    right = np.cumsum(rng.standard_normal(distance.size)) * 0.3
    path = tmp_path / "profile.csv"
    rows = "\n".join(f"{a},{b},{c}" for a, b, c in zip(distance, left, right, strict=True))
    path.write_text("distance_m,Left_mm,Right_mm\n" + rows)
    code, out = _run(
        [str(path), "--segment-length", "50", "--start", "20", "--units", "mm", "--json"], capsys
    )
    assert code == 0
    tracks = json.loads(out)["tracks"]
    assert list(tracks) == ["Left_mm", "Right_mm"]
    expected = iri(distance, left / 1000, segment_length_m=50.0, start_m=20.0)
    got = tracks["Left_mm"]
    assert got["overall_m_per_km"] == pytest.approx(expected.overall_m_per_km, rel=1e-12)
    assert [s["start_m"] for s in got["segments"]] == [20.0, 70.0, 120.0, 170.0, 220.0, 270.0]
    assert got["segments"][-1]["end_m"] == pytest.approx(300.0)
    np.testing.assert_allclose(
        [s["iri_m_per_km"] for s in got["segments"]], expected.segment_iri_m_per_km, rtol=1e-12
    )
    code, text = _run([str(path), "--units", "mm"], capsys)
    assert "Left_mm: IRI" in text and "Right_mm: IRI" in text


def test_erd_file_uses_header_units_and_names(tmp_path, capsys):
    data = np.loadtxt(REFERENCE / "sorel_profile_1.txt")
    path = tmp_path / "sorel.erd"
    write_erd(path, data[:, 0], {"Elev": data[:, 1] - 583.0}, height_unit="mm")
    _, out = _run([str(path), "--json", "--units", "ft"], capsys)  # --units ignored
    track = json.loads(out)["tracks"]["Elev"]
    assert track["overall_m_per_km"] == pytest.approx(3.3355, abs=1e-4)


def test_feet_units(tmp_path, capsys):
    data = np.loadtxt(REFERENCE / "sorel_profile_1.txt")
    path = tmp_path / "feet.txt"
    np.savetxt(path, np.column_stack([data[:, 0] / 0.3048, data[:, 1] / 0.3048]))
    _, out = _run([str(path), "--units", "ft", "--json"], capsys)
    assert json.loads(out)["tracks"]["height"]["overall_m_per_km"] == pytest.approx(
        3.3355, abs=1e-4
    )


@pytest.mark.parametrize(
    ("content", "extra", "where"),
    [
        ("distance,h\n0,1\n1,x\n", [], "line 3"),
        ("distance,h\n0,1\n1\n", [], "line 3"),
        ("distance,h\n0,1\n", [], ""),
        ("distance,h\n0,1\n0,2\n1,3\n", [], "data row 2"),
        ("distance,h\n0,1\n1,2\n2,3\n", ["--start", "5"], ""),
        ("distance,h\n0,1\n1,2\n2,3\n", ["--segment-length", "-1"], ""),
        ("distance\n0\n1\n", [], "line 1"),
    ],
)
def test_bad_input_raises_input_error(tmp_path, capsys, content, extra, where):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(InputError) as info:
        _run([str(path), *extra], capsys)
    assert info.value.where == where


def test_missing_file(tmp_path, capsys):
    with pytest.raises(InputError):
        _run([str(tmp_path / "none.csv")], capsys)
