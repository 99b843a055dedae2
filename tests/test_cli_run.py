"""``run``, ``fleet`` and ``repro`` as real processes on the small corpus drive: progress per
drive and stage on stderr (time, or skipped when unchanged), stdout the result alone, and
``repro`` under real DVC exiting 2 with the stage's one line on a user error."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pipeline.bench.case_end_to_end import stage_times
from pipeline.io.workspace import copy_repository
from pipeline.registry import PER_DRIVE_STAGES

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "bad_inputs"
DRIVE = "tiny"


def _repository(root: Path) -> Path:
    """params.yaml listing only the corpus drive, with one short section (a quick run)."""
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = [DRIVE]
    params["segmentation"].update(section_length_m=80.0, speed_classes_kmh=[40.0])
    params["simulation"]["tyre_models"] = [params["comparison"]["reference_tyre_model"]]
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    for name in ("vehicles", "calibration"):
        if not (root / "raw" / name).exists():
            shutil.copytree(ROOT / "raw" / name, root / "raw" / name)
    shutil.rmtree(root / "raw" / "drives", ignore_errors=True)
    shutil.copytree(CORPUS / "base", root / "raw" / "drives" / DRIVE)
    return root


def _python(args: list[str], cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    environment = {**os.environ, "DVC_NO_ANALYTICS": "1", **(env or {})}
    environment["PATH"] = str(Path(sys.executable).parent) + os.pathsep + environment["PATH"]
    return subprocess.run(
        [sys.executable, "-m", "pipeline", *args],
        cwd=cwd,
        env=environment,
        capture_output=True,
        text=True,
        check=False,
    )


def _progress(stderr: str) -> dict[str, str]:
    """stage -> what its progress line for the drive says (``1.23 s`` or ``skipped ...``)."""
    found = {}
    for line in stderr.splitlines():
        if line.startswith(f"{DRIVE}: "):
            stage, what = line[len(DRIVE) + 2 :].split(None, 1)
            found[stage] = what.strip()
    return found


@pytest.mark.slow
def test_run_and_fleet_report_progress_per_stage_on_stderr(tmp_path):
    root = _repository(tmp_path)
    first = _python(["run", "--drive", DRIVE], root)
    assert first.returncode == 0, first.stderr
    ran = _progress(first.stderr)
    assert list(ran) == list(PER_DRIVE_STAGES)
    assert all(what.endswith(" s") and float(what[:-2]) >= 0 for what in ran.values())
    assert "all gauges: calibrate" in first.stderr
    # stdout: the stage times (as the benchmark reads them) and the report
    assert set(stage_times(first.stdout)) == {"calibrate", *PER_DRIVE_STAGES}
    assert f"report: {root / 'reports' / 'drives' / DRIVE / 'index.html'}" in first.stdout

    again = _python(["run", "--drive", DRIVE], root)
    assert again.returncode == 0, again.stderr
    assert set(_progress(again.stderr).values()) == {"skipped (unchanged)"}
    assert set(stage_times(again.stdout)) == {"calibrate"}
    assert f"{'ingest':<10} skipped (unchanged)" in again.stdout.splitlines()

    fleet = _python(["fleet", "--json"], root)
    assert fleet.returncode == 0, fleet.stderr
    summary = json.loads(fleet.stdout)  # stdout is the JSON alone
    assert summary["n_ok"] == 1 and summary["drives"][0]["skipped"] == list(PER_DRIVE_STAGES)
    assert set(_progress(fleet.stderr).values()) == {"skipped (unchanged)"}
    assert "all drives: fleet" in fleet.stderr

    quiet = _python(["run", "--drive", DRIVE, "--quiet", "--force"], root)
    assert quiet.returncode == 0, quiet.stderr
    assert _progress(quiet.stderr) == {}
    assert set(stage_times(quiet.stdout)) == {"calibrate", *PER_DRIVE_STAGES}


@pytest.mark.slow
def test_repro_under_dvc_exits_2_with_the_stage_error(tmp_path):
    work = copy_repository(ROOT, tmp_path / "repo")
    _repository(work)
    meta_path = work / "raw" / "drives" / DRIVE / "drive.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    meta["strain"]["unit"] = "Volt"
    meta_path.write_text(yaml.safe_dump(meta, sort_keys=False))
    done = _python(["repro"], work)
    assert done.returncode == 2, done.stdout + done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f"error: {meta_path}, key strain.unit: ")
    assert "'Volt'" in last
    assert "Traceback" not in done.stderr


# --- every stage of run --drive in its own process ------------------------------------------
def _patch_stages(monkeypatch, log: Path, fail: dict | None = None) -> None:
    """Every per-drive stage's run_drive records its process id in ``log`` (and raises or dies
    where ``fail`` says: stage -> exception, or "kill"); calibrate does nothing. The forked
    stage processes inherit the patches."""
    import importlib

    from pipeline import registry

    def stage_function(stage):
        def run_drive(config, paths, drive_id):
            with open(log, "a") as handle:
                handle.write(f"{stage} {os.getpid()}\n")
            what = (fail or {}).get(stage)
            if what == "kill":  # half a table written, then killed (out of memory)
                paths.table(stage, drive_id).parent.mkdir(parents=True, exist_ok=True)
                paths.table(stage, drive_id).write_bytes(b"PAR1 half")
                os.kill(os.getpid(), 9)
            if what is not None:
                raise what

        return run_drive

    for stage in PER_DRIVE_STAGES:
        module = importlib.import_module(registry.stage(stage).module)
        monkeypatch.setattr(module, "run_drive", stage_function(stage))
        if hasattr(module, "finish"):
            monkeypatch.setattr(module, "finish", lambda config, paths: None)
    calibrate = importlib.import_module(registry.stage("calibrate").module)
    monkeypatch.setattr(calibrate, "run", lambda paths, settings: None)


def _ran(log: Path) -> list[tuple[str, int]]:
    if not log.is_file():
        return []
    return [(s, int(p)) for s, p in (line.split() for line in log.read_text().splitlines())]


def test_run_drive_runs_each_stage_in_a_process_of_its_own(tmp_path, monkeypatch, capfd):
    from pipeline.cli import main

    root = _repository(tmp_path)
    log = tmp_path / "pids.txt"
    _patch_stages(monkeypatch, log)
    assert main(["--root", str(root), "run", "--drive", DRIVE, "--force"]) == 0
    ran = _ran(log)
    assert [stage for stage, _ in ran] == list(PER_DRIVE_STAGES)
    pids = [pid for _, pid in ran]
    assert len(set(pids)) == len(pids) and os.getpid() not in pids
    out = capfd.readouterr()
    # the children's progress comes back for the summary on stdout, as from one process
    assert set(stage_times(out.out)) == {"calibrate", *PER_DRIVE_STAGES}
    assert list(_progress(out.err)) == list(PER_DRIVE_STAGES)


def test_a_user_error_in_a_stage_process_is_the_one_line_and_exit_2(tmp_path, monkeypatch, capfd):
    from pipeline.cli import main
    from pipeline.errors import InputError

    root = _repository(tmp_path)
    log = tmp_path / "pids.txt"
    error = InputError("raw/x.yaml", "key strain.unit", "V or mV", "'Volt'", "set strain.unit")
    _patch_stages(monkeypatch, log, {"smooth": error})
    assert main(["--root", str(root), "run", "--drive", DRIVE, "--force"]) == 2
    # the stages after the failing one do not run
    assert [stage for stage, _ in _ran(log)] == ["ingest", "loads", "smooth"]
    err = capfd.readouterr().err
    assert err.strip().splitlines()[-1] == f"error: {error}"
    assert "Traceback" not in err


def test_a_stage_process_that_dies_is_reported_and_leaves_no_partial_output(tmp_path, monkeypatch):
    from pipeline.cli import main
    from pipeline.commands.run import StageProcessDied
    from pipeline.paths import Paths

    root = _repository(tmp_path)
    log = tmp_path / "pids.txt"
    _patch_stages(monkeypatch, log, {"loads": "kill"})
    with pytest.raises(StageProcessDied, match="signal 9"):
        main(["--root", str(root), "run", "--drive", DRIVE, "--force"])
    assert [stage for stage, _ in _ran(log)] == ["ingest", "loads"]
    assert not Paths.at(root).table("loads", DRIVE).exists()


def test_run_drive_on_a_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path):
    root = _repository(tmp_path)
    meta_path = root / "raw" / "drives" / DRIVE / "drive.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    meta["strain"]["unit"] = "Volt"
    meta_path.write_text(yaml.safe_dump(meta, sort_keys=False))
    done = _python(["run", "--drive", DRIVE], root)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines[-1].startswith(f"error: {meta_path}, key strain.unit: ")
    assert "Traceback" not in done.stderr
    assert done.stdout == ""
    written = [p for p in (root / "processed").rglob("*") if p.is_file() and DRIVE in p.name]
    assert written == []
