"""International Roughness Index (ASTM E1926; Sayers, World Bank Technical Paper 46).

The Golden Car is a quarter car per unit sprung mass driven at 80 km/h over the profile slope.
With the state in slope units, ``x = [zs', zs'', zu', zu'']`` integrated once (so that the
input is the profile slope ``u`` and the output is the suspension stroke rate per metre),

    dx/dt = A x + B u,   y = x3 - x1,

    A = [[0, 1, 0, 0],
         [-k2, -c, k2, c],
         [0, 0, 0, 1],
         [k2/mu, c/mu, -(k1 + k2)/mu, -c/mu]],   B = [0, 0, 0, k1/mu]^T,

with k1 = 653 s^-2, k2 = 63.3 s^-2, c = 6.0 s^-1, mu = 0.15. The exact (zero-order-hold)
discretisation at sample interval dx and time step dt = dx / (80/3.6 m/s) is

    x[k+1] = ST x[k] + PR u[k],   ST = expm(A dt),   PR = A^-1 (ST - I) B,
    rs[k] = |x3[k+1] - x1[k+1]|,

and the IRI of a stretch is the mean of ``rs`` over the steps inside it (m/m; x1000 = m/km).

Conventions used here (they reproduce the WTP-46 program check and the published IRI of the
Sorel profile, see ``tests/test_iri.py``):

* Slope: ``u[k] = (p[k + IBASE] - p[k]) / (IBASE dx)`` with ``IBASE = max(round(0.25/dx), 1)``
  (the 250 mm moving average, a no-op when dx >= 0.25 m). A profile of N points gives
  N - IBASE steps. Step k belongs to the interval ``[x[k], x[k] + dx)``; a segment
  ``[a, b)`` holds the steps whose interval midpoint ``x[k] + dx/2`` lies in it.
* Initialisation ``"11m"``: ``x = [Y, 0, Y, 0]`` with ``Y = (p[I11] - p[0]) / (I11 dx)``,
  ``I11 = round(11/dx)`` (the average slope over the first 11 m); ``"zero"``: ``x = 0``
  (the WTP-46 check). Both are steady states of the model for a constant slope.
* Irregular spacing: the profile is resampled by linear interpolation onto a regular grid
  (default spacing: the median input spacing, capped at 0.05 m) starting at the first point.
  The piecewise-linear interpolant is what a per-step exact discretisation would also assume,
  and a regular grid keeps the fast, exact, vectorised recursion.

The fast path runs the recursion as two real second-order IIR sections in parallel (the modal
decomposition of ST, one section per complex-conjugate mode pair) with ``scipy.signal.lfilter``;
``iri_reference_loop`` is the plain Python loop of the same algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
from scipy.linalg import expm
from scipy.signal import lfilter

from pipeline.units import KMH_PER_MPS, M_PER_KM

#: Golden Car parameters per unit sprung mass (ASTM E1926).
GOLDEN_CAR_K1_PER_S2 = 653.0
GOLDEN_CAR_K2_PER_S2 = 63.3
GOLDEN_CAR_C_PER_S = 6.0
GOLDEN_CAR_MU = 0.15
#: Simulated speed of the Golden Car, 80 km/h.
GOLDEN_CAR_SPEED_MPS = 80.0 / KMH_PER_MPS
#: Base length of the moving average applied before the slope.
MOVING_AVERAGE_BASE_M = 0.25
#: Length over which the "11m" initialisation averages the slope.
INITIALISATION_LENGTH_M = 11.0
#: Relative spread of the sample spacing below which a profile counts as regular.
REGULAR_SPACING_RTOL = 1e-3
#: Largest default grid spacing for resampling an irregular profile (fine enough that the
#: 250 mm moving average, not the grid, sets the short-wave cut-off).
DEFAULT_RESAMPLE_INTERVAL_M = 0.05

Initialisation = Literal["11m", "zero"]


def golden_car_state_space() -> tuple[np.ndarray, np.ndarray]:
    """Continuous Golden Car matrices ``A`` (4, 4) in s^-1 units and ``B`` (4,).

    See the module docstring for the equations.
    """
    k1, k2, c, mu = (
        GOLDEN_CAR_K1_PER_S2,
        GOLDEN_CAR_K2_PER_S2,
        GOLDEN_CAR_C_PER_S,
        GOLDEN_CAR_MU,
    )
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k2, -c, k2, c],
            [0.0, 0.0, 0.0, 1.0],
            [k2 / mu, c / mu, -(k1 + k2) / mu, -c / mu],
        ]
    )
    b = np.array([0.0, 0.0, 0.0, k1 / mu])
    return a, b


def golden_car_discrete(sample_interval_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation ``ST = expm(A dt)``, ``PR = A^-1 (ST - I) B``, dt = dx / (80/3.6).

    Parameters
    ----------
    sample_interval_m : float
        Profile sample interval dx in m.

    Returns
    -------
    ST : ndarray, shape (4, 4)
    PR : ndarray, shape (4,)
    """
    if not np.isfinite(sample_interval_m) or sample_interval_m <= 0.0:
        raise ValueError(f"sample_interval_m must be positive, got {sample_interval_m}")
    a, b = golden_car_state_space()
    dt = sample_interval_m / GOLDEN_CAR_SPEED_MPS
    st = expm(a * dt)
    pr = np.linalg.solve(a, (st - np.eye(4)) @ b)
    return st, pr


@dataclass(frozen=True)
class GoldenCarModes:
    """Natural frequencies (Hz, undamped) and damping ratios of the Golden Car, body first."""

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray


def golden_car_modes() -> GoldenCarModes:
    """Modes of the Golden Car from the eigenvalues of ``A``: f = |s| / 2 pi, zeta = -Re s / |s|."""
    a, _ = golden_car_state_space()
    s = np.linalg.eigvals(a)
    s = s[s.imag > 0]
    s = s[np.argsort(np.abs(s))]
    return GoldenCarModes(np.abs(s) / (2 * np.pi), -s.real / np.abs(s))


def moving_average_base(sample_interval_m: float) -> int:
    """``IBASE = max(round(0.25 / dx), 1)``: samples spanned by the 250 mm moving average."""
    return max(round(MOVING_AVERAGE_BASE_M / sample_interval_m), 1)


def profile_slope(
    height_m: np.ndarray, sample_interval_m: float, moving_average: bool = True
) -> np.ndarray:
    """Profile slope after the 250 mm moving average, ``(p[k+IBASE] - p[k]) / (IBASE dx)``.

    Parameters
    ----------
    height_m : ndarray, shape (n,)
        Heights on a regular grid, m.
    sample_interval_m : float
        Grid spacing dx, m.
    moving_average : bool
        Apply the moving average (IBASE from dx); ``False`` uses IBASE = 1.

    Returns
    -------
    ndarray, shape (n - IBASE,)
        Slope in m/m.
    """
    ibase = moving_average_base(sample_interval_m) if moving_average else 1
    p = np.asarray(height_m, dtype=float)
    return (p[ibase:] - p[:-ibase]) / (ibase * sample_interval_m)


def initial_state(
    height_m: np.ndarray, sample_interval_m: float, initialisation: Initialisation = "11m"
) -> np.ndarray:
    """Golden Car start state ``[Y, 0, Y, 0]``; Y the mean slope over the first 11 m or 0."""
    if initialisation == "zero":
        return np.zeros(4)
    if initialisation != "11m":
        raise ValueError(f"initialisation must be '11m' or 'zero', got {initialisation!r}")
    p = np.asarray(height_m, dtype=float)
    i11 = min(round(INITIALISATION_LENGTH_M / sample_interval_m), p.size - 1)
    if i11 < 1:
        return np.zeros(4)
    y = (p[i11] - p[0]) / (i11 * sample_interval_m)
    return np.array([y, 0.0, y, 0.0])


@dataclass(frozen=True)
class _ModalSections:
    """Parallel second-order sections equivalent to (ST, PR) with output y = x3 - x1 after step."""

    b: tuple[np.ndarray, ...]
    a: tuple[np.ndarray, ...]
    lam: np.ndarray  # one eigenvalue of each conjugate pair
    left: np.ndarray  # rows of V^-1 for those eigenvalues (4,) each -> modal coordinate
    right: np.ndarray  # columns of V for those eigenvalues
    out: np.ndarray  # C V_j


@lru_cache(maxsize=64)
def _modal_sections(sample_interval_m: float) -> _ModalSections:
    # Cached: a few small LAPACK calls, cheap alone but slow when BLAS threads are contended.
    st, pr = golden_car_discrete(sample_interval_m)
    lam_all, v = np.linalg.eig(st)
    w = np.linalg.inv(v)
    keep = np.flatnonzero(lam_all.imag > 0)
    if keep.size != 2:
        raise ValueError("Golden Car discretisation does not have two oscillatory modes")
    c_row = np.array([-1.0, 0.0, 1.0, 0.0])
    b_list, a_list = [], []
    for j in keep:
        lam, g, cj = lam_all[j], w[j] @ pr, c_row @ v[:, j]
        cg = cj * g
        b_list.append(np.array([2 * cg.real, -2 * (cg * np.conj(lam)).real]))
        a_list.append(np.array([1.0, -2 * lam.real, abs(lam) ** 2]))
    return _ModalSections(
        b=tuple(b_list),
        a=tuple(a_list),
        lam=lam_all[keep],
        left=w[keep],
        right=v[:, keep],
        out=c_row @ v[:, keep],
    )


def golden_car_rectified_slope(
    slope: np.ndarray, sample_interval_m: float, initial_state: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Run the Golden Car over a slope series (fast path) and rectify the output.

    ``x[k+1] = ST x[k] + PR u[k]``, ``rs[k] = |x3[k+1] - x1[k+1]|``.

    Parameters
    ----------
    slope : ndarray, shape (n,)
        Profile slope u, m/m, one per step of dx.
    sample_interval_m : float
        Step dx, m.
    initial_state : ndarray, shape (4,), optional
        Start state (default zeros). Pass the returned final state to continue a long profile
        in chunks.

    Returns
    -------
    rectified_slope : ndarray, shape (n,)
        ``|x3 - x1|`` after each step, m/m.
    final_state : ndarray, shape (4,)
        State after the last step.
    """
    u = np.asarray(slope, dtype=float)
    x0 = np.zeros(4) if initial_state is None else np.asarray(initial_state, dtype=float)
    modes = _modal_sections(float(sample_interval_m))
    outputs = []
    x_final = np.zeros(4)
    for j in range(2):
        lam, b, a = modes.lam[j], modes.b[j], modes.a[j]
        alpha = modes.out[j] * lam
        q0 = modes.left[j] @ x0
        # Transposed direct form II state giving the free modal response 2 Re(c lam^(k+1) q0).
        y0 = 2 * (alpha * q0).real
        y1 = 2 * (alpha * lam * q0).real
        zi = np.array([y0, y1 + a[1] * y0])
        yj, zf = lfilter(b, a, u, zi=zi)
        outputs.append(yj)
        # Recover the modal state q_n from zf: Re(alpha q) = r0, Re(alpha lam q) = r1, i.e.
        # [[Re a, -Im a], [Re b, -Im b]] [Re q, Im q] = [r0, r1] with a = alpha, b = alpha lam.
        r0 = zf[0] / 2
        r1 = (zf[1] - a[1] * zf[0]) / 2
        beta = alpha * lam
        det = beta.real * alpha.imag - alpha.real * beta.imag
        qr = (beta.imag * -r0 + alpha.imag * r1) / det
        qi = (alpha.real * r1 - beta.real * r0) / det
        x_final += 2 * (modes.right[:, j] * complex(qr, qi)).real
    if u.size == 0:
        x_final = x0.copy()
    y = np.add(outputs[0], outputs[1], out=outputs[0])
    return np.abs(y, out=y), x_final


def golden_car_rectified_slope_loop(
    slope: np.ndarray, sample_interval_m: float, initial_state: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Plain Python loop of :func:`golden_car_rectified_slope` (the reference)."""
    st, pr = golden_car_discrete(sample_interval_m)
    s = st.tolist()
    p = pr.tolist()
    x1, x2, x3, x4 = (0.0,) * 4 if initial_state is None else map(float, initial_state)
    out = []
    for u in np.asarray(slope, dtype=float).tolist():
        n1 = s[0][0] * x1 + s[0][1] * x2 + s[0][2] * x3 + s[0][3] * x4 + p[0] * u
        n2 = s[1][0] * x1 + s[1][1] * x2 + s[1][2] * x3 + s[1][3] * x4 + p[1] * u
        n3 = s[2][0] * x1 + s[2][1] * x2 + s[2][2] * x3 + s[2][3] * x4 + p[2] * u
        n4 = s[3][0] * x1 + s[3][1] * x2 + s[3][2] * x3 + s[3][3] * x4 + p[3] * u
        x1, x2, x3, x4 = n1, n2, n3, n4
        out.append(abs(x3 - x1))
    return np.array(out, dtype=float), np.array([x1, x2, x3, x4])


@dataclass(frozen=True)
class RegularProfile:
    """A profile on a regular grid: ``distance_m[k] = start_m + k * sample_interval_m``."""

    start_m: float
    sample_interval_m: float
    height_m: np.ndarray
    resampled: bool

    @property
    def distance_m(self) -> np.ndarray:
        return self.start_m + self.sample_interval_m * np.arange(self.height_m.size)


def regular_profile(
    distance_m: np.ndarray,
    height_m: np.ndarray,
    *,
    start_m: float | None = None,
    resample_interval_m: float | None = None,
) -> RegularProfile:
    """Put a profile on a regular grid starting at (the first point at or after) ``start_m``.

    A profile whose spacing varies by less than ``REGULAR_SPACING_RTOL`` is used as it is (dx =
    its mean spacing); otherwise it is linearly interpolated onto a grid of spacing
    ``resample_interval_m`` (default: median spacing, at most 0.05 m) from its first point.
    Rows with a non-finite height are dropped first. Points before ``start_m`` are not used.

    Raises
    ------
    ValueError
        Fewer than 2 usable points, or distance not strictly increasing.
    """
    x = np.asarray(distance_m, dtype=float)
    p = np.asarray(height_m, dtype=float)
    if x.shape != p.shape or x.ndim != 1:
        raise ValueError(
            f"distance and height must be 1-D of equal length, got {x.shape}, {p.shape}"
        )
    ok = np.isfinite(x) & np.isfinite(p)
    if not ok.all():
        x, p = x[ok], p[ok]
    if start_m is not None:
        keep = x >= start_m - 1e-9 * max(1.0, abs(start_m))
        x, p = x[keep], p[keep]
    if x.size < 2:
        raise ValueError(f"need at least 2 profile points, got {x.size}")
    dxs = np.diff(x)
    smallest, largest = float(dxs.min()), float(dxs.max())
    if smallest <= 0:
        raise ValueError("distance must be strictly increasing")
    mean = (x[-1] - x[0]) / (x.size - 1)
    regular = largest - smallest <= REGULAR_SPACING_RTOL * mean
    if regular and resample_interval_m is None:
        return RegularProfile(float(x[0]), float(mean), p, False)
    if resample_interval_m is None:
        dx = min(float(np.median(dxs)), DEFAULT_RESAMPLE_INTERVAL_M)
    else:
        dx = float(resample_interval_m)
        if not np.isfinite(dx) or dx <= 0:
            raise ValueError(f"resample_interval_m must be positive, got {resample_interval_m}")
    n = int(np.floor((x[-1] - x[0]) / dx * (1 + 1e-12))) + 1
    grid = x[0] + dx * np.arange(n)
    return RegularProfile(float(x[0]), float(dx), np.interp(grid, x, p), True)


@dataclass(frozen=True)
class IriResult:
    """IRI of one profile run.

    Attributes
    ----------
    overall_m_per_km : float
        Mean rectified slope over all steps, m/km.
    segment_start_m, segment_end_m, segment_iri_m_per_km : ndarray, shape (n_segments,)
        Segment limits (m) and IRI (m/km; NaN for a segment without steps).
    first_step_m : float
        Start distance of the first step's interval, m (``step_start_m`` gives all of them).
    rectified_slope : ndarray, shape (n_steps,)
        Running rectified slope ``|x3 - x1|`` after each step, m/m.
    sample_interval_m : float
        Grid spacing the filter ran at, m.
    resampled : bool
        Whether the input was irregular and was resampled.
    initial_state, final_state : ndarray, shape (4,)
        Golden Car state at the start and after the last step.
    """

    overall_m_per_km: float
    segment_start_m: np.ndarray
    segment_end_m: np.ndarray
    segment_iri_m_per_km: np.ndarray
    first_step_m: float
    rectified_slope: np.ndarray
    sample_interval_m: float
    resampled: bool
    initial_state: np.ndarray
    final_state: np.ndarray

    @property
    def step_start_m(self) -> np.ndarray:
        """Start distance of the interval of each step, m, shape (n_steps,)."""
        return self.first_step_m + self.sample_interval_m * np.arange(self.rectified_slope.size)

    def running_iri_m_per_km(self) -> np.ndarray:
        """Running IRI over the first k steps (the WTP-46 table), m/km, shape (n_steps,)."""
        k = np.arange(1, self.rectified_slope.size + 1)
        return np.cumsum(self.rectified_slope) / k * M_PER_KM

    def iri_in_ranges(self, starts_m: np.ndarray, ends_m: np.ndarray) -> np.ndarray:
        """IRI (m/km) of each range ``[start, end)`` from this run; NaN for a range without steps.

        A step belongs to a range when its interval midpoint lies inside it.
        """
        starts = np.atleast_1d(np.asarray(starts_m, dtype=float))
        ends = np.atleast_1d(np.asarray(ends_m, dtype=float))
        return (
            _mean_in_grid_ranges(
                self.first_step_m, self.sample_interval_m, self.rectified_slope, starts, ends
            )
            * M_PER_KM
        )


def _segment_limits(
    first_m: float, last_m: float, start_m: float | None, segment_length_m: float | None
) -> tuple[np.ndarray, np.ndarray]:
    origin = first_m if start_m is None else float(start_m)
    if segment_length_m is None:
        return np.array([origin]), np.array([last_m])
    if not np.isfinite(segment_length_m) or segment_length_m <= 0:
        raise ValueError(f"segment_length_m must be positive, got {segment_length_m}")
    n = max(int(np.ceil((last_m - origin) / segment_length_m - 1e-9)), 1)
    starts = origin + segment_length_m * np.arange(n)
    ends = np.minimum(starts + segment_length_m, last_m)
    return starts, ends


def _mean_in_grid_ranges(
    first_m: float, step_m: float, values: np.ndarray, starts: np.ndarray, ends: np.ndarray
) -> np.ndarray:
    """Mean of the values of steps ``[first + k step, first + (k+1) step)`` whose midpoint lies in
    each [start, end); NaN where none does."""
    n = values.size
    csum = np.empty(n + 1)
    csum[0] = 0.0
    np.cumsum(values, out=csum[1:])
    # midpoint_k >= s  <=>  k >= (s - first) / step - 1/2: a half-integer for grid-aligned s.
    i0 = np.clip(np.ceil((starts - first_m) / step_m - 0.5), 0, n).astype(np.intp)
    i1 = np.clip(np.ceil((ends - first_m) / step_m - 0.5), 0, n).astype(np.intp)
    count = i1 - i0
    total = csum[i1] - csum[i0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _prepare(distance_m, height_m, start_m, resample_interval_m):
    try:
        return regular_profile(
            distance_m, height_m, start_m=start_m, resample_interval_m=resample_interval_m
        )
    except ValueError as error:
        raise ValueError(f"IRI: {error}") from None


def iri(
    distance_m: np.ndarray,
    height_m: np.ndarray,
    *,
    segment_length_m: float | None = None,
    start_m: float | None = None,
    moving_average: bool = True,
    initialisation: Initialisation = "11m",
    resample_interval_m: float | None = None,
) -> IriResult:
    """IRI of a longitudinal profile, overall and per segment, in one filter run.

    Parameters
    ----------
    distance_m : ndarray, shape (n,)
        Distance along the track, m, strictly increasing (regular or irregular).
    height_m : ndarray, shape (n,)
        Profile height, m.
    segment_length_m : float, optional
        Report segments of this length from ``start_m`` (the last one may be shorter);
        default one segment over the whole run. The state is carried across boundaries.
    start_m : float, optional
        Where the run starts (default the first point); the profile before it is not used.
    moving_average : bool
        Apply the 250 mm moving average (skipped anyway when dx >= 0.25 m).
    initialisation : {"11m", "zero"}
        Start state: mean slope over the first 11 m (ASTM E1926) or zero (WTP-46 check).
    resample_interval_m : float, optional
        Grid spacing for irregular input (default: median spacing capped at 0.05 m).

    Returns
    -------
    IriResult
    """
    grid = _prepare(distance_m, height_m, start_m, resample_interval_m)
    dx = grid.sample_interval_m
    u = profile_slope(grid.height_m, dx, moving_average)
    x0 = initial_state(grid.height_m, dx, initialisation)
    rs, xf = golden_car_rectified_slope(u, dx, x0)
    last = grid.start_m + dx * (grid.height_m.size - 1)
    starts, ends = _segment_limits(grid.start_m, last, start_m, segment_length_m)
    seg = _mean_in_grid_ranges(grid.start_m, dx, rs, starts, ends) * M_PER_KM
    overall = float(np.mean(rs) * M_PER_KM) if rs.size else float("nan")
    return IriResult(overall, starts, ends, seg, grid.start_m, rs, dx, grid.resampled, x0, xf)


def iri_reference_loop(
    distance_m: np.ndarray,
    height_m: np.ndarray,
    *,
    segment_length_m: float | None = None,
    start_m: float | None = None,
    moving_average: bool = True,
    initialisation: Initialisation = "11m",
    resample_interval_m: float | None = None,
) -> IriResult:
    """:func:`iri` with slope, recursion and segment means as plain Python loops (reference)."""
    grid = _prepare(distance_m, height_m, start_m, resample_interval_m)
    dx = grid.sample_interval_m
    p = grid.height_m.tolist()
    ibase = moving_average_base(dx) if moving_average else 1
    slope = [(p[k + ibase] - p[k]) / (ibase * dx) for k in range(len(p) - ibase)]
    x0 = initial_state(grid.height_m, dx, initialisation)
    rs, xf = golden_car_rectified_slope_loop(np.array(slope), dx, x0)
    last = grid.start_m + dx * (len(p) - 1)
    starts, ends = _segment_limits(grid.start_m, last, start_m, segment_length_m)
    sums = [0.0] * starts.size
    counts = [0] * starts.size
    for k, r in enumerate(rs.tolist()):
        mid = grid.start_m + dx * k + 0.5 * dx
        for j in range(starts.size):
            if starts[j] <= mid < ends[j]:
                sums[j] += r
                counts[j] += 1
                break
    seg = np.array([s / c * M_PER_KM if c else np.nan for s, c in zip(sums, counts, strict=True)])
    overall = sum(rs.tolist()) / len(rs) * M_PER_KM if len(rs) else float("nan")
    return IriResult(overall, starts, ends, seg, grid.start_m, rs, dx, grid.resampled, x0, xf)


def iri_by_sections(
    distance_m: np.ndarray,
    height_m: np.ndarray,
    starts_m: np.ndarray,
    ends_m: np.ndarray,
    *,
    moving_average: bool = True,
    initialisation: Initialisation = "11m",
) -> np.ndarray:
    """IRI (m/km) of each section ``[start, end)`` from one run over the whole profile.

    The filter starts at the first profile point (initialised there) and runs once; each section
    averages the rectified slope of the steps whose midpoint lies inside it. Sections without
    steps (outside the profile) give NaN.

    Returns
    -------
    ndarray, shape (n_sections,)
    """
    run = iri(distance_m, height_m, moving_average=moving_average, initialisation=initialisation)
    return run.iri_in_ranges(starts_m, ends_m)


def mri(
    distance_m: np.ndarray, left_height_m: np.ndarray, right_height_m: np.ndarray, **kwargs
) -> float:
    """Mean Roughness Index: mean of the left and right track IRI (m/km); kwargs as :func:`iri`."""
    left = iri(distance_m, left_height_m, **kwargs).overall_m_per_km
    right = iri(distance_m, right_height_m, **kwargs).overall_m_per_km
    return 0.5 * (left + right)


def hri(
    distance_m: np.ndarray, left_height_m: np.ndarray, right_height_m: np.ndarray, **kwargs
) -> float:
    """Half-car Roughness Index: IRI of the averaged profile (left + right) / 2 (m/km)."""
    mean = 0.5 * (np.asarray(left_height_m, float) + np.asarray(right_height_m, float))
    return iri(distance_m, mean, **kwargs).overall_m_per_km
