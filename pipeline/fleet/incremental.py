"""Incremental per-drive work: a manifest per stage and drive of content hashes.

A stage's work for one drive is skipped when its manifest records the same

- inputs: the stage's declared deps (:mod:`pipeline.registry`) for this drive: every raw file
  of the drive (``raw/drives``), its vehicle file (``raw/vehicles``), the calibration session
  of each of its gauges valid on the drive's date (``processed/calibration``: that session's
  fit, not the gauge's whole file, so a later session changes nothing), and its files in the
  declared ``processed/`` folders;
- code: the files of the modules the stage imports (:func:`pipeline.registry.code_files`);
- params: the ``params.yaml`` sections and keys the stage declares;

and all its outputs still exist with the hashes it recorded. The manifest is
``<first output folder>/.manifest/<drive>.json`` inside the stage's DVC outs, so DVC caches
and restores it together with the outputs; it holds relative paths and hashes only
(deterministic, no times). Stages not in :data:`STAGE_OUTPUTS` are never skipped.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import hashlib
import json
import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from pipeline import registry
from pipeline.config import PipelineConfig
from pipeline.io.atomic import write_json
from pipeline.io.hashing import file_hash
from pipeline.paths import MANIFEST_FOLDER, Paths, check_id

#: Per-drive outputs of each per-drive stage: ("table", name), ("quality", stage),
#: ("metrics", ""), ("report", "") -- the whole ``reports/drives/<drive>/`` folder.
STAGE_OUTPUTS: dict[str, tuple[tuple[str, str], ...]] = {
    name: registry.per_drive_outputs(name) for name in registry.PER_DRIVE_STAGES
}


# paths ------------------------------------------------------------------------------------
def _output_path(paths: Paths, kind: str, name: str, drive_id: str) -> Path:
    if kind == "table":
        return paths.table(name, drive_id)
    if kind == "quality":
        return paths.quality(name, drive_id)
    if kind == "metrics":
        return paths.metrics(drive_id)
    if kind == "report":
        return paths.drive_report_dir(drive_id)
    if kind == "identification":
        return paths.identification_json(drive_id)
    raise KeyError(kind)


def output_paths(paths: Paths, stage: str, drive_id: str) -> list[Path]:
    """The declared outputs of ``stage`` for one drive (a folder for the report stage)."""
    return [_output_path(paths, k, n, drive_id) for k, n in STAGE_OUTPUTS[stage]]


def _output_folder(paths: Paths, stage: str) -> Path:
    kind, name = STAGE_OUTPUTS[stage][0]
    if kind == "report":
        return paths.drive_reports
    if kind == "metrics":
        return paths.metrics_dir
    if kind == "identification":
        return paths.identification_dir
    return paths.stage_dir(name) if kind == "table" else paths.quality_dir(name)


def manifest_path(paths: Paths, stage: str, drive_id: str) -> Path:
    """``<first output folder of stage>/.manifest/<drive>.json``."""
    return paths.manifest(stage, drive_id)


def _files(path: Path) -> list[Path]:
    """``path`` itself, or every visible file below a folder (sorted); temporaries excluded."""
    if path.is_file():
        return [path]
    if path.is_dir():
        return sorted(p for p in path.rglob("*") if p.is_file() and not p.name.startswith("."))
    return []


def _relative(paths: Paths, path: Path) -> str:
    return path.resolve().relative_to(paths.root).as_posix()


# hashes -----------------------------------------------------------------------------------


def _hash_files(paths: Paths, files: Iterable[Path]) -> dict[str, str]:
    return {_relative(paths, f): file_hash(f) for f in files}


def _drive_yaml(paths: Paths, drive_id: str) -> dict | None:
    """drive.yaml, leniently read: a broken one fails in the stage itself, with its error."""
    from pipeline.io.yaml import read_yaml

    try:
        data = read_yaml(paths.drive_yaml(drive_id))
    except Exception:  # any problem: the stage reports it when it runs
        return None
    return data if isinstance(data, dict) else None


def _vehicle_files(paths: Paths, drive_id: str) -> list[Path]:
    data = _drive_yaml(paths, drive_id)
    try:
        path = paths.vehicle_yaml(str(data["vehicle"]))
    except Exception:  # the stage reports it
        return []
    return [path] if path.is_file() else []


def _session_hashes(paths: Paths, drive_id: str) -> dict[str, str]:
    """Per gauge of the drive: the hash of the fitted session valid on the drive's date.

    ``processed/calibration/<gauge>.json#<session date>`` -> SHA-256 of that session's entry
    without its validity period (which a later session changes but the drive does not use).
    Where no session applies (or a file is unreadable) the whole file is hashed: the stage
    itself then fails with its own error, or reads what the hash covers.
    """
    data = _drive_yaml(paths, drive_id)
    try:
        gauges = sorted({str(g) for g in data["strain"]["gauges"].values()})
        date = dt.date.fromisoformat(str(data["date"]))
    except Exception:  # the stage reports it
        return {}
    out = {}
    for gauge in gauges:
        try:
            path = paths.calibration_json(gauge)
        except Exception:  # a bad gauge id: the stage reports it
            continue
        if not path.is_file():
            continue
        name = _relative(paths, path)
        try:
            sessions = json.loads(path.read_text(encoding="utf-8"))["sessions"]
            dated = [(dt.date.fromisoformat(str(e["session_date"])), e) for e in sessions]
            usable = [(d, e) for d, e in dated if d <= date]
        except Exception:  # not a calibration file: the stage reports it
            usable = []
        if not usable:
            out[name] = file_hash(path)
            continue
        day, entry = max(usable, key=lambda pair: pair[0])
        fit = {k: v for k, v in entry.items() if k not in ("valid_from", "valid_until")}
        text = json.dumps(fit, sort_keys=True)
        out[f"{name}#{day.isoformat()}"] = hashlib.sha256(text.encode()).hexdigest()
    return out


def _dep_files(paths: Paths, dep: str, drive_id: str) -> list[Path]:
    """The files of one declared dep of a per-drive stage that belong to the drive."""
    kind, name = registry.out_kind(dep)
    if kind == "raw" and name == "drives":
        return _files(paths.drive_dir(drive_id))
    if kind == "raw" and name == "vehicles":
        return _vehicle_files(paths, drive_id)
    if kind in ("table", "quality", "metrics", "report"):
        return _files(_output_path(paths, kind, name, drive_id))
    if kind == "identification":
        candidates = (paths.identification_json(drive_id), paths.identification_yaml(drive_id))
        return [p for p in candidates if p.is_file()]
    raise ValueError(f"{dep}: not a per-drive input")


def input_hashes(paths: Paths, stage: str, drive_id: str) -> dict[str, str]:
    """Hashes of every input of ``stage`` for one drive (see the module docstring).

    Beyond the declared deps, the files an upstream stage wrote besides its declared outputs
    (recorded in its manifest) for the declared ``processed/`` folders are inputs too.
    """
    files: list[Path] = []
    sessions: dict[str, str] = {}
    for dep in registry.stage(stage).deps:
        if dep == "processed/calibration":
            sessions = _session_hashes(paths, drive_id)
        else:
            files += _dep_files(paths, dep, drive_id)
    folders = {
        _output_path(paths, *registry.out_kind(d), drive_id).parent
        for d in registry.stage(stage).deps
        if registry.out_kind(d)[0] in ("table", "quality")
    }
    for upstream in registry.PER_DRIVE_STAGES:
        if upstream == stage:
            break
        extra = _recorded_outputs(paths, upstream, drive_id) or []
        files += [p for p in extra if p.is_file() and p.parent in folders]
    return {**_hash_files(paths, sorted(set(files))), **sessions}


def code_hashes(stage: str) -> dict[str, str]:
    """Path (relative to the repository) -> hash of each file of the stage's code."""
    parent = registry.PACKAGE_ROOT.parent
    return {p.relative_to(parent).as_posix(): file_hash(p) for p in registry.code_files(stage)}


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return repr(value)


def params_value(config: PipelineConfig, entry: str) -> Any:
    """A params entry's value: a section (``"ingest"``) or one key (``"roughness.interval_m"``)."""
    section, _, key = entry.partition(".")
    value = getattr(config, section)
    return getattr(value, key) if key else value


def params_hashes(config: PipelineConfig, stage: str) -> dict[str, str]:
    """Entry -> hash of its value, for each params entry the stage declares (``drives`` aside)."""
    out = {}
    for entry in registry.params_keys(stage):
        text = json.dumps(_jsonable(params_value(config, entry)), sort_keys=True)
        out[entry] = hashlib.sha256(text.encode()).hexdigest()
    return out


# the manifest -----------------------------------------------------------------------------
def expected_record(
    config: PipelineConfig, paths: Paths, stage: str, drive_id: str
) -> dict[str, Any]:
    """What a fresh manifest of ``stage`` for one drive must record, outputs aside."""
    return {
        "stage": stage,
        "drive_id": drive_id,
        "inputs": input_hashes(paths, stage, drive_id),
        "code": code_hashes(stage),
        "params": params_hashes(config, stage),
    }


#: Suffixes of the per-drive files under ``processed/`` (tables, metrics, identification).
DRIVE_FILE_SUFFIXES: tuple[str, ...] = (".parquet", ".json", ".yaml")


def _drive_folders(paths: Paths) -> list[Path]:
    """The folders of ``processed/`` that hold one file per drive: ``processed/<folder>`` and
    ``processed/quality/<stage>`` (the only nested ones), calibration aside."""
    if not paths.processed.is_dir():
        return []
    top = [e for e in paths.processed.iterdir() if e.is_dir() and not e.name.startswith(".")]
    nested = []
    for folder in top:
        if folder.name == "quality":
            nested += [e for e in folder.iterdir() if e.is_dir() and not e.name.startswith(".")]
    return sorted(f for f in top + nested if f != paths.calibration_dir)


def drive_files(paths: Paths, drive_id: str) -> dict[Path, tuple[int, int, int]]:
    """Every processed or report file of one drive, with (mtime_ns, size, inode).

    ``processed/<folder>/<drive><suffix>`` and ``processed/quality/<stage>/<drive><suffix>``
    for the :data:`DRIVE_FILE_SUFFIXES`, and everything in ``reports/drives/<drive>/``;
    temporaries excluded. Looked up by name, not by listing the folders: with thousands of
    drives a listing per stage and drive made a fleet run quadratic in the drive count.
    """
    check_id(drive_id, "drive id")
    folders = _drive_folders(paths)
    found = [f / f"{drive_id}{suffix}" for f in folders for suffix in DRIVE_FILE_SUFFIXES]
    found += _files(paths.drive_report_dir(drive_id))
    out = {}
    for path in found:
        if path.is_file() and not path.name.startswith(".") and path.suffix != ".tmp":
            stat = path.stat()
            out[path] = (stat.st_mtime_ns, stat.st_size, stat.st_ino)
    return out


def _output_hashes(
    paths: Paths, stage: str, drive_id: str, written: Iterable[Path] = ()
) -> dict[str, str] | None:
    """Hashes of the stage's declared outputs for one drive and of the files it ``written``
    beyond them; None when a declared output is missing."""
    files = []
    for out in output_paths(paths, stage, drive_id):
        found = _files(out)
        if not found:
            return None
        files += found
    files += [p for p in written if p.is_file() and p not in files]
    return _hash_files(paths, sorted(set(files)))


def _recorded_outputs(paths: Paths, stage: str, drive_id: str) -> list[Path] | None:
    record = _read_record(manifest_path(paths, stage, drive_id))
    if record is None or not isinstance(record.get("outputs"), dict):
        return None
    return [paths.root / name for name in record["outputs"]]


def _read_record(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def is_fresh(paths: Paths, stage: str, drive_id: str, expected: dict[str, Any]) -> bool:
    """True when the manifest matches ``expected`` and every recorded output is unchanged."""
    if stage not in STAGE_OUTPUTS:
        return False
    record = _read_record(manifest_path(paths, stage, drive_id))
    if record is None or {k: record.get(k) for k in expected} != expected:
        return False
    recorded = record.get("outputs")
    if not isinstance(recorded, dict):
        return False
    outputs = _output_hashes(paths, stage, drive_id, [paths.root / name for name in recorded])
    return outputs is not None and outputs == recorded


def write_record(
    paths: Paths,
    stage: str,
    drive_id: str,
    expected: dict[str, Any],
    before: dict[Path, tuple[int, int, int]] | None = None,
) -> None:
    """Record ``expected`` and the output hashes after the stage ran.

    ``before`` is :func:`drive_files` from just before the stage ran: every drive file new or
    changed since is recorded as an output too (a stage may write more than
    :data:`STAGE_OUTPUTS` declares).
    """
    if stage not in STAGE_OUTPUTS:
        return
    written = []
    if before is not None:
        written = [p for p, key in drive_files(paths, drive_id).items() if before.get(p) != key]
    outputs = _output_hashes(paths, stage, drive_id, written)
    if outputs is None:
        return  # an output is missing: nothing to skip next time
    write_json(manifest_path(paths, stage, drive_id), {**expected, "outputs": outputs})


# cleaning up ------------------------------------------------------------------------------
def remove_temporaries(paths: Paths, drive_id: str) -> list[Path]:
    """Delete the temporary files a killed write for the drive left behind.

    :mod:`pipeline.io.atomic` writes ``.<name>.<random>.tmp`` beside each target: here
    ``processed/*/.<drive>.*.tmp``, ``processed/*/*/.<drive>.*.tmp`` (manifests included)
    and ``reports/drives/<drive>/**/.*.tmp``. Only call it when no work on the drive runs.
    """
    found = [
        *paths.processed.glob(f"*/.{drive_id}.*.tmp"),
        *paths.processed.glob(f"*/*/.{drive_id}.*.tmp"),
    ]
    report_dir = paths.drive_report_dir(drive_id)
    if report_dir.is_dir():
        found += report_dir.rglob(".*.tmp")
    found += paths.drive_reports.glob(f"{MANIFEST_FOLDER}/.{drive_id}.*.tmp")
    removed = []
    for path in found:
        if path.is_file():
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def remove_outputs(paths: Paths, stage: str, drive_id: str) -> None:
    """Delete the stage's outputs, manifest and temporaries for one drive."""
    if stage not in STAGE_OUTPUTS:
        return
    extra = _recorded_outputs(paths, stage, drive_id) or []
    manifest_path(paths, stage, drive_id).unlink(missing_ok=True)
    for path in extra:
        path.unlink(missing_ok=True)
    for out in output_paths(paths, stage, drive_id):
        if out.is_dir():
            shutil.rmtree(out)
        else:
            out.unlink(missing_ok=True)


def clean_failed_drive(
    config: PipelineConfig, paths: Paths, drive_id: str, chain: Sequence[str]
) -> str | None:
    """After a drive's work died: keep its fresh stages, delete the rest of the chain's outputs.

    The first stage of ``chain`` that is not fresh (the one that was running, or before it)
    and every later one lose their outputs for the drive, so no partial or stale result
    remains. Returns that stage, or None when everything was fresh.
    """
    remove_temporaries(paths, drive_id)
    first = None
    for stage in chain:
        if first is None and not is_fresh(
            paths, stage, drive_id, expected_record(config, paths, stage, drive_id)
        ):
            first = stage
        if first is not None:
            remove_outputs(paths, stage, drive_id)
    return first


def prune_stale(paths: Paths, stage: str, keep: Sequence[str]) -> list[Path]:
    """Delete the stage's per-drive outputs and manifests of drives not in ``keep``.

    With ``persist: true`` in dvc.yaml DVC no longer empties a stage's outs before running
    it, so outputs of drives removed from params.yaml would otherwise stay.
    """
    if stage not in STAGE_OUTPUTS:
        return []
    keep_set = set(keep)
    removed = []
    folders = [_output_folder(paths, stage)]
    folders += [_output_path(paths, k, n, "x").parent for k, n in STAGE_OUTPUTS[stage]]
    manifests = _output_folder(paths, stage) / MANIFEST_FOLDER
    for record_path in sorted(manifests.glob("*.json")) if manifests.is_dir() else []:
        for name in (_read_record(record_path) or {}).get("outputs", {}):
            path = paths.root / name
            if path.parent.parent == paths.processed or path.parent.parent.parent == (
                paths.processed
            ):
                folders.append(path.parent)
    for folder in dict.fromkeys(folders):
        if not folder.is_dir():
            continue
        for entry in sorted(folder.iterdir()):
            if entry.name.startswith("."):
                continue
            drive = entry.name if entry.is_dir() else entry.name.rsplit(".", 1)[0]
            if drive not in keep_set:
                shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
                removed.append(entry)
        manifests = folder / MANIFEST_FOLDER
        if manifests.is_dir():
            for entry in sorted(manifests.glob("*.json")):
                if entry.stem not in keep_set:
                    entry.unlink()
                    removed.append(entry)
    return removed
