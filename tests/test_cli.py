"""The command line as a user meets it: help on every option, user errors as one line (or JSON
with ``--json``) and exit code 2, nearest-id hints, a closed pipe, ``validate`` of any folder
writing nothing, ``run`` refusing drives that params.yaml does not list, ``repro`` turning a
stage's user error into exit code 2, and the progress lines of the executor."""

from __future__ import annotations

import argparse
import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pipeline import progress
from pipeline.cli import EXIT_CLOSED_PIPE, build_parser, main, plain
from pipeline.errors import InputError, did_you_mean

ROOT = Path(__file__).resolve().parents[1]
SEDAN = "raw/vehicles/sample-sedan.yaml"
DRIVE = "sample-expressway-b"


def _python(args: list[str], cwd: Path = ROOT, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", **kwargs.pop("env", {})}
    return subprocess.run(
        [sys.executable, "-m", "pipeline", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        check=False,
        **kwargs,
    )


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err
    return lines[0]


# help ---------------------------------------------------------------------------------------
def _parsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def test_every_option_of_every_command_has_help_without_rst_markup():
    walked = list(_parsers(build_parser()))
    names = {" ".join(path) for path, _ in walked}
    assert {"calibrate fit", "calibrate show", "calibrate refit", "synth drive"} <= names
    for path, parser in walked:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for choice in action._choices_actions:
                    assert choice.help, (path, choice.dest)
                continue
            where = (path, action.option_strings or action.dest)
            assert action.help and action.help != argparse.SUPPRESS, where
        text = parser.format_help()
        assert "`" not in text, (path, text)


def test_plain_drops_rst_roles_and_literals():
    assert plain("see :class:`pipeline.errors.InputError` and ``--json``") == (
        "see pipeline.errors.InputError and --json"
    )


# errors: one line, JSON, exit 2 -------------------------------------------------------------
def test_user_error_is_one_line_on_stderr_and_exit_2():
    done = _python(["modal", "--vehicle", "raw/vehicles/sample-sedn.yaml"])
    assert done.returncode == 2 and done.stdout == ""
    line = _one_error_line(done.stderr)
    assert "raw/vehicles/sample-sedn.yaml" in line
    assert "did you mean 'raw/vehicles/sample-sedan.yaml'?" in line


def test_with_json_a_user_error_is_json_on_stdout_and_exit_2():
    done = _python(["modal", "--vehicle", "raw/vehicles/sample-sedn.yaml", "--json"])
    assert done.returncode == 2 and done.stderr == ""
    error = json.loads(done.stdout)["error"]
    assert set(error) == {"file", "where", "expected", "found", "fix", "message"}
    assert error["file"] == "raw/vehicles/sample-sedn.yaml"
    assert error["expected"] == "a readable vehicle file"
    assert error["fix"] == "did you mean 'raw/vehicles/sample-sedan.yaml'?"
    assert error["message"].startswith("raw/vehicles/sample-sedn.yaml: expected ")


def test_with_json_a_usage_error_is_json_on_stdout_and_exit_2():
    done = _python(["iri", "--json"])
    assert done.returncode == 2 and done.stderr == ""
    error = json.loads(done.stdout)["error"]
    assert error["file"] == "command line"
    assert "FILE" in error["found"] and error["fix"].endswith("iri --help")


def test_usage_error_without_json_stays_argparse_on_stderr():
    done = _python(["iri"])
    assert done.returncode == 2 and done.stdout == ""
    assert "the following arguments are required: FILE" in done.stderr


def test_input_error_fields_str_and_pickle():
    error = InputError("params.yaml", "key drives", "a drive", "'x'", "did you mean 'y'?")
    assert str(error) == "params.yaml, key drives: expected a drive, found 'x'; did you mean 'y'?"
    assert InputError(*error.fields()) == error
    assert pickle.loads(pickle.dumps(error)) == error
    assert str(InputError("f", "", "a", "b")) == "f: expected a, found b"
    assert InputError("f", "", "a", "b").as_dict()["fix"] == ""


# did you mean --------------------------------------------------------------------------------
def test_did_you_mean_names_the_nearest_ids():
    known = ["sample-expressway-b", "sample-rural-c", "G-FL-01"]
    assert did_you_mean("sample-rurl-c", known) == "did you mean 'sample-rural-c'?"
    assert did_you_mean("SAMPLE-RURAL-C", known) == "did you mean 'sample-rural-c'?"
    assert did_you_mean("zzz", known) == "known: G-FL-01, sample-expressway-b, sample-rural-c"
    assert did_you_mean("zzz", [f"d{i:02d}" for i in range(20)]).endswith("(20 in all)")
    assert did_you_mean("x", []) == ""
    assert did_you_mean("G-FL-1", ["G-FL-01", "G-FR-01", "G-RL-01"]) == "did you mean 'G-FL-01'?"
    assert did_you_mean("drive-3", ["drive-1", "drive-2", "other"]) == (
        "did you mean 'drive-1' or 'drive-2'?"
    )


def _params(root: Path, drives: list[str]) -> None:
    params = yaml.safe_load((root / "params.yaml").read_text())
    params["drives"] = drives
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))


@pytest.mark.parametrize("command", [["stage", "ingest"], ["fleet"], ["repro"]])
def test_a_mistyped_drive_in_params_names_params_yaml_and_the_nearest(sandbox, capsys, command):
    _params(sandbox, ["sample-expresway-b"])
    assert main(["--root", str(sandbox), *command]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith(f"error: {sandbox / 'params.yaml'}, key drives (entry 1): ")
    assert "found 'sample-expresway-b': no such folder" in line
    assert line.endswith("did you mean 'sample-expressway-b'?")
    assert not (sandbox / "processed").exists()


def test_a_drive_entry_whose_folder_has_no_drive_yaml(sandbox, capsys):
    (sandbox / "raw" / "drives" / "empty").mkdir()
    _params(sandbox, [DRIVE, "empty"])
    assert main(["--root", str(sandbox), "stage", "ingest"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "key drives (entry 2)" in line and "a folder without drive.yaml" in line


def _edit_drive(root: Path, key: str, value) -> None:
    path = root / "raw" / "drives" / DRIVE / "drive.yaml"
    meta = yaml.safe_load(path.read_text())
    *parents, last = key.split(".")
    part = meta
    for name in parents:
        part = part[name]
    part[last] = value
    path.write_text(yaml.safe_dump(meta, sort_keys=False))


@pytest.mark.parametrize(
    ("key", "value", "hint"),
    [
        ("vehicle", "sample-sedna", "did you mean 'sample-sedan'?"),
        ("strain.gauges.FR", "G-FR-1", "did you mean 'G-FR-01'"),
    ],
)
def test_drive_yaml_vehicle_and_gauge_typos_name_the_nearest(sandbox, capsys, key, value, hint):
    _edit_drive(sandbox, key, value)
    folder = sandbox / "raw" / "drives" / DRIVE
    assert main(["--root", str(sandbox), "validate", str(folder)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert f"{folder / 'drive.yaml'}, key {key}: " in line
    assert f"found {value!r}" in line and hint in line


def test_run_refuses_a_drive_not_in_params(sandbox, capsys):
    # a typo: the nearest listed drive
    assert main(["--root", str(sandbox), "run", "--drive", "sample-expressway"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith("error: --drive: expected a drive listed in the drives of params.yaml")
    assert line.endswith("did you mean 'sample-expressway-b'?")
    # an existing folder that params.yaml does not list: how to list it
    shutil.copytree(sandbox / "raw" / "drives" / DRIVE, sandbox / "raw" / "drives" / "other")
    assert main(["--root", str(sandbox), "run", "--drive", "other"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "found 'other'; add other to the drives of params.yaml" in line
    assert not (sandbox / "processed").exists() and not (sandbox / "reports").exists()


def test_fleet_drives_typo_with_json(sandbox, capsys):
    code = main(["--root", str(sandbox), "fleet", "--drives", "sample-expressway-c", "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and err == ""
    error = json.loads(out)["error"]
    assert error["file"] == "--drives" and error["fix"] == "did you mean 'sample-expressway-b'?"


def test_calibrate_gauge_typos(sandbox, capsys):
    root = ["--root", str(sandbox)]
    assert main([*root, "calibrate", "show", "G-FL-1"]) == 2
    assert "did you mean 'G-FL-01'" in _one_error_line(capsys.readouterr().err)
    assert main([*root, "calibrate", "fit", "--gauge", "G-RR-10"]) == 2
    assert "--gauge: " in _one_error_line(capsys.readouterr().err)
    session = next((sandbox / "raw" / "calibration" / "G-FL-01").glob("*.csv"))
    before = sorted(p.name for p in (sandbox / "raw" / "calibration").iterdir())
    argv = [*root, "calibrate", "refit", "G-FL-1", "--data", str(session), "--date", "2027-01-01"]
    assert main(argv) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.endswith("(or --new to start a new gauge)")
    assert sorted(p.name for p in (sandbox / "raw" / "calibration").iterdir()) == before


def test_synth_drive_vehicle_typo(sandbox, capsys):
    argv = ["--root", str(sandbox), "synth", "drive", "x", "--vehicle", "sample-sedann"]
    assert main(argv) == 2
    assert "did you mean 'sample-sedan'?" in _one_error_line(capsys.readouterr().err)
    assert not (sandbox / "raw" / "drives" / "x").exists()


# params.yaml registration -------------------------------------------------------------------
def test_add_to_params_keeps_comments_and_is_idempotent(tmp_path):
    from pipeline.commands._drives import add_to_params
    from pipeline.paths import Paths

    text = "# head\ndrives:\n  - a   # first\n  # a comment\n  - b\n\nfleet:  # x\n  workers: 1\n"
    (tmp_path / "params.yaml").write_text(text)
    paths = Paths.at(tmp_path)
    assert add_to_params(paths, "c") is True
    assert (tmp_path / "params.yaml").read_text() == text.replace("  - b\n", "  - b\n  - c\n")
    assert add_to_params(paths, "c") is False
    (tmp_path / "params.yaml").write_text("drives: [a, b]\n")
    with pytest.raises(InputError, match=r"add c to the drives of params\.yaml by hand"):
        add_to_params(paths, "c")
    assert (tmp_path / "params.yaml").read_text() == "drives: [a, b]\n"


def test_synth_drive_registers_the_drive_in_params(sandbox, capsys):
    argv = ["--root", str(sandbox), "synth", "drive", "short", "--length-scale", "0.05"]
    assert main([*argv, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["added_to_params"] is True
    params = (sandbox / "params.yaml").read_text()
    assert yaml.safe_load(params)["drives"] == [DRIVE, "sample-rural-c", "short"]
    assert params.startswith((ROOT / "params.yaml").read_text().split("drives:")[0])  # comments
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["added_to_params"] is False


# closed pipe --------------------------------------------------------------------------------
def test_closed_stdout_ends_quietly_without_traceback():
    process = subprocess.Popen(
        [sys.executable, "-m", "pipeline", "modal", "--vehicle", SEDAN, "--json"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    process.stdout.close()  # the reader is gone before the command writes
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=120) == EXIT_CLOSED_PIPE
    assert stderr == ""


def test_piped_into_head_prints_no_traceback():
    command = f"'{sys.executable}' -m pipeline modal --vehicle {SEDAN} --json | head -1"
    done = subprocess.run(
        ["bash", "-c", command], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0 and done.stdout == "{\n"
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr


# validate anywhere --------------------------------------------------------------------------
def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    skip = {".git", ".venv", "__pycache__", ".pytest_cache", ".ruff_cache", ".hypothesis"}
    found = {}
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d not in skip]
        for name in [*filenames, *dirnames]:
            path = Path(dirpath) / name
            stat = path.lstat()
            found[str(path.relative_to(root))] = (stat.st_mtime_ns, stat.st_size)
    return found


def test_validate_a_folder_outside_raw_drives_writes_nothing(tmp_path):
    folder = tmp_path / "usb" / "drive_2026-12-01"
    shutil.copytree(ROOT / "raw" / "drives" / DRIVE, folder)
    repository, fresh = _snapshot(ROOT), _snapshot(tmp_path)
    done = _python(["validate", str(folder)])  # vehicles and calibrations of the repository
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"{DRIVE}: 111961 strain samples")
    assert f"copy the folder to {ROOT / 'raw' / 'drives' / DRIVE}" in done.stdout
    elsewhere = _python(["--root", str(ROOT), "validate", str(folder), "--json"], cwd=tmp_path)
    assert elsewhere.returncode == 0, elsewhere.stderr
    summary = json.loads(elsewhere.stdout)
    assert summary["drive_id"] == DRIVE and summary["in_raw_drives"] is False
    assert summary["folder"] == str(folder)
    assert _snapshot(ROOT) == repository
    assert _snapshot(tmp_path) == fresh


def test_validate_outside_names_the_files_of_that_folder(sandbox, tmp_path, capsys):
    folder = tmp_path / "fresh"
    shutil.copytree(sandbox / "raw" / "drives" / DRIVE, folder)
    meta = yaml.safe_load((folder / "drive.yaml").read_text())
    meta["strain"]["unit"] = "Volt"
    (folder / "drive.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    assert main(["--root", str(sandbox), "validate", str(folder)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.startswith(f"error: {folder.resolve() / 'drive.yaml'}, key strain.unit:")
    assert main(["--root", str(sandbox), "validate", str(tmp_path / "frsh")]) == 2
    assert "did you mean 'fresh'?" in _one_error_line(capsys.readouterr().err)


# repro --------------------------------------------------------------------------------------
FAKE_DVC = """\
import subprocess, sys
done = subprocess.run([sys.executable, "-m", "pipeline", "stage", "ingest"])
print("ERROR: failed to reproduce 'ingest'", file=sys.stderr)
sys.exit(255 if done.returncode else int(sys.argv[1]))
"""


@pytest.fixture
def fake_dvc(tmp_path, monkeypatch):
    """``dvc`` replaced by a script that runs ``stage ingest`` and exits 255 when it fails."""
    script = tmp_path / "fake_dvc.py"
    script.write_text(FAKE_DVC)

    def install(exit_code: int = 0) -> None:
        command = [sys.executable, str(script), str(exit_code)]
        monkeypatch.setattr("pipeline.commands.repro._dvc_command", lambda: command)

    return install


def test_repro_turns_a_stage_user_error_into_exit_2(sandbox, capsys, fake_dvc):
    fake_dvc()
    _params(sandbox, [DRIVE])
    _edit_drive(sandbox, "speed.unit", "kmh")
    assert main(["--root", str(sandbox), "repro"]) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: ") and "key speed.unit" in last and "'kmh'" in last


def test_repro_keeps_dvc_exit_code_for_other_failures(sandbox, capsys, fake_dvc):
    fake_dvc(exit_code=255)  # the stage succeeds, dvc fails on its own
    _params(sandbox, [DRIVE])
    assert main(["--root", str(sandbox), "repro"]) == 255


# progress -----------------------------------------------------------------------------------
def test_the_executor_reports_each_stage_with_its_time_or_skipped(sandbox, monkeypatch, capsys):
    from pipeline.config import load_config
    from pipeline.fleet import executor, incremental
    from pipeline.paths import Paths

    ran = []
    monkeypatch.setattr(incremental, "expected_record", lambda *a: {})
    monkeypatch.setattr(incremental, "is_fresh", lambda p, stage, d, e: stage == "loads")
    monkeypatch.setattr(incremental, "drive_files", lambda *a: {})
    monkeypatch.setattr(incremental, "write_record", lambda *a: None)
    for stage in ("ingest", "loads"):
        module = __import__(f"pipeline.stages.{stage}", fromlist=["run_drive"])
        monkeypatch.setattr(module, "run_drive", lambda c, p, d, s=stage: ran.append((s, d)))
    config, paths = load_config(sandbox / "params.yaml"), Paths.at(sandbox)
    progress.recorded(clear=True)
    task = executor.DriveTask(DRIVE, ("ingest", "loads"))
    outcome = executor.run_drive_task(config, paths, task, in_worker=False)
    assert outcome.ran == ("ingest",) and outcome.skipped == ("loads",)
    assert ran == [("ingest", DRIVE)]
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith(f"{DRIVE}: ingest ") and lines[0].endswith(" s")
    assert lines[1] == f"{DRIVE}: loads      skipped (unchanged)"
    recorded = progress.recorded(clear=True)
    assert [(d, s) for d, s, _ in recorded] == [(DRIVE, "ingest"), (DRIVE, "loads")]
    assert recorded[0][2] >= 0 and recorded[1][2] is None
    monkeypatch.setenv(progress.ENV, "0")
    executor.run_drive_task(config, paths, task, in_worker=False)
    assert capsys.readouterr().err == ""


def test_fleet_json_carries_a_drives_user_error_and_stderr_only_progress(sandbox, capsys):
    _params(sandbox, [DRIVE])
    _edit_drive(sandbox, "strain.unit", "Volt")
    code = main(["--root", str(sandbox), "fleet", "--json"])
    out, err = capsys.readouterr()
    assert code == 2
    (drive,) = json.loads(out)["drives"]
    assert drive["status"] == "failed" and drive["failed_stage"] == "ingest"
    error = drive["input_error"]
    assert error["where"] == "key strain.unit" and error["found"] == "'Volt'"
    assert error["file"] == str(sandbox / "raw" / "drives" / DRIVE / "drive.yaml")
    assert not [line for line in err.splitlines() if line.startswith("error")], err
    assert "all gauges: calibrate" in err
