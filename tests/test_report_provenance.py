"""Provenance: the dirty flag follows code, params and raw inputs, not what DVC writes."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from pipeline.report import provenance

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


def test_dirty_flag_ignores_dvc_outputs_and_sees_params(tmp_path):
    (tmp_path / "params.yaml").write_text("drives: [a]\n")
    (tmp_path / "dvc.lock").write_text("schema: '2.0'\n")
    (tmp_path / "processed").mkdir()
    (tmp_path / "processed" / "m.json").write_text("{}\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x")
    params = tmp_path / "params.yaml"
    assert provenance.collect(tmp_path, params, []).git_dirty is False
    (tmp_path / "dvc.lock").write_text("schema: '2.0'\nstages: {}\n")
    (tmp_path / "processed" / "m.json").write_text('{"a": 1}\n')
    assert provenance.collect(tmp_path, params, []).git_dirty is False
    params.write_text("drives: [a, b]\n")
    assert provenance.collect(tmp_path, params, []).git_dirty is True
