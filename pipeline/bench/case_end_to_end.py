"""Benchmark: the whole pipeline, in a temporary copy of the repository.

Measured, each in a fresh child process (wall time and peak resident memory of the process
tree's largest process, from ``getrusage(RUSAGE_CHILDREN)`` of a small wrapper):

- ``dvc repro -f`` over the sample drives of ``params.yaml`` (after one untimed ``dvc repro``
  that fills DVC's cache): ``ours_s`` is its median wall time; there is no baseline;
- ``python -m pipeline run --drive ID`` on synthetic drives (``synth drive --length-scale S``,
  sections of 2000 S m) of 1x, 4x and 16x the sample length; ``scaling_exponent`` is the slope
  k of log(wall time) against log(drive length), time ~ length^k;
- ``dvc_floor_s``: ``dvc repro -f`` of the same stage graph (same deps, outs and params, the
  outputs of the real run in place) with every command replaced by a bare ``python -c pass``:
  the cost of orchestration alone; ``sample_repro_s`` (= ``ours_s``) over it is
  ``repro_floor_ratio`` (goal <= 4), both measured in the same run; ``sample_repro_cpu_s``,
  ``dvc_floor_cpu_s`` and ``repro_floor_cpu_ratio`` are the same in CPU seconds (user +
  system of the process tree), which a shared machine changes far less than wall times;
- the same on a drive of about one hour at 1 kHz with four strain channels, read from one
  ASAM MDF4 file as a vehicle logger writes it (strain at 1 kHz, speed at 50 Hz and GPS at
  10 Hz, each in its own channel group; :func:`to_mdf4`): ``one_hour_s``,
  ``one_hour_peak_rss_bytes`` / ``one_hour_peak_rss_mb``, and ``one_hour_read_s``, a fresh
  process reading every channel of that MDF4 file and the survey into memory (the floor of
  any ingest); ``one_hour_read_ratio`` = ``one_hour_s / one_hour_read_s`` (goal <= 10).

Each measurement carries the machine's 1-minute load average when it started
(``load_average``): the machine may be shared, and only ratios measured in the same run travel.

``quick`` skips DVC and the one-hour drive and uses drives of 0.25x, 0.5x and 1x, at 1 kHz for
the memory figure of the largest; its figures are not comparable with the targets.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import InputError
from pipeline.io.workspace import copy_repository
from pipeline.units import KMH_PER_MPS

SCALES: tuple[float, ...] = (1.0, 4.0, 16.0)
QUICK_SCALES: tuple[float, ...] = (0.25, 0.5, 1.0)
ONE_HOUR_S = 3600.0
ONE_HOUR_RATE_HZ = 1000.0
SAMPLE_RATE_HZ = 200.0
#: The one-hour drive's MDF4 file: speed and GPS rates (Hz) of their channel groups.
MDF_SPEED_RATE_HZ = 50.0
MDF_GPS_RATE_HZ = 10.0

# Runs argv[1:] and prints its wall time and its children's peak RSS (ru_maxrss is the largest
# process's peak, propagated up the tree as children are reaped) as one JSON line.
_MEASURE = r"""
import json, resource, subprocess, sys, time
start = time.perf_counter()
done = subprocess.run(sys.argv[1:], capture_output=True, text=True)
wall = time.perf_counter() - start
usage = resource.getrusage(resource.RUSAGE_CHILDREN)
scale = 1 if sys.platform == "darwin" else 1024
print(json.dumps({"returncode": done.returncode, "wall_s": wall,
                  "peak_rss_bytes": usage.ru_maxrss * scale, "user_s": usage.ru_utime,
                  "system_s": usage.ru_stime, "stdout": done.stdout, "stderr": done.stderr}))
"""

_STAGE_LINE = re.compile(r"^(\w+)\s+([0-9.]+) s$")


def child_env() -> dict[str, str]:
    """The environment for child commands: this Python's folder first on PATH, no analytics."""
    path = str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
    return {**os.environ, "DVC_NO_ANALYTICS": "1", "PATH": path}


def measure(command: Sequence[str], cwd: Path) -> dict[str, Any]:
    """Run ``command`` in ``cwd`` in a fresh process; its wall time, peak RSS and output.

    Raises RuntimeError (with the end of its output) when the command fails.
    """
    wrapper = [sys.executable, "-c", _MEASURE, *command]
    done = subprocess.run(
        wrapper, cwd=cwd, env=child_env(), capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"measuring {command} failed: {done.stderr[-2000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if result["returncode"] != 0:
        output = (result["stdout"] + result["stderr"])[-2000:]
        raise RuntimeError(f"{' '.join(command)} exited with {result['returncode']}: {output}")
    return result


def stage_times(stdout: str) -> dict[str, float]:
    """Per-stage seconds from the output of ``run --drive`` (lines ``<stage>  1.23 s``)."""
    times = {}
    for line in stdout.splitlines():
        match = _STAGE_LINE.match(line.strip())
        if match:
            times[match.group(1)] = float(match.group(2))
    return times


def scaling_exponent(sizes: Sequence[float], seconds: Sequence[float]) -> float:
    """Least-squares slope k of log(seconds) against log(sizes): seconds ~ size^k."""
    slope, _ = np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(seconds, float)), 1)
    return float(slope)


def _python_pipeline(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "pipeline", *arguments]


def synth_drive(work: Path, drive_id: str, scale: float, rate_hz: float) -> dict[str, Any]:
    """``synth drive`` in ``work``; what was written plus the synthesis time and memory."""
    measured = measure(
        _python_pipeline(
            "synth",
            "drive",
            drive_id,
            "--length-scale",
            repr(scale),
            "--strain-rate-hz",
            repr(rate_hz),
            "--road-class",
            "C",
            "--seed",
            "7",
            "--json",
        ),
        work,
    )
    summary = json.loads(measured["stdout"])
    return {
        "length_scale": scale,
        "strain_rate_hz": rate_hz,
        "n_strain_samples": summary["n_strain_samples"],
        "duration_s": summary["duration_s"],
        "distance_m": summary["distance_m"],
        "synth_s": measured["wall_s"],
        "synth_peak_rss_bytes": measured["peak_rss_bytes"],
    }


def run_drive(work: Path, drive_id: str, repeats: int) -> dict[str, Any]:
    """``run --drive`` ``repeats`` times: median wall time, peak RSS, per-stage seconds."""
    from pipeline.bench.profile import load_average

    loads, runs = [], []
    for _ in range(repeats):
        loads.append(load_average())
        runs.append(measure(_python_pipeline("run", "--drive", drive_id), work))
    walls = [run["wall_s"] for run in runs]
    best = runs[int(np.argsort(walls)[len(walls) // 2])]
    return {
        "wall_s": float(np.median(walls)),
        "wall_s_all": walls,
        "load_average": loads,
        "peak_rss_bytes": max(run["peak_rss_bytes"] for run in runs),
        "stage_s": stage_times(best["stdout"]),
    }


def to_mdf4(work: Path, drive_id: str) -> dict[str, Any]:
    """Rewrite a synthetic drive's strain and speed files as one MDF4 file, ``drive.mf4``.

    Channel groups: ``strain`` (the four voltages, V, at the strain rate), ``speed`` (km/h,
    the synthetic 10 Hz record interpolated to 50 Hz) and ``gps`` (latitude/longitude in deg
    at 10 Hz along a straight track due north from 48 N, 11 E, from the integrated speed; not
    used for the speed). drive.yaml is rewritten to read strain and speed from it; the road
    file stays as it is (a profiler survey is its own file). Returns the file's size and
    sample counts.
    """
    import pandas as pd
    import yaml
    from asammdf import MDF, Signal

    from pipeline.paths import Paths

    paths = Paths.at(work)
    meta = yaml.safe_load(paths.drive_yaml(drive_id).read_text())
    strain_file = paths.drive_file(drive_id, meta["strain"]["file"])
    speed_file = paths.drive_file(drive_id, meta["speed"]["file"])
    channels = meta["strain"]["channels"]
    if strain_file.suffix == ".parquet":
        strain = pd.read_parquet(strain_file)
    else:
        strain = pd.read_csv(strain_file)
    speed = pd.read_csv(speed_file)
    t = strain[meta["strain"]["time"]].to_numpy(dtype=float)
    mdf = MDF(version="4.10")
    mdf.append(
        [
            Signal(strain[column].to_numpy(dtype=float), t, name=column, unit="V")
            for column in channels.values()
        ],
        comment="strain",
    )
    del strain
    ts = speed[meta["speed"]["time"]].to_numpy(dtype=float)
    kmh = speed[meta["speed"]["column"]].to_numpy(dtype=float)
    fast = np.arange(ts[0], ts[-1], 1.0 / MDF_SPEED_RATE_HZ)
    mdf.append(
        [Signal(np.interp(fast, ts, kmh), fast, name="vehicle_speed", unit="km/h")],
        comment="speed",
    )
    gps_t = np.arange(ts[0], ts[-1], 1.0 / MDF_GPS_RATE_HZ)
    mps = np.interp(gps_t, ts, kmh) / KMH_PER_MPS
    north = np.concatenate([[0.0], np.cumsum(0.5 * (mps[1:] + mps[:-1]) * np.diff(gps_t))])
    mdf.append(
        [
            Signal(48.0 + np.degrees(north / 6.3674e6), gps_t, name="latitude", unit="deg"),
            Signal(np.full(gps_t.size, 11.0), gps_t, name="longitude", unit="deg"),
        ],
        comment="gps",
    )
    target = paths.drive_dir(drive_id) / "drive.mf4"
    mdf.save(target, overwrite=True)
    mdf.close()
    strain_file.unlink()
    speed_file.unlink()
    meta["strain"] = {
        "file": "drive.mf4",
        "unit": "V",
        "channels": channels,
        "gauges": meta["strain"]["gauges"],
    }
    meta["speed"] = {"file": "drive.mf4", "column": "vehicle_speed", "unit": "km/h"}
    paths.drive_yaml(drive_id).write_text(yaml.safe_dump(meta, sort_keys=False))
    return {
        "format": "mdf4",
        "mdf4_bytes": target.stat().st_size,
        "n_speed_samples": int(fast.size),
        "n_gps_samples": int(gps_t.size),
    }


def _dvc() -> str:
    dvc = str(Path(sys.executable).with_name("dvc"))
    if not Path(dvc).exists():
        dvc = shutil.which("dvc") or "dvc"
    return dvc


def _repro(work: Path, repeats: int) -> dict[str, Any]:
    from pipeline.bench.profile import load_average

    dvc = _dvc()
    first = measure([dvc, "repro"], work)
    loads, forced = [], []
    for _ in range(repeats):
        loads.append(load_average())
        forced.append(measure([dvc, "repro", "-f"], work))
    walls = [run["wall_s"] for run in forced]
    cpus = [_cpu_s(run) for run in forced]
    return {
        "first_repro_s": first["wall_s"],
        "repro_f_s_all": walls,
        "repro_load_average": loads,
        "ours_s": float(np.median(walls)),
        "sample_repro_s": float(np.median(walls)),
        "sample_repro_cpu_s": float(np.median(cpus)),
        "repro_f_cpu_s_all": cpus,
        "peak_rss_bytes": max(run["peak_rss_bytes"] for run in [first, *forced]),
    }


def _cpu_s(run: dict[str, Any]) -> float:
    """User + system CPU seconds of a :func:`measure` run's process tree (what a shared
    machine changes far less than the wall time)."""
    return float(run["user_s"] + run["system_s"])


#: The command of every stage in the orchestration floor: a bare Python start.
FLOOR_COMMAND = "python -c pass"


def floor_dvc_yaml(text: str) -> str:
    """``dvc.yaml`` with every stage's command a bare Python start and every out persistent.

    Deps, params, outs and metrics stay (DVC hashes and caches the same files); outs are made
    ``persist: true`` so that DVC does not delete the real run's outputs before a command that
    does not write them.
    """
    import yaml

    data = yaml.safe_load(text)
    for stage in data["stages"].values():
        stage["cmd"] = FLOOR_COMMAND
        for key in ("outs", "metrics"):
            entries = []
            for entry in stage.get(key, []):
                if isinstance(entry, str):
                    entry = {entry: {}}
                path, options = next(iter(entry.items()))
                entries.append({path: {**(options or {}), "persist": True}})
            if entries:
                stage[key] = entries
    return yaml.safe_dump(data, sort_keys=False)


def _floor(work: Path, repeats: int) -> dict[str, Any]:
    """``dvc repro -f`` of the floor graph (:func:`floor_dvc_yaml`) in ``work``, whose outputs
    exist (a real repro ran there); dvc.yaml and dvc.lock are restored afterwards."""
    from pipeline.bench.profile import load_average

    dvc = _dvc()
    saved = {name: (work / name).read_bytes() for name in ("dvc.yaml", "dvc.lock")}
    try:
        (work / "dvc.yaml").write_text(floor_dvc_yaml(saved["dvc.yaml"].decode()))
        measure([dvc, "repro", "-f"], work)  # untimed: DVC records the new commands once
        loads, runs = [], []
        for _ in range(repeats):
            loads.append(load_average())
            runs.append(measure([dvc, "repro", "-f"], work))
    finally:
        for name, data in saved.items():
            (work / name).write_bytes(data)
    walls = [run["wall_s"] for run in runs]
    cpus = [_cpu_s(run) for run in runs]
    return {
        "dvc_floor_s": float(np.median(walls)),
        "dvc_floor_s_all": walls,
        "dvc_floor_cpu_s": float(np.median(cpus)),
        "dvc_floor_cpu_s_all": cpus,
        "dvc_floor_load_average": loads,
    }


# Reads every channel of every MDF file and every other file of a drive into memory.
_READ_RAW = r"""
import sys, yaml
from pathlib import Path
import numpy as np
folder = Path(sys.argv[1])
meta = yaml.safe_load((folder / "drive.yaml").read_text())
files = sorted({meta[key]["file"] for key in ("strain", "speed", "road")})
kept = []
for name in files:
    path = folder / name
    if path.suffix.lower() in (".mf4", ".mdf", ".dat"):
        from asammdf import MDF
        with MDF(path) as mdf:
            for group, channels in enumerate(mdf.groups):
                for index in range(len(channels.channels)):
                    signal = mdf.get(group=group, index=index)
                    kept.append((np.asarray(signal.samples), np.asarray(signal.timestamps)))
    elif path.suffix.lower() in (".parquet", ".pq"):
        import pandas as pd
        kept.append(pd.read_parquet(path))
    elif path.suffix.lower() in (".csv", ".txt"):
        import pandas as pd
        kept.append(pd.read_csv(path))
    else:
        kept.append(path.read_bytes())
print(len(kept))
"""


def read_raw(work: Path, drive_id: str) -> dict[str, Any]:
    """A fresh process reading drive ``drive_id``'s raw files into memory (every channel of
    an MDF file, every column of a table): its wall time and peak RSS."""
    from pipeline.bench.profile import load_average
    from pipeline.paths import Paths

    load = load_average()
    folder = Paths.at(work).drive_dir(drive_id)
    measured = measure([sys.executable, "-c", _READ_RAW, str(folder)], work)
    return {
        "read_arrays": int(measured["stdout"].strip().splitlines()[-1]),
        "read_s": measured["wall_s"],
        "read_peak_rss_bytes": measured["peak_rss_bytes"],
        "read_load_average": load,
    }


def _disable_incremental(work: Path) -> None:
    """Every timed run must do its work: no skipping of unchanged drives (fleet.incremental)."""
    import yaml

    from pipeline.paths import Paths

    paths = Paths.at(work)
    params = yaml.safe_load(paths.params.read_text())
    params.setdefault("fleet", {})["incremental"] = False
    paths.params.write_text(yaml.safe_dump(params, sort_keys=False))


def _sample_size(work: Path) -> dict[str, Any]:
    import yaml

    from pipeline.paths import Paths

    paths = Paths.at(work)
    drives = yaml.safe_load(paths.params.read_text())["drives"]
    return {"sample_drives": list(drives)}


def one_hour(work: Path, scale: float, rate_hz: float = ONE_HOUR_RATE_HZ) -> dict[str, Any]:
    """The one-hour drive (``scale`` x the sample length at ``rate_hz``) as one MDF4 file:
    synthesised, rewritten (:func:`to_mdf4`), read into memory (:func:`read_raw`) and run
    once (``run --drive``)."""
    drive_id = "bench-one-hour-1khz"
    drive = synth_drive(work, drive_id, scale, rate_hz)
    drive.update(to_mdf4(work, drive_id))
    drive.update(read_raw(work, drive_id))
    drive.update(run_drive(work, drive_id, 1))
    return drive


def one_hour_keys(drive: dict[str, Any]) -> dict[str, Any]:
    """The one-hour figures of the Must-show list from :func:`one_hour`'s result."""
    return {
        "one_hour_s": drive["wall_s"],
        "one_hour_read_s": drive["read_s"],
        "one_hour_read_ratio": drive["wall_s"] / drive["read_s"],
        "one_hour_peak_rss_bytes": drive["peak_rss_bytes"],
        "one_hour_peak_rss_mb": drive["peak_rss_bytes"] / 2**20,
    }


def run(repeats: int = 3, quick: bool = False, root: Path | str | None = None) -> dict[str, Any]:
    """Measure the pipeline end to end in a temporary copy of ``root``; a JSON-able summary.

    Parameters
    ----------
    repeats : int
        Repetitions of each timed command (``dvc repro -f`` at most 2, the 16x drive once:
        each takes about a minute).
    quick : bool
        Smaller drives, no DVC, no one-hour drive.
    root : path, optional
        The repository to copy; default the checkout this package was imported from.
    """
    source = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    if not (source / "dvc.yaml").is_file():
        raise InputError(str(source), "", "a repository root with dvc.yaml (--root)", "none")
    scales = QUICK_SCALES if quick else SCALES
    result: dict[str, Any] = {"case": "end_to_end", "repeats": int(repeats), "quick": quick}
    with tempfile.TemporaryDirectory(prefix="bench-end-to-end-") as folder:
        work = copy_repository(source, Path(folder) / "repo")
        _disable_incremental(work)
        result.update(_sample_size(work))
        if quick:
            result.update(ours_s=None, repro="skipped (quick)")
        else:
            result.update(_repro(work, min(repeats, 2)))
            result.update(_floor(work, min(repeats, 2)))
            result["repro_floor_ratio"] = result["sample_repro_s"] / result["dvc_floor_s"]
            result["repro_floor_cpu_ratio"] = (
                result["sample_repro_cpu_s"] / result["dvc_floor_cpu_s"]
            )
        drives = []
        for scale in scales:
            drive_id = f"bench-scale-{scale:g}x"
            drive = synth_drive(work, drive_id, scale, SAMPLE_RATE_HZ)
            drive.update(run_drive(work, drive_id, 1 if scale >= 16 else repeats))
            drives.append(drive)
        result["scaling_drives"] = drives
        lengths = [drive["distance_m"] for drive in drives]
        result["scaling_exponent"] = scaling_exponent(lengths, [d["wall_s"] for d in drives])
        result["scaling_exponent_stages"] = scaling_exponent(
            lengths, [sum(d["stage_s"].values()) for d in drives]
        )
        # duration is affine in the scale (fixed standstills and braking): solve for one hour
        slope, intercept = np.polyfit(scales, [d["duration_s"] for d in drives], 1)
        if quick:
            scale = scales[-1]
        else:
            scale = round(float((ONE_HOUR_S - intercept) / slope), 3)
        drive = one_hour(work, scale)
        result["high_rate_drive"] = drive
        if not quick:
            result.update(one_hour_keys(drive))
    result["n_strain_samples"] = [d["n_strain_samples"] for d in drives]
    result["length_m"] = lengths
    return result
