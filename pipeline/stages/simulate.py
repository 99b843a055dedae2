"""Stage ``simulate``: every chosen vehicle model x tyre model over the measured drive.

Each combination is simulated once over the whole drive (so that every section starts from
the state the car really has there, not from rest) on the strain time base, at the measured
speed, over the aligned profile; rows are labelled with their section.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.analysis.matched import iter_matched, tyre_deflection_m, tyre_parameters
from pipeline.analysis.tyre_effects import tyre_effects_table
from pipeline.config import PipelineConfig
from pipeline.io.drive import read_drive_meta
from pipeline.io.parquet import TableWriter, read_table, write_table
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.quality import QualityRow, quality_frame, quality_row
from pipeline.stages.roughness import aligned_profile, matched_distance

STAGE = "simulate"


def section_index(n_samples: int, sections: pd.DataFrame) -> np.ndarray:
    """Section id of each sample, from the sections' sample index ranges."""
    ids = np.full(n_samples, -1, dtype=np.int64)
    for row in sections.itertuples(index=False):
        ids[int(row.start_index) : int(row.end_index)] = int(row.section_id)
    return ids


def simulated_columns() -> list[str]:
    columns = [schema.TIME, schema.DISTANCE, schema.SECTION_ID, "model", "tyre_model"]
    columns += [schema.load(w) for w in schema.WHEELS]
    columns += [f"{w}_airborne" for w in schema.WHEELS]
    return columns


class SimulatedLoads(Mapping):
    """``(model, tyre model) -> wheel loads (n, 4)``, read back from ``simulated`` on access.

    For :func:`tyre_effects_table`, so that the stage never holds every combination's loads
    at once. Each access reads the four load columns of one combination.
    """

    def __init__(self, path, keys: list[tuple[str, str]]) -> None:
        self._path = path
        self._keys = list(keys)

    def __getitem__(self, key: tuple[str, str]) -> np.ndarray:
        if key not in self._keys:
            raise KeyError(key)
        frame = read_table(self._path, columns=LOAD_COLUMNS, filters=combination_filter(*key))
        # C order, as simulate_inputs returns them
        loads = np.column_stack([frame[column].to_numpy() for column in LOAD_COLUMNS])
        return loads

    def __iter__(self):
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


LOAD_COLUMNS = [schema.load(w) for w in schema.WHEELS]


def combination_filter(model: str, tyre_model: str) -> list[tuple[str, str, str]]:
    """The ``read_table`` filter of one (vehicle model, tyre model) of ``simulated``."""
    return [("model", "=", model), ("tyre_model", "=", tyre_model)]


def write_combination(
    writer: TableWriter,
    vehicle,
    model: str,
    tyre_model: str,
    time,
    distance,
    ids,
    x,
    left,
    right,
    road_distance=None,
) -> list[QualityRow]:
    """Simulate one combination chunk by chunk into ``writer``; its quality rows.

    ``distance`` (drive distance, m) is written; the car is placed on the profile at
    ``road_distance`` (m, on the profile's axis; default ``distance``).
    """
    airborne = np.empty((time.size, len(schema.WHEELS)), dtype=bool)
    outside = np.empty(time.size, dtype=bool)
    on_road = distance if road_distance is None else road_distance
    for chunk in iter_matched(vehicle, model, tyre_model, time, on_road, x, left, right):
        rows = slice(chunk.start, chunk.stop)
        part = {
            schema.TIME: time[rows],
            schema.DISTANCE: distance[rows],
            schema.SECTION_ID: ids[rows],
            "model": model,
            "tyre_model": tyre_model,
        }
        for k, wheel in enumerate(schema.WHEELS):
            part[schema.load(wheel)] = chunk.load_N[:, k]
            part[f"{wheel}_airborne"] = chunk.airborne[:, k]
        writer.write(pd.DataFrame(part, columns=simulated_columns()))
        airborne[rows], outside[rows] = chunk.airborne, chunk.outside_profile
    rows = [
        quality_row(
            STAGE,
            f"airborne {model}/{tyre_model}",
            schema.load(wheel),
            airborne[:, k],
            "flagged",
            "simulated wheel off the ground",
        )
        for k, wheel in enumerate(schema.WHEELS)
    ]
    rows.append(
        quality_row(
            STAGE,
            f"beyond profile {model}/{tyre_model}",
            "profile",
            outside,
            "flagged",
            "a wheel beyond the profile ends (end heights held)",
        )
    )
    return rows


def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``simulate`` for one drive.

    Each combination is simulated and streamed into ``simulated`` one chunk of samples at a
    time (memory: one chunk, not the drive); the tyre-effects table reads the loads back.
    """
    meta = read_drive_meta(paths, drive_id)
    vehicle = read_vehicle(paths, meta.vehicle_id)
    signals = read_table(paths.table("signals", drive_id), columns=[schema.TIME, schema.DISTANCE])
    alignment = read_table(paths.table("alignment", drive_id))
    profile = aligned_profile(read_table(paths.table("profile", drive_id)), alignment)
    sections = read_table(paths.table("sections", drive_id))
    time = signals[schema.TIME].to_numpy()
    distance = signals[schema.DISTANCE].to_numpy()
    del signals
    on_road = matched_distance(distance, alignment)
    ids = section_index(time.size, sections)
    x = profile[schema.DISTANCE].to_numpy()
    left = profile[schema.height("left")].to_numpy()
    right = profile[schema.height("right")].to_numpy()
    rows: list[QualityRow] = []
    combinations = [(m, t) for m in config.simulation.models for t in config.simulation.tyre_models]
    simulated_path = paths.table("simulated", drive_id)
    with TableWriter(simulated_path) as writer:
        for model, tyre_model in combinations:
            rows += write_combination(
                writer, vehicle, model, tyre_model, time, distance, ids, x, left, right, on_road
            )
    # the first combination, unless the comparison's reference was simulated
    reference = (config.comparison.reference_model, config.comparison.reference_tyre_model)
    reference = reference if reference in combinations else combinations[0]
    loads_by_model = SimulatedLoads(simulated_path, combinations)
    effects = tyre_effects_table(
        profile,
        tyre_parameters(vehicle)["front"],
        tyre_deflection_m(vehicle, loads_by_model[reference]),
        loads_by_model,
        texture_rms_m=config.simulation.texture_rms_m,
    )
    write_table(paths.table("tyre_effects", drive_id), effects)
    write_table(paths.quality(STAGE, drive_id), quality_frame(rows))
