"""Tyre contact and enveloping models: the effective road input seen by a rolling tyre.

A tyre does not follow the road at one point: it envelopes short irregularities. These models
turn a measured longitudinal profile ``h(x)`` (regular grid, heights in m) into the effective
height ``w(X)`` and effective slope ``beta(X)`` (m/m) at the wheel positions ``X``:

``point``
    ``w(X) = h(X)``; ``beta(X) = h'(X)`` (central differences, linearly interpolated).
``line_static``, ``line_chord``, ``line_arc`` (2D line contact, flexible ring)
    ``w(X) = (1/L) * integral_{X-L/2}^{X+L/2} h(s) ds`` and
    ``beta(X) = (h(X+L/2) - h(X-L/2)) / L`` (the mean slope over the contact, which is also the
    derivative of ``w`` when ``L`` is constant). ``h`` between samples is the piecewise-linear
    interpolant, so ``L`` need not be a multiple of the sample interval. The contact length is
    ``L = 2 sqrt(2 R d - d^2)`` (chord) or ``L = 2 R arccos(1 - d/R)`` (arc) of the deflection
    ``d``; ``line_static`` uses the chord of the static deflection, the other two the
    deflection per output point (``deflection_m``; the static deflection when not given).
    ``d <= 0`` (wheel off the road) gives ``L = 0``, i.e. point contact.
``band`` (3D band, contact patch of width ``W``)
    ``w(X) = (1/(L W)) * integral over the patch of h(x, y) dx dy`` with
    ``h(x, y) = h(x) + s_y(x) y + t(x, y)``: the wheel's own track ``h`` plus the cross slope
    ``s_y = (h_right - h_left) / track_width`` (linear interpolation between the two measured
    tracks across the width) plus texture ``t``. The lateral integral is the mean over lateral
    lines at offsets ``y_k`` (``|y_k| <= W/2``; default 2.5 mm apart). A linear cross slope
    averages out over a symmetric patch, so without texture ``band`` equals ``line_static``.
``cam`` (Schmeitz's tandem elliptical cam, as in MF-Swift)
    One cam has the lower contour ``z(u) = b - b (1 - |u/a|^c)^(1/c)`` above its lowest point
    for ``|u| <= a`` (the ellipse ``(u/a)^c + (z/b)^c = 1`` shifted to rest on ``z = 0``). Resting
    on the road, the height of its lowest point is the basic function
    ``w_cam(X) = max_{|u|<=a} (h(X + u) - z(u))``. Two cams at ``X +- l_s/2`` give
    ``w(X) = (w_cam(X + l_s/2) + w_cam(X - l_s/2)) / 2`` and
    ``beta(X) = (w_cam(X + l_s/2) - w_cam(X - l_s/2)) / l_s``.
    Parameterisation (MF-Swift names): ``a = ELLIPS_LENGTH * R``, ``b = ELLIPS_HEIGHT * R``,
    ``c = ELLIPS_ORDER``, ``l_s = ELLIPS_SHIFT * L`` with ``L`` the chord contact length (static,
    or of ``deflection_m``), and ``l_s`` at least one sample interval. Discrete form: the max runs
    over the profile samples under the cam, evaluated with the cam centred on grid points, and
    ``w_cam`` is linearly interpolated between grid points.

Beyond the profile ends the profile is continued with its end heights (the contact windows of
output points near an end reach past it); output points themselves must lie on the profile.

Long profiles: averaging uses cumulative integrals of the mean-removed profile (O(n) for any
mix of window lengths); the cam envelope is a max-plus filter looped over the cam's samples
(O(n K), K = 2 a / dx). Each model has a plain-loop reference (``*_reference``) for tests.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.schema import WHEEL_TRACK, WHEELS

MODELS: tuple[str, ...] = ("point", "line_static", "line_arc", "line_chord", "band", "cam")
AVERAGING_MODELS: tuple[str, ...] = ("line_static", "line_arc", "line_chord", "band")
TEXTURE_SPACING_M = 0.0025
_SOURCE = "tyre model"


@dataclass(frozen=True)
class CamParameters:
    """Tandem elliptical cam shape, relative to the tyre's unloaded radius (MF-Swift style).

    Attributes
    ----------
    ellips_length : float
        Cam half-length ``a / R`` (ELLIPS_LENGTH), typically 1.0-1.1.
    ellips_height : float
        Cam half-height ``b / R`` (ELLIPS_HEIGHT), typically 0.9-1.0.
    ellips_order : float
        Exponent ``c`` of the super-ellipse (ELLIPS_ORDER), typically 1.8.
    ellips_shift : float
        Distance between the two cams over the contact length, ``l_s / L`` (ELLIPS_SHIFT),
        typically 0.8.
    """

    ellips_length: float = 1.05
    ellips_height: float = 0.95
    ellips_order: float = 1.8
    ellips_shift: float = 0.8


@dataclass(frozen=True)
class TyreParameters:
    """Geometry of one tyre (all wheels of an axle share it).

    Attributes
    ----------
    radius_m : float
        Unloaded radius R, m.
    width_m : float
        Tread width W, m.
    static_deflection_m : float
        Static radial deflection under the static wheel load, m (``static_deflection_m``).
    """

    radius_m: float
    width_m: float
    static_deflection_m: float


@dataclass(frozen=True)
class EffectiveInput:
    """Effective road input at the output points.

    Attributes
    ----------
    distance_m : ndarray, shape (m,)
        Output points (wheel positions), m.
    height_m : ndarray, shape (m,)
        Effective height, m.
    slope : ndarray, shape (m,)
        Effective slope, m/m (= tan of the effective pitch angle).
    contact_length_m : ndarray, shape (m,)
        Contact length used at each point, m (0 for point contact).
    model : str
        The tyre model.
    """

    distance_m: np.ndarray
    height_m: np.ndarray
    slope: np.ndarray
    contact_length_m: np.ndarray
    model: str


@dataclass(frozen=True)
class WheelInputs:
    """Effective road inputs of the four wheels, time-major, columns in WHEELS order.

    Attributes
    ----------
    height_m : ndarray, shape (n, 4)
        Effective heights of FL FR RL RR, m.
    slope : ndarray, shape (n, 4)
        Effective slopes, m/m.
    contact_length_m : ndarray, shape (n, 4)
        Contact lengths, m.
    wheels : tuple of str
        Column order (``WHEELS``).
    """

    height_m: np.ndarray
    slope: np.ndarray
    contact_length_m: np.ndarray
    wheels: tuple[str, ...] = WHEELS


class ProfileWork:
    """The profile-wide part of :func:`effective_road_input`, kept for the next call on the
    same profile arrays.

    A drive is simulated chunk by chunk, for several vehicle models and cars, over one profile;
    the checked grid, the slopes, the cumulative integral and the cam envelope of a track
    depend on the profile (and the cam's size) only, not on the output points. They are
    computed by the same operations on the same arrays as without the memo, so every result
    is bit-identical; the memo only saves repeating them. Arrays are matched by identity and
    held by the memo (an ``id`` is not reused while it lives), so a changed profile must be a
    new array: do not modify a profile in place while its memo is in use.
    """

    def __init__(self) -> None:
        self._items: dict[tuple, tuple[tuple, object]] = {}

    def get(self, key: tuple, arrays: tuple, compute):
        """``compute()``, or its value from an earlier call with the same ``key`` and the same
        array objects ``arrays``."""
        full = (key, *(id(a) for a in arrays))
        hit = self._items.get(full)
        if hit is not None and all(a is b for a, b in zip(hit[0], arrays, strict=True)):
            return hit[1]
        value = compute()
        self._items[full] = (tuple(arrays), value)
        return value


# --------------------------------------------------------------------------------------------
# Contact length
# --------------------------------------------------------------------------------------------


def contact_length_m(
    deflection_m: np.ndarray | float, tyre_radius_m: float, kind: str = "chord"
) -> np.ndarray:
    """Contact length of a deflected ring tyre.

    ``chord: L = 2 sqrt(2 R d - d^2)``; ``arc: L = 2 R arccos(1 - d/R)``; ``L = 0`` for
    ``d <= 0`` (no contact).

    Parameters
    ----------
    deflection_m : array_like
        Radial deflection d, m (any shape); must not exceed the radius.
    tyre_radius_m : float
        Unloaded radius R, m.
    kind : {"chord", "arc"}

    Returns
    -------
    ndarray
        Contact length, m, same shape as ``deflection_m``.
    """
    _check_positive(tyre_radius_m, "tyre_radius_m")
    d = np.asarray(deflection_m, dtype=float)
    if not np.all(np.isfinite(d)):
        raise InputError(_SOURCE, "deflection_m", "finite deflections", "NaN or inf")
    if np.any(d > tyre_radius_m):
        raise InputError(
            _SOURCE,
            "deflection_m",
            f"deflection <= tyre radius {tyre_radius_m} m",
            f"max {float(np.max(d))} m",
        )
    d = np.clip(d, 0.0, None)
    if kind == "chord":
        return 2.0 * np.sqrt(np.clip(2.0 * tyre_radius_m * d - d * d, 0.0, None))
    if kind == "arc":
        return 2.0 * tyre_radius_m * np.arccos(1.0 - d / tyre_radius_m)
    raise InputError(_SOURCE, "kind", "'chord' or 'arc'", repr(kind))


def static_deflection_m(static_load_N: float, tyre_stiffness_N_per_m: float) -> float:
    """Static radial tyre deflection ``d0 = F_static / k_t``, m."""
    _check_positive(tyre_stiffness_N_per_m, "tyre_stiffness_N_per_m")
    return float(static_load_N) / float(tyre_stiffness_N_per_m)


# --------------------------------------------------------------------------------------------
# Main entry
# --------------------------------------------------------------------------------------------


def effective_road_input(
    distance_m: np.ndarray,
    height_m: np.ndarray,
    *,
    tyre_radius_m: float,
    model: str,
    static_deflection_m: float | None = None,
    deflection_m: np.ndarray | None = None,
    query_distance_m: np.ndarray | None = None,
    tyre_width_m: float | None = None,
    lateral_heights: tuple[np.ndarray, np.ndarray] | None = None,
    track_width_m: float | None = None,
    texture_m: np.ndarray | None = None,
    texture_lateral_m: np.ndarray | None = None,
    cam: CamParameters = CamParameters(),
    work: ProfileWork | None = None,
) -> EffectiveInput:
    """Effective road height and slope under a rolling tyre (see the module docstring).

    Parameters
    ----------
    distance_m : ndarray, shape (n,)
        Profile distances, m, regular and increasing.
    height_m : ndarray, shape (n,)
        Profile heights of the wheel's track, m.
    tyre_radius_m : float
        Unloaded tyre radius R, m.
    model : {"point", "line_static", "line_arc", "line_chord", "band", "cam"}
    static_deflection_m : float, optional
        Static tyre deflection, m. Required by every model but ``point``.
    deflection_m : ndarray, shape (m,), optional
        Deflection at each output point for the variable-length models (``line_arc``,
        ``line_chord``, ``band``, ``cam``), m; the static deflection when None.
    query_distance_m : ndarray, shape (m,), optional
        Output points, m, inside the profile; the profile grid when None.
    tyre_width_m : float, optional
        Tread width W, m (``band``).
    lateral_heights : (ndarray, ndarray), optional
        Left and right track heights, each shape (n,), m (``band``: gives the cross slope).
    track_width_m : float, optional
        Lateral distance between the two measured tracks, m (with ``lateral_heights``).
    texture_m : ndarray, shape (n,) or (n, k), optional
        Texture added to the profile, m: one line, or k lateral lines across the tread.
        ``band`` averages the lines; the other models use the line nearest the centre.
    texture_lateral_m : ndarray, shape (k,), optional
        Lateral offsets of the texture lines from the wheel centre, m; evenly spread over the
        tread width when None.
    cam : CamParameters
        Cam shape (``cam``).
    work : ProfileWork, optional
        Keeps the profile-wide work (checked grid, slopes, integrals, cam envelope) for the
        next call on the same ``distance_m`` and ``height_m`` arrays (the chunks of a long
        drive, other vehicle models); the same results, computed once. Not used with
        texture or ``band``.

    Returns
    -------
    EffectiveInput
        Effective height (m), slope (m/m) and contact length (m) at the output points.
    """
    if work is None or texture_m is not None or model == "band":
        work = ProfileWork()  # nothing kept beyond this call
    profile = (distance_m, height_m)
    x, h = work.get(("grid",), profile, lambda: _check_grid(distance_m, height_m))
    q = _check_query(x, query_distance_m)
    dx = float(x[1] - x[0])
    if model not in MODELS:
        raise InputError(_SOURCE, "model", f"one of {', '.join(MODELS)}", repr(model))
    if model != "point":
        if static_deflection_m is None:
            raise InputError(_SOURCE, "static_deflection_m", "a deflection in m", "None")
        _check_positive(static_deflection_m, "static_deflection_m")
    d = _deflection_at(q, static_deflection_m, deflection_m, model)
    line = work.get(
        ("line",),
        profile,
        lambda: h + _centre_texture(texture_m, texture_lateral_m, tyre_width_m, h.shape[0]),
    )

    if model == "point":
        slope = work.get(("slope",), profile, lambda: np.gradient(line, dx))
        hq, sq = _point(x, line, q, slope)
        return EffectiveInput(q, hq, sq, np.zeros_like(q), model)
    if model == "band":
        line = _band_line(
            x, h, texture_m, texture_lateral_m, tyre_width_m, lateral_heights, track_width_m
        )
    kind = "arc" if model == "line_arc" else "chord"
    length = contact_length_m(d, tyre_radius_m, kind)
    if model == "cam":
        hq, sq = _cam(x, line, q, length, tyre_radius_m, cam, dx, work, profile)
    else:
        integrals = work.get(("average",), profile, lambda: _average_integrals(x, line))
        hq, sq = _moving_average(x, line, q, length, integrals)
    return EffectiveInput(q, hq, sq, length, model)


# --------------------------------------------------------------------------------------------
# Fast paths
# --------------------------------------------------------------------------------------------


def _point(
    x: np.ndarray, h: np.ndarray, q: np.ndarray, slope: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Height and slope at ``q``; ``slope``: ``np.gradient(h, dx)`` if already at hand."""
    if slope is None:
        slope = np.gradient(h, x[1] - x[0])
    return np.interp(q, x, h), np.interp(q, x, slope)


def _integral_from_start(x: np.ndarray, h: np.ndarray, csum: np.ndarray, s: np.ndarray):
    """Integral of the (end-extended) piecewise-linear profile from x[0] to s."""
    n = x.shape[0]
    dx = x[1] - x[0]
    pos = (s - x[0]) / dx
    j = np.clip(np.floor(pos).astype(np.int64), 0, n - 2)
    t = np.clip(pos - j, 0.0, 1.0)
    inside = csum[j] + dx * (h[j] * t + 0.5 * (h[j + 1] - h[j]) * t * t)
    before = (s - x[0]) * h[0]
    after = csum[-1] + (s - x[-1]) * h[-1]
    return np.where(s < x[0], before, np.where(s > x[-1], after, inside))


def _height_at(x: np.ndarray, h: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.interp(s, x, h)  # np.interp continues with the end values, as the model does


def _average_integrals(x: np.ndarray, h: np.ndarray):
    """The output-independent part of :func:`_moving_average`: the profile's mean, the
    mean-removed profile, its cumulative integral and its slope."""
    mean = float(np.mean(h))
    hc = h - mean  # keeps the cumulative integral small: less cancellation
    dx = x[1] - x[0]
    csum = np.concatenate(([0.0], np.cumsum(0.5 * dx * (hc[1:] + hc[:-1]))))
    return mean, hc, csum, np.gradient(hc, dx)


def _moving_average(
    x: np.ndarray, h: np.ndarray, q: np.ndarray, length: np.ndarray, integrals=None
) -> tuple[np.ndarray, np.ndarray]:
    """Line-contact height and slope at ``q``; ``integrals``: :func:`_average_integrals`
    of ``(x, h)`` if already at hand."""
    mean, hc, csum, hc_slope = _average_integrals(x, h) if integrals is None else integrals
    lo, hi = q - 0.5 * length, q + 0.5 * length
    has = length > 0.0
    safe = np.where(has, length, 1.0)
    integral = _integral_from_start(x, hc, csum, hi) - _integral_from_start(x, hc, csum, lo)
    chord_slope = (_height_at(x, hc, hi) - _height_at(x, hc, lo)) / safe
    hp, sp = _point(x, hc, q, hc_slope)
    height = np.where(has, integral / safe, hp) + mean
    slope = np.where(has, chord_slope, sp)
    return height, slope


def _cam_geometry(tyre_radius_m: float, cam: CamParameters, dx: float):
    a = cam.ellips_length * tyre_radius_m
    b = cam.ellips_height * tyre_radius_m
    c = cam.ellips_order
    for name, value in (
        ("ellips_length", a),
        ("ellips_height", b),
        ("ellips_order", c),
        ("ellips_shift", cam.ellips_shift),
    ):
        _check_positive(value, f"cam.{name}")
    half = math.floor(a / dx + 1e-9)
    u = np.arange(-half, half + 1) * dx
    offset = cam_lower_surface_m(u, a, b, c)
    return half, offset


def cam_lower_surface_m(
    offset_m: np.ndarray, half_length_m: float, half_height_m: float, order: float
) -> np.ndarray:
    """Height of a cam's lower contour above its lowest point, m.

    ``z(u) = b (1 - (1 - |u/a|^c)^(1/c))`` for ``|u| <= a`` (``b`` at ``|u| = a``).
    """
    r = np.clip(np.abs(np.asarray(offset_m, dtype=float)) / half_length_m, 0.0, 1.0)
    return half_height_m * (1.0 - (1.0 - r**order) ** (1.0 / order))


def _cam(
    x: np.ndarray,
    h: np.ndarray,
    q: np.ndarray,
    length: np.ndarray,
    tyre_radius_m: float,
    cam: CamParameters,
    dx: float,
    work: ProfileWork | None = None,
    profile: tuple = (),
) -> tuple[np.ndarray, np.ndarray]:
    spacing = np.maximum(cam.ellips_shift * length, dx)
    # cam centres reach up to spacing/2 beyond the profile: evaluate w_cam on an extended grid
    extra = math.ceil(float(np.max(spacing)) / (2.0 * dx)) + 1
    work = ProfileWork() if work is None else work
    xe, w = work.get(
        ("cam", tyre_radius_m, cam, dx, extra),
        profile or (h,),
        lambda: _cam_envelope(x, h, tyre_radius_m, cam, dx, extra),
    )
    front = np.interp(q + 0.5 * spacing, xe, w)
    rear = np.interp(q - 0.5 * spacing, xe, w)
    return 0.5 * (front + rear), (front - rear) / spacing


def _cam_envelope(x, h, tyre_radius_m: float, cam: CamParameters, dx: float, extra: int):
    """The basic function ``w_cam`` on the grid extended by ``extra`` points at each end:
    its distances and values."""
    half, offset = _cam_geometry(tyre_radius_m, cam, dx)
    pad = half + extra
    hp = np.concatenate((np.full(pad, h[0]), h, np.full(pad, h[-1])))
    m = h.shape[0] + 2 * extra
    w = np.full(m, -np.inf)
    for k in range(2 * half + 1):
        # extended point e is grid point e - extra; its sample k - half is hp[e + k]
        np.maximum(w, hp[k : k + m] - offset[k], out=w)
    xe = x[0] + (np.arange(m) - extra) * dx
    return xe, w


# --------------------------------------------------------------------------------------------
# Band and texture helpers
# --------------------------------------------------------------------------------------------


def _texture_offsets(
    texture: np.ndarray, texture_lateral_m: np.ndarray | None, tyre_width_m: float | None
) -> np.ndarray:
    k = texture.shape[1]
    if texture_lateral_m is not None:
        y = np.asarray(texture_lateral_m, dtype=float)
        if y.shape != (k,):
            raise InputError(_SOURCE, "texture_lateral_m", f"shape ({k},)", str(y.shape))
        return y
    if tyre_width_m is None:
        raise InputError(_SOURCE, "tyre_width_m", "a width for 2D texture", "None")
    return np.linspace(-0.5 * tyre_width_m, 0.5 * tyre_width_m, k)


def _check_texture(texture_m: np.ndarray, n: int) -> np.ndarray:
    t = np.asarray(texture_m, dtype=float)
    if t.ndim == 1:
        t = t[:, None]
    if t.ndim != 2 or t.shape[0] != n:
        raise InputError(_SOURCE, "texture_m", f"shape ({n},) or ({n}, k)", str(t.shape))
    if not np.all(np.isfinite(t)):
        raise InputError(_SOURCE, "texture_m", "finite heights", "NaN or inf")
    return t


def _centre_texture(texture_m, texture_lateral_m, tyre_width_m, n: int) -> np.ndarray:
    if texture_m is None:
        return np.zeros(n)
    t = _check_texture(texture_m, n)
    if t.shape[1] == 1:
        return t[:, 0]
    y = _texture_offsets(t, texture_lateral_m, tyre_width_m)
    return t[:, int(np.argmin(np.abs(y)))]


def _lateral_lines(texture_m, texture_lateral_m, tyre_width_m, n: int):
    """Lateral offsets (k,) of the band's lines and their texture (n, k)."""
    _check_positive(tyre_width_m, "tyre_width_m")
    half = 0.5 * tyre_width_m
    if texture_m is None or _check_texture(texture_m, n).shape[1] == 1:
        k = max(round(tyre_width_m / TEXTURE_SPACING_M), 1) + 1
        y = np.linspace(-half, half, k)
        t = np.zeros((n, 1)) if texture_m is None else _check_texture(texture_m, n)
        return y, np.broadcast_to(t, (n, k))
    t = _check_texture(texture_m, n)
    y = _texture_offsets(t, texture_lateral_m, tyre_width_m)
    keep = np.abs(y) <= half * (1.0 + 1e-9)
    if not np.any(keep):
        raise InputError(_SOURCE, "texture_lateral_m", "offsets within the tread", str(y))
    return y[keep], t[:, keep]


def _cross_slope(lateral_heights, track_width_m, n: int) -> np.ndarray:
    if lateral_heights is None:
        return np.zeros(n)
    if len(lateral_heights) != 2:
        raise InputError(_SOURCE, "lateral_heights", "(left, right) heights", "other")
    left, right = (np.asarray(v, dtype=float) for v in lateral_heights)
    if left.shape != (n,) or right.shape != (n,):
        raise InputError(
            _SOURCE,
            "lateral_heights",
            f"two arrays of shape ({n},)",
            f"{left.shape} and {right.shape}",
        )
    if track_width_m is None:
        raise InputError(_SOURCE, "track_width_m", "a track width in m", "None")
    _check_positive(track_width_m, "track_width_m")
    return (right - left) / track_width_m


def _band_line(
    x, h, texture_m, texture_lateral_m, tyre_width_m, lateral_heights, track_width_m
) -> np.ndarray:
    """Lateral mean of h(x, y) over the tread: the band reduces to a line average of it."""
    n = h.shape[0]
    y, t = _lateral_lines(texture_m, texture_lateral_m, tyre_width_m, n)
    s_y = _cross_slope(lateral_heights, track_width_m, n)
    return h + s_y * float(np.mean(y)) + np.mean(t, axis=1)


# --------------------------------------------------------------------------------------------
# Plain-loop references (for tests)
# --------------------------------------------------------------------------------------------


def _h_ref(x: np.ndarray, h: np.ndarray, s: float) -> float:
    n = len(x)
    dx = x[1] - x[0]
    if s <= x[0]:
        return float(h[0])
    if s >= x[-1]:
        return float(h[-1])
    j = min(int((s - x[0]) // dx), n - 2)
    t = (s - x[j]) / dx
    return float(h[j] + t * (h[j + 1] - h[j]))


def _integral_ref(x: np.ndarray, h: np.ndarray, lo: float, hi: float) -> float:
    total = 0.0
    if lo < x[0]:
        total += (min(hi, x[0]) - lo) * h[0]
    if hi > x[-1]:
        total += (hi - max(lo, x[-1])) * h[-1]
    for j in range(len(x) - 1):
        p, r = max(lo, x[j]), min(hi, x[j + 1])
        if r > p:
            total += (r - p) * 0.5 * (_h_ref(x, h, p) + _h_ref(x, h, r))
    return total


def _point_slope_ref(x: np.ndarray, h: np.ndarray, s: float) -> float:
    n, dx = len(x), x[1] - x[0]
    g = [
        (h[1] - h[0]) / dx
        if i == 0
        else (h[-1] - h[-2]) / dx
        if i == n - 1
        else (h[i + 1] - h[i - 1]) / (2 * dx)
        for i in range(n)
    ]
    return _h_ref(x, np.array(g), s)


def moving_average_reference(
    x: np.ndarray, h: np.ndarray, q: np.ndarray, length: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Plain-loop line-contact average (reference for tests): cell-by-cell trapezoids."""
    height, slope = [], []
    for xq, length_q in zip(q, length, strict=True):
        if length_q > 0:
            lo, hi = xq - length_q / 2, xq + length_q / 2
            height.append(_integral_ref(x, h, lo, hi) / length_q)
            slope.append((_h_ref(x, h, hi) - _h_ref(x, h, lo)) / length_q)
        else:
            height.append(_h_ref(x, h, xq))
            slope.append(_point_slope_ref(x, h, xq))
    return np.array(height), np.array(slope)


def cam_reference(
    x: np.ndarray,
    h: np.ndarray,
    q: np.ndarray,
    length: np.ndarray,
    tyre_radius_m: float,
    cam: CamParameters = CamParameters(),
) -> tuple[np.ndarray, np.ndarray]:
    """Plain-loop tandem cam (reference for tests): explicit max at the grid points."""
    dx = x[1] - x[0]
    a, b, c = (
        cam.ellips_length * tyre_radius_m,
        cam.ellips_height * tyre_radius_m,
        cam.ellips_order,
    )
    half = math.floor(a / dx + 1e-9)

    def w_grid(i: int) -> float:  # basic function with the cam centred on grid point i
        best = -math.inf
        for k in range(-half, half + 1):
            j = min(max(i + k, 0), len(x) - 1)
            z = b * (1 - (1 - min(abs(k * dx) / a, 1.0) ** c) ** (1 / c))
            best = max(best, h[j] - z)
        return best

    def w_at(s: float) -> float:
        pos = (s - x[0]) / dx
        i = math.floor(pos)
        t = pos - i
        return w_grid(i) + t * (w_grid(i + 1) - w_grid(i))

    height, slope = [], []
    for xq, length_q in zip(q, length, strict=True):
        ls = max(cam.ellips_shift * length_q, dx)
        front, rear = w_at(xq + ls / 2), w_at(xq - ls / 2)
        height.append((front + rear) / 2)
        slope.append((front - rear) / ls)
    return np.array(height), np.array(slope)


def band_reference(
    x: np.ndarray,
    h: np.ndarray,
    q: np.ndarray,
    length: np.ndarray,
    lateral_offsets_m: np.ndarray,
    cross_slope: np.ndarray,
    texture_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Plain-loop band (reference for tests): line average of each lateral line, then mean.

    ``texture_m`` has shape (n, k) for the k lateral offsets.
    """
    heights, slopes = [], []
    for k, y in enumerate(lateral_offsets_m):
        line = np.array([h[i] + cross_slope[i] * y + texture_m[i, k] for i in range(len(x))])
        hk, sk = moving_average_reference(x, line, q, length)
        heights.append(hk)
        slopes.append(sk)
    return np.mean(heights, axis=0), np.mean(slopes, axis=0)


# --------------------------------------------------------------------------------------------
# Per-wheel inputs for a drive
# --------------------------------------------------------------------------------------------


def wheel_inputs(
    profile_distance_m: np.ndarray,
    left_height_m: np.ndarray,
    right_height_m: np.ndarray,
    front_axle_distance_m: np.ndarray,
    wheelbase_m: float,
    *,
    front_tyre: TyreParameters,
    rear_tyre: TyreParameters,
    model: str,
    texture_m: np.ndarray | Mapping[str, np.ndarray] | None = None,
    track_width_m: float | None = None,
    deflection_m: np.ndarray | None = None,
    cam: CamParameters = CamParameters(),
    work: ProfileWork | None = None,
) -> WheelInputs:
    """Effective road inputs of the four wheels along a drive.

    FL and RL roll on the left track, FR and RR on the right; the rear wheels are at
    ``x - wheelbase``. Each wheel uses its axle's tyre.

    Parameters
    ----------
    profile_distance_m : ndarray, shape (p,)
        Profile distances, m, regular.
    left_height_m, right_height_m : ndarray, shape (p,)
        Track heights, m.
    front_axle_distance_m : ndarray, shape (n,)
        Front axle position at each sample, m (rear axle at minus ``wheelbase_m``).
    wheelbase_m : float
        Front-to-rear axle distance, m.
    front_tyre, rear_tyre : TyreParameters
    model : str
        One of ``MODELS``.
    texture_m : ndarray (p,) or (p, k), or {"left": ..., "right": ...}, optional
        Texture on the profile grid, for both tracks or per track, m.
    track_width_m : float, optional
        Distance between the tracks, m (``band``: cross slope between the tracks).
    deflection_m : ndarray, shape (n, 4), optional
        Tyre deflections per sample and wheel, m (variable-length models).
    cam : CamParameters
    work : ProfileWork, optional
        Profile-wide work kept between calls on the same profile arrays (see
        :func:`effective_road_input`): pass one to the calls of every chunk of a drive.

    Returns
    -------
    WheelInputs
        ``height_m``, ``slope``, ``contact_length_m``, each shape (n, 4) in WHEELS order.
    """
    front = np.asarray(front_axle_distance_m, dtype=float)
    if front.ndim != 1:
        raise InputError(_SOURCE, "front_axle_distance_m", "a 1-D array", f"shape {front.shape}")
    _check_positive(wheelbase_m, "wheelbase_m")
    n = front.shape[0]
    if deflection_m is not None:
        deflection_m = np.asarray(deflection_m, dtype=float)
        if deflection_m.shape != (n, 4):
            raise InputError(_SOURCE, "deflection_m", f"shape ({n}, 4)", str(deflection_m.shape))
    tracks = {"left": np.asarray(left_height_m, float), "right": np.asarray(right_height_m, float)}
    lateral = (tracks["left"], tracks["right"]) if track_width_m is not None else None
    heights = np.empty((n, 4))
    slopes = np.empty((n, 4))
    lengths = np.empty((n, 4))
    for col, wheel in enumerate(WHEELS):
        track = WHEEL_TRACK[wheel]
        tyre = front_tyre if wheel.startswith("F") else rear_tyre
        at = front if wheel.startswith("F") else front - wheelbase_m
        texture = texture_m.get(track) if isinstance(texture_m, Mapping) else texture_m
        result = effective_road_input(
            profile_distance_m,
            tracks[track],
            tyre_radius_m=tyre.radius_m,
            model=model,
            static_deflection_m=tyre.static_deflection_m,
            deflection_m=None if deflection_m is None else deflection_m[:, col],
            query_distance_m=at,
            tyre_width_m=tyre.width_m,
            lateral_heights=lateral if model == "band" else None,
            track_width_m=track_width_m,
            texture_m=texture,
            cam=cam,
            work=work,
        )
        heights[:, col] = result.height_m
        slopes[:, col] = result.slope
        lengths[:, col] = result.contact_length_m
    return WheelInputs(heights, slopes, lengths)


# --------------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------------


def _check_positive(value: float | None, name: str) -> None:
    if value is None or not np.isfinite(value) or value <= 0:
        raise InputError(_SOURCE, name, "a positive finite number", repr(value))


def _check_grid(distance_m, height_m) -> tuple[np.ndarray, np.ndarray]:
    """The profile as float arrays on its exact regular grid (InputError where it is not)."""
    x = np.asarray(distance_m, dtype=float)
    h = np.asarray(height_m, dtype=float)
    if x.ndim != 1 or x.shape[0] < 2 or h.shape != x.shape:
        raise InputError(
            _SOURCE,
            "distance_m/height_m",
            "two 1-D arrays of equal length >= 2",
            f"shapes {x.shape} and {h.shape}",
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(h))):
        raise InputError(_SOURCE, "height_m", "finite heights and distances", "NaN or inf")
    step = np.diff(x)
    dx = (x[-1] - x[0]) / (x.shape[0] - 1)
    if dx <= 0 or np.max(np.abs(step - dx)) > 1e-6 * dx:
        raise InputError(
            _SOURCE,
            "distance_m",
            "a regular increasing grid",
            f"steps {float(np.min(step))} to {float(np.max(step))} m",
        )
    return x[0] + dx * np.arange(x.shape[0]), h  # exact regular grid


def _check_query(x: np.ndarray, query_distance_m) -> np.ndarray:
    """The output points as a float array inside the profile grid ``x`` (default: ``x``)."""
    if query_distance_m is None:
        q = x.copy()
    else:
        q = np.atleast_1d(np.asarray(query_distance_m, dtype=float))
        if q.ndim != 1 or not np.all(np.isfinite(q)):
            raise InputError(_SOURCE, "query_distance_m", "a finite 1-D array", str(q.shape))
        tol = 1e-9 * max(abs(x[0]), abs(x[-1]), 1.0)
        if q.size and (q.min() < x[0] - tol or q.max() > x[-1] + tol):
            raise InputError(
                _SOURCE,
                "query_distance_m",
                f"points within the profile {x[0]} to {x[-1]} m",
                f"{float(q.min())} to {float(q.max())} m",
            )
    return q


def _deflection_at(q, static_deflection_m, deflection_m, model: str) -> np.ndarray:
    if model in ("point", "line_static") or deflection_m is None:
        return np.full(q.shape, 0.0 if static_deflection_m is None else float(static_deflection_m))
    d = np.asarray(deflection_m, dtype=float)
    if d.shape != q.shape:
        raise InputError(
            _SOURCE, "deflection_m", f"one deflection per output point {q.shape}", str(d.shape)
        )
    return d
