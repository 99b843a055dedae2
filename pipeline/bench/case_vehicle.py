"""Benchmark: vehicle models over 2000 m at 0.05 m and 80 km/h, exact stepping vs RK45.

Road: an ISO 8608 class C-like random profile (white-noise slope, i.e. a height PSD falling as
n^-2 with Gd(0.1 cycles/m) = 256e-6 m^3, generated here with numpy; two independent tracks).
Ours: :func:`pipeline.vehicle.simulate.simulate_on_profile` end to end (point-contact input,
model build, first-order-hold discretisation, modal fast path), without lift-off so that both
solve the same linear problem. Baseline: :func:`scipy.integrate.solve_ivp` RK45 at rtol 1e-6
(atol 1e-9) on the same per-wheel input, held linear between samples. Both in the same run,
each timed ``repeats`` times, median reported. Targets: ratio >= 500 for the 7-DOF full car,
max |difference| of the wheel loads <= 1e-4 of their range. The run with lift-off enabled is
timed as well (information only).

Lift-off: the same road scaled by ``LIFT_OFF_ROAD_SCALE`` (so that >= 2 % of the wheel samples
are airborne), the 7-DOF with lift-off against without, in the same run
(``liftoff_cost_ratio``, target <= 1.5), and against a solve_ivp reference with the unilateral
contact force in its right-hand side (``liftoff_relative_diff``, target <= 1e-4 of the range).
Lift-off switching runs compiled (numba, imported at the first switch): its one-off cost in a
fresh process, on a small run with one wheel flying, is measured in two fresh processes sharing
an empty numba cache folder - the first compiles (``liftoff_compile_s``), the second loads the
kernel from that cache (``liftoff_cached_start_s``); each the first call's time minus the same
call's time once warm (numba's import included), wall and CPU.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy.signal
from scipy.integrate import solve_ivp

from pipeline.bench.timing import median_time
from pipeline.units import KMH_PER_MPS
from pipeline.vehicle.parameters import AxleParameters, VehicleParameters
from pipeline.vehicle.simulate import build_model, point_contact_input, simulate_on_profile

TARGET_RATIO = 500.0
TARGET_RELATIVE_DIFF = 1e-4
TARGET_LIFTOFF_COST_RATIO = 1.5
#: Bench road heights times this: 2.1 % of the wheel samples (8.3 % of the samples with any
#: wheel) airborne for the 7-DOF at 80 km/h.
LIFT_OFF_ROAD_SCALE = 1.75
SPEED_KMH = 80.0
GD_N0_M3 = 256e-6  # ISO 8608 class C geometric mean at n0 = 0.1 cycles/m
N0_CYCLES_PER_M = 0.1


def bench_vehicle() -> VehicleParameters:
    """The sample sedan's parameters (kept here so the benchmark reads no files)."""
    front = AxleParameters(0.76, 40.0, 26000.0, 1900.0, 230000.0, 60.0, 0.315, 0.205)
    rear = AxleParameters(0.75, 36.0, 21000.0, 1600.0, 230000.0, 60.0, 0.315, 0.205)
    return VehicleParameters("bench-sedan", 1250.0, 480.0, 1900.0, 1.05, 1.55, front, rear)


def class_c_profile(length_m: float, sample_interval_m: float, seed: int) -> tuple:
    """Distance (p,) and two track heights (p,), m: white slope with PSD (2 pi n0)^2 Gd(n0).

    A first-order high-pass at 0.01 cycles/m removes the random-walk drift.
    """
    rng = np.random.default_rng(seed)
    n = round(length_m / sample_interval_m) + 1
    slope_psd = (2 * np.pi * N0_CYCLES_PER_M) ** 2 * GD_N0_M3  # one-sided, per cycle/m
    slope_sd = np.sqrt(slope_psd / (2 * sample_interval_m))
    heights = np.cumsum(rng.normal(0.0, slope_sd, (n, 2)), axis=0) * sample_interval_m
    b, a = scipy.signal.butter(1, 0.01, btype="highpass", fs=1.0 / sample_interval_m)
    heights = scipy.signal.lfilter(b, a, heights, axis=0)
    return sample_interval_m * np.arange(n), heights[:, 0], heights[:, 1]


def _rk45_loads(model, time_s, height, rate, x0, lift_off: bool = False) -> np.ndarray:
    a, b = model.state_space()
    cf, df = model.force_output()
    nb, nd = model.n_body, model.n_dof
    u = np.hstack([height, rate, np.ones((len(time_s), 1))])
    du = np.diff(u, axis=0)
    inv_dt = (len(time_s) - 1) / (time_s[-1] - time_s[0])
    last = len(time_s) - 2

    def rhs(t, x):
        s = (t - time_s[0]) * inv_dt
        k = min(int(s), last)
        uk = u[k] + (s - k) * du[k]
        xdot = a @ x + b @ uk
        if lift_off:  # a tyre cannot pull: add back the pull of the linear contact force
            pull = np.minimum(cf @ x + df @ uk, 0.0)
            xdot[nd + nb :] -= pull / model.unsprung_mass_kg
        return xdot

    rtol, atol = (1e-8, 1e-11) if lift_off else (1e-6, 1e-9)
    sol = solve_ivp(
        rhs, (time_s[0], time_s[-1]), x0, method="RK45", t_eval=time_s, rtol=rtol, atol=atol
    )
    force = sol.y.T @ cf.T + u @ df.T
    return np.maximum(force, 0.0) if lift_off else force


def _case(vehicle, model_name, time_s, distance_m, profile, repeats) -> dict:
    px, left, right = profile
    height, rate = point_contact_input(vehicle.wheelbase_m, time_s, distance_m, px, left, right)

    def ours():
        return simulate_on_profile(
            vehicle, model_name, time_s, distance_m, px, left, right, lift_off=False
        )

    def ours_lift_off():
        return simulate_on_profile(vehicle, model_name, time_s, distance_m, px, left, right)

    ours()  # warm-up
    ours_s, fast = median_time(ours, max(repeats, 1) * 3)
    lift_s, lifted = median_time(ours_lift_off, max(repeats, 1))
    model = build_model(vehicle, model_name)
    baseline_s, slow = median_time(
        lambda: _rk45_loads(model, time_s, height, rate, fast.states[0]), max(repeats, 1)
    )
    diff = np.abs(fast.wheel_load_N - slow)
    signal_range = float(np.ptp(fast.wheel_load_N - fast.static_load_N, axis=0).max())
    return {
        "ours_s": ours_s,
        "baseline_s": baseline_s,
        "ratio": baseline_s / ours_s,
        "max_abs_diff_N": float(diff.max()),
        "signal_range_N": signal_range,
        "relative_diff": float(diff.max() / signal_range),
        "dlc": [float(x) for x in fast.wheel_load_N.std(axis=0) / fast.static_load_N],
        "lift_off_s": lift_s,
        "airborne_fraction": [float(x) for x in lifted.airborne_fraction],
        "n_states": int(fast.states.shape[1]),
    }


def _lift_off_case(vehicle, time_s, distance_m, profile, repeats) -> dict:
    """Cost of lift-off switching on the bench road scaled until >= 2 % of samples fly.

    Same road, same 7-DOF model: ``simulate_on_profile`` with lift-off against without it
    (the linear path), both timed here, interleaved (median of each); agreement against
    solve_ivp (RK45, rtol 1e-8) with the contact force ``max(F_lin, 0)`` in the right-hand
    side, over the first 4000 steps.
    """
    px, left, right = profile
    scale = LIFT_OFF_ROAD_SCALE
    left, right = scale * left, scale * right

    def run_it(lift_off: bool):
        return simulate_on_profile(
            vehicle, "full_car", time_s, distance_m, px, left, right, lift_off=lift_off
        )

    run_it(True)  # warm-up (mode matrices are cached per model build, not across calls)
    # interleaved, so that a change of the machine's load hits both alike
    with_times, without_times = [], []
    for _ in range(max(repeats, 1) * 3):
        start = time.perf_counter()
        lifted = run_it(True)
        with_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        run_it(False)
        without_times.append(time.perf_counter() - start)
    with_s, without_s = float(np.median(with_times)), float(np.median(without_times))
    model = build_model(vehicle, "full_car")
    height, rate = point_contact_input(vehicle.wheelbase_m, time_s, distance_m, px, left, right)
    n_ref = min(len(time_s), 4001)
    reference = _rk45_loads(
        model, time_s[:n_ref], height[:n_ref], rate[:n_ref], lifted.states[0], lift_off=True
    )
    diff = np.abs(lifted.wheel_load_N[:n_ref] - reference)
    span = float(np.ptp(reference))
    airborne = lifted.airborne
    return {
        "road_scale": scale,
        "with_s": with_s,
        "without_s": without_s,
        "cost_ratio": with_s / without_s,
        "us_per_step": 1e6 * with_s / len(time_s),
        "us_per_step_without": 1e6 * without_s / len(time_s),
        "airborne_fraction_wheel_samples": float(airborne.mean()),
        "airborne_fraction_any_wheel": float(airborne.any(axis=1).mean()),
        "switches": int(np.count_nonzero(np.diff(airborne, axis=0))),
        "reference_steps": int(n_ref - 1),
        "relative_diff": float(diff.max() / span),
    }


#: A fresh process: the first lift-off run (one wheel over a 50 mm pothole) against the same
#: run once warm; JSON of the differences (wall and CPU seconds) on stdout.
_FIRST_CALL = """
import json, sys, time
import numpy as np
from pipeline.bench.case_vehicle import bench_vehicle
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.integrate import simulate_inputs
w = np.zeros((400, 4))
w[100:110, 0] = -0.05
def once():
    wall, cpu = time.perf_counter(), time.process_time()
    r = simulate_inputs(full_car_model(bench_vehicle()), 0.002, w)
    assert r.airborne.any()
    return time.perf_counter() - wall, time.process_time() - cpu
first, warm = once(), once()
print(json.dumps({"wall_s": first[0] - warm[0], "cpu_s": first[1] - warm[1],
                  "numba_loaded": "numba" in sys.modules}))
"""


def first_call_cost() -> dict:
    """One-off cost of the compiled lift-off switching in fresh processes (module docstring)."""
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        costs = []
        for _ in range(2):  # compile into the empty cache, then load from it
            done = subprocess.run(
                [sys.executable, "-c", _FIRST_CALL],
                capture_output=True,
                text=True,
                env=env,
                check=True,
            )
            costs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    import numba

    return {
        "numba": numba.__version__,
        "compile_s": costs[0]["wall_s"],
        "compile_cpu_s": costs[0]["cpu_s"],
        "cached_start_s": costs[1]["wall_s"],
        "cached_start_cpu_s": costs[1]["cpu_s"],
        "numba_loaded": bool(costs[0]["numba_loaded"] and costs[1]["numba_loaded"]),
    }


def run(repeats: int = 3, quick: bool = False) -> dict:
    """Time ours and the RK45 baseline for the full car and the quarter cars."""
    length_m = 200.0 if quick else 2000.0
    sample_interval_m = 0.05
    speed_mps = SPEED_KMH / KMH_PER_MPS
    vehicle = bench_vehicle()
    profile = class_c_profile(length_m + vehicle.wheelbase_m + 1.0, sample_interval_m, seed=2026)
    n_samples = round(length_m / sample_interval_m)
    time_s = np.arange(n_samples) * (sample_interval_m / speed_mps)
    distance_m = vehicle.wheelbase_m + 0.5 + speed_mps * time_s
    full = _case(vehicle, "full_car", time_s, distance_m, profile, repeats)
    quarter = _case(vehicle, "quarter_car", time_s, distance_m, profile, repeats)
    lift = _lift_off_case(vehicle, time_s, distance_m, profile, repeats)
    lift["first_call"] = first_call_cost()
    return {
        "case": "vehicle",
        "n_samples": int(n_samples),
        "length_m": length_m,
        "sample_interval_m": sample_interval_m,
        "speed_kmh": SPEED_KMH,
        "repeats": int(repeats),
        "ours_s": full["ours_s"],
        "baseline_s": full["baseline_s"],
        "ratio": full["ratio"],
        "max_abs_diff": full["max_abs_diff_N"],
        "signal_range": full["signal_range_N"],
        "relative_diff": full["relative_diff"],
        "target_ratio": TARGET_RATIO,
        "target_relative_diff": TARGET_RELATIVE_DIFF,
        "full_car": full,
        "quarter_car": quarter,
        "liftoff_cost_ratio": lift["cost_ratio"],
        "liftoff_us_per_step": lift["us_per_step"],
        "liftoff_relative_diff": lift["relative_diff"],
        "liftoff_airborne_fraction": lift["airborne_fraction_wheel_samples"],
        "liftoff_compile_s": lift["first_call"]["compile_s"],
        "liftoff_cached_start_s": lift["first_call"]["cached_start_s"],
        "target_liftoff_cost_ratio": TARGET_LIFTOFF_COST_RATIO,
        "liftoff": lift,
    }
