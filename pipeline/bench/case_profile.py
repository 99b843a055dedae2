"""Benchmark view: where the sample analysis spends its time, per stage and per drive.

In a temporary copy of the repository (unchanged drives not skipped), every stage runs for
one drive at a time in its own process (:mod:`pipeline.bench.profile`): wall, CPU, start-up
(interpreter + imports + config) and peak RSS per stage and drive, the per-stage totals, and
a bare ``python -c pass`` for scale. ``quick`` profiles the first drive of ``params.yaml``
only. There is no baseline: this case explains the end-to-end figures, it has no target.
``output_sha256`` holds the digest of every output file, so that two profiles (before and
after a change meant to be a pure speed-up) show whether the outputs stayed byte-identical.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from pipeline.bench import profile
from pipeline.errors import InputError
from pipeline.io.workspace import copy_repository


def run(repeats: int = 3, quick: bool = False, root: Path | str | None = None) -> dict[str, Any]:
    """Profile the drives of ``params.yaml`` of ``root`` (default this checkout) once.

    ``repeats`` is not used: each stage runs once per drive (the profile is a breakdown; the
    end_to_end case times the whole).
    """
    from pipeline.bench.case_end_to_end import _disable_incremental, _sample_size

    source = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    if not (source / "dvc.yaml").is_file():
        raise InputError(str(source), "", "a repository root with dvc.yaml (--root)", "none")
    with tempfile.TemporaryDirectory(prefix="bench-profile-") as folder:
        work = copy_repository(source, Path(folder) / "repo", commit=False)
        _disable_incremental(work)
        drives = _sample_size(work)["sample_drives"]
        if quick:
            drives = drives[:1]
        start_s = profile.python_start_s()
        rows = profile.profile_drives(work, drives)
        digests = output_digests(work)
    totals = profile.totals(rows)
    wall = sum(t["wall_s"] for t in totals.values())
    return {
        "case": "profile",
        "quick": quick,
        "drives": list(drives),
        "python_start_s": start_s,
        "stages": rows,
        "stage_totals": totals,
        "ours_s": wall,
        "startup_share": sum(t["startup_s"] for t in totals.values()) / wall,
        # CPU seconds vary far less than wall times on a shared machine
        "cpu_s": sum(t["cpu_s"] for t in totals.values()),
        "startup_cpu_share": sum(t["startup_cpu_s"] for t in totals.values())
        / sum(t["cpu_s"] for t in totals.values()),
        "table": profile.table(rows),
        "output_sha256": digests,
    }


def output_digests(work: Path) -> dict[str, str]:
    """sha256 of every file under processed/ and reports/ of ``work`` (not the stage
    manifests): to check that a change to the code leaves the outputs byte-identical."""
    import hashlib

    digests = {}
    for folder in ("processed", "reports"):
        for path in sorted((work / folder).rglob("*")):
            relative = path.relative_to(work)
            if path.is_file() and not any(part.startswith(".") for part in relative.parts):
                digests[relative.as_posix()] = hashlib.sha256(path.read_bytes()).hexdigest()
    return digests
