"""Shared test fixtures: the repository root, the reference data (tests/data), a sandbox."""

from __future__ import annotations

import os

# The pipeline runs its BLAS on one thread (pipeline/__init__.py), set before numpy loads; test
# modules import numpy before pipeline, so set it here, first: results (and so the bytes of
# the outputs) depend on the BLAS thread count in the last digits, and the fleet tests compare
# this process's serial run with worker processes byte for byte.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import shutil  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: Reference data copied into the repository (tests/data/README.md), so a clone tests itself.
REFERENCE_DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture
def sandbox(tmp_path: Path) -> Path:
    """A minimal repository: params.yaml, raw/vehicles, raw/calibration and one sample drive."""
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    shutil.copytree(
        ROOT / "raw" / "drives" / "sample-expressway-b",
        tmp_path / "raw" / "drives" / "sample-expressway-b",
    )
    return tmp_path
