"""What grows with the number of drives: measured on fleets of cloned tiny drives.

``python -m pipeline.fleet.scaling 100 1000 [--root R] [--json OUT] [--no-dvc]``

One tiny synthetic drive (``fleet-000``, speed-plan sections of 30 m) is analysed for real in a
working copy of the repository (git and DVC initialised, the sample drives left out); then, for
each N, a copy gets N - 1 clones of it (raw folder, per-drive outputs, manifests and report
folder under the new id, ``drive_id`` in the manifests rewritten) and ``params.yaml`` lists all
N drives. Measured at each N (wall times on this machine, so shared-machine noise included):

- ``params_bytes``, ``load_config_s``: params.yaml with the drive list, and reading it;
- ``noop_drive_s``: the executor's whole stage chain for one drive when every stage is fresh
  (manifest reads, input hashes, output hashes), i.e. the per-drive cost of a fleet run that
  has nothing to do; ``drive_files_s``: one listing of a drive's processed files (the executor
  takes two per stage run; the fastest of 5); ``prune_stale_s``: a DVC stage's removal of
  dropped drives;
- ``manifests``, ``manifest_bytes``, ``output_files``: the manifests and per-drive files;
- ``fleet_scan_s``: the fleet report's inputs (drive.yaml of every drive, the lazy scan of the
  comparison tables collected, every compare manifest read for the provenance);
  ``fleet_report_s`` and ``fleet_page_bytes``: the whole fleet stage and its page;
- with DVC: ``dvc_commit_s`` (``dvc commit -f``: every stage's deps and outs hashed, outs
  copied to the cache, dvc.lock written), ``dvc_lock_bytes``, ``dvc_status_s`` (``dvc status``
  right after, DVC's hash cache warm), ``dvc_status_touched_s`` (after one new output file).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

SEED = "fleet-000"
TINY_SECTION_M = 30.0


def _light_params(root: Path, drives: Sequence[str]) -> None:
    params = yaml.safe_load((root / "params.yaml").read_text(encoding="utf-8"))
    params["drives"] = list(drives)
    params["segmentation"]["section_length_m"] = 50.0
    params["simulation"] = {"models": ["quarter_car"], "tyre_models": ["point"]}
    params["comparison"]["reference_model"] = "quarter_car"
    params["fleet"] = {**params.get("fleet", {}), "workers": 1, "incremental": True}
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False), encoding="utf-8")


def seed_repository(source: Path, root: Path) -> None:
    """A working copy of ``source`` with one analysed tiny drive, ``fleet-000``."""
    from pipeline.config import load_config
    from pipeline.fleet.executor import DriveTask, run_stage, run_tasks
    from pipeline.fleet.synthetic import write_synthetic_fleet
    from pipeline.io.workspace import copy_repository
    from pipeline.paths import Paths
    from pipeline.registry import PER_DRIVE_STAGES
    from pipeline.stages import report as report_stage

    copy_repository(source, root)
    shutil.rmtree(root / "raw" / "drives")
    paths = Paths.at(root)
    _light_params(root, [SEED])
    write_synthetic_fleet(paths, 1, section_length_m=TINY_SECTION_M)
    config = load_config(paths.params)
    with contextlib.redirect_stdout(sys.stderr):
        run_stage("calibrate", config, paths)
        (outcome,) = run_tasks(config, paths, [DriveTask(SEED, PER_DRIVE_STAGES)])
        if outcome.status != "ok":
            raise RuntimeError(outcome.line())
        report_stage.finish(config, paths)  # the calibration page (a DVC out)


def _seed_files(root: Path) -> list[Path]:
    """Every file of the seed drive: raw folder, per-drive outputs, manifests, report."""
    pattern = re.compile(rf"(^|/){re.escape(SEED)}(/|\.)")
    out = []
    for folder in ("raw/drives", "processed", "reports/drives"):
        for path in (root / folder).rglob("*"):
            if path.is_file() and pattern.search(path.relative_to(root).as_posix()):
                out.append(path)
    return sorted(out)


def clone_drives(root: Path, n: int) -> list[str]:
    """Add ``n - 1`` clones of the seed drive; params.yaml lists all ``n``; their ids."""
    drives = [SEED, *(f"clone-{i:05d}" for i in range(1, n))]
    seeds = _seed_files(root)
    for drive in drives[1:]:
        for path in seeds:
            relative = path.relative_to(root).as_posix()
            target = root / re.sub(
                rf"(^|/){re.escape(SEED)}(/|\.)", rf"\g<1>{drive}\g<2>", relative
            )
            target.parent.mkdir(parents=True, exist_ok=True)
            if "/.manifest/" in relative or path.name == "drive.yaml":
                target.write_text(path.read_text(encoding="utf-8").replace(SEED, drive))
            else:
                shutil.copyfile(path, target)
    _light_params(root, drives)
    return drives


def _timed(function, *args) -> tuple[float, Any]:
    start = time.perf_counter()
    value = function(*args)
    return time.perf_counter() - start, value


def _dvc(root: Path, *arguments: str) -> float:
    from pipeline.bench.case_end_to_end import child_env

    start = time.perf_counter()
    done = subprocess.run(
        ["dvc", *arguments], cwd=root, env=child_env(), capture_output=True, text=True
    )
    if done.returncode != 0:
        raise RuntimeError(f"dvc {' '.join(arguments)}: {(done.stdout + done.stderr)[-1500:]}")
    return time.perf_counter() - start


def measure(root: Path, drives: Sequence[str], dvc: bool = True) -> dict[str, Any]:
    """The figures of the module docstring for the repository at ``root``."""
    from pipeline.analysis.fleet import scan_comparisons
    from pipeline.config import load_config
    from pipeline.fleet import incremental
    from pipeline.fleet.executor import DriveTask, run_drive_task
    from pipeline.io.drive import read_drive_meta
    from pipeline.paths import Paths
    from pipeline.registry import PER_DRIVE_STAGES
    from pipeline.report import provenance
    from pipeline.stages import fleet as fleet_stage

    paths = Paths.at(root)
    out: dict[str, Any] = {"drives": len(drives), "params_bytes": paths.params.stat().st_size}
    out["load_config_s"], config = _timed(load_config, paths.params)
    out["noop_drive_s"], outcome = _timed(
        run_drive_task, config, paths, DriveTask(SEED, PER_DRIVE_STAGES), False
    )
    out["noop_drive_skipped"] = len(outcome.skipped)
    out["drive_files_s"] = min(_timed(incremental.drive_files, paths, SEED)[0] for _ in range(5))
    out["prune_stale_s"], _ = _timed(incremental.prune_stale, paths, "compare", drives)
    manifests = list(paths.processed.rglob(".manifest/*.json"))
    manifests += list(paths.reports.rglob(".manifest/*.json"))
    out["manifests"] = len(manifests)
    out["manifest_bytes"] = sum(p.stat().st_size for p in manifests)
    out["output_files"] = sum(
        1 for folder in (paths.processed, paths.drive_reports) for p in folder.rglob("*")
    )

    def scan() -> int:
        vehicles = [read_drive_meta(paths, d).vehicle_id for d in drives]
        tables = [paths.table("comparison", d) for d in drives]
        rows = scan_comparisons(tables, drives, vehicles).collect().height
        provenance.collect(root, paths.params, [paths.manifest("compare", d) for d in drives])
        return rows

    out["fleet_scan_s"], out["fleet_rows"] = _timed(scan)
    with contextlib.redirect_stdout(sys.stderr):
        out["fleet_report_s"], _ = _timed(fleet_stage.run, config, paths, list(drives))
    out["fleet_page_bytes"] = (paths.fleet_report_dir / "index.html").stat().st_size
    if dvc:
        out["dvc_commit_s"] = _dvc(root, "commit", "-f")
        out["dvc_lock_bytes"] = (root / "dvc.lock").stat().st_size
        out["dvc_status_s"] = _dvc(root, "status")
        marker = paths.table("signals", SEED).with_name(f"{SEED}.extra.json")
        marker.write_text("{}\n", encoding="utf-8")
        out["dvc_status_touched_s"] = _dvc(root, "status")
        marker.unlink()
    out["load_avg"] = round(os.getloadavg()[0], 2)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sizes", type=int, nargs="+", metavar="N")
    parser.add_argument("--root", default=".", help="repository to copy (default: .)")
    parser.add_argument("--json", default=None, metavar="OUT", help="write the figures here")
    parser.add_argument("--no-dvc", action="store_true", help="skip the DVC figures")
    args = parser.parse_args(argv)
    results = []
    with tempfile.TemporaryDirectory(prefix="fleet-scaling-") as folder:
        seed = Path(folder) / "seed"
        seed_repository(Path(args.root).resolve(), seed)
        for n in args.sizes:
            work = Path(folder) / f"n{n}"
            shutil.copytree(seed, work, symlinks=True)
            drives = clone_drives(work, n)
            results.append(measure(work, drives, dvc=not args.no_dvc))
            print(json.dumps(results[-1]), flush=True)
            shutil.rmtree(work)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
