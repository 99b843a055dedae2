"""The data-quality table: every flag and every dropped sample, counted with its reason.

Rules follow the pvanalytics pattern: ``mask = rule(values, ...)`` is a boolean array on the
same samples; :func:`quality_row` turns a mask into one counted row.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

QUALITY_COLUMNS: tuple[str, ...] = (
    "stage",
    "check",
    "column",
    "action",
    "n_affected",
    "n_total",
    "value",
    "detail",
)

# ``action`` values: "dropped" removes samples, "flagged" keeps them marked (often treated as
# missing downstream), "measured" reports a number (``value``), "passed" records a clean check.


@dataclass(frozen=True)
class QualityRow:
    stage: str
    check: str
    column: str
    action: str
    n_affected: int
    n_total: int
    value: float = float("nan")
    detail: str = ""


def quality_row(
    stage: str, check: str, column: str, mask: np.ndarray, action: str, detail: str = ""
) -> QualityRow:
    """Count a boolean mask into a row; a mask with no True values is recorded as passed."""
    mask = np.asarray(mask, dtype=bool)
    affected = int(mask.sum())
    return QualityRow(
        stage=stage,
        check=check,
        column=column,
        action=action if affected else "passed",
        n_affected=affected,
        n_total=int(mask.size),
        detail=detail,
    )


def measured_row(stage: str, check: str, column: str, value: float, detail: str = "") -> QualityRow:
    """A measured figure (an offset, a weight difference) rather than a count."""
    return QualityRow(stage, check, column, "measured", 0, 0, float(value), detail)


def quality_frame(rows: list[QualityRow]) -> pd.DataFrame:
    """Rows -> the quality table with its fixed column order."""
    frame = pd.DataFrame([asdict(r) for r in rows], columns=list(QUALITY_COLUMNS))
    return frame.astype(
        {"n_affected": "int64", "n_total": "int64", "value": "float64"}
    ).reset_index(drop=True)
