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
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.units import KMH_PER_MPS

WHEEL_COLOURS = {"FL": "#1f77b4", "FR": "#ff7f0e", "RL": "#2ca02c", "RR": "#d62728"}
TRACK_COLOURS = {"left": "#1f77b4", "right": "#d62728"}


def new_figure(width_in: float = 10.0, height_in: float = 4.0, rows: int = 1, sharex: bool = True):
    """A Figure with ``rows`` stacked axes."""
    figure = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, 1, sharex=sharex, squeeze=False)[:, 0]
    fixed_margins(figure, hspace_in=0.15 if sharex else 0.6)
    return figure, axes


def fixed_margins(
    figure: Figure,
    left_in: float = 0.85,
    right_in: float = 0.2,
    top_in: float = 0.4,
    bottom_in: float = 0.55,
    hspace_in: float = 0.6,
    wspace_in: float = 0.9,
) -> None:
    """Margins in inches, the same on every figure: a fixed layout costs nothing at save
    time (matplotlib's constrained layout measured every tick label of every figure)."""
    width, height = figure.get_size_inches()
    rows = max((ax.get_subplotspec().get_gridspec().nrows for ax in figure.axes), default=1)
    cols = max((ax.get_subplotspec().get_gridspec().ncols for ax in figure.axes), default=1)
    panel_h = (height - top_in - bottom_in - hspace_in * (rows - 1)) / rows
    panel_w = (width - left_in - right_in - wspace_in * (cols - 1)) / cols
    figure.subplots_adjust(
        left=left_in / width,
        right=1 - right_in / width,
        top=1 - top_in / height,
        bottom=bottom_in / height,
        hspace=hspace_in / max(panel_h, 1e-3),
        wspace=wspace_in / max(panel_w, 1e-3),
    )


#: Resolution of every report PNG (dots per inch).
DPI = 150

#: zlib level of the report PNGs: level 3 encodes in about half the time of PIL's default 6
#: for files 1-8 % larger (measured on the sample drives' figures).
PNG_COMPRESS_LEVEL = 3


def png_bytes(figure: Figure, dpi: int = DPI) -> bytes:
    """The figure as PNG bytes without a software stamp (deterministic output).

    The same pixels as ``figure.savefig(format="png", dpi=dpi)``, drawn once on the Agg
    canvas; an opaque figure (every report figure) is written as RGB, not RGBA (a quarter
    less to compress), at :data:`PNG_COMPRESS_LEVEL`.
    """
    from PIL import Image

    canvas = figure.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = FigureCanvasAgg(figure)
    original_dpi = figure.dpi
    figure.dpi = dpi
    try:
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        opaque = bool((rgba[..., 3] == 255).all())
        image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]) if opaque else rgba.copy())
    finally:
        figure.dpi = original_dpi
    buffer = io.BytesIO()
    image.save(buffer, format="png", dpi=(dpi, dpi), compress_level=PNG_COMPRESS_LEVEL)
    return buffer.getvalue()


def _shade_sections(
    ax, sections: pd.DataFrame | None, axis: str, excluded: set[int] | None = None
) -> None:
    """Alternate grey bands per section; excluded sections hatched (labelled once)."""
    if sections is None or sections.empty:
        return
    start, end = ("start_s", "end_s") if axis == "time" else ("start_m", "end_m")
    scale = 1.0 if axis == "time" else 1e-3
    labelled = False
    for k, row in enumerate(sections.itertuples(index=False)):
        lo, hi = getattr(row, start) * scale, getattr(row, end) * scale
        if excluded and int(row.section_id) in excluded:
            ax.axvspan(
                lo,
                hi,
                facecolor="none",
                edgecolor="0.5",
                hatch="//",
                lw=0,
                zorder=0,
                label=None if labelled else "excluded section",
            )
            labelled = True
        elif k % 2:
            ax.axvspan(lo, hi, color="0.92", zorder=0)


def envelope_frame(x: np.ndarray, series: dict[str, np.ndarray], x_name: str) -> pd.DataFrame:
    """The table behind an envelope figure: per display bin of consecutive samples the first
    abscissa and each series' minimum and maximum (NaN-aware)."""
    from pipeline.report.decimate import DISPLAY_BINS

    n = len(x)
    size = max(1, -(-n // DISPLAY_BINS))
    bins = -(-n // size) if n else 0
    pad = bins * size - n
    out = {x_name: np.asarray(x, dtype=float)[::size][:bins]}
    for name, values in series.items():
        v = np.concatenate([np.asarray(values, dtype=float), np.full(pad, np.nan)])
        v = v.reshape(bins, size) if bins else v.reshape(0, 1)
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                out[f"{name}_min"] = np.nanmin(v, axis=1) if bins else v[:, 0]
                out[f"{name}_max"] = np.nanmax(v, axis=1) if bins else v[:, 0]
    return pd.DataFrame(out)


def binned_loads(
    distance_m: np.ndarray,
    smoothed: pd.DataFrame,
    bin_m: float = 100.0,
    mask: np.ndarray | None = None,
) -> pd.DataFrame:
    """Per ``bin_m`` of distance: each wheel's mean load and its 1 % and 99 % quantiles, N
    (the overview's load panel and the table behind it); with ``mask``, only the samples where
    it is true (the others count as missing). One wheel's column is grouped at a time."""
    x = np.asarray(distance_m, dtype=float)
    key = np.floor((x - x[0]) / bin_m).astype(np.int64) if x.size else np.zeros(0, np.int64)
    out = None
    for wheel in schema.WHEELS:
        values = smoothed[schema.load(wheel)].to_numpy()
        if mask is not None:
            values = np.where(mask, values, np.nan)
        groups = pd.Series(values).groupby(key)
        if out is None:
            out = pd.DataFrame(
                {"distance_m": x[0] + (groups.size().index.to_numpy() + 0.5) * bin_m}
            )
        out[f"{wheel}_mean_N"] = groups.mean().to_numpy()
        out[f"{wheel}_p01_N"] = groups.quantile(0.01).to_numpy()
        out[f"{wheel}_p99_N"] = groups.quantile(0.99).to_numpy()
    return out


def overview_figure(
    distance_m: np.ndarray,
    speed_mps: np.ndarray,
    smoothed: pd.DataFrame,
    sections: pd.DataFrame,
    intervals: pd.DataFrame,
    excluded: set[int],
    binned: pd.DataFrame | None = None,
) -> Figure:
    """The whole drive along the distance: wheel loads, speed with the sections and their
    classes, and roughness per interval, excluded sections hatched (``binned``: the
    :func:`binned_loads` of ``smoothed`` when the caller has them)."""
    figure, axes = new_figure(10, 6.2, rows=3)
    x_km = np.asarray(distance_m) * 1e-3
    for ax in axes:
        _shade_sections(ax, sections, "distance", excluded)
    if binned is None:
        binned = binned_loads(distance_m, smoothed)
    centre_km = binned["distance_m"].to_numpy() * 1e-3
    for wheel in schema.WHEELS:
        colour = WHEEL_COLOURS[wheel]
        axes[0].fill_between(
            centre_km,
            binned[f"{wheel}_p01_N"] * 1e-3,
            binned[f"{wheel}_p99_N"] * 1e-3,
            color=colour,
            alpha=0.18,
            lw=0,
            step="mid",
        )
        axes[0].step(
            centre_km,
            binned[f"{wheel}_mean_N"] * 1e-3,
            where="mid",
            color=colour,
            lw=1.0,
            label=f"{wheel} mean, 1-99 % band",
        )
    p99 = binned[[f"{w}_p99_N" for w in schema.WHEELS]].to_numpy(dtype=float)
    top = float(p99[np.isfinite(p99)].max()) * 1e-3 if np.isfinite(p99).any() else np.nan
    axes[0].set_ylim(min(0.0, axes[0].get_ylim()[0]), top * 1.35 if np.isfinite(top) else 1)
    axes[0].set_ylabel("wheel load [kN]")
    axes[0].legend(loc="upper left", fontsize=7, ncol=5)
    axes[0].set_title("Whole drive: smoothed wheel loads, speed and sections, roughness")
    axes[1].plot(
        *envelope(x_km, np.asarray(speed_mps) * KMH_PER_MPS), lw=0.8, color="k", label="speed"
    )
    first = True
    for row in sections.itertuples(index=False):
        if np.isfinite(row.nominal_speed_kmh) and int(row.section_id) not in excluded:
            axes[1].hlines(
                row.nominal_speed_kmh,
                row.start_m * 1e-3,
                row.end_m * 1e-3,
                colors="tab:red",
                lw=2,
                label="speed class" if first else None,
            )
            first = False
        axes[1].text(
            0.5 * (row.start_m + row.end_m) * 1e-3,
            3,
            f"S{row.section_id}",
            ha="center",
            fontsize=7,
        )
    axes[1].set_ylabel("speed [km/h]")
    axes[1].set_ylim(bottom=0)
    axes[1].legend(loc="upper left", fontsize=7, ncol=3)
    for track in schema.TRACKS:
        rows = intervals[intervals["track"] == track]
        centres = 0.5 * (rows["start_m"] + rows["end_m"]).to_numpy() * 1e-3
        axes[2].step(
            centres,
            rows["iri_m_per_km"].to_numpy(),
            where="mid",
            lw=0.8,
            color=TRACK_COLOURS[track],
            label=f"IRI {track}, per interval",
        )
    axes[2].set_ylabel("IRI [m/km]")
    iri_top = float(intervals["iri_m_per_km"].max()) if len(intervals) else 1.0
    axes[2].set_ylim(0, 1.4 * iri_top if np.isfinite(iri_top) and iri_top > 0 else 1.0)
    axes[2].set_xlabel("distance [km]")
    axes[2].legend(loc="upper left", fontsize=7, ncol=3)
    return figure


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
        ax.set_ylabel(f"{wheel} voltage [V]")
    axes[0].set_title("Raw gauge voltages")
    axes[-1].set_xlabel("time [s]")
    return figure


def speed_sections_figure(signals: pd.DataFrame, sections: pd.DataFrame) -> Figure:
    """Speed along the drive with the sections and their nominal speed classes."""
    figure, axes = new_figure(10, 4, rows=2, sharex=False)
    time = signals[schema.TIME].to_numpy()
    distance_km = signals[schema.DISTANCE].to_numpy() * 1e-3
    speed_kmh = signals[schema.SPEED].to_numpy() * KMH_PER_MPS
    _shade_sections(axes[0], sections, "time")
    axes[0].plot(*envelope(time, speed_kmh), lw=0.8, color="k", label="speed")
    axes[0].set_xlabel("time [s]")
    axes[0].set_ylabel("speed [km/h]")
    axes[0].set_title("Speed plan and sections")
    _shade_sections(axes[1], sections, "distance")
    axes[1].plot(*envelope(distance_km, speed_kmh), lw=0.8, color="k", label="speed")
    first = True
    for row in sections.itertuples(index=False):
        nominal = row.nominal_speed_kmh
        if np.isfinite(nominal):
            axes[1].hlines(
                nominal,
                row.start_m * 1e-3,
                row.end_m * 1e-3,
                colors="tab:red",
                lw=2,
                label="speed class" if first else None,
            )
            first = False
        axes[1].text(
            0.5 * (row.start_m + row.end_m) * 1e-3, 5, f"S{row.section_id}", ha="center", fontsize=8
        )
    axes[1].set_xlabel("distance [km]")
    axes[1].set_ylabel("speed [km/h]")
    axes[1].legend(loc="upper left", fontsize=7)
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
            label=track,
        )
    axes[1].set_xlabel("distance [m] (50 m detail)")
    axes[1].set_ylabel("height [mm]")
    axes[1].legend(loc="upper right", fontsize=7)
    return figure


def loads_figure(
    loads: pd.DataFrame, smoothed: pd.DataFrame, start_s: float, window_s: float = 4.0
) -> Figure:
    """Calibrated and smoothed wheel loads over the comparison window (the instants of the
    measured-vs-simulated figure), kN."""
    figure, axes = new_figure(10, 7, rows=4)
    time = loads[schema.TIME].to_numpy()
    detail = (time >= start_s) & (time < start_s + window_s)
    for ax, wheel in zip(axes, schema.WHEELS, strict=True):
        raw = loads[schema.load(wheel)].to_numpy() * 1e-3
        smooth = smoothed[schema.load(wheel)].to_numpy() * 1e-3
        ax.plot(time[detail], raw[detail], lw=1.6, color="0.65", label="calibrated")
        ax.plot(time[detail], smooth[detail], lw=0.9, color=WHEEL_COLOURS[wheel], label="smoothed")
        ax.set_ylabel(f"{wheel} load [kN]")
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    largest = max(
        (
            float(
                np.nanmax(
                    np.abs(loads[schema.load(w)].to_numpy() - smoothed[schema.load(w)].to_numpy())[
                        detail
                    ]
                )
            )
            for w in schema.WHEELS
            if detail.any()
        ),
        default=float("nan"),
    )
    axes[0].set_title(
        f"Wheel loads, calibrated (grey) and Kalman-smoothed, {window_s:g} s from "
        f"{start_s:.1f} s; they differ by {largest:.0f} N at most here (zoom: smoothing figure)"
    )
    axes[-1].set_xlabel("time [s]")
    return figure


def largest_correction(
    loads: pd.DataFrame, smoothed: pd.DataFrame, allowed: np.ndarray | None = None
) -> float:
    """Time (s) of the largest |calibrated - smoothed| load of any wheel, among the samples
    ``allowed`` (default all): where the smoothing shows."""
    time = loads[schema.TIME].to_numpy()
    worst = np.zeros(time.size)
    for wheel in schema.WHEELS:
        diff = np.abs(
            loads[schema.load(wheel)].to_numpy() - smoothed[schema.load(wheel)].to_numpy()
        )
        worst = np.fmax(worst, np.nan_to_num(diff, nan=0.0))
    if allowed is not None:
        worst = np.where(allowed, worst, -1.0)
    return float(time[int(np.argmax(worst))]) if time.size else 0.0


def smoothing_zoom_figure(
    loads: pd.DataFrame, smoothed: pd.DataFrame, centre_s: float, window_s: float = 0.4
) -> Figure:
    """Where the smoothing shows: calibrated samples (dots), smoothed load and its 95 % band
    over ``window_s`` around ``centre_s``, N, every wheel at the same instants."""
    figure, axes = new_figure(10, 7, rows=4)
    time = loads[schema.TIME].to_numpy()
    detail = (time >= centre_s - window_s / 2) & (time < centre_s + window_s / 2)
    for ax, wheel in zip(axes, schema.WHEELS, strict=True):
        raw = loads[schema.load(wheel)].to_numpy()
        smooth = smoothed[schema.load(wheel)].to_numpy()
        sd = smoothed[schema.load_sd(wheel)].to_numpy()
        ax.fill_between(
            time[detail],
            (smooth - 1.96 * sd)[detail],
            (smooth + 1.96 * sd)[detail],
            color=WHEEL_COLOURS[wheel],
            alpha=0.3,
            lw=0,
            label="95 % band",
        )
        ax.plot(time[detail], raw[detail], ".", ms=3, color="0.3", label="calibrated sample")
        ax.plot(time[detail], smooth[detail], lw=1.0, color=WHEEL_COLOURS[wheel], label="smoothed")
        ax.set_ylabel(f"{wheel} load [N]")
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title(
        f"Smoothing at the largest correction: {window_s:g} s around {centre_s:.2f} s"
    )
    axes[-1].set_xlabel("time [s]")
    return figure


def alignment_figure(alignment: pd.DataFrame) -> Figure:
    """Profile offset per window along the drive: the distance map, and the global offset.

    ``alignment`` is the segment stage's table (one row per window; ``used`` marks the nodes).
    """
    figure, axes = new_figure(10, 3, rows=1)
    ax = axes[0]
    distance_map = DistanceMap.from_table(alignment)
    used = distance_map.used
    node_km = distance_map.node_distance_m * 1e-3
    offset_m = distance_map.window_offset_m
    ax.plot(node_km[used], offset_m[used], "o-", ms=3, lw=1, label="window offset (map node)")
    if (~used).any():
        ax.plot(node_km[~used], offset_m[~used], "x", color="0.5", label="window not used")
    ax.axhline(distance_map.offset_m, color="k", lw=0.8, ls="--", label="global offset")
    ax.set_xlabel("drive distance [km]")
    ax.set_ylabel("profile offset [m]")
    ax.set_title("Profile distance - drive distance, per window")
    ax.legend(loc="best", fontsize=8)
    return figure


def roughness_figure(intervals: pd.DataFrame, roughness: pd.DataFrame) -> Figure:
    """IRI per interval along the drive for each track, with the section values (the
    caller passes the included sections' rows and the intervals inside them)."""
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
            label=f"{track}, per section",
        )
    ax.set_xlabel("distance [km]")
    ax.set_ylabel("IRI [m/km]")
    ax.set_ylim(bottom=0)
    ax.set_title("Roughness along the drive, included sections")
    ax.legend(loc="lower right", fontsize=7, ncol=2)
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
    axes[0].plot([], [], color="0.3", lw=1.0, label="measured (solid)")
    axes[0].plot([], [], color="0.3", lw=0.8, ls="--", label="simulated (dashed)")
    axes[0].set_ylabel("PSD [N²/Hz]")
    axes[0].set_title(f"{title}: PSD (solid measured, dashed simulated) and coherence")
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[1].legend(loc="upper right", fontsize=7, ncol=4)
    axes[1].set_ylim(0, 1.02)
    axes[1].set_ylabel("coherence [-]")
    axes[1].set_xlabel("frequency [Hz]")
    return figure


def exceedance_curve(cycles) -> tuple[np.ndarray, np.ndarray]:
    """The drawn points of a rainflow range exceedance curve: cumulative cycles and range (N),
    largest range first; of tens of thousands of cycles about 600 log-spaced points.

    ``cycles`` is a :class:`pipeline.analysis.rainflow.RainflowCycles`.
    """
    order = np.argsort(cycles.range)[::-1]
    exceed = np.cumsum(cycles.count[order])
    if order.size > 1200:
        keep = np.unique(np.geomspace(1, order.size, 600).astype(int) - 1)
        order, exceed = order[keep], exceed[keep]
    return exceed, cycles.range[order]


def load_spectrum_figure(curves: dict, crossings: dict, levels_N: np.ndarray) -> Figure:
    """Rainflow range exceedance and level crossings per wheel, measured vs simulated.

    ``curves`` maps (wheel, source) -> :func:`exceedance_curve` of its cycles;
    ``crossings`` maps (wheel, source) -> upward crossings of ``levels_N``.
    """
    figure = Figure(figsize=(10, 4.5))
    FigureCanvasAgg(figure)
    left, right = figure.subplots(1, 2)
    fixed_margins(figure)
    for (wheel, source), (exceed, range_N) in curves.items():
        style = "-" if source == "measured" else "--"
        left.semilogx(
            exceed,
            range_N * 1e-3,
            ls=style,
            lw=1.0,
            color=WHEEL_COLOURS[wheel],
            label=f"{wheel} {source}",
        )
    for (wheel, source), n in crossings.items():
        style = "-" if source == "measured" else "--"
        right.semilogx(
            np.maximum(n, 0.5),
            levels_N * 1e-3,
            ls=style,
            lw=1.0,
            color=WHEEL_COLOURS[wheel],
            label=f"{wheel} {source}",
        )
    left.set_xlabel("cumulative cycles [-]")
    left.set_ylabel("load range [kN]")
    left.set_title("Rainflow range spectrum (ASTM E1049)")
    left.legend(fontsize=7, ncol=2)
    right.set_xlabel("upward crossings [-]")
    right.set_ylabel("load level [kN]")
    right.set_title("Level crossings")
    right.legend(fontsize=7, ncol=2)
    return figure


def range_mean_figure(
    histograms: dict[str, np.ndarray],
    range_edges_N: np.ndarray,
    mean_edges_N: np.ndarray,
    title: str,
) -> Figure:
    """Rainflow range-mean histograms side by side (cycle counts, one log colour scale),
    ``histograms`` maps a panel title (e.g. "measured") to its counts."""
    from matplotlib.colors import LogNorm

    figure = Figure(figsize=(10, 4.2))
    FigureCanvasAgg(figure)
    panels = figure.subplots(1, max(len(histograms), 1), squeeze=False)[0]
    fixed_margins(figure, right_in=1.1)
    peak = max(
        (float(np.nanmax(h)) for h in histograms.values() if np.size(h) and np.nanmax(h) > 0),
        default=1.0,
    )
    norm = LogNorm(vmin=0.5, vmax=max(1.0, peak))
    image = None
    for ax, (name, histogram) in zip(panels, histograms.items(), strict=False):
        counts = np.where(histogram > 0, histogram, np.nan)
        image = ax.pcolormesh(
            mean_edges_N * 1e-3, range_edges_N * 1e-3, counts, norm=norm, cmap="viridis"
        )
        ax.set_xlabel("cycle mean [kN]")
        ax.set_ylabel("cycle range [kN]")
        ax.set_title(f"{title}, {name}")
    if image is not None:
        bar = figure.add_axes((1 - 0.9 / 10, 0.55 / 4.2, 0.15 / 10, 1 - 0.95 / 4.2))
        figure.colorbar(image, cax=bar, label="cycles [-]")
    return figure


def dlc_speed_figure(rows: pd.DataFrame) -> Figure:
    """Measured and simulated DLC per steady section against mean speed, per wheel."""
    figure, axes = new_figure(8, 4, rows=1)
    ax = axes[0]
    for wheel, group in rows.groupby("wheel", sort=True):
        colour = WHEEL_COLOURS.get(wheel, "k")
        ax.plot(
            group["mean_speed_kmh"],
            group["measured_dlc_vehicle_static"],
            "o-",
            color=colour,
            label=f"{wheel} measured",
        )
        ax.plot(
            group["mean_speed_kmh"],
            group["simulated_dlc_vehicle_static"],
            "s--",
            color=colour,
            mfc="none",
            label=f"{wheel} simulated",
        )
    ax.set_xlabel("mean speed [km/h]")
    ax.set_ylabel("DLC, over the vehicle file's static load [-]")
    ax.set_title("Dynamic load coefficient per steady included section")
    ax.legend(fontsize=7, ncol=2)
    return figure


# the road estimated from the wheel loads (pipeline.report.road) -------------------------------
def road_estimate_profile_figure(rows: pd.DataFrame, reference: dict[str, str] | None) -> Figure:
    """The estimated profile of each track over a stretch with its 95 % band (the sd of the
    estimate's error inside the recoverable band, ``<track>_height_band_sd_m``; the smoother's
    per-point sd is mostly long waves outside the band), and the drive's own profile in the
    same band (``reference``: track -> column)."""
    figure, axes = new_figure(10, 5, rows=2)
    x = rows[schema.DISTANCE].to_numpy()
    for ax, track in zip(axes, schema.TRACKS, strict=True):
        h = rows[schema.height(track)].to_numpy() * 1e3
        column = f"{track}_height_band_sd_m"
        sd = rows[column if column in rows else f"{track}_height_sd_m"].to_numpy() * 1e3
        ax.fill_between(x, h - 1.96 * sd, h + 1.96 * sd, color=TRACK_COLOURS[track], alpha=0.2)
        ax.plot(
            x, h, lw=1.0, color=TRACK_COLOURS[track], label=f"{track}, estimated (95 % in band)"
        )
        if reference is not None:
            ax.plot(x, rows[reference[track]].to_numpy() * 1e3, lw=0.8, color="k", label="profile")
        ax.set_ylabel("height [mm]")
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel("drive distance [m]")
    axes[0].set_title("Road estimated from the wheel loads, in its recoverable band")
    return figure


def road_estimate_psd_figure(psds: pd.DataFrame, shortest_m: float, longest_m: float) -> Figure:
    """Displacement PSD of the estimated profile (and of the drive's profile in the same
    band) per track, the band's edges marked."""
    figure, axes = new_figure(10, 4, rows=1)
    ax = axes[0]
    for track in schema.TRACKS:
        rows = psds[psds["track"] == track]
        n = rows["frequency_cycles_per_m"].to_numpy()
        ok = n > 0
        ax.loglog(
            n[ok],
            rows["estimate_psd_m3"].to_numpy()[ok] * 1e6,
            color=TRACK_COLOURS[track],
            lw=1.0,
            label=f"{track}, estimated",
        )
        if "reference_psd_m3" in rows:
            ax.loglog(
                n[ok],
                rows["reference_psd_m3"].to_numpy()[ok] * 1e6,
                color=TRACK_COLOURS[track],
                lw=0.8,
                ls="--",
                label=f"{track}, profile",
            )
    for edge in (1.0 / longest_m, 1.0 / shortest_m):
        ax.axvline(edge, color="0.4", lw=0.8, ls=":")
    ax.set_xlabel("spatial frequency [cycles/m] (dotted: the recoverable band)")
    ax.set_ylabel("Gd(n) [10^-6 m³]")
    ax.set_title("Displacement PSD, estimated from the wheel loads")
    ax.legend(loc="lower left", fontsize=7, ncol=2)
    return figure


def road_estimate_iri_figure(table: pd.DataFrame) -> Figure:
    """IRI per section and track: the estimate with its 95 % interval, and the drive's
    profile's IRI in the same band and over the full band where it has one."""
    figure, axes = new_figure(10, 4, rows=1)
    ax = axes[0]
    shift = {"left": -0.15, "right": 0.15}
    for track in schema.TRACKS:
        rows = table[table["track"] == track]
        position = rows[schema.SECTION_ID].to_numpy(dtype=float) + shift[track]
        value = rows["iri_estimated_m_per_km"].to_numpy()
        low = value - rows["iri_low_m_per_km"].to_numpy()
        high = rows["iri_high_m_per_km"].to_numpy() - value
        ax.errorbar(
            position,
            value,
            yerr=np.vstack([low, high]),
            fmt="o",
            ms=4,
            capsize=3,
            color=TRACK_COLOURS[track],
            label=f"{track}, estimated (95 %)",
        )
        if "iri_reference_in_band_m_per_km" in rows:
            ax.plot(
                position,
                rows["iri_reference_in_band_m_per_km"].to_numpy(),
                "k_",
                ms=12,
                mew=1.5,
                label=f"{track}, profile in the band" if track == "left" else None,
            )
            ax.plot(
                position,
                rows["iri_reference_full_band_m_per_km"].to_numpy(),
                "x",
                color="0.4",
                label=f"{track}, profile, full band" if track == "left" else None,
            )
    ids = sorted({int(s) for s in table[schema.SECTION_ID]})
    ax.set_xticks(ids)
    ax.set_xticklabels([f"S{s}" for s in ids])
    ax.set_xlabel("section")
    ax.set_ylabel("IRI [m/km]")
    top = np.nanmax(table["iri_high_m_per_km"].to_numpy(dtype=float), initial=1.0)
    ax.set_ylim(0, 1.3 * top)
    ax.set_title("IRI per section, estimated from the wheel loads")
    ax.legend(loc="upper left", fontsize=7, ncol=3)
    return figure
