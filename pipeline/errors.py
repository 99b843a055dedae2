"""The one exception type for user errors, and the nearest-match hint for mistyped ids.

A user error (bad file, missing column, wrong unit, impossible parameter, unknown id) is
raised as :class:`InputError`. The CLI prints ``str(error)`` as one line and exits with code 2,
without a traceback (with ``--json``: the fields as one JSON document on stdout, see
:meth:`InputError.as_dict`). Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass
class InputError(Exception):
    """A problem with the user's input, described in one line.

    Parameters
    ----------
    source : str
        The file (or parameter section, or command argument) at fault.
    where : str
        The place inside it: ``"row 17"``, ``"column FL_V"``, ``"key strain.unit"``.
    expected : str
        What the pipeline expected there.
    found : str
        What it found instead.
    fix : str, optional
        The likely fix, when there is one to name: ``"did you mean 'sample-rural-c'?"``.
    """

    source: str
    where: str
    expected: str
    found: str
    fix: str = ""

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f", {self.where}" if self.where else ""
        fix = f"; {self.fix}" if self.fix else ""
        return f"{self.source}{where}: expected {self.expected}, found {self.found}{fix}"

    def __reduce__(self):
        # rebuilt from its fields (the default would call InputError(message) and fail)
        return (type(self), dataclasses.astuple(self))

    def fields(self) -> tuple[str, str, str, str, str]:
        """``(source, where, expected, found, fix)``: ``InputError(*fields)`` rebuilds it."""
        return (self.source, self.where, self.expected, self.found, self.fix)

    def as_dict(self) -> dict[str, str]:
        """The error as printed with ``--json``: ``file``, ``where``, ``expected``, ``found``,
        ``fix`` (empty when there is none) and ``message`` (the one line)."""
        return {
            "file": self.source,
            "where": self.where,
            "expected": self.expected,
            "found": self.found,
            "fix": self.fix,
            "message": str(self),
        }


def did_you_mean(value: str, known: Iterable[str], n: int = 3, listed: int = 8) -> str:
    """A hint naming the known ids nearest to a mistyped ``value`` (difflib, case-insensitive).

    Returns ``"did you mean 'a'?"`` (or ``'a' or 'b'``, at most ``n``) when some are close (a
    similarity ratio of 0.6 or more, and within 0.1 of the best), else the known ids
    themselves (``"known: a, b"``, at most ``listed`` of them), or ``""`` when there are none.
    """
    names = sorted(set(known))
    if not names:
        return ""
    by_lower: dict[str, str] = {}
    for name in names:
        by_lower.setdefault(name.lower(), name)
    target = str(value).lower()
    scored = sorted(
        ((difflib.SequenceMatcher(None, target, name).ratio(), name) for name in by_lower),
        key=lambda item: (-item[0], item[1]),
    )
    # the close ones, and of those only the nearly best (ids often share a long prefix)
    best = scored[0][0]
    close = [name for score, name in scored if score >= max(0.6, best - 0.1)][:n]
    if close:
        return "did you mean " + " or ".join(repr(by_lower[c]) for c in close) + "?"
    more = f", ... ({len(names)} in all)" if len(names) > listed else ""
    return "known: " + ", ".join(names[:listed]) + more
