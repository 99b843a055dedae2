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

from dataclasses import dataclass

import numpy as np

from pipeline.calibration.wheel_loads import standstill_mask
from pipeline.errors import InputError
from pipeline.schema import GRAVITY_MPS2, STANDSTILL_SPEED_MPS, WHEELS


@dataclass(frozen=True)
class StaticLoads:
    """Static wheel loads and what follows from them (SI units, WHEELS order)."""

    wheel_load_N: np.ndarray  # (4,)
    wheel_load_sd_N: np.ndarray  # (4,)
    n_runs: int
    n_samples: int
    runs: tuple[tuple[int, int], ...] = ()  # (start, stop) rows of each standstill
    run_load_N: np.ndarray | None = None  # (runs, 4) mean load per standstill
    warp_correction_N: np.ndarray | None = None  # (4,) removed by :func:`flat_road_loads`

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
        value, sd, n_runs, int(rest.sum()), tuple((int(a), int(b)) for a, b in runs), means
    )


def flat_road_loads(
    static: StaticLoads,
    static_gain: np.ndarray,
    run_height_m: np.ndarray,
    usable: np.ndarray | None = None,
    unknown_warp_sd_N: np.ndarray | None = None,
) -> StaticLoads:
    """The static loads the car would have on a flat road.

    A four-wheeled car standing on an uneven road is warped: the road heights under the wheels
    that no plane contains move load diagonally (``F = F_flat + H(0) w``, ``H(0)`` the static
    road-to-load gain of the model, which is blind to heave, pitch and roll of the road plane).
    The vehicle file's static loads are those of a flat road, so the warp at each standstill is
    removed; the static loads are the first standstill's (see the module docstring).

    Parameters
    ----------
    static : StaticLoads
    static_gain : ndarray, shape (4, 4)
        ``H(0)``, N/m.
    run_height_m : ndarray, shape (runs, 4)
        Mean effective road height under each wheel at each standstill, m.
    usable : ndarray of bool, shape (runs,), optional
        Standstills whose road heights are all measured (an on-car height record does not
        reach under the rear wheels at the start); the warp of the others is not removed
        (default: all are usable).
    unknown_warp_sd_N : ndarray, shape (4,), optional
        The spread of the warp over the measured road (the car placed along it): where the
        first standstill's warp is not removed, it is an unknown of that size, added to the
        static loads' standard uncertainty in quadrature.
    """
    if static.run_load_N is None or not len(static.runs):
        return static
    warp = run_height_m @ np.asarray(static_gain, dtype=float).T  # (runs, 4)
    if usable is not None:
        warp = warp * np.asarray(usable, dtype=float)[:, None]
    flat = static.run_load_N - warp
    value = flat[0].copy()
    correction = static.wheel_load_N - value
    sd = np.asarray(static.wheel_load_sd_N, dtype=float)
    if unknown_warp_sd_N is not None and usable is not None and not bool(usable[0]):
        sd = np.hypot(sd, np.asarray(unknown_warp_sd_N, dtype=float))
    return StaticLoads(
        value,
        sd,
        static.n_runs,
        static.n_samples,
        static.runs,
        flat,
        correction,
    )
