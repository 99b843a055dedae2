"""The per-drive report: one self-contained HTML page with its PNG figures beside it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.analysis.compare import load_spectra
from pipeline.analysis.rainflow import level_crossings, rainflow, range_mean_histogram
from pipeline.analysis.statistics import drive_regressions, peak_speed_trend, speed_class_tests
from pipeline.calibration.fit import CalibrationFit
from pipeline.report import figures
from pipeline.report.calibration import calibration_figure
from pipeline.report.html import Page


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
                "hysteresis": bool(fit.hysteresis),
                "R²": f"{fit.r_squared:.6f}",
                "residual sd [mV]": fit.residual_sd_V * 1e3,
                "linearity [% FS]": fit.linearity_pct_fs,
                "hysteresis [% FS]": fit.hysteresis_pct_fs,
                "repeatability [% FS]": fit.repeatability_pct_fs,
                "warnings": "; ".join(fit.warnings) or "none",
            }
        )
    return pd.DataFrame(rows)


#: Below this peak correlation the profile alignment is reported as not found.
WEAK_ALIGNMENT = 0.5

SECTION_COLUMNS = [
    "section_id",
    "start_m",
    "end_m",
    "start_s",
    "end_s",
    "nominal_speed_kmh",
    "mean_speed_kmh",
    "steady_fraction",
    "steady",
    "regime",
    "partial",
]


def section_summary(tables: DriveTables, model: str, tyre_model: str) -> pd.DataFrame:
    """Per section: speed, IRI of both tracks, measured and simulated DLC and peak (kN)."""
    sections = tables.sections[[c for c in SECTION_COLUMNS if c in tables.sections]].copy()
    iri = tables.roughness.pivot_table(index="section_id", columns="track", values="iri_m_per_km")
    for track in schema.TRACKS:
        if track in iri.columns:
            sections[f"IRI {track} [m/km]"] = sections["section_id"].map(iri[track])
    chosen = tables.comparison[
        (tables.comparison["model"] == model) & (tables.comparison["tyre_model"] == tyre_model)
    ]
    if len(chosen):
        grouped = chosen.groupby("section_id")
        sections["DLC measured"] = sections["section_id"].map(grouped["measured_dlc"].mean())
        sections["DLC simulated"] = sections["section_id"].map(grouped["simulated_dlc"].mean())
        sections["peak measured [kN]"] = sections["section_id"].map(
            grouped["measured_peak_N"].max() * 1e-3
        )
        sections["correlation"] = sections["section_id"].map(grouped["correlation"].mean())
        sections["4th power measured"] = sections["section_id"].map(
            grouped["measured_fourth_power"].mean()
        )
        if "measured_damage" in chosen:
            sections["damage measured"] = sections["section_id"].map(
                grouped["measured_damage"].sum()
            )
            sections["damage simulated"] = sections["section_id"].map(
                grouped["simulated_damage"].sum()
            )
        sections["airborne simulated"] = sections["section_id"].map(
            grouped["simulated_airborne_fraction"].mean()
        )
    return sections


COMPARISON_COLUMNS = [
    "section_id",
    "wheel",
    "measured_static_N",
    "measured_dlc",
    "simulated_dlc",
    "measured_peak_N",
    "simulated_peak_N",
    "measured_p99_N",
    "simulated_p99_N",
    "rmse_N",
    "nrmse",
    "correlation",
    "peak_ratio",
    "coherence",
    "measured_fourth_power",
    "simulated_fourth_power",
    "simulated_airborne_fraction",
    "damage_ratio",
]


def reference_simulation(tables: DriveTables, model: str, tyre_model: str) -> pd.DataFrame:
    """The simulated loads of one (model, tyre model), on the samples of ``smoothed``."""
    sim = tables.simulated
    return sim[(sim["model"] == model) & (sim["tyre_model"] == tyre_model)].reset_index(drop=True)


def detail_section(sections: pd.DataFrame) -> pd.Series | None:
    """The section shown in detail: the fastest steady one (else the longest)."""
    if sections.empty:
        return None
    steady = sections[sections["steady"].astype(bool)]
    if len(steady):
        return steady.sort_values("nominal_speed_kmh").iloc[-1]
    return sections.sort_values("length_m" if "length_m" in sections else "end_m").iloc[-1]


def add_statistics(page: Page, comparison: pd.DataFrame, model: str, tyre_model: str) -> None:
    """Regression results, the paired tests per speed class and the peak-vs-speed test."""
    page.paragraph(
        "OLS over the steady section x wheel rows (statsmodels; 95 % intervals): "
        "measured DLC ~ IRI + speed, and measured peak ~ IRI + speed + wheel. "
        "Speed in m/s, IRI in m/km, peak in N."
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
    page: Page, add, smoothed: pd.DataFrame, simulated: pd.DataFrame, label: str
) -> None:
    """Rainflow range spectra, level crossings and range-mean histograms over the drive."""
    cycles = {}
    crossings = {}
    values = {}
    for wheel in schema.WHEELS:
        values[(wheel, "measured")] = smoothed[schema.load(wheel)].to_numpy()
        if len(simulated):
            values[(wheel, "simulated")] = simulated[schema.load(wheel)].to_numpy()
    finite = np.concatenate([v[np.isfinite(v)] for v in values.values()])
    levels = np.linspace(finite.min(), finite.max(), 80) if finite.size else np.zeros(1)
    for key, series in values.items():
        cycles[key] = rainflow(series)
        crossings[key] = level_crossings(series, levels)
    page.paragraph(
        "Rainflow counting by ASTM E1049-85 of the whole drive (measured: smoothed loads; "
        f"dashed: {label}). Damage per section in the tables above uses Miner's rule with the "
        "S-N curve of params.yaml comparison."
    )
    add(
        "load_spectra.png",
        figures.load_spectrum_figure(cycles, crossings, levels),
        "Rainflow range spectra and level crossings per wheel, measured and simulated",
    )
    largest = max((c.range.max() for c in cycles.values() if c.range.size), default=1.0)
    range_edges = np.linspace(0.0, largest * 1.0001, 31)
    mean_edges = np.linspace(levels[0], levels[-1] + 1e-9, 31)
    for key in (("FL", "measured"), ("FL", "simulated")):
        if key in cycles:
            add(
                f"range_mean_{key[0]}_{key[1]}.png",
                figures.range_mean_figure(
                    range_mean_histogram(cycles[key], range_edges, mean_edges),
                    range_edges,
                    mean_edges,
                    f"Range-mean histogram, {key[0]} {key[1]}",
                ),
                f"Rainflow range-mean histogram of the {key[0]} wheel, {key[1]}",
            )


def add_alignment(page: Page, add, alignment: pd.DataFrame) -> None:
    """The profile-alignment paragraph, a warning when the match is weak, and the distance map.

    ``add(name, figure, alt)`` places a figure (as in :func:`build_drive_report`).
    """
    align = alignment.iloc[0]
    nodes = alignment[alignment["used"]] if "used" in alignment else []
    page.paragraph(
        f"Profile alignment: {align['method']}; offset {align['offset_m']:.3f} m"
        + (
            f", peak correlation {align['peak_correlation']:.3f}"
            if np.isfinite(align["peak_correlation"])
            else ""
        )
        + (
            f"; the car was placed on the profile by a distance map through {len(nodes)} of "
            f"{len(alignment)} windows, offsets {nodes['window_offset_m'].min():.3f} to "
            f"{nodes['window_offset_m'].max():.3f} m"
            if len(nodes)
            else ""
        )
        + "."
    )
    weak = np.isfinite(align["peak_correlation"]) and align["peak_correlation"] < WEAK_ALIGNMENT
    if weak and not len(nodes):
        page.paragraph(
            f"Warning: the alignment's peak correlation is below {WEAK_ALIGNMENT:g}; the "
            "profile may not be the road driven, or the drive's distance scale is wrong (a "
            "speed unit?). The simulated loads are not matched to the measured ones."
        )
    if len(nodes):
        add(
            "alignment.png",
            figures.alignment_figure(alignment),
            "Offset of the profile's distance against the drive's, per window",
        )


def build_drive_report(
    tables: DriveTables, model: str, tyre_model: str
) -> tuple[str, dict[str, bytes]]:
    """Render the page; return its HTML and the PNG figures by file name."""
    images: dict[str, bytes] = {}
    page = Page(f"Drive report: {tables.drive_id}")
    duration = float(tables.signals[schema.TIME].iloc[-1] - tables.signals[schema.TIME].iloc[0])
    distance = float(tables.signals[schema.DISTANCE].iloc[-1])
    page.paragraph(
        f"Vehicle {tables.vehicle_id}, {tables.date}, {tables.road_name}. "
        f"{distance / 1e3:.2f} km in {duration:.0f} s, "
        f"{len(tables.sections)} sections; reference model {model} with "
        f"{tyre_model} tyre contact."
    )

    def add(name: str, figure, alt: str) -> None:
        png = figures.png_bytes(figure)
        images[name] = png
        page.image(png, alt, name)

    page.heading("Sections")
    page.table(section_summary(tables, model, tyre_model))
    page.heading("Speed and sections")
    add(
        "speed_sections.png",
        figures.speed_sections_figure(tables.signals, tables.sections),
        "Speed along the drive with sections and nominal speed classes",
    )
    page.heading("Calibration")
    page.paragraph(
        "Voltage fitted as a polynomial in the known load (statsmodels OLS), model "
        "chosen by information criterion; loads recovered by inverting the curve "
        "with the prediction uncertainty propagated."
    )
    page.table(calibration_table(tables.calibrations))
    for wheel, fit in tables.calibrations.items():
        add(
            f"calibration_{wheel}.png",
            calibration_figure(fit),
            f"Calibration of gauge {fit.gauge_id} ({wheel}), session {fit.session_date}",
        )
    page.heading("Raw gauge signals")
    add(
        "raw_signals.png",
        figures.raw_signals_figure(tables.signals, tables.sections),
        "Raw gauge voltages of the four wheels",
    )
    page.heading("Wheel loads: calibrated and smoothed")
    add(
        "loads.png",
        figures.loads_figure(tables.loads, tables.smoothed),
        "Calibrated and Kalman-smoothed wheel loads with 95 % band",
    )
    page.heading("Road profile")
    add_alignment(page, add, tables.alignment)
    add(
        "profile.png",
        figures.profile_figure(tables.profile, tables.sections),
        "Road profile of the left and right wheel tracks",
    )
    page.heading("Roughness")
    add(
        "roughness.png",
        figures.roughness_figure(tables.roughness_intervals, tables.roughness),
        "IRI per interval and per section along the drive",
    )
    page.table(tables.roughness)
    page.heading("Measured vs simulated")
    chosen = tables.comparison[
        (tables.comparison["model"] == model) & (tables.comparison["tyre_model"] == tyre_model)
    ]
    page.paragraph(
        f"Reference model {model} with {tyre_model} tyre contact. DLC = std / static load "
        "(measured: mean over the first standstill; simulated: the model's static load); "
        "nrmse = RMSE / measured std; peak ratio = simulated / measured peak; coherence: "
        "Welch magnitude squared coherence averaged over 0.5-20 Hz."
    )
    page.table(chosen[[c for c in COMPARISON_COLUMNS if c in chosen]])
    reference = reference_simulation(tables, model, tyre_model)
    detail = detail_section(tables.sections)
    steady_rows = chosen[chosen["steady"].astype(bool)]
    if len(steady_rows):
        add(
            "dlc_speed.png",
            figures.dlc_speed_figure(steady_rows),
            "Measured and simulated DLC per steady section against speed",
        )
    if len(reference) == len(tables.smoothed) and detail is not None:
        start = 0.5 * (float(detail["start_s"]) + float(detail["end_s"]))
        add(
            "measured_vs_simulated.png",
            figures.time_comparison_figure(
                tables.smoothed, reference, start, label=f"{model} / {tyre_model}"
            ),
            f"Measured and simulated wheel loads, 4 s of section {int(detail['section_id'])}",
        )
        lo, hi = int(detail["start_index"]), int(detail["end_index"])
        time = tables.smoothed[schema.TIME].to_numpy()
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
        )
    else:
        page.paragraph(f"No simulation of {model} / {tyre_model} for this drive.", "warn")
    page.heading("Load spectra")
    add_load_spectra(page, add, tables.smoothed, reference, f"{model} / {tyre_model}")
    page.heading("Statistics")
    add_statistics(page, tables.comparison, model, tyre_model)
    page.heading("Data quality")
    page.table(tables.quality)
    return page.render(), images
