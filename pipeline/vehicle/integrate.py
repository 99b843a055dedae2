r"""Linear wheel-contact models with tyre lift-off, and their exact time stepping.

Model
-----
A body with ``nb`` degrees of freedom ``q_b`` (heave, or heave-roll-pitch) rests on ``nw``
suspension corners; corner ``i`` of the body moves by ``(T q_b)_i`` and carries an unsprung mass
``m_u,i`` with displacement ``z_u,i``. All displacements are deviations from static equilibrium
on a flat road (positive up). With ``q = [q_b, z_u]`` (``n_dof = nb + nw``)::

    M q'' + C_s q' + K_s q = S^T f_t,        f_t,i = k_t,i (w_i - z_u,i) + c_t,i (w'_i - z_u,i')

where ``K_s = [[T^T K T, -T^T K], [-K T, K]]`` (``K = diag(k_s)``, ``C_s`` alike with ``c_s``)
and ``S`` selects the unsprung coordinates. ``f_t`` is the dynamic tyre force; the wheel load is
``F_i = F_static,i + f_t,i``.

Lift-off: a tyre cannot pull. With ``F_lin,i = F_static,i + k_t,i (w_i - z_u,i) + c_t,i (w'_i -
z_u,i')`` the contact force is ``F_i = max(F_lin,i, 0)``; when ``F_lin,i <= 0`` wheel ``i`` is
airborne and its equation becomes ``m_u,i z_u,i'' = -(suspension force) - F_static,i`` (its own
weight and the static spring preload are no longer carried by the road). The system is therefore
piecewise affine with ``2**nw`` modes (contact pattern per wheel).

State space (one mode), ``x = [q, q']`` (``2 n_dof`` states) and input
``u = [w (nw), w' (nw), 1]``::

    x' = A x + B u,    F_lin = C_f x + D_f u

Discrete form (first-order hold: ``u`` linear between samples ``t_k`` and ``t_k + dt``, exact for
such input)::

    x[k+1] = Phi x[k] + Gamma0 u[k] + Gamma1 u[k+1]
    expm([[A, B, 0], [0, 0, I], [0, 0, 0]] dt) = [[Phi, E1, E2], [0, I, I dt], [0, 0, I]]
    Gamma1 = E2 / dt,  Gamma0 = E1 - E2 / dt

Switching. With ``switching="refine"`` (default) a step whose end state disagrees with its mode
(``F_lin > 0`` vs contact) is split at the switching instant, found by Newton's method
(bracketed, bisection as safeguard) on ``F_lin`` of the exact sub-step trajectory - in closed
form ``Re(sum_j a_j e^{lam_j s}) + alpha + beta s`` from the eigen-decomposition of ``A``, or by
the augmented exponential where ``A`` is singular (time tolerance ``1e-12 dt``); the rest of
the step is propagated in the new mode, repeatedly if several wheels switch in the same step. The
remaining error is (a) the first-order-hold approximation of the input itself, O(dt^2), the same
as without lift-off, and (b) a lift-off and touch-down of the same wheel inside ONE step is not
seen (the wheel is treated as in contact for that step); the airborne time missed this way is
below ``dt`` per event and vanishes as ``dt -> 0``. With ``switching="sample"`` the mode is only
updated at the samples; its error is first order in ``dt`` (kept for comparison and tests).

Fast path. Within one contact mode the recursion is linear time invariant; it is evaluated in
the modal coordinates of ``Phi`` (``Phi = V diag(lambda) V^-1``) as ``n`` first-order complex
recursions, with :func:`scipy.signal.lfilter` per mode for long windows and in closed-form
blocks for all modes at once for short ones (the plain loop where ``V`` is badly conditioned).
With lift-off enabled it runs in windows (16 steps, doubling) in the wheels' first mode until
the first sample whose contact condition disagrees with the mode (found vectorised); from that
step on the compiled stepping of :mod:`pipeline.vehicle.switching` (numba) takes the rest of
the run: the same exact recursion sample by sample, the same switching refinement, with the
sub-step trajectory as the Taylor series of the augmented exponential applied to its vector
(about 0.2 us per step and 3 us per switch, against some 120 us per switch in Python). numba
is imported, and its kernel compiled or loaded from its cache, only when a switch occurs. The
plain-Python stepping (``fast=False``) is kept as the reference it is tested against.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal

from pipeline.errors import InputError

Switching = Literal["refine", "sample"]

_MAX_SWITCHES_PER_STEP = 16
#: Most Taylor terms of a compiled sub-step trajectory (beyond: that step in Python).
_MAX_SERIES_TERMS = 40
#: Largest condition number of the eigenvector matrix accepted for the modal fast path.
_MAX_MODAL_CONDITION = 1e8
#: The same for modes with a wheel airborne (some are nearly defective).
_MAX_AIRBORNE_CONDITION = 1e4
#: Windows up to this many steps run the modal recursion in closed-form blocks (all modes at
#: once) instead of one ``lfilter`` call per mode, whose fixed cost dominates short windows.
_SHORT_WINDOW = 512
#: Most closed-form blocks per window (beyond, one lfilter per mode or the plain loop).
_MAX_BLOCKS = 8
#: Largest growth ``|lam|^-t`` allowed inside one closed-form block.
_MAX_BLOCK_GROWTH = 1e3
#: First window of the fast path (steps); doubled after every window without a switch.
_FIRST_WINDOW = 16
_LONGEST_WINDOW = 1 << 16
_GROWTH = 2


@dataclass(frozen=True, eq=False)
class LinearVehicleModel:
    """A body on ``nw`` suspension corners with unilateral tyres (see module docstring).

    Parameters
    ----------
    name : str
        Model name (``"quarter_car"``, ``"full_car"``, ...).
    body_mass : ndarray, shape (nb,)
        Diagonal of the body mass matrix (kg for translations, kg m^2 for rotations).
    attachment : ndarray, shape (nw, nb)
        ``T``: vertical displacement of body corner ``i`` is ``T[i] @ q_b``, m.
    unsprung_mass_kg, suspension_stiffness_N_per_m, suspension_damping_Ns_per_m,
    tyre_stiffness_N_per_m, tyre_damping_Ns_per_m, static_load_N : ndarray, shape (nw,)
        Per-corner parameters and static wheel loads.
    wheel_names : tuple of str, length nw
    body_dof_names : tuple of str, length nb
    """

    name: str
    body_mass: np.ndarray
    attachment: np.ndarray
    unsprung_mass_kg: np.ndarray
    suspension_stiffness_N_per_m: np.ndarray
    suspension_damping_Ns_per_m: np.ndarray
    tyre_stiffness_N_per_m: np.ndarray
    tyre_damping_Ns_per_m: np.ndarray
    static_load_N: np.ndarray
    wheel_names: tuple[str, ...]
    body_dof_names: tuple[str, ...]
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # ---------------------------------------------------------------- sizes and names
    @property
    def n_wheels(self) -> int:
        return len(self.unsprung_mass_kg)

    @property
    def n_body(self) -> int:
        return len(self.body_mass)

    @property
    def n_dof(self) -> int:
        return self.n_body + self.n_wheels

    @property
    def n_states(self) -> int:
        return 2 * self.n_dof

    @property
    def n_inputs(self) -> int:
        return 2 * self.n_wheels + 1

    @property
    def dof_names(self) -> tuple[str, ...]:
        return (*self.body_dof_names, *(f"{w}_zu" for w in self.wheel_names))

    @property
    def state_names(self) -> tuple[str, ...]:
        return (*self.dof_names, *(f"{d}_rate" for d in self.dof_names))

    # ---------------------------------------------------------------- matrices
    def mass_matrix(self) -> np.ndarray:
        """``M``, shape (n_dof, n_dof)."""
        return np.diag(np.concatenate([self.body_mass, self.unsprung_mass_kg]))

    def _suspension_matrix(self, corner: np.ndarray) -> np.ndarray:
        t = self.attachment
        d = np.diag(corner)
        return np.block([[t.T @ d @ t, -t.T @ d], [-d @ t, d]])

    def stiffness_matrix(self, contact: np.ndarray | None = None) -> np.ndarray:
        """``K = K_s + diag(0, k_t * contact)``, shape (n_dof, n_dof)."""
        return self._suspension_matrix(self.suspension_stiffness_N_per_m) + self._tyre(
            self.tyre_stiffness_N_per_m, contact
        )

    def damping_matrix(self, contact: np.ndarray | None = None) -> np.ndarray:
        """``C = C_s + diag(0, c_t * contact)``, shape (n_dof, n_dof)."""
        return self._suspension_matrix(self.suspension_damping_Ns_per_m) + self._tyre(
            self.tyre_damping_Ns_per_m, contact
        )

    def _tyre(self, values: np.ndarray, contact: np.ndarray | None) -> np.ndarray:
        on = np.ones(self.n_wheels) if contact is None else np.asarray(contact, dtype=float)
        return np.diag(np.concatenate([np.zeros(self.n_body), values * on]))

    def state_space(self, contact: tuple[bool, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Continuous ``A`` (n_states, n_states) and ``B`` (n_states, n_inputs) of one mode.

        ``contact`` is the contact flag per wheel (all in contact when None).
        """
        contact_arr = np.ones(self.n_wheels, bool) if contact is None else np.asarray(contact)
        nd, nb, nw = self.n_dof, self.n_body, self.n_wheels
        m_inv = 1.0 / np.concatenate([self.body_mass, self.unsprung_mass_kg])
        k = self.stiffness_matrix(contact_arr)
        c = self.damping_matrix(contact_arr)
        a = np.zeros((2 * nd, 2 * nd))
        a[:nd, nd:] = np.eye(nd)
        a[nd:, :nd] = -m_inv[:, None] * k
        a[nd:, nd:] = -m_inv[:, None] * c
        b = np.zeros((2 * nd, 2 * nw + 1))
        rows = nd + nb + np.arange(nw)
        mu_inv = 1.0 / self.unsprung_mass_kg
        on = contact_arr.astype(float)
        b[rows, np.arange(nw)] = self.tyre_stiffness_N_per_m * mu_inv * on
        b[rows, nw + np.arange(nw)] = self.tyre_damping_Ns_per_m * mu_inv * on
        b[rows, 2 * nw] = -self.static_load_N * mu_inv * (1.0 - on)
        return a, b

    def force_output(self) -> tuple[np.ndarray, np.ndarray]:
        """``C_f`` (nw, n_states), ``D_f`` (nw, n_inputs) with ``F_lin = C_f x + D_f u``, N."""
        nd, nb, nw = self.n_dof, self.n_body, self.n_wheels
        cf = np.zeros((nw, 2 * nd))
        idx = np.arange(nw)
        cf[idx, nb + idx] = -self.tyre_stiffness_N_per_m
        cf[idx, nd + nb + idx] = -self.tyre_damping_Ns_per_m
        df = np.zeros((nw, 2 * nw + 1))
        df[idx, idx] = self.tyre_stiffness_N_per_m
        df[idx, nw + idx] = self.tyre_damping_Ns_per_m
        df[:, 2 * nw] = self.static_load_N
        return cf, df

    def equilibrium_state(self, road_height_m: np.ndarray) -> np.ndarray:
        """Static equilibrium (all wheels in contact) on constant road heights, (n_states,)."""
        a, b = self.state_space()
        u = np.concatenate([road_height_m, np.zeros(self.n_wheels), [1.0]])
        return -np.linalg.solve(a, b @ u)

    # ---------------------------------------------------------------- discrete modes (cached)
    def discrete(self, contact: tuple[bool, ...], dt_s: float) -> _DiscreteMode:
        """First-order-hold discretisation of one contact mode at step ``dt_s`` (cached)."""
        key = (tuple(bool(c) for c in contact), float(dt_s))
        mode = self._cache.get(key)
        if mode is None:
            a, b = self.state_space(key[0])
            mode = _DiscreteMode(a, b, dt_s)
            self._cache[key] = mode
        return mode


@dataclass(frozen=True)
class _ModalForm:
    """The recursion in modal coordinates, one coordinate per real mode or conjugate pair.

    ``y[k+1] = lam y[k] + h0 u[k] + h1 u[k+1]``, ``y[0] = to_modal x[0]``, ``x = Re(w y)``.

    Attributes
    ----------
    lam : ndarray of complex, shape (r,)
    w : ndarray of complex, shape (n, r)
    h0, h1 : ndarray of complex, shape (r, m)
    to_modal : ndarray of complex, shape (r, n)
    input_map : ndarray, shape (m, 4 r)
        Real ``[h0, h1]^T`` with the real and imaginary parts of each column interleaved, so
        that ``(u @ input_map).view(complex)`` is ``[h0 u, h1 u]`` time-major, (N, 2 r).
    output_map : ndarray, shape (2 r, n)
        Rows ``Re w[:, j]``, ``-Im w[:, j]`` interleaved: ``x = y.view(float) @ output_map``
        for time-major complex ``y`` (N, r).
    """

    lam: np.ndarray
    w: np.ndarray
    h0: np.ndarray
    h1: np.ndarray
    to_modal: np.ndarray
    input_map: np.ndarray
    output_map: np.ndarray
    block: int
    powers: np.ndarray
    inv_powers: np.ndarray

    @classmethod
    def build(
        cls,
        lam: np.ndarray,
        w: np.ndarray,
        h0: np.ndarray,
        h1: np.ndarray,
        to_modal: np.ndarray,
    ) -> _ModalForm:
        r, m = h0.shape
        input_map = np.empty((m, 4 * r))
        for block, h in enumerate((h0, h1)):
            input_map[:, 2 * r * block : 2 * r * (block + 1) : 2] = h.real.T
            input_map[:, 2 * r * block + 1 : 2 * r * (block + 1) : 2] = h.imag.T
        output_map = np.empty((2 * r, w.shape[0]))
        output_map[0::2] = w.real.T
        output_map[1::2] = -w.imag.T
        smallest = float(np.min(np.abs(lam)))
        decay = -np.log(smallest) if 0.0 < smallest < 1.0 else 0.0
        block = _SHORT_WINDOW if decay == 0.0 else int(np.log(_MAX_BLOCK_GROWTH) / decay)
        block = max(1, min(_SHORT_WINDOW, block))
        steps = np.arange(block + 1)[:, None]
        powers = lam[None, :] ** steps
        inv_powers = (1.0 / lam[None, :]) ** steps
        return cls(lam, w, h0, h1, to_modal, input_map, output_map, block, powers, inv_powers)


class _DiscreteMode:
    """``Phi, Gamma0, Gamma1`` of one mode, plus lazily its modal decomposition."""

    def __init__(self, a: np.ndarray, b: np.ndarray, dt_s: float) -> None:
        n, m = b.shape
        aug = np.zeros((n + 2 * m, n + 2 * m))
        aug[:n, :n] = a
        aug[:n, n : n + m] = b
        aug[n : n + m, n + m :] = np.eye(m)
        e = scipy.linalg.expm(aug * dt_s)
        self.a, self.b, self.dt_s = a, b, dt_s
        self.phi = e[:n, :n]
        e1, e2 = e[:n, n : n + m], e[:n, n + m :]
        self.gamma1 = e2 / dt_s
        self.gamma0 = e1 - self.gamma1
        self._modal: _ModalForm | None = None
        self._modal_ok: bool | None = None

    def modal(self, max_condition: float = _MAX_MODAL_CONDITION) -> _ModalForm | None:
        """Modal form of the recursion, or None if the condition number of ``Phi``'s
        eigenvectors is ``max_condition`` or more."""
        if self._modal_ok is None:
            lam, v = np.linalg.eig(self.phi)
            self._condition = float(np.linalg.cond(v))
            ok = bool(self._condition < _MAX_MODAL_CONDITION)
            self._modal_ok = ok
            if ok:
                v_inv = np.linalg.inv(v)
                keep, weight = [], []
                used = np.zeros(len(lam), bool)
                for j in range(len(lam)):
                    if used[j]:
                        continue
                    used[j] = True
                    if lam[j].imag == 0.0:
                        keep.append(j)
                        weight.append(1.0)
                        continue
                    # x is real: the conjugate eigenvalue's coordinate is the conjugate
                    # sequence, so keep one of the pair with weight 2 (x = 2 Re(v_j y_j)).
                    others = np.flatnonzero(~used)
                    p = others[np.argmin(np.abs(lam[others] - np.conj(lam[j])))]
                    used[p] = True
                    keep.append(j)
                    weight.append(2.0)
                keep_arr = np.array(keep)
                w = v[:, keep_arr] * np.array(weight)
                h0 = v_inv[keep_arr] @ self.gamma0
                h1 = v_inv[keep_arr] @ self.gamma1
                self._modal = _ModalForm.build(lam[keep_arr], w, h0, h1, v_inv[keep_arr])
        return self._modal if self._condition < max_condition else None

    def _eigen(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Eigen-decomposition of ``A`` if ``A`` is invertible and well conditioned."""
        if not hasattr(self, "_eig"):
            lam, v = np.linalg.eig(self.a)
            # singular A (rigid modes of a flying body: cond ~1e17) or nearly defective V
            ok = np.linalg.cond(self.a) < 1e12 and np.linalg.cond(v) < 1e6
            self._eig = (lam, v, np.linalg.inv(v)) if ok else None
        return self._eig

    def trajectory(
        self,
        x: np.ndarray,
        u_start: np.ndarray,
        u_slope: np.ndarray,
        cf: np.ndarray,
        df: np.ndarray,
    ) -> _Trajectory:
        """The exact motion from ``x`` under input ``u_start + u_slope * t`` in this mode."""
        eig = self._eigen()
        if eig is None:
            return _ExpmTrajectory(self, x, u_start, u_slope, cf, df)
        # cf, df are the model's force output (the same for every call on this model)
        maps = getattr(self, "_trajectory_maps", None)
        if maps is None:
            maps = self._build_trajectory_maps(eig, cf, df)
            self._trajectory_maps = maps
        return _ModalTrajectory(maps, x, u_start, u_slope)

    def _build_trajectory_maps(self, eig, cf: np.ndarray, df: np.ndarray) -> tuple:
        """Matrices from ``z = [x, u_start, u_slope]`` to the closed-form trajectory."""
        lam, v, v_inv = eig
        n, m = self.b.shape
        a_inv_b = (v @ ((v_inv @ self.b) / lam[:, None])).real
        a_inv = (v @ (v_inv / lam[:, None])).real
        # p1 = -A^-1 B u_slope, p0 = A^-1 p1 - A^-1 B u_start
        p_map = np.zeros((2 * n, n + 2 * m))
        p_map[:n, n : n + m] = -a_inv_b
        p_map[:n, n + m :] = -a_inv @ a_inv_b
        p_map[n:, n + m :] = -a_inv_b
        shift = -p_map[:n].copy()
        shift[:, :n] += np.eye(n)
        c_map = v_inv @ shift  # c = V^-1 (x - p0)
        nw = cf.shape[0]
        ab_map = np.zeros((2 * nw, n + 2 * m))
        ab_map[:nw] = cf @ p_map[:n]
        ab_map[:nw, n : n + m] += df
        ab_map[nw:] = cf @ p_map[n:]
        ab_map[nw:, n + m :] += df
        cfv = cf @ v
        rates = np.stack([cfv, cfv * lam], axis=1)  # (nw, 2, n)
        return (lam, v, p_map, c_map, ab_map, rates, n, nw)

    def propagate(
        self, x: np.ndarray, u_start: np.ndarray, u_slope: np.ndarray, tau_s: float
    ) -> np.ndarray:
        """Exact state after ``tau_s`` from ``x`` with input ``u_start + u_slope * t``.

        With ``A`` diagonalisable and invertible: ``x(t) = e^{A t} (x - p0) + p0 + p1 t`` with
        the particular solution ``p1 = -A^-1 B u_slope``, ``p0 = A^-1 (p1 - B u_start)``;
        otherwise (a free-flying body has rigid modes) the augmented matrix exponential.
        """
        eig = self._eigen()
        b0, b1 = self.b @ u_start, self.b @ u_slope
        if eig is not None:
            lam, v, v_inv = eig
            p1 = -(v @ ((v_inv @ b1) / lam)).real
            p0 = (v @ ((v_inv @ (p1 - b0)) / lam)).real
            return (v @ (np.exp(lam * tau_s) * (v_inv @ (x - p0)))).real + p0 + p1 * tau_s
        return self.propagate_expm(x, u_start, u_slope, tau_s)

    def propagate_expm(
        self, x: np.ndarray, u_start: np.ndarray, u_slope: np.ndarray, tau_s: float
    ) -> np.ndarray:
        """Same as :meth:`propagate` by the exponential of the augmented matrix (reference)."""
        n = len(x)
        aug = np.zeros((n + 2, n + 2))
        aug[:n, :n] = self.a
        aug[:n, n] = self.b @ u_slope
        aug[:n, n + 1] = self.b @ u_start
        aug[n, n + 1] = 1.0
        z0 = np.concatenate([x, [0.0, 1.0]])
        return (expm_taylor(aug * tau_s) @ z0)[:n]


class _Trajectory:
    """Exact state ``x(sigma)`` and wheel forces ``F_lin(sigma)`` within one sub-step."""

    def state(self, sigma: float) -> np.ndarray:
        raise NotImplementedError

    def force(self, i: int, sigma: float) -> tuple[float, float]:
        """``F_lin`` of wheel ``i`` and its time derivative at ``sigma``, N and N/s."""
        raise NotImplementedError

    def crossing(self, i: int, sign: float, f_end: float, length: float, xtol: float) -> float:
        """Instant in ``(0, length]`` where ``F_lin`` of wheel ``i`` changes sign.

        ``sign`` is the mode's own sign of ``F_lin`` at the start (+1 in contact), ``f_end``
        the (opposite-signed) value at ``length``. Newton's method on the exact trajectory,
        kept inside the bracket by bisection; stops when the step is below ``xtol``.
        """
        lo, hi = 0.0, length
        f0, _ = self.force(i, 0.0)
        if sign * f0 > 0.0 and f0 != f_end:
            sigma = length * f0 / (f0 - f_end)  # secant guess
        else:
            sigma = 0.5 * length
        for _ in range(100):
            f, fp = self.force(i, sigma)
            if f == 0.0:
                return sigma
            if sign * f > 0.0:
                lo = sigma
            else:
                hi = sigma
            step = f / fp if fp != 0.0 else np.inf
            new = sigma - step
            if not lo < new < hi:
                new = 0.5 * (lo + hi)
            if abs(new - sigma) <= xtol or hi - lo <= xtol:
                return new
            sigma = new
        return sigma


class _ModalTrajectory(_Trajectory):
    """``x(s) = Re(V (e^{lam s} c)) + p0 + p1 s`` for an invertible, diagonalisable ``A``."""

    def __init__(self, maps: tuple, x, u_start, u_slope) -> None:
        lam, v, p_map, c_map, ab_map, rates, n, nw = maps
        z = np.concatenate([x, u_start, u_slope])
        self.lam, self.v, self.n, self.nw = lam, v, n, nw
        self.p = p_map @ z  # [p0, p1]
        self.c = c_map @ z
        self.ab = ab_map @ z  # [alpha, beta] per wheel
        self.coef = rates * self.c  # (nw, 2, n): F and dF/dt modal weights

    def state(self, sigma: float) -> np.ndarray:
        n = self.n
        return (self.v @ (np.exp(self.lam * sigma) * self.c)).real + self.p[:n] + self.p[n:] * sigma

    def force(self, i: int, sigma: float) -> tuple[float, float]:
        f, fp = (self.coef[i] @ np.exp(self.lam * sigma)).real
        beta = self.ab[self.nw + i]
        return float(f + self.ab[i] + beta * sigma), float(fp + beta)


class _ExpmTrajectory(_Trajectory):
    """The same by the augmented matrix exponential (singular ``A``: a flying body)."""

    def __init__(self, mode, x, u_start, u_slope, cf, df) -> None:
        self.mode, self.x, self.u_start, self.u_slope = mode, x, u_start, u_slope
        self.cf, self.df = cf, df

    def state(self, sigma: float) -> np.ndarray:
        return self.mode.propagate_expm(self.x, self.u_start, self.u_slope, sigma)

    def force(self, i: int, sigma: float) -> tuple[float, float]:
        xs = self.state(sigma) if sigma > 0.0 else self.x
        us = self.u_start + self.u_slope * sigma
        f = self.cf[i] @ xs + self.df[i] @ us
        fp = self.cf[i] @ (self.mode.a @ xs + self.mode.b @ us) + self.df[i] @ self.u_slope
        return float(f), float(fp)


def expm_taylor(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a degree-14 Taylor polynomial.

    After scaling ``||X / 2^s||_1 <= 1/2`` the truncation error is below ``0.5^15 / 15! ~ 2e-17``
    relative. Used for the small switching sub-steps, where it is faster and steadier than
    :func:`scipy.linalg.expm` (tested against it).
    """
    norm = np.abs(matrix).sum(axis=0).max()
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0 else 0
    x = matrix / (2.0**squarings)
    term = np.eye(len(matrix))
    total = term.copy()
    for k in range(1, 15):
        term = term @ x / k
        total += term
    for _ in range(squarings):
        total = total @ total
    return total


# -------------------------------------------------------------------- linear recursions
def linear_recursion_loop(
    phi: np.ndarray, gamma0: np.ndarray, gamma1: np.ndarray, u: np.ndarray, x0: np.ndarray
) -> np.ndarray:
    """Plain reference: ``x[k+1] = Phi x[k] + Gamma0 u[k] + Gamma1 u[k+1]``, shape (N, n)."""
    x = np.empty((len(u), len(x0)))
    x[0] = x0
    for k in range(len(u) - 1):
        x[k + 1] = phi @ x[k] + gamma0 @ u[k] + gamma1 @ u[k + 1]
    return x


def _linear_recursion(
    mode: _DiscreteMode,
    u: np.ndarray,
    x0: np.ndarray,
    out: np.ndarray | None = None,
    max_condition: float = _MAX_MODAL_CONDITION,
) -> np.ndarray:
    """Fast evaluation of the same recursion in modal coordinates, shape (N, n).

    All products are time-major real BLAS products (``(N, m) @ (m, k)``); the pipeline pins
    BLAS to one thread, where such thin products run at memory speed. ``out`` (N, n), if
    given, receives the states (row 0 is ``x0``).
    """
    n_samples = len(u)
    modal = mode.modal(max_condition)
    steps = n_samples - 1
    if modal is None or (steps < 64 and steps > _MAX_BLOCKS * modal.block):
        x = linear_recursion_loop(mode.phi, mode.gamma0, mode.gamma1, u, x0)
        if out is None:
            return x
        out[:] = x
        return out
    r = len(modal.lam)
    inputs = (u @ modal.input_map).view(complex)  # (N, 2r): [h0 u, h1 u]
    g = inputs[:-1, :r] + inputs[1:, r:]
    y0 = modal.to_modal @ x0
    y = np.empty((n_samples, r), dtype=complex)
    y[0] = y0
    if steps <= min(_SHORT_WINDOW, _MAX_BLOCKS * modal.block):
        _blocked_recursion(modal, g, y)
    else:
        for j, lam in enumerate(modal.lam):
            y[1:, j] = scipy.signal.lfilter([1.0], [1.0, -lam], g[:, j], zi=[lam * y0[j]])[0]
    return np.matmul(y.view(float), modal.output_map, out=out)


def _blocked_recursion(modal: _ModalForm, g: np.ndarray, y: np.ndarray) -> None:
    """``y[j+1] = lam y[j] + g[j]`` for all modes at once, in blocks of ``modal.block`` steps.

    Within a block ``y[s+t] = lam^t (y[s] + sum_{i<t} lam^-(i+1) g[s+i])``; the block length
    keeps ``|lam|^-t`` below ``_MAX_BLOCK_GROWTH`` so that rounding grows by at most that factor.
    """
    b = modal.block
    n = len(g)
    for s in range(0, n, b):
        t = min(b, n - s)
        acc = np.cumsum(modal.inv_powers[1 : t + 1] * g[s : s + t], axis=0)
        acc += y[s]
        y[s + 1 : s + t + 1] = modal.powers[1 : t + 1] * acc


# -------------------------------------------------------------------- simulation core
@dataclass(frozen=True)
class TimeResponse:
    """Raw result of :func:`simulate_inputs` (arrays on the time grid, rows are samples)."""

    states: np.ndarray  # (N, n_states)
    contact_force_N: np.ndarray  # (N, nw) wheel load, >= 0 with lift-off
    airborne: np.ndarray  # (N, nw) bool
    accelerations: np.ndarray  # (N, n_dof)


def road_input_matrix(
    road_height_m: np.ndarray, road_rate_mps: np.ndarray | None, sample_interval_s: float
) -> np.ndarray:
    """Input ``u = [w, w', 1]`` per sample, shape (N, 2 nw + 1).

    ``road_rate_mps`` defaults to the second-order finite difference of ``road_height_m``.
    """
    w = np.asarray(road_height_m, dtype=float)
    if road_rate_mps is None:
        rate = (
            np.gradient(w, sample_interval_s, axis=0, edge_order=2)
            if len(w) > 2
            else (np.gradient(w, sample_interval_s, axis=0))
        )
    else:
        rate = np.asarray(road_rate_mps, dtype=float)
    return np.hstack([w, rate, np.ones((len(w), 1))])


def uniform_interval(time_s: np.ndarray, source: str = "time_s") -> float:
    """Sample interval of a uniform time grid, s; InputError if it is not uniform."""
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise InputError(source, "time_s", "at least 2 samples", f"shape {t.shape}")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    steps = np.diff(t)
    if not np.isfinite(dt) or dt <= 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise InputError(
            source,
            "time_s",
            "a uniform, increasing time grid",
            f"steps from {steps.min():.6g} to {steps.max():.6g} s",
        )
    return float(dt)


def simulate_inputs(
    model: LinearVehicleModel,
    sample_interval_s: float,
    road_height_m: np.ndarray,
    road_rate_mps: np.ndarray | None = None,
    initial_state: np.ndarray | None = None,
    lift_off: bool = True,
    switching: Switching = "refine",
    fast: bool = True,
    accelerations: bool = True,
) -> TimeResponse:
    """Simulate ``model`` on per-wheel road inputs given on a uniform time grid.

    Parameters
    ----------
    model : LinearVehicleModel
    sample_interval_s : float
        Time step ``dt`` of the grid, s.
    road_height_m : ndarray, shape (N, nw)
        Road (effective) height under each wheel at each sample, m.
    road_rate_mps : ndarray, shape (N, nw), optional
        Its time derivative, m/s (used by the tyre damping); finite differences if omitted.
    initial_state : ndarray, shape (n_states,), optional
        State at the first sample; default the static equilibrium on the first road heights.
        Continue a long drive in chunks by starting each chunk at the previous chunk's LAST
        sample with ``initial_state=previous.states[-1]``.
    lift_off : bool
        Model tyre lift-off (contact force ``max(F_lin, 0)``); if False the tyre may pull.
    switching : {"refine", "sample"}
        Switching-instant handling (see module docstring).
    fast : bool
        Use the modal fast path in contact (False: plain loop everywhere, the reference).
    accelerations : bool
        Compute the DOF accelerations (False: an empty (N, 0) array, saving N x n_dof memory).

    Returns
    -------
    TimeResponse
    """
    dt = float(sample_interval_s)
    u = road_input_matrix(road_height_m, road_rate_mps, dt)
    nw = model.n_wheels
    if u.shape[1] != 2 * nw + 1:
        raise InputError("road input", "columns", f"{nw} wheel columns", f"{(u.shape[1] - 1) // 2}")
    n_samples = len(u)
    x0 = (
        model.equilibrium_state(u[0, :nw])
        if initial_state is None
        else np.asarray(initial_state, dtype=float)
    )
    if x0.shape != (model.n_states,):
        raise InputError(
            "initial_state", "shape", f"({model.n_states},)", f"{np.shape(initial_state)}"
        )
    cf, df = model.force_output()
    x = np.empty((n_samples, model.n_states))
    contact = np.empty((n_samples, nw), bool)
    x[0] = x0
    contact[0] = (cf @ x0 + df @ u[0]) > 0 if lift_off else True

    k = 0
    window = _FIRST_WINDOW if lift_off else n_samples
    while k < n_samples - 1:
        if fast:
            # the linear recursion of the current mode over a window, then the first sample
            # whose contact condition disagrees with the mode (vectorised)
            pattern = tuple(bool(c) for c in contact[k])
            end = min(n_samples - 1, k + window)
            mode = model.discrete(pattern, dt)
            x_k = x[k].copy()
            # written in place; rows past a switch are overwritten by the stepping below
            # modes with a wheel airborne: the modal form only where it is well conditioned
            limit = _MAX_MODAL_CONDITION if all(pattern) else _MAX_AIRBORNE_CONDITION
            xw = _linear_recursion(mode, u[k : end + 1], x_k, x[k : end + 1], limit)
            x[k] = x_k
            if lift_off:
                force = xw[1:] @ cf.T + u[k + 1 : end + 1] @ df.T
                bad = np.flatnonzero(((force > 0) != contact[k]).any(axis=1))
            else:
                bad = np.empty(0, int)
            if bad.size == 0:
                contact[k + 1 : end + 1] = contact[k]
                k = end
                window = min(_GROWTH * window, _LONGEST_WINDOW)
                continue
            good = bad[0]  # rows k+1 .. k+good keep the mode
            contact[k + 1 : k + good + 1] = contact[k]
            # the first switch: the compiled stepping takes the rest of the run
            _compiled_stepping(model, dt, x, contact, u, k + good, cf, df, switching)
            break
        # the plain reference: one exact step with switching from sample k to k+1
        x[k + 1], contact[k + 1] = _step(
            model, dt, x[k], contact[k], u[k], u[k + 1], cf, df, lift_off, switching
        )
        k += 1

    linear_force = x @ cf.T + u @ df.T
    force = np.where(contact, np.maximum(linear_force, 0.0), 0.0) if lift_off else linear_force
    return TimeResponse(
        states=x,
        contact_force_N=force,
        airborne=~contact,
        accelerations=(
            _accelerations(model, x, u, contact, linear_force)
            if accelerations
            else np.empty((len(x), 0))
        ),
    )


class _ModeTables:
    """Per contact code ``p`` the matrices the compiled stepping needs, filled on demand."""

    def __init__(self, model: LinearVehicleModel, dt: float) -> None:
        n, m, modes = model.n_states, model.n_inputs, 1 << model.n_wheels
        self.model, self.dt = model, dt
        self.ready = np.zeros(modes, bool)
        self.step_t = np.zeros((modes, n + 2 * m, n))
        self.a_t = np.zeros((modes, n, n))
        self.b_t = np.zeros((modes, m, n))

    def prepare(self, code: int) -> None:
        pattern = tuple(bool(code >> i & 1) for i in range(self.model.n_wheels))
        mode = self.model.discrete(pattern, self.dt)
        self.step_t[code] = np.hstack([mode.phi, mode.gamma0, mode.gamma1]).T
        self.a_t[code] = mode.a.T
        self.b_t[code] = mode.b.T
        self.ready[code] = True


def _compiled_stepping(
    model: LinearVehicleModel,
    dt: float,
    x: np.ndarray,
    contact: np.ndarray,
    u: np.ndarray,
    k: int,
    cf: np.ndarray,
    df: np.ndarray,
    switching: Switching,
) -> None:
    """Rows ``k + 1 ..`` of ``x`` and ``contact`` by the compiled stepping with lift-off
    (:mod:`pipeline.vehicle.switching`; imported here, at the first contact switch, so that
    runs without one never import or compile numba)."""
    from pipeline.vehicle import switching as compiled

    key = ("switching", float(dt))
    tables = model._cache.get(key)
    if tables is None:
        tables = _ModeTables(model, dt)
        model._cache[key] = tables
    n_samples = len(x)
    while k < n_samples - 1:
        k, status = compiled.run(
            x,
            contact,
            u,
            k,
            dt,
            cf,
            df,
            tables.ready,
            tables.step_t,
            tables.a_t,
            tables.b_t,
            switching == "refine",
            _MAX_SWITCHES_PER_STEP,
            _MAX_SERIES_TERMS,
        )
        if status == compiled.PYTHON_STEP:
            x[k + 1], contact[k + 1] = _step(
                model, dt, x[k], contact[k], u[k], u[k + 1], cf, df, True, switching, True
            )
            k += 1
        elif status >= 0:
            tables.prepare(status)


def _step(
    model: LinearVehicleModel,
    dt: float,
    x: np.ndarray,
    contact: np.ndarray,
    u0: np.ndarray,
    u1: np.ndarray,
    cf: np.ndarray,
    df: np.ndarray,
    lift_off: bool,
    switching: Switching,
    known_switch: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """One step from sample ``x`` to the next; ``known_switch``: a wheel is known to switch
    (the fast path saw it), so the plain step in the current mode is skipped."""
    contact = contact.copy() if lift_off else np.ones_like(contact)
    if not (known_switch and switching == "refine"):
        mode = model.discrete(tuple(contact), dt)
        x_end = mode.phi @ x + mode.gamma0 @ u0 + mode.gamma1 @ u1
        if not lift_off:
            return x_end, contact
        wanted = (cf @ x_end + df @ u1) > 0
        if (wanted == contact).all():
            return x_end, contact
        if switching == "sample":
            return x_end, wanted
    slope = (u1 - u0) / dt
    tau = 0.0
    x_start = x
    for _ in range(_MAX_SWITCHES_PER_STEP):
        remaining = dt - tau
        u_start = u0 + slope * tau
        mode = model.discrete(tuple(contact), dt)
        path = mode.trajectory(x_start, u_start, slope, cf, df)
        x_end = path.state(remaining)
        f_end = cf @ x_end + df @ u1
        wanted = f_end > 0
        flips = np.flatnonzero(wanted != contact)
        if flips.size == 0:
            return x_end, contact
        best_sigma, best_wheel = remaining, int(flips[0])
        for i in flips:
            sign = 1.0 if contact[i] else -1.0
            sigma = path.crossing(int(i), sign, float(f_end[i]), remaining, 1e-12 * dt)
            if sigma < best_sigma:
                best_sigma, best_wheel = sigma, int(i)
        x_start = path.state(best_sigma)
        tau += best_sigma
        contact[best_wheel] = not contact[best_wheel]
    return x_end, wanted


def _accelerations(
    model: LinearVehicleModel,
    x: np.ndarray,
    u: np.ndarray,
    contact: np.ndarray,
    linear_force: np.ndarray,
) -> np.ndarray:
    """DOF accelerations ``q''`` (N, n_dof) of the states in their contact modes.

    All rows by the all-contact mode; an airborne wheel's own unsprung acceleration then
    loses its tyre force: it differs from the contact mode's by ``-F_lin,i / m_u,i`` exactly
    (the mode's tyre stiffness, damping and road input act on that row only, and the airborne
    row carries ``-F_static,i`` instead).
    """
    nd, nb = model.n_dof, model.n_body
    a, b = model.state_space()
    acc = x @ a[nd:].T + u @ b[nd:].T
    airborne = ~contact
    if airborne.any():
        unsprung = acc[:, nb:]
        unsprung[airborne] -= (linear_force / model.unsprung_mass_kg)[airborne]
    return acc
