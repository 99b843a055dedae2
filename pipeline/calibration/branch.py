"""Which hysteresis branch a gauge is on during a drive, estimated from its own readings.

A gauge with hysteresis reads ``V = f(F) + gamma d`` with ``d = +1`` while the load rises
(loading branch) and ``d = -1`` while it falls (unloading branch), ``gamma = h/2``. Drive data
do not say ``d``. Inverting every reading on the mean branch (``d = 0``) leaves a square wave
``+-gamma / f'`` in quadrature with every load cycle, which a smoother keeps as extra
amplitude: its fundamental is ``(4/pi) gamma / f'`` whatever the cycle's size, so small cycles
grow most.

The branch is estimated in two steps.

1. **Relay on the load rate.** The rate ``dF/dt`` is the slope of a centred least-squares line
   over ``window_s`` of the load inverted on the branch estimated so far (the mean branch to
   start with). A rate beyond the dead band, ``dead_band_sd`` times the slope's own noise sd
   ``sigma_F / sqrt(sum (t_i - t_mean)^2)``, sets ``d = sign(rate)``; inside it the gauge
   stays on its branch (the last confident sign) until the load really reverses. Before the
   first confident move the branch is unknown: ``d = 0``, the mean branch (the reading of a
   static calibration at rest). Inside a dead-band run whose confident signs before and after
   differ, ``d`` follows the sign of the estimated rate. This is repeated
   (:data:`RELAY_PASSES`): a wrong branch shows up as a jump of ``2 gamma / f'`` in the
   inverted load towards the true branch, so each pass pulls the branch towards the truth.
   ``sigma_F`` is the calibration's residual sd through the curve's slope, or the reading
   noise at the first standstill where that is larger.
2. **Each switch placed where the readings jump.** A switch of branch is a step of
   ``2 gamma`` in the voltage at the sample where the load turns; the centred rate only
   brackets it. Moving a switch by ``o`` samples changes ``d`` on a block of ``|o|`` samples
   and the branch-corrected voltage ``W = V - gamma d`` there by ``s = -gamma Delta d``, which
   changes the roughness ``R = sum_k (W_{k-1} - 2 W_k + W_{k+1})^2`` by
   ``2 s sum_block (K^T K W) + c s^2`` (``K`` the second difference, ``K^T K W`` the fourth
   difference of ``W``; ``c = 6`` for one sample, 4 for a longer block). Each switch takes
   the move of at most ``reach = max(1, half window - 1)`` samples, never past its
   neighbours, that lowers ``R`` most; every other switch per half pass, so that the moved
   blocks never overlap, until no move lowers ``R`` (at most :data:`REFINE_PASSES`). A
   switch moved onto its neighbour removes both (a wiggle the relay made up). A branch back
   where it was 2 or 4 half passes before (a switch moved to and fro, seen on the one-hour
   drive) would repeat to the last pass: it is taken as it would be there, without the
   passes. The relay and the per-switch search are compiled loops
   (:mod:`pipeline.calibration.branch_kernel`), equal to the bit to the array code they
   replaced.

A gauge whose gap is below :data:`MIN_GAP_NOISE_SD` reading noise sds (a hysteresis term the
calibration found but the readings cannot show: 1.4 mV against 2.4 mV noise on a sample
gauge) is inverted on the mean branch, its gap in the uncertainty.

Where the data do not pin the branch down, the inverted load's uncertainty carries the full
half gap (:func:`pipeline.calibration.inverse.voltage_to_load`): before the first move; on
the :data:`SWITCH_SPREAD` readings either side of every switch (the gauge turned between
readings, and the moment is known to a sample or two only: on sample-expressway-b at 200 Hz,
with a switch every 6 samples, 3-8 % of the moving samples of FL and RL sit on the other
branch than the generator's, 80-90 % of them within that spread); and as far as ``reach``
either side of a switch whose placement beats a one-sample move by less than 3 noise sds of
the change (``2 |s| sigma_V sqrt(70)``; 70 is the fourth difference's sum of squared
weights). Elsewhere the branch is taken as known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.calibration.fit import CalibrationFit

#: Passes of rate -> relay -> inversion in step 1.
RELAY_PASSES = 4
#: Most passes of the switch placement in step 2 (each moves a switch by one sample).
REFINE_PASSES = 30
_SECOND = np.array([1.0, -2.0, 1.0])
_UNCERTAIN_SD = 3.0
#: Least branch gap, in reading noise sds, for the branch to be estimated (below it a switch is
#: no jump in the readings: the gauge is inverted on the mean branch, gap in the uncertainty).
MIN_GAP_NOISE_SD = 3.0
#: Readings either side of a switch marked uncertain.
SWITCH_SPREAD = 2
#: Periods (in half passes, even: the same parity) of the switch placement's cycles cut short.
_CYCLES = (2, 4)


@dataclass(frozen=True)
class Branch:
    """Estimated branch of one gauge over a drive.

    Attributes
    ----------
    direction : numpy.ndarray
        +1 loading, -1 unloading, 0 unknown (mean branch), float, shape (n,).
    uncertain : numpy.ndarray
        True where the branch is not known (before the first move, at a switch the readings
        do not place), bool, shape (n,).
    dead_band_N_per_s : float
        Dead band on the load rate, N/s.
    noise_sd_N : float
        Reading noise the dead band was set from, N.
    """

    direction: np.ndarray
    uncertain: np.ndarray
    dead_band_N_per_s: float
    noise_sd_N: float

    @property
    def switches(self) -> int:
        """Number of branch switches."""
        return int(np.count_nonzero(np.diff(self.direction)))


def branch_detectable(fit: CalibrationFit) -> bool:
    """Whether a gauge's branch gap stands out of its reading noise (:data:`MIN_GAP_NOISE_SD`)."""
    return bool(fit.hysteresis and abs(fit.hysteresis_V) >= MIN_GAP_NOISE_SD * fit.residual_sd_V)


def _filled(values: np.ndarray) -> np.ndarray:
    """NaNs bridged linearly (held at the ends); an all-NaN channel is zeros."""
    good = np.isfinite(values)
    if good.all():
        return values
    if not good.any():
        return np.zeros_like(values)
    index = np.arange(values.size)
    return np.interp(index, index[good], values[good])


def line_slope(values: np.ndarray, interval_s: float, half_width: int) -> tuple[np.ndarray, float]:
    """Slope of a centred least-squares straight line over ``2 half_width + 1`` samples.

    Returns
    -------
    slope : numpy.ndarray
        Per sample, unit of ``values`` per s, shape (n,); the ends take the nearest full
        window's slope.
    noise_factor : float
        ``1 / sqrt(sum (t_i - t_mean)^2)`` in 1/s: times the noise sd of one value, the noise
        sd of the slope.
    """
    k = np.arange(-half_width, half_width + 1, dtype=float)
    norm = float(np.sum(k**2))
    n = values.size
    if n < k.size:
        return np.zeros(n), 1.0 / (interval_s * np.sqrt(norm))
    inner = np.correlate(values, k / (norm * interval_s), mode="valid")
    slope = np.empty(n)
    slope[half_width : n - half_width] = inner
    slope[:half_width] = inner[0]
    slope[n - half_width :] = inner[-1]
    return slope, 1.0 / (interval_s * np.sqrt(norm))


def relay(rate: np.ndarray, dead_band: float) -> np.ndarray:
    """Branch from a rate by a relay with a dead band (step 1 of the module docstring).

    Returns
    -------
    numpy.ndarray of float, shape (n,)
        +1, -1, or 0 before the first rate beyond the dead band.
    """
    from pipeline.calibration import branch_kernel  # numba: only where a branch is estimated

    return branch_kernel.relay(np.ascontiguousarray(rate, dtype=float), float(dead_band))


def place_switches(
    voltage_V: np.ndarray, direction: np.ndarray, gamma_V: float, reach: int
) -> tuple[np.ndarray, np.ndarray]:
    """Move each branch switch to where ``V - gamma d`` is smoothest (step 2).

    Parameters
    ----------
    voltage_V : numpy.ndarray
        Readings in V, shape (n,), finite.
    direction : numpy.ndarray
        Branch from the relay, shape (n,).
    gamma_V : float
        Half the branch gap, V.
    reach : int
        Farthest a switch is moved in one pass, samples.

    Returns
    -------
    direction : numpy.ndarray
        The branch with every switch placed, shape (n,).
    margin : numpy.ndarray
        Per switch (after sample ``switch[i]``), how much moving it by one sample either way
        would raise the roughness, V^2; and the switch positions: ``(margin, switch)``.
    """
    from pipeline.calibration import branch_kernel

    direction = np.array(direction, dtype=float)
    gamma_V = float(gamma_V)
    margin = np.zeros(0)
    switch = np.zeros(0, dtype=np.int64)
    gradient_sum = np.zeros(direction.size + 1)
    final = 2 * REFINE_PASSES
    history: list[np.ndarray] = []  # the branch at the start of the last half passes
    iteration = 0
    while True:
        state = direction.astype(np.int8)
        for period in _CYCLES:
            if iteration < final and len(history) >= period:
                if np.array_equal(state, history[-period]):
                    # back where it was ``period`` half passes ago (a switch moved to and
                    # fro): the states repeat up to the last pass, which takes its own
                    direction = history[-period + (final - iteration) % period].astype(float)
                    iteration = final
                    break
        history = [*history[1 - max(_CYCLES, default=1) :], state]
        smooth = voltage_V - gamma_V * direction
        gradient = np.correlate(np.convolve(smooth, _SECOND, mode="full"), _SECOND, "valid")
        del smooth
        np.cumsum(gradient, out=gradient_sum[1:])
        del gradient
        switch = branch_kernel.switches(direction)
        best, best_offset, margin = branch_kernel.best_moves(
            gradient_sum, switch, direction, gamma_V, int(reach)
        )
        if iteration == final:
            break
        # every other switch per half pass: the moved blocks never overlap
        moved = branch_kernel.apply_moves(direction, switch, best, best_offset, iteration % 2)
        if moved == 0 and not np.any(best < 0):
            break
        iteration += 1
    return direction, np.stack([margin, switch.astype(float)]) if switch.size else np.zeros((2, 0))


def estimate_branch(
    fit: CalibrationFit,
    voltage_V: np.ndarray,
    interval_s: float,
    *,
    window_s: float,
    dead_band_sd: float,
    rest: slice | None = None,
) -> Branch:
    """Estimate the hysteresis branch of a gauge over a drive from its voltages.

    Parameters
    ----------
    fit : CalibrationFit
        The gauge's calibration (with a hysteresis term).
    voltage_V : numpy.ndarray
        The drive's readings in V, shape (n,), evenly sampled; NaN where missing.
    interval_s : float
        Sample interval, s.
    window_s : float
        Length of the local straight-line fit of the load rate, s (at least 3 samples).
    dead_band_sd : float
        Dead band on the rate, in units of the rate's noise sd.
    rest : slice, optional
        Samples where the car stands (the first standstill): their noise, where larger than
        the calibration's, sets the dead band.

    Returns
    -------
    Branch
    """
    from pipeline.calibration.inverse import load_only

    voltage = np.asarray(voltage_V, dtype=float)
    gamma = float(fit.hysteresis_V) / 2.0
    half_width = max(1, round(window_s / interval_s / 2.0))
    load = load_only(fit, voltage, 0.0)
    finite = np.isfinite(load)
    typical = float(np.median(load[finite])) if finite.any() else 0.0
    derivative = np.polynomial.polynomial.polyder(np.asarray(fit.coefficients, dtype=float))
    slope_V_per_N = abs(float(np.polynomial.polynomial.polyval(typical, derivative)))
    noise_V = float(fit.residual_sd_V)
    if rest is not None:
        still = voltage[rest]
        still = still[np.isfinite(still)]
        if still.size > 10:
            steps = np.diff(still)
            mad = float(np.median(np.abs(steps - np.median(steps))))
            noise_V = max(noise_V, 1.4826 * mad / np.sqrt(2.0))
    noise_N = noise_V / slope_V_per_N
    direction = np.zeros(voltage.size)
    dead_band = np.inf
    for count in range(RELAY_PASSES):
        rate, factor = line_slope(_filled(load), interval_s, half_width)
        dead_band = dead_band_sd * noise_N * factor
        new = relay(rate, dead_band)
        del rate
        if np.array_equal(new, direction):
            break
        direction = new
        if count + 1 < RELAY_PASSES:  # the last pass's load would not be used
            load = load_only(fit, voltage, direction)
    del load
    reach = max(1, half_width - 1)
    direction, (margin, switch) = place_switches(_filled(voltage), direction, gamma, reach)
    switch = switch.astype(int)
    threshold = _UNCERTAIN_SD * 2.0 * (2.0 * gamma) * noise_V * np.sqrt(70.0)
    # the gauge turned between two readings, placed to a sample or two: the readings either
    # side may be on the other branch; a switch the readings barely place, as far as it moved
    spread = np.where(margin < threshold, reach, SWITCH_SPREAD)
    beside = np.zeros(direction.size + 1, dtype=np.int32)
    np.add.at(beside, np.clip(switch - spread + 1, 0, direction.size), 1)
    np.add.at(beside, np.clip(switch + spread + 1, 0, direction.size), -1)
    uncertain = (direction == 0) | (np.cumsum(beside)[:-1] > 0)
    return Branch(direction, uncertain, float(dead_band), float(noise_N))
