"""MDF4 invalidation bits (asammdf ``Signal.invalidation_bits``): samples a logger marks invalid
are missing values, counted with their reason, never dropped from the time base.

The fixture is written here by asammdf with bits set on two strain channels and on the speed;
the same drive as CSV with those voltage cells emptied and those speed rows deleted is the
independent reference (a path through the CSV reader, not the MDF one)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from test_io_formats import _frames, _ingest, _mdf_meta, _meta, _repo, _write_mdf, _write_meta

#: 0-based sample indices marked invalid: a 0.1 s run on FL, single samples on FR, 1 s of speed.
FL_BAD = np.arange(1000, 1020)
FR_BAD = np.array([5, 2500, 4000])
SPEED_BAD = np.arange(120, 130)


def _invalid(strain, speed) -> dict[str, np.ndarray]:
    """The invalidation masks of the fixture: FL, FR and the speed."""
    masks = {}
    for name, bad, size in (
        ("FL", FL_BAD, len(strain)),
        ("FR", FR_BAD, len(strain)),
        ("speed", SPEED_BAD, len(speed)),
    ):
        masks[name] = np.zeros(size, dtype=bool)
        masks[name][bad] = True
    return masks


def test_invalid_samples_are_missing_values_counted_with_their_reason(tmp_path):
    strain, speed, road = _frames()
    # the reference: the same defects as a CSV logger writes them
    (tmp_path / "csv").mkdir()
    (tmp_path / "mdf").mkdir()
    ref_paths = _repo(tmp_path / "csv")
    folder = ref_paths.drive_dir("tiny")
    cut = strain.copy()
    cut.loc[FL_BAD, "FL_V"] = np.nan
    cut.loc[FR_BAD, "FR_V"] = np.nan
    cut.to_csv(folder / "strain.csv", index=False, float_format="%.17g")
    strain_back = pd.read_csv(folder / "strain.csv")
    speed.drop(index=SPEED_BAD).to_csv(folder / "speed.csv", index=False, float_format="%.17g")
    reference = _ingest(ref_paths)

    paths = _repo(tmp_path / "mdf")
    strain_mdf = strain_back.fillna(0.0)
    _write_mdf(
        paths.drive_dir("tiny") / "drive.mf4",
        strain_mdf,
        speed,
        road,
        invalid=_invalid(strain_mdf, speed),
    )
    _write_meta(paths, _mdf_meta(_meta(paths), "drive.mf4"))
    result = _ingest(paths)

    pd.testing.assert_frame_equal(result.signals, reference.signals)
    pd.testing.assert_frame_equal(result.profile, reference.profile)
    assert int(result.signals["FL_volt_V"].isna().sum()) == FL_BAD.size
    rows = result.quality.set_index(["check", "column"])
    assert rows.loc[("invalid voltage", "FL_volt_V"), "n_affected"] == FL_BAD.size
    assert rows.loc[("invalid voltage", "FR_volt_V"), "n_affected"] == FR_BAD.size
    assert rows.loc[("invalid voltage", "FL_volt_V"), "action"] == "flagged"
    # the CSV's empty cells are "missing voltage"; the MDF's invalid samples are not
    assert rows.loc[("missing voltage", "FL_volt_V"), "action"] == "passed"
    ref_rows = reference.quality.set_index(["check", "column"])
    assert ref_rows.loc[("missing voltage", "FL_volt_V"), "n_affected"] == FL_BAD.size
    speed_row = rows.loc[("invalid speed sample", "speed_mps")]
    assert (speed_row["action"], speed_row["n_affected"], speed_row["n_total"]) == (
        "dropped",
        SPEED_BAD.size,
        len(speed),
    )
    # the invalid speeds (-1 km/h in the file) never reach the signals
    assert result.signals["speed_mps"].min() >= 0.0
