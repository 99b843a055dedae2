"""Exact Kalman filter and RTS smoother for any small time-invariant model, steady-state fast.

The covariance recursion of a time-invariant model with scalar R depends only on which
samples are missing. Every sample is one of:

* *transient* (the start, a missing sample, and the samples after a gap until the prior
  covariance has re-converged to the Riccati fixed point ``P`` to ``tolerance``, relative):
  the plain recursion, one sample at a time, in the Joseph form filterpy uses;
* *steady* (observed, prior covariance at the fixed point): the gain ``K`` is constant and the
  filtered mean obeys ``x[k|k] = M x[k-1|k-1] + K z[k]`` with ``M = (I - K H) F``; the RTS
  smoother ``x[k|n] = G x[k+1|n] + (I - G F) x[k|k]`` with constant ``G = P[k|k] F' P^-1``.
  Both run as first-order complex recursions on the eigenvectors of ``M`` resp. ``G``
  (``scipy.signal.lfilter``, one call per mode). The smoothed covariance of a steady run
  converges backwards to the steady smoothed covariance (discrete Lyapunov equation); it is
  iterated until within ``tolerance``.

A missing sample is never approximated: its prediction and every covariance after it follow the
exact recursion until convergence. The only approximation is taking a covariance within
``tolerance`` (1e-11 relative) of the fixed point, or one whose gain is within
:data:`GAIN_TOLERANCE` of the steady gain, as the fixed point (the second ends the transients
of slow modes, e.g. the level at 1 kHz, that would otherwise run over the whole record); the
test compares the result with filterpy.

The output carries, per sample, what spike detection and the never-worse check need: the
smoothed load ``H x[k|n]`` and its variance, and the leave-one-out (interpolation) residual
``z_k - E[z_k | all other samples] = u_k R / D_k`` with the smoothed residual
``u_k = z_k - H x[k|n]`` and ``D_k = R - H P[k|n] H'`` (de Jong 1989; its standardised form
``u_k / sqrt(D_k)`` is the auxiliary residual of Harvey & Koopman 1992).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.signal import lfilter, ss2tf

from pipeline.smoothing.resonant import LinearModel

DEFAULT_TOLERANCE = 1e-11
#: Modal recursions are used only when the eigenvector matrix is this well conditioned.
_MAX_CONDITION = 1e8
#: Steady runs are filtered in blocks of this many samples (bounded temporaries).
_BLOCK = 65536
#: Powers of the steady RTS gain kept for the smoothed covariance's return to its fixed point.
_POWERS = 256
#: A transient ends once the next gain is within this of the steady gain (relative to its
#: largest component), even if the covariance is not yet within ``tolerance`` of ``P``.
GAIN_TOLERANCE = 1e-11


@dataclass(frozen=True)
class GeneralOutput:
    """Filter and smoother results of one channel, shape (n,) unless said otherwise.

    Attributes
    ----------
    filtered_mean, smoothed_mean : numpy.ndarray, shape (n, d), or None
        x[k|k], x[k|n] (None when :func:`kalman_general` was told not to keep them).
    predicted_load_N, predicted_load_variance_N2 : numpy.ndarray
        H x[k|k-1] and H P[k|k-1] H'.
    filtered_load_N, filtered_load_variance_N2 : numpy.ndarray
        (These four are None when :func:`kalman_general` was told not to keep the filter's
        moments.)
    smoothed_load_N, smoothed_load_variance_N2 : numpy.ndarray
    log_likelihood : float
        ``-1/2 sum (log(2 pi S_k) + v_k^2 / S_k)`` over the observed samples after the first
        ``skip``, with ``v_k = z_k - H x[k|k-1]``, ``S_k = H P[k|k-1] H' + R``.
    n_likelihood : int
        Samples in the log-likelihood.
    measurement_variance_N2 : float
        R.
    n_transient : int
        Samples that took the plain recursion (start, gaps and their transients).
    """

    filtered_mean: np.ndarray | None
    smoothed_mean: np.ndarray | None
    predicted_load_N: np.ndarray | None
    predicted_load_variance_N2: np.ndarray | None
    filtered_load_N: np.ndarray | None
    filtered_load_variance_N2: np.ndarray | None
    smoothed_load_N: np.ndarray
    smoothed_load_variance_N2: np.ndarray
    log_likelihood: float
    n_likelihood: int
    measurement_variance_N2: float
    n_transient: int

    def leave_one_out(self, load_N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolation residual ``z_k - E[z_k | z_-k]`` and its model variance ``R^2 / D_k``.

        NaN where ``z_k`` is missing.
        """
        r = self.measurement_variance_N2
        z = np.asarray(load_N, dtype=float)
        # u * r / d and r * r / d computed in place (the same operations, fewer temporaries)
        d = r - self.smoothed_load_variance_N2
        np.maximum(d, 1e-300, out=d)
        u = z - self.smoothed_load_N
        u *= r
        u /= d
        np.divide(r * r, d, out=d)
        return u, d

    def auxiliary_residual(self, load_N: np.ndarray) -> np.ndarray:
        """Standardised smoothed residual ``u_k / sqrt(D_k)`` (N(0, 1) under the model)."""
        residual, variance = self.leave_one_out(load_N)
        return residual / np.sqrt(variance)


def riccati_fixed_point(model: LinearModel, r: float) -> np.ndarray:
    """Steady prior covariance P of the filter, by the structure-preserving doubling algorithm.

    ``P = F P F' - F P H' (H P H' + R)^-1 H P F' + Q`` is the control-form DARE with
    ``A = F'``, ``B = H'``; the doubling iteration (Chu, Fan & Lin 2005)::

        W = I + G_k H_k,  A_k+1 = A_k W^-1 A_k,  G_k+1 = G_k + A_k W^-1 G_k A_k',
        H_k+1 = H_k + A_k' H_k W^-1 A_k,        A_0 = F', G_0 = H' H / R, H_0 = Q

    converges quadratically to ``H_k -> P`` (a few dozen 5x5 products, far cheaper than the
    generalised-eigenvalue route of ``scipy.linalg.solve_discrete_are``); two Joseph-form
    Riccati steps then polish it to the recursion's own fixed point.
    """
    f, h, q = model.transition, model.observation, model.process_covariance
    d = f.shape[0]
    identity = np.eye(d)
    a = f.T.copy()
    g = np.outer(h, h) / r
    x = q.copy()
    for _ in range(80):
        w = identity + g @ x
        wa = np.linalg.solve(w, a)
        wg = np.linalg.solve(w, g)
        new_x = x + a.T @ x @ wa
        g = g + a @ wg @ a.T
        a = a @ wa
        new_x = 0.5 * (new_x + new_x.T)
        done = np.max(np.abs(new_x - x)) <= 1e-15 * np.max(np.abs(new_x))
        x = new_x
        if done:
            break
    for _ in range(2):
        gain = x @ h / (h @ x @ h + r)
        k_h = identity - np.outer(gain, h)
        x = f @ (k_h @ x @ k_h.T + r * np.outer(gain, gain)) @ f.T + q
        x = 0.5 * (x + x.T)
    return x


def steady_log_likelihood(
    load_N: np.ndarray,
    model: LinearModel,
    measurement_variance_N2: float,
    initial_mean: np.ndarray,
    *,
    skip: int = 5,
    steady_covariance: np.ndarray | None = None,
) -> float:
    """Log-likelihood of a gap-free record whose prior covariance is the steady one, fast.

    With ``P[0|-1] = P`` (the Riccati fixed point) the gain is constant from the first sample,
    and the one-step prediction ``H x[k|k-1]`` is the output of the time-invariant system
    ``x[k|k] = M x[k-1|k-1] + K z[k]``, ``y[k] = H F x[k-1|k-1]``, started from
    ``x[-1|-1] = F^-1 x[0|-1]``. Its transfer function (``scipy.signal.ss2tf``, poles = the
    eigenvalues of M) runs as one ``lfilter`` on the data plus one on an impulse for the
    initial state: the same value as :func:`kalman_general` with that prior (tested to 1e-9),
    at a fraction of the cost; this is the objective of the maximum-likelihood fit.

    Parameters
    ----------
    load_N : numpy.ndarray, shape (n,)
        Finite samples only.
    model, measurement_variance_N2, initial_mean, skip, steady_covariance
        As :func:`kalman_general`.
    """
    z = np.asarray(load_N, dtype=float)
    f, h, r = model.transition, model.observation, float(measurement_variance_N2)
    d = f.shape[0]
    p = riccati_fixed_point(model, r) if steady_covariance is None else steady_covariance
    s = float(h @ p @ h + r)
    k = p @ h / s
    a = np.eye(d) - np.outer(k, h)
    m = a @ f
    hf = (h @ f).reshape(1, d)
    x0 = np.asarray(initial_mean, dtype=float)
    numerator, denominator = ss2tf(m, k.reshape(d, 1), hf, np.zeros((1, 1)))
    prediction = lfilter(numerator[0], denominator, z)
    impulse = np.zeros(z.size)
    impulse[0] = 1.0
    numerator, _ = ss2tf(m, (a @ x0).reshape(d, 1), hf, np.zeros((1, 1)))
    prediction += lfilter(numerator[0], denominator, impulse)
    prediction[0] = h @ x0
    v = z[skip:] - prediction[skip:]
    return float(-0.5 * (v.size * np.log(2.0 * np.pi * s) + np.dot(v, v) / s))


def steady_log_likelihood_pieces(
    pieces: list[np.ndarray], model: LinearModel, measurement_variance_N2: float, *, skip: int = 5
) -> float:
    """Sum of :func:`steady_log_likelihood` over gap-free pieces, each with the prior mean
    ``[first sample, 0, ...]``: the Riccati solution and the transfer functions are computed
    once (the free response to the initial level is that level times one impulse response).
    """
    f, h, r = model.transition, model.observation, float(measurement_variance_N2)
    d = f.shape[0]
    p = riccati_fixed_point(model, r)
    s = float(h @ p @ h + r)
    k = p @ h / s
    a = np.eye(d) - np.outer(k, h)
    m = a @ f
    hf = (h @ f).reshape(1, d)
    numerator, denominator = ss2tf(m, k.reshape(d, 1), hf, np.zeros((1, 1)))
    free_numerator, _ = ss2tf(m, a[:, :1], hf, np.zeros((1, 1)))
    longest = max(piece.size for piece in pieces)
    impulse = np.zeros(longest)
    impulse[0] = 1.0
    free = lfilter(free_numerator[0], denominator, impulse)
    free[0] = h[0]
    total, count = 0.0, 0
    for piece in pieces:
        z = np.asarray(piece, dtype=float)
        prediction = lfilter(numerator[0], denominator, z) + z[0] * free[: z.size]
        v = z[skip:] - prediction[skip:]
        total += float(np.dot(v, v))
        count += v.size
    return float(-0.5 * (count * np.log(2.0 * np.pi * s) + total / s))


class _Modes:
    """y[j] = M y[j-1] + u[j] through the eigenvectors of M (or a loop if ill-conditioned).

    Complex eigenvalues of a real M come in conjugate pairs; only one of each pair is
    filtered (``x = V_real y_real + 2 Re(V_pair y_pair)``).
    """

    def __init__(self, matrix: np.ndarray):
        self.matrix = matrix
        values, vectors = np.linalg.eig(matrix)
        self.ok = bool(np.linalg.cond(vectors) < _MAX_CONDITION)
        if self.ok:
            inverse = np.linalg.inv(vectors)
            real = np.flatnonzero(values.imag == 0.0)
            pair = np.flatnonzero(values.imag > 0.0)
            if real.size + 2 * pair.size != values.size:
                raise np.linalg.LinAlgError("eigenvalues of a real matrix not in conjugate pairs")
            self.real, self.pair = real, pair
            self.values_real = values[real].real
            self.values_pair = values[pair]
            # eigenvectors of real eigenvalues of a real matrix are real
            self.left_real = inverse[real].real
            self.left_pair = inverse[pair]
            self.right_real = vectors[:, real].real
            self.right_pair = vectors[:, pair]

    def run(self, inputs: np.ndarray) -> np.ndarray:
        """inputs (m, d) -> y (m, d) with y[-1] = 0."""
        if not self.ok:
            out = np.empty_like(inputs)
            y = np.zeros(inputs.shape[1])
            for j in range(inputs.shape[0]):
                y = self.matrix @ y + inputs[j]
                out[j] = y
            return out
        out = np.zeros(inputs.shape)
        if self.real.size:
            modal = inputs @ self.left_real.T
            for i, value in enumerate(self.values_real):
                modal[:, i] = lfilter([1.0], [1.0, -value], modal[:, i])
            out += modal @ self.right_real.T
        if self.pair.size:
            modal = inputs @ self.left_pair.T
            for i, value in enumerate(self.values_pair):
                modal[:, i] = lfilter([1.0], [1.0, -value], modal[:, i])
            out += 2.0 * (modal @ self.right_pair.T).real
        return out


class _Transients:
    """The plain recursion's covariance steps, computed once per missing-sample pattern.

    The covariances of the transient after a gap depend only on where the samples are missing
    since the last steady run (whose covariance is exactly ``P``), not on the data: every
    isolated missing sample of a record (a spike, a dropout) repeats the same steps. The steps
    form a trie: node 0 is the initial prior, node 1 the steady prior ``P``; the child of a
    node for ``observed`` holds that sample's prior and posterior covariance, its gain, the
    next prior and whether that has converged. The RTS gains of the backward pass are kept
    per node the same way.
    """

    def __init__(self, model, r, initial_covariance, p_ss, limit):
        self.model = model
        self.f, self.h, self.q, self.r = (
            model.transition,
            model.observation,
            model.process_covariance,
            r,
        )
        self.identity = np.eye(self.f.shape[0])
        self.p_ss, self.limit = p_ss, limit
        k_ss = p_ss @ self.h / (self.h @ p_ss @ self.h + r)
        self.k_ss, self.gain_limit = k_ss, GAIN_TOLERANCE * float(np.max(np.abs(k_ss)))
        self.prior = [initial_covariance, p_ss]
        self.children: list[dict[bool, int]] = [{}, {}]
        # per node reached: (posterior covariance, gain or None, next converged)
        self.step: list[tuple | None] = [None, None]
        self.rts: dict[tuple[int, bool], np.ndarray] = {}

    def serves(self, model, r, initial_covariance) -> bool:
        """True if built for this very model, R and initial covariance."""
        return (
            self.model is model
            and self.r == r
            and np.array_equal(self.prior[0], initial_covariance)
        )

    def advance(self, node: int, observed: bool) -> int:
        child = self.children[node].get(observed)
        if child is not None:
            return child
        f, h, p = self.f, self.h, self.prior[node]
        gain = None
        post = p
        if observed:
            ph = p @ h
            gain = ph / (h @ ph + self.r)
            a = self.identity - np.outer(gain, h)
            post = a @ p @ a.T + self.r * np.outer(gain, gain)
        following = f @ post @ f.T + self.q
        converged = bool(np.all(np.abs(following - self.p_ss) <= self.limit))
        if not converged:
            # A slow mode (the level at 1 kHz: |eig| ~ 0.9999 per sample) takes the covariance
            # 1e5 samples and more to reach the fixed point to ``tolerance``, and the
            # floating-point recursion may settle further than that from ``P`` (its rounding
            # error grows as 1 / (1 - |eig|^2)): the whole record would take the plain loop.
            # The means see the covariance only through the gain; a gain error dK changes
            # the filtered mean by at most about dK |v| / (1 - |eig|^2)^(1/2) of the
            # innovations v, below 1e-9 of the load range for GAIN_TOLERANCE (the filterpy
            # test holds the full state to 1e-9 of the range; 3e-11 failed it on the rates).
            next_gain = following @ self.h / (self.h @ following @ self.h + self.r)
            converged = bool(np.all(np.abs(next_gain - self.k_ss) <= self.gain_limit))
        child = len(self.prior)
        self.prior.append(following)
        self.children.append({})
        self.step.append((post, gain, converged, float(h @ p @ h), float(h @ post @ h)))
        self.children[node][observed] = child
        return child

    def rts_gain(self, child: int, next_transient: bool) -> np.ndarray:
        """RTS gain ``P[k|k] F' P[k+1|k]^-1`` of the sample that led to ``child``."""
        key = (child, next_transient)
        gain = self.rts.get(key)
        if gain is None:
            following = self.prior[child] if next_transient else self.p_ss
            gain = self.step[child][0] @ self.f.T @ np.linalg.inv(following)
            self.rts[key] = gain
        return gain


def kalman_general(
    load_N: np.ndarray,
    model: LinearModel,
    measurement_variance_N2: float,
    initial_mean: np.ndarray,
    initial_covariance: np.ndarray,
    *,
    smooth: bool = True,
    skip: int = 5,
    tolerance: float = DEFAULT_TOLERANCE,
    steady_covariance: np.ndarray | None = None,
    transient_cache: dict | None = None,
    states: bool = True,
    filter_moments: bool = True,
) -> GeneralOutput:
    """Kalman filter and RTS smoother of one channel (module docstring).

    Parameters
    ----------
    load_N : numpy.ndarray, shape (n,)
        Measured load, N; NaN = missing.
    model : LinearModel
    measurement_variance_N2 : float
        R > 0, N^2.
    initial_mean : numpy.ndarray, shape (d,)
        Prior mean at the first sample (before its measurement).
    initial_covariance : numpy.ndarray, shape (d, d)
    smooth : bool
        False: filter only (the smoothed fields repeat the filtered ones).
    skip : int
        Observed samples left out of the log-likelihood at the start (the same for every
        model, so that likelihoods of models of different dimension compare).
    tolerance : float
        Relative distance to the fixed point below which a covariance counts as converged.
    steady_covariance : numpy.ndarray, shape (d, d), optional
        The Riccati fixed point if already known (:func:`riccati_fixed_point`).
    transient_cache : dict, optional
        Keeps the covariance steps of the transients (:class:`_Transients`) for the next call
        with the same model object, R and initial covariance (e.g. the spike passes of one
        channel, which differ only in the samples set missing).
    states : bool
        False: the state means (``filtered_mean``, ``smoothed_mean``, n x d) are not kept
        (None), only the load moments (a long record's states are the bulk of the output).
    filter_moments : bool
        False: the predicted and filtered load moments are not kept (None), only the smoothed
        ones (``smooth`` must be True); their memory is freed before the backward pass.

    Returns
    -------
    GeneralOutput
    """
    z = np.asarray(load_N, dtype=float)
    n, d = z.size, model.state_dimension
    f, h, r = model.transition, model.observation, float(measurement_variance_N2)
    identity = np.eye(d)
    p_ss = riccati_fixed_point(model, r) if steady_covariance is None else steady_covariance
    k_ss = p_ss @ h / (h @ p_ss @ h + r)
    a_ss = identity - np.outer(k_ss, h)
    pf_ss = a_ss @ p_ss @ a_ss.T + r * np.outer(k_ss, k_ss)
    limit = tolerance * np.sqrt(np.outer(np.diag(p_ss), np.diag(p_ss)))
    forward_modes = _Modes(a_ss @ f)
    hf = h @ f

    observed = np.isfinite(z)
    # the end of the observed run starting at k (exclusive) is the next missing sample
    missing_index = np.append(np.flatnonzero(~observed), n)

    xf = np.empty((n, d))
    pred_load = np.empty(n)
    pred_var = np.empty(n)
    filt_var = np.empty(n)
    steady = np.zeros(n, dtype=bool)
    p0 = np.asarray(initial_covariance, dtype=float)
    transients = None if transient_cache is None else transient_cache.get("transients")
    if transients is None or not transients.serves(model, r, p0):
        transients = _Transients(model, r, p0, p_ss, limit)
        if transient_cache is not None:
            transient_cache["transients"] = transients
    # transient sample -> (trie node before it, node after it)
    store: dict[int, tuple[int, int]] = {}
    x = np.asarray(initial_mean, dtype=float).copy()
    node = 0
    in_steady = False
    k = 0
    while k < n:
        if in_steady and observed[k]:
            e = int(missing_index[np.searchsorted(missing_index, k)])
            # in blocks, so that the temporaries stay small on long records (exact: the
            # recursion carries on from the last filtered mean)
            for b0 in range(k, e, _BLOCK):
                b1 = min(b0 + _BLOCK, e)
                inputs = np.outer(z[b0:b1], k_ss)
                inputs[0] += a_ss @ x
                xf[b0:b1] = forward_modes.run(inputs)
                pred_load[b0] = h @ x
                pred_load[b0 + 1 : b1] = xf[b0 : b1 - 1] @ hf
                x = f @ xf[b1 - 1]
            pred_var[k:e] = h @ p_ss @ h
            filt_var[k:e] = h @ pf_ss @ h
            steady[k:e] = True
            node = 1
            k = e
            if k < n:  # a missing sample follows
                in_steady = True
            continue
        child = transients.advance(node, bool(observed[k]))
        _, gain, in_steady, pred_var[k], filt_var[k] = transients.step[child]
        pred_load[k] = h @ x
        if gain is not None:
            x = x + gain * (z[k] - h @ x)
        store[k] = (node, child)
        xf[k] = x
        x = f @ x
        node = child
        k += 1

    del missing_index
    # the observed samples after the first ``skip``; the terms built in place (the same
    # operations, so the same sum, with two temporaries of a long record instead of eight)
    used = observed.copy()
    used[np.flatnonzero(observed)[:skip]] = False
    n_used = int(np.count_nonzero(used))
    s = pred_var[used]
    s += r
    v = z[used]
    v -= pred_load[used]
    v *= v
    v /= s
    s *= 2.0 * np.pi
    np.log(s, out=s)
    s += v
    del v
    loglik = float(-0.5 * np.sum(s))
    del s, used

    if not filter_moments and not smooth:
        raise ValueError("filter_moments=False needs smooth=True")
    filtered_load = xf @ h if filter_moments else None
    if not filter_moments:
        pred_load = pred_var = filt_var = None
    if smooth and n > 1:
        # without the states kept, x[k|n] overwrites x[k|k] (each step reads x[k|k] first)
        xs, smooth_var = _backward(
            z,
            model,
            xf,
            steady,
            store,
            transients,
            p_ss,
            pf_ss,
            tolerance,
            identity,
            out=None if states else xf,
        )
    else:
        xs, smooth_var = xf.copy(), filt_var.copy()
    smoothed_load = xs @ h
    if not states:
        xf = xs = None
    return GeneralOutput(
        filtered_mean=xf,
        smoothed_mean=xs,
        predicted_load_N=pred_load,
        predicted_load_variance_N2=pred_var,
        filtered_load_N=filtered_load,
        filtered_load_variance_N2=filt_var,
        smoothed_load_N=smoothed_load,
        smoothed_load_variance_N2=smooth_var,
        log_likelihood=loglik,
        n_likelihood=n_used,
        measurement_variance_N2=r,
        n_transient=len(store),
    )


def _backward(z, model, xf, steady, store, transients, p_ss, pf_ss, tolerance, identity, out=None):
    """RTS smoother pass (module docstring); returns x[k|n] (n, d) and H P[k|n] H' (n,).

    ``out``: where x[k|n] is written (may be ``xf`` itself: every step reads x[k|k] before
    it writes x[k|n]); default a new array.
    """
    f, h = model.transition, model.observation
    n = z.size
    g_ss = pf_ss @ f.T @ np.linalg.inv(p_ss)
    rhs = pf_ss - g_ss @ p_ss @ g_ss.T
    ps_ss = scipy.linalg.solve_discrete_lyapunov(g_ss, rhs)
    for _ in range(50):  # polish to the fixed point of the recursion used below
        new = pf_ss + g_ss @ (ps_ss - p_ss) @ g_ss.T
        if np.array_equal(new, ps_ss):
            break
        ps_ss = 0.5 * (new + new.T)
    limit = tolerance * np.sqrt(np.outer(np.diag(ps_ss), np.diag(ps_ss)))
    backward_modes = _Modes(g_ss)
    powers = np.empty((_POWERS, *g_ss.shape))  # G^1 .. G^_POWERS
    powers[0] = g_ss
    for t in range(1, _POWERS):
        powers[t] = g_ss @ powers[t - 1]
    powers_t = powers.transpose(0, 2, 1)
    i_gf = identity - g_ss @ f
    # start indices of the steady runs (the run containing k starts at the last one <= k)
    starts = np.flatnonzero(steady & ~np.concatenate([[False], steady[:-1]]))

    xs = np.empty_like(xf) if out is None else out
    var = np.empty(n)
    xs[n - 1] = xf[n - 1]
    ps = transients.step[store[n - 1][1]][0] if (n - 1) in store else pf_ss
    var[n - 1] = h @ ps @ h
    k = n - 2
    while k >= 0:
        if steady[k]:
            a = int(starts[np.searchsorted(starts, k, side="right") - 1])
            for b1 in range(k + 1, a, -_BLOCK):
                b0 = max(b1 - _BLOCK, a)
                inputs = xf[b0:b1][::-1] @ i_gf.T
                inputs[0] += g_ss @ xs[b1]
                xs[b0:b1] = backward_modes.run(inputs)[::-1]
            diff = ps - ps_ss
            j = k
            var[a : k + 1] = h @ ps_ss @ h
            # P[j|n] - Ps = G^t (P[k+1|n] - Ps) G'^t, t = k + 1 - j, in chunks of powers (a
            # slow mode of G takes this thousands of samples to within ``limit``); the same
            # stop as one step at a time: after the first difference within the limit
            while j >= a and np.any(np.abs(diff) > limit):
                m = min(j - a + 1, powers.shape[0])
                chunk = powers[:m] @ diff @ powers_t[:m]
                inside = np.all(np.abs(chunk) <= limit, axis=(1, 2))
                if inside.any():
                    m = int(np.argmax(inside)) + 1
                var[j - m + 1 : j + 1] = (chunk[:m] @ h @ h + h @ ps_ss @ h)[::-1]
                diff = chunk[m - 1]
                j -= m
            ps = ps_ss + diff
            k = a - 1
            continue
        child = store[k][1]
        next_transient = (k + 1) in store
        pp_next = transients.prior[child] if next_transient else p_ss
        pf_k = transients.step[child][0]
        g = transients.rts_gain(child, next_transient)
        xs[k] = xf[k] + g @ (xs[k + 1] - f @ xf[k])
        ps = pf_k + g @ (ps - pp_next) @ g.T
        var[k] = h @ ps @ h
        k -= 1
    return xs, var
