"""Calibration figures and the calibration page (``reports/calibration/index.html``).

Figures are :class:`matplotlib.figure.Figure` objects on the Agg canvas (no pyplot state).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import stats

from pipeline.calibration.fit import CalibrationFit
from pipeline.calibration.inverse import predict_voltage
from pipeline.config import ReportSettings
from pipeline.io.atomic import write_bytes, write_text
from pipeline.paths import Paths
from pipeline.report.html import EMPTY, Page, esc
from pipeline.report.provenance import Provenance, provenance_html, provenance_line

_COLOURS = {1: "tab:red", -1: "tab:blue"}
_LABELS = {1: "up (loading)", -1: "down (unloading)"}


def calibration_figure(fit: CalibrationFit, *, confidence: float = 0.95) -> Figure:
    """Curve with the readings and the prediction band, and residuals by direction.

    The upper panel shows the deviation of readings and fitted branches from the best straight
    line through the fitted mean branch (the raw curve hides a 1 % nonlinearity), with the
    ``confidence`` prediction band of a new reading; the lower panel the residuals in mV,
    coloured by direction.
    """
    figure = Figure(figsize=(8.0, 6.0))
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    load = np.asarray(fit.load_N)
    sign = np.asarray(fit.direction_sign)
    grid = np.linspace(min(fit.load_range_N), max(fit.load_range_N), 200)
    mean, _, _ = predict_voltage(fit, grid, 0.0)
    line = np.polynomial.polynomial.polyfit(grid, mean, 1)
    t = stats.t.ppf(0.5 + confidence / 2.0, max(fit.df_resid, 1))
    for d in (1, -1):
        if not np.any(sign == d):
            continue
        voltage, _, reading_sd = predict_voltage(fit, grid, float(d) if fit.hysteresis else 0.0)
        base = np.polynomial.polynomial.polyval(grid, line)
        top.plot(grid / 1000, (voltage - base) * 1000, color=_COLOURS[d], lw=1.2)
        top.fill_between(
            grid / 1000,
            (voltage - t * reading_sd - base) * 1000,
            (voltage + t * reading_sd - base) * 1000,
            color=_COLOURS[d],
            alpha=0.15,
        )
        chosen = sign == d
        points = np.asarray(fit.voltage_V)[chosen]
        top.plot(
            load[chosen] / 1000,
            (points - np.polynomial.polynomial.polyval(load[chosen], line)) * 1000,
            "o",
            ms=3.5,
            color=_COLOURS[d],
            label=_LABELS[d],
        )
        bottom.plot(
            load[chosen] / 1000,
            np.asarray(fit.residual_V)[chosen] * 1000,
            "o",
            ms=3.5,
            color=_COLOURS[d],
            label=_LABELS[d],
        )
    top.set_ylabel("deviation from straight line [mV]")
    top.set_title(
        f"{fit.gauge_id} {fit.session_date or ''}: {fit.model}"
        f"{' + hysteresis' if fit.hysteresis else ''}, {confidence:.0%} prediction band"
    )
    top.legend(loc="best", fontsize=8)
    bottom.axhline(0.0, color="0.5", lw=0.8)
    bottom.set_xlabel("load [kN]")
    bottom.set_ylabel("residual [mV]")
    bottom.legend(loc="best", fontsize=8)
    from pipeline.report.figures import fixed_margins

    fixed_margins(figure, left_in=0.9, hspace_in=0.25)
    return figure


def figure_png(figure: Figure) -> bytes:
    """PNG bytes of a figure (deterministic: no timestamp metadata), at the reports' dpi."""
    from pipeline.report.figures import png_bytes

    return png_bytes(figure)


def sensitivity_mV_per_kN(fit: CalibrationFit) -> float:
    """Terminal sensitivity: full-scale output over full-scale load, mV/kN."""
    if not fit.full_scale_N:
        return float("nan")
    return fit.full_scale_output_V / fit.full_scale_N * 1e6


def zero_mV(fit: CalibrationFit) -> float:
    """Output of the fitted mean branch at zero load, mV."""
    return float(fit.coefficients[0]) * 1e3


def _check(value: float | None, limit: float) -> str:
    if value is None or not np.isfinite(value):
        return EMPTY
    return "pass" if abs(value) <= limit else "FAIL"


def session_table(
    fits_by_gauge: dict[str, list[CalibrationFit]], limits: ReportSettings
) -> pd.DataFrame:
    """One row per gauge and session: sensitivity, zero, full scale, fit statistics and the
    verdict against the acceptance limits of params.yaml ``report``."""
    rows = []
    for gauge in sorted(fits_by_gauge):
        for fit in fits_by_gauge[gauge]:
            verdicts = {
                "linearity": _check(fit.linearity_pct_fs, limits.max_linearity_pct_fs),
                "hysteresis": _check(fit.hysteresis_pct_fs, limits.max_hysteresis_pct_fs),
                "repeatability": _check(fit.repeatability_pct_fs, limits.max_repeatability_pct_fs),
            }
            failed = [name for name, verdict in verdicts.items() if verdict == "FAIL"]
            rows.append(
                {
                    "gauge": gauge,
                    "session": str(fit.session_date or EMPTY),
                    "model": fit.model + (" + hysteresis" if fit.hysteresis else ""),
                    "sensitivity [mV/kN]": sensitivity_mV_per_kN(fit),
                    "zero [mV]": zero_mV(fit),
                    "full scale [kN]": fit.full_scale_N * 1e-3,
                    "R² [-]": f"{fit.r_squared:.6f}",
                    "residual sd [mV]": fit.residual_sd_V * 1e3,
                    "linearity [% FS]": fit.linearity_pct_fs,
                    "hysteresis [% FS]": fit.hysteresis_pct_fs
                    if fit.hysteresis_pct_fs is not None
                    else np.nan,
                    "repeatability [% FS]": fit.repeatability_pct_fs
                    if fit.repeatability_pct_fs is not None
                    else np.nan,
                    "within limits": "FAIL: " + ", ".join(failed) if failed else "pass",
                    "warnings": "; ".join(fit.warnings) or EMPTY,
                }
            )
    return pd.DataFrame(rows)


def drift_table(
    fits_by_gauge: dict[str, list[CalibrationFit]], limits: ReportSettings
) -> pd.DataFrame:
    """Per gauge and pair of consecutive sessions: the change of sensitivity (%) and of the
    zero (mV), against ``max_sensitivity_drift_pct`` and ``max_zero_drift_mV``."""
    rows = []
    for gauge in sorted(fits_by_gauge):
        ordered = sorted(
            fits_by_gauge[gauge], key=lambda f: (f.session_date is None, f.session_date)
        )
        for before, after in itertools.pairwise(ordered):
            s0, s1 = sensitivity_mV_per_kN(before), sensitivity_mV_per_kN(after)
            change = 100.0 * (s1 - s0) / s0 if s0 else float("nan")
            zero = zero_mV(after) - zero_mV(before)
            rows.append(
                {
                    "gauge": gauge,
                    "from session": str(before.session_date or EMPTY),
                    "to session": str(after.session_date or EMPTY),
                    "sensitivity change [%]": change,
                    "zero change [mV]": zero,
                    "within limits": "pass"
                    if abs(change) <= limits.max_sensitivity_drift_pct
                    and abs(zero) <= limits.max_zero_drift_mV
                    else "FAIL",
                }
            )
    return pd.DataFrame(rows)


def build_calibration_page(
    fits_by_gauge: dict[str, list[CalibrationFit]],
    limits: ReportSettings | None = None,
    provenance: Provenance | None = None,
    links: dict[str, str] | None = None,
) -> tuple[str, dict[str, bytes]]:
    """The calibration page in the house style and its PNG figures (one per session)."""
    limits = limits or ReportSettings()
    page = Page("Gauge calibrations")
    nav = "".join(f'<a href="{esc(u)}">{esc(n)}</a>' for n, u in (links or {}).items())
    sessions = session_table(fits_by_gauge, limits)
    drift = drift_table(fits_by_gauge, limits)
    failed = int(sessions["within limits"].str.startswith("FAIL").sum()) if len(sessions) else 0
    drifted = int(drift["within limits"].str.startswith("FAIL").sum()) if len(drift) else 0
    verdict = (
        f'<p class="{"warn" if failed or drifted else "ok"}">{len(sessions)} sessions of '
        f"{len(fits_by_gauge)} gauges: {failed} outside the acceptance limits, {drifted} "
        "session changes beyond the drift limits.</p>"
    )
    header = (
        f'<p class="nav">{nav}</p>' + (provenance_line(provenance) if provenance else "") + verdict
    )
    page.heading("Sessions")
    page.paragraph(
        "Voltage fitted as a polynomial in the known load, model chosen by information "
        "criterion. Sensitivity: full-scale output / full-scale load; zero: fitted output at "
        "no load; linearity, hysteresis and repeatability in % of the full-scale output. "
        f"Acceptance limits (params.yaml report): linearity <= {limits.max_linearity_pct_fs:g} "
        f"% FS, hysteresis <= {limits.max_hysteresis_pct_fs:g} % FS, repeatability <= "
        f"{limits.max_repeatability_pct_fs:g} % FS."
    )
    page.table(sessions)
    page.heading("Drift between sessions")
    page.paragraph(
        f"Limits: sensitivity change <= {limits.max_sensitivity_drift_pct:g} %, zero change "
        f"<= {limits.max_zero_drift_mV:g} mV between consecutive sessions of a gauge."
    )
    if len(drift):
        page.table(drift)
    else:
        page.paragraph("Every gauge has one session: no drift to show.", "note")
    page.heading("Curves and residuals")
    for gauge in sorted(fits_by_gauge):
        for fit in fits_by_gauge[gauge]:
            label = f"{gauge} {fit.session_date or 'undated'}"
            page.heading(label, level=3)
            name = f"{gauge}_{fit.session_date or 'undated'}.png"
            readings = pd.DataFrame(
                {
                    "load_N": fit.load_N,
                    "voltage_V": fit.voltage_V,
                    "direction_sign": fit.direction_sign,
                    "cycle": fit.cycle,
                    "residual_V": fit.residual_V,
                }
            )
            page.image(
                figure_png(calibration_figure(fit)),
                f"Calibration of gauge {gauge}, session {fit.session_date}",
                name,
                readings,
            )
    page.heading("Provenance")
    if provenance:
        page.raw(provenance_html(provenance))
    return page.render(header=header, toc=True), page.files


def write_calibration_page(
    paths: Paths,
    fits_by_gauge: dict[str, list[CalibrationFit]],
    limits: ReportSettings | None = None,
    provenance: Provenance | None = None,
    links: dict[str, str] | None = None,
) -> Path:
    """Write ``reports/calibration/index.html`` with one PNG per gauge x session beside it."""
    out_dir = paths.calibration_report_dir
    page, files = build_calibration_page(fits_by_gauge, limits, provenance, links)
    for name, content in sorted(files.items()):
        write_bytes(out_dir / name, content)
    target = out_dir / "index.html"
    write_text(target, page)
    return target
