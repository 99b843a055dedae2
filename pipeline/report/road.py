"""The road estimated from the wheel loads on the drive page (stage ``road_estimate``).

Where the drive has a road profile (survey or on-car sensors): the estimate against that
profile, both in the estimate's recoverable band - the profiles over a stretch, their PSDs,
and the IRI per section with the estimate's 95 % interval beside the profile's IRI in the same
band and over the full band. Where it has none, the estimate is the drive's roughness, and
every figure and table says it is an estimate. The figures are built in
:mod:`pipeline.report.figures`; the values come from ``processed/road_estimate`` and the
``estimated`` rows of ``processed/roughness``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.signal

from pipeline import schema
from pipeline.report import figures
from pipeline.report.html import DISPLAY_NAMES, Page, to_display_units
from pipeline.road.roughness import ESTIMATED, MEAN_TRACK, estimated_rows, measured_rows

#: Length of the stretch of profile shown, m.
STRETCH_M = 100.0
#: Welch segment of the PSDs, m (a tenth of a 2000 m section: 19 averages with overlap).
PSD_SEGMENT_M = 200.0
#: Columns of the reference (the drive's own profile in the estimate's band).
REFERENCE = {t: f"reference_{schema.height(t)}" for t in schema.TRACKS}

DISPLAY_NAMES |= {
    "source": "source",
    "iri_low_m_per_km": "IRI 95 % low [m/km]",
    "iri_high_m_per_km": "IRI 95 % high [m/km]",
    "iri_estimated_m_per_km": "IRI estimated [m/km]",
    "iri_reference_in_band_m_per_km": "IRI profile, same band [m/km]",
    "iri_reference_full_band_m_per_km": "IRI profile, full band [m/km]",
    "error_in_band_pct": "error, same band [%]",
    "interval_covers_reference": "interval covers profile",
    "iso8608_class_estimated": "ISO 8608 class estimated",
    "iso8608_class_reference": "ISO 8608 class profile",
    "band_shortest_m": "band shortest [m]",
    "band_longest_m": "band longest [m]",
    "vehicle_source": "vehicle",
    "iri_front_m_per_km": "IRI front wheel [m/km]",
    "iri_rear_m_per_km": "IRI rear wheel [m/km]",
    "allowance_sd_pct": "allowance sd [%]",
}

NO_ROAD_TEXT = (
    "This drive has no road input (no road in drive.yaml: no survey, no on-car height "
    "sensors). Its roughness is the road estimated from its own wheel loads (the car as a "
    "profiler, stage road_estimate), limited to the band the loads carry, with 95 % "
    "intervals. Nothing is simulated or compared over it: a simulation over a road estimated "
    "from the same loads would only give those loads back."
)


@dataclass(frozen=True)
class EstimateFile:
    """A drive's ``processed/road_estimate`` table, read one section at a time when asked (the
    page shows one section of it; a long drive's whole table is large)."""

    path: Path

    @property
    def empty(self) -> bool:
        import pyarrow.parquet as pq

        return pq.ParquetFile(self.path).metadata.num_rows == 0

    def section(self, section_id: int) -> pd.DataFrame:
        from pipeline.io.parquet import read_table

        return read_table(self.path, filters=[(schema.SECTION_ID, "=", int(section_id))])


def section_rows(estimate: pd.DataFrame | EstimateFile, section_id: int) -> pd.DataFrame:
    """The rows of one section of the estimate (a frame, or an :class:`EstimateFile`)."""
    if isinstance(estimate, EstimateFile):
        return estimate.section(section_id)
    return estimate[estimate[schema.SECTION_ID] == section_id]


def stretch(
    estimate: pd.DataFrame | EstimateFile, section_id: int, length_m: float = STRETCH_M
) -> pd.DataFrame:
    """``length_m`` of the estimate in the middle of a section (its finite points)."""
    rows = section_rows(estimate, section_id)
    if rows.empty:
        return rows
    x = rows[schema.DISTANCE].to_numpy()
    centre = 0.5 * (x[0] + x[-1])
    keep = np.abs(x - centre) <= 0.5 * length_m
    return rows[keep]


def profile_psds(rows: pd.DataFrame) -> pd.DataFrame:
    """Welch PSD (one-sided, m^3 per cycle/m) of the estimate and the reference per track.

    ``rows``: one section of the road_estimate table (regular grid); non-finite points (the
    section's ends the loads did not reach) are left out first.
    """
    x = rows[schema.DISTANCE].to_numpy(dtype=float)
    if x.size < 16:
        return pd.DataFrame()
    dx = float(np.median(np.diff(x)))
    out = []
    for track in schema.TRACKS:
        columns = {"estimate": schema.height(track), "reference": REFERENCE[track]}
        columns = {k: c for k, c in columns.items() if c in rows}
        values = {k: rows[c].to_numpy(dtype=float) for k, c in columns.items()}
        ok = np.logical_and.reduce([np.isfinite(v) for v in values.values()])
        if ok.sum() < 16:
            continue
        nperseg = min(round(PSD_SEGMENT_M / dx), int(ok.sum()))
        frame = {}
        for name, v in values.items():
            n, p = scipy.signal.welch(
                v[ok], fs=1.0 / dx, window="hann", nperseg=nperseg, detrend="linear"
            )
            frame["frequency_cycles_per_m"] = n
            frame[f"{name}_psd_m3"] = p
        out.append(pd.DataFrame({"track": track, **frame}))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def iri_table(roughness: pd.DataFrame, keep: set[int]) -> pd.DataFrame:
    """Per included section and track: the estimate's IRI and 95 % interval, the drive's own
    profile's IRI in the same band and over the full band (when it has one), the error in the
    same band, the interval's verdict, the ISO 8608 classes and the band."""
    est = estimated_rows(roughness)
    est = est[est[schema.SECTION_ID].isin(keep)]
    if est.empty:
        return est
    out = est[[schema.SECTION_ID, "track", "start_m", "end_m"]].copy()
    out["iri_estimated_m_per_km"] = est["iri_m_per_km"]
    out["iri_low_m_per_km"] = est["iri_low_m_per_km"]
    out["iri_high_m_per_km"] = est["iri_high_m_per_km"]
    reference = est["reference_iri_m_per_km"].astype(float)
    if reference.notna().any():
        measured = measured_rows(roughness).set_index([schema.SECTION_ID, "track"])
        key = pd.MultiIndex.from_frame(est[[schema.SECTION_ID, "track"]])
        out["iri_reference_in_band_m_per_km"] = reference
        out["iri_reference_full_band_m_per_km"] = (
            measured["iri_m_per_km"].reindex(key).to_numpy()
            if len(measured)
            else np.full(len(out), np.nan)
        )
        out["error_in_band_pct"] = 100.0 * (est["iri_m_per_km"] / reference - 1.0)
        out["interval_covers_reference"] = (est["iri_low_m_per_km"] <= reference) & (
            reference <= est["iri_high_m_per_km"]
        )
        out["iso8608_class_reference"] = (
            measured["iso8608_class"].reindex(key).to_numpy() if len(measured) else None
        )
    if "iri_front_m_per_km" in est:
        out["iri_front_m_per_km"] = est["iri_front_m_per_km"]
        out["iri_rear_m_per_km"] = est["iri_rear_m_per_km"]
        out["allowance_sd_pct"] = 100.0 * est["iri_systematic_relative_sd"]
    out["iso8608_class_estimated"] = est["iso8608_class"]
    out["gd_n0_m3"] = est["gd_n0_m3"]
    out["band_shortest_m"] = est["band_shortest_m"]
    out["band_longest_m"] = est["band_longest_m"]
    out["vehicle_source"] = est["vehicle_source"]
    return out.reset_index(drop=True)


def add_road_estimate(
    page: Page,
    add,
    estimate: pd.DataFrame | EstimateFile,
    roughness: pd.DataFrame,
    keep: set[int],
    detail_section: int | None,
) -> None:
    """The subsection "Road estimated from the wheel loads" (``add`` as in
    :func:`pipeline.report.drive.build_drive_report`); ``estimate`` is the road_estimate
    table, or an :class:`EstimateFile` of it."""
    page.raw('<h3 id="road-estimate">Road estimated from the wheel loads</h3>')
    table = iri_table(roughness, keep)
    if estimate.empty or table.empty:
        page.paragraph("No included section has an estimate (too slow or too short).", "warn")
        return
    has_reference = "iri_reference_in_band_m_per_km" in table
    vehicle = ", ".join(sorted(set(table["vehicle_source"])))
    page.paragraph(
        "The road under both wheel tracks estimated from the four smoothed wheel loads: an "
        "augmented-state Kalman filter and RTS smoother of the 7-DOF car with the road under "
        f"each wheel as a state (vehicle: {vehicle}), front and rear wheels combined a "
        "wheelbase apart, kept to the band the loads carry (band per section in the table; "
        "waves outside it are in neither the estimate nor its comparison). "
        + (
            "The drive's own profile is shown in the same band: the only fair comparison. "
            if has_reference
            else "This is an estimate: the drive has no measured road to check it against. "
        )
        + "The 95 % interval combines the posterior's spread with an allowance for what it "
        "cannot see: the identified car's parameter covariance and each wheel's load gain "
        "sd (identification.load_gain_sd), propagated to the IRI, and the disagreement of "
        "each track's front and rear wheel estimated on their own (what the axles share "
        "taken as large as one wheel's own error)."
    )
    if detail_section is None or detail_section not in set(table[schema.SECTION_ID]):
        detail_section = int(table[schema.SECTION_ID].iloc[0])
    shown = section_rows(estimate, detail_section)
    rows = stretch(shown, detail_section)
    if len(rows):
        add(
            "road_estimate_profile.png",
            figures.road_estimate_profile_figure(rows, REFERENCE if has_reference else None),
            f"Estimated road profile (95 % band) over {STRETCH_M:g} m of section "
            f"{detail_section}" + (", and the drive's profile in the same band" * has_reference),
            rows,
        )
    psds = profile_psds(shown)
    if len(psds):
        band = table[table[schema.SECTION_ID] == detail_section].iloc[0]
        add(
            "road_estimate_psd.png",
            figures.road_estimate_psd_figure(
                psds, float(band["band_shortest_m"]), float(band["band_longest_m"])
            ),
            f"Displacement PSD of the estimated profile, section {detail_section}"
            + (", and of the drive's profile in the same band" * has_reference),
            psds,
        )
    add(
        "road_estimate_iri.png",
        figures.road_estimate_iri_figure(table),
        "IRI per included section and track: the estimate with its 95 % interval"
        + (", the drive's profile in the same band and over the full band" * has_reference),
        table,
    )
    tracks = table[table["track"] != MEAN_TRACK]
    if has_reference and tracks["iri_reference_in_band_m_per_km"].notna().any():
        error = tracks["error_in_band_pct"].abs()
        page.paragraph(
            f"Estimate vs the drive's profile in the same band, {len(tracks)} section x track "
            f"values: |IRI error| mean {error.mean():.1f} %, largest {error.max():.1f} %; the "
            f"95 % interval covers the profile's IRI in "
            f"{100 * tracks['interval_covers_reference'].mean():.0f} % of them."
        )
    page.table(to_display_units(table))


def estimate_label(roughness: pd.DataFrame) -> str:
    """``" (estimated from the wheel loads)"`` when the rows are estimated, else ``""``."""
    if "source" in roughness and len(roughness) and (roughness["source"] == ESTIMATED).all():
        return " (estimated from the wheel loads)"
    return ""
