"""dvc.yaml and the code agree: stage names, commands, outputs and params sections."""

from __future__ import annotations

from pathlib import Path

import yaml

from pipeline.config import load_config
from pipeline.paths import PER_DRIVE_TABLES, QUALITY_STAGES, Paths
from pipeline.stages import STAGE_ORDER

ROOT = Path(__file__).resolve().parents[1]


def _dvc() -> dict:
    return yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]


def _outs(stage: dict) -> list[str]:
    outs = []
    for entry in stage.get("outs", []) + stage.get("metrics", []):
        outs.append(entry if isinstance(entry, str) else next(iter(entry)))
    return outs


def test_stages_match_the_code():
    stages = _dvc()
    assert list(stages) == list(STAGE_ORDER)
    for name, stage in stages.items():
        assert stage["cmd"] == f"python -m pipeline stage {name}"
        assert f"pipeline/stages/{name}.py" in stage["deps"]
        for dep in stage["deps"]:
            # outputs of earlier stages need not exist yet (a fresh clone has none)
            if not dep.startswith(("processed/", "reports/")):
                assert (ROOT / dep).exists(), (name, dep)


def test_outputs_are_the_paths_the_code_writes():
    paths = Paths.at(ROOT)
    declared = {out for stage in _dvc().values() for out in _outs(stage)}
    expected = {str(paths.stage_dir(t).relative_to(ROOT)) for t in PER_DRIVE_TABLES}
    expected |= {str(paths.quality_dir(s).relative_to(ROOT)) for s in QUALITY_STAGES}
    expected |= {
        str(p.relative_to(ROOT))
        for p in (
            paths.calibration_dir,
            paths.metrics_dir,
            paths.identification_dir,
            paths.drive_reports,
            paths.calibration_report_dir,
            paths.fleet_report_dir,
        )
    }
    assert declared == expected


def test_outputs_are_declared_once_and_consumed_after_they_are_made():
    made: dict[str, str] = {}
    for name, stage in _dvc().items():
        for dep in stage["deps"]:
            if dep.startswith("processed/"):
                assert dep in made, f"{name} reads {dep} before any stage writes it"
        for out in _outs(stage):
            assert out not in made
            made[out] = name


def test_params_sections_exist_and_load():
    config = load_config(ROOT / "params.yaml")
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    for stage in _dvc().values():
        for section in stage.get("params", []):
            assert section in params
    assert config.drives == tuple(params["drives"])
    for drive in config.drives:
        assert (ROOT / "raw" / "drives" / drive / "drive.yaml").is_file()


def test_no_cached_output_is_tracked_by_git():
    """dvc repro refuses to write an output that git tracks (a fresh clone would fail)."""
    import subprocess

    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode != 0:
        import pytest

        pytest.skip("not a git checkout")
    tracked = set(listed.stdout.split())
    for name, stage in _dvc().items():
        for entry in stage.get("outs", []):
            out = entry if isinstance(entry, str) else next(iter(entry))
            inside = [f for f in tracked if f == out or f.startswith(out + "/")]
            assert inside == [], (name, out, inside[:3])
