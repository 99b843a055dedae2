r"""The identified quantities and the linear 7-DOF model they define.

Dynamic parameters (estimated as log ratios to their file values, so they stay positive and
are of one scale): per axle the suspension stiffness and damping, the tyre stiffness and
damping and the unsprung mass, plus the roll and pitch inertia of the body. The sprung mass
and the CG position are not free: the standstills give the static axle loads ``F_f, F_r``
(both wheels) and with the unsprung masses ``m_u`` they fix::

    m_s = (F_f + F_r) / g - 2 (m_u,f + m_u,r)
    a = L (F_r / g - 2 m_u,r) / m_s,   b = L - a          (L: the file's wheelbase)

The model is :func:`pipeline.vehicle.full_car.full_car_model` of that vehicle (all wheels in
contact). Its road-to-load frequency response, ``F(w) = H(w) W(w)`` with ``W`` the effective
road heights of the four wheels, follows from the state space ``x' = A x + B_w w + B_r w'``,
``F = C x + D_w w + D_r w'`` (:meth:`LinearVehicleModel.state_space`, ``force_output``) in
the modal form ``H(w) = C V diag(1 / (i w - lambda)) V^-1 (B_w + i w B_r) + D_w + i w D_r``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pipeline.schema import GRAVITY_MPS2
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.parameters import AXLES, VehicleParameters

#: Per-axle keys of the vehicle file that the dynamic fit can estimate.
AXLE_KEYS: tuple[str, ...] = (
    "suspension_stiffness_N_per_m",
    "suspension_damping_Ns_per_m",
    "tyre_stiffness_N_per_m",
    "tyre_damping_Ns_per_m",
    "unsprung_mass_kg",
)
#: Body keys the dynamic fit can estimate.
BODY_KEYS: tuple[str, ...] = ("roll_inertia_kg_m2", "pitch_inertia_kg_m2")
#: Every dynamic parameter, as a key path of the vehicle file.
DYNAMIC_NAMES: tuple[str, ...] = (
    *(f"axles.{axle}.{key}" for axle in AXLES for key in AXLE_KEYS),
    *BODY_KEYS,
)


def get_value(vehicle: VehicleParameters, name: str) -> float:
    """The value of key path ``name`` (``"axles.front.tyre_stiffness_N_per_m"``) in SI units."""
    parts = name.split(".")
    if parts[0] == "axles":
        return float(getattr(vehicle.axle(parts[1]), parts[2]))
    return float(getattr(vehicle, name))


def set_values(vehicle: VehicleParameters, values: dict[str, float]) -> VehicleParameters:
    """A copy of ``vehicle`` with the key paths of ``values`` replaced."""
    axles = {axle: vehicle.axle(axle) for axle in AXLES}
    body = {}
    for name, value in values.items():
        parts = name.split(".")
        if parts[0] == "axles":
            axles[parts[1]] = replace(axles[parts[1]], **{parts[2]: float(value)})
        else:
            body[name] = float(value)
    return replace(vehicle, front=axles["front"], rear=axles["rear"], **body)


@dataclass(frozen=True)
class StaticAxleLoads:
    """Static loads of both wheels of each axle, N."""

    front_N: float
    rear_N: float


def with_static_loads(vehicle: VehicleParameters, axle_loads: StaticAxleLoads) -> VehicleParameters:
    """``vehicle`` with the sprung mass and CG position that carry ``axle_loads`` (wheelbase and
    unsprung masses kept; see the module docstring).

    Raises
    ------
    ValueError
        When the loads leave no positive sprung mass on an axle (a sign or unit slip).
    """
    g = GRAVITY_MPS2
    sprung_front = axle_loads.front_N / g - 2.0 * vehicle.front.unsprung_mass_kg
    sprung_rear = axle_loads.rear_N / g - 2.0 * vehicle.rear.unsprung_mass_kg
    if sprung_front <= 0 or sprung_rear <= 0:
        raise ValueError(
            f"static axle loads {axle_loads.front_N:.0f} / {axle_loads.rear_N:.0f} N leave no "
            "sprung mass on an axle"
        )
    mass = sprung_front + sprung_rear
    wheelbase = vehicle.wheelbase_m
    a = wheelbase * sprung_rear / mass
    return replace(
        vehicle, sprung_mass_kg=mass, cg_to_front_axle_m=a, cg_to_rear_axle_m=wheelbase - a
    )


@dataclass(frozen=True)
class ParameterSpace:
    """Free parameters as log ratios ``theta = log(p / p_file)`` to a reference vehicle.

    Attributes
    ----------
    reference : VehicleParameters
        The file vehicle with the identified static mass and CG (the values at ``theta = 0``).
    axle_loads : StaticAxleLoads
        Kept fixed: a change of unsprung mass moves the sprung mass, not the static loads.
    free : tuple of str
        The key paths being estimated (a subset of :data:`DYNAMIC_NAMES`).
    fixed : dict
        Key paths held at a given value (SI), e.g. not identifiable ones at their file value.
    """

    reference: VehicleParameters
    axle_loads: StaticAxleLoads
    free: tuple[str, ...]
    fixed: dict[str, float]

    def values(self, theta: np.ndarray) -> dict[str, float]:
        """SI values of the free parameters at ``theta``."""
        return {
            name: get_value(self.reference, name) * float(np.exp(t))
            for name, t in zip(self.free, theta, strict=True)
        }

    def vehicle(self, theta: np.ndarray) -> VehicleParameters:
        """The vehicle at ``theta`` (sprung mass and CG re-derived from the static loads)."""
        values = {**self.fixed, **self.values(theta)}
        return with_static_loads(set_values(self.reference, values), self.axle_loads)


def _modal_parts(vehicle: VehicleParameters):
    model = full_car_model(vehicle)
    a, b = model.state_space()
    cf, df = model.force_output()
    nw = model.n_wheels
    lam, v = np.linalg.eig(a)
    v_inv = np.linalg.inv(v)
    return lam, cf @ v, v_inv @ b[:, :nw], v_inv @ b[:, nw : 2 * nw], df[:, :nw], df[:, nw:-1]


def predicted_load(
    vehicle: VehicleParameters, frequency_hz: np.ndarray, road: np.ndarray
) -> np.ndarray:
    """``H(f) W(f)`` for road spectra ``road`` (nf, 4): the load spectra (nf, 4), without
    forming ``H`` (``O(nf n)`` per call; see :func:`frequency_response`)."""
    lam, p, q0, q1, d0, d1 = _modal_parts(vehicle)
    iw = 2j * np.pi * np.asarray(frequency_hz, dtype=float)[:, None]
    modal = (road @ q0.T + iw * (road @ q1.T)) / (iw - lam[None, :])  # (nf, n)
    return modal @ p.T + road @ d0.T + iw * (road @ d1.T)


def frequency_response(vehicle: VehicleParameters, frequency_hz: np.ndarray) -> np.ndarray:
    """Road-to-load frequency response of the 7-DOF model, shape (nf, 4, 4).

    ``H[f, i, j]``: complex amplitude of the dynamic load of wheel ``i`` (N) per unit complex
    amplitude of the effective road height under wheel ``j`` (m), at ``frequency_hz[f]`` (Hz);
    WHEELS order. The tyre damping's rate input is ``i w`` times the height (exact, where the
    time stepping uses finite differences).
    """
    model = full_car_model(vehicle)
    a, b = model.state_space()
    cf, df = model.force_output()
    nw = model.n_wheels
    lam, v = np.linalg.eig(a)
    v_inv = np.linalg.inv(v)
    p = cf @ v  # (4, n)
    q0 = v_inv @ b[:, :nw]  # (n, 4)
    q1 = v_inv @ b[:, nw : 2 * nw]
    omega = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
    iw = 1j * omega
    g = 1.0 / (iw[:, None] - lam[None, :])  # (nf, n)
    pg = g[:, None, :] * p[None, :, :]  # (nf, 4, n)
    h = pg @ q0 + iw[:, None, None] * (pg @ q1)
    h += df[:, :nw][None] + iw[:, None, None] * df[:, nw : 2 * nw][None]
    return h
