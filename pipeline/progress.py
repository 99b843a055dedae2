"""Progress of long work on stderr: one line per drive and stage, its time or that it was skipped.

Printed by the fleet executor as each stage of a drive ends (in whichever worker process runs
the drive), and by ``run`` for the steps it runs itself, so that stdout stays the command's
result (``--json``). ``PIPELINE_PROGRESS=0`` in the environment (``run --quiet``,
``fleet --quiet``) turns it off.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

#: Environment variable: ``0`` turns the progress lines off (inherited by worker processes).
ENV = "PIPELINE_PROGRESS"

#: Every stage reported in this process, printed or not: (drive, stage, seconds or None).
_RECORDED: list[tuple[str, str, float | None]] = []


def enabled() -> bool:
    """Whether progress lines are printed (``PIPELINE_PROGRESS`` is not ``0``)."""
    return os.environ.get(ENV, "1") != "0"


def line(drive_id: str, stage: str, seconds: float | None) -> str:
    """``"<drive>: <stage> <seconds> s"``, or ``skipped (unchanged)`` when ``seconds`` is None."""
    what = "skipped (unchanged)" if seconds is None else f"{seconds:8.2f} s"
    return f"{drive_id}: {stage:<10} {what}"


def stage_done(drive_id: str, stage: str, seconds: float | None) -> None:
    """Record it (:func:`recorded`) and print :func:`line` on stderr (flushed at once, unless
    turned off); a closed stderr is ignored."""
    _RECORDED.append((drive_id, stage, seconds))
    if not enabled():
        return
    try:
        print(line(drive_id, stage, seconds), file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass  # progress must never fail the work


def recorded(clear: bool = False) -> list[tuple[str, str, float | None]]:
    """The stages reported in this process so far (emptied afterwards with ``clear``)."""
    out = list(_RECORDED)
    if clear:
        _RECORDED.clear()
    return out


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """No progress lines, in this process and the workers it starts meanwhile (they inherit
    the environment); the previous setting restored after."""
    before = os.environ.get(ENV)
    os.environ[ENV] = "0"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = before
