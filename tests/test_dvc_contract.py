"""dvc.yaml, the registry and the code agree: stages, commands, deps, outputs and params."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pipeline import registry
from pipeline.config import SHARED_KEYS, load_config, shared_keys
from pipeline.errors import InputError
from pipeline.paths import PER_DRIVE_TABLES, QUALITY_STAGES, Paths
from pipeline.registry import STAGE_ORDER

ROOT = Path(__file__).resolve().parents[1]


def _dvc() -> dict:
    return yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]


def _outs(stage: dict) -> list[str]:
    outs = []
    for entry in stage.get("outs", []) + stage.get("metrics", []):
        outs.append(entry if isinstance(entry, str) else next(iter(entry)))
    return outs


def test_dvc_yaml_is_the_one_the_registry_generates():
    """To the last dep: run ``python -m pipeline.registry`` after changing a stage."""
    assert (ROOT / "dvc.yaml").read_text(encoding="utf-8") == registry.dvc_yaml()


def test_stages_match_the_code():
    stages = _dvc()
    assert list(stages) == list(STAGE_ORDER)
    for name, stage in stages.items():
        assert stage["cmd"] == f"python -m pipeline stage {name}"
        assert f"pipeline/stages/{name}.py" in stage["deps"]
        for dep in stage["deps"]:
            # outputs of earlier stages need not exist yet (a fresh clone has none)
            if not dep.startswith(("processed/", "reports/")):
                assert (ROOT / dep).exists(), (name, dep)


def test_code_deps_are_the_modules_each_stage_imports_and_nothing_that_runs_work():
    """No re-exporting package ``__init__`` drags unrelated code in: the alignment is code of
    segment (and what reads its results through the distance map) only, not of ingest, loads
    or smooth; no stage's code holds the executor, the commands or another stage."""
    for name in STAGE_ORDER:
        files = {p.relative_to(ROOT).as_posix() for p in registry.code_files(name)}
        assert f"pipeline/stages/{name}.py" in files
        others = {f"pipeline/stages/{s}.py" for s in STAGE_ORDER if s != name}
        assert not files & others, (name, files & others)
        assert not any(f.startswith(("pipeline/fleet/", "pipeline/commands/")) for f in files)
        assert "pipeline/cli.py" not in files and "pipeline/registry.py" not in files
    for name in ("ingest", "loads", "smooth"):
        files = {p.name for p in registry.code_files(name)}
        assert "alignment.py" not in files and "sections.py" not in files, name
    for init in ROOT.glob("pipeline/**/__init__.py"):
        if init.parent.name == "pipeline":
            continue
        tree = ast.parse(init.read_text(encoding="utf-8"))
        imports = [n for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)]
        assert imports == [], f"{init.relative_to(ROOT)} imports (a re-export?)"


def test_outputs_are_the_paths_the_code_writes():
    paths = Paths.at(ROOT)
    declared = {out for stage in _dvc().values() for out in _outs(stage)}
    expected = {str(paths.stage_dir(t).relative_to(ROOT)) for t in PER_DRIVE_TABLES}
    expected |= {str(paths.quality_dir(s).relative_to(ROOT)) for s in QUALITY_STAGES}
    expected |= {
        str(p.relative_to(ROOT))
        for p in (
            paths.calibration_dir,
            paths.metrics_dir,
            paths.identification_dir,
            paths.drive_reports,
            paths.calibration_report_dir,
            paths.fleet_report_dir,
        )
    }
    assert declared == expected


def test_outputs_are_declared_once_and_consumed_after_they_are_made():
    made: dict[str, str] = {}
    for name, stage in _dvc().items():
        for dep in stage["deps"]:
            if dep.startswith("processed/"):
                assert dep in made, f"{name} reads {dep} before any stage writes it"
        for out in _outs(stage):
            assert out not in made
            made[out] = name


def _source(name: str) -> str:
    return (ROOT / "pipeline" / "stages" / f"{name}.py").read_text(encoding="utf-8")


def test_declared_data_deps_are_what_each_stage_module_reads():
    """Every ``paths.table("t", ...)`` / ``paths.quality("s", ...)`` of a stage module is a
    declared dep or output, and every declared ``processed/`` dep is named in the module."""
    for entry in registry.STAGES:
        source = _source(entry.name)
        tree = ast.parse(source)
        own = {o.path for o in entry.outs}
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("table", "quality")
                and node.args
                and isinstance(node.args[0], ast.Constant)
            ):
                folder = "processed/" + ("quality/" if node.func.attr == "quality" else "")
                assert folder + node.args[0].value in set(entry.deps) | own, (entry.name, node)
        for dep in entry.deps:
            kind, name = registry.out_kind(dep)
            if kind == "table":
                assert f'"{name}"' in source, (entry.name, dep)
            elif kind == "quality":
                assert f'"{name}"' in source or "QUALITY_STAGES" in source, (entry.name, dep)
            elif kind == "calibration":
                assert "calibration_json" in source, (entry.name, dep)
            elif kind == "metrics":
                assert "paths.metrics(" in source, (entry.name, dep)
        uses_meta = "read_drive_meta" in source
        assert uses_meta == ("raw/drives" in entry.deps), entry.name
        if "read_vehicle" in source:
            assert "raw/vehicles" in entry.deps, entry.name


def _config_reads(tree: ast.AST) -> set[str]:
    """``config.<section>[.<key>]`` chains of a module, as ``section`` or ``section.key``."""
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    found = set()
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id == "config"
        ):
            parent = parents.get(node)
            if isinstance(parent, ast.Attribute) and parent.value is node:
                found.add(f"{node.attr}.{parent.attr}")
            else:
                found.add(node.attr)
    return found


def test_declared_params_are_what_each_stage_module_reads():
    """Per key where a stage reads single keys; a whole section where it passes the section on.
    ``fleet`` (how work runs, not what it computes) is read by no stage's results."""
    for entry in registry.STAGES:
        if entry.name == "calibrate":  # run_stage passes it config.calibration
            assert entry.params == ("calibration",)
            continue
        reads = {r for r in _config_reads(ast.parse(_source(entry.name))) if r != "fleet"}
        # a section read whole carries the keys it shares with another (config.SHARED_KEYS)
        reads |= {k for r in set(reads) if "." not in r for k in shared_keys(r)}
        reads |= {
            SHARED_KEYS[s, k]
            for s, k in (r.split(".") for r in reads if "." in r)
            if (s, k) in SHARED_KEYS
        }
        declared = set(entry.params)
        for read in reads:
            section = read.split(".")[0]
            assert read in declared or section in declared, (entry.name, read)
        for item in declared - {"drives"}:
            assert item in reads or any(r.startswith(item + ".") for r in reads), (
                entry.name,
                item,
            )
        if any(r.startswith("drives") for r in reads) or entry.per_drive:
            assert "drives" in declared, entry.name


def test_params_sections_exist_and_load():
    config = load_config(ROOT / "params.yaml")
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    for stage in _dvc().values():
        for entry in stage.get("params", []):
            section, _, key = entry.partition(".")
            assert section in params
            if key:
                assert key in params[section], entry
    assert config.drives == tuple(params["drives"])
    for drive in config.drives:
        assert (ROOT / "raw" / "drives" / drive / "drive.yaml").is_file()


def test_params_yaml_holds_every_setting_at_its_default():
    """params.yaml is the one source of tunables: every field of every section's settings is a
    key there, and the shipped file holds the defaults the settings classes give (change
    both, or neither, when a default moves; an experiment changes params.yaml only)."""
    import dataclasses

    from pipeline.config import _section_classes

    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    config = load_config(ROOT / "params.yaml")
    for section, cls in _section_classes().items():
        own = {f.name for f in dataclasses.fields(cls) if (section, f.name) not in SHARED_KEYS}
        assert set(params[section]) == own, section
        assert getattr(config, section) == cls(), section


def test_a_shared_key_is_one_value_for_every_section_that_carries_it(tmp_path):
    """One standstill threshold: ``ingest.standstill_speed_mps`` reaches smoothing,
    segmentation and identification; a section giving its own is refused, naming the key."""
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["ingest"]["standstill_speed_mps"] = 0.7
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    config = load_config(path)
    assert {(s, k) for s, k in SHARED_KEYS} == {
        ("smoothing", "standstill_speed_mps"),
        ("segmentation", "standstill_speed_mps"),
        ("identification", "standstill_speed_mps"),
    }
    for section, name in SHARED_KEYS:
        assert getattr(getattr(config, section), name) == 0.7, section
    params["segmentation"]["standstill_speed_mps"] = 0.5
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    with pytest.raises(InputError) as caught:
        load_config(path)
    assert caught.value.where == "key segmentation.standstill_speed_mps"
    assert "ingest.standstill_speed_mps" in caught.value.fix


def test_no_cached_output_is_tracked_by_git():
    """dvc repro refuses to write an output that git tracks (a fresh clone would fail)."""
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout")
    tracked = set(listed.stdout.split())
    for name, stage in _dvc().items():
        for entry in stage.get("outs", []):
            out = entry if isinstance(entry, str) else next(iter(entry))
            inside = [f for f in tracked if f == out or f.startswith(out + "/")]
            assert inside == [], (name, out, inside[:3])


# every params key in turn: exactly the stages reading it are stale --------------------------
def _changed(value):
    """A different value of the same type."""
    if value is None:
        return 1.0
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        return value * 1.5 + 1
    if isinstance(value, str):
        return value + "_changed"
    if isinstance(value, list):
        return value[:-1] if len(value) > 1 else [*value, value[0]]
    raise TypeError(value)


def _params_stale(root: Path, env: dict) -> set[str]:
    """Stages that ``dvc status`` reports with changed params (``params.yaml`` among their
    changed deps; the copy has no code, data or outputs, reported deleted, which is fine)."""
    done = subprocess.run(
        [sys.executable, "-m", "dvc", "status", "--json"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    status = json.loads(done.stdout or "{}")
    return {
        name
        for name, changes in status.items()
        if any(isinstance(c, dict) and "params.yaml" in c.get("changed deps", {}) for c in changes)
    }


@pytest.mark.slow
def test_every_params_key_makes_exactly_the_stages_reading_it_stale(tmp_path):
    """For each key of params.yaml: change it, ``dvc status`` names exactly the stages that
    declare it (or its section). ``fleet.*`` changes how work runs, not any result: none."""
    root = tmp_path / "repo"
    root.mkdir()
    for name in ("dvc.yaml", "dvc.lock", "params.yaml", ".dvcignore"):
        shutil.copy(ROOT / name, root / name)
    shutil.copytree(ROOT / ".dvc", root / ".dvc", ignore=shutil.ignore_patterns("tmp", "cache"))
    env = {**os.environ, "DVC_NO_ANALYTICS": "1"}
    subprocess.run(
        [sys.executable, "-m", "dvc", "config", "core.no_scm", "true"],
        cwd=root,
        env=env,
        check=True,
        capture_output=True,
    )
    original = (ROOT / "params.yaml").read_text()
    params = yaml.safe_load(original)
    assert _params_stale(root, env) == set(), "dvc.lock is out of date with params.yaml"
    keys = [("drives", None)] + [(s, k) for s, v in params.items() if s != "drives" for k in v]
    mismatches = []
    for section, key in keys:
        changed = yaml.safe_load(original)
        if key is None:
            changed[section] = _changed(changed[section])
        else:
            changed[section][key] = _changed(changed[section][key])
        (root / "params.yaml").write_text(yaml.safe_dump(changed, sort_keys=False))
        entry = section if key is None else f"{section}.{key}"
        expected = {s.name for s in registry.STAGES if section in s.params or entry in s.params}
        found = _params_stale(root, env)
        if found != expected:
            mismatches.append((entry, sorted(found), sorted(expected)))
    assert mismatches == []
    assert len(keys) >= 40  # every key of params.yaml was tried


def _closure_by_ast(module: str) -> set[Path]:
    """The code closure of ``module`` walked with a fresh ``ast`` parse of every file (the
    reference of the cached walk)."""
    seen: set[Path] = set()
    todo = [module]
    while todo:
        parts = todo.pop().split(".")
        for i in range(1, len(parts) + 1):
            prefix = ".".join(parts[:i])
            if prefix.startswith(registry.NOT_CODE):
                break
            path = registry._module_file(prefix)
            if path is None or path in seen:
                continue
            seen.add(path)
            todo += registry._imported(ast.parse(path.read_text(encoding="utf-8")))
    return seen


def test_the_cached_code_closure_is_the_parsed_one(tmp_path, monkeypatch):
    """Every stage's code from a cold cache (parsed), from the warm cache on disk (a new
    process's view) and by a plain ast walk is the same set of files."""
    monkeypatch.setattr(registry, "IMPORTS_CACHE", tmp_path / "imports.json")
    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    for warm in (False, True):
        registry._imports_cache.cache_clear()
        registry.module_files.cache_clear()
        if warm:
            assert (tmp_path / "imports.json").is_file()
        for name in STAGE_ORDER:
            files = set(registry.code_files(name))
            assert files == _closure_by_ast(registry.stage(name).module), (name, warm)
    registry._imports_cache.cache_clear()
    registry.module_files.cache_clear()


def test_the_imports_cache_is_keyed_by_the_source_and_the_walk(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    path = tmp_path / "imports.json"
    first = b"import numpy\nfrom pipeline.io import parquet\n"
    cache = registry._ImportsCache(path)
    assert cache.imports(first) == ["pipeline.io", "pipeline.io.parquet"]
    cache.save()
    # a changed file is parsed again (a new import is not missed), the old entry kept
    changed = first + b"def f():\n    import pipeline.road.iri\n"
    again = registry._ImportsCache(path)
    assert not again.changed
    assert "pipeline.road.iri" in again.imports(changed)
    assert again.changed
    # an entry is what the source holds: a poisoned cache for other bytes is not consulted
    data = json.loads(path.read_text())
    data["imports"] = {k: ["pipeline.bogus"] for k in data["imports"]}
    path.write_text(json.dumps(data))
    assert registry._ImportsCache(path).imports(changed) == again.imports(changed)
    # another version of the walk's code (registry.py) or an unreadable file: no entries
    data["version"] = "other"
    path.write_text(json.dumps(data))
    assert registry._ImportsCache(path).entries == {}
    path.write_text("{not json")
    assert registry._ImportsCache(path).entries == {}
    # a folder that cannot be written is no error
    blocked = tmp_path / "file"
    blocked.write_text("")
    cache = registry._ImportsCache(blocked / "imports.json")
    cache.imports(first)
    cache.save()
    assert not (tmp_path / "file" / "imports.json").exists()


def test_no_imports_cache_is_written_where_python_writes_no_bytecode(tmp_path, monkeypatch):
    # PYTHONDONTWRITEBYTECODE / -B: the source tree stays free of __pycache__ (nor its folder)
    monkeypatch.setattr(sys, "dont_write_bytecode", True)
    cache = registry._ImportsCache(tmp_path / "__pycache__" / "imports.json")
    assert cache.imports(b"from pipeline.io import parquet\n") == [
        "pipeline.io",
        "pipeline.io.parquet",
    ]
    cache.save()
    assert list(tmp_path.iterdir()) == []


def test_a_stage_declares_finish_exactly_when_its_module_has_one():
    import importlib

    for entry in registry.STAGES:
        module = importlib.import_module(entry.module)
        assert entry.finish == hasattr(module, "finish"), entry.name
