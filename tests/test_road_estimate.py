"""Road profile from the wheel loads: the filter's algebra, the band, and known truth.

Truth comes from two generators: :mod:`pipeline.synth` (the pipeline's own 7-DOF car with
line-contact tyres, ISO 8608 two-track roads) and one written here, independent of the
pipeline: two half cars (one per track, equations written out below) simulated with
``scipy.signal.lsim`` over a random road made here with its own PSD (waviness 2.5, tracks
uncorrelated), a line-contact average done with a cumulative sum, AR(1) load noise and a
gain error per gauge.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.fft
import scipy.linalg
import scipy.signal

from pipeline.config import RoadEstimateSettings
from pipeline.identification.settings import IdentificationSettings
from pipeline.io.vehicle import read_vehicle_file
from pipeline.road.iri import iri
from pipeline.road.psd import ISO8608_GD_N0_M3, iso8608_class
from pipeline.road_estimate.estimate import (
    Band,
    band_limit,
    band_response,
    estimate_road,
    section_roughness,
)
from pipeline.road_estimate.model import (
    ROAD,
    RoadPrior,
    augmented_model,
    filter_smooth,
    lyapunov,
    posterior_error_draws,
    riccati,
    road_psd,
    simulate_prior,
    steady_gains,
    transfer_matrix,
)
from pipeline.synth.drive import DriveSpec, synthesize_drive
from pipeline.vehicle.tyre import contact_length_m, static_deflection_m

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = read_vehicle_file(ROOT / "raw" / "vehicles" / "sample-sedan.yaml")
GRID = 0.05
AR = 0.8
#: The loads' gain nuisance the stage propagates (identification.load_gain_sd).
LOAD_GAIN_SD = IdentificationSettings().load_gain_sd
#: Mean 95 % interval half-width (relative) above which the intervals would be useless.
MAX_MEAN_HALF_WIDTH = 0.05


def _model(speed=22.0, gd=64e-6, r=400.0, vehicle=NOMINAL):
    return augmented_model(vehicle, speed, 0.005, RoadPrior(gd, 80.0, 0.5), r)


# ------------------------------------------------------------------------ filter algebra
def test_riccati_solution_satisfies_the_filter_riccati_equation():
    m = _model()
    g = steady_gains(m)
    phi, q, h = m.transition, m.process_covariance, m.observation
    pp = g.predicted_covariance
    s = h @ pp @ h.T + m.measurement_variance_N2 * np.eye(4)
    rhs = phi @ pp @ phi.T - phi @ pp @ h.T @ np.linalg.solve(s, h @ pp @ phi.T) + q
    assert np.abs(rhs - pp).max() < 1e-8 * np.abs(pp).max()
    # the steady filter is stable and the smoother's gain too
    closed = (np.eye(pp.shape[0]) - g.gain @ h) @ phi
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0
    assert np.max(np.abs(np.linalg.eigvals(g.smoother_gain))) < 1.0


def test_doubling_solvers_agree_with_scipy_on_a_well_scaled_system():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(6, 6))
    a *= 0.9 / np.max(np.abs(np.linalg.eigvals(a)))
    w = rng.normal(size=(6, 6))
    w = w @ w.T
    assert np.allclose(lyapunov(a, w), scipy.linalg.solve_discrete_lyapunov(a, w), rtol=1e-9)
    h = rng.normal(size=(2, 6))
    expected = scipy.linalg.solve_discrete_are(a.T, h.T, w, np.eye(2))
    assert np.allclose(riccati(a, h, w), expected, rtol=1e-8, atol=1e-10)
    with pytest.raises(ValueError):
        lyapunov(1.1 * np.eye(2), np.eye(2))


def test_frequency_domain_posterior_draws_have_the_rts_smoother_covariance():
    # two computations of one posterior: the time-domain steady RTS covariance and the
    # spectral matrix (S_w^-1 + G^H G / S_v)^-1 the draws are synthesised from. They agree on
    # the total variance (dominated by the long waves the loads do not see) within 20 %; the
    # draws come out 5-15 % low, and lower still in the 1-10 Hz band (see the stage docs)
    m = _model()
    n = 2**15
    f = np.fft.rfftfreq(n, m.sample_interval_s)
    draws = posterior_error_draws(
        transfer_matrix(m, f),
        road_psd(m, f),
        m.measurement_variance_N2 * m.sample_interval_s,
        n,
        1.0 / m.sample_interval_s,
        np.random.default_rng(0),
        40,
    )
    expected = np.diag(steady_gains(m).smoothed_covariance)[ROAD]
    ratio = draws.var(axis=(0, 1)) / expected
    assert np.all((ratio > 0.8) & (ratio < 1.1)), ratio
    # the prior alone (no loads: G = 0) is the stationary covariance of the road states
    prior = posterior_error_draws(
        0 * transfer_matrix(m, f), road_psd(m, f), 1.0, n, 200.0, np.random.default_rng(1), 40
    )
    stationary = np.diag(lyapunov(m.transition, m.process_covariance))[ROAD]
    assert np.allclose(prior.var(axis=(0, 1)), stationary, rtol=0.1)


def test_smoother_error_on_paths_simulated_from_the_model_matches_its_covariance():
    # Monte Carlo: paths and loads drawn from the model, smoothed; the error's variance per
    # road state is the steady smoothed covariance (within the sampling scatter, 15 %)
    m = _model(r=400.0)
    gains = steady_gains(m)
    states, loads = simulate_prior(m, 12000, np.random.default_rng(3), 24)
    _, smoothed = filter_smooth(m, gains, loads)
    error = (smoothed - states)[:, ROAD][1000:-1000]
    ratio = error.var(axis=(0, 2)) / np.diag(gains.smoothed_covariance)[ROAD]
    assert np.all(np.abs(ratio - 1) < 0.15), ratio
    # and the smoother beats the filter and the prior
    assert np.all(np.diag(gains.smoothed_covariance) <= np.diag(gains.filtered_covariance) + 1e-18)


def test_road_prior_has_the_iso8608_spectrum_inside_its_band():
    speed, gd = 20.0, 256e-6
    m = _model(speed=speed, gd=gd)
    n = np.array([0.05, 0.1, 0.3])  # cycles/m, inside 1/80 .. 1/0.5
    two_sided_time = road_psd(m, n * speed)
    one_sided_distance = 2 * two_sided_time * speed
    iso = gd * (0.1 / n) ** 2
    lags = (1 + (1 / (80 * n)) ** 2) * (1 + (0.5 * n) ** 2)
    assert np.allclose(one_sided_distance * lags, iso, rtol=1e-9)


# ------------------------------------------------------------------------------- band
def test_band_response_is_half_at_the_edges_and_undoes_the_contact_average_inside():
    band = Band(0.5, 80.0, "settings", "settings")
    edges = band_response(np.array([1 / 80.0, 1 / 0.5]), band)
    assert np.allclose(edges, 0.5, atol=1e-12)
    mid = np.array([0.1, 0.5])
    assert np.allclose(band_response(mid, band), 1.0, atol=1e-3)
    corrected = band_response(mid, band, contact_m=0.2)
    assert np.allclose(corrected * np.sinc(mid * 0.2), band_response(mid, band))
    # beyond the band nothing is amplified
    assert band_response(np.array([4.0]), band, 0.2)[0] == band_response(np.array([4.0]), band)[0]
    assert band_response(np.array([4.0]), band)[0] < 0.01


def test_band_limit_removes_out_of_band_waves_and_keeps_those_inside():
    x = np.arange(0, 2000, GRID)
    inside = np.sin(2 * np.pi * x / 10.0)
    outside = np.sin(2 * np.pi * x / 400.0) + 0.3 * np.sin(2 * np.pi * x / 0.2)
    out = band_limit(inside + outside, GRID, Band(0.5, 80.0, "", ""))
    core = slice(4000, -4000)
    assert np.abs(out[core] - inside[core]).max() < 0.01


@pytest.mark.parametrize("shape", [(3001,), (7, 1999)])
@pytest.mark.parametrize("contact_m", [0.0, 0.15])
def test_band_limit_is_the_filtered_mirror_extension(shape, contact_m):
    # reference: the profile held to the transform length, extended by its mirror image, filtered
    # by an rfft / irfft of the doubled length (what the DCT form stands for)
    h = np.cumsum(np.random.default_rng(5).normal(size=shape), axis=-1) * 1e-3
    band = Band(0.4, 60.0, "", "")
    m = shape[-1]
    m_fast = m
    while scipy.fft.next_fast_len(2 * m_fast, real=True) != 2 * m_fast:
        m_fast += 1
    padded = np.concatenate([h, np.repeat(h[..., -1:], m_fast - m, axis=-1)], axis=-1)
    mirrored = np.concatenate([padded, padded[..., ::-1]], axis=-1)
    n = np.fft.rfftfreq(2 * m_fast, GRID)
    spectrum = np.fft.rfft(mirrored, axis=-1) * band_response(n, band, contact_m)
    expected = np.fft.irfft(spectrum, 2 * m_fast, axis=-1)[..., :m]
    out = band_limit(h, GRID, band, contact_m)
    assert out.shape == h.shape
    assert np.abs(out - expected).max() <= 1e-12 * np.abs(expected).max()


# ------------------------------------------------------------------------- known truth
def _fixed_sections(distance, length):
    rows = []
    for i, a in enumerate(np.arange(0.0, distance[-1] - 0.5 * length, length)):
        b = min(a + length, distance[-1])
        rows.append(
            {
                "section_id": i,
                "start_m": a,
                "end_m": b,
                "start_index": int(np.searchsorted(distance, a)),
                "end_index": int(np.searchsorted(distance, b)),
            }
        )
    return pd.DataFrame(rows)


def _compare(estimate, tables, true_heights):
    """Estimated vs true IRI (truth band-limited per section with the section's band)."""
    by_section, by_interval = tables
    grid = estimate.distance_m
    bands = {f.section_id: f.band for f in estimate.fits}
    limited = {}
    for track, h in true_heights.items():
        out = np.full(grid.size, np.nan)
        for sid, band in bands.items():
            mine = estimate.section_id == sid
            out[mine] = band_limit(h - h.mean(), GRID, band)[mine]
        limited[track] = out

    runs = {}
    for track, h in limited.items():
        ok = np.isfinite(h)
        runs[track] = iri(grid[ok], h[ok])  # one Golden Car run per track, as the estimate's

    def truth(frame):
        values = np.full(len(frame), np.nan)
        for track, run in runs.items():
            mine = (frame["track"] == track).to_numpy()
            values[mine] = run.iri_in_ranges(
                frame["start_m"].to_numpy(dtype=float)[mine],
                frame["end_m"].to_numpy(dtype=float)[mine],
            )
        return values

    out = []
    for frame in (by_section, by_interval):
        frame = frame.assign(true_iri=truth(frame))
        out.append(frame[frame["track"] != "mean"])
    return out, limited


def _coherence(estimate, limited, fits, min_speed_mps):
    values = []
    for fit in fits:
        if fit.speed_mps < min_speed_mps:
            continue
        mine = estimate.section_id == fit.section_id
        for track in ("left", "right"):
            est, true = estimate.height_m[track][mine], limited[track][mine]
            ok = np.isfinite(est) & np.isfinite(true)
            f, c = scipy.signal.coherence(est[ok], true[ok], fs=1 / GRID, nperseg=2048)
            band = (f >= 1 / 20.0) & (f <= 1.0)
            values.append(float(c[band].min()))
            # coherence is blind to the sign (a mirrored road has the same IRI too)
            assert np.corrcoef(est[ok], true[ok])[0, 1] > 0.9
    return values


def _synth_case(road_class, seed, speeds, noise_sd=20.0, gain_sd=0.005, truth_rate_hz=400.0):
    spec = DriveSpec(
        "t", road_class=road_class, seed=seed, speeds_kmh=speeds, truth_rate_hz=truth_rate_hz
    )
    drive = synthesize_drive(spec, NOMINAL)
    truth = drive.truth
    rng = np.random.default_rng(seed + 100)
    # gauge-like errors: a gain error per wheel and white noise
    gains = 1 + gain_sd * rng.standard_normal(4)
    loads = truth.load_N * gains + noise_sd * rng.standard_normal(truth.load_N.shape)
    sections = _fixed_sections(truth.distance_m, 2000.0)
    settings = RoadEstimateSettings()
    estimate = estimate_road(
        truth.time_s,
        truth.distance_m,
        truth.speed_mps,
        loads,
        sections,
        truth.vehicle,
        settings,
        load_gain_sd=LOAD_GAIN_SD,
    )
    tables = section_roughness(
        estimate, sections, settings.interval_m, settings.iri_systematic_floor_relative_sd
    )
    heights = {
        t: np.interp(estimate.distance_m, truth.profile_distance_m, truth.profile_m[t])
        for t in ("left", "right")
    }
    (by_section, by_interval), limited = _compare(estimate, tables, heights)
    return estimate, by_section, by_interval, limited


def _summary(by_section, by_interval):
    err_s = (by_section["iri_m_per_km"] / by_section["true_iri"] - 1).abs()
    err_i = (by_interval["iri_m_per_km"] / by_interval["true_iri"] - 1).abs()
    cover = (by_section["iri_low_m_per_km"] <= by_section["true_iri"]) & (
        by_section["true_iri"] <= by_section["iri_high_m_per_km"]
    )
    return err_s, err_i, cover


def _half_width(frame):
    """Relative 95 % interval half-width per row."""
    return (frame["iri_high_m_per_km"] - frame["iri_low_m_per_km"]) / (2 * frame["iri_m_per_km"])


@pytest.mark.parametrize(
    ("road_class", "seed", "speeds"), [("B", 11, (60.0, 100.0)), ("D", 12, (40.0, 80.0))]
)
def test_synthetic_drives_iri_class_intervals_and_coherence(road_class, seed, speeds):
    estimate, by_section, by_interval, limited = _synth_case(road_class, seed, speeds)
    err_s, err_i, cover = _summary(by_section, by_interval)
    assert err_s.max() < 0.10, (road_class, err_s.max())
    assert err_i.max() < 0.15, (road_class, err_i.max())
    assert cover.mean() >= 0.9
    # the gain nuisance is in the intervals, and they stay useful
    assert (by_section["iri_parameter_relative_sd"] > 0.3 * LOAD_GAIN_SD).all()
    assert _half_width(by_section).mean() < MAX_MEAN_HALF_WIDTH
    # the in-band sd states the error of the band-limited estimate against the band-limited
    # truth (the smoother's per-point sd is mostly long waves the band removes)
    ratios = []
    for fit in estimate.fits:
        mine = estimate.section_id == fit.section_id
        for track in ("left", "right"):
            error = estimate.height_m[track][mine] - limited[track][mine]
            stated = estimate.height_band_sd_m[track][mine]
            ok = np.isfinite(error) & np.isfinite(stated)
            ratios.append(np.sqrt(np.mean(error[ok] ** 2)) / np.mean(stated[ok]))
            assert np.mean(stated[ok]) < np.nanmean(estimate.height_sd_m[track][mine])
    print(f"\n{road_class}: in-band error rms / stated in-band sd {np.round(ratios, 2)}")
    assert 0.5 < min(ratios) and max(ratios) < 2.0, ratios
    assert (by_section["iso8608_class"] == road_class).mean() >= 0.9
    coherence = _coherence(estimate, limited, estimate.fits, 60 / 3.6 - 0.5)
    assert coherence and min(coherence) > 0.9
    # the band is stated on every row
    assert by_section["band_shortest_m"].ge(0.5).all()
    assert (by_section["band_longest_m"] <= 80.0).all()


# ------------------------------------------------------------- independent generator
def _half_car_matrices(m, i_y, a, b, mu_f, mu_r, ks_f, ks_r, cs_f, cs_r, kt_f, kt_r, ct_f, ct_r):
    """State space of a half car (heave z, pitch theta, z_uf, z_ur), written out here.

    Pitch positive lowers the front: the body at the front axle moves z - a theta, at the
    rear z + b theta. Inputs [w_f, w_r, w_f', w_r'], outputs the two tyre forces.
    """
    mass = np.diag([m, i_y, mu_f, mu_r])
    attach = np.array([[1.0, -a], [1.0, b]])  # body corner displacement per (z, theta)
    ks, cs = np.diag([ks_f, ks_r]), np.diag([cs_f, cs_r])
    kt, ct = np.diag([kt_f, kt_r]), np.diag([ct_f, ct_r])
    stiff = np.block([[attach.T @ ks @ attach, -attach.T @ ks], [-ks @ attach, ks + kt]])
    damp = np.block([[attach.T @ cs @ attach, -attach.T @ cs], [-cs @ attach, cs + ct]])
    minv = np.linalg.inv(mass)
    a_mat = np.block([[np.zeros((4, 4)), np.eye(4)], [-minv @ stiff, -minv @ damp]])
    select = np.vstack([np.zeros((2, 2)), np.eye(2)])  # tyre forces act on the unsprung dofs
    b_mat = np.vstack([np.zeros((4, 4)), minv @ select @ np.hstack([kt, ct])])
    c_mat = np.hstack([np.zeros((2, 2)), -kt, np.zeros((2, 2)), -ct])
    d_mat = np.hstack([kt, ct])
    return a_mat, b_mat, c_mat, d_mat


def _full_car_matrices(vehicle):
    """State space of the 7-DOF car written out from Newton's laws, independent of pipeline.vehicle.

    Coordinates: heave z (up), roll phi (lifts the left side), pitch theta (lowers the front),
    wheel heights z_u (FL FR RL RR). Corner i sits at (x_i, y_i) from the CG (x forward, y
    left); the body at corner i moves z + y_i phi - x_i theta. Suspension force on the body
    f_i = -k (z_b,i - z_u,i) - c (z_b,i' - z_u,i'); tyre force k_t (w - z_u) + c_t (w' - z_u').
    """
    f, r = vehicle.front, vehicle.rear
    a, b = vehicle.cg_to_front_axle_m, vehicle.cg_to_rear_axle_m
    corners = [(a, f.half_track_m, f), (a, -f.half_track_m, f), (-b, r.half_track_m, r)]
    corners.append((-b, -r.half_track_m, r))
    n_dof = 7
    mass = np.diag(
        [
            vehicle.sprung_mass_kg,
            vehicle.roll_inertia_kg_m2,
            vehicle.pitch_inertia_kg_m2,
            *(c[2].unsprung_mass_kg for c in corners),
        ]
    )
    stiff, damp = np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof))
    b_w, b_d = np.zeros((n_dof, 4)), np.zeros((n_dof, 4))
    for i, (x_i, y_i, axle) in enumerate(corners):
        # relative stroke z_b,i - z_u,i = e . q
        e = np.zeros(n_dof)
        e[:3] = (1.0, y_i, -x_i)
        e[3 + i] = -1.0
        stiff += axle.suspension_stiffness_N_per_m * np.outer(e, e)
        damp += axle.suspension_damping_Ns_per_m * np.outer(e, e)
        stiff[3 + i, 3 + i] += axle.tyre_stiffness_N_per_m
        damp[3 + i, 3 + i] += axle.tyre_damping_Ns_per_m
        b_w[3 + i, i] = axle.tyre_stiffness_N_per_m
        b_d[3 + i, i] = axle.tyre_damping_Ns_per_m
    minv = np.linalg.inv(mass)
    a_mat = np.block([[np.zeros((n_dof, n_dof)), np.eye(n_dof)], [-minv @ stiff, -minv @ damp]])
    b_mat = np.vstack([np.zeros((n_dof, 8)), minv @ np.hstack([b_w, b_d])])
    kt = np.diag([c[2].tyre_stiffness_N_per_m for c in corners])
    ct = np.diag([c[2].tyre_damping_Ns_per_m for c in corners])
    c_mat = np.hstack([np.zeros((4, 3)), -kt, np.zeros((4, 3)), -ct])
    d_mat = np.hstack([kt, ct])
    return a_mat, b_mat, c_mat, d_mat


def _test_road(length_m, dx, gd_n0, waviness, rng):
    """A random track from its own PSD Gd(n0) (n / 0.1)^-w, by filtering white noise."""
    n = int(length_m / dx)
    white = rng.standard_normal(n)
    freq = np.fft.rfftfreq(n, dx)
    psd = np.zeros_like(freq)
    ok = freq >= 0.005
    psd[ok] = gd_n0 * (freq[ok] / 0.1) ** (-waviness)
    # one-sided PSD G: a white sequence of variance 1 filtered by sqrt(G fs / 2)
    return np.fft.irfft(np.fft.rfft(white) * np.sqrt(psd / (2 * dx)), n)


def _independent_drive(speeds_kmh, seed, section_m=2000.0, dynamics="full_car", fs=200.0):
    rng = np.random.default_rng(seed)
    vehicle = replace(NOMINAL, vehicle_id="independent")
    if dynamics == "half_cars":
        vehicle = replace(
            NOMINAL,
            vehicle_id="half-cars",
            # roll inertia m t^2, equal half tracks: the 7-DOF car nearest to two half cars
            # (they still differ: the half cars pitch on their own, the car as one)
            roll_inertia_kg_m2=NOMINAL.sprung_mass_kg * NOMINAL.front.half_track_m**2,
            rear=replace(NOMINAL.rear, half_track_m=NOMINAL.front.half_track_m),
        )
    dx = 0.01
    length = section_m * len(speeds_kmh) + 200.0
    gd = ISO8608_GD_N0_M3["C"] * 0.8
    tracks = {t: _test_road(length, dx, gd, 2.5, rng) for t in ("left", "right")}
    road_x = np.arange(tracks["left"].size) * dx - 100.0
    # speed: constant per section, smooth steps between
    plan_x = np.arange(len(speeds_kmh) + 1) * section_m
    distance, t_x = [0.0], 0.0
    while distance[-1] < plan_x[-1]:
        k = min(int(distance[-1] // section_m), len(speeds_kmh) - 1)
        speed = speeds_kmh[k] / 3.6 * (1 + 0.01 * np.sin(0.2 * t_x))
        distance.append(distance[-1] + speed / fs)
        t_x += 1 / fs
    x = np.asarray(distance)
    time = np.arange(x.size) / fs
    speed = np.gradient(x, time)
    _a_mat, _b_mat, _c_mat, _d_mat = [], [], [], []
    contact = {}
    for axle, wheel in (("front", 0), ("rear", 2)):
        static = vehicle.static_wheel_load_N[wheel]
        ax = vehicle.axle(axle)
        contact[axle] = float(
            contact_length_m(
                static_deflection_m(static, ax.tyre_stiffness_N_per_m), ax.tyre_radius_m
            )
        )

    def line_average(h, length_m):
        k = max(round(length_m / dx), 1)
        c = np.concatenate([[0.0], np.cumsum(h)])
        out = h.copy()
        half = k // 2
        out[half : h.size - k + half + 1] = (c[k:] - c[:-k]) / k
        return out

    w, wd = {}, {}
    for side, (front_col, rear_col) in (("left", (0, 2)), ("right", (1, 3))):
        w[front_col] = np.interp(x, road_x, line_average(tracks[side], contact["front"]))
        w[rear_col] = np.interp(
            x - vehicle.wheelbase_m, road_x, line_average(tracks[side], contact["rear"])
        )
    for k in range(4):
        w[k] = w[k] - w[k][0]  # start at rest in equilibrium
        wd[k] = np.gradient(w[k], time)
    loads = np.empty((x.size, 4))
    if dynamics == "full_car":
        u = np.column_stack([*(w[k] for k in range(4)), *(wd[k] for k in range(4))])
        _, loads, _ = scipy.signal.lsim(
            scipy.signal.StateSpace(*_full_car_matrices(vehicle)), u, time
        )
    else:
        f, r = vehicle.front, vehicle.rear
        system = scipy.signal.StateSpace(
            *_half_car_matrices(
                vehicle.sprung_mass_kg / 2,
                vehicle.pitch_inertia_kg_m2 / 2,
                vehicle.cg_to_front_axle_m,
                vehicle.cg_to_rear_axle_m,
                f.unsprung_mass_kg,
                r.unsprung_mass_kg,
                f.suspension_stiffness_N_per_m,
                r.suspension_stiffness_N_per_m,
                f.suspension_damping_Ns_per_m,
                r.suspension_damping_Ns_per_m,
                f.tyre_stiffness_N_per_m,
                r.tyre_stiffness_N_per_m,
                f.tyre_damping_Ns_per_m,
                r.tyre_damping_Ns_per_m,
            )
        )
        for front_col, rear_col in ((0, 2), (1, 3)):
            u = np.column_stack([w[front_col], w[rear_col], wd[front_col], wd[rear_col]])
            _, y, _ = scipy.signal.lsim(system, u, time)
            loads[:, front_col], loads[:, rear_col] = y[:, 0], y[:, 1]
    static = vehicle.static_wheel_load_N
    # measurement: gain error per gauge, AR(1) noise (correlated over ~25 ms)
    noise = scipy.signal.lfilter([1.0], [1.0, -AR], 15.0 * rng.standard_normal(loads.shape), axis=0)
    measured = (static + loads) * (1 + 0.005 * rng.standard_normal(4)) + noise
    heights = {t: tracks[t] for t in tracks}
    return vehicle, time, x, speed, measured, road_x, heights, gd


def _independent_case(speeds, seed, dynamics):
    vehicle, time, x, speed, loads, road_x, heights, gd = _independent_drive(
        speeds, seed, dynamics=dynamics
    )
    sections = _fixed_sections(x, 2000.0)
    settings = RoadEstimateSettings()
    estimate = estimate_road(
        time, x, speed, loads, sections, vehicle, settings, load_gain_sd=LOAD_GAIN_SD
    )
    tables = section_roughness(
        estimate, sections, settings.interval_m, settings.iri_systematic_floor_relative_sd
    )
    true = {t: np.interp(estimate.distance_m, road_x, h) for t, h in heights.items()}
    (by_section, by_interval), limited = _compare(estimate, tables, true)
    return estimate, by_section, by_interval, limited, gd


@pytest.mark.parametrize(("speeds", "seed"), [((60.0, 100.0), 5), ((40.0, 80.0), 6)])
def test_independent_full_car_generator(speeds, seed):
    estimate, by_section, by_interval, limited, gd = _independent_case(speeds, seed, "full_car")
    err_s, err_i, cover = _summary(by_section, by_interval)
    assert err_s.max() < 0.10, err_s.max()
    assert err_i.max() < 0.15, err_i.max()
    assert cover.mean() >= 0.9, by_section
    cover_i = (by_interval["iri_low_m_per_km"] <= by_interval["true_iri"]) & (
        by_interval["true_iri"] <= by_interval["iri_high_m_per_km"]
    )
    print(
        f"\nindependent full car {speeds}: coverage {cover.mean():.3f} (100 m "
        f"{cover_i.mean():.3f}), mean half-width {_half_width(by_section).mean():.4f} "
        f"(100 m {_half_width(by_interval).mean():.4f})"
    )
    assert cover_i.mean() >= 0.9
    assert _half_width(by_section).mean() < MAX_MEAN_HALF_WIDTH
    # the class of the test road's own level (waviness 2.5, fitted inside the band)
    assert (by_section["iso8608_class"] == iso8608_class(gd)).mean() >= 0.9
    coherence = _coherence(estimate, limited, estimate.fits, 60 / 3.6 - 0.5)
    assert coherence and min(coherence) > 0.9


def test_half_cars_the_model_does_not_hold_stay_within_the_iri_goals():
    # a car the 7-DOF model cannot represent (each track's half car pitches on its own): the
    # IRI goals still hold; the intervals, which assume the model, are not checked here
    _estimate, by_section, by_interval, _limited, gd = _independent_case(
        (60.0, 100.0), 8, "half_cars"
    )
    err_s, err_i, _ = _summary(by_section, by_interval)
    assert err_s.max() < 0.10, err_s.max()
    assert err_i.max() < 0.15, err_i.max()
    assert (by_section["iso8608_class"] == iso8608_class(gd)).mean() >= 0.9


def test_bad_shapes_and_non_finite_loads_are_refused():
    time = np.arange(100) / 200.0
    with pytest.raises(ValueError):
        estimate_road(
            time, time, time, np.zeros((100, 3)), pd.DataFrame(), NOMINAL, RoadEstimateSettings()
        )
    loads = np.zeros((100, 4))
    loads[5, 1] = np.nan
    with pytest.raises(ValueError):
        estimate_road(time, time, time, loads, pd.DataFrame(), NOMINAL, RoadEstimateSettings())


# ------------------------------------------------------------- the allowance from the axles
def test_axle_allowance_recovers_independent_wheel_errors_and_keeps_the_floor():
    from pipeline.road_estimate.estimate import axle_allowance, axle_disagreement

    rng = np.random.default_rng(21)
    u = 0.01  # each wheel's relative IRI error (sd)
    k, per = 400, 20  # sections, intervals per section
    true = rng.uniform(1.0, 8.0, (k, 2))
    front = true * (1 + u * rng.standard_normal((k, 2)))
    rear = true * (1 + u * rng.standard_normal((k, 2)))
    d = axle_disagreement(front, rear)
    assert abs(np.sqrt(np.mean(d**2) / 2) / u - 1) < 0.06
    # intervals: a larger random error of their own (3 u per wheel)
    section = np.repeat(np.arange(k), per)
    true_i = np.repeat(true, per, axis=0)
    d_i = axle_disagreement(
        true_i * (1 + 3 * u * rng.standard_normal((k * per, 2))),
        true_i * (1 + 3 * u * rng.standard_normal((k * per, 2))),
    )
    sd_s, sd_i = axle_allowance(d, d_i, section)
    # per section: 1.5 u^2 (half of each wheel's, plus a shared part as large as one wheel's);
    # the section's own two tracks or the drive's pool, whichever is larger
    assert np.all(sd_s >= np.sqrt(1.5) * np.sqrt(np.mean(d**2) / 2) - 1e-12)
    assert 0.9 < np.median(sd_s) / (np.sqrt(1.5) * u) < 1.6
    # per interval: half of the interval's wheel error plus the section's shared part
    expected_i = np.sqrt(0.5 * (3 * u) ** 2 + 1.5 * u**2)  # section part taken at its median
    assert 0.8 < np.median(sd_i) / expected_i < 1.3
    # the floor, and sections without a rear estimate
    d[:5] = np.nan
    sd_s, _ = axle_allowance(d * 0, d_i * 0, section, floor=0.004)
    assert np.all(sd_s == 0.004)
    sd_s, _ = axle_allowance(np.full((3, 2), np.nan), np.full((3, 2), np.nan), np.arange(3))
    assert np.all(sd_s == 0.0)


# ------------------------------------------- the car's and the gains' uncertainty in the IRI
def test_car_transfer_is_the_augmented_models_transfer():
    from pipeline.road_estimate.uncertainty import car_transfer

    f = np.array([0.3, 1.2, 3.0, 11.0, 40.0])
    expected = transfer_matrix(_model(), f)
    assert np.allclose(car_transfer(NOMINAL, f), expected, rtol=1e-9, atol=1e-6)


def test_identification_covariance_read_and_unfitted_parameters_left_out(tmp_path):
    import json

    from pipeline.road_estimate.uncertainty import ParameterCovariance, shifted_vehicle

    names = [
        "axles.front.tyre_stiffness_N_per_m",
        "axles.rear.unsprung_mass_kg",
        "roll_inertia_kg_m2",
    ]
    vehicle = {
        "axles": {
            "front": {"tyre_stiffness_N_per_m": {"sd": 1500.0}},
            "rear": {"unsprung_mass_kg": {"sd": None}},
        },
        "roll_inertia_kg_m2": {"sd": 3.0},
    }
    matrix = [[1.0, 0.2, 0.5], [0.2, 1.0, 0.1], [0.5, 0.1, 1.0]]
    path = tmp_path / "d.json"
    path.write_text(
        json.dumps({"correlation": {"names": names, "matrix": matrix}, "vehicle": vehicle})
    )
    cov = ParameterCovariance.from_identification(path)
    assert cov.names == (names[0], names[2])
    assert np.allclose(cov.sd, [1500.0, 3.0])
    assert np.allclose(cov.correlation, [[1.0, 0.5], [0.5, 1.0]])
    moved = shifted_vehicle(NOMINAL, names[0], 1500.0)
    assert moved.front.tyre_stiffness_N_per_m == NOMINAL.front.tyre_stiffness_N_per_m + 1500.0
    assert moved.rear == NOMINAL.rear
    path.write_text(json.dumps({"correlation": {"names": [], "matrix": []}}))
    assert ParameterCovariance.from_identification(path) is None


def test_propagated_iri_sd_matches_re_estimates_with_the_car_and_a_gain_moved():
    # the linearised, frequency-domain propagation against the estimator itself run again
    # with the parameter moved by +-1 sd, and with one wheel's dynamic load 1 % larger, on a
    # drive from the independent generator (one 2000 m section at 100 km/h)
    from pipeline.road_estimate.uncertainty import ParameterCovariance, shifted_vehicle

    vehicle, time, x, speed, loads, _road_x, _heights, _gd = _independent_drive((100.0,), 31)
    sections = _fixed_sections(x, 2000.0)
    settings = replace(RoadEstimateSettings(), posterior_samples=2)

    def track_iri(load_N, car, covariance=None, gain_sd=0.0):
        estimate = estimate_road(
            time, x, speed, load_N, sections, car, settings, None, covariance, gain_sd
        )
        table, _ = section_roughness(estimate, sections, 100.0)
        return table.set_index("track")["iri_m_per_km"], estimate.fits[0]

    base, _ = track_iri(loads, vehicle)
    name = "axles.front.unsprung_mass_kg"
    sd = 0.05 * vehicle.front.unsprung_mass_kg
    _, fit = track_iri(loads, vehicle, ParameterCovariance((name,), np.array([sd]), np.eye(1)))
    up, _ = track_iri(loads, shifted_vehicle(vehicle, name, sd))
    down, _ = track_iri(loads, shifted_vehicle(vehicle, name, -sd))
    for track in ("left", "right"):
        actual = abs(0.5 * (up[track] - down[track]) / base[track])
        predicted = fit.parameter_relative_sd[track]
        assert actual > 0.002
        assert abs(predicted / actual - 1) < 0.15, (track, predicted, actual)
    # one wheel's gain: FL's dynamic load 1 % larger moves the left track only
    _, fit = track_iri(loads, vehicle, None, 0.01)
    gained = loads.copy()
    mean = gained[:, 0].mean()
    gained[:, 0] = mean + 1.01 * (gained[:, 0] - mean)
    moved, _ = track_iri(gained, vehicle)
    left_fl = moved["left"] / base["left"] - 1
    assert abs(moved["right"] / base["right"] - 1) < 0.2 * left_fl
    # the left track's sd holds FL's and RL's shares in quadrature: FL's is at least half of it
    assert 0.5 * fit.parameter_relative_sd["left"] < left_fl < fit.parameter_relative_sd["left"]


def test_loads_faster_than_the_rate_limit_are_decimated_and_still_meet_the_goals():
    # a 1 kHz drive from the independent generator: decimated to 250 Hz (the smallest whole
    # factor to 250 Hz or below); counts stay in the loads' own samples
    vehicle, time, x, speed, loads, road_x, heights, _gd = _independent_drive(
        (100.0,), 41, section_m=1000.0, fs=1000.0
    )
    sections = _fixed_sections(x, 1000.0)
    settings = RoadEstimateSettings()
    assert settings.max_sample_rate_hz == 250.0
    speed = speed.copy()
    speed[:3000] = 5.0  # 3 s "slow" at the start: below min_speed_mps
    estimate = estimate_road(
        time, x, speed, loads, sections, vehicle, settings, load_gain_sd=LOAD_GAIN_SD
    )
    assert estimate.slow_samples == 3000
    assert estimate.fits[0].n_samples <= x.size // 4 + 1
    tables = section_roughness(
        estimate, sections, settings.interval_m, settings.iri_systematic_floor_relative_sd
    )
    true = {t: np.interp(estimate.distance_m, road_x, h) for t, h in heights.items()}
    (by_section, by_interval), _ = _compare(estimate, tables, true)
    err_s, err_i, cover = _summary(by_section, by_interval)
    assert err_s.max() < 0.10, err_s.max()
    # the first 100 m hold the 83 m not placed on the road (bridged)
    assert err_i[by_interval["start_m"] >= 100.0].max() < 0.15, err_i.max()
    assert cover.all()
