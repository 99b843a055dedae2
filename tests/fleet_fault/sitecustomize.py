"""Fault injection for tests/test_fleet_executor.py: a fleet worker process dies mid-write.

Fleet workers are fresh interpreters (forkserver children, dask worker processes), which a
monkeypatch in the test process does not reach. Python imports ``sitecustomize`` at the
start of every interpreter that has this folder on its ``PYTHONPATH``: the test puts it there
with ``FLEET_TEST_FAULT=<drive>:<stage>[:<marker file>]``, and this module wraps that stage's
``run_drive`` when ``pipeline.stages.<stage>`` is imported. In a worker process (never in the
command's own, which has no multiprocessing parent) and for that drive, the wrapper starts an
atomic write of the stage's first output and is killed (SIGKILL) halfway through; with a
marker file (an absolute path), only while the marker does not exist yet (it is created
first), i.e. once. Nothing of this is in the package.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import multiprocessing
import os
import signal
import sys
from pathlib import Path

ENV = "FLEET_TEST_FAULT"


def _die_halfway(paths, stage: str, drive_id: str) -> None:
    from pipeline.fleet import incremental
    from pipeline.io.atomic import atomic_path

    target = incremental.output_paths(paths, stage, drive_id)[0]
    if target.suffix == "" or target.is_dir():
        target = target / "index.html"
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"half a file")
        os.kill(os.getpid(), signal.SIGKILL)


def _wrap(module, stage: str, drive: str, marker: Path | None) -> None:
    original = module.run_drive

    def run_drive(config, paths, drive_id):
        in_worker = multiprocessing.parent_process() is not None
        if in_worker and drive_id == drive and not (marker and marker.exists()):
            if marker:
                marker.touch()
            _die_halfway(paths, stage, drive_id)
        return original(config, paths, drive_id)

    module.run_drive = run_drive


class _WrapOnImport(importlib.abc.MetaPathFinder):
    """Finds ``pipeline.stages.<stage>`` as usual and wraps its ``run_drive`` once loaded."""

    def __init__(self, stage: str, drive: str, marker: Path | None):
        self.stage, self.drive, self.marker = stage, drive, marker

    def find_spec(self, name, path, target=None):
        if name != f"pipeline.stages.{self.stage}":
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_wrap(module):
            exec_module(module)
            _wrap(module, self.stage, self.drive, self.marker)

        spec.loader.exec_module = exec_and_wrap
        return spec


def _install(fault: str) -> None:
    drive, stage, *rest = fault.split(":", 2)
    marker = Path(rest[0]) if rest else None
    sys.meta_path.insert(0, _WrapOnImport(stage, drive, marker))


if os.environ.get(ENV):
    _install(os.environ[ENV])
