"""Incremental per-drive work: a manifest per stage and drive of content hashes.

A stage's work for one drive is skipped when its manifest records the same

- inputs: every raw file of the drive, its vehicle file, the calibration files of its gauges,
  and every per-drive output of the stages before it (a superset of what the stage reads, so a
  skip is never wrong; upstream outputs are deterministic, so unchanged upstream work leaves
  them byte for byte the same);
- code: every module of the ``pipeline`` package the stage module imports, transitively (a
  static walk of the import statements);
- params: the ``params.yaml`` sections the stage reads (``config.<section>`` in its module);

and all its outputs still exist with the hashes it recorded. The manifest is
``<first output folder>/.manifest/<drive>.json`` inside the stage's DVC outs, so DVC caches
and restores it together with the outputs; it holds relative paths and hashes only
(deterministic, no times). Stages not in :data:`STAGE_OUTPUTS` are never skipped.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import json
import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from pipeline.config import PipelineConfig
from pipeline.io.atomic import write_json
from pipeline.paths import Paths

#: Per-drive outputs of each per-drive stage: ("table", name), ("quality", stage),
#: ("metrics", ""), ("report", "") -- the whole ``reports/drives/<drive>/`` folder.
STAGE_OUTPUTS: dict[str, tuple[tuple[str, str], ...]] = {
    "ingest": (("table", "signals"), ("table", "profile"), ("quality", "ingest")),
    "loads": (("table", "loads"), ("quality", "loads")),
    "smooth": (("table", "smoothed"), ("quality", "smooth")),
    "segment": (("table", "sections"), ("table", "alignment"), ("quality", "segment")),
    "identify": (("identification", ""),),
    "roughness": (("table", "roughness"), ("table", "roughness_intervals")),
    "simulate": (("table", "simulated"), ("quality", "simulate")),
    "road_estimate": (
        ("table", "road_estimate"),
        ("table", "road_estimate_roughness"),
        ("table", "road_estimate_intervals"),
        ("quality", "road_estimate"),
    ),
    "compare": (("table", "comparison"), ("metrics", "")),
    "report": (("report", ""),),
}

MANIFEST_FOLDER = ".manifest"

#: Modules that decide how work runs, not what it computes (``pipeline/stages/__init__.py``
#: imports the executor inside ``run_stage``): left out of the code hashes, so that changing
#: them does not invalidate every result.
_NOT_CODE_OF_RESULTS: tuple[str, ...] = ("pipeline.fleet", "pipeline.commands", "pipeline.cli")
_CHUNK = 1 << 20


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
    return _output_folder(paths, stage) / MANIFEST_FOLDER / f"{drive_id}.json"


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
@functools.lru_cache(maxsize=4096)
def _file_digest(path: str, _mtime_ns: int, _size: int, _inode: int) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def file_hash(path: Path) -> str:
    """SHA-256 of a file's bytes (cached per process by path, size, mtime and inode)."""
    stat = path.stat()
    return _file_digest(str(path), stat.st_mtime_ns, stat.st_size, stat.st_ino)


def _hash_files(paths: Paths, files: Iterable[Path]) -> dict[str, str]:
    return {_relative(paths, f): file_hash(f) for f in files}


def _drive_references(paths: Paths, drive_id: str, calibrations: bool = True) -> list[Path]:
    """The vehicle file and (``calibrations``) the gauge calibration files named in drive.yaml
    (leniently read: a broken drive.yaml fails in the stage itself, with its own error)."""
    from pipeline.io.yaml import read_yaml

    try:
        data = read_yaml(paths.drive_yaml(drive_id))
        refs = [paths.vehicle_yaml(str(data["vehicle"]))]
        if calibrations:
            refs += [paths.calibration_json(str(g)) for g in data["strain"]["gauges"].values()]
    except Exception:  # any problem: the stage reports it when it runs
        return []
    return [r for r in refs if r.is_file()]


def input_hashes(paths: Paths, stage: str, drive_id: str) -> dict[str, str]:
    """Hashes of every input of ``stage`` for one drive (see the module docstring).

    The outputs of the per-drive stages before ``stage`` in
    :data:`pipeline.stages.PER_DRIVE_STAGES` are inputs.
    """
    from pipeline.stages import PER_DRIVE_STAGES

    # ingest runs before calibrate (dvc.yaml) and does not read the calibrations: hashing them
    # there would make its manifest depend on whether calibrate had run before
    files = _files(paths.drive_dir(drive_id)) + _drive_references(
        paths, drive_id, calibrations=stage != "ingest"
    )
    # the vehicle identified from the drive, where the identification has run
    files += [p for p in [paths.identified_vehicle(drive_id)] if p.is_file()]
    order = list(PER_DRIVE_STAGES)
    for upstream in order[: order.index(stage)] if stage in order else order:
        if upstream in STAGE_OUTPUTS:
            for out in output_paths(paths, upstream, drive_id):
                files += _files(out)
            # files the upstream stage wrote beyond its declared outputs
            files += [p for p in _recorded_outputs(paths, upstream, drive_id) or [] if p.is_file()]
    return _hash_files(paths, sorted(set(files)))


def _module_file(name: str, package_root: Path) -> Path | None:
    parts = name.split(".")
    base = package_root.parent.joinpath(*parts)
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


@functools.lru_cache(maxsize=64)
def code_files(module: str) -> tuple[Path, ...]:
    """Files of the ``pipeline`` modules that ``module`` imports, transitively, and itself.

    A static walk of every ``import`` statement (also inside functions), with the packages'
    ``__init__`` files, which run on import.
    """
    import pipeline

    package_root = Path(pipeline.__file__).resolve().parent
    seen: set[Path] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name.startswith(_NOT_CODE_OF_RESULTS):
            continue
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            path = _module_file(".".join(parts[:i]), package_root)
            if path is None or path in seen:
                continue
            seen.add(path)
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    todo += [a.name for a in node.names if a.name.split(".")[0] == "pipeline"]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    if node.module.split(".")[0] == "pipeline":
                        todo.append(node.module)
                        # `from pipeline import schema`: the name may be a module
                        todo += [f"{node.module}.{a.name}" for a in node.names]
    return tuple(sorted(seen))


def code_hashes(stage: str) -> dict[str, str]:
    import pipeline

    parent = Path(pipeline.__file__).resolve().parent.parent
    return {
        p.relative_to(parent).as_posix(): file_hash(p)
        for p in code_files(f"pipeline.stages.{stage}")
    }


@functools.lru_cache(maxsize=64)
def params_sections(stage: str) -> tuple[str, ...]:
    """The ``params.yaml`` sections the stage module reads: every ``config.<section>``."""
    import pipeline

    path = Path(pipeline.__file__).resolve().parent / "stages" / f"{stage}.py"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    fields = {f.name for f in dataclasses.fields(PipelineConfig)} - {"drives", "fleet"}
    found = {
        node.attr
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id == "config"
        and node.attr in fields
    }
    return tuple(sorted(found))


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


def params_hashes(config: PipelineConfig, stage: str) -> dict[str, str]:
    out = {}
    for section in params_sections(stage):
        text = json.dumps(_jsonable(getattr(config, section)), sort_keys=True)
        out[section] = hashlib.sha256(text.encode()).hexdigest()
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


def drive_files(paths: Paths, drive_id: str) -> dict[Path, tuple[int, int, int]]:
    """Every processed or report file of one drive, with (mtime_ns, size, inode).

    ``processed/<folder>/<drive>.*``, ``processed/<folder>/<sub>/<drive>.*`` and everything in
    ``reports/drives/<drive>/``; temporaries excluded.
    """
    found = [*paths.processed.glob(f"*/{drive_id}.*"), *paths.processed.glob(f"*/*/{drive_id}.*")]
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
