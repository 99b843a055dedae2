"""A fleet without a shared filesystem: inputs and outputs in a store behind an fsspec URL.

The store (``s3://bucket/prefix``, ``file:///path``, any fsspec URL) holds the repository's
layout: ``raw/drives/<drive>/``, ``raw/vehicles/``, ``raw/calibration/``,
``processed/calibration/`` and, per drive, its manifests
``<stage folder>/.manifest/<drive>.json`` and the outputs they record
(``processed/**/<drive>.*``, ``reports/drives/<drive>/``). A worker's task is a drive id, the
store URL, its storage options and the (small) config; in a scratch folder of its own it

1. downloads the drive's raw folder, its vehicle file, the calibration sessions and their fits
   and the drive's manifests with the outputs they record (so that unchanged stages are
   skipped), all by name: no listing of the per-drive folders, whose size grows with the
   fleet;
2. runs the drive's stages there (:func:`pipeline.fleet.executor.run_drive_task`);
3. uploads the drive's outputs and manifests and deletes the drive's files in the store that
   the run no longer has; then removes the scratch folder.

The driver (the ``fleet`` command) never sends or receives a table: it fits the calibrations
and uploads them, submits the tasks, and at the end downloads the drives' outputs for the
fleet and calibration pages (which it uploads too). Nothing depends on the workers' paths:
manifests hold paths relative to the repository, so outputs are byte-identical to a local run.
"""

from __future__ import annotations

import json
import posixpath
import shutil
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pipeline import registry
from pipeline.config import PipelineConfig
from pipeline.errors import InputError
from pipeline.paths import MANIFEST_FOLDER, Paths, check_id


def filesystem(url: str, storage_options: Mapping[str, Any] | None = None):
    """(fsspec filesystem, root path inside it) of ``url``.

    Raises
    ------
    InputError
        When no fsspec implementation serves the URL's protocol (e.g. s3fs for ``s3://``).
    """
    import fsspec

    try:
        fs, root = fsspec.core.url_to_fs(url, **dict(storage_options or {}))
    except ImportError as error:
        raise InputError(
            "--store",
            url,
            "a URL whose fsspec backend is installed (s3://: pip install s3fs)",
            str(error),
        ) from None
    except (ValueError, TypeError) as error:
        raise InputError(
            "--store", url, "an fsspec URL (s3://bucket/prefix, file:///path)", str(error)
        ) from None
    return fs, root.rstrip("/")


def _join(root: str, relative: str) -> str:
    return posixpath.join(root, relative) if root else relative


def _remote_files(fs, root: str, prefix: str) -> list[str]:
    """Paths relative to ``root`` of every file under ``root/prefix`` (none when missing)."""
    base = _join(root, prefix)
    try:
        found = fs.find(base)
    except FileNotFoundError:
        return []
    start = len(root) + 1 if root else 0
    return sorted(p[start:] for p in found if not p.endswith("/"))


def manifest_keys(drive_id: str) -> list[str]:
    """The relative paths of the drive's manifests, one per per-drive stage."""
    drive = check_id(drive_id, "drive id")
    return [
        f"{registry.stage(stage).outs[0].path}/{MANIFEST_FOLDER}/{drive}.json"
        for stage in registry.PER_DRIVE_STAGES
    ]


def _recorded(manifests: Iterable[tuple[str, bytes | None]]) -> list[str]:
    """The manifests that exist and every output they record (relative paths)."""
    out = []
    for key, content in manifests:
        if content is None:
            continue
        out.append(key)
        try:
            outputs = json.loads(content).get("outputs", {})
        except (ValueError, AttributeError):  # a broken manifest: its stage reruns anyway
            continue
        if isinstance(outputs, dict):
            out += [name for name in outputs if isinstance(name, str)]
    return sorted(set(out))


def raw_size(url: str, storage_options: Mapping[str, Any] | None, drive_id: str) -> int:
    """Bytes of the drive's raw files in the store (0 when there are none)."""
    fs, root = filesystem(url, storage_options)
    try:
        return int(fs.du(_join(root, f"raw/drives/{check_id(drive_id, 'drive id')}")))
    except FileNotFoundError:
        return 0


def drive_outputs_remote(fs, root: str, drive_id: str) -> list[str]:
    """The drive's manifests in the store and the outputs they record (relative paths).

    Read by name from the manifests, never by listing the per-drive folders: one task's cost
    does not grow with the number of drives in the store.
    """

    def content(key: str) -> bytes | None:
        try:
            return fs.cat_file(_join(root, key))
        except FileNotFoundError:
            return None

    return _recorded((key, content(key)) for key in manifest_keys(drive_id))


def drive_outputs_local(paths: Paths, drive_id: str) -> list[str]:
    """The drive's manifests below ``paths.root`` and the outputs they record that exist."""

    def content(key: str) -> bytes | None:
        path = paths.root / key
        return path.read_bytes() if path.is_file() else None

    found = _recorded((key, content(key)) for key in manifest_keys(drive_id))
    return [name for name in found if (paths.root / name).is_file()]


def download(fs, root: str, relatives: Iterable[str], local_root: Path) -> None:
    """Copy store files (relative paths) to the same relative paths below ``local_root``."""
    for relative in relatives:
        target = local_root / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        fs.get_file(_join(root, relative), str(target))


def upload(fs, root: str, relatives: Iterable[str], local_root: Path) -> None:
    """Copy local files (relative paths below ``local_root``) to the store."""
    made: set[str] = set()
    for relative in relatives:
        target = _join(root, relative)
        parent = posixpath.dirname(target)
        if parent not in made:  # a local store needs its folders; object stores ignore it
            fs.makedirs(parent, exist_ok=True)
            made.add(parent)
        fs.put_file(str(local_root / relative), target)


def _folder_files(local_root: Path, folder: str) -> list[str]:
    base = local_root / folder
    if not base.is_dir():
        return []
    return sorted(
        p.relative_to(local_root).as_posix()
        for p in base.rglob("*")
        if p.is_file() and not p.name.endswith(".tmp")
    )


def push_inputs(
    paths: Paths,
    url: str,
    drives: Sequence[str] = (),
    storage_options: Mapping[str, Any] | None = None,
) -> None:
    """Upload the local raw folders of ``drives``, every vehicle file, the calibration
    sessions and their fits."""
    fs, root = filesystem(url, storage_options)
    files = [
        *_folder_files(paths.root, "raw/vehicles"),
        *_folder_files(paths.root, "raw/calibration"),
        *_folder_files(paths.root, "processed/calibration"),
    ]
    for drive in drives:
        files += _folder_files(paths.root, f"raw/drives/{check_id(drive, 'drive id')}")
    upload(fs, root, files, paths.root)


def pull_outputs(
    paths: Paths,
    url: str,
    drives: Sequence[str],
    storage_options: Mapping[str, Any] | None = None,
) -> None:
    """Download the drives' outputs and manifests and their drive.yaml (for the fleet page)."""
    fs, root = filesystem(url, storage_options)
    for drive in drives:
        found = drive_outputs_remote(fs, root, drive)
        stale = set(drive_outputs_local(paths, drive)) - set(found)
        for relative in stale:
            (paths.root / relative).unlink()
        download(fs, root, [*found, f"raw/drives/{drive}/drive.yaml"], paths.root)


def push_pages(paths: Paths, url: str, storage_options: Mapping[str, Any] | None = None) -> None:
    """Upload the fleet and calibration pages the driver made."""
    fs, root = filesystem(url, storage_options)
    files = _folder_files(paths.root, "reports/fleet") + _folder_files(
        paths.root, "reports/calibration"
    )
    upload(fs, root, files, paths.root)


def _scratch_parent() -> str | None:
    """A dask worker's own local directory (dask purges it when the worker dies, scratch of
    a killed task included), else None: the system's temporary folder."""
    try:
        from distributed import get_worker

        return str(get_worker().local_directory)
    except (ImportError, ValueError):  # not inside a dask worker
        return None


def run_store_task(
    config: PipelineConfig,
    url: str,
    storage_options: Mapping[str, Any] | None,
    task,
    in_worker: bool = True,
    params: bytes = b"",
    source: tuple[str | None, bool | None] = (None, None),
):
    """Run one :class:`~pipeline.fleet.executor.DriveTask` against the store (see the module
    docstring); its :class:`~pipeline.fleet.executor.DriveOutcome`. ``params`` (the driver's
    params.yaml) is written into the scratch repository for the pages; ``source`` (the
    driver's git commit and uncommitted-changes flag) is what the pages' provenance names, as
    the scratch folder is no checkout. Never raises for the drive's own errors (they are in
    the outcome); store errors propagate (the executor retries the drive)."""
    from pipeline.fleet.executor import run_drive_task
    from pipeline.report.provenance import given_source

    fs, root = filesystem(url, storage_options)
    drive = check_id(task.drive_id, "drive id")
    scratch = Path(tempfile.mkdtemp(prefix=f"fleet-{drive}-", dir=_scratch_parent()))
    try:
        paths = Paths.at(scratch)
        raw = _remote_files(fs, root, f"raw/drives/{drive}")
        inputs = [*raw, *_remote_files(fs, root, "processed/calibration")]
        inputs += _remote_files(fs, root, "raw/calibration")  # drive.yaml names its gauges
        try:
            vehicle = str(read_yaml_remote(fs, root, f"raw/drives/{drive}/drive.yaml")["vehicle"])
            inputs.append(f"raw/vehicles/{check_id(vehicle, 'vehicle id')}.yaml")
        except Exception:  # a missing or broken drive.yaml: the ingest stage reports it
            pass
        if params:
            paths.params.write_bytes(params)
        before = drive_outputs_remote(fs, root, drive)
        download(fs, root, [p for p in inputs if fs.exists(_join(root, p))] + before, scratch)
        with given_source(*source):
            outcome = run_drive_task(config, paths, task, in_worker=in_worker)
        if outcome.ran:
            after = drive_outputs_local(paths, drive)
            # manifests last: a worker dying mid-upload leaves no manifest newer than its outputs
            after.sort(key=lambda p: f"/{MANIFEST_FOLDER}/" in f"/{p}")
            upload(fs, root, after, scratch)
            gone = sorted(set(before) - set(after))
            if gone:
                fs.rm([_join(root, p) for p in gone])
        return outcome
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def read_yaml_remote(fs, root: str, relative: str) -> Any:
    """A YAML file of the store, parsed."""
    import yaml

    with fs.open(_join(root, relative), "rb") as handle:
        return yaml.safe_load(handle)
