"""Stage ``road_estimate``: the road profile of both tracks estimated from the wheel loads.

Reads the smoothed loads, the speed and distance (signals), the sections and, for the
comparison, the drive's own profile and alignment; the vehicle is the identified one
(``processed/identification/<drive>.yaml``) when it exists, else the drive's nominal vehicle
file, and every table says which (``vehicle_source``: identified | nominal). The identified
parameters' sd and correlation (``processed/identification/<drive>.json``) and the loads' gain
nuisance ``identification.load_gain_sd`` are propagated into the IRI intervals.

Writes ``processed/road_estimate/<drive>.parquet`` (the band-limited profile on a regular grid
of drive distance with the smoother's sd per point, ``<track>_height_sd_m``, and the sd of its
error inside the band, ``<track>_height_band_sd_m``, and where the drive has a road profile
that profile band-limited the same way, ``reference_<track>_height_m``),
``processed/road_estimate_roughness/<drive>.parquet``
(per section and track: the roughness table's columns, ``source`` = estimated, the 95 %
intervals and the recoverable band) and ``processed/road_estimate_intervals/<drive>.parquet``
(IRI per ``interval_m`` with intervals). Where the drive has a road profile (survey or on-car
sensors), ``reference_iri_m_per_km`` is that profile's IRI band-limited to the same band, the
only fair comparison: the estimate holds no waves outside the band.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.config import PipelineConfig
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import read_column, read_table, write_table
from pipeline.io.vehicle import read_vehicle, read_vehicle_file
from pipeline.paths import Paths
from pipeline.quality import QualityRow, measured_row, quality_frame, quality_row
from pipeline.road.roughness import (
    ESTIMATED,
    ROUGHNESS_COLUMNS,
    road_source,
    roughness_by_section,
)
from pipeline.road_estimate.estimate import (
    estimate_rate_limited,
    rate_limited,
    section_roughness,
)
from pipeline.road_estimate.reference import reference_height, reference_iri, reference_profile
from pipeline.road_estimate.uncertainty import ParameterCovariance

STAGE = "road_estimate"
SOURCE = ESTIMATED


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``road_estimate`` for one drive."""
    settings = config.road_estimate
    meta = read_drive_meta(paths, drive_id)
    identified = paths.identified_vehicle(drive_id)
    covariance = None
    if identified.is_file():
        vehicle, vehicle_source = read_vehicle_file(identified), "identified"
        if paths.identification_json(drive_id).is_file():
            covariance = ParameterCovariance.from_identification(
                paths.identification_json(drive_id)
            )
    else:
        vehicle, vehicle_source = read_vehicle(paths, meta.vehicle_id), "nominal"
    signals = read_table(
        paths.table("signals", drive_id), columns=[schema.TIME, schema.DISTANCE, schema.SPEED]
    )
    n_samples = len(signals)
    smoothed = paths.table("smoothed", drive_id)
    sections = read_table(paths.table("sections", drive_id))

    def columns(name) -> Iterator[np.ndarray]:
        # one wheel's column at a time: a long drive's loads are decimated as they are read
        for wheel in schema.WHEELS:
            yield read_column(smoothed, name(wheel))

    inputs = rate_limited(
        signals[schema.TIME].to_numpy(),
        signals[schema.DISTANCE].to_numpy(),
        signals[schema.SPEED].to_numpy(),
        columns(schema.load),
        sections,
        settings,
        columns(schema.load_sd),
    )
    del signals
    estimate = estimate_rate_limited(
        inputs, vehicle, settings, covariance, config.identification.load_gain_sd
    )
    del inputs
    by_section, by_interval = section_roughness(
        estimate, sections, settings.interval_m, settings.iri_systematic_floor_relative_sd
    )
    profile_frame = pd.DataFrame(
        {
            schema.DISTANCE: estimate.distance_m,
            schema.SECTION_ID: estimate.section_id,
            **{schema.height(t): estimate.height_m[t] for t in schema.TRACKS},
            **{f"{t}_height_sd_m": estimate.height_sd_m[t] for t in schema.TRACKS},
            **{f"{t}_height_band_sd_m": estimate.height_band_sd_m[t] for t in schema.TRACKS},
        }
    )
    estimated = profile_frame[profile_frame[schema.SECTION_ID] >= 0]
    if len(by_section):
        base = roughness_by_section(
            estimated[[schema.DISTANCE, *(schema.height(t) for t in schema.TRACKS)]],
            sections[sections[schema.SECTION_ID].isin(by_section[schema.SECTION_ID])],
        )
        extra = ["rms_height_m", "dominant_wavelength_m", "correlation_length_m"]
        by_section = by_section.merge(
            base[[schema.SECTION_ID, "track", *extra]], on=[schema.SECTION_ID, "track"]
        )
    # the drive's own road profile, in the same band, beside the estimate
    reference = "none"
    if meta.road is not None:
        reference = road_source(meta.road.axis_is_time)
        heights = reference_profile(
            read_table(paths.table("profile", drive_id)),
            read_table(paths.table("alignment", drive_id)),
            estimate,
        )
        for track in schema.TRACKS:
            profile_frame[reference_height(track)] = heights[track]
        for frame in (by_section, by_interval):
            if len(frame):
                values = reference_iri(
                    estimate.distance_m,
                    heights,
                    frame["start_m"].to_numpy(dtype=float),
                    frame["end_m"].to_numpy(dtype=float),
                )
                frame["reference_iri_m_per_km"] = [
                    values[t][i] for i, t in enumerate(frame["track"])
                ]
    for frame in (by_section, by_interval):
        frame["source"] = SOURCE
        frame["vehicle_source"] = vehicle_source
        frame["reference_source"] = reference
        if "reference_iri_m_per_km" not in frame.columns:
            frame["reference_iri_m_per_km"] = np.nan
    first = [c for c in ROUGHNESS_COLUMNS if c in by_section.columns]
    by_section = by_section[
        first + ["source"] + [c for c in by_section if c not in [*first, "source"]]
    ]
    skipped = sections[~sections[schema.SECTION_ID].isin([f.section_id for f in estimate.fits])]
    rows: list[QualityRow] = [
        quality_row(
            STAGE,
            "section not estimated",
            schema.SECTION_ID,
            sections[schema.SECTION_ID].isin(skipped[schema.SECTION_ID]).to_numpy(),
            "dropped",
            "too few samples at or above min_speed_mps",
        ),
        QualityRow(
            STAGE,
            "slow samples",
            schema.SPEED,
            "dropped" if estimate.slow_samples else "passed",
            estimate.slow_samples,
            n_samples,
            detail=f"below {settings.min_speed_mps:g} m/s in the sections: not placed on the road",
        ),
        QualityRow(
            STAGE,
            "lift-off",
            "loads",
            "flagged" if estimate.lift_off_samples else "passed",
            estimate.lift_off_samples,
            n_samples,
            detail="a wheel load below 5 % of its mean: the linear model does not hold there",
        ),
    ]
    if len(by_section):
        tracks = by_section["track"] != "mean"
        allowance = by_section.loc[tracks, "iri_systematic_relative_sd"]
        parameter = by_section.loc[tracks, "iri_parameter_relative_sd"]
        rows.append(
            measured_row(
                STAGE,
                "IRI allowance (beyond the posterior)",
                "iri_m_per_km",
                float(allowance.max()),
                "relative sd beyond the posterior, largest over the sections (mean "
                f"{allowance.mean():.3g}): the disagreement of each track's front and rear "
                "wheel estimates, and the car's parameters and the loads' gains propagated "
                f"(mean {parameter.mean():.3g}; "
                + (
                    f"{len(covariance.names)} identified parameters"
                    if covariance is not None
                    else "no identified parameter covariance"
                )
                + f", load gain sd {config.identification.load_gain_sd:g})",
            )
        )
    for fit in estimate.fits:
        rows.append(
            measured_row(
                STAGE,
                f"section {fit.section_id} band",
                "band_longest_m",
                fit.band.longest_m,
                f"m; {fit.band.shortest_m:.3g}-{fit.band.longest_m:.3g} m "
                f"({fit.band.shortest_reason} / {fit.band.longest_reason}); "
                f"ML Gd(n0) {fit.gd_n0_m3:.3g} m^3, load noise sd {fit.noise_sd_N:.3g} N; "
                f"vehicle {vehicle_source}",
            )
        )
    write_table(paths.table("road_estimate", drive_id), profile_frame)
    write_table(paths.table("road_estimate_roughness", drive_id), by_section)
    write_table(paths.table("road_estimate_intervals", drive_id), by_interval)
    write_table(paths.quality(STAGE, drive_id), quality_frame(rows))
