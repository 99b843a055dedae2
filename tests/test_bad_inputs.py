"""The bad-input corpus (tests/bad_inputs): every bad raw input gives one clear line naming the
file, the place, what was expected and what was found, with exit code 2 and no traceback; a
usable one (a short dropout, a short profile gap, a stop) gives a warning and a counted flag in
the drive's quality table. Also: ``validate`` exits 0 on the clean base drive."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from pipeline.cli import main

ROOT = Path(__file__).resolve().parents[1]
CORPUS = Path(__file__).resolve().parent / "bad_inputs"
CASES = yaml.safe_load((CORPUS / "cases.yaml").read_text(encoding="utf-8"))
DRIVE = "tiny"


def _repository(tmp_path: Path) -> Path:
    """A repository with params.yaml (drives: [tiny]), vehicles, calibrations and base/."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = [DRIVE]
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    shutil.copytree(CORPUS / "base", tmp_path / "raw" / "drives" / DRIVE)
    return tmp_path


def _set(data: dict, key: str, value) -> None:
    *parents, last = key.split(".")
    for part in parents:
        data = data[part]
    data[last] = value


def _delete(data: dict, key: str) -> None:
    *parents, last = key.split(".")
    for part in parents:
        data = data[part]
    del data[last]


def _column(lines: list[str], name: str) -> int:
    return lines[0].split(",").index(name)


def _apply(folder: Path, edit: dict) -> None:
    """Apply one corpus edit to a drive folder (line numbers count the header as line 1)."""
    op = edit["op"]
    path = folder / edit.get("file", "drive.yaml")
    if op in ("set", "delete"):
        meta = yaml.safe_load(path.read_text())
        if op == "set":
            _set(meta, edit["key"], edit["value"])
        else:
            _delete(meta, edit["key"])
        path.write_text(yaml.safe_dump(meta, sort_keys=False))
        return
    if op == "write":
        path.write_text(edit["text"])
        return
    if op == "remove":
        path.unlink()
        return
    if op == "copy":
        shutil.copy(CORPUS / edit["src"], path)
        return
    if op == "replace_bytes":
        data = path.read_bytes()
        path.write_bytes(data.replace(edit["old"].encode(), bytes.fromhex(edit["hex"]), 1))
        return
    text = path.read_text()
    if op == "replace":
        path.write_text(text.replace(edit["old"], edit["new"], edit.get("count", -1)))
        return
    lines = text.splitlines()
    if op == "truncate":
        line = edit["line"]
        path.write_text("\n".join([*lines[: line - 1], lines[line - 1][: edit["keep_chars"]]]))
        return
    if op == "keep_lines":
        lines = lines[: edit["count"]]
    elif op == "delete_lines":
        first, last = edit["lines"]
        lines = lines[: first - 1] + lines[last:]
    elif op == "delete_every_other":
        start = edit["from_line"] - 1
        lines = lines[:start] + lines[start + 1 :: 2]
    elif op == "drop_column":
        index = _column(lines, edit["column"])
        lines = [",".join(f for k, f in enumerate(x.split(",")) if k != index) for x in lines]
    elif op in ("cells", "scale", "shift"):
        index = _column(lines, edit["column"])
        first, last = edit.get("lines", [edit.get("from_line", 2), len(lines)])
        for number in range(max(first, 2), last + 1):
            fields = lines[number - 1].split(",")
            if op == "cells":
                fields[index] = edit["value"]
            elif op == "scale":
                fields[index] = f"{float(fields[index]) * edit['factor']:.10g}"
            else:
                fields[index] = f"{float(fields[index]) + edit['add']:.5f}"
            lines[number - 1] = ",".join(fields)
    else:
        raise ValueError(f"unknown corpus op {op!r}")
    path.write_text("\n".join(lines) + "\n")


def _arguments(case: dict, root: Path, tmp_path: Path) -> list[str]:
    command = case.get("command", "validate")
    if command == "validate":
        return ["--root", str(root), "validate", str(root / "raw" / "drives" / DRIVE)]
    if command == "calibrate":
        session = tmp_path / case["session"]
        shutil.copy(CORPUS / "calibration" / case["session"], session)
        return ["--root", str(root), "calibrate", "fit", "--data", str(session), "--json"]
    return [a.replace("{root}", str(root)) for a in case["args"]]


def _prepare(case: dict, tmp_path: Path) -> tuple[Path, list[str]]:
    root = _repository(tmp_path / "repo")
    if "params" in case:  # a case may change limits in params.yaml, section by section
        params = yaml.safe_load((root / "params.yaml").read_text())
        for section, values in case["params"].items():
            if isinstance(values, dict):
                params.setdefault(section, {}).update(values)
            else:  # a list (drives) is replaced
                params[section] = values
        (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    for edit in case.get("edits", []):
        _apply(root / "raw" / "drives" / DRIVE, edit)
    return root, _arguments(case, root, tmp_path)


def test_corpus_is_large_small_and_well_formed():
    ids = [case["id"] for case in CASES]
    assert len(ids) == len(set(ids))
    assert sum("error" in c for c in CASES) >= 40
    assert all(("error" in c) != ("warning" in c) for c in CASES)
    assert all("quality" in c for c in CASES if "warning" in c)
    size = sum(p.stat().st_size for p in CORPUS.rglob("*") if p.is_file())
    assert size < 2_000_000


def test_base_drive_validates_clean(tmp_path, capsys):
    root = _repository(tmp_path)
    code = main(["--root", str(root), "validate", str(root / "raw" / "drives" / DRIVE)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""
    assert out.startswith(f"{DRIVE}: 5341 strain samples, 2197 profile points")
    # the base has no dropouts: its only flag is the strain tail after the last GPS sample
    assert [x for x in out.splitlines() if x.startswith("warning")] == [
        f"warning: {DRIVE}: outside speed record (speed_mps): 14 samples dropped"
    ]


ERRORS = [c for c in CASES if "error" in c]
WARNINGS = [c for c in CASES if "warning" in c]


@pytest.mark.parametrize("case", ERRORS, ids=[c["id"] for c in ERRORS])
def test_bad_input_gives_one_line_and_exit_2(tmp_path, capsys, case):
    _, argv = _prepare(case, tmp_path)
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    if "--json" in argv:  # the error is the one JSON document on stdout, its line inside
        assert err == ""
        lines = ["error: " + json.loads(out)["error"]["message"]]
    else:
        lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err
    for fragment in case["error"]:
        assert str(fragment) in lines[0], (fragment, lines[0])


@pytest.mark.parametrize("case", WARNINGS, ids=[c["id"] for c in WARNINGS])
def test_usable_input_warns_and_counts_in_quality_table(tmp_path, capsys, case):
    root, argv = _prepare(case, tmp_path)
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert err == ""
    warned = [x for x in out.splitlines() if x.startswith("warning:")]
    assert any(all(str(f) in x for f in case["warning"]) for x in warned), warned
    assert main(["--root", str(root), "stage", "ingest"]) == 0
    quality = pq.read_table(root / "processed" / "quality" / "ingest" / f"{DRIVE}.parquet")
    quality = quality.to_pandas()
    expected = case["quality"]
    row = quality[
        (quality["check"] == expected["check"]) & (quality["column"] == expected["column"])
    ]
    assert len(row) == 1, quality
    assert int(row["n_affected"].iloc[0]) == expected["n_affected"]
    assert row["action"].iloc[0] in ("flagged", "dropped")


@pytest.mark.parametrize(
    "case_id", ["strain_truncated_mid_row", "yaml_python_tag", "cal_too_few_points"]
)
def test_real_process_exits_2_without_traceback(tmp_path, case_id):
    case = next(c for c in CASES if c["id"] == case_id)
    _, argv = _prepare(case, tmp_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "pipeline", *argv], capture_output=True, text=True, env=env
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    if "--json" in argv:  # then stdout is the error as JSON and stderr is empty
        assert done.stderr == ""
        lines = [json.loads(done.stdout)["error"]["message"]]
    else:
        lines = done.stderr.strip().splitlines()
        assert done.stdout == ""
    assert len(lines) == 1 and all(str(f) in lines[0] for f in case["error"]), done.stderr
