"""Atomic outputs: stage ``ingest`` killed (SIGKILL) at random moments leaves no corrupt or
half-written output; a leftover temporary file is hidden (``.<output>.<random>.tmp``), never
mistaken for an output, and removed by the rerun, which then matches a clean run byte for byte.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DRIVE = "sample-expressway-b"
TEMPORARY = re.compile(r"^\.(?P<target>.+)\.[^.]+\.tmp$")


def _repository(root: Path) -> Path:
    root.mkdir(parents=True)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = [DRIVE]
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    for name in ("vehicles", "calibration"):
        shutil.copytree(ROOT / "raw" / name, root / "raw" / name)
    shutil.copytree(ROOT / "raw" / "drives" / DRIVE, root / "raw" / "drives" / DRIVE)
    return root


def _command(root: Path) -> list[str]:
    return [sys.executable, "-m", "pipeline", "--root", str(root), "stage", "ingest"]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def _outputs(root: Path) -> dict[str, bytes]:
    processed = root / "processed"
    if not processed.exists():
        return {}
    files = [p for p in processed.rglob("*") if p.is_file() and not p.name.endswith(".tmp")]
    return {str(p.relative_to(processed)): p.read_bytes() for p in sorted(files)}


def _check_complete(root: Path) -> None:
    """Every output present is whole: Parquet files read fully, JSON files parse."""
    for path in (root / "processed").rglob("*"):
        if path.name.endswith(".parquet"):
            assert pq.read_table(path).num_rows > 0, path
        elif path.name.endswith(".json"):
            json.loads(path.read_text())


@pytest.mark.slow  # ~20 s: runs the stages twice
def test_killed_stage_leaves_whole_outputs_and_rerun_matches_clean_run(tmp_path):
    clean = _repository(tmp_path / "clean")
    start = time.monotonic()
    subprocess.run(_command(clean), env=_env(), check=True, capture_output=True)
    run_time = time.monotonic() - start
    expected = _outputs(clean)
    assert any(name.startswith("signals/") for name in expected)

    work = _repository(tmp_path / "work")
    moments = sorted(random.Random(9).uniform(0.2, run_time) for _ in range(5))
    for moment in moments:
        process = subprocess.Popen(
            _command(work), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        time.sleep(moment)
        process.send_signal(signal.SIGKILL)
        process.wait()
        if (work / "processed").exists():
            _check_complete(work)
            for leftover in (work / "processed").rglob("*.tmp"):
                match = TEMPORARY.match(leftover.name)
                assert match, leftover  # hidden, named after its target
                assert not leftover.name.endswith((".parquet", ".json"))
            # whatever is complete is already the final content
            for name, data in _outputs(work).items():
                assert data == expected[name], name
    subprocess.run(_command(work), env=_env(), check=True, capture_output=True)
    assert not list((work / "processed").rglob("*.tmp"))
    assert _outputs(work) == expected
