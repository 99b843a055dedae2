"""The fleet report: per drive and speed class, measured beside simulated, and the fleet
models of the DLC with their rows nested in the drives."""

from __future__ import annotations

import pandas as pd

from pipeline.analysis.fleet import FleetModel
from pipeline.report import figures
from pipeline.report.html import DISPLAY_NAMES, Page, esc, table_html, to_display_units
from pipeline.report.provenance import Provenance, provenance_html, provenance_line

DRIVE_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")


def dlc_figure(summary: pd.DataFrame):
    """DLC against IRI, one marker per drive and speed class: measured filled, simulated
    hollow."""
    figure, axes = figures.new_figure(8, 4.2)
    ax = axes[0]
    for k, (speed, group) in enumerate(summary.groupby("nominal_speed_kmh", sort=True)):
        colour = DRIVE_COLOURS[k % len(DRIVE_COLOURS)]
        ax.scatter(
            group["iri_m_per_km"],
            group["dlc_measured"],
            color=colour,
            label=f"{speed:g} km/h measured",
        )
        ax.scatter(
            group["iri_m_per_km"],
            group["dlc_simulated"],
            facecolors="none",
            edgecolors=colour,
            marker="s",
            label=f"{speed:g} km/h simulated",
        )
    ax.set_xlabel("IRI [m/km]")
    ax.set_ylabel("DLC [-]")
    ax.set_title("Dynamic load coefficient vs roughness, all drives")
    ax.legend(fontsize=7, ncol=2)
    return figure


def dlc_speed_figure(summary: pd.DataFrame):
    """DLC against nominal speed, one colour per drive: measured solid, simulated dashed."""
    figure, axes = figures.new_figure(8, 4.2)
    ax = axes[0]
    for k, (drive, group) in enumerate(summary.groupby("drive_id", sort=True)):
        colour = DRIVE_COLOURS[k % len(DRIVE_COLOURS)]
        ax.plot(
            group["nominal_speed_kmh"],
            group["dlc_measured"],
            marker="o",
            lw=1.0,
            color=colour,
            label=f"{drive} measured",
        )
        ax.plot(
            group["nominal_speed_kmh"],
            group["dlc_simulated"],
            marker="s",
            ls="--",
            mfc="none",
            lw=1.0,
            color=colour,
            label=f"{drive} simulated",
        )
    ax.set_xlabel("nominal speed [km/h]")
    ax.set_ylabel("DLC [-]")
    ax.set_title("Dynamic load coefficient vs speed, per drive")
    ax.legend(fontsize=7, ncol=2)
    return figure


def model_html(fitted: FleetModel) -> str:
    """One model: its note (rows, drives, degrees of freedom or why not estimable), the
    coefficients and a sentence per slope."""
    parts = [f"<h3>{esc(fitted.name)}: {esc(fitted.source)} DLC</h3>"]
    css = "warn" if fitted.table.empty or fitted.table["std_error"].isna().any() else "note"
    parts.append(f'<p class="{css}">{esc(fitted.note)}</p>')
    if len(fitted.table):
        table = fitted.table.assign(
            term=fitted.table["term"].replace(
                {"iri_m_per_km": "IRI [m/km]", "sqrt_speed": "sqrt(speed) [(m/s)^0.5]"}
            )
        ).rename(
            columns={
                "estimate": "estimate [-]",
                "std_error": "std error [-]",
                "ci_low": "95 % low [-]",
                "ci_high": "95 % high [-]",
                "p_value": "p",
            }
        )
        parts.append(table_html(table, rename=False))
    if fitted.variances:
        variances = ", ".join(f"{k} {v:.3g}" for k, v in fitted.variances.items())
        parts.append(f'<p class="note">Variances (REML, DLC²): {esc(variances)}.</p>')
    if fitted.sentences:
        parts.append("<ul>" + "".join(f"<li>{esc(s)}</li>" for s in fitted.sentences) + "</ul>")
    return "".join(parts)


def build_fleet_report(
    summary: pd.DataFrame,
    models: list[FleetModel],
    model: str,
    tyre_model: str,
    provenance: Provenance | None = None,
    drive_links: dict[str, str] | None = None,
    links: dict[str, str] | None = None,
) -> tuple[str, dict[str, bytes]]:
    """The fleet page and the files beside it (PNG figures, their data under ``data/``)."""
    page = Page("Fleet report")
    drives = summary["drive_id"].nunique() if len(summary) else 0
    nav = "".join(f'<a href="{esc(u)}">{esc(n)}</a>' for n, u in (links or {}).items())
    drive_list = ", ".join(
        f'<a href="{esc(url)}">{esc(d)}</a>' for d, url in (drive_links or {}).items()
    )
    header = (
        f'<p class="facts">{drives} drives ({drive_list}); reference model {esc(model)} with '
        f"{esc(tyre_model)} tyre contact; steady included sections only (no standstill, "
        "partial or uncovered section). DLC over the vehicle file's static wheel load, "
        "measured beside simulated; the simulated car is each drive's identified car where "
        "it has one, else its vehicle file (column simulated car)."
        f'</p><p class="nav">{nav}</p>' + (provenance_line(provenance) if provenance else "")
    )
    page.heading("Drives and speed classes")
    shown = to_display_units(summary).rename(
        columns={
            "drive_id": "drive",
            "dlc_measured": "DLC measured [-]",
            "dlc_simulated": "DLC simulated [-]",
            "simulated_car": "simulated car",
            "peak_measured_kN": "peak measured [kN]",
            "liftoff_measured_pct": "lift-off measured [%]",
            "liftoff_simulated_pct": "lift-off simulated [%]",
        }
    )
    shown.columns = [DISPLAY_NAMES.get(c, c) for c in shown.columns]
    page.raw(table_html(shown, rename=False))
    if len(summary):
        data = summary
        page.image(
            figures.png_bytes(dlc_figure(summary)),
            "DLC against IRI per drive and speed class, measured and simulated",
            "dlc_vs_iri.png",
            data,
        )
        page.image(
            figures.png_bytes(dlc_speed_figure(summary)),
            "DLC against speed per drive, measured and simulated",
            "dlc_vs_speed.png",
            data,
        )
    page.heading("Models: DLC ~ IRI + sqrt(speed)")
    page.paragraph(
        "Rows are section x wheel; the four wheels of a section share its road and speed, "
        "and the sections of a drive share its car, day and instrumentation, so the rows are "
        "not independent. Two models respect that: OLS with standard errors clustered by "
        "drive, and a mixed model with a random intercept per drive and a variance component "
        "of the section within its drive. Each is fitted to the measured and to the "
        "simulated DLC of the same rows. sqrt(speed) in (m/s)^0.5, IRI in m/km."
    )
    if not models:
        page.paragraph("No rows to fit.", "warn")
    for fitted in models:
        page.raw(model_html(fitted))
    page.heading("Provenance")
    if provenance:
        page.raw(provenance_html(provenance))
    return page.render(header=header, toc=True), page.files
