"""Measured vs simulated wheel loads: statistics per section, wheel and model (pure).

For a load record ``F`` (N) with static load ``F_st``:

- dynamic load coefficient (Sweatman) ``DLC = std(F) / F_st``;
- fourth-power road-stress factor ``E[(F / F_st)^4]`` (for a Gaussian load
  ``1 + 6 DLC^2 + 3 DLC^4``);
- loss of contact (lift-off): the fraction of samples with ``F <= 0`` (for the simulation
  also the model's own airborne flag), and the smallest load ``min_N``;
- agreement: RMSE of ``simulated - measured``, its mean (the bias) and the RMSE with the bias
  removed (the standard deviation of the error), so that an offset of the static load is not
  read as a dynamic disagreement;
- load spectrum: rainflow ranges (ASTM E1049-85) and the Miner damage
  ``D = sum n_i (S_i / S_ref)^m / N_ref`` with S-N slope ``m``.

The static load is the wheel's static load, not the section mean: for the measurement, the
mean over the first standstill of the drive (``static load`` rows of the ``loads`` quality
table); for the simulation, the vehicle model's static wheel load. A section mean is used only
where no static load is given. Against the section mean, the DLC would absorb any offset of the
calibrated load (drift, load transfer) into the denominator only, and simulated and measured DLC
of the same wheel would be divided by different numbers for the same car. Both are therefore
also given over one stated reference, the vehicle file's static wheel load
(``vehicle_static_N``): ``{measured,simulated}_dlc_vehicle_static``.

The simulation runs for two cars (``vehicle``: ``nominal``, the vehicle file; ``identified``,
the car identified from the drive); each row names its car, and every selection of one
(model, tyre model) also selects one car (:func:`vehicle_mask`; by default the identified
one where it exists, the drive's answer, else the nominal one).

Sections that are standstill, partial or not fully covered by the road profile
(:func:`pipeline.segmentation.sections.section_inclusion`) keep their rows, marked
``included`` false with their ``exclusion_reason``, and carry no statistic (NaN): nothing
computed from them reaches a table, a figure or a metric.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import signal as sps

from pipeline import schema
from pipeline.analysis.rainflow import equivalent_range, miner_damage, rainflow

COHERENCE_BAND_HZ = (0.5, 20.0)
#: Cycles of the damage-equivalent range (per section).
EQUIVALENT_CYCLES = 1.0e6

LOAD_STATISTICS = (
    "static_N",
    "mean_N",
    "std_N",
    "min_N",
    "dlc",
    "peak_N",
    "p95_N",
    "p99_N",
    "fourth_power",
    "contact_loss_fraction",
    "damage",
    "equivalent_range_N",
)
AGREEMENT = (
    "rmse_N",
    "bias_N",
    "rmse_unbiased_N",
    "nrmse",
    "correlation",
    "peak_ratio",
    "coherence",
    "psd_peak_hz_measured",
    "psd_peak_hz_simulated",
)


@dataclass(frozen=True)
class DurabilitySettings:
    """S-N curve for the Miner damage: ``N(S) = N_ref (S / S_ref)^-m``."""

    sn_slope: float = 4.0
    reference_range_N: float = 1000.0
    reference_cycles: float = 2.0e6


def load_statistics(
    load_N: np.ndarray,
    prefix: str,
    static_N: float | None = None,
    durability: DurabilitySettings | None = None,
) -> dict[str, float]:
    """Statistics of one load record, keys ``<prefix>_<name>`` for :data:`LOAD_STATISTICS`.

    Parameters
    ----------
    load_N : ndarray, shape (n,)
        Wheel load, N; non-finite samples are ignored.
    prefix : str
        ``measured`` or ``simulated``.
    static_N : float, optional
        The wheel's static load, N (default: the mean of the record).
    durability : DurabilitySettings, optional
        S-N curve of the Miner damage (default :class:`DurabilitySettings`).
    """
    durability = durability or DurabilitySettings()
    values = load_N[np.isfinite(load_N)]
    if values.size == 0:
        return {f"{prefix}_{k}": np.nan for k in LOAD_STATISTICS}
    static = float(values.mean()) if static_N is None or not np.isfinite(static_N) else static_N
    std = float(values.std())
    cycles = rainflow(values)
    return {
        f"{prefix}_static_N": static,
        f"{prefix}_mean_N": float(values.mean()),
        f"{prefix}_std_N": std,
        f"{prefix}_min_N": float(values.min()),
        f"{prefix}_dlc": std / static if static > 0 else np.nan,
        f"{prefix}_peak_N": float(values.max()),
        f"{prefix}_p95_N": float(np.percentile(values, 95)),
        f"{prefix}_p99_N": float(np.percentile(values, 99)),
        f"{prefix}_fourth_power": float(np.mean((values / static) ** 4)) if static > 0 else np.nan,
        f"{prefix}_contact_loss_fraction": float(np.mean(values <= 0.0)),
        f"{prefix}_damage": miner_damage(
            cycles, durability.sn_slope, durability.reference_range_N, durability.reference_cycles
        ),
        f"{prefix}_equivalent_range_N": equivalent_range(
            cycles, durability.sn_slope, EQUIVALENT_CYCLES
        ),
    }


@dataclass(frozen=True)
class LoadSpectra:
    """Welch PSDs of the dynamic loads (N^2/Hz) and their coherence, on ``frequency_hz``."""

    frequency_hz: np.ndarray
    psd_measured_N2_per_hz: np.ndarray
    psd_simulated_N2_per_hz: np.ndarray
    coherence: np.ndarray


def welch_segment(n_samples: int, sample_rate_hz: float) -> int:
    """Welch segment length: 4 s (0.25 Hz resolution), at least 64 samples, at most the record."""
    return int(min(n_samples, max(64, round(sample_rate_hz * 4))))


#: Bytes of measured segment spectra kept for the next combination (per comparison table);
#: beyond, a measured record's spectra are recomputed (the same numbers).
KEPT_SPECTRA_BYTES = 32 * 1024 * 1024


def welch_transform(sample_rate_hz: float, segment: int) -> sps.ShortTimeFFT:
    """The short-time transform :func:`scipy.signal.welch` and :func:`scipy.signal.csd` use
    with their defaults (periodic Hann window of ``segment`` samples, 50 % overlap, one-sided
    density)."""
    return sps.ShortTimeFFT(
        sps.get_window("hann_periodic", segment),
        segment - segment // 2,
        sample_rate_hz,
        fft_mode="onesided",
        mfft=segment,
        scale_to="psd",
        phase_shift=None,
    )


def segment_spectra(record: np.ndarray, sft: sps.ShortTimeFFT) -> np.ndarray:
    """The constant-detrended segment spectra (freq, segments) of ``record`` that ``welch``
    and ``csd`` take their densities from.

    The same calls as scipy's, so that :func:`mean_density` of them is bit-identical to
    ``welch`` and ``csd`` (tests/test_analysis_compare.py), while each record is transformed
    once for its PSD and every cross spectrum it takes part in.
    """
    segment = sft.m_num
    overlap = segment // 2
    n = record.shape[-1]
    return sft.stft_detrend(
        record, "constant", p0=0, p1=(n - overlap) // sft.hop, k_offset=segment // 2, axis=-1
    )


def mean_density(product: np.ndarray, sft: sps.ShortTimeFFT) -> np.ndarray:
    """``csd``'s last steps on a (cross) spectrogram ``product`` (freq, segments) of
    :func:`segment_spectra`: the one-sided doubling and the mean over segments (in place)."""
    product = np.moveaxis(product, 0, -1)
    product[..., 1 : -1 if sft.mfft % 2 == 0 else None] *= 2
    product = np.moveaxis(product, -1, 0)
    if product.shape[-1] > 1:
        return product.mean(axis=-1)
    return np.reshape(product, product.shape[:-1])


def load_spectra(
    measured_N: np.ndarray,
    simulated_N: np.ndarray,
    sample_rate_hz: float,
    measured_cache: dict | None = None,
) -> LoadSpectra:
    """Welch PSD of each record (segment mean removed, Hann window, 50 % overlap) and their
    magnitude squared coherence ``|P_ms|^2 / (P_mm P_ss)``, where both records are finite.

    The numbers of :func:`scipy.signal.welch` and :func:`scipy.signal.csd` (as
    :func:`scipy.signal.coherence`), each record transformed once (:func:`segment_spectra`).
    ``measured_cache`` (a dict kept by the caller for one measured record) holds the measured
    PSD for the next call with the same record and the same finite samples, and its segment
    spectra while the list in its ``"budget"`` entry (bytes kept so far, shared by the
    records of one table) stays within :data:`KEPT_SPECTRA_BYTES`: the model x tyre
    combinations compared with one measurement share them (the same numbers, computed once).
    """
    ok = np.isfinite(measured_N) & np.isfinite(simulated_N)
    m, s = measured_N[ok], simulated_N[ok]
    sft = welch_transform(sample_rate_hz, welch_segment(m.size, sample_rate_hz))
    cache = {} if measured_cache is None else measured_cache
    cached = cache.get("welch")
    if cached is not None and cached[0] == sample_rate_hz and np.array_equal(cached[1], ok):
        pm, measured = cached[2], cached[3]
        if measured is None:  # beyond the budget: transformed again
            measured = segment_spectra(m, sft)
    else:
        measured = segment_spectra(m, sft)
        pm = mean_density(measured.real**2 + measured.imag**2, sft)
        budget = cache.get("budget")
        kept = budget is not None and budget[0] + measured.nbytes <= KEPT_SPECTRA_BYTES
        if kept:
            budget[0] += measured.nbytes
        cache["welch"] = (sample_rate_hz, ok, pm, measured if kept else None)
    simulated = segment_spectra(s, sft)
    ps = mean_density(simulated.real**2 + simulated.imag**2, sft)
    # csd(x=m, y=s) is the mean of the cross spectrogram S_s conj(S_m)
    pms = mean_density(simulated * measured.conj(), sft)
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.abs(pms) ** 2 / (pm * ps)
    return LoadSpectra(sft.f, pm, ps, coh)


def agreement(
    measured_N: np.ndarray,
    simulated_N: np.ndarray,
    sample_rate_hz: float,
    measured_cache: dict | None = None,
) -> dict[str, float]:
    """RMSE, normalised RMSE, correlation, peak ratio and coherence of two aligned records.

    ``bias_N`` is the mean of ``simulated - measured`` (positive: the model is heavier),
    ``rmse_unbiased_N`` the RMSE after removing it (``sqrt(rmse^2 - bias^2)``, the standard
    deviation of the error). ``nrmse`` is the RMSE over the measured standard deviation;
    ``peak_ratio`` simulated peak over measured peak. Coherence is Welch's magnitude squared
    coherence averaged over :data:`COHERENCE_BAND_HZ`; ``psd_peak_hz_*`` the frequency of the
    largest PSD value of the dynamic load within that band. ``measured_cache``: see
    :func:`load_spectra`.
    """
    ok = np.isfinite(measured_N) & np.isfinite(simulated_N)
    m, s = measured_N[ok], simulated_N[ok]
    out = {"n_samples": int(ok.sum())}
    if m.size < 16:
        return out | {k: np.nan for k in AGREEMENT}
    error = m - s
    rmse = float(np.sqrt(np.mean(error**2)))
    out["rmse_N"] = rmse
    out["bias_N"] = float(np.mean(-error))
    out["rmse_unbiased_N"] = float(np.std(error))
    out["nrmse"] = rmse / float(m.std()) if m.std() > 0 else np.nan
    out["correlation"] = float(np.corrcoef(m, s)[0, 1]) if m.std() > 0 and s.std() > 0 else np.nan
    out["peak_ratio"] = float(s.max() / m.max()) if m.max() > 0 else np.nan
    spectra = load_spectra(m, s, sample_rate_hz, measured_cache)
    f = spectra.frequency_hz
    band = (f >= COHERENCE_BAND_HZ[0]) & (f <= COHERENCE_BAND_HZ[1])
    out["coherence"] = float(spectra.coherence[band].mean()) if band.any() else np.nan
    for name, psd in (
        ("measured", spectra.psd_measured_N2_per_hz),
        ("simulated", spectra.psd_simulated_N2_per_hz),
    ):
        out[f"psd_peak_hz_{name}"] = float(f[band][np.argmax(psd[band])]) if band.any() else np.nan
    return out


def comparison_table(
    smoothed: pd.DataFrame,
    simulated: pd.DataFrame | Iterable[tuple[tuple[str, str], pd.DataFrame]],
    sections: pd.DataFrame,
    roughness: pd.DataFrame,
    measured_static_N: Mapping[str, float] | None = None,
    simulated_static_N: Mapping[str, float] | None = None,
    durability: DurabilitySettings | None = None,
    inclusion: pd.DataFrame | None = None,
    vehicle: str = schema.NOMINAL_VEHICLE,
    reference_static_N: Mapping[str, float] | None = None,
    measured_cache: dict | None = None,
) -> pd.DataFrame:
    """One row per section x wheel x (model, tyre model) of one car.

    Parameters
    ----------
    smoothed : DataFrame
        ``time_s`` and ``{w}_load_N`` (measured, smoothed), one row per strain sample.
    simulated : DataFrame or iterable of ((model, tyre_model), DataFrame)
        Long format: ``section_id, model, tyre_model, {w}_load_N, {w}_airborne``, each
        combination on the same samples as ``smoothed``; or the combinations one at a time
        (each frame with ``{w}_load_N`` and ``{w}_airborne``), sorted by (model, tyre_model)
        for the rows of the long format in the same order, so that a caller can read them
        one at a time.
    sections, roughness : DataFrame
        The section table and the roughness table (IRI per section and track).
    measured_static_N, simulated_static_N : mapping wheel -> N, optional
        Static wheel loads of the measurement (first standstill) and of the model; a wheel
        without one uses its section mean.
    durability : DurabilitySettings, optional
        S-N curve of the Miner damage.
    inclusion : DataFrame, optional
        :func:`pipeline.segmentation.sections.section_inclusion` of ``sections`` (default:
        computed from ``sections`` without a road-coverage check).
    vehicle : str
        The car simulated (``nominal``, ``identified``): the ``vehicle`` column.
    reference_static_N : mapping wheel -> N, optional
        The stated reference of ``*_dlc_vehicle_static`` (``vehicle_static_N``): the vehicle
        file's static wheel loads, the same for every car (default ``simulated_static_N``).
    measured_cache : dict, optional
        Keeps the measured records' statistics and spectra for the next call with the same
        ``smoothed``, ``sections`` and ``measured_static_N`` (e.g. the next car): they are
        the same numbers for every car and combination, computed once.

    Returns
    -------
    DataFrame
        Identifiers, speed and IRI, ``included``, ``exclusion_reason``, ``road_coverage``,
        ``measured_*`` and ``simulated_*`` for :data:`LOAD_STATISTICS`,
        ``simulated_airborne_fraction``, ``damage_ratio`` (simulated over measured),
        ``vehicle_static_N`` and ``{measured,simulated}_dlc_vehicle_static`` (both standard
        deviations over it), ``bias_pct`` (``bias_N`` over the measured mean, %),
        ``n_samples`` and :data:`AGREEMENT`. Every statistic of an excluded section is NaN.
    """
    from pipeline.segmentation.sections import section_inclusion

    measured_static_N = dict(measured_static_N or {})
    simulated_static_N = dict(simulated_static_N or {})
    reference_static_N = dict(
        simulated_static_N if reference_static_N is None else reference_static_N
    )
    time = smoothed[schema.TIME].to_numpy()
    rate = 1.0 / float(np.median(np.diff(time)))
    from pipeline.road.roughness import measured_rows

    # the survey's (or on-car sensors') IRI only: the estimated rows beside them never mix in
    iri = measured_rows(roughness).pivot_table(
        index="section_id", columns="track", values="iri_m_per_km"
    )
    measured_all = {w: smoothed[schema.load(w)].to_numpy() for w in schema.WHEELS}
    # the same for every model and car
    cache = {} if measured_cache is None else measured_cache
    signature = (id(smoothed), id(sections), sorted(measured_static_N.items()), durability)
    if cache.get("signature") != signature:  # another measurement: nothing to share
        cache.clear()
        cache["signature"] = signature
    measured_stats: dict[tuple[int, str], dict[str, float]] = cache.setdefault("stats", {})
    spectra_cache: dict[tuple[int, str], dict] = cache.setdefault("spectra", {})
    budget = cache.setdefault("kept_spectra_bytes", [0])  # shared by the records' caches
    if inclusion is None:
        inclusion = section_inclusion(sections)
    flags = inclusion.set_index("section_id")
    rows = []
    if isinstance(simulated, pd.DataFrame):
        if schema.VEHICLE in simulated and simulated[schema.VEHICLE].nunique() > 1:
            raise ValueError("comparison_table compares one car at a time (vehicle column)")
        combinations = simulated.groupby(["model", "tyre_model"], sort=True)
    else:
        combinations = simulated
    for (model, tyre_model), sim in combinations:
        sim = sim.reset_index(drop=True)
        for section in sections.itertuples(index=False):
            lo, hi = int(section.start_index), int(section.end_index)
            for wheel in schema.WHEELS:
                measured = measured_all[wheel][lo:hi]
                simulated_load = sim[schema.load(wheel)].to_numpy()[lo:hi]
                track = schema.WHEEL_TRACK[wheel]
                row = {
                    schema.SECTION_ID: int(section.section_id),
                    "wheel": wheel,
                    "model": model,
                    "tyre_model": tyre_model,
                    schema.VEHICLE: vehicle,
                    "nominal_speed_kmh": float(section.nominal_speed_kmh),
                    "mean_speed_kmh": float(section.mean_speed_kmh),
                    "steady": bool(section.steady),
                    "iri_m_per_km": float(iri.loc[section.section_id, track])
                    if section.section_id in iri.index and track in iri.columns
                    else np.nan,
                }
                flag = flags.loc[int(section.section_id)]
                row |= {
                    "included": bool(flag["included"]),
                    "exclusion_reason": str(flag["exclusion_reason"]),
                    "road_coverage": float(flag["road_coverage"]),
                }
                if not row["included"]:
                    row["iri_m_per_km"] = np.nan
                    rows.append(row)
                    continue
                key = (int(section.section_id), wheel)
                if key not in measured_stats:
                    measured_stats[key] = load_statistics(
                        measured, "measured", measured_static_N.get(wheel), durability
                    )
                row |= measured_stats[key]
                row |= load_statistics(
                    simulated_load, "simulated", simulated_static_N.get(wheel), durability
                )
                row["simulated_airborne_fraction"] = (
                    float(sim[f"{wheel}_airborne"].to_numpy()[lo:hi].mean()) if hi > lo else np.nan
                )
                row["damage_ratio"] = (
                    row["simulated_damage"] / row["measured_damage"]
                    if row["measured_damage"] > 0
                    else np.nan
                )
                reference = reference_static_N.get(wheel, np.nan)
                row["vehicle_static_N"] = reference
                for source in ("measured", "simulated"):
                    row[f"{source}_dlc_vehicle_static"] = (
                        row[f"{source}_std_N"] / reference if reference > 0 else np.nan
                    )
                spectra = spectra_cache.setdefault(key, {"budget": budget})
                row |= agreement(measured, simulated_load, rate, spectra)
                mean = row["measured_mean_N"]
                row["bias_pct"] = (
                    100.0 * row["bias_N"] / mean if np.isfinite(mean) and mean > 0 else np.nan
                )
                rows.append(row)
    return pd.DataFrame(rows, columns=comparison_columns(rows))


IDENTIFIERS = (
    schema.SECTION_ID,
    "wheel",
    "model",
    "tyre_model",
    schema.VEHICLE,
    "nominal_speed_kmh",
    "mean_speed_kmh",
    "steady",
    "iri_m_per_km",
    "included",
    "exclusion_reason",
    "road_coverage",
)


def comparison_columns(rows: list[dict]) -> list[str]:
    """The comparison table's columns: the identifiers, then every statistic in row order
    (a table whose sections are all excluded still has every column)."""
    columns = list(IDENTIFIERS)
    for source in ("measured", "simulated"):
        columns += [f"{source}_{k}" for k in LOAD_STATISTICS]
    columns += [
        "simulated_airborne_fraction",
        "damage_ratio",
        "vehicle_static_N",
        "measured_dlc_vehicle_static",
        "simulated_dlc_vehicle_static",
        "n_samples",
        *AGREEMENT,
        "bias_pct",
    ]
    extra = [k for row in rows for k in row if k not in columns]
    return columns + list(dict.fromkeys(extra))


def included_mask(comparison: pd.DataFrame) -> pd.Series:
    """True for rows of included sections (every row of a table without ``included``)."""
    if "included" not in comparison:
        return pd.Series(True, index=comparison.index)
    return comparison["included"].astype(bool)


def vehicle_mask(comparison: pd.DataFrame, vehicle: str | None = None) -> pd.Series:
    """True for the rows of one car: ``vehicle``, or by default the drive's answer
    (:func:`pipeline.schema.headline_vehicle`: identified where simulated, else nominal).
    A table without a ``vehicle`` column is of one car: every row."""
    if schema.VEHICLE not in comparison:
        return pd.Series(True, index=comparison.index)
    labels = comparison[schema.VEHICLE]
    chosen = schema.headline_vehicle(labels.unique()) if vehicle is None else vehicle
    return labels == chosen


def chosen_vehicle(comparison: pd.DataFrame, vehicle: str | None = None) -> str:
    """The car :func:`vehicle_mask` selects (``nominal`` for a table without the column)."""
    if vehicle is not None:
        return vehicle
    if schema.VEHICLE not in comparison:
        return schema.NOMINAL_VEHICLE
    return schema.headline_vehicle(comparison[schema.VEHICLE].unique())


def drive_metrics(
    comparison: pd.DataFrame, model: str, tyre_model: str, vehicle: str | None = None
) -> dict:
    """DVC metrics of one drive and car (default the drive's answer, :func:`vehicle_mask`):
    per speed class, the mean over wheels of the key figures."""
    chosen = comparison[
        (comparison["model"] == model)
        & (comparison["tyre_model"] == tyre_model)
        & vehicle_mask(comparison, vehicle)
        & comparison["steady"].astype(bool)
        & included_mask(comparison)
    ]
    out: dict = {
        "model": model,
        "tyre_model": tyre_model,
        "vehicle": chosen_vehicle(comparison, vehicle),
        "speed_classes": {},
    }
    for speed, group in chosen.groupby("nominal_speed_kmh", sort=True):
        out["speed_classes"][f"{speed:g}_kmh"] = {
            "dlc_measured": round(float(group["measured_dlc"].mean()), 6),
            "dlc_simulated": round(float(group["simulated_dlc"].mean()), 6),
            "rmse_N": round(float(group["rmse_N"].mean()), 3),
            "correlation": round(float(group["correlation"].mean()), 6),
            "peak_measured_N": round(float(group["measured_peak_N"].max()), 3),
            "iri_m_per_km": round(float(group["iri_m_per_km"].mean()), 6),
            "fourth_power_measured": round(float(group["measured_fourth_power"].mean()), 6),
            "damage_measured": float(f"{group['measured_damage'].sum():.6g}"),
            "damage_simulated": float(f"{group['simulated_damage'].sum():.6g}"),
            "airborne_simulated": round(float(group["simulated_airborne_fraction"].mean()), 6),
            "liftoff_measured": round(float(group["measured_contact_loss_fraction"].mean()), 6),
            "bias_N": round(float(group["bias_N"].mean()), 3),
            "rmse_unbiased_N": round(float(group["rmse_unbiased_N"].mean()), 3),
        }
    if len(chosen):
        out["rmse_N"] = round(float(chosen["rmse_N"].mean()), 3)
        out["correlation"] = round(float(chosen["correlation"].mean()), 6)
    return out


def measured_static_loads(loads_quality: pd.DataFrame) -> dict[str, float]:
    """Static load per wheel (N): the ``static load`` rows of the ``loads`` quality table."""
    rows = loads_quality[loads_quality["check"] == "static load"]
    out = {}
    for wheel in schema.WHEELS:
        value = rows.loc[rows["column"] == schema.load(wheel), "value"]
        if len(value) and np.isfinite(value.iloc[0]):
            out[wheel] = float(value.iloc[0])
    return out
