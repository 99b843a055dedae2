"""The per-drive report: one HTML page, its figures beside it, that answers in its first screen.

First screen: drive, vehicle, date, road; per speed class the measured and simulated DLC,
peak, IRI and lift-off share; the warnings rolled up with links. Then a table of contents and
the sections in the order an engineer asks: loads, road, comparison, durability, calibration,
data quality (warnings first, passed checks folded), definitions and provenance.

Only included sections (:func:`pipeline.segmentation.sections.section_inclusion`: not a
standstill, not partial, fully covered by the road profile) enter a statistic, a figure or a
table of results; the excluded ones are listed with their reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.analysis.compare import chosen_vehicle, included_mask, load_spectra, vehicle_mask
from pipeline.analysis.rainflow import (
    level_crossings,
    rainflow,
    range_mean_histogram,
    turning_points,
)
from pipeline.analysis.statistics import drive_regressions, peak_speed_trend, speed_class_tests
from pipeline.calibration.fit import CalibrationFit
from pipeline.config import ReportSettings
from pipeline.report import figures
from pipeline.report.html import EMPTY, Page, anchor, esc, table_html, to_display_units
from pipeline.report.provenance import Provenance, provenance_html, provenance_line
from pipeline.report.road import NO_ROAD_TEXT, add_road_estimate, estimate_label
from pipeline.road.roughness import measured_rows, preferred_rows
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.segmentation.sections import section_inclusion

#: Below this peak correlation the profile alignment is reported as not found.
WEAK_ALIGNMENT = 0.5
#: Why a drive without road input has no comparison (its road was estimated from its loads).
NOT_COMPARED_TEXT = (
    "Not simulated, nothing compared: the drive has no road input, and a simulation over the "
    "road estimated from the same wheel loads would only give those loads back (circular). "
    "The road section shows the estimate."
)
#: Nominal vehicle of a comparison table with a ``vehicle`` column (nominal | identified).
NOMINAL_VEHICLE = schema.NOMINAL_VEHICLE
#: ``reference_rows(..., vehicle=ALL_VEHICLES)``: the rows of every car.
ALL_VEHICLES = "*"


@dataclass(frozen=True)
class DriveTables:
    """Everything the report shows, read from the outputs."""

    drive_id: str
    vehicle_id: str
    date: str
    road_name: str
    signals: pd.DataFrame
    profile: pd.DataFrame
    loads: pd.DataFrame
    smoothed: pd.DataFrame
    sections: pd.DataFrame
    alignment: pd.DataFrame
    roughness: pd.DataFrame
    roughness_intervals: pd.DataFrame
    simulated: pd.DataFrame  # at least the reference (model, tyre model) rows
    comparison: pd.DataFrame
    quality: pd.DataFrame
    calibrations: dict[str, CalibrationFit]
    #: weight of the vehicle file, N (for the static-mismatch warning)
    vehicle_weight_N: float = float("nan")
    provenance: Provenance | None = None
    #: page name -> relative URL (fleet, calibration)
    links: dict[str, str] = field(default_factory=dict)
    #: the identify stage's JSON (processed/identification/<drive>.json), if any
    identification: dict | None = None
    #: the road estimated from the wheel loads (processed/road_estimate): the table, or a
    #: :class:`pipeline.report.road.EstimateFile` that reads the shown section only
    road_estimate: Any = field(default_factory=pd.DataFrame)


def calibration_table(calibrations: dict[str, CalibrationFit]) -> pd.DataFrame:
    """One row per wheel: the session used, the chosen model and its fit statistics."""
    rows = []
    for wheel, fit in calibrations.items():
        rows.append(
            {
                "wheel": wheel,
                "gauge": fit.gauge_id,
                "session": str(fit.session_date),
                "model": fit.model,
                "hysteresis modelled": bool(fit.hysteresis),
                "R² [-]": f"{fit.r_squared:.6f}",
                "residual sd [mV]": fit.residual_sd_V * 1e3,
                "linearity [% FS]": fit.linearity_pct_fs,
                "hysteresis [% FS]": fit.hysteresis_pct_fs,
                "repeatability [% FS]": fit.repeatability_pct_fs,
                "warnings": "; ".join(fit.warnings) or EMPTY,
            }
        )
    return pd.DataFrame(rows)


# rows and flags ---------------------------------------------------------------------------
def reference_rows(
    comparison: pd.DataFrame, model: str, tyre_model: str, vehicle: str | None = None
) -> pd.DataFrame:
    """Rows of one (model, tyre model) and, when the table has a ``vehicle`` column, of one
    car (default the drive's answer: the identified car where simulated, else the nominal
    one; :data:`ALL_VEHICLES`: every car)."""
    if "model" not in comparison:
        return comparison
    keep = (comparison["model"] == model) & (comparison["tyre_model"] == tyre_model)
    if vehicle != ALL_VEHICLES:
        keep &= vehicle_mask(comparison, vehicle)
    return comparison[keep]


def section_flags(tables: DriveTables) -> pd.DataFrame:
    """Per section: ``included``, ``exclusion_reason`` and ``road_coverage``, as the compare
    stage decided (a comparison table without them: standstill and partial from sections)."""
    comparison = tables.comparison
    if "included" in comparison:
        first = comparison.drop_duplicates("section_id").set_index("section_id")
        flags = pd.DataFrame({"section_id": tables.sections["section_id"]})
        for column in ("included", "exclusion_reason", "road_coverage"):
            flags[column] = flags["section_id"].map(first[column])
        flags["included"] = flags["included"].fillna(False).astype(bool)
        flags["exclusion_reason"] = flags["exclusion_reason"].fillna("no comparison rows")
        return flags
    return section_inclusion(tables.sections)


def included_ids(flags: pd.DataFrame) -> set[int]:
    return {int(s) for s in flags.loc[flags["included"], "section_id"]}


def detail_section(sections: pd.DataFrame, allowed: set[int] | None = None) -> pd.Series | None:
    """The section shown in detail: the fastest steady included one (else the longest)."""
    if allowed is not None:
        sections = sections[sections["section_id"].isin(allowed)]
    if sections.empty:
        return None
    steady = sections[sections["steady"].astype(bool)]
    if len(steady):
        return steady.sort_values("nominal_speed_kmh").iloc[-1]
    return sections.sort_values("length_m" if "length_m" in sections else "end_m").iloc[-1]


def _weighted_mean(values: pd.Series, weights: pd.Series) -> float:
    ok = np.isfinite(values.to_numpy(dtype=float)) & np.isfinite(weights.to_numpy(dtype=float))
    if not ok.any() or weights[ok].sum() <= 0:
        return float("nan")
    return float(np.average(values[ok], weights=weights[ok]))


def speed_class_summary(
    comparison: pd.DataFrame, roughness: pd.DataFrame, model: str, tyre_model: str
) -> pd.DataFrame:
    """Per speed class over the steady included sections: the answer of the drive.

    IRI is the mean of both tracks; DLC is the standard deviation over the vehicle file's
    static wheel load, for the measurement and each simulated vehicle (``vehicle`` column:
    the drive's answer first, the identified car where simulated, then the nominal one);
    peak the largest load of any wheel; lift-off the share of wheel samples with no load
    (measured: load <= 0; simulated: the model's airborne flag); the simulated peak,
    lift-off and the bias of the first car, the bias of every other car beside it.
    """
    rows = reference_rows(comparison, model, tyre_model, vehicle=ALL_VEHICLES)
    if rows.empty:
        return pd.DataFrame()
    rows = rows[rows["steady"].astype(bool) & included_mask(rows)]
    vehicles = (
        sorted(
            rows["vehicle"].unique(),
            key=lambda v: (v != chosen_vehicle(rows), v),
        )
        if ("vehicle" in rows)
        else [None]
    )
    roughness = measured_rows(roughness)  # the road the simulation drove, never the estimate
    mean_iri = roughness[roughness["track"] == "mean"].set_index("section_id")["iri_m_per_km"]
    out = []
    for speed, group in rows.groupby("nominal_speed_kmh", sort=True):
        # the answer's car (its measured columns are those of every car)
        nominal = group if vehicles == [None] else group[group["vehicle"] == vehicles[0]]
        weights = nominal["n_samples"].astype(float)
        record = {
            "speed class [km/h]": int(speed) if float(speed).is_integer() else float(speed),
            "sections": int(nominal["section_id"].nunique()),
            "IRI [m/km]": float(mean_iri.reindex(nominal["section_id"].unique()).mean()),
            "DLC measured [-]": _weighted_mean(nominal["measured_dlc_vehicle_static"], weights),
        }
        for vehicle in vehicles:
            chosen = group if vehicle is None else group[group["vehicle"] == vehicle]
            label = "DLC simulated [-]" if vehicle is None else f"DLC simulated, {vehicle} [-]"
            record[label] = _weighted_mean(
                chosen["simulated_dlc_vehicle_static"], chosen["n_samples"].astype(float)
            )
        record |= {
            "peak measured [kN]": float(nominal["measured_peak_N"].max()) * 1e-3,
            "peak simulated [kN]": float(nominal["simulated_peak_N"].max()) * 1e-3,
            "minimum measured [kN]": float(nominal["measured_min_N"].min()) * 1e-3,
            "lift-off measured [%]": 100
            * _weighted_mean(nominal["measured_contact_loss_fraction"], weights),
            "lift-off simulated [%]": 100
            * _weighted_mean(nominal["simulated_airborne_fraction"], weights),
            "bias sim-meas [%]": _weighted_mean(nominal["bias_pct"], weights),
        }
        if len(vehicles) > 1:
            record["bias sim-meas [%]"] = record.pop("bias sim-meas [%]")
            record = {
                (f"bias sim-meas, {vehicles[0]} [%]" if k == "bias sim-meas [%]" else k): v
                for k, v in record.items()
            }
            for vehicle in vehicles[1:]:
                chosen = group[group["vehicle"] == vehicle]
                record[f"bias sim-meas, {vehicle} [%]"] = _weighted_mean(
                    chosen["bias_pct"], chosen["n_samples"].astype(float)
                )
        out.append(record)
    return pd.DataFrame(out)


def static_mismatch_pct(quality: pd.DataFrame, weight_N: float) -> float:
    """Measured static sum minus the vehicle file's weight, % of the weight (NaN if unknown)."""
    rows = quality[quality["check"] == "static sum minus vehicle weight"]
    if rows.empty or not np.isfinite(weight_N) or weight_N <= 0:
        return float("nan")
    return 100.0 * float(rows["value"].iloc[0]) / weight_N


def warnings_rollup(
    tables: DriveTables, flags: pd.DataFrame, settings: ReportSettings
) -> list[tuple[str, str]]:
    """(text, link) per warning: what was refused, flagged or estimated, and where."""
    out = []
    mismatch = static_mismatch_pct(tables.quality, tables.vehicle_weight_N)
    if np.isfinite(mismatch) and abs(mismatch) > settings.max_static_mismatch_pct:
        out.append(
            (
                f"Static mismatch {mismatch:+.1f} %: the measured static sum of the four wheels "
                f"differs from the vehicle file's weight by more than "
                f"{settings.max_static_mismatch_pct:g} %; the nominal car's "
                "simulated-minus-measured bias follows it, so read its bias-removed RMSE"
                + (
                    " (the identified car carries the measured static loads)."
                    if chosen_vehicle(tables.comparison) != NOMINAL_VEHICLE
                    else "."
                ),
                "#agreement",
            )
        )
    excluded = flags[~flags["included"]]
    if len(excluded):
        listed = ", ".join(
            f"S{int(r.section_id)} ({r.exclusion_reason})" for r in excluded.itertuples()
        )
        out.append((f"{len(excluded)} section(s) excluded: {listed}.", "#excluded-sections"))
    if len(tables.alignment):
        distance_map = DistanceMap.from_table(tables.alignment)
        peak = distance_map.peak_correlation
        weak = np.isfinite(peak) and peak < WEAK_ALIGNMENT
        if weak and not distance_map.has_nodes:
            out.append(("Profile alignment not found: simulated loads not matched.", "#road"))
    quality = tables.quality
    for action, verb in (("dropped", "dropped (refused samples)"), ("flagged", "flagged")):
        rows = quality[quality["action"] == action]
        if len(rows):
            # model variants (airborne quarter_car/cam, ...) are one check per kind
            kind = rows["check"].where(
                ~rows["check"].str.contains("/"), rows["check"].str.rsplit(" ", n=1).str[0]
            )
            grouped = rows.assign(kind=kind).groupby("kind", sort=False)["n_affected"]
            what = ", ".join(
                f"{name} ({count} x, {int(total)} samples)"
                if count > 1
                else f"{name} ({int(total)} samples)"
                for name, count, total in zip(
                    grouped.size().index, grouped.size(), grouped.sum(), strict=True
                )
            )
            plural = "s" if len(rows) > 1 else ""
            out.append((f"{len(rows)} check{plural} {verb}: {what}.", "#data-quality"))
    estimated = quality[quality["action"] == "measured"]
    if len(estimated):
        checks = ", ".join(dict.fromkeys(estimated["check"]))
        out.append((f"Estimated from the data: {checks}.", "#estimated"))
    for wheel, fit in tables.calibrations.items():
        if fit.warnings:
            out.append((f"Calibration {wheel}: {'; '.join(fit.warnings)}.", "#calibration"))
    return out


# page pieces ------------------------------------------------------------------------------
def summary_header(
    tables: DriveTables, summary: pd.DataFrame, rollup: list[tuple[str, str]], settings, model, tyre
) -> str:
    """The first screen: facts, links, provenance line, warnings and the per-class answer."""
    duration = float(tables.signals[schema.TIME].iloc[-1] - tables.signals[schema.TIME].iloc[0])
    distance = float(tables.signals[schema.DISTANCE].iloc[-1])
    facts = (
        f'<p class="facts"><b>Drive</b> {esc(tables.drive_id)} · <b>vehicle</b> '
        f"{esc(tables.vehicle_id)} · <b>date</b> {esc(tables.date)} · <b>road</b> "
        f"{esc(tables.road_name)} · {distance / 1e3:.2f} km in {duration:.0f} s, "
        f"{len(tables.sections)} sections · reference model {esc(model)} with {esc(tyre)} "
        "tyre contact</p>"
    )
    links = "".join(f'<a href="{esc(url)}">{esc(name)}</a>' for name, url in tables.links.items())
    nav = f'<p class="nav">{links}<a href="#contents">contents</a></p>'
    prov = provenance_line(tables.provenance) if tables.provenance else ""
    if rollup:
        items = "".join(
            f'<li>{esc(text)} <a href="{esc(href)}">details</a></li>' for text, href in rollup
        )
        warn = f'<div class="warnings"><b>{len(rollup)} warnings</b><ul>{items}</ul></div>'
    else:
        warn = '<p class="ok">No warnings.</p>'
    table = (
        table_html(summary, digits=3, css_class="summary", rename=False)
        if len(summary)
        else '<p class="warn">No steady included section: nothing to compare.</p>'
        if len(tables.profile)
        else f'<p class="warn">{esc(NOT_COMPARED_TEXT)} <a href="#road-estimate">Estimate</a>.</p>'
    )
    note = (
        '<p class="note">Steady included sections, all four wheels. DLC = standard deviation '
        "of the wheel load / the vehicle file's static wheel load (one reference for "
        "measured and simulated); lift-off = share of wheel samples without load; bias = mean "
        'simulated - measured over the measured mean. <a href="#definitions">Definitions</a>.'
        "</p>"
    )
    return (
        f'{facts}{nav}<section id="summary" aria-label="summary">{table}{note}{warn}'
        f'</section>{prov}<h2 id="contents">Contents</h2>'
    )


def add_vehicles(page: Page, identification: dict | None) -> None:
    """The nominal and the identified car: the parameter table of the identify stage."""
    from pipeline.report.vehicle import parameter_table

    page.raw('<h3 id="vehicles">Nominal and identified car</h3>')
    if not identification:
        page.paragraph(
            "No identification of this drive (processed/identification): the nominal car only.",
            "warn",
        )
        return
    validation = identification.get("validation", {})
    errors = validation.get("dlc_relative_error", {})
    nrmse = validation.get("nrmse", {})
    held = validation.get("sections", [])
    text = (
        f"Identified from this drive's own loads ({identification.get('method', '')} "
        f"likelihood, tyre contact {identification.get('tyre_model', '')}, training "
        f"sections {identification.get('train_sections', [])}); a parameter the drive does "
        "not determine keeps its file value and is marked not identifiable."
    )
    if held and errors.get("identified") is not None:
        text += (
            f" On the held-out sections {held}: mean |DLC error| "
            f"{100 * errors['identified']:.1f} % identified vs "
            f"{100 * errors['nominal']:.1f} % nominal, nRMSE {nrmse['identified']:.2f} vs "
            f"{nrmse['nominal']:.2f}."
        )
    page.paragraph(text)
    page.table(parameter_table(identification))


def add_statistics(page: Page, comparison: pd.DataFrame, model: str, tyre_model: str) -> None:
    """Regression results, the paired tests per speed class and the peak-vs-speed test."""
    page.paragraph(
        "OLS over the steady included section x wheel rows of this drive (statsmodels; 95 % "
        "intervals): measured DLC ~ IRI + speed, and measured peak ~ IRI + speed + wheel. "
        "Speed in m/s, IRI in m/km, peak in N. The rows of one section share its road and "
        "speed, so the intervals are optimistic; the fleet page fits across drives."
    )
    coefficients = drive_regressions(comparison, model, tyre_model)
    if len(coefficients):
        page.table(coefficients)
    else:
        page.paragraph("Too few steady sections, or no variation in IRI or speed, to fit.", "warn")
    page.paragraph(
        "Measured vs simulated per speed class: paired t-test over the section x wheel rows "
        "(mean difference measured - simulated with its 95 % interval)."
    )
    page.table(speed_class_tests(comparison, model, tyre_model))
    trend = peak_speed_trend(comparison, model, tyre_model)
    if np.isfinite(trend["slope_N_per_mps"]):
        verdict = "falls" if trend["falls"] else "does not fall significantly"
        page.paragraph(
            "Reference finding 'peak load falls as speed rises': slope of the section peak on "
            f"speed {trend['slope_N_per_mps']:.1f} N per m/s (95 % interval "
            f"{trend['ci_low']:.1f} to {trend['ci_high']:.1f}), one-sided p = "
            f"{trend['p_value_falls']:.3g} for a falling peak (n = {trend['n']}): on this drive "
            f"the peak {verdict} with speed."
        )
    else:
        page.paragraph("Peak vs speed: fewer than two steady speeds.", "warn")


def add_load_spectra(
    page: Page,
    add,
    smoothed: pd.DataFrame,
    simulated: pd.DataFrame,
    label: str,
    mask: np.ndarray | None = None,
) -> None:
    """Rainflow range spectra, level crossings and range-mean histograms of the included
    samples (``smoothed`` and ``simulated`` restricted to them, or the samples where ``mask``
    is true).

    One wheel's record is held at a time, and of its cycles only the drawn exceedance curve
    (the FL wheel's cycles are kept for the range-mean histograms): a long drive's eight
    records and their cycles do not fit in memory at once.
    """
    keys = []
    for wheel in schema.WHEELS:
        keys.append((wheel, "measured"))
        if len(simulated):
            keys.append((wheel, "simulated"))

    def series(key: tuple[str, str]) -> np.ndarray:
        frame = smoothed if key[1] == "measured" else simulated
        values = frame[schema.load(key[0])].to_numpy()
        return values if mask is None else values[mask]

    low, high = np.inf, -np.inf
    for key in keys:
        values = series(key)
        finite = values[np.isfinite(values)]
        if finite.size:
            low, high = min(low, finite.min()), max(high, finite.max())
    levels = np.linspace(low, high, 80) if np.isfinite(low) else np.zeros(1)
    curves = {}
    crossings = {}
    kept = {}
    largest_ranges = []
    for key in keys:
        values = series(key)
        values = values[np.isfinite(values)]
        # the cycles and crossings of a record are those of its turning points (taken once)
        points = turning_points(values)
        del values
        found = rainflow(points)
        crossings[key] = level_crossings(points, levels)
        curves[key] = figures.exceedance_curve(found)
        if found.range.size:
            largest_ranges.append(found.range.max())
        if key[0] == "FL":
            kept[key] = found
        del points, found
    page.paragraph(
        "Rainflow counting by ASTM E1049-85 of the included sections (measured: smoothed "
        f"loads; dashed: {label}). Damage per section uses Miner's rule with the S-N curve of "
        "params.yaml comparison."
    )
    spectrum_rows = [
        pd.DataFrame(
            {
                "wheel": key[0],
                "source": key[1],
                "level_N": levels,
                "upward_crossings": crossings[key],
            }
        )
        for key in curves
    ]
    add(
        "load_spectra.png",
        figures.load_spectrum_figure(curves, crossings, levels),
        "Rainflow range spectra and level crossings per wheel, measured and simulated",
        pd.concat(spectrum_rows, ignore_index=True),
    )
    largest = max(largest_ranges, default=1.0)
    range_edges = np.linspace(0.0, largest * 1.0001, 31)
    mean_edges = np.linspace(levels[0], levels[-1] + 1e-9, 31)
    histograms = {
        source: range_mean_histogram(kept[("FL", source)], range_edges, mean_edges)
        for source in ("measured", "simulated")
        if ("FL", source) in kept
    }
    grid = [
        {
            "source": source,
            "range_low_N": range_edges[i],
            "mean_low_N": mean_edges[j],
            "cycles": float(h[i, j]),
        }
        for source, h in histograms.items()
        for i in range(h.shape[0])
        for j in range(h.shape[1])
        if h[i, j] > 0
    ]
    add(
        "range_mean_FL.png",
        figures.range_mean_figure(histograms, range_edges, mean_edges, "Range-mean, FL"),
        "Rainflow range-mean histograms of the FL wheel, measured and simulated",
        pd.DataFrame(grid),
    )


def add_alignment(page: Page, add, alignment: pd.DataFrame) -> None:
    """The profile-alignment paragraph, a warning when the match is weak, and the distance map.

    ``add(name, figure, alt[, data])`` places a figure (as in :func:`build_drive_report`).
    """
    distance_map = DistanceMap.from_table(alignment)
    _, node_offsets = distance_map.nodes
    page.paragraph(
        f"Profile alignment: {distance_map.method}; offset {distance_map.offset_m:.3f} m"
        + (
            f", peak correlation {distance_map.peak_correlation:.3f}"
            if np.isfinite(distance_map.peak_correlation)
            else ""
        )
        + (
            f"; the car was placed on the profile by a distance map through "
            f"{node_offsets.size} of {distance_map.used.size} windows, offsets "
            f"{node_offsets.min():.3f} to {node_offsets.max():.3f} m"
            if distance_map.has_nodes
            else ""
        )
        + "."
    )
    peak = distance_map.peak_correlation
    weak = np.isfinite(peak) and peak < WEAK_ALIGNMENT
    if weak and not distance_map.has_nodes:
        page.paragraph(
            f"Warning: the alignment's peak correlation is below {WEAK_ALIGNMENT:g}; the "
            "profile may not be the road driven, or the drive's distance scale is wrong (a "
            "speed unit?). The simulated loads are not matched to the measured ones."
        )
    if distance_map.has_nodes:
        add(
            "alignment.png",
            figures.alignment_figure(alignment),
            "Offset of the profile's distance against the drive's, per window",
        )


DEFINITIONS = (
    (
        "DLC (dynamic load coefficient)",
        "standard deviation of the wheel load over a section "
        "divided by the static wheel load. Unless stated otherwise the static load is the "
        "vehicle file's, the same for measured and simulated; 'own static' divides the measured "
        "load by its first standstill's mean and the simulated one by the model's.",
    ),
    ("peak, minimum", "largest and smallest wheel load in the section."),
    (
        "lift-off share",
        "share of the wheel's samples without load: measured load <= 0, or the "
        "model's airborne flag.",
    ),
    ("bias", "mean of simulated - measured load; in % of the measured mean load."),
    (
        "RMSE, bias removed",
        "root mean square of simulated - measured after subtracting the "
        "bias (the standard deviation of the error); RMSE² = bias² + (bias-removed RMSE)².",
    ),
    ("nRMSE", "RMSE over the measured standard deviation."),
    (
        "coherence",
        "Welch magnitude squared coherence of measured and simulated load, averaged "
        "over 0.5-20 Hz (1: linearly related at every frequency).",
    ),
    (
        "fourth-power factor",
        "mean of (load / static load)^4: the road wear of the dynamic "
        "load relative to a static wheel (1 for a constant load; 1 + 6 DLC² + 3 DLC⁴ for a "
        "Gaussian load).",
    ),
    (
        "damage",
        "Miner sum of the rainflow cycles (ASTM E1049-85) of the wheel load on the S-N "
        "curve N(S) = N_ref (S / S_ref)^-m of params.yaml comparison (m = sn_slope): 1 is "
        "failure of a part with that curve; only ratios between loads are meaningful here.",
    ),
    ("damage ratio", "simulated damage over measured damage of the same section and wheel."),
    ("equivalent range", "constant load range that gives the same damage in 10^6 cycles."),
    ("IRI", "International Roughness Index (ASTM E1926), m/km; MRI is the mean of both tracks."),
    ("Gd(n0)", "displacement PSD of the road at n0 = 0.1 cycles/m (ISO 8608), 10^-6 m³."),
    (
        "waviness w",
        "exponent of the fitted road PSD Gd(n) = Gd(n0) (n / n0)^-w (ISO 8608; 2 for "
        "a typical road).",
    ),
    (
        "included section",
        "a section that is not a standstill, not the partial remainder of a "
        "fixed-length drive, and covered by the road profile over at least "
        "params.yaml report.min_road_coverage of its length.",
    ),
)


def definitions_html() -> str:
    items = "".join(f"<dt>{esc(term)}</dt><dd>{esc(text)}</dd>" for term, text in DEFINITIONS)
    return f'<dl class="glossary">{items}</dl>'


def quality_blocks(page: Page, quality: pd.DataFrame) -> None:
    """Warnings first (dropped, flagged), estimated values, then the passed checks folded."""
    order = ["stage", "check", "column", "action", "n_affected", "n_total", "detail"]
    headers = {"n_affected": "samples affected", "n_total": "samples"}
    warnings = quality[quality["action"].isin(["dropped", "flagged"])]
    page.heading("Warnings", level=3)
    if len(warnings):
        page.table(warnings[order].rename(columns=headers))
    else:
        page.paragraph("No check dropped or flagged a sample.", "ok")
    estimated = quality[quality["action"] == "measured"]
    page.raw('<h3 id="estimated">Values estimated from the data</h3>')
    page.table(estimated[["stage", "check", "column", "value", "detail"]])
    passed = quality[quality["action"] == "passed"]
    if len(passed):
        page.details(
            f"{len(passed)} passed checks",
            table_html(passed[order].rename(columns=headers), max_rows=1000),
        )


def _window_frame(
    time: np.ndarray, mask: np.ndarray, columns: dict[str, np.ndarray]
) -> pd.DataFrame:
    return pd.DataFrame({"time_s": time[mask]} | {k: v[mask] for k, v in columns.items()})


def build_drive_report(
    tables: DriveTables, model: str, tyre_model: str, settings: ReportSettings | None = None
) -> tuple[str, dict[str, bytes]]:
    """Render the page; return its HTML and the files beside it (PNG figures, and the table
    behind each figure under ``data/`` as Parquet and CSV) by relative name."""
    settings = settings or ReportSettings()
    page = Page(f"Drive report: {tables.drive_id}")
    flags = section_flags(tables)
    keep = included_ids(flags)
    excluded = set(int(s) for s in flags["section_id"]) - keep
    comparison = tables.comparison
    chosen = reference_rows(comparison, model, tyre_model)
    chosen_in = chosen[included_mask(chosen)]
    summary = speed_class_summary(comparison, tables.roughness, model, tyre_model)
    rollup = warnings_rollup(tables, flags, settings)
    sections = tables.sections.merge(flags, on="section_id", how="left")
    time = tables.smoothed[schema.TIME].to_numpy()
    sample_in = np.zeros(time.size, dtype=bool)
    for row in sections[sections["included"]].itertuples():
        sample_in[int(row.start_index) : int(row.end_index)] = True

    def add(name: str, figure, alt: str, data: pd.DataFrame | None = None) -> None:
        page.image(figures.png_bytes(figure), alt, name, data)

    reference = reference_simulation(tables, model, tyre_model)
    car = chosen_vehicle(comparison)
    label = f"{model} / {tyre_model}, {car} car"
    matched = len(reference) == len(tables.smoothed)
    detail = detail_section(tables.sections, keep)
    window_s = 4.0
    start = 0.5 * (float(detail["start_s"]) + float(detail["end_s"])) if detail is not None else 0.0

    # loads ------------------------------------------------------------------------------
    page.heading("Loads")
    distance = tables.signals[schema.DISTANCE].to_numpy()
    speed = tables.signals[schema.SPEED].to_numpy()
    # one source of roughness: the measured road's, or the estimate's when there is none
    roughness = preferred_rows(tables.roughness)
    intervals = included_intervals(preferred_rows(tables.roughness_intervals), sections)
    if len(distance) == len(tables.smoothed):
        # loads of excluded sections are left out (NaN), their speed is shown
        binned = figures.binned_loads(distance, tables.smoothed, mask=sample_in)
        add(
            "overview.png",
            figures.overview_figure(
                distance, speed, tables.smoothed, tables.sections, intervals, excluded, binned
            ),
            "Whole drive along the distance: wheel loads, speed and sections, roughness "
            "(excluded sections hatched)",
            binned,
        )
    add(
        "speed_sections.png",
        figures.speed_sections_figure(tables.signals, tables.sections),
        "Speed along the drive with sections and nominal speed classes",
        tables.sections,
    )
    loads_time = tables.loads[schema.TIME].to_numpy()
    in_window = (loads_time >= start) & (loads_time < start + window_s)
    add(
        "loads.png",
        figures.loads_figure(tables.loads, tables.smoothed, start, window_s),
        f"Calibrated and Kalman-smoothed wheel loads, {window_s:g} s of section "
        f"{int(detail['section_id']) if detail is not None else EMPTY} (the instants of the "
        "measured-vs-simulated figure)",
        _window_frame(
            loads_time,
            in_window,
            {
                f"calibrated_{schema.load(w)}": tables.loads[schema.load(w)].to_numpy()
                for w in schema.WHEELS
            }
            | {
                f"smoothed_{schema.load(w)}": tables.smoothed[schema.load(w)].to_numpy()
                for w in schema.WHEELS
            },
        ),
    )
    centre = figures.largest_correction(tables.loads, tables.smoothed, sample_in)
    zoom = np.abs(loads_time - centre) < 0.2
    add(
        "smoothing_zoom.png",
        figures.smoothing_zoom_figure(tables.loads, tables.smoothed, centre),
        "Where the smoothing shows: calibrated samples, smoothed load and its 95 % band "
        "around the largest correction",
        _window_frame(
            loads_time,
            zoom,
            {
                f"calibrated_{schema.load(w)}": tables.loads[schema.load(w)].to_numpy()
                for w in schema.WHEELS
            }
            | {
                f"smoothed_{schema.load(w)}": tables.smoothed[schema.load(w)].to_numpy()
                for w in schema.WHEELS
            }
            | {
                f"smoothed_{schema.load_sd(w)}": tables.smoothed[schema.load_sd(w)].to_numpy()
                for w in schema.WHEELS
            },
        ),
    )
    add(
        "raw_signals.png",
        figures.raw_signals_figure(tables.signals, tables.sections),
        "Raw gauge voltages of the four wheels",
        figures.envelope_frame(
            tables.signals[schema.TIME].to_numpy(),
            {schema.volt(w): tables.signals[schema.volt(w)].to_numpy() for w in schema.WHEELS},
            schema.TIME,
        ),
    )

    # road -------------------------------------------------------------------------------
    page.heading("Road")
    if len(tables.profile):
        add_alignment(page, add, tables.alignment)
        add(
            "profile.png",
            figures.profile_figure(tables.profile, tables.sections),
            "Road profile of the left and right wheel tracks",
            figures.envelope_frame(
                tables.profile[schema.DISTANCE].to_numpy(),
                {
                    schema.height(t): tables.profile[schema.height(t)].to_numpy()
                    for t in schema.TRACKS
                },
                schema.DISTANCE,
            ),
        )
    else:
        page.paragraph(NO_ROAD_TEXT, "warn")
    rough = roughness[roughness["section_id"].isin(keep)]
    label = estimate_label(rough)
    add(
        "roughness.png",
        figures.roughness_figure(intervals, rough),
        f"IRI per 100 m interval and per section along the drive, included sections{label}",
        intervals,
    )
    shown = rough[[c for c in ROUGHNESS_SHOWN if c in rough]]
    # a survey's rows have no interval (the estimate's have): its columns left out when empty
    empty = [c for c in ("iri_low_m_per_km", "iri_high_m_per_km") if c in shown]
    page.table(to_display_units(shown.drop(columns=[c for c in empty if shown[c].isna().all()])))
    add_road_estimate(
        page,
        add,
        tables.road_estimate,
        tables.roughness,
        keep,
        int(detail["section_id"]) if detail is not None else None,
    )

    # comparison -------------------------------------------------------------------------
    page.heading("Comparison")
    simulated = "model" in comparison  # a drive without road input is not simulated
    page.paragraph(
        f"Reference model {model} with {tyre_model} tyre contact, the {car} car, over the "
        "included sections (the summary shows the nominal car beside it). Loads in kN; DLC "
        "over the vehicle file's static wheel load for both."
        if simulated
        else NOT_COMPARED_TEXT,
        "" if simulated else "warn",
    )
    add_vehicles(page, tables.identification)
    page.heading("Sections", level=3)
    page.table(section_table(sections[sections["included"]], chosen_in))
    page.raw('<h3 id="excluded-sections">Excluded sections</h3>')
    dropped = sections[~sections["included"]]
    if len(dropped):
        page.table(
            dropped[["section_id", "start_m", "end_m", "length_m", "regime", "exclusion_reason"]]
        )
    else:
        page.paragraph("None: every section is included.", "ok")
    page.heading("Load statistics per section and wheel", level=3)
    page.table(to_display_units(chosen_in[[c for c in LOAD_COLUMNS if c in chosen_in]]))
    page.raw('<h3 id="agreement">Agreement of simulated and measured</h3>')
    mismatch = static_mismatch_pct(tables.quality, tables.vehicle_weight_N)
    if np.isfinite(mismatch):
        page.paragraph(
            f"Measured static sum vs the vehicle file's weight: {mismatch:+.1f} % (limit "
            f"{settings.max_static_mismatch_pct:g} %). A static offset appears as bias; the "
            "bias-removed RMSE is the dynamic disagreement.",
            "warn" if abs(mismatch) > settings.max_static_mismatch_pct else "",
        )
    page.table(to_display_units(chosen_in[[c for c in AGREEMENT_COLUMNS if c in chosen_in]]))
    steady_rows = chosen_in[chosen_in["steady"].astype(bool)] if simulated else chosen_in
    if len(steady_rows):
        add(
            "dlc_speed.png",
            figures.dlc_speed_figure(steady_rows),
            "Measured and simulated DLC per steady included section against speed",
            steady_rows[
                [
                    "section_id",
                    "wheel",
                    "mean_speed_kmh",
                    "measured_dlc_vehicle_static",
                    "simulated_dlc_vehicle_static",
                ]
            ],
        )
    if matched and detail is not None:
        add(
            "measured_vs_simulated.png",
            figures.time_comparison_figure(
                tables.smoothed, reference, start, window_s, label=label
            ),
            f"Measured and simulated wheel loads, {window_s:g} s of section "
            f"{int(detail['section_id'])} (the instants of the loads figure)",
            _window_frame(
                time,
                (time >= start) & (time < start + window_s),
                {
                    f"measured_{schema.load(w)}": tables.smoothed[schema.load(w)].to_numpy()
                    for w in schema.WHEELS
                }
                | {
                    f"simulated_{schema.load(w)}": reference[schema.load(w)].to_numpy()
                    for w in schema.WHEELS
                },
            ),
        )
        lo, hi = int(detail["start_index"]), int(detail["end_index"])
        rate = 1.0 / float(np.median(np.diff(time)))
        spectra = {
            wheel: load_spectra(
                tables.smoothed[schema.load(wheel)].to_numpy()[lo:hi],
                reference[schema.load(wheel)].to_numpy()[lo:hi],
                rate,
            )
            for wheel in schema.WHEELS
        }
        add(
            "spectra.png",
            figures.spectra_figure(
                spectra,
                f"Section {int(detail['section_id'])} ({detail['nominal_speed_kmh']:g} km/h)",
            ),
            f"PSD and coherence of measured and simulated loads, section "
            f"{int(detail['section_id'])}",
            pd.concat(
                [
                    pd.DataFrame(
                        {
                            "wheel": w,
                            "frequency_hz": s.frequency_hz,
                            "psd_measured_N2_per_hz": s.psd_measured_N2_per_hz,
                            "psd_simulated_N2_per_hz": s.psd_simulated_N2_per_hz,
                            "coherence": s.coherence,
                        }
                    )
                    for w, s in spectra.items()
                ],
                ignore_index=True,
            ),
        )
    else:
        page.paragraph(f"No simulation of {model} / {tyre_model} for this drive.", "warn")
    page.heading("Statistics", level=3)
    if simulated:
        add_statistics(page, comparison, model, tyre_model)
    else:
        page.paragraph(NOT_COMPARED_TEXT, "warn")

    # durability -------------------------------------------------------------------------
    page.heading("Durability")
    page.table(to_display_units(chosen_in[[c for c in DAMAGE_COLUMNS if c in chosen_in]]))
    add_load_spectra(
        page, add, tables.smoothed, reference if matched else reference.head(0), label, sample_in
    )

    # calibration ------------------------------------------------------------------------
    page.heading("Calibration")
    page.paragraph(
        "Voltage fitted as a polynomial in the known load (statsmodels OLS), model chosen by "
        "information criterion; loads recovered by inverting the curve with the prediction "
        "uncertainty propagated. Figures, sensitivity, zero and limits per session are on "
        "the calibration page."
    )
    page.table(calibration_table(tables.calibrations))
    calibration_url = tables.links.get("calibration page")
    if calibration_url:
        items = "".join(
            f'<li><a href="{esc(calibration_url)}#{esc(anchor(f"{f.gauge_id} {f.session_date}"))}">'
            f"{esc(w)}: {esc(f.gauge_id)}, session {esc(f.session_date)}</a></li>"
            for w, f in tables.calibrations.items()
        )
        page.raw(f"<ul>{items}</ul>")

    # data quality, definitions, provenance ----------------------------------------------
    page.heading("Data quality")
    quality_blocks(page, tables.quality)
    page.heading("Definitions")
    page.raw(definitions_html())
    page.heading("Provenance")
    if tables.provenance:
        page.raw(provenance_html(tables.provenance))
    else:
        page.paragraph("Not recorded.", "note")
    # the data behind the tables: every car's rows
    page.files |= _tables_behind(
        reference_rows(comparison, model, tyre_model, ALL_VEHICLES), sections
    )
    header = summary_header(tables, summary, rollup, settings, model, tyre_model)
    page.raw(
        '<p class="note">Tables as data: '
        + ", ".join(
            f'{esc(name)} (<a href="data/{esc(name)}.parquet" download>Parquet</a>, '
            f'<a href="data/{esc(name)}.csv" download>CSV</a>)'
            for name in ("comparison", "sections")
        )
        + ".</p>"
    )
    return page.render(header=header, toc=True), page.files


def _tables_behind(chosen: pd.DataFrame, sections: pd.DataFrame) -> dict[str, bytes]:
    from pipeline.report.html import table_files

    return table_files(chosen, "comparison") | table_files(sections, "sections")


def included_intervals(intervals: pd.DataFrame, sections: pd.DataFrame) -> pd.DataFrame:
    """The roughness intervals that lie inside included sections (a short interval at the
    end of the profile, or one over a standstill, is left out)."""
    spans = sections[sections["included"]][["start_m", "end_m"]].to_numpy(dtype=float)
    if not len(spans) or intervals.empty:
        return intervals.head(0)
    centre = 0.5 * (intervals["start_m"] + intervals["end_m"]).to_numpy()
    inside = np.zeros(len(intervals), dtype=bool)
    for lo, hi in spans:
        inside |= (centre >= lo) & (centre < hi)
    return intervals[inside]


def section_table(sections: pd.DataFrame, chosen: pd.DataFrame) -> pd.DataFrame:
    """Per included section: limits, speed, regime and the mean over wheels of DLC, with the
    largest peak and smallest load."""
    out = sections[
        [
            "section_id",
            "start_m",
            "end_m",
            "nominal_speed_kmh",
            "mean_speed_kmh",
            "steady_fraction",
            "regime",
        ]
    ].copy()
    if len(chosen):
        grouped = chosen.groupby("section_id")
        out["iri_m_per_km"] = out["section_id"].map(grouped["iri_m_per_km"].mean())
        for column in ("measured_dlc_vehicle_static", "simulated_dlc_vehicle_static"):
            out[column] = out["section_id"].map(grouped[column].mean())
        out["measured_peak_N"] = out["section_id"].map(grouped["measured_peak_N"].max())
        out["measured_min_N"] = out["section_id"].map(grouped["measured_min_N"].min())
    return to_display_units(out)


#: Columns of the roughness table shown in the road section (the estimate's own columns are in
#: its subsection).
ROUGHNESS_SHOWN = [
    "section_id",
    "track",
    "source",
    "start_m",
    "end_m",
    "iri_m_per_km",
    "iri_low_m_per_km",
    "iri_high_m_per_km",
    "rms_height_m",
    "gd_n0_m3",
    "waviness",
    "iso8608_class",
    "dominant_wavelength_m",
    "correlation_length_m",
]

LOAD_COLUMNS = [
    "section_id",
    "wheel",
    "measured_static_N",
    "vehicle_static_N",
    "measured_dlc_vehicle_static",
    "simulated_dlc_vehicle_static",
    "measured_dlc",
    "measured_peak_N",
    "simulated_peak_N",
    "measured_p99_N",
    "simulated_p99_N",
    "measured_min_N",
    "measured_contact_loss_fraction",
    "simulated_airborne_fraction",
]
AGREEMENT_COLUMNS = [
    "section_id",
    "wheel",
    "rmse_N",
    "bias_N",
    "bias_pct",
    "rmse_unbiased_N",
    "nrmse",
    "correlation",
    "coherence",
    "peak_ratio",
    "psd_peak_hz_measured",
    "psd_peak_hz_simulated",
]
DAMAGE_COLUMNS = [
    "section_id",
    "wheel",
    "measured_fourth_power",
    "simulated_fourth_power",
    "measured_damage",
    "simulated_damage",
    "damage_ratio",
    "measured_equivalent_range_N",
    "simulated_equivalent_range_N",
]


def reference_simulation(tables: DriveTables, model: str, tyre_model: str) -> pd.DataFrame:
    """The simulated loads of one (model, tyre model) and the drive's answer car (the
    identified one where simulated), on the samples of ``smoothed``."""
    sim = tables.simulated
    keep = (sim["model"] == model) & (sim["tyre_model"] == tyre_model)
    keep &= vehicle_mask(sim)
    return sim[keep].reset_index(drop=True)
