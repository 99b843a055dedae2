"""Synthetic speed plans like the reference drive: steady sections, accelerations, a stop.

The plan is a list of phases, each a target speed held until a planned distance. The car starts
from rest, accelerates at ``acceleration_mps2`` to each new target at the start of its phase
(with the jerk limited by a smooth blend), holds it with a small slow driver fluctuation, and
after the last phase brakes at ``deceleration_mps2`` to stop exactly at the planned end.

Kinematics are integrated on a fine time grid (``dt = 0.01 s``) with the trapezoidal rule, the
same rule the pipeline uses, so that the planned distances are met to well below a millimetre
before fluctuation is added.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.units import KMH_PER_MPS


@dataclass(frozen=True)
class SpeedPlan:
    """Target speeds and where each one ends.

    Parameters
    ----------
    speeds_mps : tuple of float
        Target speed of each phase, in m/s.
    phase_end_m : tuple of float
        Distance at which each phase ends, in m, increasing. The car stops at the last one.
    acceleration_mps2, deceleration_mps2 : float
        Magnitudes of the acceleration between phases and of the final braking, in m/s^2.
    fluctuation_mps : float
        Standard deviation of the slow driver fluctuation around a held speed, in m/s.
    """

    speeds_mps: tuple[float, ...]
    phase_end_m: tuple[float, ...]
    acceleration_mps2: float = 1.2
    deceleration_mps2: float = 1.5
    fluctuation_mps: float = 0.15


def reference_plan(
    section_length_m: float = 2000.0,
    speeds_kmh: tuple[float, ...] = (40.0, 60.0, 80.0, 100.0),
    stop_section: bool = True,
) -> SpeedPlan:
    """The reference drive: one section per speed, then a section that ends in a stop.

    With the defaults: 2000 m each at 40, 60, 80 and 100 km/h, then 100 km/h braking to a stop
    at 10 000 m.
    """
    speeds = tuple(v / KMH_PER_MPS for v in speeds_kmh)
    ends = tuple(section_length_m * (i + 1) for i in range(len(speeds)))
    if stop_section:
        speeds = (*speeds, speeds[-1])
        ends = (*ends, section_length_m * (len(ends) + 1))
    return SpeedPlan(speeds_mps=speeds, phase_end_m=ends)


@dataclass(frozen=True)
class SpeedTrace:
    """A planned drive: time, true speed and true distance on a fine regular grid."""

    time_s: np.ndarray
    speed_mps: np.ndarray
    distance_m: np.ndarray
    phase_start_s: np.ndarray


def integrate_plan(plan: SpeedPlan, rng: np.random.Generator, dt_s: float = 0.01) -> SpeedTrace:
    """Drive the plan; return the true speed and distance on a regular grid of ``dt_s``.

    Returns
    -------
    SpeedTrace
        Arrays of shape (n,), starting and ending at rest.
    """
    ends = np.asarray(plan.phase_end_m, dtype=float)
    total = float(ends[-1])
    a_acc, a_dec = plan.acceleration_mps2, plan.deceleration_mps2
    speeds = [0.0]
    distance = [0.0]
    phase_start = [0.0]
    phase = 0
    v, x, t = 0.0, 0.0, 0.0
    braking = False
    while True:
        remaining = total - x
        braking = braking or remaining <= v * v / (2 * a_dec) + v * dt_s
        if braking:
            # the deceleration that stops exactly at the planned end (about a_dec)
            target_a = -v * v / (2 * remaining) if remaining > 0 else -a_dec
        else:
            target = plan.speeds_mps[phase]
            error = target - v
            # a smooth approach: acceleration tapers over the last 1 m/s (jerk-limited feel)
            target_a = np.clip(error / max(1.0, abs(error)) * a_acc, -a_dec, a_acc)
        v_new = max(v + target_a * dt_s, 0.0)
        if braking and (v_new <= 1e-3 or remaining <= 0.5 * (v + v_new) * dt_s):
            # the last step lands on the planned end exactly
            t += 2 * remaining / max(v, 1e-9)
            x = total
            speeds.append(0.0)
            distance.append(x)
            break
        x += 0.5 * (v + v_new) * dt_s
        v = v_new
        t += dt_s
        speeds.append(v)
        distance.append(x)
        if phase < len(ends) - 1 and x >= ends[phase]:
            phase += 1
            phase_start.append(t)
    n = len(speeds)
    time = np.arange(n) * dt_s
    time[-1] = t
    speed = np.asarray(speeds)
    if plan.fluctuation_mps > 0:
        speed = speed + _slow_fluctuation(rng, n, dt_s, plan.fluctuation_mps) * (speed > 2.0)
        speed = np.maximum(speed, 0.0)
        # re-integrate so that distance is consistent with the fluctuating speed
        distance_arr = np.concatenate(
            [[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(time))]
        )
    else:
        distance_arr = np.asarray(distance)
    return SpeedTrace(time, speed, distance_arr, np.asarray(phase_start))


def _slow_fluctuation(rng: np.random.Generator, n: int, dt_s: float, sd: float) -> np.ndarray:
    """Band-limited noise (periods of ~10-60 s) with standard deviation ``sd``."""
    white = rng.standard_normal(n)
    spectrum = np.fft.rfft(white)
    freq = np.fft.rfftfreq(n, dt_s)
    spectrum[(freq > 0.1) | (freq < 1 / 120)] = 0.0
    slow = np.fft.irfft(spectrum, n)
    scale = slow.std()
    return slow * (sd / scale) if scale > 0 else slow


def gps_speed(
    trace: SpeedTrace, rng: np.random.Generator, *, rate_hz: float = 10.0, noise_mps: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """A GPS-like speed record at its own rate: sampled, noisy, never negative.

    Returns
    -------
    time_s, speed_mps : ndarray, shape (m,)
    """
    time = np.arange(0.0, trace.time_s[-1] + 1e-12, 1.0 / rate_hz)
    speed = np.interp(time, trace.time_s, trace.speed_mps)
    speed = np.maximum(speed + noise_mps * rng.standard_normal(time.size) * (speed > 0), 0.0)
    return time, speed
