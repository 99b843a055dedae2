"""The one exception type for user errors.

A user error (bad file, missing column, wrong unit, impossible parameter) is raised as
:class:`InputError`. The CLI prints ``str(error)`` as one line and exits with code 2, without a
traceback. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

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
    """

    source: str
    where: str
    expected: str
    found: str

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f", {self.where}" if self.where else ""
        return f"{self.source}{where}: expected {self.expected}, found {self.found}"
