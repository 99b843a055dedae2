"""Static identification from the standstills: wheel loads, total mass, CG along and across.

At rest each wheel carries its share of the weight. The static load of a wheel is the mean of
its load over the first standstill run (speed below ``standstill_speed_mps`` for at least 1 s):
the car set down on its wheels before the drive, where the loads stage anchors the gauges'
drift. A later standstill follows braking, which leaves a gauge with hysteresis on one branch
or the other (the front gauges coming down an unloading branch, the rear ones up a loading
branch): on the synthetic chain its loads are off by up to 47 N (1.3-1.9 %) where the first
standstill's are within 3 N, so averaging the two put the static wheel loads 0.7-1.1 % off.
The later standstills enter the uncertainty only: it combines the disagreement between the
standstills with the calibration's own per-sample uncertainty, which does not average out
(the same gauge curve at every sample)::

    u^2 = (sd of the standstill means)^2 / n_runs + mean(load_sd at rest)^2

Totals: ``M = sum F / g``; the axle loads ``F_f = F_FL + F_FR``, ``F_r = F_RL + F_RR``; the
share on the left wheels ``(F_FL + F_RL) / sum F``, which puts the CG ``(share - 1/2) * track``
left of the centre line (reported; the vehicle file has no lateral CG key).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pipeline.calibration.wheel_loads import standstill_mask
from pipeline.errors import InputError
from pipeline.identification.model import set_values
from pipeline.schema import GRAVITY_MPS2, STANDSTILL_SPEED_MPS, WHEELS
from pipeline.vehicle.parameters import VehicleParameters


@dataclass(frozen=True)
class StaticLoads:
    """Static wheel loads and what follows from them (SI units, WHEELS order)."""

    wheel_load_N: np.ndarray  # (4,)
    wheel_load_sd_N: np.ndarray  # (4,)
    n_runs: int
    n_samples: int
    runs: tuple[tuple[int, int], ...] = ()  # (start, stop) rows of each standstill
    run_load_N: np.ndarray | None = None  # (runs, 4) mean load per standstill
    warp_correction_N: np.ndarray | None = None  # (4,) removed by :func:`warp_free_loads`
    calibration_sd_N: np.ndarray | None = None  # (4,) the calibration's share of the sd

    @property
    def total_mass_kg(self) -> float:
        return float(self.wheel_load_N.sum() / GRAVITY_MPS2)

    @property
    def total_mass_sd_kg(self) -> float:
        return float(np.sqrt(np.sum(self.wheel_load_sd_N**2)) / GRAVITY_MPS2)

    @property
    def front_axle_N(self) -> float:
        return float(self.wheel_load_N[0] + self.wheel_load_N[1])

    @property
    def rear_axle_N(self) -> float:
        return float(self.wheel_load_N[2] + self.wheel_load_N[3])

    @property
    def left_fraction(self) -> float:
        """Share of the weight on the left wheels (FL + RL)."""
        return float((self.wheel_load_N[0] + self.wheel_load_N[2]) / self.wheel_load_N.sum())

    @property
    def left_fraction_sd(self) -> float:
        total = self.wheel_load_N.sum()
        left = self.left_fraction
        # d(share)/dF: (1 - share)/total for a left wheel, -share/total for a right one
        grad = np.array([1 - left, -left, 1 - left, -left]) / total
        return float(np.sqrt(np.sum((grad * self.wheel_load_sd_N) ** 2)))


def static_loads(
    time_s: np.ndarray,
    speed_mps: np.ndarray,
    load_N: np.ndarray,
    load_sd_N: np.ndarray | None = None,
    standstill_speed_mps: float = STANDSTILL_SPEED_MPS,
    source: str = "smoothed loads",
) -> StaticLoads:
    """Static wheel loads from the standstills of a drive.

    Parameters
    ----------
    time_s, speed_mps : ndarray, shape (n,)
    load_N : ndarray, shape (n, 4)
        Wheel loads (WHEELS order), N; non-finite samples are skipped.
    load_sd_N : ndarray, shape (n, 4), optional
        Their standard uncertainty (the calibration's), N.
    standstill_speed_mps : float

    Raises
    ------
    InputError
        When the drive has no standstill of at least 1 s, or a load at rest is not positive.
    """
    rest = standstill_mask(time_s, speed_mps, speed_limit_mps=standstill_speed_mps)
    if not rest.any():
        raise InputError(
            source,
            "speed_mps",
            f"a standstill (speed below {standstill_speed_mps:g} m/s for 1 s) to weigh the car",
            "none",
            "record the drive from rest to rest",
        )
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rest.astype(np.int8), [0]])))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    means = np.array([np.nanmean(load_N[a:b], axis=0) for a, b in runs])  # (runs, 4)
    value = means[0].copy()  # the first standstill (see the module docstring)
    for k, wheel in enumerate(WHEELS):
        if not np.isfinite(value[k]) or value[k] <= 0:
            raise InputError(
                source,
                f"{wheel}_load_N",
                "a positive static load at the standstills",
                f"{value[k]:.1f} N",
                "check the gauge's sign and calibration",
            )
    n_runs = len(runs)
    spread = means.std(axis=0, ddof=1) if n_runs > 1 else np.zeros(4)
    calibration = np.zeros(4)
    if load_sd_N is not None:
        calibration = np.array(
            [np.nanmean(load_sd_N[rest, k]) for k in range(load_N.shape[1])], dtype=float
        )
        calibration = np.where(np.isfinite(calibration), calibration, 0.0)
    sd = np.sqrt(spread**2 / max(n_runs, 1) + calibration**2)
    return StaticLoads(
        value,
        sd,
        n_runs,
        int(rest.sum()),
        tuple((int(a), int(b)) for a, b in runs),
        means,
        calibration_sd_N=calibration,
    )


def warp_directions(vehicle: VehicleParameters) -> tuple[np.ndarray, np.ndarray]:
    """Static load patterns of ``vehicle``'s 7-DOF model, WHEELS order, shape (4,) each.

    ``warp``: the loads a unit diagonal road warp (heights ``(+1, -1, -1, +1)`` m under the
    wheels) moves; ``roll``: those a unit roll moment on the body (a lateral CG offset) moves,
    N per N m. Both from the static equilibrium ``K q = f`` of the model (tyre force
    ``k_t (w - z_u)``). The warp pattern carries no net force and no pitch or roll moment,
    so it is the one load pattern the three equilibrium conditions do not fix.
    """
    from pipeline.vehicle.full_car import full_car_model

    model = full_car_model(vehicle)
    k = model.stiffness_matrix()
    kt = np.asarray(model.tyre_stiffness_N_per_m, dtype=float)
    nb = model.n_body
    w = np.array([1.0, -1.0, -1.0, 1.0])
    force = np.zeros(k.shape[0])
    force[nb:] = kt * w
    warp = kt * (w - np.linalg.solve(k, force)[nb:])
    moment = np.zeros(k.shape[0])
    moment[1] = 1.0  # the roll degree of freedom (full_car: heave, roll, pitch)
    roll = -kt * np.linalg.solve(k, moment)[nb:]
    return warp, roll


#: Relative uncertainty of the front wheel rates against the rear ones in the roll stiffness
#: split of :func:`warp_free_loads` (the identified stiffnesses' intervals are 1-2 %; the
#: 7-DOF model has no anti-roll bar, whose share of the roll stiffness it cannot see).
ROLL_SPLIT_SD = 0.05


def warp_free_loads(static: StaticLoads, vehicle: VehicleParameters) -> StaticLoads:
    """The static loads the car would have on a flat road, without the road under it.

    A four-wheeled car standing on an uneven road is warped: heights under the wheels that no
    plane contains move load along the diagonal pattern ``u`` (:func:`warp_directions`).
    The total, the front/rear and the left/right moment balances are warp-free; on a flat road
    the fourth, diagonal, component follows from the springs: the per-axle symmetric loads
    ``(1, 1, 0, 0)``, ``(0, 0, 1, 1)`` and the roll-moment pattern ``r`` of the car (its lateral
    CG offset shared by the axles' roll stiffnesses). Each standstill's mean loads
    ``m = s_f (1,1,0,0) + s_r (0,0,1,1) + l r + c u`` are solved for ``c`` and ``c u``
    removed: ``F_flat = P m`` with ``P = I - u e_4^T B^-1``, ``B = [(1,1,0,0), (0,0,1,1), r,
    u]``. Needs no road heights (an on-car record does not reach under the car at the first
    stop), and only the car's roll stiffness split, which matters in proportion to the
    lateral offset (none on a car loaded on its centre line).

    The static loads are the first standstill's (see the module docstring); their standard
    uncertainty, as in :func:`static_loads`, from the warp-free standstills' spread and the
    calibration's per-wheel uncertainty, both through ``P``, and the roll stiffness split
    (the change of ``F_flat`` when the front wheel rates are :data:`ROLL_SPLIT_SD` higher).
    """
    if static.run_load_N is None or not len(static.runs):
        return static

    def projection(car: VehicleParameters) -> np.ndarray:
        warp, roll = warp_directions(car)
        basis = np.column_stack([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0], roll, warp])
        return np.eye(4) - np.outer(warp, np.linalg.inv(basis)[3])

    p = projection(vehicle)
    flat = static.run_load_N @ p.T  # (runs, 4)
    value = flat[0].copy()
    n_runs = len(static.runs)
    spread = flat.std(axis=0, ddof=1) if n_runs > 1 else np.zeros(4)
    calibration = (
        np.zeros(4) if static.calibration_sd_N is None else np.asarray(static.calibration_sd_N)
    )
    calibration_var = np.diag(p @ np.diag(calibration**2) @ p.T)
    # the roll stiffness split: front wheel rates ROLL_SPLIT_SD off
    f = 1.0 + ROLL_SPLIT_SD
    other = set_values(
        vehicle,
        {
            f"axles.front.{key}": f * getattr(vehicle.front, key)
            for key in ("suspension_stiffness_N_per_m", "tyre_stiffness_N_per_m")
        },
    )
    split = projection(other) @ static.run_load_N[0] - value
    sd = np.sqrt(spread**2 / n_runs + calibration_var + split**2)
    return replace(
        static,
        wheel_load_N=value,
        wheel_load_sd_N=sd,
        run_load_N=flat,
        warp_correction_N=static.wheel_load_N - value,
    )
