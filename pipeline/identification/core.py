"""Identify the car from its own drive: statics, dynamics, identifiability, validation.

Steps (:func:`identify`):

1. static wheel loads from the standstills (:mod:`.static`): total mass, CG along the
   wheelbase (with the unsprung masses), the left/right split;
2. per candidate tyre contact model, the effective road heights of the four wheels over the
   training sections (the aligned profile at the measured distance) and the Whittle fit of the
   7-DOF road-to-load response (:mod:`.frequency`); the contact model of highest likelihood is
   kept (every candidate has the same parameters, so this is also the AIC choice);
3. identifiability: a parameter whose relative standard error exceeds ``max_relative_sd``, or
   that is correlated beyond ``max_correlation`` with another (the less determined of the
   pair), is fixed at its file value and the rest refitted, until none is left;
4. intervals: Wald intervals of the log ratios, replaced by a profile-likelihood interval where
   the likelihood at the Wald ends is far from the quadratic prediction;
5. validation on the held-out sections: the identified and the file car (7-DOF, the chosen
   contact model, lift-off) over the whole drive; DLC and nRMSE per section and wheel.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd
import scipy.interpolate
import scipy.optimize
import scipy.stats

from pipeline.errors import InputError
from pipeline.identification import frequency as freq
from pipeline.identification.model import (
    DYNAMIC_NAMES,
    ParameterSpace,
    StaticAxleLoads,
    get_value,
    with_static_loads,
)
from pipeline.identification.settings import IdentificationSettings
from pipeline.identification.static import StaticLoads, static_loads, warp_free_loads
from pipeline.schema import WHEELS
from pipeline.vehicle.parameters import AXLE_KEYS, AXLES, BODY_KEYS, VehicleParameters
from pipeline.vehicle.tyre import MODELS as TYRE_MODELS
from pipeline.vehicle.tyre import TyreParameters, static_deflection_m, wheel_inputs

TYRE_DAMPING_REASON = (
    "not separable from the phase of the load measurement (gauge hysteresis, smoothing) "
    "at these amplitudes; identification.estimate_tyre_damping to try"
)
#: chi-square(1) 95 % quantile: the profile interval is where 2 (C - C_min) / s^2 reaches it.
CHI2_95 = 3.841458820694124
Z_95 = 1.959963984540054


@dataclass(frozen=True)
class DriveData:
    """What identification reads from one drive (SI units, strain time base).

    Attributes
    ----------
    time_s, speed_mps : ndarray, shape (n,)
    road_distance_m : ndarray, shape (n,)
        Front-axle position on the aligned profile's axis, m.
    load_N : ndarray, shape (n, 4)
        Smoothed (or calibrated) wheel loads, WHEELS order, N.
    load_sd_N : ndarray, shape (n, 4) or None
    profile_distance_m, left_height_m, right_height_m : ndarray, shape (p,)
        The aligned profile, regular spacing, m.
    sections : DataFrame
        ``section_id``, ``start_index``, ``end_index``, ``nominal_speed_kmh``.
    """

    time_s: np.ndarray
    speed_mps: np.ndarray
    road_distance_m: np.ndarray
    load_N: np.ndarray
    load_sd_N: np.ndarray | None
    profile_distance_m: np.ndarray
    left_height_m: np.ndarray
    right_height_m: np.ndarray
    sections: pd.DataFrame


@dataclass(frozen=True)
class Estimate:
    """One parameter: value (SI), standard error, 95 % interval, and whether it was estimated."""

    value: float
    sd: float | None
    identifiable: bool
    nominal: float
    interval_95: tuple[float, float] | None = None
    source: str = "file"  # "static", "dynamic" or "file"
    interval_method: str = ""  # "wald (log)", "profile likelihood", "delta", "jackknife ..."
    reason: str = ""  # why not identifiable
    #: the likelihood's (sandwich) standard error alone, where the jackknife's was larger
    sd_likelihood: float | None = None


@dataclass(frozen=True)
class Identification:
    """Everything :func:`identify` found (see :func:`pipeline.identification.output.to_json`)."""

    vehicle: VehicleParameters  # the identified car (file values where not identifiable)
    nominal: VehicleParameters
    estimates: dict[str, Estimate]  # key path -> estimate, every numeric leaf of the file
    static: StaticLoads
    tyre_model: str
    tyre_log_likelihood: dict[str, float]
    correlation_names: tuple[str, ...]
    correlation: np.ndarray
    train_sections: tuple[int, ...]
    validation: pd.DataFrame  # per held-out section and wheel
    method: str
    notes: tuple[str, ...] = field(default_factory=tuple)


def tyre_parameters_of(vehicle: VehicleParameters) -> dict[str, TyreParameters]:
    """Tyre geometry per axle with the static deflection of ``vehicle``'s static loads."""
    static = vehicle.static_wheel_load_N
    return {
        axle: TyreParameters(
            radius_m=vehicle.axle(axle).tyre_radius_m,
            width_m=vehicle.axle(axle).tyre_width_m,
            static_deflection_m=static_deflection_m(
                float(static[0 if axle == "front" else 2]),
                vehicle.axle(axle).tyre_stiffness_N_per_m,
            ),
        )
        for axle in ("front", "rear")
    }


def effective_heights(
    data: DriveData, vehicle: VehicleParameters, tyre_model: str, rows: np.ndarray
) -> np.ndarray:
    """Effective road heights of the four wheels at sample ``rows``, m, shape (len(rows), 4)."""
    tyres = tyre_parameters_of(vehicle)
    inputs = wheel_inputs(
        data.profile_distance_m,
        data.left_height_m,
        data.right_height_m,
        data.road_distance_m[rows],
        vehicle.wheelbase_m,
        front_tyre=tyres["front"],
        rear_tyre=tyres["rear"],
        model=tyre_model,
        track_width_m=2.0 * vehicle.front.half_track_m,
    )
    return inputs.height_m


#: Profiles coarser than this are resampled (cubic spline) before the tyre model, m.
MAX_PROFILE_SPACING_M = 0.03


def refined_profile(data: DriveData, reach_m: float = 5.0) -> DriveData:
    """``data`` with its profile resampled by a cubic spline to at most
    :data:`MAX_PROFILE_SPACING_M` spacing, and continued with its end heights ``reach_m``
    beyond the car's farthest positions (the rear axle at the start of an on-car height
    record; as :func:`pipeline.analysis.matched.iter_matched` does).

    The tyre models integrate the piecewise-linear interpolant of the profile, which at 0.1 m
    spacing attenuates a 0.9 m wavelength (the wheel hop at 40 km/h) by about 4 %: a bias of
    the same size in the tyre stiffness. A cubic spline keeps such wavelengths to 0.1 %.
    """
    x = np.asarray(data.profile_distance_m, dtype=float)
    spacing = float(np.median(np.diff(x)))
    factor = max(1, int(np.ceil(spacing / MAX_PROFILE_SPACING_M)))
    fine = np.linspace(x[0], x[-1], (len(x) - 1) * factor + 1)
    left = scipy.interpolate.CubicSpline(x, data.left_height_m)(fine)
    right = scipy.interpolate.CubicSpline(x, data.right_height_m)(fine)
    step = spacing / factor
    lo = float(np.min(data.road_distance_m)) - reach_m
    hi = float(np.max(data.road_distance_m)) + reach_m
    before = x[0] - step * np.arange(max(0, int(np.ceil((x[0] - lo) / step))), 0, -1)
    after = x[-1] + step * np.arange(1, max(0, int(np.ceil((hi - x[-1]) / step))) + 1)
    fine = np.concatenate([before, fine, after])
    left = np.concatenate([np.full(before.size, left[0]), left, np.full(after.size, left[-1])])
    right = np.concatenate([np.full(before.size, right[0]), right, np.full(after.size, right[-1])])
    return replace(data, profile_distance_m=fine, left_height_m=left, right_height_m=right)


def refine_positions(
    data: DriveData,
    vehicle: VehicleParameters,
    tyre_model: str,
    rows_by_section: dict[int, np.ndarray],
    band: tuple[float, float],
    window_s: float = 4.0,
) -> DriveData:
    """``data`` with the car's position on the profile corrected per ``window_s`` window.

    The distance map of the segment stage leaves the car a few centimetres off on the profile
    (nodes every 250 m, straight between them); at 40 km/h 3 cm are a 3 ms delay, which the
    fit would read as a softer tyre (about -6 % on the sample drives). Per window the measured
    dynamic load is regressed on the simulated one and its time derivative,
    ``y = g s - g tau s'`` (all wheels), the delay ``tau`` turned into a position error
    ``v tau`` and removed, linearly interpolated between window centres. Rows outside
    ``rows_by_section`` are unchanged.
    """
    from pipeline.identification.timedomain import band_pass
    from pipeline.vehicle.full_car import full_car_model
    from pipeline.vehicle.integrate import simulate_inputs

    dt = float(np.median(np.diff(data.time_s)))
    model = full_car_model(vehicle)
    distance = np.array(data.road_distance_m, dtype=float)
    window = max(8, round(window_s / dt))
    for rows in rows_by_section.values():
        road = effective_heights(data, vehicle, tyre_model, rows)
        response = simulate_inputs(model, dt, road, lift_off=False, accelerations=False)
        sim = band_pass(response.contact_force_N, dt, band)
        meas = band_pass(_filled(data.load_N[rows]), dt, band)
        rate = np.gradient(sim, dt, axis=0)
        centres, shifts = [], []
        for start in range(window, len(rows) - window + 1, window):  # first window: transient
            seg = slice(start, start + window)
            speed = float(np.mean(data.speed_mps[rows][seg]))
            if speed < 2.0:
                continue
            design = np.column_stack([sim[seg].ravel(), rate[seg].ravel()])
            coef, *_ = np.linalg.lstsq(design, meas[seg].ravel(), rcond=None)
            if coef[0] <= 0.1:
                continue
            tau = -coef[1] / coef[0]
            centres.append(start + window // 2)
            shifts.append(speed * tau)
        if centres:
            error = np.interp(np.arange(len(rows)), centres, shifts)
            distance[rows] = distance[rows] - error
    return replace(data, road_distance_m=distance)


def _section_rows(sections: pd.DataFrame, ids) -> dict[int, np.ndarray]:
    out = {}
    for row in sections.itertuples(index=False):
        if int(row.section_id) in ids:
            out[int(row.section_id)] = np.arange(int(row.start_index), int(row.end_index))
    return out


def _pick_sections(sections: pd.DataFrame, speeds) -> tuple[list[int], list[int], str]:
    """Training and held-out section ids, and why there is no training section ("" if any)."""
    nominal = sections["nominal_speed_kmh"].to_numpy(dtype=float)
    ids = sections["section_id"].to_numpy(dtype=int)
    wanted = np.array([any(abs(v - s) < 1e-6 for s in speeds) for v in nominal], dtype=bool)
    train = [int(i) for i in ids[wanted]]
    held = [
        int(i) for i, v, w in zip(ids, nominal, wanted, strict=True) if np.isfinite(v) and not w
    ]
    why = ""
    if not train:
        found = sorted({float(v) for v in nominal if np.isfinite(v)})
        why = (
            f"no section of the training speed classes {list(speeds)} km/h "
            f"(identification.train_speeds_kmh); the drive's classes are {found}"
        )
    return train, held, why


def capped_rows(
    rows_by_section: dict[int, np.ndarray],
    speed_by_section: dict[int, float],
    max_samples: int,
) -> dict[int, np.ndarray]:
    """The training rows cut to at most ``max_samples`` in all (0: no cap).

    The budget is shared equally by the speed classes, and within a class equally by its
    sections (water-filling: a section shorter than its share keeps all its rows and leaves
    the rest to the others); a cut section keeps the middle stretch of its rows (its ends are
    nearest the speed changes). The parameters' information grows with the driving time while
    their error floor (the jackknife's between-stretch scatter, the load gain nuisance) does
    not, so beyond a point more rows cost time and buy nothing.
    """
    total = sum(len(r) for r in rows_by_section.values())
    if max_samples <= 0 or total <= max_samples:
        return rows_by_section
    classes: dict[float, list[int]] = {}
    for sid in rows_by_section:
        classes.setdefault(round(float(speed_by_section[sid]), 6), []).append(sid)
    keep: dict[int, int] = {}
    for n_class, sids in enumerate(
        sorted(classes.values(), key=lambda ids: sum(len(rows_by_section[i]) for i in ids))
    ):
        used = sum(keep.values())
        budget = (max_samples - used) // (len(classes) - n_class)
        for n_sec, sid in enumerate(sorted(sids, key=lambda i: len(rows_by_section[i]))):
            share = (budget - sum(keep.get(i, 0) for i in sids)) // (len(sids) - n_sec)
            keep[sid] = min(len(rows_by_section[sid]), share)
    out = {}
    for sid, rows in rows_by_section.items():
        n = keep[sid]
        if n <= 0:
            continue
        start = (len(rows) - n) // 2
        out[sid] = rows[start : start + n]
    return out


def _spectra(data, vehicle, tyre_model, rows_by_section, band) -> list[freq.SectionSpectra]:
    fs = 1.0 / float(np.median(np.diff(data.time_s)))
    out = []
    for sid, rows in rows_by_section.items():
        load = _filled(data.load_N[rows])
        road = effective_heights(data, vehicle, tyre_model, rows)
        out.append(freq.section_spectra(sid, fs, load, road, band))
    return out


def _filled(load: np.ndarray) -> np.ndarray:
    """Loads with non-finite samples linearly interpolated (per column)."""
    out = np.array(load, dtype=float)
    for k in range(out.shape[1]):
        bad = ~np.isfinite(out[:, k])
        if bad.any() and (~bad).any():
            idx = np.arange(len(out))
            out[bad, k] = np.interp(idx[bad], idx[~bad], out[~bad, k])
    return out


def _correlation(cov: np.ndarray) -> np.ndarray:
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = 0.0
    np.fill_diagonal(corr, 1.0)
    return corr


#: Share of ``max_relative_sd`` below which a correlated pair is determined all the same.
CORRELATED_SD_SHARE = 0.25


def worst_offender(
    names: tuple[str, ...], cov: np.ndarray, settings: IdentificationSettings
) -> tuple[str, str] | None:
    """The parameter to fix next and why, or None when every free one is identifiable.

    The largest relative standard error beyond ``max_relative_sd`` first; otherwise, of the
    most correlated pair beyond ``max_correlation``, the one with the larger standard error
    (a pair counts only where one of them has a relative standard error beyond
    :data:`CORRELATED_SD_SHARE` of ``max_relative_sd``: a tight pair is determined, however
    correlated).
    """
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))  # of log ratios: relative
    if not np.all(np.isfinite(sd)):
        j = int(np.flatnonzero(~np.isfinite(sd))[0])
        return names[j], "no information (singular)"
    j = int(np.argmax(sd))
    if sd[j] > settings.max_relative_sd:
        return names[j], f"relative standard error {sd[j]:.2f} > {settings.max_relative_sd:g}"
    corr = np.abs(_correlation(cov))
    np.fill_diagonal(corr, 0.0)
    # a correlated pair whose members are both determined to a few per cent is not a
    # near-singular one (synthetic class C drive: front and rear tyre stiffness at 0.958 with
    # 0.6 % standard errors; fixing one at its file value biased the others up to 9 %)
    loose = sd > CORRELATED_SD_SHARE * settings.max_relative_sd
    corr[~(loose[:, None] | loose[None, :])] = 0.0
    if corr.size and corr.max() > settings.max_correlation:
        i, k = np.unravel_index(int(np.argmax(corr)), corr.shape)
        drop = i if sd[i] >= sd[k] else k
        other = k if drop == i else i
        return (
            names[drop],
            f"correlation {corr[i, k]:.3f} with {names[other]} > {settings.max_correlation:g}",
        )
    return None


def _profile_interval(space, spectra, fit, j: int, se: float) -> tuple[float, float] | None:
    """Profile-likelihood 95 % interval of log ratio ``j`` when the likelihood is far from
    quadratic at the Wald ends (None: the Wald interval stands).

    The cost is that of the fit's final weights, ``C = |r|^2 / 2``; the interval is where the
    profile ``min_{others} 2 (C - C_min) / s^2`` reaches the chi-square(1) 95 % quantile.
    """
    scale = fit.scale
    delays = fit.delay_s if len(fit.delay_s) else None
    theta_hat = fit.theta
    p = len(theta_hat)
    dof = max(len(fit.residual) - p, 1)
    s2 = float(fit.residual @ fit.residual) / dof

    def cost(theta):
        r = freq._whitened(freq._errors(space, theta, spectra, delays), scale)
        return 0.5 * float(r @ r)

    c_min = cost(theta_hat)
    cov = fit.covariance()
    # the likelihood ratio is on the information's scale; the interval on the sandwich's
    information = fit.covariance("information")
    inflation = float(cov[j, j] / information[j, j])
    trace = information[:, j] / information[j, j]  # the others' conditional optimum
    level_95 = CHI2_95 * inflation
    others = [k for k in range(p) if k != j]

    def profile(value: float) -> float:
        start = theta_hat + trace * (value - theta_hat[j])
        if not others:
            t = theta_hat.copy()
            t[j] = value
            return 2.0 * (cost(t) - c_min) / s2

        def fun(sub):
            t = np.empty(p)
            t[j] = value
            t[others] = sub
            return freq._whitened(freq._errors(space, t, spectra, delays), scale)

        res = scipy.optimize.least_squares(
            fun,
            np.clip(start[others], -freq.THETA_BOUND, freq.THETA_BOUND),
            bounds=(-freq.THETA_BOUND, freq.THETA_BOUND),
            diff_step=1e-5,
            max_nfev=20,
        )
        return 2.0 * (res.cost - c_min) / s2

    def conditional(value: float) -> float:
        """The cost where the quadratic puts the others: an upper bound of the profile."""
        t = theta_hat + trace * (value - theta_hat[j])
        return 2.0 * (cost(np.clip(t, -freq.THETA_BOUND, freq.THETA_BOUND)) - c_min) / s2

    ends = []
    quadratic = True
    for sign in (-1.0, 1.0):
        end = theta_hat[j] + sign * Z_95 * se
        ratio = conditional(end) / level_95
        if not 0.7 < ratio < 1.4:
            ratio = profile(end) / level_95
        ends.append((end, ratio))
        if not 0.7 < ratio < 1.4:
            quadratic = False
    if quadratic:
        return None
    out = []
    for sign, (end, ratio) in zip((-1.0, 1.0), ends, strict=True):
        lo, hi = theta_hat[j], end
        level = ratio
        # widen until the profile crosses the quantile, then bisect (few steps: 1 % of se)
        steps = 0
        while level < 1.0 and steps < 6 and abs(hi) < freq.THETA_BOUND:
            lo, hi = hi, theta_hat[j] + sign * 2.0 * abs(hi - theta_hat[j])
            hi = float(np.clip(hi, -freq.THETA_BOUND, freq.THETA_BOUND))
            level = profile(hi) / level_95
            steps += 1
        if level < 1.0:
            out.append(hi)
            continue
        for _ in range(8):
            mid = 0.5 * (lo + hi)
            if profile(mid) / level_95 < 1.0:
                lo = mid
            else:
                hi = mid
        out.append(0.5 * (lo + hi))
    return (min(out), max(out))


def training_blocks(
    rows_by_section: dict[int, np.ndarray], n_blocks: int, min_block: int
) -> list[tuple[int, np.ndarray]]:
    """The training rows cut into about ``n_blocks`` consecutive blocks of equal length
    (each section into a share of the blocks proportional to its length, at least one, no
    block shorter than ``min_block`` samples); ``(section id, rows)`` per block."""
    total = sum(len(r) for r in rows_by_section.values())
    out = []
    for sid, rows in rows_by_section.items():
        share = max(1, round(n_blocks * len(rows) / max(total, 1)))
        share = max(1, min(share, len(rows) // max(min_block, 1)))
        for part in np.array_split(rows, share):
            out.append((sid, part))
    return out


def jackknife_covariance(
    space: ParameterSpace,
    block_spectra: list[freq.SectionSpectra],
    theta: np.ndarray,
    smoothing_bandwidth_hz: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Delete-one-block jackknife covariance of the log ratios, and the leave-one-out
    estimates.

    The Whittle fit is repeated over the blocks (stretches of the training sections, each
    with its own spectra and delay), started at ``theta``; then each block is left out in
    turn by one Gauss-Newton step from that optimum,
    ``theta_(-b) = theta + (J^T J - J_b^T J_b)^-1 J_b^T r_b`` (block ``b``'s delay dropped),
    the usual linearised jackknife of a least-squares fit (at these relative errors, 0.1-1 %,
    the step is within a few per cent of a full refit). The covariance is
    ``(B - 1) / B sum_b (theta_(-b) - mean)(theta_(-b) - mean)^T``. It sees what varies
    between stretches of road and speeds (the profile's errors, the car's position, a
    contact model or gauge that is right at one amplitude and not at another), which the
    likelihood, built on the road input being exact, does not.
    """
    n = len(block_spectra)
    p = len(space.free)
    fit = freq.fit_frequency(
        space,
        block_spectra,
        theta0=theta,
        smoothing_bandwidth_hz=smoothing_bandwidth_hz,
        rounds=2,
    )
    jac, residual = fit.jacobian, fit.residual
    # block of each whitened residual (the layout of frequency._whitened)
    block = np.concatenate(
        [np.full(2 * s.load.size, k, dtype=int) for k, s in enumerate(block_spectra)]
    )
    hessian = jac.T @ jac
    loo = []
    for b in range(n):
        rows = block == b
        jb, rb = jac[rows], residual[rows]
        keep = np.ones(jac.shape[1], dtype=bool)
        if jac.shape[1] > p:  # the left-out block's own delay
            keep[p + b] = False
        h = (hessian - jb.T @ jb)[np.ix_(keep, keep)]
        step = np.linalg.lstsq(h, (jb.T @ rb)[keep], rcond=None)[0]
        loo.append(fit.theta + step[:p])
    loo = np.array(loo)
    centred = loo - loo.mean(axis=0)
    return (n - 1) / n * centred.T @ centred, loo


def gain_sensitivity(spectra: list[freq.SectionSpectra], fit: freq.FrequencyFit) -> np.ndarray:
    """``d theta / d g_w``, shape (p, 4): how the log ratios move when wheel ``w``'s measured
    dynamic load is ``(1 + g_w)`` times the true one (a gauge's gain in dynamic use: its
    hysteresis and nonlinearity under small fast cycles, which the static calibration and
    the likelihood do not see).

    Implicit differentiation of the Whittle optimum at the fit's weights: with ``J`` the
    sensitivities of the whitened residuals to the parameters (and the section delays) and
    ``D_w`` those to ``g_w`` (wheel ``w``'s whitened load DFT), ``d theta = -(J^T J)^-1 J^T D``.
    """
    p = len(fit.theta)
    columns = []
    for k in range(len(WHEELS)):
        only = [np.where(np.arange(s.load.shape[1]) == k, s.load, 0.0) for s in spectra]
        columns.append(freq._whitened(only, fit.scale))
    d = np.column_stack(columns)
    return -np.linalg.lstsq(fit.jacobian, d, rcond=None)[0][:p]


def combined_covariance(
    likelihood: np.ndarray, jackknife: np.ndarray | None, n_blocks: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The covariance of the estimates and the degrees of freedom of each parameter's
    interval: per parameter the larger of the likelihood's (sandwich) and the jackknife's
    variance, the likelihood's correlations kept (the jackknife's, from a few blocks, are
    too noisy to decide identifiability on). Degrees of freedom: ``inf`` where the
    likelihood's variance is the larger, ``B - 1`` where the jackknife's is."""
    p = likelihood.shape[0]
    dof = np.full(p, np.inf)
    if jackknife is None or p == 0:
        return likelihood, dof
    var_l = np.clip(np.diag(likelihood), 0.0, None)
    var_j = np.clip(np.diag(jackknife), 0.0, None)
    wins = var_j > var_l
    sd = np.sqrt(np.where(wins, var_j, var_l))
    dof[wins] = max(n_blocks - 1, 1)
    corr = _correlation(likelihood)
    return corr * np.outer(sd, sd), dof


@dataclass(frozen=True)
class RoadNoise:
    """The road heights' noise chosen by :func:`choose_road_noise` and the fit with it."""

    noise_psd_m3: float
    log_sd: float  # standard error of log(noise_psd_m3) (0 where none was found)
    theta_slope: np.ndarray | None  # d theta / d log N, over ``free``
    free: tuple[str, ...]
    data: DriveData  # the drive with the Wiener-filtered profile
    fit: freq.FrequencyFit
    spectra: list
    log_likelihood: dict[float, float]
    note: str


#: Noise levels tried, as shares of the measured profile's PSD at 2 cycles/m (a factor of 2
#: apart; the search stops once the likelihood has fallen twice past its best).
NOISE_SHARES = tuple(2.0 ** np.arange(-6.0, 2.0))


def choose_road_noise(data, space, tyre_model, rows, band, settings, fit0) -> RoadNoise:
    """The white noise level ``N`` of the measured road heights that maximises the loads'
    Whittle likelihood, and the fit on the profile denoised with it
    (:mod:`.road_noise`).

    ``N`` is tried at 0 (``fit0``) and at :data:`NOISE_SHARES` of the profile's own PSD at
    2 cycles/m, upwards until the likelihood has fallen twice past its best; a parabola in
    ``log N`` through the best and its neighbours gives the optimum (refitted there) and,
    from its curvature, the standard error of ``log N``. No noise is assumed where the
    smallest share does not raise the likelihood.
    """
    from pipeline.identification.road_noise import denoised, profile_psd, section_data

    spacing = float(np.median(np.diff(data.profile_distance_m)))
    psd = (
        profile_psd(spacing, data.left_height_m),
        profile_psd(spacing, data.right_height_m),
    )
    reference = float(np.interp(2.0, psd[0][0], 0.5 * (psd[0][1] + psd[1][1])))
    # the profile under each training stretch (both axles), filtered alone per level tried
    reach = space.reference.wheelbase_m + 5.0
    windows = {
        sid: (
            float(data.road_distance_m[r].min()) - reach,
            float(data.road_distance_m[r].max()) + 5.0,
        )
        for sid, r in rows.items()
    }
    stretches = {sid: section_data(data, *w) for sid, w in windows.items()}

    def fit_at(noise_psd: float, theta0):
        spectra = []
        for sid, r in rows.items():
            d = denoised(stretches[sid], noise_psd, psd=psd)
            spectra += _spectra(d, space.reference, tyre_model, {sid: r}, band)
        f = freq.fit_frequency(
            space,
            spectra,
            theta0=theta0,
            smoothing_bandwidth_hz=settings.smoothing_bandwidth_hz,
            rounds=2,
        )
        return None, f, spectra

    tried = {0.0: (data, fit0, None)}
    best_ll, falls, theta = float(fit0.log_likelihood), 0, fit0.theta
    for share in NOISE_SHARES:
        level = share * reference
        tried[level] = fit_at(level, theta)
        ll = float(tried[level][1].log_likelihood)
        if ll > best_ll:
            best_ll, falls, theta = ll, 0, tried[level][1].theta
        else:
            falls += 1
            if falls >= 2 or len(tried) == 2:  # the smallest share no better than none
                break
    logl = {lv: float(v[1].log_likelihood) for lv, v in tried.items()}
    best = max(logl, key=logl.get)
    if best == 0.0:
        spectra0 = _spectra(data, space.reference, tyre_model, rows, band)
        return RoadNoise(
            0.0,
            0.0,
            None,
            space.free,
            data,
            fit0,
            spectra0,
            logl,
            "road heights' noise: none found by the loads' likelihood",
        )
    level, log_sd, slope = best, 0.0, None
    if best < max(logl):  # a maximum inside the range: refine it a factor sqrt(2) around
        for other in (best / np.sqrt(2.0), best * np.sqrt(2.0)):
            tried[other] = fit_at(other, tried[best][1].theta)
        near = [best / np.sqrt(2.0), best, best * np.sqrt(2.0)]
        u = np.log(near)
        ll = np.array([float(tried[lv][1].log_likelihood) for lv in near])
        a, b, _ = np.polyfit(u, ll, 2)
        if a < 0:
            level = float(np.exp(np.clip(-b / (2 * a), u[0], u[2])))
            log_sd = float(np.sqrt(-1.0 / (2 * a)))
            thetas = np.array([tried[lv][1].theta for lv in near])
            slope = np.polyfit(u, thetas, 1)[0]  # (p,)
            tried[level] = fit_at(level, tried[best][1].theta)
    _, f, spectra = tried[level]
    d = denoised(data, level, windows=list(windows.values()), psd=psd)
    sd_m = np.sqrt(level / (2.0 * 0.1))
    note = (
        f"road heights' noise by the loads' likelihood: PSD {level:.3g} m^3 "
        f"(white noise of {1e3 * sd_m:.2f} mm rms at 0.1 m spacing), log sd {log_sd:.2f}; "
        "the fit on its Wiener estimate of the profile (errors in variables)"
    )
    return RoadNoise(level, log_sd, slope, space.free, d, f, spectra, logl, note)


def identify(
    data: DriveData,
    vehicle: VehicleParameters,
    settings: IdentificationSettings,
    source: str = "params.yaml",
) -> Identification:
    """Identify ``vehicle`` (the file car) from one drive (see the module docstring).

    Raises
    ------
    InputError
        No standstill, no training section, an unknown tyre model, or static loads that
        leave no sprung mass (a sign or unit slip upstream).
    """
    for name in settings.tyre_models:
        if name not in TYRE_MODELS:
            raise InputError(
                source,
                "key identification.tyre_models",
                f"tyre models among {', '.join(TYRE_MODELS)}",
                repr(name),
            )
    if settings.method not in ("frequency", "time"):
        raise InputError(
            source, "key identification.method", "'frequency' or 'time'", repr(settings.method)
        )
    band = (float(settings.band_hz[0]), float(settings.band_hz[1]))
    data = refined_profile(data, reach_m=vehicle.wheelbase_m + 2.0)
    static = static_loads(
        data.time_s,
        data.speed_mps,
        data.load_N,
        data.load_sd_N,
        settings.standstill_speed_mps,
    )
    axle_loads = StaticAxleLoads(static.front_axle_N, static.rear_axle_N)
    try:
        reference = with_static_loads(vehicle, axle_loads)
    except ValueError as error:
        raise InputError(
            "smoothed loads", "static load", "loads that carry the unsprung masses", str(error)
        ) from None
    train, held, no_training = _pick_sections(data.sections, settings.train_speeds_kmh)
    rows = _section_rows(data.sections, set(train))
    notes: list[str] = []
    dt = float(np.median(np.diff(data.time_s)))
    train_s = dt * sum(len(r) for r in rows.values())
    if train_s < settings.min_train_s:
        reason = no_training or (
            f"training sections hold {train_s:.1f} s < min_train_s {settings.min_train_s:g} s"
        )
        return _statics_only(data, vehicle, static, reference, train, held, settings, reason)

    if settings.max_train_s > 0:
        speeds = dict(
            zip(
                data.sections["section_id"].astype(int),
                data.sections["nominal_speed_kmh"].astype(float),
                strict=True,
            )
        )
        capped = capped_rows(rows, speeds, round(settings.max_train_s / dt))
        kept_s = dt * sum(len(r) for r in capped.values())
        if kept_s < train_s:
            notes.append(
                f"training data capped at {kept_s:.0f} s of {train_s:.0f} s "
                "(identification.max_train_s), shared by the speed classes"
            )
        rows = capped

    # 2. contact model by likelihood, all dynamic parameters free
    reasons: dict[str, str] = {}
    free = DYNAMIC_NAMES
    if not settings.estimate_tyre_damping:
        free = tuple(n for n in DYNAMIC_NAMES if "tyre_damping" not in n)
        for name in DYNAMIC_NAMES:
            if name not in free:
                reasons[name] = TYRE_DAMPING_REASON
    fixed = {n: get_value(vehicle, n) for n in DYNAMIC_NAMES if n not in free}
    space = ParameterSpace(reference, axle_loads, free, fixed)
    # the car's position on the profile, refined with a first fit (two rounds)
    first = settings.tyre_models[0]
    theta = np.zeros(len(free))
    for _ in range(2):
        spectra = _spectra(data, reference, first, rows, band)
        theta = freq.fit_frequency(
            space,
            spectra,
            theta0=theta,
            smoothing_bandwidth_hz=settings.smoothing_bandwidth_hz,
            rounds=1,
        ).theta
        data = refine_positions(data, space.vehicle(theta), first, rows, band)
    fits, spectra_by_model = {}, {}
    for tyre_model in settings.tyre_models:
        spectra = _spectra(data, reference, tyre_model, rows, band)
        spectra_by_model[tyre_model] = spectra
        fits[tyre_model] = freq.fit_frequency(
            space,
            spectra,
            theta0=theta,
            smoothing_bandwidth_hz=settings.smoothing_bandwidth_hz,
            rounds=2,
        )
    log_l = {m: float(f.log_likelihood) for m, f in fits.items()}
    tyre_model = max(log_l, key=log_l.get)
    fit = fits[tyre_model]
    spectra = spectra_by_model[tyre_model]
    noise = None
    measured = data  # the validation drives the cars over the measured profile
    if settings.road_noise:
        # the road heights' noise (errors in variables), by the loads' likelihood
        noise = choose_road_noise(data, space, tyre_model, rows, band, settings, fit)
        data, fit, spectra = noise.data, noise.fit, noise.spectra
        notes.append(noise.note)

    # 3. identifiability: fix the worst offender at its file value, refit, repeat
    while True:
        cov = fit.covariance() if space.free else np.zeros((0, 0))
        offender = worst_offender(space.free, cov, settings) if space.free else None
        if offender is None:
            break
        name, why = offender
        reasons[name] = why
        keep = [k for k, n in enumerate(space.free) if n != name]
        space = ParameterSpace(
            reference,
            axle_loads,
            tuple(space.free[k] for k in keep),
            {**space.fixed, name: get_value(vehicle, name)},
        )
        fit = freq.fit_frequency(
            space,
            spectra,
            theta0=fit.theta[keep],
            smoothing_bandwidth_hz=settings.smoothing_bandwidth_hz,
        )
    if settings.method == "time":
        from pipeline.identification.timedomain import fit_time

        records = time_records(data, reference, tyre_model, rows, band)
        time_fit = fit_time(space, records, band, theta0=fit.theta)
        theta, cov = time_fit.theta, time_fit.covariance
        notes.append("time-domain output error (sandwich covariance), started at the Whittle fit")
    else:
        theta, cov = fit.theta, cov
    identified = space.vehicle(theta)
    likelihood_cov = cov
    dof = np.full(len(space.free), np.inf)
    gain_var = np.zeros(len(space.free))
    jackknife = None
    if settings.jackknife_blocks >= 3 and space.free:
        blocks = training_blocks(rows, settings.jackknife_blocks, round(settings.min_block_s / dt))
        if len(blocks) >= 3:
            block_spectra = _spectra(
                data, reference, tyre_model, dict(enumerate(b for _, b in blocks)), band
            )
            jackknife, _ = jackknife_covariance(
                space, block_spectra, theta, settings.smoothing_bandwidth_hz
            )
            cov, dof = combined_covariance(cov, jackknife, len(blocks))
            notes.append(
                f"intervals: the larger of the likelihood's and a delete-one-block jackknife "
                f"variance over {len(blocks)} blocks of the training sections"
            )
    if settings.load_gain_sd > 0 and space.free and settings.method == "frequency":
        sensitivity = gain_sensitivity(spectra, fit)
        gain_cov = settings.load_gain_sd**2 * sensitivity @ sensitivity.T
        gain_var = np.diag(gain_cov).copy()
        cov = cov + gain_cov
        notes.append(
            f"intervals include a dynamic gain uncertainty of {100 * settings.load_gain_sd:g} % "
            "per wheel's load (identification.load_gain_sd)"
        )

    if noise is not None and noise.theta_slope is not None and space.free:
        # the noise level's own uncertainty, through the slope d theta / d log N
        slope = noise.theta_slope[[noise.free.index(n) for n in space.free]]
        cov = cov + noise.log_sd**2 * np.outer(slope, slope)
    # the standstills' warp (uneven road under a four-wheeled car), with the identified car's
    # roll stiffness split: no road heights needed (an on-car record does not reach under the
    # rear wheels at the first stop; removing the warp of the heights held there was worse
    # than leaving it, and leaving it put the on-car static loads up to 3.9 % off)
    static = warp_free_loads(static, identified)
    axle_loads = StaticAxleLoads(static.front_axle_N, static.rear_axle_N)
    reference = with_static_loads(vehicle, axle_loads)
    space = ParameterSpace(reference, axle_loads, space.free, space.fixed)
    # the free values are ratios to the file's, which the static loads do not change
    identified = space.vehicle(theta)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    se_likelihood = np.sqrt(np.clip(np.diag(likelihood_cov), 0.0, None))

    # 4. intervals
    estimates: dict[str, Estimate] = {}
    for j, name in enumerate(space.free):
        value = get_value(identified, name)
        z = Z_95 if not np.isfinite(dof[j]) else float(scipy.stats.t.ppf(0.975, dof[j]))
        interval = (value * np.exp(-z * se[j]), value * np.exp(z * se[j]))
        method = "wald (log ratio)"
        if np.isfinite(dof[j]):
            method = f"jackknife (t, {dof[j]:g} df)"
        elif settings.method == "frequency":
            profiled = _profile_interval(space, spectra, fit, j, se_likelihood[j])
            if profiled is not None:
                # the gain nuisance widens each side in quadrature (log ratios)
                centre = theta[j]
                lo = centre - np.hypot(centre - profiled[0], Z_95 * np.sqrt(gain_var[j]))
                hi = centre + np.hypot(profiled[1] - centre, Z_95 * np.sqrt(gain_var[j]))
                base = get_value(reference, name)
                interval = (base * np.exp(lo), base * np.exp(hi))
                method = "profile likelihood"
        estimates[name] = Estimate(
            value=value,
            sd=float(value * se[j]),
            identifiable=True,
            nominal=get_value(vehicle, name),
            interval_95=(float(interval[0]), float(interval[1])),
            source="dynamic",
            interval_method=method,
            sd_likelihood=float(value * se_likelihood[j]),
        )
    for name in DYNAMIC_NAMES:
        if name not in estimates:
            estimates[name] = _file_value(vehicle, name, reasons.get(name, "fixed"))
    estimates.update(_static_estimates(vehicle, identified, static, space, cov))
    _add_file_values(estimates, vehicle)

    validation = validate(
        measured, vehicle, identified, tyre_model, held, static, settings.max_validation_s
    )
    return Identification(
        vehicle=identified,
        nominal=vehicle,
        estimates=estimates,
        static=static,
        tyre_model=tyre_model,
        tyre_log_likelihood=log_l,
        correlation_names=space.free,
        correlation=_correlation(cov) if space.free else np.zeros((0, 0)),
        train_sections=tuple(train),
        validation=validation,
        method=settings.method,
        notes=tuple(notes),
    )


def _statics_only(data, vehicle, static, reference, train, held, settings, reason):
    """Too little driving to fit: every dynamic parameter not identifiable, at its file value."""
    static = warp_free_loads(static, reference)
    reference = with_static_loads(vehicle, StaticAxleLoads(static.front_axle_N, static.rear_axle_N))
    estimates = {name: _file_value(vehicle, name, reason) for name in DYNAMIC_NAMES}
    space = ParameterSpace(
        reference, StaticAxleLoads(static.front_axle_N, static.rear_axle_N), (), {}
    )
    estimates.update(_static_estimates(vehicle, reference, static, space, np.zeros((0, 0))))
    _add_file_values(estimates, vehicle)
    tyre_model = settings.tyre_models[0]
    return Identification(
        vehicle=reference,
        nominal=vehicle,
        estimates=estimates,
        static=static,
        tyre_model=tyre_model,
        tyre_log_likelihood={},
        correlation_names=(),
        correlation=np.zeros((0, 0)),
        train_sections=tuple(train),
        validation=validate(
            data, vehicle, reference, tyre_model, held, static, settings.max_validation_s
        ),
        method=settings.method,
        notes=(reason + ": only the static loads identified",),
    )


def time_records(data, vehicle, tyre_model, rows_by_section, band, burn_in_s: float = 3.0):
    """:class:`~pipeline.identification.timedomain.SectionRecord` of the training sections."""
    from pipeline.identification.timedomain import SectionRecord, band_pass

    dt = float(np.median(np.diff(data.time_s)))
    burn = round(burn_in_s / dt)
    static = vehicle.static_wheel_load_N
    out = []
    for rows in rows_by_section.values():
        first = max(0, int(rows[0]) - burn)
        span = np.arange(first, int(rows[-1]) + 1)
        load = band_pass(_filled(data.load_N[span]) - static, dt, band)
        road = effective_heights(data, vehicle, tyre_model, span)
        out.append(SectionRecord(load, road, dt, int(rows[0]) - first))
    return out


def _add_file_values(estimates: dict[str, Estimate], vehicle: VehicleParameters) -> None:
    """Every numeric key of the vehicle file not estimated: its file value, not identifiable."""
    names = [*BODY_KEYS, *(f"axles.{axle}.{key}" for axle in AXLES for key in AXLE_KEYS)]
    for name in names:
        if name not in estimates:
            estimates[name] = _file_value(vehicle, name, "not carried by wheel loads (geometry)")


def _file_value(vehicle: VehicleParameters, name: str, reason: str) -> Estimate:
    """Parameter ``name`` kept at its vehicle-file value: not identifiable, for ``reason``."""
    value = get_value(vehicle, name)
    return Estimate(value=value, sd=None, identifiable=False, nominal=value, reason=reason)


def _static_estimates(vehicle, identified, static: StaticLoads, space, cov) -> dict:
    """Sprung mass and CG with their standard errors (delta method over the static axle
    loads and the unsprung masses' covariance)."""
    from pipeline.schema import GRAVITY_MPS2 as g

    sd_f = float(np.hypot(static.wheel_load_sd_N[0], static.wheel_load_sd_N[1]))
    sd_r = float(np.hypot(static.wheel_load_sd_N[2], static.wheel_load_sd_N[3]))
    names = ("axles.front.unsprung_mass_kg", "axles.rear.unsprung_mass_kg")
    mu = np.array([get_value(identified, n) for n in names])
    cov_mu = np.zeros((2, 2))
    for a, na in enumerate(names):
        for b, nb in enumerate(names):
            if na in space.free and nb in space.free:
                i, k = space.free.index(na), space.free.index(nb)
                cov_mu[a, b] = cov[i, k] * mu[a] * mu[b]
    x = np.array([static.front_axle_N, static.rear_axle_N, mu[0], mu[1]])
    cov_x = np.zeros((4, 4))
    cov_x[0, 0], cov_x[1, 1] = sd_f**2, sd_r**2
    cov_x[2:, 2:] = cov_mu
    wheelbase = vehicle.wheelbase_m

    def derived(v):
        ms = v[0] / g + v[1] / g - 2 * (v[2] + v[3])
        a = wheelbase * (v[1] / g - 2 * v[3]) / ms
        return np.array([ms, a, wheelbase - a])

    base = derived(x)
    grad = np.empty((3, 4))
    for k in range(4):
        step = 1e-6 * max(abs(x[k]), 1.0)
        up = x.copy()
        up[k] += step
        grad[:, k] = (derived(up) - base) / step
    sds = np.sqrt(np.clip(np.diag(grad @ cov_x @ grad.T), 0.0, None))
    out = {}
    for name, value, sd in zip(
        ("sprung_mass_kg", "cg_to_front_axle_m", "cg_to_rear_axle_m"), base, sds, strict=True
    ):
        out[name] = Estimate(
            value=float(value),
            sd=float(sd),
            identifiable=True,
            nominal=get_value(vehicle, name),
            interval_95=(float(value - Z_95 * sd), float(value + Z_95 * sd)),
            source="static",
            interval_method="delta",
        )
    return out


#: Driving simulated before each held-out stretch, s: the body modes (about 1 Hz, damping
#: ratio 0.2-0.4) forget the equilibrium start to below 1e-4 within it.
VALIDATION_BURN_IN_S = 5.0


def validation_rows(sections: pd.DataFrame, held, max_samples: int = 0) -> dict[int, np.ndarray]:
    """Rows of the held-out sections that are validated: all of them, or at most
    ``max_samples`` in all, shared by the speed classes and cut to the middle of each section
    as the training rows are (:func:`capped_rows`; 0: no cap)."""
    rows = _section_rows(sections, set(held))
    speeds = dict(
        zip(
            sections["section_id"].astype(int),
            sections["nominal_speed_kmh"].astype(float),
            strict=True,
        )
    )
    return capped_rows(rows, speeds, max_samples)


def simulate_stretch(
    data: DriveData, car: VehicleParameters, tyre_model: str, rows: np.ndarray, burn_in: int
) -> np.ndarray:
    """Simulated wheel loads of ``car`` at ``rows`` (consecutive), N, shape (len(rows), 4).

    The 7-DOF car (``tyre_model`` contact, lift-off) starts at rest in equilibrium ``burn_in``
    samples before the first row (or at the drive's start) on the profile around the stretch
    only: memory and time in proportion to the stretch, not to the drive.
    """
    from pipeline.analysis.matched import simulate_matched

    first = max(0, int(rows[0]) - burn_in)
    span = slice(first, int(rows[-1]) + 1)
    distance = data.road_distance_m[span]
    margin = car.wheelbase_m + 5.0
    x = data.profile_distance_m
    lo = max(0, int(np.searchsorted(x, float(np.min(distance)) - margin)) - 1)
    hi = min(x.size, int(np.searchsorted(x, float(np.max(distance)) + margin)) + 1)
    load = simulate_matched(
        car,
        "full_car",
        tyre_model,
        data.time_s[span],
        distance,
        x[lo:hi],
        data.left_height_m[lo:hi],
        data.right_height_m[lo:hi],
    ).load_N
    return load[int(rows[0]) - first :]


def validate(
    data, nominal, identified, tyre_model, held, static, max_validation_s: float = 0.0
) -> pd.DataFrame:
    """DLC and nRMSE of the identified and the file car per held-out section and wheel.

    Each car runs over each held-out section (7-DOF, ``tyre_model``, lift-off), from
    :data:`VALIDATION_BURN_IN_S` before it, so that the section starts from the state the car
    has there; at most ``max_validation_s`` of held-out driving in all (0: all of it; see
    :func:`validation_rows`). ``dlc``
    is the load's standard deviation over the wheel's static load (measured: the
    standstills'; simulated: the car's own); ``nrmse`` the RMSE over the measured standard
    deviation, as in the compare stage.
    """
    columns = [
        "section_id",
        "nominal_speed_kmh",
        "wheel",
        "measured_dlc",
        "identified_dlc",
        "nominal_dlc",
        "identified_dlc_relative_error",
        "nominal_dlc_relative_error",
        "identified_nrmse",
        "nominal_nrmse",
    ]
    if not held:
        return pd.DataFrame(columns=columns)
    dt = float(np.median(np.diff(data.time_s)))
    burn_in = round(VALIDATION_BURN_IN_S / dt)
    cars = {"identified": identified, "nominal": nominal}
    static_sim = {
        "identified": identified.static_wheel_load_N,
        "nominal": nominal.static_wheel_load_N,
    }
    rows = []
    speeds = dict(
        zip(
            data.sections["section_id"].astype(int), data.sections["nominal_speed_kmh"], strict=True
        )
    )
    limit = round(max_validation_s / dt) if max_validation_s > 0 else 0
    for sid, idx in validation_rows(data.sections, held, limit).items():
        simulated = {
            label: simulate_stretch(data, car, tyre_model, idx, burn_in)
            for label, car in cars.items()
        }
        for k, wheel in enumerate(WHEELS):
            measured = data.load_N[idx, k]
            ok = np.isfinite(measured)
            m = measured[ok]
            row = {
                "section_id": sid,
                "nominal_speed_kmh": float(speeds[sid]),
                "wheel": wheel,
                "measured_dlc": float(m.std() / static.wheel_load_N[k]),
            }
            for label in ("identified", "nominal"):
                s = simulated[label][:, k][ok]
                dlc = float(s.std() / static_sim[label][k])
                row[f"{label}_dlc"] = dlc
                row[f"{label}_dlc_relative_error"] = abs(dlc / row["measured_dlc"] - 1.0)
                row[f"{label}_nrmse"] = float(np.sqrt(np.mean((m - s) ** 2)) / m.std())
            rows.append(row)
    return pd.DataFrame(rows, columns=columns)
