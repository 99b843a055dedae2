"""Stage ``simulate``: every chosen vehicle model x tyre model over the measured drive, for the
nominal car (the vehicle file) and the car identified from the drive.

Each combination is simulated once over the whole drive (so that every section starts from
the state the car really has there, not from rest) on the strain time base, at the measured
speed, over the profile on its own axis (the car placed by the distance map's
``profile_distance``); rows are labelled with their section and their car (``vehicle``:
``nominal``, ``identified``; ``simulation.vehicles``). The identified car is the identify
stage's ``processed/identification/<drive>.yaml`` (parameters the drive could not determine
carry their file values there); without that file only the nominal car is simulated and a
flagged quality row says why. The work is :func:`pipeline.analysis.matched.simulate_combination`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.analysis.matched import (
    STAGE,
    combinations,
    reference_combination,
    section_index,
    simulate_combination,
    simulated_columns,
    tyre_parameters,
    wheel_tyre_deflection_m,
)
from pipeline.analysis.tyre_effects import tyre_effects_table
from pipeline.config import PipelineConfig
from pipeline.errors import InputError
from pipeline.io.drive import NOT_SIMULATED, read_drive_meta
from pipeline.io.parquet import TableWriter, read_table, release_arrow_memory, write_table
from pipeline.io.simulated import CombinationRows, write_options
from pipeline.io.vehicle import read_vehicle, read_vehicle_file
from pipeline.paths import Paths
from pipeline.quality import QualityRow, quality_frame
from pipeline.segmentation.distance_map import DistanceMap
from pipeline.vehicle.parameters import VehicleParameters
from pipeline.vehicle.tyre import ProfileWork

__all__ = ["LOAD_COLUMNS", "SimulatedLoads", "run_drive", "simulated_columns"]

LOAD_COLUMNS = [schema.load(w) for w in schema.WHEELS]


class SimulatedLoads(Mapping):
    """``(model, tyre model) -> wheel loads (n, 4)`` of one car, read back from ``simulated``
    on access.

    For :func:`tyre_effects_table`, so that the stage never holds every combination's loads
    at once. Each access reads the four load columns of one combination.
    """

    def __init__(
        self, path, keys: list[tuple[str, str]], vehicle: str = schema.NOMINAL_VEHICLE
    ) -> None:
        self._path = path
        self._keys = list(keys)
        self._vehicle = vehicle
        self._rows: CombinationRows | None = None

    def _read(self, key: tuple[str, str], columns: list[str]) -> pd.DataFrame:
        if key not in self._keys:
            raise KeyError(key)
        if self._rows is None:  # the runs of rows, found once the table is written
            self._rows = CombinationRows(self._path)
        return self._rows.read(columns, *key, vehicle=self._vehicle)

    def __getitem__(self, key: tuple[str, str]) -> np.ndarray:
        frame = self._read(key, LOAD_COLUMNS)
        # C order, as simulate_inputs returns them
        return np.column_stack([frame[column].to_numpy() for column in LOAD_COLUMNS])

    def wheel(self, key: tuple[str, str], k: int) -> np.ndarray:
        """Column ``k`` (WHEELS order) of ``self[key]``, read alone."""
        column = LOAD_COLUMNS[k]
        return self._read(key, [column])[column].to_numpy()

    def __iter__(self):
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


def simulated_vehicles(
    config: PipelineConfig, paths: Paths, drive_id: str, nominal: VehicleParameters
) -> tuple[list[tuple[str, VehicleParameters]], list[QualityRow]]:
    """(label, car) of every car ``simulation.vehicles`` asks for, and the quality rows of
    the ones that could not be had (an identified car without the identify stage's file)."""
    wanted = config.simulation.vehicles
    for label in wanted:
        if label not in schema.VEHICLES:
            raise InputError(
                str(paths.params),
                "key simulation.vehicles",
                f"labels among {', '.join(schema.VEHICLES)}",
                repr(label),
            )
    out, rows = [], []
    for label in dict.fromkeys(wanted):
        if label == schema.NOMINAL_VEHICLE:
            out.append((label, nominal))
            continue
        path = paths.identification_yaml(drive_id)
        found = path.is_file()
        rows.append(
            QualityRow(
                STAGE,
                "identified vehicle",
                "vehicle",
                "measured" if found else "flagged",
                0 if found else 1,
                1,
                float("nan"),
                f"simulated from {path.relative_to(paths.root).as_posix()}"
                if found
                else f"{path.relative_to(paths.root).as_posix()} missing (run the identify "
                "stage): only the nominal car simulated",
            )
        )
        if found:
            out.append((label, read_vehicle_file(path)))
    return out, rows


# --- a drive without road input (issue 21) ---------------------------------------------------
def skip_drive(paths: Paths, drive_id: str) -> None:
    """A drive without road input: ``simulated`` and ``tyre_effects`` without rows, and the
    reason as a flagged quality row."""
    columns = simulated_columns()
    empty = pd.DataFrame({c: pd.Series([], dtype=_empty_dtype(c)) for c in columns})
    write_table(paths.table("simulated", drive_id), empty)
    write_table(paths.table("tyre_effects", drive_id), pd.DataFrame({"tyre_model": []}))
    row = QualityRow(STAGE, "simulation skipped", "road", "flagged", 0, 0, detail=NOT_SIMULATED)
    write_table(paths.quality(STAGE, drive_id), quality_frame([row]))


def _empty_dtype(column: str) -> str:
    if column in (schema.MODEL, schema.TYRE_MODEL, schema.VEHICLE):
        return "object"
    if column.endswith("_airborne"):
        return "bool"
    return "int64" if column == schema.SECTION_ID else "float64"


# ----------------------------------------------------------------------------------------------
def run_drive(config: PipelineConfig, paths: Paths, drive_id: str) -> None:
    """Run stage ``simulate`` for one drive.

    Each car and combination is simulated and streamed into ``simulated`` one chunk of
    samples at a time (memory: one chunk, not the drive); the tyre-effects table (of the
    nominal car) reads the loads back.
    """
    meta = read_drive_meta(paths, drive_id)
    if meta.road is None:
        skip_drive(paths, drive_id)
        return
    vehicle = read_vehicle(paths, meta.vehicle_id)
    cars, rows = simulated_vehicles(config, paths, drive_id, vehicle)
    signals = read_table(paths.table("signals", drive_id), columns=[schema.TIME, schema.DISTANCE])
    distance_map = DistanceMap.from_table(read_table(paths.table("alignment", drive_id)))
    profile = read_table(paths.table("profile", drive_id))
    sections = read_table(paths.table("sections", drive_id))
    time = signals[schema.TIME].to_numpy()
    distance = signals[schema.DISTANCE].to_numpy()
    del signals
    # the car on the profile's own axis (not a shifted copy of the profile)
    on_road = distance_map.profile_distance(distance)
    ids = section_index(time.size, sections)
    x = profile[schema.DISTANCE].to_numpy()
    left = profile[schema.height("left")].to_numpy()
    right = profile[schema.height("right")].to_numpy()
    simulated = combinations(config.simulation.models, config.simulation.tyre_models)
    simulated_path = paths.table("simulated", drive_id)
    work = None
    with TableWriter(simulated_path, options=write_options(simulated_columns())) as writer:
        for label, car in cars:
            # the tyre models' profile-wide work, shared by the car's combinations (one car's
            # at a time: the cars' tyres and wheelbases may differ)
            work = ProfileWork()
            for model, tyre_model in simulated:
                rows += simulate_combination(
                    writer,
                    car,
                    model,
                    tyre_model,
                    time,
                    distance,
                    ids,
                    x,
                    left,
                    right,
                    on_road,
                    vehicle_label=label,
                    work=work,
                )
                writer.end_row_group()  # a combination is read back alone: its own groups
    # the drive-long inputs and the kept profile work are done with: not beside the tyre
    # effects' own drive-long records (the stage's peak on a one-hour drive)
    del time, distance, on_road, ids, work
    release_arrow_memory()
    reference = reference_combination(
        simulated, (config.comparison.reference_model, config.comparison.reference_tyre_model)
    )
    effects_car = cars[0][0]
    loads_by_model = SimulatedLoads(simulated_path, simulated, effects_car)
    car = dict(cars)[effects_car]
    effects = tyre_effects_table(
        profile,
        tyre_parameters(car)["front"],
        lambda k: wheel_tyre_deflection_m(car, loads_by_model.wheel(reference, k), k),
        loads_by_model,
        texture_rms_m=config.simulation.texture_rms_m,
    )
    write_table(paths.table("tyre_effects", drive_id), effects)
    write_table(paths.quality(STAGE, drive_id), quality_frame(rows))
