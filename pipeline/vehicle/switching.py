r"""Compiled (numba) time stepping of the piecewise-affine wheel-contact models with lift-off.

The kernel :func:`run` steps sample by sample from the exact first-order-hold recursion of
the current contact mode (``x[k+1] = Phi x[k] + Gamma0 u[k] + Gamma1 u[k+1]``, see
:mod:`pipeline.vehicle.integrate`) and checks every new sample's contact condition. A step
whose end disagrees with its mode is split at the switching instant, found by Newton's method
(bracketed, bisection as safeguard) on ``F_lin`` of the exact sub-step trajectory; the rest of
the step continues in the new mode, repeatedly if several wheels switch in the same step.

Sub-step trajectory. Within one mode and input ``u(s) = u_s + u' s`` the motion is the Taylor
series of the exponential of the augmented system, evaluated on its vector only::

    x(s) = sum_k t_k (s / L)^k,   t_0 = x_s,   t_1 = L (A x_s + B u_s),
    t_2 = L / 2 (A t_1 + L B u'),   t_k = L / k A t_{k-1}  (k >= 3)

over the sub-step length ``L`` (at most one sample interval). It is exact for singular ``A``
(a flying body) as well, costs matrix-vector products only, and converges fast: the terms fall
like ``(rho L)^k / k!`` with ``rho`` the spectral radius of ``A`` (``rho dt`` ~ 0.2 for a car
at 1 kHz to 2 kHz). The series stops when two consecutive terms fall below ``2^-60`` of the sum;
a series that has not converged in ``max_terms`` terms (a very coarse step) hands the step back
to the caller (status :data:`PYTHON_STEP`), which takes it by the plain-Python exact stepping.

The mode matrices come from the caller, per contact code ``p = sum_i contact_i 2^i``, computed
when a mode is first needed: the kernel returns the code of a mode that is not ``ready`` and is
called again from the same sample, so a result never depends on which modes were prepared
before (it is the same run to run, to the bit).

This module imports numba; :mod:`pipeline.vehicle.integrate` imports it only when a contact
switch actually occurs, so runs without lift-off never pay for numba's import or compilation.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Status of :func:`run`: the last sample was reached.
DONE = -1
#: Status of :func:`run`: the sub-step series did not converge; take step ``k`` in Python.
PYTHON_STEP = -2
#: Series stop: a term below this fraction of the sum (twice in a row) ends it.
SERIES_TOLERANCE = 2.0**-60


@njit(cache=True)
def _code(contact: np.ndarray) -> int:
    p = 0
    for i in range(contact.shape[0]):
        if contact[i]:
            p |= 1 << i
    return p


@njit(cache=True)
def _step_matrix(mt: np.ndarray, x: np.ndarray, u0: np.ndarray, u1: np.ndarray, out: np.ndarray):
    """``out = Phi x + Gamma0 u0 + Gamma1 u1`` with ``mt = [Phi, Gamma0, Gamma1]^T``."""
    n = x.shape[0]
    m = u0.shape[0]
    for r in range(n):
        out[r] = 0.0
    for j in range(n):
        xj = x[j]
        for r in range(n):
            out[r] += mt[j, r] * xj
    for j in range(m):
        a0 = u0[j]
        a1 = u1[j]
        for r in range(n):
            out[r] += mt[n + j, r] * a0
        for r in range(n):
            out[r] += mt[n + m + j, r] * a1


@njit(cache=True)
def _forces(cf: np.ndarray, df: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray):
    """``out = C_f x + D_f u`` (the linear tyre force ``F_lin`` per wheel), N."""
    for i in range(cf.shape[0]):
        s = 0.0
        for j in range(x.shape[0]):
            s += cf[i, j] * x[j]
        for j in range(u.shape[0]):
            s += df[i, j] * u[j]
        out[i] = s


@njit(cache=True)
def _matvec_add(at: np.ndarray, v: np.ndarray, scale: float, out: np.ndarray):
    """``out += scale * (A v)`` with ``at = A^T``."""
    for j in range(v.shape[0]):
        vj = scale * v[j]
        for r in range(out.shape[0]):
            out[r] += at[j, r] * vj


@njit(cache=True)
def _series(
    at: np.ndarray,
    bt: np.ndarray,
    xs: np.ndarray,
    us: np.ndarray,
    slope: np.ndarray,
    length: float,
    terms: np.ndarray,
) -> int:
    """Taylor terms ``t_k`` of the sub-step trajectory (module docstring) into ``terms``.

    Returns the number of terms used, or 0 if the series did not converge.
    """
    n = xs.shape[0]
    max_terms = terms.shape[0]
    total = np.empty(n)
    for r in range(n):
        terms[0, r] = xs[r]
        terms[1, r] = 0.0
        total[r] = xs[r]
    _matvec_add(at, xs, length, terms[1])
    _matvec_add(bt, us, length, terms[1])
    small = 0
    for k in range(1, max_terms):
        if k >= 2:
            for r in range(n):
                terms[k, r] = 0.0
            _matvec_add(at, terms[k - 1], length / k, terms[k])
            if k == 2:
                _matvec_add(bt, slope, 0.5 * length * length, terms[k])
        peak = 0.0
        size = 0.0
        for r in range(n):
            total[r] += terms[k, r]
            peak = max(peak, abs(terms[k, r]))
            size = max(size, abs(total[r]))
        if k >= 3 and peak <= SERIES_TOLERANCE * size:
            small += 1
            if small == 2:
                return k + 1
        else:
            small = 0
    return 0


@njit(cache=True)
def _state(terms: np.ndarray, count: int, s: float, out: np.ndarray):
    """``out = sum_k t_k s^k`` (Horner), the state at the fraction ``s`` of the sub-step."""
    n = out.shape[0]
    for r in range(n):
        out[r] = terms[count - 1, r]
    for k in range(count - 2, -1, -1):
        for r in range(n):
            out[r] = out[r] * s + terms[k, r]


@njit(cache=True)
def _force_poly(
    cf: np.ndarray,
    df: np.ndarray,
    terms: np.ndarray,
    count: int,
    us: np.ndarray,
    slope: np.ndarray,
    length: float,
    i: int,
    coef: np.ndarray,
):
    """Coefficients of ``F_lin`` of wheel ``i`` as a polynomial in ``s`` (fraction of the
    sub-step), into ``coef[:count]``."""
    for k in range(count):
        c = 0.0
        for j in range(terms.shape[1]):
            c += cf[i, j] * terms[k, j]
        coef[k] = c
    d0 = 0.0
    d1 = 0.0
    for j in range(us.shape[0]):
        d0 += df[i, j] * us[j]
        d1 += df[i, j] * slope[j]
    coef[0] += d0
    coef[1] += d1 * length


@njit(cache=True)
def _poly(coef: np.ndarray, count: int, s: float) -> tuple[float, float]:
    """Value and derivative (per unit ``s``) of ``sum_k coef[k] s^k``."""
    f = coef[count - 1]
    fp = 0.0
    for k in range(count - 2, -1, -1):
        fp = fp * s + f
        f = f * s + coef[k]
    return f, fp


@njit(cache=True)
def _crossing(
    coef: np.ndarray, count: int, sign: float, f_end: float, length: float, xtol: float
) -> float:
    """Instant in ``(0, length]`` where the force polynomial changes sign (Newton's method on
    the exact trajectory kept inside the bracket by bisection; ``sign`` is the mode's own sign
    of ``F_lin`` at the start, ``f_end`` the opposite-signed value at ``length``)."""
    lo = 0.0
    hi = length
    f0, _ = _poly(coef, count, 0.0)
    if sign * f0 > 0.0 and f0 != f_end:
        sigma = length * f0 / (f0 - f_end)  # secant guess
    else:
        sigma = 0.5 * length
    for _ in range(100):
        f, fps = _poly(coef, count, sigma / length)
        if f == 0.0:
            return sigma
        if sign * f > 0.0:
            lo = sigma
        else:
            hi = sigma
        fp = fps / length
        new = sigma - f / fp if fp != 0.0 else np.inf
        if not lo < new < hi:
            new = 0.5 * (lo + hi)
        if abs(new - sigma) <= xtol or hi - lo <= xtol:
            return new
        sigma = new
    return sigma


@njit(cache=True)
def _refine(
    x0: np.ndarray,
    c0: np.ndarray,
    u0: np.ndarray,
    u1: np.ndarray,
    dt: float,
    cf: np.ndarray,
    df: np.ndarray,
    ready: np.ndarray,
    at: np.ndarray,
    bt: np.ndarray,
    max_switches: int,
    terms: np.ndarray,
    x_out: np.ndarray,
    c_out: np.ndarray,
) -> int:
    """One step from ``x0`` (contact ``c0``) to the next sample with switching at the exact
    instants; writes ``x_out``, ``c_out``. Returns DONE, PYTHON_STEP or a needed mode."""
    n = x0.shape[0]
    m = u0.shape[0]
    nw = c0.shape[0]
    slope = np.empty(m)
    us = np.empty(m)
    for j in range(m):
        slope[j] = (u1[j] - u0[j]) / dt
    xs = np.empty(n)
    for r in range(n):
        xs[r] = x0[r]
    c = np.empty(nw, np.bool_)
    for i in range(nw):
        c[i] = c0[i]
    x_end = np.empty(n)
    f_end = np.empty(nw)
    coef = np.empty(terms.shape[0])
    xtol = 1e-12 * dt
    tau = 0.0
    for _ in range(max_switches):
        remaining = dt - tau
        for j in range(m):
            us[j] = u0[j] + slope[j] * tau
        p = _code(c)
        if not ready[p]:
            return p
        count = _series(at[p], bt[p], xs, us, slope, remaining, terms)
        if count == 0:
            return PYTHON_STEP
        _state(terms, count, 1.0, x_end)
        _forces(cf, df, x_end, u1, f_end)
        best_sigma = remaining
        best_wheel = -1
        for i in range(nw):
            if (f_end[i] > 0.0) == c[i]:
                continue
            if best_wheel < 0:
                best_wheel = i
            _force_poly(cf, df, terms, count, us, slope, remaining, i, coef)
            sign = 1.0 if c[i] else -1.0
            sigma = _crossing(coef, count, sign, f_end[i], remaining, xtol)
            if sigma < best_sigma:
                best_sigma = sigma
                best_wheel = i
        if best_wheel < 0:
            for r in range(n):
                x_out[r] = x_end[r]
            for i in range(nw):
                c_out[i] = c[i]
            return DONE
        _state(terms, count, best_sigma / remaining, xs)
        tau += best_sigma
        c[best_wheel] = not c[best_wheel]
    for r in range(n):
        x_out[r] = x_end[r]
    for i in range(nw):
        c_out[i] = f_end[i] > 0.0
    return DONE


@njit(cache=True)
def run(
    x: np.ndarray,
    contact: np.ndarray,
    u: np.ndarray,
    k0: int,
    dt: float,
    cf: np.ndarray,
    df: np.ndarray,
    ready: np.ndarray,
    step_t: np.ndarray,
    a_t: np.ndarray,
    b_t: np.ndarray,
    refine: bool,
    max_switches: int,
    max_terms: int,
) -> tuple[int, int]:
    """Step ``x`` (N, n) and ``contact`` (N, nw) in place from sample ``k0`` to the end.

    Parameters
    ----------
    x : ndarray, shape (N, n)
        States; row ``k0`` is the start, rows after it are written.
    contact : ndarray of bool, shape (N, nw)
        Contact flags, likewise.
    u : ndarray, shape (N, m)
        Inputs ``[w, w', 1]`` per sample.
    k0 : int
    dt : float
        Sample interval, s.
    cf, df : ndarray, shapes (nw, n), (nw, m)
        Force output ``F_lin = C_f x + D_f u``, N.
    ready : ndarray of bool, shape (P,)
        Whether the matrices of mode ``p`` are filled in (``P = 2**nw``).
    step_t : ndarray, shape (P, n + 2 m, n)
        ``[Phi, Gamma0, Gamma1]^T`` per mode.
    a_t, b_t : ndarray, shapes (P, n, n), (P, m, n)
        ``A^T`` and ``B^T`` per mode (continuous time).
    refine : bool
        Split switching steps at the switching instants (False: switch at the samples).
    max_switches : int
        Most switches located in one step.
    max_terms : int
        Most terms of the sub-step series.

    Returns
    -------
    k : int
        The sample reached (``N - 1`` when done).
    status : int
        DONE, PYTHON_STEP (step ``k`` to be taken by the caller) or the code of a mode whose
        matrices are needed before stepping on from ``k``.
    """
    n_samples = x.shape[0]
    n = x.shape[1]
    nw = contact.shape[1]
    x_end = np.empty(n)
    f = np.empty(nw)
    terms = np.empty((max_terms, n))
    for k in range(k0, n_samples - 1):
        p = _code(contact[k])
        if not ready[p]:
            return k, p
        _step_matrix(step_t[p], x[k], u[k], u[k + 1], x_end)
        _forces(cf, df, x_end, u[k + 1], f)
        same = True
        for i in range(nw):
            if (f[i] > 0.0) != contact[k, i]:
                same = False
        if same or not refine:
            for r in range(n):
                x[k + 1, r] = x_end[r]
            for i in range(nw):
                contact[k + 1, i] = f[i] > 0.0
            continue
        status = _refine(
            x[k],
            contact[k],
            u[k],
            u[k + 1],
            dt,
            cf,
            df,
            ready,
            a_t,
            b_t,
            max_switches,
            terms,
            x[k + 1],
            contact[k + 1],
        )
        if status != DONE:
            return k, status
    return n_samples - 1, DONE
