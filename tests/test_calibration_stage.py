"""Calibration files, stage, command and report on a temporary repository layout."""

from __future__ import annotations

import argparse
import datetime as dt
import json

import numpy as np
import pandas as pd
import pytest

from pipeline.calibration.fit import fit_session
from pipeline.calibration.select import select_fit
from pipeline.calibration.settings import CalibrationSettings
from pipeline.commands import calibrate as command
from pipeline.errors import InputError
from pipeline.io.calibration import SESSION_ROW_OFFSET, read_gauge_fits, read_session
from pipeline.io.parquet import read_table
from pipeline.paths import Paths
from pipeline.report.calibration import write_calibration_page
from pipeline.stages import calibrate as stage
from pipeline.synth.gauge import calibration_session, random_gauge_curve


def _write_session(paths: Paths, gauge: str, date: str, seed: int, order: int = 2) -> None:
    rng = np.random.default_rng(seed)
    frame = calibration_session(random_gauge_curve(rng, order=order), rng)
    target = paths.calibration_session(gauge, date)
    target.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(target, index=False)


@pytest.fixture
def repo(tmp_path) -> Paths:
    paths = Paths.at(tmp_path)
    _write_session(paths, "G-FL-01", "2026-01-10", 1)
    _write_session(paths, "G-FL-01", "2026-06-01", 2)
    _write_session(paths, "G-FR-01", "2026-02-01", 3, order=1)
    return paths


def _cli(paths: Paths, *argv: str) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--root", default=".")  # as in pipeline/cli.py
    command.add_parser(parser.add_subparsers())
    args = parser.parse_args(["--root", str(paths.root), "calibrate", *argv])
    return args.func(args)


def test_stage_writes_json_and_table_deterministically(repo: Paths) -> None:
    stage.run(repo, CalibrationSettings())
    payload = json.loads(repo.calibration_json("G-FL-01").read_text())
    sessions = payload["sessions"]
    assert [s["valid_from"] for s in sessions] == ["2026-01-10", "2026-06-01"]
    assert [s["valid_until"] for s in sessions] == ["2026-06-01", None]
    table = read_table(repo.calibration_fits)
    assert list(table["gauge_id"]) == ["G-FL-01", "G-FL-01", "G-FR-01"]
    assert list(table["model"]) == ["quadratic", "quadratic", "linear"]
    first = repo.calibration_json("G-FL-01").read_bytes(), repo.calibration_fits.read_bytes()
    stage.run(repo, CalibrationSettings())
    assert (repo.calibration_json("G-FL-01").read_bytes(), repo.calibration_fits.read_bytes()) == (
        first
    )
    fits = read_gauge_fits(repo.calibration_json("G-FL-01"))
    chosen = select_fit(fits, dt.date(2026, 5, 1), gauge_id="G-FL-01", drive_id="d")
    assert chosen.session_date == dt.date(2026, 1, 10)
    with pytest.raises(InputError, match=r"G-FL-01.*drive d"):
        select_fit(fits, dt.date(2025, 12, 31), gauge_id="G-FL-01", drive_id="d")


def test_read_session_errors(repo: Paths, tmp_path) -> None:
    path = repo.calibration_session("G-FL-01", "2026-01-10")
    frame = read_session(path)  # the table as read; its readings are checked by the fit
    assert list(frame.columns) == ["load_kg", "voltage_V", "direction", "cycle"]
    fit = fit_session(frame, source=str(path), row_offset=SESSION_ROW_OFFSET)
    assert fit.n_points == len(frame)
    future = repo.calibration_session("G-FL-01", "2099-01-01")
    future.write_text(repo.calibration_session("G-FL-01", "2026-01-10").read_text())
    with pytest.raises(InputError, match="session date"):
        read_session(future, today=dt.date(2026, 12, 1))
    bad = tmp_path / "bad.csv"
    bad.write_text("load_kg,voltage_V,direction,cycle\n0,0.4,up,1\nten,1.2,up,1\n100,1.2,down,1\n")
    with pytest.raises(InputError, match=r"row 3, column load_kg.*'ten'"):
        fit_session(read_session(bad), source=str(bad), row_offset=SESSION_ROW_OFFSET)


def _count_validations(monkeypatch) -> list[str]:
    """Record every call of validate_session, under whatever name a module imported it."""
    import sys

    from pipeline.calibration import session

    original = session.validate_session
    calls: list[str] = []

    def counted(frame, *, source, **kwargs):
        calls.append(source)
        return original(frame, source=source, **kwargs)

    for module in list(sys.modules.values()):
        if getattr(module, "validate_session", None) is original:
            monkeypatch.setattr(module, "validate_session", counted)
    return calls


def test_each_session_is_validated_once_and_a_bad_one_refused(repo: Paths, monkeypatch) -> None:
    """The stage and the command read a session and fit it: one validation per session."""
    calls = _count_validations(monkeypatch)
    stage.run(repo, CalibrationSettings())
    assert sorted(calls) == sorted(
        str(p.relative_to(repo.root)) for p in repo.raw_calibration.rglob("*.csv")
    )
    calls.clear()
    source = repo.calibration_session("G-FR-01", "2026-02-01")
    assert _cli(repo, "fit", "--data", str(source), "--json") == 0
    assert calls == [str(source)]
    # a bad reading in a session is refused by that one validation, naming its line
    text = source.read_text().splitlines()
    cells = text[3].split(",")
    cells[1] = "n/a"
    text[3] = ",".join(cells)
    source.write_text("\n".join(text) + "\n")
    calls.clear()
    with pytest.raises(InputError, match=r"row 4, column voltage_V.*'n/a'"):
        stage.run(repo, CalibrationSettings())
    assert calls.count(str(source.relative_to(repo.root))) == 1


def test_command_fit_data_show_and_refit(repo: Paths, tmp_path, capsys) -> None:
    source = repo.calibration_session("G-FR-01", "2026-02-01")
    assert _cli(repo, "fit", "--data", str(source), "--json") == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "model",
        "order",
        "hysteresis",
        "coefficients",
        "r_squared",
        "linearity_pct_fs",
        "hysteresis_pct_fs",
        "residual_sd_V",
    ):
        assert key in out
    assert out["model"] == "linear" and len(out["coefficients"]) == 2
    assert not repo.calibration_dir.exists()  # fit --data records nothing

    assert _cli(repo, "fit") == 0
    capsys.readouterr()
    assert _cli(repo, "show", "G-FL-01", "--json") == 0
    shown = json.loads(capsys.readouterr().out)
    assert [s["session_date"] for s in shown] == ["2026-01-10", "2026-06-01"]

    rng = np.random.default_rng(9)
    new = tmp_path / "new.csv"
    calibration_session(random_gauge_curve(rng, order=3), rng).to_csv(new, index=False)
    assert _cli(repo, "refit", "G-FR-01", "--data", str(new), "--date", "2026-07-01") == 0
    capsys.readouterr()
    assert repo.calibration_session("G-FR-01", "2026-07-01").read_bytes() == new.read_bytes()
    fits = read_gauge_fits(repo.calibration_json("G-FR-01"))
    assert [f.session_date.isoformat() for f in fits] == ["2026-02-01", "2026-07-01"]
    assert fits[-1].model == "cubic"
    table = read_table(repo.calibration_fits)
    assert len(table) == 4
    with pytest.raises(InputError, match="existing session"):
        _cli(repo, "refit", "G-FR-01", "--data", str(new), "--date", "2026-07-01")
    with pytest.raises(InputError, match="on or before"):
        _cli(repo, "refit", "G-FR-01", "--data", str(new), "--date", "2999-01-01")
    broken = tmp_path / "broken.csv"
    pd.DataFrame(
        {
            "load_kg": [100.0] * 4,
            "voltage_V": [1.0, 1.1, 1.0, 1.1],
            "direction": ["up", "down"] * 2,
            "cycle": [1, 1, 2, 2],
        }
    ).to_csv(broken)
    with pytest.raises(InputError):
        _cli(repo, "refit", "G-FR-01", "--data", str(broken), "--date", "2026-08-01")
    assert not repo.calibration_session("G-FR-01", "2026-08-01").exists()


def test_calibration_page(repo: Paths) -> None:
    fits = stage.run(repo, CalibrationSettings())
    page = write_calibration_page(repo, fits)
    text = page.read_text()
    assert text.count("<img") == 3 and "G-FR-01" in text
    pngs = sorted(p.name for p in repo.calibration_report_dir.glob("*.png"))
    assert pngs == ["G-FL-01_2026-01-10.png", "G-FL-01_2026-06-01.png", "G-FR-01_2026-02-01.png"]
    assert all(p.stat().st_size > 1000 for p in repo.calibration_report_dir.glob("*.png"))


def test_command_reads_params_section(repo: Paths, capsys) -> None:
    repo.params.write_text("drives: [d]\ncalibration:\n  max_order: 1\n  criterion: aic\n")
    source = repo.calibration_session("G-FL-01", "2026-01-10")
    assert _cli(repo, "fit", "--data", str(source), "--json") == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "linear" and out["criterion"] == "aic"
    repo.params.write_text("drives: [d]\ncalibration:\n  max_order: 5\n")
    with pytest.raises(InputError, match="max_order"):
        _cli(repo, "fit", "--data", str(source))
