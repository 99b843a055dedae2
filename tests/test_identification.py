"""Vehicle identification against known truth: an independent 7-DOF generator (scipy.signal.lsim,
matrices written here, coloured noise) and the pipeline's synthetic truth car."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.signal

from pipeline.identification.core import DriveData, identify
from pipeline.identification.frequency import fit_frequency, section_spectra
from pipeline.identification.model import (
    DYNAMIC_NAMES,
    ParameterSpace,
    StaticAxleLoads,
    frequency_response,
    get_value,
    predicted_load,
    set_values,
    with_static_loads,
)
from pipeline.identification.output import to_json, to_vehicle_mapping
from pipeline.identification.settings import IdentificationSettings
from pipeline.identification.static import static_loads, warp_free_loads
from pipeline.identification.timedomain import SectionRecord, band_pass, fit_time
from pipeline.io.vehicle import read_vehicle_file
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.modal import frequency_response as modal_frequency_response
from pipeline.vehicle.parameters import VehicleParameters

ROOT = Path(__file__).resolve().parents[1]
G = 9.80665
NOMINAL = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")


# --------------------------------------------------------------------- independent generator
def _matrices(v: VehicleParameters):
    """M, C, K and the tyre input matrices of a 7-DOF car, written out here (not the pipeline's).

    q = [z, phi, theta, zu_FL, zu_FR, zu_RL, zu_RR]; corner i of the body moves by
    z + y_i phi - x_i theta (phi lifts the left side, theta lowers the front).
    """
    a, b = v.cg_to_front_axle_m, v.cg_to_rear_axle_m
    tf, tr = v.front.half_track_m, v.rear.half_track_m
    xs = [a, a, -b, -b]
    ys = [tf, -tf, tr, -tr]
    axles = [v.front, v.front, v.rear, v.rear]
    m = np.diag(
        [v.sprung_mass_kg, v.roll_inertia_kg_m2, v.pitch_inertia_kg_m2]
        + [x.unsprung_mass_kg for x in axles]
    )
    k = np.zeros((7, 7))
    c = np.zeros((7, 7))
    for i in range(4):
        e = np.zeros(7)
        e[0], e[1], e[2], e[3 + i] = 1.0, ys[i], -xs[i], -1.0  # suspension deflection
        k += axles[i].suspension_stiffness_N_per_m * np.outer(e, e)
        c += axles[i].suspension_damping_Ns_per_m * np.outer(e, e)
        k[3 + i, 3 + i] += axles[i].tyre_stiffness_N_per_m
        c[3 + i, 3 + i] += axles[i].tyre_damping_Ns_per_m
    kt = np.array([x.tyre_stiffness_N_per_m for x in axles])
    ct = np.array([x.tyre_damping_Ns_per_m for x in axles])
    return m, c, k, kt, ct


def lsim_loads(v: VehicleParameters, t: np.ndarray, w: np.ndarray, wdot: np.ndarray) -> np.ndarray:
    """Dynamic tyre forces (n, 4) of ``v`` on road heights ``w`` by scipy.signal.lsim."""
    m, c, k, kt, ct = _matrices(v)
    mi = np.linalg.inv(m)
    a = np.zeros((14, 14))
    a[:7, 7:] = np.eye(7)
    a[7:, :7] = -mi @ k
    a[7:, 7:] = -mi @ c
    bq = np.zeros((7, 8))
    bq[3:, :4] = np.diag(kt)
    bq[3:, 4:] = np.diag(ct)
    b = np.zeros((14, 8))
    b[7:] = mi @ bq
    cm = np.zeros((4, 14))
    cm[:, 3:7] = -np.diag(kt)
    cm[:, 10:14] = -np.diag(ct)
    d = np.hstack([np.diag(kt), np.diag(ct)])
    _, y, _ = scipy.signal.lsim((a, b, cm, d), np.hstack([w, wdot]), t)
    return y


def random_road(rng, t: np.ndarray, speed: float, wheelbase: float) -> tuple[np.ndarray, ...]:
    """Per-wheel heights: two correlated tracks of a 1/f^2-like road (integrated white noise,
    band-passed 0.3-40 Hz so that the grid resolves it), the rear wheels the front's heights
    ``wheelbase / speed`` later."""
    dt = t[1] - t[0]
    n_extra = int(np.ceil(wheelbase / speed / dt)) + 2
    n = len(t) + n_extra
    common = np.cumsum(rng.standard_normal(n)) * 1e-4
    diff = np.cumsum(rng.standard_normal(n)) * 0.5e-4
    sos = scipy.signal.butter(4, [0.3, 40.0], btype="bandpass", fs=1 / dt, output="sos")
    left = scipy.signal.sosfiltfilt(sos, common + diff)
    right = scipy.signal.sosfiltfilt(sos, common - diff)
    delay = wheelbase / speed
    tt = np.arange(n) * dt
    front = tt[n_extra:]
    heights = np.column_stack(
        [
            np.interp(front, tt, left),
            np.interp(front, tt, right),
            np.interp(front - delay, tt, left),
            np.interp(front - delay, tt, right),
        ]
    )
    rates = np.gradient(heights, dt, axis=0)
    return heights, rates


def ar1_noise(rng, n: int, sd: float, rho: float = 0.9) -> np.ndarray:
    e = rng.standard_normal((n, 4)) * sd * np.sqrt(1 - rho**2)
    return scipy.signal.lfilter([1.0], [1.0, -rho], e, axis=0)


def truth_car(rng) -> VehicleParameters:
    values = {n: get_value(NOMINAL, n) * float(np.exp(rng.normal(0, 0.08))) for n in DYNAMIC_NAMES}
    return set_values(NOMINAL, values)


def independent_case(
    seed: int, duration_s: float = 90.0, noise_sd_N: float = 20.0, gain_sd: float = 0.0
):
    """(truth car, fit, space, (loads, road, spectra of 15 s blocks)) on one independently
    generated drive at 60 km/h; with ``gain_sd`` each wheel's load is ``1 + g`` times the
    true one, ``g ~ N(0, gain_sd)`` (a gauge's dynamic gain error)."""
    rng = np.random.default_rng(seed)
    truth = truth_car(rng)
    # simulated at 1 kHz (lsim holds the input linear between samples: exact enough there),
    # then every fifth sample: the loads at 200 Hz
    fs = 200.0
    t = np.arange(0.0, duration_s, 1 / 1000.0)
    w, wdot = random_road(rng, t, 60 / 3.6, truth.wheelbase_m)
    y = lsim_loads(truth, t, w, wdot)[::5]
    w = w[::5]
    if gain_sd > 0:  # its own stream: the other draws are those without gain errors
        y = y * (1.0 + np.random.default_rng(seed + 10_000).normal(0.0, gain_sd, 4))
    y = y + ar1_noise(rng, len(y), noise_sd_N)
    static = truth.static_wheel_load_N
    axle = StaticAxleLoads(static[0] + static[1], static[2] + static[3])
    free = tuple(n for n in DYNAMIC_NAMES if "tyre_damping" not in n)
    fixed = {n: get_value(truth, n) for n in DYNAMIC_NAMES if n not in free}
    space = ParameterSpace(with_static_loads(NOMINAL, axle), axle, free, fixed)
    spectra = [section_spectra(0, fs, y, w, (0.5, 20.0))]
    fit = fit_frequency(space, spectra)
    blocks = [
        section_spectra(k, fs, y[rows], w[rows], (0.5, 20.0))
        for k, rows in enumerate(np.array_split(np.arange(len(y)), 6))
    ]
    return truth, fit, space, (y, w, blocks, spectra)


# --------------------------------------------------------------------- model
def test_frequency_response_matches_a_direct_solve():
    f = np.array([0.3, 1.2, 5.0, 12.0, 19.0])
    ours = frequency_response(NOMINAL, f)
    reference = modal_frequency_response(full_car_model(NOMINAL), f).tyre_force_N_per_m
    assert np.allclose(ours, reference, rtol=1e-9, atol=1e-6 * np.abs(reference).max())


def test_static_loads_give_mass_and_cg():
    static = NOMINAL.static_wheel_load_N
    axle = StaticAxleLoads(static[0] + static[1], static[2] + static[3])
    car = with_static_loads(set_values(NOMINAL, {"sprung_mass_kg": 1.0}), axle)
    assert car.sprung_mass_kg == pytest.approx(NOMINAL.sprung_mass_kg, rel=1e-12)
    assert car.cg_to_front_axle_m == pytest.approx(NOMINAL.cg_to_front_axle_m, rel=1e-12)
    with pytest.raises(ValueError):
        with_static_loads(NOMINAL, StaticAxleLoads(100.0, 100.0))  # less than the unsprung


def test_standstill_warp_is_removed():
    rng = np.random.default_rng(4)
    n = 2000
    time = np.arange(n) * 0.01
    speed = np.where((time < 5) | (time > 15), 0.0, 10.0)
    gain = frequency_response(NOMINAL, np.zeros(1))[0].real
    flat = NOMINAL.static_wheel_load_N
    heights = {0: np.array([0.01, -0.004, 0.002, 0.0]), 1: np.array([-0.003, 0.006, 0.0, 0.002])}
    loads = np.tile(flat, (n, 1)) + rng.normal(0, 2.0, (n, 4))
    first, last = time < 5, time > 15
    loads[first] += gain @ heights[0]
    loads[last] += gain @ heights[1]
    static = static_loads(time, speed, loads)
    assert np.abs(static.wheel_load_N / flat - 1).max() > 0.003  # warped: off by > 0.3 %
    corrected = warp_free_loads(static, NOMINAL)  # the road under the car is not needed
    assert np.abs(corrected.wheel_load_N / flat - 1).max() < 1e-3
    # a road plane (heave, pitch, roll) moves no load
    x = np.array([1.0, 1.0, -1.0, -1.0]) * np.array(
        [NOMINAL.cg_to_front_axle_m] * 2 + [NOMINAL.cg_to_rear_axle_m] * 2
    )
    y = np.array([NOMINAL.front.half_track_m, -NOMINAL.front.half_track_m] * 1 + [0.0, 0.0])
    y[2:] = [NOMINAL.rear.half_track_m, -NOMINAL.rear.half_track_m]
    plane = 0.02 + 0.01 * y + 0.005 * x  # heave, roll and pitch of the road plane
    assert np.abs(gain @ plane).max() < 1e-6 * np.abs(gain).max()


def test_a_correlated_pair_is_not_identifiable_only_where_it_is_loose():
    from pipeline.identification.core import worst_offender

    settings = IdentificationSettings()
    names = ("a", "b", "c")
    corr = np.array([[1.0, 0.97, 0.0], [0.97, 1.0, 0.0], [0.0, 0.0, 1.0]])
    tight = np.array([0.006, 0.007, 0.01])  # relative sd: both determined to < 1 %
    assert worst_offender(names, corr * np.outer(tight, tight), settings) is None
    loose = np.array([0.03, 0.04, 0.01])  # 95 % intervals of +-6 and +-8 %
    name, why = worst_offender(names, corr * np.outer(loose, loose), settings)
    assert name == "b" and "correlation 0.970 with a" in why
    flat = np.array([0.006, 0.2, 0.01])  # a flat likelihood wins first
    assert worst_offender(names, np.diag(flat**2), settings)[0] == "b"


def test_static_loads_are_the_first_standstills_not_the_braked_ones():
    """After braking a gauge with hysteresis stands on a branch (the front coming down, the
    rear going up): the last standstill's loads are off by tens of newtons, the first
    standstill's (the car set down before the drive) are not. The static loads are the first
    standstill's; the disagreement widens their uncertainty."""
    rng = np.random.default_rng(8)
    n = 3000
    time = np.arange(n) * 0.01
    speed = np.where((time < 5) | (time > 25), 0.0, 15.0)
    flat = NOMINAL.static_wheel_load_N
    loads = np.tile(flat, (n, 1)) + rng.normal(0, 3.0, (n, 4))
    branch = np.array([-47.0, -40.0, 43.0, 38.0])  # a hysteresis branch after braking
    loads[time > 25] += branch
    static = static_loads(time, speed, loads)
    assert static.n_runs == 2
    assert np.abs(static.wheel_load_N / flat - 1).max() < 5e-4
    assert np.all(static.wheel_load_sd_N > 0.5 * np.abs(branch) / np.sqrt(2) / np.sqrt(2))
    # averaging both standstills would have been off by half the branch offset
    assert np.abs(0.5 * branch / flat).max() > 0.007


# --------------------------------------------------------------------- independent generator
@pytest.mark.parametrize("seed", [11, 12])
def test_independent_generator_parameters_within_tolerance(seed):
    truth, fit, space, _ = independent_case(seed)
    found = space.vehicle(fit.theta)
    for name in space.free:
        error = get_value(found, name) / get_value(truth, name) - 1
        tolerance = 0.10 if "damping" in name else 0.05
        assert abs(error) < tolerance, (name, error)


@pytest.mark.slow  # 20 seeds, two fits each: ~2 min on a quiet machine
def test_independent_generator_intervals_cover_the_truth_with_gauge_gain_errors():
    """Each wheel's load carries a dynamic gain error (1 % sd, as a gauge's hysteresis gives
    on the synthetic chain), which the likelihood cannot see: its sandwich intervals alone
    under-cover; with the jackknife over 15 s blocks and the gain nuisance
    (``load_gain_sd``) the 95 % intervals cover the truth in 90-99 % of the cases."""
    import scipy.stats

    from pipeline.identification.core import (
        combined_covariance,
        gain_sensitivity,
        jackknife_covariance,
    )

    gain_sd = 0.01
    covered, likelihood_only = {}, {}
    for seed in range(100, 120):
        truth, fit, space, (_, _, blocks, spectra) = independent_case(seed, gain_sd=gain_sd)
        sandwich = fit.covariance()
        jackknife, _ = jackknife_covariance(space, blocks, fit.theta, 1.0)
        cov, dof = combined_covariance(sandwich, jackknife, len(blocks))
        sensitivity = gain_sensitivity(spectra, fit)
        cov = cov + gain_sd**2 * sensitivity @ sensitivity.T
        se, se_l = np.sqrt(np.diag(cov)), np.sqrt(np.diag(sandwich))
        for j, name in enumerate(space.free):
            true_theta = np.log(get_value(truth, name) / get_value(space.reference, name))
            z = 1.96 if not np.isfinite(dof[j]) else scipy.stats.t.ppf(0.975, dof[j])
            error = abs(fit.theta[j] - true_theta)
            covered.setdefault(name, []).append(error <= z * se[j])
            likelihood_only.setdefault(name, []).append(error <= 1.96 * se_l[j])
    shares = {name: float(np.mean(hits)) for name, hits in covered.items()}
    for name, share in shares.items():
        assert 0.85 <= share <= 1.0, (name, share)
    assert 0.90 <= np.mean(list(shares.values())) <= 0.99, shares
    assert np.mean([np.mean(h) for h in likelihood_only.values()]) < 0.85


def test_predicted_load_equals_the_response_matrix_times_the_road():
    rng = np.random.default_rng(3)
    f = np.linspace(0.5, 20.0, 50)
    road = rng.standard_normal((50, 4)) + 1j * rng.standard_normal((50, 4))
    direct = np.einsum("fij,fj->fi", frequency_response(NOMINAL, f), road)
    assert np.allclose(predicted_load(NOMINAL, f, road), direct, rtol=1e-10, atol=1e-6)


def test_time_domain_output_error_agrees_with_the_whittle_fit():
    """The second estimator: exact time stepping, band-passed output error, Newey-West
    sandwich. Both find the truth; the Whittle fit is kept (faster, exact continuous model,
    coloured-noise weighting), the two agree within their uncertainty."""
    truth, fit, space, (y, w, _, _) = independent_case(21, duration_s=40.0)
    band = (0.5, 20.0)
    record = SectionRecord(band_pass(y, 1 / 200.0, band), w, 1 / 200.0, 0)
    time_fit = fit_time(space, [record], band, theta0=fit.theta)
    se_f = np.sqrt(np.diag(fit.covariance()))
    se_t = np.sqrt(np.diag(time_fit.covariance))
    for j, name in enumerate(space.free):
        true = np.log(get_value(truth, name) / get_value(space.reference, name))
        assert abs(time_fit.theta[j] - true) < 4 * se_t[j] + 0.01, name
        assert abs(time_fit.theta[j] - fit.theta[j]) < 3 * np.hypot(se_f[j], se_t[j]) + 0.01, name
    # sandwich and information agree on the scale of the uncertainty (within a factor 3)
    assert np.all(se_t < 3 * se_f) and np.all(se_f < 3 * se_t)


def test_identify_command_needs_the_segment_outputs(sandbox, capsys):
    from pipeline.cli import main

    assert main(["--root", str(sandbox), "identify", "--drive", "sample-expressway-b"]) == 2
    assert "processed/smoothed" in capsys.readouterr().err
    assert not (sandbox / "processed" / "identification").exists()


# --------------------------------------------------------------------- the synthetic truth car
def _synthetic(
    road_class: str,
    seed: int,
    speeds=(40.0, 60.0, 80.0),
    length=600.0,
    noise=60.0,
):
    """DriveData of a pipeline-synth drive: its truth loads plus white noise (``noise`` N, the
    size of the calibrated loads' error on a gauge with hysteresis), its profile as a survey
    would give it (every 0.1 m, 0.2 mm noise), its own distance (the alignment's errors left
    out), sections of the speed plan."""
    from pipeline.synth.drive import DriveSpec, synthesize_drive

    spec = DriveSpec(
        drive_id="t", road_class=road_class, seed=seed, speeds_kmh=speeds, section_length_m=length
    )
    truth = synthesize_drive(spec, NOMINAL).truth
    rng = np.random.default_rng(seed)
    d = truth.distance_m
    edges = [np.searchsorted(d, k * length) for k in range(len(speeds) + 1)]
    edges[-1] = len(d)
    sections = pd.DataFrame(
        {
            "section_id": np.arange(len(speeds)),
            "start_index": edges[:-1],
            "end_index": edges[1:],
            "nominal_speed_kmh": list(speeds),
        }
    )
    survey = slice(None, None, 2)  # the generator's 0.05 m grid
    tracks = {
        k: v[survey] + rng.normal(0, 0.2e-3, v[survey].shape) for k, v in truth.profile_m.items()
    }
    data = DriveData(
        time_s=truth.time_s,
        speed_mps=truth.speed_mps,
        road_distance_m=d,
        load_N=truth.load_N + rng.normal(0, noise, truth.load_N.shape),
        load_sd_N=None,
        profile_distance_m=truth.profile_distance_m[survey],
        left_height_m=tracks["left"],
        right_height_m=tracks["right"],
        sections=sections,
    )
    return truth, data


@pytest.fixture(scope="module")
def synthetic_b():
    truth, data = _synthetic("B", 5)
    result = identify(data, NOMINAL, IdentificationSettings(tyre_models=("point", "line_static")))
    return truth, result


def test_synthetic_truth_car_is_found(synthetic_b):
    truth, result = synthetic_b
    car = truth.vehicle
    assert result.tyre_model == "line_static"  # the generator's contact model
    assert abs(result.static.total_mass_kg / car.total_mass_kg - 1) < 0.01
    assert np.abs(result.static.wheel_load_N / truth.static_load_N - 1).max() < 0.01
    for name, e in result.estimates.items():
        if not e.identifiable or e.source != "dynamic":
            continue
        error = e.value / get_value(car, name) - 1
        if "stiffness" in name:
            assert abs(error) < 0.05, (name, error)
        if "suspension_damping" in name:
            assert abs(error) < 0.10, (name, error)
    validation = result.validation
    assert (validation["identified_dlc_relative_error"] < 0.05).all()
    assert validation["identified_nrmse"].mean() <= 0.5 * validation["nominal_nrmse"].mean()


def test_json_shape_and_vehicle_file(synthetic_b):
    _, result = synthetic_b
    payload = to_json(result, "t")
    assert payload["drive_id"] == "t" and payload["tyre_model"] == result.tyre_model
    vehicle = payload["vehicle"]
    for key in ("sprung_mass_kg", "roll_inertia_kg_m2", "cg_to_front_axle_m"):
        assert set(vehicle[key]) >= {"value", "sd", "identifiable"}
    for axle in ("front", "rear"):
        leaves = vehicle["axles"][axle]
        assert len(leaves) == 8  # every leaf of the file
        assert leaves["half_track_m"]["identifiable"] is False
        assert leaves["half_track_m"]["value"] == NOMINAL.axle(axle).half_track_m
    names = payload["correlation"]["names"]
    matrix = np.array(payload["correlation"]["matrix"])
    assert matrix.shape == (len(names), len(names))
    assert np.allclose(np.diag(matrix), 1.0)
    v = payload["validation"]
    assert v["sections"] == [1]
    assert v["dlc_relative_error"]["identified"] < v["dlc_relative_error"]["nominal"]
    car = VehicleParameters.from_mapping(to_vehicle_mapping(result, "t"), "identified")
    assert car.total_mass_kg == pytest.approx(result.static.total_mass_kg, rel=1e-9)


def test_flat_road_leaves_a_parameter_undetermined():
    # 200 m at 40 km/h on a class A road: the tyre dampings' 95 % intervals exceed +-20 %
    _, data = _synthetic("A", 6, speeds=(40.0,), length=200.0)
    settings = IdentificationSettings(
        train_speeds_kmh=(40.0,), tyre_models=("line_static",), estimate_tyre_damping=True
    )
    result = identify(data, NOMINAL, settings)
    missing = [n for n in DYNAMIC_NAMES if not result.estimates[n].identifiable]
    assert missing
    for name in missing:
        e = result.estimates[name]
        assert e.value == get_value(NOMINAL, name) and e.sd is None
        assert "relative standard error" in e.reason or "correlation" in e.reason
    assert not set(missing) & set(result.correlation_names)


def test_no_training_section_leaves_every_dynamic_parameter_at_its_file_value():
    """A drive without sections of the training classes (a short imported drive, another speed
    plan) still gets its statics; the dynamic parameters say why they were not estimated."""
    _, data = _synthetic("B", 7, speeds=(40.0,), length=200.0)
    result = identify(data, NOMINAL, IdentificationSettings(train_speeds_kmh=(120.0,)))
    dynamic = [e for n, e in result.estimates.items() if n in DYNAMIC_NAMES]
    assert dynamic and all(not e.identifiable and e.sd is None for e in dynamic)
    assert all("train_speeds_kmh" in e.reason for e in dynamic)
    assert all(
        e.value == get_value(NOMINAL, n) for n, e in result.estimates.items() if n in DYNAMIC_NAMES
    )


def test_estimates_are_dataclass_complete(synthetic_b):
    _, result = synthetic_b
    assert {f.name for f in dataclasses.fields(result.estimates["sprung_mass_kg"])} >= {
        "value",
        "sd",
        "identifiable",
    }


@pytest.mark.slow  # four short drives through the whole chain: ~40 s under xdist
def test_whole_chain_on_four_drives_meets_the_limits_and_covers_the_truth():
    """synth -> ingest -> calibrate -> loads -> smooth -> segment -> identify, in process, on
    one drive of each road class (B, C) and road record (survey, on-car): the data chain's own
    errors (gauges and their hysteresis, drift, smoothing, survey noise, the distance map)
    included. The bench case ``identify_chain`` runs the same on 24 longer drives."""
    from pipeline.bench.case_identify_chain import (
        DLC_LIMIT,
        chain_specs,
        limit_of,
        run_chain_drive,
        summarise,
    )

    drives = [run_chain_drive(spec) for spec in chain_specs(4, section_length_m=400.0)]
    for d in drives:
        for name, error in d.errors.items():
            limit = limit_of(name)
            if limit is not None:
                assert abs(error) <= limit, (d.drive_id, d.road_source, name, error)
        # no parameter silently dropped on a drive that carries them all
        assert not d.not_identifiable, (d.drive_id, d.not_identifiable)
        # held out: the identified car as close to the measured DLC as the truth car is
        for key, error in d.dlc_error.items():
            assert error <= max(DLC_LIMIT, d.dlc_error_truth[key] + 0.01), (d.drive_id, key)
        # at the floor the measurement's own errors leave, and well below the file car
        assert d.nrmse_identified <= 1.05 * d.nrmse_truth, d.drive_id
        assert d.nrmse_identified < d.nrmse_nominal, d.drive_id
    summary = summarise(drives)
    # 4 drives x 17 intervals: 95 % intervals miss about 3; 8 misses is p < 0.01
    assert summary["coverage_overall"] >= 0.88, summary["coverage_overall"]


def test_too_little_driving_estimates_nothing_dynamic():
    _, data = _synthetic("B", 8, speeds=(40.0, 60.0, 80.0), length=50.0)
    settings = IdentificationSettings(tyre_models=("point",), min_train_s=1000.0)
    result = identify(data, NOMINAL, settings)
    for name in DYNAMIC_NAMES:
        e = result.estimates[name]
        assert not e.identifiable and e.value == get_value(NOMINAL, name)
        assert "min_train_s" in e.reason
    assert result.estimates["sprung_mass_kg"].identifiable
    payload = to_json(result, "t")
    assert payload["correlation"]["names"] == [] and payload["validation"]["sections"] == [1]
