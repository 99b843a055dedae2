"""Matched simulation: a vehicle model driven over the measured profile at the measured speed.

The front axle is at the drive distance ``x(t)`` of each strain sample, the rear axle at
``x(t) - wheelbase``; the tyre model turns the profile into an effective input per wheel and the
vehicle model's exact discrete stepping gives the wheel loads on the strain time base.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd

from pipeline import schema
from pipeline.errors import InputError
from pipeline.quality import QualityRow, quality_row
from pipeline.schema import WHEELS
from pipeline.vehicle.integrate import simulate_inputs
from pipeline.vehicle.parameters import VehicleParameters
from pipeline.vehicle.simulate import build_model
from pipeline.vehicle.tyre import ProfileWork, TyreParameters, static_deflection_m, wheel_inputs

#: Tyre models whose contact length follows the tyre deflection.
VARIABLE_LENGTH = ("line_arc", "line_chord")


def tyre_parameters(vehicle: VehicleParameters) -> dict[str, TyreParameters]:
    """Tyre geometry per axle, with the static deflection under the static wheel load."""
    static = vehicle.static_wheel_load_N
    out = {}
    for axle, wheel_index in (("front", 0), ("rear", 2)):
        parameters = vehicle.axle(axle)
        out[axle] = TyreParameters(
            radius_m=parameters.tyre_radius_m,
            width_m=parameters.tyre_width_m,
            static_deflection_m=static_deflection_m(
                float(static[wheel_index]), parameters.tyre_stiffness_N_per_m
            ),
        )
    return out


#: Samples simulated at a time: the memory of a matched simulation is O(chunk), not O(drive).
CHUNK_SAMPLES = 1 << 17


@dataclass(frozen=True)
class MatchedResult:
    """Simulated wheel loads on the strain time base (WHEELS order)."""

    load_N: np.ndarray  # (n, 4)
    airborne: np.ndarray  # (n, 4) bool
    outside_profile: np.ndarray  # (n,) bool: a wheel was beyond the profile's ends (padded)
    tyre_deflection_m: np.ndarray  # (n, 4)
    effective_height_m: np.ndarray  # (n, 4) road input after the tyre model
    contact_length_m: np.ndarray  # (n, 4)


@dataclass(frozen=True)
class MatchedChunk:
    """Rows ``start`` to ``start + len(load_N)`` of a matched simulation (see MatchedResult)."""

    start: int
    load_N: np.ndarray
    airborne: np.ndarray
    outside_profile: np.ndarray
    effective_height_m: np.ndarray
    contact_length_m: np.ndarray

    @property
    def stop(self) -> int:
        return self.start + len(self.load_N)


def iter_matched(
    vehicle: VehicleParameters,
    model: str,
    tyre_model: str,
    time_s: np.ndarray,
    distance_m: np.ndarray,
    profile_distance_m: np.ndarray,
    left_height_m: np.ndarray,
    right_height_m: np.ndarray,
    chunk_samples: int = CHUNK_SAMPLES,
    work: ProfileWork | None = None,
) -> Iterator[MatchedChunk]:
    """Simulate ``model`` with ``tyre_model`` contact over the drive, ``chunk_samples`` at a time.

    Parameters are those of :func:`simulate_matched`; ``work`` keeps the profile-wide work
    of the tyre models (:class:`pipeline.vehicle.tyre.ProfileWork`) for the next chunk and,
    if the caller passes the same one, for the next combination on the same profile arrays
    (bit-identical results). The chunks are consecutive and cover
    every sample once. Chunk ``j + 1`` starts from the state at the last row of chunk ``j``,
    so the result is that of one simulation over the whole drive (to rounding, ~1e-11 of the
    load range): the tyre inputs are pointwise in the samples, the road rate is a central
    difference computed with one sample of overlap, and the variable-length models' first
    pass runs one sample ahead of the second.
    """
    if chunk_samples < 2:
        raise ValueError(f"chunk_samples must be >= 2, got {chunk_samples}")
    distance = np.asarray(distance_m, dtype=float)
    n = distance.size
    if n < 2:
        raise InputError("simulate", schema.DISTANCE, "at least 2 samples", f"{n}")
    wheelbase = vehicle.wheelbase_m
    tyres = tyre_parameters(vehicle)
    reach = 2.0 * max(t.radius_m for t in tyres.values())
    need_lo = float(np.min(distance)) - wheelbase - reach
    need_hi = float(np.max(distance)) + reach
    work = ProfileWork() if work is None else work
    x, left, right = work.get(
        ("padded", need_lo, need_hi),
        (profile_distance_m, left_height_m, right_height_m),
        lambda: _padded(profile_distance_m, left_height_m, right_height_m, need_lo, need_hi),
    )
    track_width = vehicle.axle("front").half_track_m * 2.0
    model_of = build_model(vehicle, model)
    interval = float(np.median(np.diff(time_s)))

    def simulate_rows(first: int, last: int, state, deflection):
        """Rows first..last (inclusive) from ``state`` at ``first``; ``deflection`` covers the
        rows of the rate stencil, max(first - 1, 0)..min(last + 1, n - 1)."""
        lo, hi = max(first - 1, 0), min(last + 1, n - 1)
        inputs = wheel_inputs(
            x,
            left,
            right,
            distance[lo : hi + 1],
            wheelbase,
            front_tyre=tyres["front"],
            rear_tyre=tyres["rear"],
            model=tyre_model,
            track_width_m=track_width,
            deflection_m=deflection,
            work=work,
        )
        rows = slice(first - lo, last - lo + 1)
        # np.gradient of the stencil rows: the same central (one-sided at the drive's ends)
        # differences as over the whole drive
        rate = np.gradient(inputs.height_m, interval, axis=0)[rows]
        response = simulate_inputs(
            model_of,
            interval,
            inputs.height_m[rows],
            rate,
            initial_state=state,
            accelerations=False,
        )
        return inputs.height_m[rows], inputs.contact_length_m[rows], response

    two_pass = tyre_model in VARIABLE_LENGTH
    state = first_pass_state = None
    previous_first_pass_load = None  # first-pass load at row ``first - 1``
    first = 0
    while True:
        last = min(first + chunk_samples, n - 1)
        deflection = None
        if two_pass:
            # the contact length follows the deflection, which follows the response: one
            # fixed-point pass from the static length (tests/test_matched.py: a further pass
            # changes the loads by less than 1 % RMS of their dynamic part). The first pass
            # runs to last + 1, the end of the second pass's rate stencil.
            ahead = min(last + 1, n - 1)
            _, _, response = simulate_rows(first, ahead, first_pass_state, None)
            first_pass_state = response.states[last - first]
            load = response.contact_force_N
            if previous_first_pass_load is not None:
                load = np.vstack([previous_first_pass_load, load])
            previous_first_pass_load = response.contact_force_N[last - first - 1 : last - first]
            deflection = tyre_deflection_m(vehicle, load)
        height, length, response = simulate_rows(first, last, state, deflection)
        state = response.states[-1]
        keep = slice(0, None if last == n - 1 else last - first)
        rows = np.arange(first, first + len(response.contact_force_N))[keep]
        yield MatchedChunk(
            start=first,
            load_N=response.contact_force_N[keep],
            airborne=response.airborne[keep],
            outside_profile=(distance[rows] - wheelbase < profile_distance_m[0])
            | (distance[rows] > profile_distance_m[-1]),
            effective_height_m=height[keep],
            contact_length_m=length[keep],
        )
        if last == n - 1:
            break
        first = last


def simulate_matched(
    vehicle: VehicleParameters,
    model: str,
    tyre_model: str,
    time_s: np.ndarray,
    distance_m: np.ndarray,
    profile_distance_m: np.ndarray,
    left_height_m: np.ndarray,
    right_height_m: np.ndarray,
    chunk_samples: int = CHUNK_SAMPLES,
    work: ProfileWork | None = None,
) -> MatchedResult:
    """Simulate ``model`` with ``tyre_model`` contact over the drive.

    Parameters
    ----------
    time_s : ndarray, shape (n,)
        Uniform strain time base, s.
    distance_m : ndarray, shape (n,)
        Front-axle drive distance at each sample, m.
    profile_distance_m, left_height_m, right_height_m : ndarray, shape (m,)
        The profile in drive coordinates (already aligned), regular spacing, m.
    chunk_samples : int
        Samples simulated at a time (see :func:`iter_matched`).
    work : ProfileWork, optional
        Profile-wide tyre-model work shared with other calls on the same profile arrays
        (see :func:`iter_matched`).

    Notes
    -----
    Where a wheel lies beyond the profile's ends (the rear axle at the very start of an on-car
    height record), the profile is continued with its end heights and the samples are flagged in
    ``outside_profile``. To stream a long drive, iterate :func:`iter_matched` instead.
    """
    n = np.asarray(distance_m).size
    load, height, length = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    airborne, outside = np.empty((n, 4), bool), np.empty(n, bool)
    for chunk in iter_matched(
        vehicle,
        model,
        tyre_model,
        time_s,
        distance_m,
        profile_distance_m,
        left_height_m,
        right_height_m,
        chunk_samples,
        work,
    ):
        rows = slice(chunk.start, chunk.stop)
        load[rows], airborne[rows], outside[rows] = (
            chunk.load_N,
            chunk.airborne,
            chunk.outside_profile,
        )
        height[rows], length[rows] = chunk.effective_height_m, chunk.contact_length_m
    return MatchedResult(load, airborne, outside, tyre_deflection_m(vehicle, load), height, length)


def tyre_deflection_m(vehicle: VehicleParameters, wheel_load_N: np.ndarray) -> np.ndarray:
    """Radial tyre deflection of each wheel from its load, ``d = F / k_t`` (0 when airborne).

    Parameters
    ----------
    wheel_load_N : ndarray, shape (n, 4)
        Wheel loads in WHEELS order, N.
    """
    stiffness = np.array([vehicle.wheel_axle(w).tyre_stiffness_N_per_m for w in WHEELS])
    return np.maximum(wheel_load_N, 0.0) / stiffness


def wheel_tyre_deflection_m(
    vehicle: VehicleParameters, wheel_load_N: np.ndarray, k: int
) -> np.ndarray:
    """Column ``k`` (WHEELS order) of :func:`tyre_deflection_m` from that wheel's loads
    alone, shape (n,), m (the same numbers, one wheel in memory)."""
    stiffness = vehicle.wheel_axle(WHEELS[k]).tyre_stiffness_N_per_m
    return np.maximum(wheel_load_N, 0.0) / np.float64(stiffness)


def _padded(x, left, right, lo, hi):
    spacing = float(np.median(np.diff(x)))
    before = np.arange(np.floor((lo - x[0]) / spacing), 0) * spacing + x[0] if lo < x[0] else []
    after = (
        x[-1] + np.arange(1, np.ceil((hi - x[-1]) / spacing) + 1) * spacing if hi > x[-1] else []
    )
    before, after = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    xs = np.concatenate([before, x, after])
    pad = (np.full(before.size, 1.0), np.full(after.size, 1.0))
    ls = np.concatenate([pad[0] * left[0], left, pad[1] * left[-1]])
    rs = np.concatenate([pad[0] * right[0], right, pad[1] * right[-1]])
    return xs, ls, rs


# the simulate stage's work: every combination over the drive ----------------------------
STAGE = "simulate"


class FrameSink(Protocol):
    """Where :func:`simulate_combination` streams its rows (a Parquet table writer)."""

    def write(self, frame: pd.DataFrame) -> None: ...


def combinations(models: Sequence[str], tyre_models: Sequence[str]) -> list[tuple[str, str]]:
    """Every (vehicle model, tyre model), vehicle models outermost."""
    return [(m, t) for m in models for t in tyre_models]


def reference_combination(
    simulated: Sequence[tuple[str, str]], reference: tuple[str, str]
) -> tuple[str, str]:
    """The comparison's reference combination if it was simulated, else the first one."""
    return reference if reference in simulated else simulated[0]


def section_index(n_samples: int, sections: pd.DataFrame) -> np.ndarray:
    """Section id of each sample (-1 outside every section), from the sections' sample index
    ranges ``start_index`` (inclusive) to ``end_index`` (exclusive)."""
    ids = np.full(n_samples, -1, dtype=np.int64)
    for row in sections.itertuples(index=False):
        ids[int(row.start_index) : int(row.end_index)] = int(row.section_id)
    return ids


def simulated_columns() -> list[str]:
    """Columns of the ``simulated`` table, in order."""
    columns = [
        schema.TIME,
        schema.DISTANCE,
        schema.SECTION_ID,
        schema.MODEL,
        schema.TYRE_MODEL,
        schema.VEHICLE,
    ]
    columns += [schema.load(w) for w in schema.WHEELS]
    columns += [f"{w}_airborne" for w in schema.WHEELS]
    return columns


def simulate_combination(
    sink: FrameSink,
    vehicle: VehicleParameters,
    model: str,
    tyre_model: str,
    time: np.ndarray,
    distance: np.ndarray,
    ids: np.ndarray,
    x: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    road_distance: np.ndarray | None = None,
    vehicle_label: str = schema.NOMINAL_VEHICLE,
    work: ProfileWork | None = None,
) -> list[QualityRow]:
    """Simulate one combination chunk by chunk into ``sink``; its quality rows.

    ``distance`` (drive distance, m) is written; the car is placed on the profile ``x``,
    ``left``, ``right`` (m) at ``road_distance`` (m, on the profile's axis; default
    ``distance``). ``ids`` (n,) is each sample's section id; ``vehicle_label`` fills the
    ``vehicle`` column (nominal, identified); ``work``: one
    :class:`~pipeline.vehicle.tyre.ProfileWork` for every combination on the same profile
    arrays. Memory: one chunk of :func:`iter_matched`, not the drive.
    """
    airborne = np.empty((time.size, len(schema.WHEELS)), dtype=bool)
    outside = np.empty(time.size, dtype=bool)
    on_road = distance if road_distance is None else road_distance
    labels = {schema.MODEL: model, schema.TYRE_MODEL: tyre_model, schema.VEHICLE: vehicle_label}
    constant: dict = {}  # the label columns, made once and sliced per chunk (the same frames)
    for chunk in iter_matched(vehicle, model, tyre_model, time, on_road, x, left, right, work=work):
        rows = slice(chunk.start, chunk.stop)
        size = chunk.stop - chunk.start
        if not constant or len(constant[schema.MODEL]) < size:
            index = pd.RangeIndex(max(size, CHUNK_SAMPLES + 1))
            constant = {k: pd.Series(v, index=index).array for k, v in labels.items()}
        part = {
            schema.TIME: time[rows],
            schema.DISTANCE: distance[rows],
            schema.SECTION_ID: ids[rows],
        }
        part |= {k: v[:size] for k, v in constant.items()}
        for k, wheel in enumerate(schema.WHEELS):
            part[schema.load(wheel)] = chunk.load_N[:, k]
            part[f"{wheel}_airborne"] = chunk.airborne[:, k]
        sink.write(pd.DataFrame(part, columns=simulated_columns()))
        airborne[rows], outside[rows] = chunk.airborne, chunk.outside_profile
    # the nominal car's checks keep their names; the identified car's say which car
    label = "" if vehicle_label == schema.NOMINAL_VEHICLE else f"{vehicle_label} "
    rows = [
        quality_row(
            STAGE,
            f"airborne {label}{model}/{tyre_model}",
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
            f"beyond profile {label}{model}/{tyre_model}",
            "profile",
            outside,
            "flagged",
            "a wheel beyond the profile ends (end heights held)",
        )
    )
    return rows
