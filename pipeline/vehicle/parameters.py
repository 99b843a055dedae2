"""Vehicle parameters: masses, inertias, geometry, suspension and tyres, in SI units.

File format
-----------
A vehicle is described by one YAML file ``raw/vehicles/<vehicle_id>.yaml``; units are in the key
names and the values of an axle apply to each of its two wheels::

    vehicle_id: sample-sedan                  # required, text
    description: Compact sedan                # optional, text
    sprung_mass_kg: 1250.0                    # body mass (everything above the springs), > 0
    roll_inertia_kg_m2: 480.0                 # body inertia about the longitudinal axis, > 0
    pitch_inertia_kg_m2: 1900.0               # body inertia about the lateral axis, > 0
    cg_to_front_axle_m: 1.05                  # longitudinal distance CG - front axle, > 0
    cg_to_rear_axle_m: 1.55                   # longitudinal distance CG - rear axle, > 0
    axles:
      front:                                  # both axles "front" and "rear" are required
        half_track_m: 0.76                    # lateral distance centre line - wheel, > 0
        unsprung_mass_kg: 40.0                # one wheel, > 0
        suspension_stiffness_N_per_m: 26000.0 # one corner, at the wheel, > 0
        suspension_damping_Ns_per_m: 1900.0   # one corner, at the wheel, >= 0
        tyre_stiffness_N_per_m: 230000.0      # radial, > 0
        tyre_damping_Ns_per_m: 60.0           # radial, >= 0 (0 is common)
        tyre_radius_m: 0.315                  # unloaded radius, > 0
        tyre_width_m: 0.205                   # tread width, > 0
      rear: {...same keys...}

Every numeric key is required; unknown keys are rejected. The body's centre of gravity lies on
the vehicle's centre line.

Derived quantities: wheelbase ``a + b``; static wheel load per wheel
``F_front = m g b / (2 (a + b)) + m_u,front g`` and ``F_rear = m g a / (2 (a + b)) + m_u,rear g``
(sprung weight split by the CG position, plus the unsprung weight); total weight.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from pipeline.errors import InputError
from pipeline.schema import GRAVITY_MPS2, WHEELS

AXLES: tuple[str, ...] = ("front", "rear")

#: Keys whose value may be zero (dampers); every other numeric key must be positive.
_MAY_BE_ZERO: frozenset[str] = frozenset({"suspension_damping_Ns_per_m", "tyre_damping_Ns_per_m"})


@dataclass(frozen=True)
class AxleParameters:
    """Per-wheel parameters of one axle (both wheels alike), SI units."""

    half_track_m: float
    unsprung_mass_kg: float
    suspension_stiffness_N_per_m: float
    suspension_damping_Ns_per_m: float
    tyre_stiffness_N_per_m: float
    tyre_damping_Ns_per_m: float
    tyre_radius_m: float
    tyre_width_m: float

    @classmethod
    def from_mapping(cls, data: Any, source: str, where: str) -> AxleParameters:
        """Validate one axle mapping (``where`` is its key path, e.g. ``"axles.front"``)."""
        values = _numbers(data, cls, source, where)
        return cls(**values)


@dataclass(frozen=True)
class VehicleParameters:
    """Parameters of a two-axle vehicle with four wheels, SI units (see module docstring)."""

    vehicle_id: str
    sprung_mass_kg: float
    roll_inertia_kg_m2: float
    pitch_inertia_kg_m2: float
    cg_to_front_axle_m: float
    cg_to_rear_axle_m: float
    front: AxleParameters
    rear: AxleParameters
    description: str = ""

    @classmethod
    def from_mapping(cls, data: Any, source: str) -> VehicleParameters:
        """Build and validate from a parsed YAML mapping.

        Parameters
        ----------
        data : mapping
            The parsed file (see the module docstring for the keys).
        source : str
            The file name, used in error messages.

        Raises
        ------
        InputError
            On a missing or unknown key, a value that is not a finite number, a non-positive
            mass, inertia, stiffness or length, or a negative damping.
        """
        if not isinstance(data, Mapping):
            raise InputError(source, "", "a mapping of vehicle parameters", type(data).__name__)
        scalar_names = [
            f.name
            for f in fields(cls)
            if f.name not in ("vehicle_id", "description", "front", "rear")
        ]
        allowed = {"vehicle_id", "description", "axles", *scalar_names}
        _reject_unknown(data, allowed, source, "")
        for key in ("vehicle_id", *scalar_names, "axles"):
            if key not in data:
                raise InputError(source, f"key {key}", "this key to be present", "nothing")
        vehicle_id = data["vehicle_id"]
        if not isinstance(vehicle_id, str) or not vehicle_id:
            raise InputError(source, "key vehicle_id", "a non-empty text", repr(vehicle_id))
        description = data.get("description", "")
        if description is None:
            description = ""
        if not isinstance(description, str):
            raise InputError(source, "key description", "a text", repr(description))
        scalars = {
            name: _number(data[name], name, source, name, may_be_zero=False)
            for name in scalar_names
        }
        axles = data["axles"]
        if not isinstance(axles, Mapping):
            raise InputError(source, "key axles", "a mapping with front and rear", repr(axles))
        _reject_unknown(axles, set(AXLES), source, "axles.")
        for axle in AXLES:
            if axle not in axles:
                raise InputError(source, f"key axles.{axle}", "this key to be present", "nothing")
        front = AxleParameters.from_mapping(axles["front"], source, "axles.front")
        rear = AxleParameters.from_mapping(axles["rear"], source, "axles.rear")
        return cls(
            vehicle_id=vehicle_id, description=description, front=front, rear=rear, **scalars
        )

    # ------------------------------------------------------------------ derived quantities
    @property
    def wheelbase_m(self) -> float:
        """Distance front axle - rear axle, m."""
        return self.cg_to_front_axle_m + self.cg_to_rear_axle_m

    @property
    def total_mass_kg(self) -> float:
        """Sprung plus four unsprung masses, kg."""
        return self.sprung_mass_kg + 2.0 * (
            self.front.unsprung_mass_kg + self.rear.unsprung_mass_kg
        )

    @property
    def total_weight_N(self) -> float:
        """Total weight, N."""
        return self.total_mass_kg * GRAVITY_MPS2

    def axle(self, name: str) -> AxleParameters:
        """Parameters of axle ``"front"`` or ``"rear"``."""
        if name == "front":
            return self.front
        if name == "rear":
            return self.rear
        raise ValueError(f"axle must be 'front' or 'rear', not {name!r}")

    def wheel_axle(self, wheel: str) -> AxleParameters:
        """Axle parameters of wheel ``FL``, ``FR``, ``RL`` or ``RR``."""
        return self.front if wheel.startswith("F") else self.rear

    def sprung_mass_share_kg(self, axle: str) -> float:
        """Sprung mass carried by ONE wheel of ``axle`` at rest, kg (CG on the centre line)."""
        lever = self.cg_to_rear_axle_m if axle == "front" else self.cg_to_front_axle_m
        if axle not in AXLES:
            raise ValueError(f"axle must be 'front' or 'rear', not {axle!r}")
        return 0.5 * self.sprung_mass_kg * lever / self.wheelbase_m

    @property
    def static_wheel_load_N(self) -> np.ndarray:
        """Static load of each wheel in WHEELS order (FL FR RL RR), N, shape (4,)."""
        loads = []
        for wheel in WHEELS:
            axle = "front" if wheel.startswith("F") else "rear"
            mass = self.sprung_mass_share_kg(axle) + self.axle(axle).unsprung_mass_kg
            loads.append(mass * GRAVITY_MPS2)
        return np.array(loads)

    # ------------------------------------------------------------------ variants
    def perturbed(
        self, rng: np.random.Generator, relative_sd: float, include_geometry: bool = False
    ) -> VehicleParameters:
        """A "truth" vehicle: each mass, inertia, stiffness and damping times exp(N(0, sd)).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of randomness (the result is reproducible for a seeded generator).
        relative_sd : float
            Standard deviation of the log of each factor (about the relative standard
            deviation for small values), >= 0.
        include_geometry : bool
            Also move the CG along the wheelbase (the wheelbase itself is kept) and perturb the
            half tracks; tyre radius and width are never changed.

        Returns
        -------
        VehicleParameters
            A new instance; zero dampings stay zero.
        """
        if relative_sd < 0 or not math.isfinite(relative_sd):
            raise ValueError("relative_sd must be finite and >= 0")

        def factor() -> float:
            return float(np.exp(rng.normal(0.0, relative_sd)))

        axle_keys = (
            "unsprung_mass_kg",
            "suspension_stiffness_N_per_m",
            "suspension_damping_Ns_per_m",
            "tyre_stiffness_N_per_m",
            "tyre_damping_Ns_per_m",
        )
        new_axles = {}
        for name in AXLES:
            axle = self.axle(name)
            changes = {key: getattr(axle, key) * factor() for key in axle_keys}
            if include_geometry:
                changes["half_track_m"] = axle.half_track_m * factor()
            new_axles[name] = replace(axle, **changes)
        changes = {
            key: getattr(self, key) * factor()
            for key in ("sprung_mass_kg", "roll_inertia_kg_m2", "pitch_inertia_kg_m2")
        }
        if include_geometry:
            a = self.cg_to_front_axle_m * factor()
            a = min(max(a, 0.05 * self.wheelbase_m), 0.95 * self.wheelbase_m)
            changes["cg_to_front_axle_m"] = a
            changes["cg_to_rear_axle_m"] = self.wheelbase_m - a
        return replace(self, front=new_axles["front"], rear=new_axles["rear"], **changes)


#: The numeric keys of a vehicle file, in the file's order: top level, and per axle.
BODY_KEYS: tuple[str, ...] = tuple(f.name for f in fields(VehicleParameters) if f.type == "float")
AXLE_KEYS: tuple[str, ...] = tuple(f.name for f in fields(AxleParameters))


def _reject_unknown(data: Mapping, allowed: set[str], source: str, prefix: str) -> None:
    for key in data:
        if key not in allowed:
            raise InputError(
                source, f"key {prefix}{key}", f"one of {', '.join(sorted(allowed))}", "unknown key"
            )


def _number(value: Any, name: str, source: str, where: str, may_be_zero: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(source, f"key {where}", "a number", repr(value))
    number = float(value)
    if not math.isfinite(number):
        raise InputError(source, f"key {where}", "a finite number", repr(value))
    if may_be_zero and number < 0:
        raise InputError(source, f"key {where}", "a value >= 0", repr(value))
    if not may_be_zero and number <= 0:
        raise InputError(source, f"key {where}", "a value > 0", repr(value))
    return number


def _numbers(data: Any, cls: type, source: str, where: str) -> dict[str, float]:
    if not isinstance(data, Mapping):
        raise InputError(source, f"key {where}", "a mapping of axle parameters", repr(data))
    names = [f.name for f in fields(cls)]
    _reject_unknown(data, set(names), source, f"{where}.")
    values = {}
    for name in names:
        if name not in data:
            raise InputError(source, f"key {where}.{name}", "this key to be present", "nothing")
        values[name] = _number(
            data[name], name, source, f"{where}.{name}", may_be_zero=name in _MAY_BE_ZERO
        )
    return values
