"""Vehicle simulation: exact stepping vs solve_ivp, lift-off, fast path, chunks, linearity."""

from __future__ import annotations

import hashlib
import itertools
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from pipeline.errors import InputError
from pipeline.schema import WHEELS, load
from pipeline.vehicle import integrate
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.integrate import road_input_matrix, simulate_inputs
from pipeline.vehicle.parameters import VehicleParameters
from pipeline.vehicle.quarter_car import (
    QuarterCarParameters,
    four_quarter_cars_model,
    quarter_car_model,
)
from pipeline.vehicle.simulate import (
    point_contact_input,
    simulate_on_profile,
    simulate_road_input,
)
from tests.test_vehicle_reference import piecewise_linear, reference_response

SAMPLE = Path(__file__).resolve().parents[1] / "raw" / "vehicles" / "sample-sedan.yaml"
GOLF = QuarterCarParameters(350.0, 40.0, 20e3, 1500.0, 200e3, 0.0)


@pytest.fixture(scope="module")
def vehicle() -> VehicleParameters:
    return VehicleParameters.from_mapping(yaml.safe_load(SAMPLE.read_text()), str(SAMPLE))


def rough_road(n: int, nw: int, dt: float, sd_m: float, seed: int) -> np.ndarray:
    """Smooth-ish random road heights per wheel (integrated, low-passed white noise)."""
    rng = np.random.default_rng(seed)
    slope = rng.normal(0.0, 1.0, (n, nw))
    kernel = np.hanning(9) / np.hanning(9).sum()
    slope = np.apply_along_axis(lambda s: np.convolve(s, kernel, mode="same"), 0, slope)
    h = np.cumsum(slope, axis=0) * dt
    # high-pass (minus a 0.1 s moving average) so that wheel-hop frequencies dominate
    width = round(0.1 / dt)
    box = np.ones(width) / width
    h = h - np.apply_along_axis(lambda s: np.convolve(s, box, mode="same"), 0, h)
    h -= h.mean(axis=0)
    return h * sd_m / h.std()


def bump(t: np.ndarray, t0: float, length_s: float, height_m: float) -> tuple:
    """Cosine bump: height and its exact time derivative."""
    phase = np.clip((t - t0) / length_s, 0.0, 1.0)
    w = 0.5 * height_m * (1.0 - np.cos(2 * np.pi * phase))
    inside = (t > t0) & (t < t0 + length_s)
    dw = np.where(inside, 0.5 * height_m * 2 * np.pi / length_s * np.sin(2 * np.pi * phase), 0)
    return w, dw


def test_foh_discretisation_matches_published_golden_car() -> None:
    """Phi and the zero-order-hold sum Gamma0 + Gamma1 against ASTM E1926 (REFERENCE.md 1)."""
    golden = QuarterCarParameters(1.0, 0.15, 63.3, 6.0, 653.0, 0.0)
    model = quarter_car_model(golden)
    mode = model.discrete((True,), 0.25 / (80 / 3.6))
    st_published = np.array(
        [
            [0.9966071, 0.01091514, -0.002083274, 0.0003190145],
            [-0.5563044, 0.9438768, -0.8324718, 0.05064701],
            [0.02153176, 0.002126763, 0.7508714, 0.008221888],
            [3.335013, 0.3376467, -39.12762, 0.4347564],
        ]
    )
    pr_published = np.array([0.005476107, 1.388776, 0.2275968, 35.79262])
    order = [0, 2, 1, 3]  # ours [zs, zu, zs', zu'] -> published [zs, zs', zu, zu']
    phi = mode.phi[np.ix_(order, order)]
    pr = (mode.gamma0 + mode.gamma1)[order, 0]
    np.testing.assert_allclose(phi, st_published, rtol=1e-6, atol=1e-9)
    # PR[0] is a difference of nearly equal numbers; the published (single precision era)
    # value carries ~1e-7 absolute error, so it is compared absolutely there.
    np.testing.assert_allclose(pr, pr_published, rtol=1e-6, atol=1e-7)


def test_rest_on_flat_road_keeps_static_loads(vehicle: VehicleParameters) -> None:
    t = np.arange(200) * 0.002
    result = simulate_road_input(full_car_model(vehicle), t, np.full((200, 4), 0.03))
    np.testing.assert_allclose(
        result.wheel_load_N, np.tile(vehicle.static_wheel_load_N, (200, 1)), rtol=1e-12
    )
    assert not result.airborne.any()


@pytest.mark.parametrize("which", ["bump", "random"])
def test_full_car_matches_solve_ivp_without_lift_off(vehicle, which: str) -> None:
    dt = 0.002
    t = np.arange(1000 if which == "bump" else 500) * dt
    if which == "bump":
        w1, dw1 = bump(t, 0.1, 0.15, 0.02)
        w2, dw2 = bump(t, 0.25, 0.15, 0.01)
        w = np.column_stack([w1, w2, w2, w1])
        dw = np.column_stack([dw1, dw2, dw2, dw1])
    else:
        w = rough_road(len(t), 4, dt, 0.005, seed=1)
        dw = np.gradient(w, dt, axis=0)
    model = full_car_model(vehicle)
    result = simulate_road_input(model, t, w, dw, lift_off=False)
    road = piecewise_linear(t, np.hstack([w, dw]))
    states, force = reference_response(
        model,
        t,
        lambda tt: np.split(road(tt), 2),
        result.states[0],
        lift_off=False,
        method="Radau" if which == "bump" else "DOP853",
    )
    span = np.ptp(force, axis=0)
    # tolerance: 1e-7 of the load range (the reference's own error is ~1e-9)
    np.testing.assert_allclose(result.wheel_load_N, force, rtol=0, atol=1e-7 * span.max())
    np.testing.assert_allclose(
        result.states, states, rtol=0, atol=1e-7 * np.ptp(states, axis=0).max()
    )


def test_quarter_car_lift_off_matches_fine_reference() -> None:
    dt = 0.002
    t = np.arange(700) * dt
    w, dw = bump(t, 0.1, 0.08, 0.06)  # 60 mm bump in 80 ms: the wheel flies
    model = quarter_car_model(GOLF)
    result = simulate_road_input(model, t, w[:, None], dw[:, None])
    assert result.airborne.any()
    road = piecewise_linear(t, np.column_stack([w, dw]))
    states, force = reference_response(
        model, t, lambda tt: np.split(road(tt), 2), result.states[0], lift_off=True
    )
    span = np.ptp(force)
    np.testing.assert_allclose(result.wheel_load_N, force, rtol=0, atol=1e-7 * span)
    np.testing.assert_allclose(
        result.states, states, rtol=0, atol=1e-7 * np.ptp(states, axis=0).max()
    )
    assert (result.wheel_load_N[result.airborne] == 0).all()
    assert (result.wheel_load_N >= 0).all()


def test_full_car_lift_off_on_rough_road_matches_fine_reference(vehicle) -> None:
    dt = 0.002
    t = np.arange(500) * dt
    w = rough_road(len(t), 4, dt, 0.008, seed=7)
    dw = np.gradient(w, dt, axis=0)
    model = full_car_model(vehicle)
    result = simulate_road_input(model, t, w, dw)
    assert 0.005 < result.airborne.mean() < 0.5
    road = piecewise_linear(t, np.hstack([w, dw]))
    _, force = reference_response(
        model, t, lambda tt: np.split(road(tt), 2), result.states[0], lift_off=True
    )
    np.testing.assert_allclose(result.wheel_load_N, force, rtol=0, atol=1e-6 * np.ptp(force))
    # airborne flags agree except where the reference force is within rounding of 0
    disagree = result.airborne != (force <= 0)
    assert np.all(np.abs(force[disagree]) < 1e-6 * np.ptp(force))


def test_switching_error_converges_with_step_size() -> None:
    """Refined switching is exact for the held input at every step size; switching only at
    samples adds an error that falls fast (order >= 2) as dt falls. Against the analytic
    (smooth) bump, the refined result converges at second order (the input hold)."""
    model = quarter_car_model(GOLF)
    x0 = model.equilibrium_state(np.zeros(1))

    def analytic(tt):
        return bump(np.array([tt]), 0.1, 0.08, 0.06)

    t_coarse = np.arange(0, 0.6 + 1e-12, 0.004)
    _, force_exact = reference_response(
        model, t_coarse, analytic, x0, lift_off=True, max_step=0.002
    )
    span = np.ptp(force_exact)
    same_input = {"refine": [], "sample": []}
    smooth_error = []
    for dt in (0.004, 0.002, 0.001):
        t = np.arange(0, 0.6 + 1e-12, dt)
        w, dw = bump(t, 0.1, 0.08, 0.06)
        road = piecewise_linear(t, np.column_stack([w, dw]))
        _, force_ref = reference_response(
            model, t, lambda tt, road=road: np.split(road(tt), 2), x0, lift_off=True
        )
        for switching, errors in same_input.items():
            r = simulate_road_input(model, t, w[:, None], dw[:, None], switching=switching)
            errors.append(np.max(np.abs(r.wheel_load_N[:, 0] - force_ref[:, 0])))
            if switching == "refine":
                every = round(0.004 / dt)
                smooth_error.append(np.max(np.abs(r.wheel_load_N[::every, 0] - force_exact[:, 0])))
    refine, sample = np.array(same_input["refine"]), np.array(same_input["sample"])
    smooth = np.array(smooth_error)
    assert np.all(refine < 1e-7 * span), refine  # exact up to the reference's own error
    assert np.all(sample[:-1] / sample[1:] > 3.0), sample  # measured ratios ~7
    assert np.all(sample > 1e3 * refine), (sample, refine)
    assert np.all(smooth[:-1] / smooth[1:] > 3.0), smooth  # second order, measured ~4
    assert smooth[-1] < 1e-3 * span


@pytest.mark.parametrize("builder", [full_car_model, four_quarter_cars_model])
def test_fast_path_equals_plain_loop(vehicle, builder) -> None:
    dt = 0.00225
    t = np.arange(3000) * dt
    w = rough_road(len(t), 4, dt, 0.008, seed=3)
    model = builder(vehicle)
    for lift_off in (False, True):
        fast = simulate_inputs(model, dt, w, lift_off=lift_off)
        slow = simulate_inputs(model, dt, w, lift_off=lift_off, fast=False)
        scale = np.ptp(slow.contact_force_N)
        np.testing.assert_allclose(
            fast.contact_force_N, slow.contact_force_N, rtol=0, atol=1e-10 * scale
        )
        np.testing.assert_array_equal(fast.airborne, slow.airborne)
    assert fast.airborne.any()


def test_chunked_equals_whole_with_lift_off(vehicle) -> None:
    dt = 0.00225
    t = np.arange(4001) * dt
    w = rough_road(len(t), 4, dt, 0.008, seed=5)
    dw = np.gradient(w, dt, axis=0)
    model = full_car_model(vehicle)
    whole = simulate_road_input(model, t, w, dw)
    assert whole.airborne.any()
    loads, state = [whole.wheel_load_N[:1]], None
    bounds = [0, 700, 1501, 2600, 4000]
    for a, b in itertools.pairwise(bounds):
        part = simulate_road_input(
            model, t[a : b + 1], w[a : b + 1], dw[a : b + 1], initial_state=state
        )
        loads.append(part.wheel_load_N[1:])
        state = part.final_state
    np.testing.assert_allclose(
        np.vstack(loads), whole.wheel_load_N, rtol=0, atol=1e-9 * np.ptp(whole.wheel_load_N)
    )
    np.testing.assert_allclose(state, whole.final_state, rtol=1e-9, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(
    a=st.floats(-2.0, 2.0),
    b=st.floats(-2.0, 2.0),
    seed=st.integers(0, 1000),
)
@example(a=2.0, b=2.0, seed=0)  # at 1 mm this combination pulled 1.15x the static load
def test_response_is_linear_in_road_input_without_lift_off(a: float, b: float, seed: int) -> None:
    vehicle = VehicleParameters.from_mapping(yaml.safe_load(SAMPLE.read_text()), "x")
    model = full_car_model(vehicle)
    dt = 0.003
    t = np.arange(400) * dt
    # 0.3 mm roads: 2 w1 +- 2 w2 demands at most 0.41x the static load as pull over seeds
    # 0-1000 (measured), so lift-off is on but never triggered
    w1 = rough_road(len(t), 4, dt, 0.0003, seed)
    w2 = rough_road(len(t), 4, dt, 0.0003, seed + 1)
    x0 = model.equilibrium_state(np.zeros(4))

    def dyn(w):
        r = simulate_road_input(model, t, w, initial_state=x0)
        assert not r.airborne.any()  # small roads: lift-off on, but never triggered
        return r.tyre_force_N, r.states

    f1, s1 = dyn(w1)
    f2, s2 = dyn(w2)
    f, s = dyn(a * w1 + b * w2)
    scale = np.abs(f1).max() + np.abs(f2).max()
    np.testing.assert_allclose(f, a * f1 + b * f2, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(s, a * s1 + b * s2, rtol=0, atol=1e-9 * np.abs(s1).max() * 4)


def test_point_contact_delays_rear_wheels(vehicle) -> None:
    speed = 20.0
    dt = 0.005
    wheelbase = vehicle.wheelbase_m  # 2.60 m = 26 samples of 0.1 m
    t = np.arange(600) * dt
    x = 5.0 + speed * t
    px = np.arange(0.0, 80.0, 0.02)
    left = 0.01 * np.sin(2 * np.pi * px / 7.0)
    right = 0.004 * np.cos(2 * np.pi * px / 3.0)
    h, rate = point_contact_input(wheelbase, t, x, px, left, right)
    lag = round(wheelbase / speed / dt)  # 26 samples
    np.testing.assert_allclose(h[lag:, 2], h[:-lag, 0], atol=1e-12)  # RL follows FL
    np.testing.assert_allclose(h[lag:, 3], h[:-lag, 1], atol=1e-12)  # RR follows FR
    np.testing.assert_allclose(h[:, 0], 0.01 * np.sin(2 * np.pi * x / 7.0), atol=1e-5)
    exact_rate = 0.01 * 2 * np.pi / 7.0 * np.cos(2 * np.pi * x / 7.0) * speed
    np.testing.assert_allclose(rate[:, 0], exact_rate, atol=2e-4 * np.abs(exact_rate).max())

    result = simulate_on_profile(vehicle, "full_car", t, x, px, left, right)
    frame = result.to_frame()
    assert list(frame.columns) == ["time_s", *(load(w) for w in WHEELS)]
    same = simulate_on_profile(vehicle, "full_car", t, x, road_input=h, road_rate=rate)
    np.testing.assert_array_equal(same.wheel_load_N, result.wheel_load_N)
    quarter = simulate_on_profile(vehicle, "quarter_car", t, x, px, left, right)
    assert quarter.model == "quarter_car" and quarter.wheel_load_N.shape == (600, 4)
    with pytest.raises(InputError):
        simulate_on_profile(vehicle, "full_car", t, x - 4.0, px, left, right)
    with pytest.raises(InputError):
        simulate_on_profile(vehicle, "bicycle", t, x, px, left, right)


def test_bad_inputs_raise_input_error(vehicle) -> None:
    model = full_car_model(vehicle)
    t = np.arange(10) * 0.01
    with pytest.raises(InputError):
        simulate_road_input(model, t, np.zeros((10, 3)))
    with pytest.raises(InputError):
        simulate_road_input(model, np.r_[t[:5], t[5:] + 0.003], np.zeros((10, 4)))
    with pytest.raises(InputError):
        simulate_road_input(model, t, np.full((10, 4), np.nan))


def test_default_rate_is_finite_difference() -> None:
    w = np.linspace(0, 1, 11)[:, None] ** 2
    u = road_input_matrix(w, None, 0.1)
    np.testing.assert_allclose(u[:, 1], 2 * np.linspace(0, 1, 11), atol=1e-12)


def event_reference(
    model, t: np.ndarray, w: np.ndarray, dw: np.ndarray, x0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Contact force (N, nw) and airborne flags by solve_ivp run mode by mode.

    Each contact mode's linear ODE is integrated (DOP853, rtol 1e-11) until one wheel's
    ``F_lin`` crosses zero (a terminal event, located by solve_ivp's own root finder); the
    mode is switched there and the integration restarted. Independent of the stepping code:
    only the model's matrices are shared.
    """
    cf, df = model.force_output()
    road = piecewise_linear(t, np.hstack([w, dw]))

    def u_at(tt: float) -> np.ndarray:
        return np.concatenate([road(tt), [1.0]])

    contact = (cf @ x0 + df @ u_at(t[0])) > 0
    force = np.zeros((len(t), model.n_wheels))
    airborne = np.zeros((len(t), model.n_wheels), bool)
    t0, x = float(t[0]), x0
    while True:
        a, b = model.state_space(tuple(bool(c) for c in contact))
        events = []
        for i in range(model.n_wheels):

            def event(tt, xx, i=i):
                return cf[i] @ xx + df[i] @ u_at(tt)

            event.terminal = True
            event.direction = -1.0 if contact[i] else 1.0
            events.append(event)
        inside = (t >= t0) & (t <= t[-1])
        sol = solve_ivp(
            lambda tt, xx, a=a, b=b: a @ xx + b @ u_at(tt),
            (t0, t[-1]),
            x,
            method="DOP853",
            t_eval=t[inside],
            events=events,
            rtol=1e-11,
            atol=1e-14,
            max_step=t[1] - t[0],
        )
        assert sol.success, sol.message
        if len(sol.t):  # an event can come before the next sample
            rows = np.flatnonzero(inside)[: len(sol.t)]
            f = np.asarray(sol.y).T @ cf.T + np.array([u_at(tt) for tt in sol.t]) @ df.T
            force[rows] = np.where(contact, f, 0.0)
            airborne[rows] = ~contact
        if sol.status != 1:
            return force, airborne
        fired = [i for i, te in enumerate(sol.t_events) if len(te)]
        t0 = float(sol.t_events[fired[0]][0])
        x = sol.y_events[fired[0]][0]
        contact = contact.copy()
        contact[fired[0]] = not contact[fired[0]]


@pytest.mark.parametrize("builder", [full_car_model, four_quarter_cars_model])
def test_lift_off_with_two_percent_airborne_matches_event_reference(vehicle, builder) -> None:
    """A rough road scaled so that >= 2 % of the wheel samples are airborne (6.5 %, 88
    switches): wheel loads within 1e-4 of the load range of an event-located solve_ivp
    reference. Measured 9e-9 (full car) and 2.1e-5 (quarter cars: one wheel lifts off and
    touches down inside one step, 0.55 dt airborne, which the stepping does not see - the
    documented limitation (b) of :mod:`pipeline.vehicle.integrate`)."""
    dt = 0.00225
    t = np.arange(1000) * dt
    w = rough_road(len(t), 4, dt, 0.0075, seed=11)
    dw = np.gradient(w, dt, axis=0)
    model = builder(vehicle)
    result = simulate_road_input(model, t, w, dw)
    assert result.airborne.mean() >= 0.02, result.airborne.mean()
    switches = np.count_nonzero(np.diff(result.airborne, axis=0))
    assert switches >= 20, switches
    force, airborne = event_reference(model, t, w, dw, result.states[0])
    span = np.ptp(force)
    error = np.max(np.abs(result.wheel_load_N - force)) / span
    assert error < 1e-4, error
    near_zero = np.abs(force) < 1e-6 * span
    assert np.all((result.airborne == airborne) | near_zero)


@pytest.mark.parametrize("builder", [full_car_model, four_quarter_cars_model])
def test_accelerations_follow_the_equations_of_motion_with_lift_off(vehicle, builder) -> None:
    """``q''`` from ``M q'' = -K_s q - C_s q' + S^T (F - F_static)`` with the contact force
    ``F`` (0 while airborne), written here from the equations, not from the mode matrices."""
    dt = 0.00225
    t = np.arange(1500) * dt
    w = rough_road(len(t), 4, dt, 0.01, seed=13)
    dw = np.gradient(w, dt, axis=0)
    model = builder(vehicle)
    result = simulate_road_input(model, t, w, dw)
    assert 0.02 < result.airborne.mean() < 0.5
    nd, nb = model.n_dof, model.n_body
    off = np.zeros(model.n_wheels)
    k_s, c_s = model.stiffness_matrix(off), model.damping_matrix(off)
    q, qd = result.states[:, :nd], result.states[:, nd:]
    kt, ct = model.tyre_stiffness_N_per_m, model.tyre_damping_Ns_per_m
    f_lin = model.static_load_N + kt * (w - q[:, nb:]) + ct * (dw - qd[:, nb:])
    contact_force = np.where(result.airborne, 0.0, f_lin)
    force = -q @ k_s.T - qd @ c_s.T
    force[:, nb:] += contact_force - model.static_load_N
    expected = force / np.diag(model.mass_matrix())
    scale = np.abs(expected).max(axis=0)
    np.testing.assert_allclose(result.accelerations, expected, rtol=0, atol=1e-12 * scale.max())


def test_series_fallback_to_python_step_agrees(vehicle, monkeypatch) -> None:
    """A compiled sub-step series that does not converge hands its step to the Python
    stepping; forced here on every switching step (3 terms at most), the result agrees."""
    dt = 0.00225
    t = np.arange(1500) * dt
    w = rough_road(len(t), 4, dt, 0.008, seed=3)
    model = full_car_model(vehicle)
    compiled = simulate_inputs(model, dt, w)
    monkeypatch.setattr(integrate, "_MAX_SERIES_TERMS", 3)
    python_steps = []
    python_step = integrate._step

    def counted(*args):
        python_steps.append(args[0])
        return python_step(*args)

    monkeypatch.setattr(integrate, "_step", counted)
    fallback = simulate_inputs(full_car_model(vehicle), dt, w)
    switching_steps = np.count_nonzero(np.diff(compiled.airborne, axis=0).any(axis=1))
    assert len(python_steps) >= switching_steps >= 20
    np.testing.assert_array_equal(fallback.airborne, compiled.airborne)
    scale = np.ptp(compiled.contact_force_N)
    np.testing.assert_allclose(
        fallback.contact_force_N, compiled.contact_force_N, rtol=0, atol=1e-10 * scale
    )


def test_compiled_stepping_is_bit_reproducible_across_processes(vehicle) -> None:
    """The same lift-off run in a fresh process (numba's kernel loaded from its cache or
    compiled) gives the same bytes as in this one."""
    dt = 0.00225
    t = np.arange(2000) * dt
    w = rough_road(len(t), 4, dt, 0.008, seed=3)
    here = simulate_inputs(full_car_model(vehicle), dt, w)
    assert here.airborne.any()
    code = (
        "import sys, hashlib, numpy as np, yaml\n"
        "from pipeline.vehicle.parameters import VehicleParameters\n"
        "from pipeline.vehicle.full_car import full_car_model\n"
        "from pipeline.vehicle.integrate import simulate_inputs\n"
        f"v = VehicleParameters.from_mapping(yaml.safe_load(open({str(SAMPLE)!r})), 'x')\n"
        f"w = np.load(sys.argv[1])\n"
        f"r = simulate_inputs(full_car_model(v), {dt!r}, w)\n"
        "print(hashlib.sha256(r.states.tobytes() + r.airborne.tobytes()).hexdigest())\n"
    )
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "road.npy"
        np.save(path, w)
        out = subprocess.run(
            [sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True
        )
    digest = hashlib.sha256(here.states.tobytes() + here.airborne.tobytes()).hexdigest()
    assert out.stdout.strip() == digest
