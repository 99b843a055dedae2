"""The stages of the pipeline, declared once: name, order, inputs, outputs, params, code.

Everything that needs the stage list derives it from :data:`STAGES`:

- ``dvc.yaml`` is generated from it (``python -m pipeline.registry`` writes it,
  ``python -m pipeline.registry --check`` fails when the committed file differs;
  tests/test_dvc_contract.py checks the same);
- :data:`pipeline.paths.PER_DRIVE_TABLES` and :data:`pipeline.paths.QUALITY_STAGES`;
- the incremental manifests (:mod:`pipeline.fleet.incremental`): a drive's inputs of a stage
  are its declared ``deps``, its params the declared keys, its code :func:`code_files`.

A stage's code is not declared by hand: it is the module ``pipeline.stages.<name>`` and every
``pipeline`` module that it imports, transitively (a static walk of the import statements,
also inside functions; package ``__init__`` files, which run on import, hold no imports).
Left out: :mod:`pipeline.config` (its result is hashed as the params) and this module (its
entries reach DVC and the manifests as the deps and params themselves).

Adding a stage is one :class:`Stage` entry in :data:`STAGES`, at its place in the order, plus
its module ``pipeline/stages/<name>.py`` (``run_drive(config, paths, drive_id)`` for a
per-drive stage); then ``python -m pipeline.registry`` rewrites ``dvc.yaml``.

This module imports nothing from the package at import time (:mod:`pipeline.paths` imports it).
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import functools
import hashlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parent


@dataclass(frozen=True)
class Out:
    """One output folder of a stage (relative to the repository root)."""

    path: str
    #: DVC leaves the folder's files in place before the stage runs (per-drive outputs: the
    #: stage itself skips unchanged drives and prunes removed ones).
    persist: bool = True
    #: A DVC metrics folder (``dvc metrics show``), not cached.
    metric: bool = False


@dataclass(frozen=True)
class Stage:
    """One stage: ``python -m pipeline stage <name>`` runs ``pipeline.stages.<name>``.

    ``deps`` are the data it reads: ``raw/...`` folders and outputs of earlier stages
    (``processed/<table>``, ``processed/quality/<stage>``, ``processed/metrics``,
    ``processed/calibration``). ``params`` are the ``params.yaml`` entries it reads: a whole
    section (``"ingest"``) or one key (``"comparison.sn_slope"``), also the keys a section it
    reads carries from another (:data:`pipeline.config.SHARED_KEYS`); ``"drives"`` for every
    stage that loops over the drives. ``per_drive``: its work is one task per drive
    (``run_drive``), skipped for a drive whose manifest is unchanged. ``finish``: the module
    has ``finish(config, paths)``, run after the drives (declared here so that a stage whose
    drives are all unchanged does not import its module to find out).
    """

    name: str
    deps: tuple[str, ...]
    outs: tuple[Out, ...]
    params: tuple[str, ...]
    per_drive: bool = True
    finish: bool = False

    @property
    def module(self) -> str:
        return f"pipeline.stages.{self.name}"


_QUALITY = "processed/quality/"

#: Every stage, in the order they run (a topological order: every ``processed/`` dep is an
#: output of an earlier stage).
STAGES: tuple[Stage, ...] = (
    Stage(
        "ingest",
        deps=("raw/drives", "raw/vehicles"),
        outs=(Out("processed/signals"), Out("processed/profile"), Out(_QUALITY + "ingest")),
        params=(
            "drives",
            "ingest",
            "segmentation.speed_classes_kmh",
            "segmentation.class_tolerance_kmh",
        ),
    ),
    Stage(
        "calibrate",
        deps=("raw/calibration",),
        outs=(Out("processed/calibration", persist=False),),
        params=("calibration",),
        per_drive=False,
    ),
    Stage(
        "loads",
        deps=("processed/signals", "processed/calibration", "raw/drives", "raw/vehicles"),
        outs=(Out("processed/loads"), Out(_QUALITY + "loads")),
        params=(
            "drives",
            "loads",
            "ingest.max_static_load_error",
            "ingest.standstill_speed_mps",
        ),
    ),
    Stage(
        "smooth",
        deps=("processed/loads", "processed/signals"),
        outs=(Out("processed/smoothed"), Out(_QUALITY + "smooth")),
        params=("drives", "smoothing", "ingest.standstill_speed_mps"),
    ),
    Stage(
        "segment",
        deps=(
            "processed/signals",
            "processed/smoothed",
            "processed/profile",
            "raw/drives",
            "raw/vehicles",
        ),
        outs=(Out("processed/sections"), Out("processed/alignment"), Out(_QUALITY + "segment")),
        params=("drives", "segmentation", "alignment", "ingest.standstill_speed_mps"),
    ),
    Stage(
        "identify",
        deps=(
            "processed/signals",
            "processed/smoothed",
            "processed/sections",
            "processed/alignment",
            "processed/profile",
            "raw/drives",
            "raw/vehicles",
        ),
        outs=(Out("processed/identification"),),
        params=("drives", "identification", "ingest.standstill_speed_mps"),
    ),
    Stage(
        "road_estimate",
        deps=(
            "processed/signals",
            "processed/smoothed",
            "processed/sections",
            "processed/profile",
            "processed/alignment",
            "processed/identification",
            "raw/drives",
            "raw/vehicles",
        ),
        outs=(
            Out("processed/road_estimate"),
            Out("processed/road_estimate_roughness"),
            Out("processed/road_estimate_intervals"),
            Out(_QUALITY + "road_estimate"),
        ),
        params=("drives", "road_estimate", "identification.load_gain_sd"),
    ),
    Stage(
        "roughness",
        deps=(
            "processed/profile",
            "processed/sections",
            "processed/alignment",
            "processed/road_estimate_roughness",
            "processed/road_estimate_intervals",
            "raw/drives",
        ),
        outs=(Out("processed/roughness"), Out("processed/roughness_intervals")),
        params=("drives", "roughness"),
    ),
    Stage(
        "simulate",
        deps=(
            "processed/signals",
            "processed/profile",
            "processed/sections",
            "processed/alignment",
            "processed/identification",
            "raw/drives",
            "raw/vehicles",
        ),
        outs=(
            Out("processed/simulated"),
            Out("processed/tyre_effects"),
            Out(_QUALITY + "simulate"),
        ),
        params=(
            "drives",
            "simulation",
            "comparison.reference_model",
            "comparison.reference_tyre_model",
        ),
    ),
    Stage(
        "compare",
        deps=(
            "processed/signals",
            "processed/smoothed",
            "processed/simulated",
            "processed/sections",
            "processed/roughness",
            "processed/profile",
            "processed/alignment",
            "processed/identification",
            "processed/quality/loads",
            "raw/drives",
            "raw/vehicles",
        ),
        outs=(Out("processed/comparison"), Out("processed/metrics", metric=True)),
        params=("drives", "comparison", "report"),
    ),
    Stage(
        "report",
        deps=(
            "processed/signals",
            "processed/profile",
            "processed/loads",
            "processed/smoothed",
            "processed/sections",
            "processed/alignment",
            "processed/roughness",
            "processed/roughness_intervals",
            "processed/road_estimate",
            "processed/simulated",
            "processed/comparison",
            "processed/identification",
            "processed/calibration",
            "processed/quality/ingest",
            "processed/quality/loads",
            "processed/quality/smooth",
            "processed/quality/segment",
            "processed/quality/simulate",
            "processed/quality/road_estimate",
            "raw/drives",
            "raw/vehicles",
        ),
        outs=(Out("reports/drives"), Out("reports/calibration")),
        params=("drives", "comparison", "report"),
        finish=True,
    ),
    Stage(
        "fleet",
        deps=("processed/comparison", "raw/drives"),
        outs=(Out("reports/fleet", persist=False),),
        params=("drives", "comparison.reference_model", "comparison.reference_tyre_model"),
        per_drive=False,
    ),
)

BY_NAME: dict[str, Stage] = {s.name: s for s in STAGES}
STAGE_ORDER: tuple[str, ...] = tuple(s.name for s in STAGES)
#: Stages whose work is per drive (the rest work on all gauges or across drives).
PER_DRIVE_STAGES: tuple[str, ...] = tuple(s.name for s in STAGES if s.per_drive)


def stage(name: str) -> Stage:
    """The stage ``name`` (KeyError for an unknown one)."""
    return BY_NAME[name]


# kinds of outputs -------------------------------------------------------------------------
def out_kind(path: str) -> tuple[str, str]:
    """``(kind, name)`` of an output or dep folder.

    ``("table", t)`` for ``processed/<t>`` (one ``<drive>.parquet`` each), ``("quality", s)``,
    ``("metrics", "")``, ``("calibration", "")``, ``("report", "")`` (``reports/drives``:
    one folder per drive), ``("raw", <folder>)`` and ``("other", path)`` (whole folders).
    """
    parts = path.split("/")
    if parts[0] == "raw":
        return "raw", parts[1]
    if path.startswith(_QUALITY):
        return "quality", parts[2]
    if path == "processed/metrics":
        return "metrics", ""
    if path == "processed/calibration":
        return "calibration", ""
    if path == "processed/identification":
        return "identification", ""
    if path == "reports/drives":
        return "report", ""
    if parts[0] == "processed" and len(parts) == 2:
        return "table", parts[1]
    return "other", path


def per_drive_outputs(name: str) -> tuple[tuple[str, str], ...]:
    """``(kind, name)`` of each per-drive output of stage ``name`` (see :func:`out_kind`)."""
    kinds = (out_kind(o.path) for o in stage(name).outs)
    return tuple(
        k for k in kinds if k[0] in ("table", "quality", "metrics", "report", "identification")
    )


def _per_drive_kind(kind: str) -> tuple[str, ...]:
    return tuple(
        n for s in STAGES if s.per_drive for k, n in per_drive_outputs(s.name) if k == kind
    )


#: Every ``processed/<table>`` folder of one file per drive.
PER_DRIVE_TABLES: tuple[str, ...] = _per_drive_kind("table")
#: Stages that write a quality table (``processed/quality/<stage>/<drive>.parquet``).
QUALITY_STAGES: tuple[str, ...] = _per_drive_kind("quality")


# code -------------------------------------------------------------------------------------
#: Modules left out of every code closure (see the module docstring).
NOT_CODE: tuple[str, ...] = ("pipeline.config", "pipeline.registry")


def _module_file(name: str) -> Path | None:
    base = PACKAGE_ROOT.parent.joinpath(*name.split("."))
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def _is_type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _imported(tree: ast.AST) -> list[str]:
    """Names of the ``pipeline`` modules (or candidates) imported anywhere in ``tree``,
    except under ``if TYPE_CHECKING:``."""
    found: list[str] = []
    todo = [tree]
    while todo:
        node = todo.pop()
        if _is_type_checking(node):
            todo += node.orelse
            continue
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.split(".")[0] == "pipeline"]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] == "pipeline":
                found.append(node.module)
                # `from pipeline import schema`: the name may be a module
                found += [f"{node.module}.{a.name}" for a in node.names]
        todo += ast.iter_child_nodes(node)
    return found


#: The imports found in each module's source, by the SHA-256 of its bytes: parsing every
#: module of a stage's closure with ``ast`` took 0.1-0.6 s in each stage process, hashing them
#: takes milliseconds. Python's own ``__pycache__`` folder holds it (ignored by git, not a dep).
IMPORTS_CACHE = PACKAGE_ROOT / "__pycache__" / "registry-imports.json"


@functools.lru_cache(maxsize=1)
def _cache_version() -> str:
    """The hash of this module's source: the cache is rebuilt when the walk's rules change."""
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


class _ImportsCache:
    """Source hash -> the ``pipeline`` imports :func:`_imported` finds in it, on disk."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.entries: dict[str, list[str]] = {}
        self.changed = False
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data.get("version") == _cache_version():
                self.entries = {str(k): list(v) for k, v in data["imports"].items()}
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            pass  # no cache or an unreadable one: parse again

    def imports(self, source: bytes) -> list[str]:
        key = hashlib.sha256(source).hexdigest()
        found = self.entries.get(key)
        if found is None:
            found = _imported(ast.parse(source.decode("utf-8")))
            self.entries[key] = found
            self.changed = True
        return found

    def save(self) -> None:
        """Write the cache atomically; a folder that cannot be written is no error.

        Not written where Python writes no bytecode (``PYTHONDONTWRITEBYTECODE``, ``-B``): a
        user who keeps the source tree free of ``__pycache__`` gets none from here either.
        """
        if not self.changed or sys.dont_write_bytecode:
            return
        text = json.dumps({"version": _cache_version(), "imports": self.entries}, sort_keys=True)
        temporary = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            self.path.parent.mkdir(exist_ok=True)
            temporary.write_text(text, encoding="utf-8")
            os.replace(temporary, self.path)
            self.changed = False
        except OSError:
            with contextlib.suppress(OSError):
                temporary.unlink()


@functools.lru_cache(maxsize=1)
def _imports_cache() -> _ImportsCache:
    return _ImportsCache(IMPORTS_CACHE)


@functools.lru_cache(maxsize=128)
def module_files(module: str) -> tuple[Path, ...]:
    """Files of ``module`` and of every ``pipeline`` module it imports, transitively, sorted.

    The packages' ``__init__`` files on the way are included (they run on import); the
    modules of :data:`NOT_CODE` are not. Each file's imports are read from its source by
    ``ast``, or from :data:`IMPORTS_CACHE` when a file with the same bytes was read before.
    """
    cache = _imports_cache()
    seen: set[Path] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            prefix = ".".join(parts[:i])
            if prefix.startswith(NOT_CODE):
                break
            path = _module_file(prefix)
            if path is None or path in seen:
                continue
            seen.add(path)
            todo += cache.imports(path.read_bytes())
    cache.save()
    return tuple(sorted(seen))


def code_files(name: str) -> tuple[Path, ...]:
    """The code of stage ``name``: its module's :func:`module_files`."""
    return module_files(stage(name).module)


# params -----------------------------------------------------------------------------------
def params_keys(name: str) -> tuple[str, ...]:
    """The ``params.yaml`` entries stage ``name`` reads that decide its results per drive:
    its declared params without ``drives`` (which decides only which drives run)."""
    return tuple(p for p in stage(name).params if p != "drives")


# dvc.yaml ---------------------------------------------------------------------------------
_HEADER = """\
# GENERATED from pipeline/registry.py by `python -m pipeline.registry`: do not edit by hand
# (tests/test_dvc_contract.py fails when this file and the registry differ).
# One stage per step, each over all drives in params.yaml (looping inside Python); code deps
# are the files of the modules each stage imports.
"""

_PLOTS = """
# PNG figures of the reports, for `dvc plots show` / `dvc plots diff` (images shown as they are).
plots:
  - reports/drives
  - reports/fleet
"""


def _out_lines(out: Out) -> list[str]:
    options = []
    if out.metric:
        options.append("cache: false")
    if out.persist:
        options.append("persist: true")
    if not options:
        return [f"      - {out.path}"]
    return [f"      - {out.path}:"] + [f"          {o}" for o in options]


def dvc_yaml() -> str:
    """The text of ``dvc.yaml``, generated from :data:`STAGES`."""
    lines = [_HEADER.rstrip("\n"), "stages:"]
    for s in STAGES:
        # empty files (package __init__ without a docstring) are no dep: DVC warns about them
        code = [p.relative_to(REPO_ROOT).as_posix() for p in code_files(s.name) if p.stat().st_size]
        lines += [f"  {s.name}:", f"    cmd: python -m pipeline stage {s.name}", "    deps:"]
        lines += [f"      - {d}" for d in (*s.deps, *code)]
        lines += ["    params:"] + [f"      - {p}" for p in s.params]
        outs = [o for o in s.outs if not o.metric]
        metrics = [o for o in s.outs if o.metric]
        if outs:
            lines.append("    outs:")
            for out in outs:
                lines += _out_lines(out)
        if metrics:
            lines.append("    metrics:")
            for out in metrics:
                lines += _out_lines(out)
    return "\n".join(lines) + "\n" + _PLOTS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.registry",
        description="Write dvc.yaml from the stage registry (pipeline/registry.py).",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="only check that dvc.yaml is up to date (exit 1 if not)",
    )
    parser.add_argument(
        "--root",
        default=str(REPO_ROOT),
        help="repository root holding dvc.yaml (default: this one)",
    )
    args = parser.parse_args(argv)
    target = Path(args.root) / "dvc.yaml"
    text = dvc_yaml()
    if args.check:
        current = target.read_text(encoding="utf-8") if target.is_file() else ""
        if current != text:
            print(f"{target} differs from the registry: run python -m pipeline.registry")
            return 1
        return 0
    target.write_text(text, encoding="utf-8")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
