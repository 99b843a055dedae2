"""Figures of the per-drive report: matplotlib ``Figure`` objects built from output tables.

No pyplot state: each function builds its own ``Figure`` (Agg canvas) from DataFrames. Units are
converted to what people read here (kN, km/h, mm) and nowhere else.
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pipeline import schema
from pipeline.report.decimate import envelope

WHEEL_COLOURS = {"FL": "#1f77b4", "FR": "#ff7f0e", "RL": "#2ca02c", "RR": "#d62728"}
TRACK_COLOURS = {"left": "#1f77b4", "right": "#d62728"}


def new_figure(width_in: float = 10.0, height_in: float = 4.0, rows: int = 1, sharex: bool = True):
    """A Figure with ``rows`` stacked axes."""
    figure = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, 1, sharex=sharex, squeeze=False)[:, 0]
    return figure, axes


def png_bytes(figure: Figure, dpi: int = 90) -> bytes:
    """The figure as PNG bytes without a software stamp (deterministic output)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    return buffer.getvalue()


def _shade_sections(ax, sections: pd.DataFrame | None, axis: str) -> None:
    if sections is None or sections.empty:
        return
    start, end = ("start_s", "end_s") if axis == "time" else ("start_m", "end_m")
    scale = 1.0 if axis == "time" else 1e-3
    for k, row in enumerate(sections.itertuples(index=False)):
        if k % 2:
            ax.axvspan(
                getattr(row, start) * scale, getattr(row, end) * scale, color="0.92", zorder=0
            )


def raw_signals_figure(signals: pd.DataFrame, sections: pd.DataFrame | None = None) -> Figure:
    """Gauge voltages of the four wheels against time."""
    figure, axes = new_figure(10, 6, rows=4)
    time = signals[schema.TIME].to_numpy()
    for ax, wheel in zip(axes, schema.WHEELS, strict=True):
        _shade_sections(ax, sections, "time")
        ax.plot(
            *envelope(time, signals[schema.volt(wheel)].to_numpy()),
            lw=0.3,
            color=WHEEL_COLOURS[wheel],
        )
        ax.set_ylabel(f"{wheel} [V]")
    axes[0].set_title("Raw gauge voltages")
    axes[-1].set_xlabel("time [s]")
    return figure


def speed_sections_figure(signals: pd.DataFrame, sections: pd.DataFrame) -> Figure:
    """Speed along the drive with the sections and their nominal speed classes."""
    figure, axes = new_figure(10, 4, rows=2, sharex=False)
    time = signals[schema.TIME].to_numpy()
    distance_km = signals[schema.DISTANCE].to_numpy() * 1e-3
    speed_kmh = signals[schema.SPEED].to_numpy() * 3.6
    _shade_sections(axes[0], sections, "time")
    axes[0].plot(*envelope(time, speed_kmh), lw=0.8, color="k")
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("speed [km/h]")
    axes[0].set_title("Speed plan and sections")
    _shade_sections(axes[1], sections, "distance")
    axes[1].plot(*envelope(distance_km, speed_kmh), lw=0.8, color="k")
    for row in sections.itertuples(index=False):
        nominal = row.nominal_speed_kmh
        if np.isfinite(nominal):
            axes[1].hlines(nominal, row.start_m * 1e-3, row.end_m * 1e-3, colors="tab:red", lw=2)
        axes[1].text(
            0.5 * (row.start_m + row.end_m) * 1e-3, 5, f"S{row.section_id}", ha="center", fontsize=8
        )
    axes[1].set_xlabel("distance [km]")
    axes[1].set_ylabel("speed [km/h]")
    return figure


def profile_figure(profile: pd.DataFrame, sections: pd.DataFrame | None = None) -> Figure:
    """Road heights of both tracks along the drive, and a 50 m detail."""
    figure, axes = new_figure(10, 5, rows=2, sharex=False)
    x = profile[schema.DISTANCE].to_numpy()
    _shade_sections(axes[0], sections, "distance")
    for track in schema.TRACKS:
        axes[0].plot(
            *envelope(x * 1e-3, profile[schema.height(track)].to_numpy() * 1e3),
            lw=0.3,
            color=TRACK_COLOURS[track],
            label=track,
        )
    axes[0].set_xlabel("distance [km]")
    axes[0].set_ylabel("height [mm]")
    axes[0].legend(loc="upper right")
    axes[0].set_title("Road profile")
    middle = x[x.size // 2] if x.size else 0.0
    detail = (x >= middle) & (x < middle + 50.0)
    for track in schema.TRACKS:
        axes[1].plot(
            x[detail],
            profile[schema.height(track)].to_numpy()[detail] * 1e3,
            lw=0.8,
            color=TRACK_COLOURS[track],
        )
    axes[1].set_xlabel("distance [m] (50 m detail)")
    axes[1].set_ylabel("height [mm]")
    return figure


def loads_figure(loads: pd.DataFrame, smoothed: pd.DataFrame, window_s: float = 4.0) -> Figure:
    """Calibrated vs smoothed wheel loads: whole drive, and a detail with the 95 % band."""
    figure, axes = new_figure(10, 7, rows=4)
    time = loads[schema.TIME].to_numpy()
    middle = time[time.size // 2] if time.size else 0.0
    detail = (time >= middle) & (time < middle + window_s)
    for ax, wheel in zip(axes, schema.WHEELS, strict=True):
        raw = loads[schema.load(wheel)].to_numpy() * 1e-3
        smooth = smoothed[schema.load(wheel)].to_numpy() * 1e-3
        sd = smoothed[schema.load_sd(wheel)].to_numpy() * 1e-3
        ax.plot(time[detail], raw[detail], lw=0.6, color="0.6", label="calibrated")
        ax.plot(time[detail], smooth[detail], lw=1.0, color=WHEEL_COLOURS[wheel], label="smoothed")
        ax.fill_between(
            time[detail],
            (smooth - 1.96 * sd)[detail],
            (smooth + 1.96 * sd)[detail],
            color=WHEEL_COLOURS[wheel],
            alpha=0.25,
            lw=0,
        )
        ax.set_ylabel(f"{wheel} [kN]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"Wheel loads, calibrated and smoothed (95 % band), {window_s:g} s detail")
    axes[-1].set_xlabel("time [s]")
    return figure


def alignment_figure(alignment: pd.DataFrame) -> Figure:
    """Profile offset per window along the drive: the distance map, and the global offset.

    ``alignment`` is the segment stage's table (one row per window; ``used`` marks the nodes).
    """
    figure, axes = new_figure(10, 3, rows=1)
    ax = axes[0]
    used = alignment["used"].to_numpy(dtype=bool)
    node_km = alignment["node_distance_m"].to_numpy() * 1e-3
    offset_m = alignment["window_offset_m"].to_numpy()
    ax.plot(node_km[used], offset_m[used], "o-", ms=3, lw=1, label="window offset (map node)")
    if (~used).any():
        ax.plot(node_km[~used], offset_m[~used], "x", color="0.5", label="window not used")
    ax.axhline(
        float(alignment["offset_m"].iloc[0]), color="k", lw=0.8, ls="--", label="global offset"
    )
    ax.set_xlabel("drive distance [km]")
    ax.set_ylabel("profile offset [m]")
    ax.set_title("Profile distance - drive distance, per window")
    ax.legend(loc="best", fontsize=8)
    return figure


def roughness_figure(intervals: pd.DataFrame, roughness: pd.DataFrame) -> Figure:
    """IRI per interval along the drive for each track, with the section values."""
    figure, axes = new_figure(10, 4, rows=1)
    ax = axes[0]
    for track in schema.TRACKS:
        rows = intervals[intervals["track"] == track]
        centres = 0.5 * (rows["start_m"] + rows["end_m"]).to_numpy() * 1e-3
        ax.step(
            centres,
            rows["iri_m_per_km"].to_numpy(),
            where="mid",
            lw=0.8,
            color=TRACK_COLOURS[track],
            label=f"{track}, per interval",
        )
        sec = roughness[roughness["track"] == track]
        ax.hlines(
            sec["iri_m_per_km"],
            sec["start_m"] * 1e-3,
            sec["end_m"] * 1e-3,
            colors=TRACK_COLOURS[track],
            lw=3,
            alpha=0.5,
        )
    ax.set_xlabel("distance [km]")
    ax.set_ylabel("IRI [m/km]")
    ax.set_title("Roughness along the drive (thick: per section)")
    ax.legend(loc="upper right", fontsize=8)
    return figure


def time_comparison_figure(
    smoothed: pd.DataFrame,
    simulated: pd.DataFrame,
    start_s: float,
    window_s: float = 4.0,
    label: str = "simulated",
) -> Figure:
    """Measured (smoothed) and simulated wheel loads over ``window_s`` from ``start_s``."""
    figure, axes = new_figure(10, 7, rows=4)
    time = smoothed[schema.TIME].to_numpy()
    detail = (time >= start_s) & (time < start_s + window_s)
    for ax, wheel in zip(axes, schema.WHEELS, strict=True):
        ax.plot(
            time[detail],
            smoothed[schema.load(wheel)].to_numpy()[detail] * 1e-3,
            lw=1.0,
            color=WHEEL_COLOURS[wheel],
            label="measured",
        )
        ax.plot(
            time[detail],
            simulated[schema.load(wheel)].to_numpy()[detail] * 1e-3,
            lw=1.0,
            color="k",
            ls="--",
            label=label,
        )
        ax.set_ylabel(f"{wheel} [kN]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"Measured vs simulated wheel loads, {window_s:g} s from {start_s:.0f} s")
    axes[-1].set_xlabel("time [s]")
    return figure


def spectra_figure(spectra: dict, title: str) -> Figure:
    """Welch PSD of measured and simulated dynamic load per wheel, and their coherence.

    ``spectra`` maps wheel -> :class:`pipeline.analysis.compare.LoadSpectra`.
    """
    figure, axes = new_figure(10, 6, rows=2)
    for wheel, s in spectra.items():
        keep = s.frequency_hz > 0
        f = s.frequency_hz[keep]
        axes[0].semilogy(
            f, s.psd_measured_N2_per_hz[keep], lw=1.0, color=WHEEL_COLOURS[wheel], label=wheel
        )
        axes[0].semilogy(
            f, s.psd_simulated_N2_per_hz[keep], lw=0.8, ls="--", color=WHEEL_COLOURS[wheel]
        )
        axes[1].plot(f, s.coherence[keep], lw=1.0, color=WHEEL_COLOURS[wheel], label=wheel)
    axes[0].set_xlim(0, 30)
    in_view = [
        psd[(sp.frequency_hz > 0) & (sp.frequency_hz <= 30)]
        for sp in spectra.values()
        for psd in (sp.psd_measured_N2_per_hz, sp.psd_simulated_N2_per_hz)
    ]
    values = np.concatenate(in_view) if in_view else np.zeros(0)
    if values.size and np.all(values > 0):
        axes[0].set_ylim(0.5 * values.min(), 2.0 * values.max())
    axes[0].set_ylabel("PSD [N²/Hz]")
    axes[0].set_title(f"{title}: PSD (solid measured, dashed simulated) and coherence")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].set_ylim(0, 1.02)
    axes[1].set_ylabel("coherence [-]")
    axes[1].set_xlabel("frequency [Hz]")
    return figure


def load_spectrum_figure(cycles: dict, crossings: dict, levels_N: np.ndarray) -> Figure:
    """Rainflow range exceedance and level crossings per wheel, measured vs simulated.

    ``cycles`` maps (wheel, source) -> :class:`pipeline.analysis.rainflow.RainflowCycles`;
    ``crossings`` maps (wheel, source) -> upward crossings of ``levels_N``.
    """
    figure = Figure(figsize=(10, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    left, right = figure.subplots(1, 2)
    for (wheel, source), c in cycles.items():
        order = np.argsort(c.range)[::-1]
        exceed = np.cumsum(c.count[order])
        style = "-" if source == "measured" else "--"
        left.semilogx(
            exceed,
            c.range[order] * 1e-3,
            ls=style,
            lw=1.0,
            color=WHEEL_COLOURS[wheel],
            label=f"{wheel} {source}",
        )
    for (wheel, source), n in crossings.items():
        style = "-" if source == "measured" else "--"
        right.semilogx(
            np.maximum(n, 0.5), levels_N * 1e-3, ls=style, lw=1.0, color=WHEEL_COLOURS[wheel]
        )
    left.set_xlabel("cumulative cycles [-]")
    left.set_ylabel("load range [kN]")
    left.set_title("Rainflow range spectrum (ASTM E1049)")
    left.legend(fontsize=7, ncol=2)
    right.set_xlabel("upward crossings [-]")
    right.set_ylabel("load level [kN]")
    right.set_title("Level crossings")
    return figure


def range_mean_figure(
    histogram: np.ndarray, range_edges_N: np.ndarray, mean_edges_N: np.ndarray, title: str
) -> Figure:
    """Rainflow range-mean histogram (cycle counts, log colour scale)."""
    from matplotlib.colors import LogNorm

    figure, axes = new_figure(7, 4.5, rows=1)
    ax = axes[0]
    counts = np.where(histogram > 0, histogram, np.nan)
    image = ax.pcolormesh(
        mean_edges_N * 1e-3,
        range_edges_N * 1e-3,
        counts,
        norm=LogNorm(
            vmin=0.5, vmax=max(1.0, float(np.nanmax(counts)) if np.isfinite(counts).any() else 1.0)
        ),
        cmap="viridis",
    )
    figure.colorbar(image, ax=ax, label="cycles")
    ax.set_xlabel("cycle mean [kN]")
    ax.set_ylabel("cycle range [kN]")
    ax.set_title(title)
    return figure


def dlc_speed_figure(rows: pd.DataFrame) -> Figure:
    """Measured and simulated DLC per steady section against mean speed, per wheel."""
    figure, axes = new_figure(8, 4, rows=1)
    ax = axes[0]
    for wheel, group in rows.groupby("wheel", sort=True):
        colour = WHEEL_COLOURS.get(wheel, "k")
        ax.plot(
            group["mean_speed_kmh"],
            group["measured_dlc"],
            "o-",
            color=colour,
            label=f"{wheel} measured",
        )
        ax.plot(
            group["mean_speed_kmh"],
            group["simulated_dlc"],
            "s--",
            color=colour,
            mfc="none",
            label=f"{wheel} simulated",
        )
    ax.set_xlabel("mean speed [km/h]")
    ax.set_ylabel("DLC [-]")
    ax.set_title("Dynamic load coefficient per steady section")
    ax.legend(fontsize=7, ncol=2)
    return figure
