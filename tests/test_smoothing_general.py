"""The resonant model and the general exact Kalman/RTS engine against independent references.

References: filterpy's KalmanFilter + RTS smoother with the same F/H/Q/R, scipy's
``solve_discrete_are``, quadrature of the continuous noise integral, brute-force deletion of a
sample for the leave-one-out residual, and statsmodels' likelihood.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad_vec

from pipeline.errors import InputError
from pipeline.smoothing.general import (
    kalman_general,
    riccati_fixed_point,
    steady_log_likelihood,
    steady_log_likelihood_pieces,
)
from pipeline.smoothing.reference import kalman_reference
from pipeline.smoothing.resonant import (
    ResonantParameters,
    random_walk_model,
    resonant_model,
    stationary_prior,
)

DT_S = 0.005
PARAMS = ResonantParameters(2e4, 1.3, 0.3, 150.0, 12.0, 0.25, 200.0)
R_N2 = 9.0


def _simulate(model, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = model.state_dimension
    chol = np.linalg.cholesky(model.process_covariance + 1e-9 * np.eye(d))
    x = np.zeros(d)
    x[0] = 4000.0
    out = np.empty(n)
    for k in range(n):
        out[k] = model.observation @ x
        x = model.transition @ x + chol @ rng.normal(size=d)
    return out + rng.normal(0.0, np.sqrt(R_N2), n)


def test_discretisation_matches_quadrature_of_the_continuous_model():
    model = resonant_model(PARAMS, DT_S)
    a = scipy.linalg.logm(model.transition).real / DT_S
    omega_h = 2 * np.pi * PARAMS.hop_frequency_Hz
    assert a[4, 3] == pytest.approx(-(omega_h**2), rel=1e-8)
    assert a[4, 4] == pytest.approx(-2 * PARAMS.hop_damping_ratio * omega_h, rel=1e-8)
    w = np.zeros((5, 5))
    w[0, 0] = PARAMS.level_noise_N2_per_s
    for i, (f_hz, zeta, sd) in ((2, (1.3, 0.3, 150.0)), (4, (12.0, 0.25, 200.0))):
        w[i, i] = 4 * zeta * (2 * np.pi * f_hz) ** 3 * sd**2
    q, _ = quad_vec(lambda s: scipy.linalg.expm(a * s) @ w @ scipy.linalg.expm(a * s).T, 0.0, DT_S)
    np.testing.assert_allclose(model.process_covariance, q, rtol=1e-8, atol=1e-10 * q.max())
    # the oscillators' stationary sd is the parameter (discrete Lyapunov of F, Q)
    _, p0 = stationary_prior(model, 4000.0, 10.0)
    assert np.sqrt(p0[1, 1]) == pytest.approx(150.0, rel=1e-9)
    assert np.sqrt(p0[3, 3]) == pytest.approx(200.0, rel=1e-9)


def test_riccati_fixed_point_matches_scipy():
    model = resonant_model(PARAMS, DT_S)
    ours = riccati_fixed_point(model, R_N2)
    d = model.state_dimension
    ref = scipy.linalg.solve_discrete_are(
        model.transition.T, model.observation.reshape(d, 1), model.process_covariance, [[R_N2]]
    )
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("name", ["resonant", "local_level", "local_linear_trend"])
def test_general_engine_equals_filterpy_with_gaps(name: str):
    if name == "resonant":
        model = resonant_model(PARAMS, DT_S)
    else:
        model = random_walk_model(name, DT_S, 2e4 if name == "local_level" else 5e6)
    n = 5000
    z = _simulate(model, n, seed=3)
    for start, stop in [(0, 4), (100, 101), (1500, 1560), (3000, 3001), (4990, n)]:
        z[start:stop] = np.nan
    x0, p0 = stationary_prior(model, float(np.nanmean(z[:20])), 100.0)
    ours = kalman_general(z, model, R_N2, x0, p0, skip=0)
    ref = kalman_reference(z, model, R_N2, x0, p0)
    tol = 1e-9 * (np.nanmax(z) - np.nanmin(z))
    np.testing.assert_allclose(ours.smoothed_mean, ref.smoothed_mean, rtol=0, atol=tol)
    np.testing.assert_allclose(ours.filtered_mean, ref.filtered_mean, rtol=0, atol=tol)
    h = model.observation
    ref_sd = np.sqrt(np.einsum("i,kij,j->k", h, ref.smoothed_covariance, h))
    np.testing.assert_allclose(np.sqrt(ours.smoothed_load_variance_N2), ref_sd, atol=tol)
    ref_pred = ref.predicted_mean @ h
    ref_s = np.einsum("i,kij,j->k", h, ref.predicted_covariance, h) + R_N2
    observed = np.isfinite(z)
    v = z[observed] - ref_pred[observed]
    loglik = -0.5 * np.sum(np.log(2 * np.pi * ref_s[observed]) + v**2 / ref_s[observed])
    assert ours.log_likelihood == pytest.approx(loglik, rel=1e-10)
    # both paths are covered: the plain recursion after the start and every gap, the steady
    # modal recursions elsewhere
    assert 0 < ours.n_transient < n - 1000
    # and the gap is not bridged blindly: the smoothed sd peaks inside it
    assert np.argmax(np.sqrt(ours.smoothed_load_variance_N2[1400:1700])) in range(100, 160)


def test_transient_steps_shared_between_runs_change_nothing():
    # the spike passes share the covariance steps of the transients (one trie per model, R and
    # prior); a run with other samples missing must equal a fresh run bit for bit
    model = resonant_model(PARAMS, DT_S)
    z = _simulate(model, 4000, seed=8)
    z[[900, 2000, 2001, 3000]] = np.nan
    x0, p0 = stationary_prior(model, float(z[0]), 100.0)
    cache: dict = {}
    first = kalman_general(z, model, R_N2, x0, p0, transient_cache=cache)
    assert first.n_transient > 3 * 300  # the start and three gaps
    z[[1700, 3000, 3001, 3600]] = np.nan
    shared = kalman_general(z, model, R_N2, x0, p0, transient_cache=cache)
    fresh = kalman_general(z, model, R_N2, x0, p0)
    np.testing.assert_array_equal(shared.smoothed_mean, fresh.smoothed_mean)
    np.testing.assert_array_equal(shared.smoothed_load_variance_N2, fresh.smoothed_load_variance_N2)
    assert shared.log_likelihood == fresh.log_likelihood
    # another prior is not served from the cache
    other = kalman_general(z, model, R_N2, x0, 4.0 * p0, transient_cache=cache)
    np.testing.assert_array_equal(
        other.smoothed_mean, kalman_general(z, model, R_N2, x0, 4.0 * p0).smoothed_mean
    )


def test_leave_one_out_residual_equals_deleting_the_sample():
    model = resonant_model(PARAMS, DT_S)
    z = _simulate(model, 3000, seed=5)
    x0, p0 = stationary_prior(model, float(z[0]), 100.0)
    out = kalman_general(z, model, R_N2, x0, p0)
    residual, variance = out.leave_one_out(z)
    for k in (7, 1200, 2999):
        deleted = z.copy()
        deleted[k] = np.nan
        other = kalman_general(deleted, model, R_N2, x0, p0)
        assert z[k] - residual[k] == pytest.approx(other.smoothed_load_N[k], abs=1e-7)
        assert variance[k] == pytest.approx(other.smoothed_load_variance_N2[k] + R_N2, rel=1e-7)


def test_likelihood_matches_statsmodels():
    sm = pytest.importorskip("statsmodels.tsa.statespace.mlemodel")
    model = resonant_model(PARAMS, DT_S)
    z = _simulate(model, 2000, seed=9)
    z[500:520] = np.nan
    x0, p0 = stationary_prior(model, 4000.0, 50.0)
    ours = kalman_general(z, model, R_N2, x0, p0, skip=0)
    ss = sm.MLEModel(z, k_states=5)
    ss.ssm["design"] = model.observation.reshape(1, 5)
    ss.ssm["transition"] = model.transition
    ss.ssm["selection"] = np.eye(5)
    ss.ssm["state_cov"] = model.process_covariance
    ss.ssm["obs_cov"] = [[R_N2]]
    ss.ssm.initialize_known(x0, p0)
    assert ours.log_likelihood == pytest.approx(ss.loglike([]), rel=1e-9)


def test_resonance_above_nyquist_is_refused():
    bad = ResonantParameters(2e4, 1.3, 0.3, 150.0, 120.0, 0.25, 200.0)
    with pytest.raises(InputError):
        resonant_model(bad, DT_S)


@pytest.mark.parametrize(
    "params",
    [PARAMS, ResonantParameters(4.3, 1.48, 0.17, 110.0, 14.9, 0.23, 325.0)],
)
def test_steady_likelihood_of_the_fit_equals_the_general_filter(params):
    model = resonant_model(params, DT_S)
    z = _simulate(model, 4000, seed=13)
    p = riccati_fixed_point(model, R_N2)
    x0 = np.zeros(5)
    x0[0] = z[0]
    general = kalman_general(z, model, R_N2, x0, p, smooth=False, skip=5).log_likelihood
    fast = steady_log_likelihood(z, model, R_N2, x0, skip=5)
    assert fast == pytest.approx(general, rel=1e-9)


def test_piecewise_steady_likelihood_is_the_sum_over_pieces():
    model = resonant_model(PARAMS, DT_S)
    z = _simulate(model, 3000, seed=17)
    pieces = [z[:1000], z[1200:2000], z[2100:]]
    total = 0.0
    for piece in pieces:
        x0 = np.zeros(5)
        x0[0] = piece[0]
        total += steady_log_likelihood(piece, model, R_N2, x0, skip=5)
    assert steady_log_likelihood_pieces(pieces, model, R_N2, skip=5) == pytest.approx(
        total, rel=1e-12
    )


def test_without_the_states_the_load_moments_are_the_same_to_the_bit():
    """``states=False`` (long records: x[k|n] written over x[k|k], no state means kept) gives
    the same loads, variances and likelihood as the full output."""
    from pipeline.smoothing.general import kalman_general as run
    from pipeline.smoothing.resonant import ResonantParameters, resonant_model, stationary_prior

    model = resonant_model(ResonantParameters(50.0, 1.2, 0.3, 200.0, 12.0, 0.3, 150.0), 0.005)
    rng = np.random.default_rng(2)
    z = 3000 + np.cumsum(rng.normal(0, 5, 20_000)) * 0.01 + rng.normal(0, 30, 20_000)
    z[1000:1040] = np.nan
    z[9_000] = np.nan
    x0, p0 = stationary_prior(model, z[0], 1000.0)
    full = run(z, model, 900.0, x0, p0)
    lean = run(z, model, 900.0, x0, p0, states=False)
    assert lean.filtered_mean is None and lean.smoothed_mean is None
    for name in (
        "smoothed_load_N",
        "smoothed_load_variance_N2",
        "filtered_load_N",
        "filtered_load_variance_N2",
        "predicted_load_N",
        "predicted_load_variance_N2",
    ):
        assert getattr(lean, name).tobytes() == getattr(full, name).tobytes(), name
    assert lean.log_likelihood == full.log_likelihood
    np.testing.assert_allclose(full.smoothed_load_N, full.smoothed_mean @ model.observation)
