"""Provenance of a report page: when, from which code, params and inputs, with which packages.

:func:`collect` reads what already exists (the git checkout, ``params.yaml``, the stage
manifests of :mod:`pipeline.fleet.incremental`); :func:`provenance_html` renders it in the
house style. Nothing is recomputed: the input hashes are those the manifests recorded.
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime as dt
import hashlib
import json
import os
import platform
import subprocess
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import pandas as pd

from pipeline.report.html import EMPTY, esc, table_html

PACKAGES = ("drive-pipeline", "numpy", "scipy", "pandas", "pyarrow", "polars", "statsmodels")
PACKAGES += ("matplotlib",)


@dataclass(frozen=True)
class Provenance:
    """What a page was made from (strings ready to show)."""

    generated_at: str
    git_commit: str
    git_dirty: bool | None
    params_sha256: str
    versions: dict[str, str]
    #: input path -> sha256, from the manifests
    inputs: dict[str, str] = field(default_factory=dict)
    #: where the input hashes came from (manifest paths), or why there are none
    inputs_source: str = ""


#: What the pipeline and DVC write: left out of the dirty flag.
OUTPUT_PATHSPECS = (":(exclude)dvc.lock", ":(exclude)processed", ":(exclude)reports")


def _git(root: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


#: (commit, uncommitted changes) of the code a page is made from, given by the caller: a fleet
#: store worker's scratch folder is no git checkout (or sits in an unrelated one), so the
#: driver's own git state comes with the task (:func:`pipeline.fleet.remote.run_store_task`).
#: A context variable, not the environment: two tasks in one multi-threaded worker keep theirs.
_GIVEN_SOURCE: contextvars.ContextVar[tuple[str | None, bool | None] | None] = (
    contextvars.ContextVar("given_source", default=None)
)


def git_state(root: Path) -> tuple[str | None, bool | None]:
    """(HEAD commit, uncommitted changes) of the checkout at ``root``; (None, None) when it is
    not one (or git is missing)."""
    commit = _git(root, "rev-parse", "HEAD")
    # dirty: code, params or raw inputs differ from the commit; what DVC writes (dvc.lock, the
    # outputs) is not provenance, and a first run rewriting it must not change a page's bytes
    status = (
        _git(root, "status", "--porcelain", "--untracked-files=no", "--", ".", *OUTPUT_PATHSPECS)
        if commit
        else None
    )
    return commit, None if status is None else bool(status)


@contextlib.contextmanager
def given_source(commit: str | None, dirty: bool | None):
    """Within the block, pages name ``commit`` (and ``dirty``) instead of their folder's git
    state; a ``commit`` of None changes nothing."""
    token = _GIVEN_SOURCE.set((commit, dirty) if commit else None)
    try:
        yield
    finally:
        _GIVEN_SOURCE.reset(token)


def generated_at() -> str:
    """The UTC date of today, or of ``SOURCE_DATE_EPOCH`` when set (a reproducible build).

    A date, not a time: the reports are outputs like any other and must be the same bytes
    when the same inputs are processed again the same day (serially or in parallel, inside
    ``dvc repro`` or not); the commit, params and input hashes identify the inputs exactly.
    """
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    moment = (
        dt.datetime.fromtimestamp(int(epoch), dt.UTC) if epoch and epoch.isdigit() else None
    ) or dt.datetime.now(dt.UTC)
    return moment.date().isoformat() + " (UTC)"


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = EMPTY
    return out


def collect(root: Path, params: Path, manifests: list[Path]) -> Provenance:
    """Provenance of a page made in checkout ``root`` from ``params`` and the outputs whose
    manifests are ``manifests`` (their recorded ``inputs`` and ``outputs`` hashes)."""
    commit, dirty = _GIVEN_SOURCE.get() or git_state(root)
    inputs: dict[str, str] = {}
    found = []
    for path in manifests:
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        found.append(path)
        inputs |= record.get("inputs", {})
        outputs = record.get("outputs", {})
        if isinstance(outputs, dict):
            inputs |= outputs
    source = (
        "recorded in " + ", ".join(p.relative_to(root).as_posix() for p in found)
        if found
        else "no stage manifest found (outputs made outside the incremental executor)"
    )
    return Provenance(
        generated_at=generated_at(),
        git_commit=commit or "not a git checkout",
        git_dirty=dirty,
        params_sha256=hashlib.sha256(params.read_bytes()).hexdigest() if params.is_file() else "",
        versions=package_versions(),
        inputs=dict(sorted(inputs.items())),
        inputs_source=source,
    )


def provenance_line(p: Provenance) -> str:
    """One escaped line for the top of a page."""
    dirty = {None: "", True: " (uncommitted changes)", False: ""}[p.git_dirty]
    return (
        f'<p class="note">Generated on {esc(p.generated_at)} from commit '
        f"{esc(p.git_commit[:12])}{esc(dirty)}, params.yaml {esc(p.params_sha256[:12])}; "
        '<a href="#provenance">provenance</a>.</p>'
    )


def provenance_html(p: Provenance) -> str:
    """The provenance block: a facts table, package versions, and the input hashes folded."""
    dirty = {None: EMPTY, True: "yes: uncommitted changes", False: "no"}[p.git_dirty]
    facts = pd.DataFrame(
        {
            "item": ["generated on", "git commit", "uncommitted changes", "params.yaml sha256"],
            "value": [p.generated_at, p.git_commit, dirty, p.params_sha256 or EMPTY],
        }
    )
    versions = pd.DataFrame({"package": list(p.versions), "version": list(p.versions.values())})
    inputs = pd.DataFrame({"file": list(p.inputs), "sha256": list(p.inputs.values())})
    return (
        table_html(facts, css_class="provenance", rename=False)
        + table_html(versions, css_class="provenance", rename=False)
        + f"<details><summary>{len(p.inputs)} input and output hashes "
        f"({esc(p.inputs_source)})</summary>"
        + table_html(inputs, css_class="provenance", rename=False, max_rows=1000)
        + "</details>"
    )
