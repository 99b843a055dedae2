r"""What the identified car's uncertainty and the loads' gain do to the estimated IRI.

The posterior draws of :mod:`pipeline.road_estimate.model` hold the road's uncertainty for a
known car and exact loads. Two errors both axles of a track can share lie outside them:

* the identified car's parameters (``processed/identification/<drive>.json``: sd and
  correlation of the dynamic parameters, which already include the loads' gain nuisance);
* each wheel's dynamic load gain (``identification.load_gain_sd``): a load read ``1 + g`` too
  large makes that wheel's road ``1 + g`` too large, and the smoothed loads of hysteresis gauges
  carry such an error (+1.3..+2.1 % measured on the sample drive's FL and RL gauges).

Both are propagated to the IRI by linearisation, per section, in the frequency domain. The
steady RTS smoother of the section is the Wiener filter ``W = S_w G^H (G S_w G^H + S_v I)^-1``
(``G`` the car's load per road height, ``S_w`` the prior road PSD, ``S_v`` the load noise PSD),
so the estimate's spectrum under wheel i is ``S_i = (W P W^H)_ii`` with ``P`` the loads'
(smoothed) periodogram matrix. A parameter moved by one sd changes ``G`` and so ``W``; a gain
moves ``P`` to ``D P D``. The IRI is the mean rectified stroke rate of the Golden Car, for a
Gaussian profile ``sqrt(2 / pi)`` times its sd, so

    d ln IRI_i = 1/2 sum_f c(f) dS_i(f) / sum_f c(f) S_i(f),   c(f) = |H_gc(f/v)|^2 |B(f/v)|^2,

``H_gc`` the Golden Car's stroke rate per profile height (with its 250 mm average) and ``B`` the
estimate's band limit. Central differences at +-1 sd give the sensitivity ``s`` per sd of every
parameter and gain; a track's fused estimate takes its wheels' sensitivities with the fusion
weights, and ``var(ln IRI) = s' R s`` with ``R`` the parameters' correlation (the gains
independent of the parameters and of each other). The Gd(n0) re-fit that a different car would
make is left out (it moves ``W`` only where the loads carry little road: outside the band).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pipeline.road.iri import GOLDEN_CAR_SPEED_MPS, MOVING_AVERAGE_BASE_M, golden_car_state_space
from pipeline.vehicle.full_car import full_car_model
from pipeline.vehicle.parameters import VehicleParameters

N_WHEELS = 4


@dataclass(frozen=True)
class ParameterCovariance:
    """Standard deviations and correlation of the identified car's dynamic parameters.

    ``names``: dotted paths in the vehicle (``axles.front.tyre_stiffness_N_per_m``,
    ``roll_inertia_kg_m2``); ``sd`` in each parameter's own unit; ``correlation`` (k, k).
    """

    names: tuple[str, ...]
    sd: np.ndarray
    correlation: np.ndarray

    @classmethod
    def from_identification(cls, path: str | Path) -> ParameterCovariance | None:
        """From an identification report (``processed/identification/<drive>.json``).

        None when it holds no fitted parameter (a drive identified from statics only or not
        at all); parameters without a finite positive sd are left out.
        """
        data = json.loads(Path(path).read_text())
        table = data.get("correlation") or {}
        names = list(table.get("names") or [])
        if not names:
            return None
        matrix = np.asarray(table["matrix"], dtype=float).reshape(len(names), len(names))
        sds = []
        for name in names:
            node = data.get("vehicle", {})
            for part in name.split("."):
                node = node.get(part, {}) if isinstance(node, dict) else {}
            sd = node.get("sd") if isinstance(node, dict) else None
            sds.append(float(sd) if sd is not None else np.nan)
        sd = np.asarray(sds)
        keep = np.isfinite(sd) & (sd > 0)
        if not keep.any():
            return None
        return cls(
            tuple(n for n, k in zip(names, keep, strict=True) if k),
            sd[keep],
            matrix[np.ix_(keep, keep)],
        )


def shifted_vehicle(vehicle: VehicleParameters, name: str, delta: float) -> VehicleParameters:
    """``vehicle`` with the parameter at dotted path ``name`` moved by ``delta`` (its unit)."""
    parts = name.split(".")
    if parts[0] == "axles" and len(parts) == 3:
        axle = getattr(vehicle, parts[1])
        moved = replace(axle, **{parts[2]: getattr(axle, parts[2]) + delta})
        return replace(vehicle, **{parts[1]: moved})
    if len(parts) == 1:
        return replace(vehicle, **{name: getattr(vehicle, name) + delta})
    raise ValueError(f"unknown vehicle parameter path {name!r}")


def car_transfer(vehicle: VehicleParameters, frequency_hz: np.ndarray) -> np.ndarray:
    """Dynamic wheel loads per unit road height under each wheel, (nf, 4, 4), N/m.

    ``G = C_f (sI - A)^-1 (B_w + s B_d) + D_w + s D_d`` of the 7-DOF car, ``s = 2 pi i f``: the
    vehicle part of :func:`pipeline.road_estimate.model.transfer_matrix` without the road
    prior, by the car's modes (a direct solve per frequency if they are ill conditioned).
    """
    car = full_car_model(vehicle)
    a, b = car.state_space()
    cf, df = car.force_output()
    bw, bd = b[:, :N_WHEELS], b[:, N_WHEELS : 2 * N_WHEELS]
    dw, dd = df[:, :N_WHEELS], df[:, N_WHEELS : 2 * N_WHEELS]
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    lam, v = np.linalg.eig(a)
    if np.linalg.cond(v) < 1e7:
        # (sI - A)^-1 = V diag(1 / (s - lambda)) V^-1: a sum over the modes
        left = cf @ v
        right_w, right_d = np.linalg.solve(v, bw), np.linalg.solve(v, bd)
        weight = 1.0 / (s[:, None] - lam[None, :])
        g = (left[None] * weight[:, None, :]) @ right_w
        g += (left[None] * (weight * s[:, None])[:, None, :]) @ right_d
    else:
        lhs = s[:, None, None] * np.eye(a.shape[0])[None] - a[None]
        g = cf[None] @ np.linalg.solve(lhs, bw[None] + s[:, None, None] * bd[None])
    return g + dw[None] + s[:, None, None] * dd[None]


def golden_car_weight(frequency_cycles_per_m: np.ndarray) -> np.ndarray:
    """``|H_gc(n)|^2``: the Golden Car's stroke rate per profile height squared, with the
    IRI's 250 mm moving average, at spatial frequencies n (cycles/m); relative units."""
    n = np.abs(np.asarray(frequency_cycles_per_m, dtype=float))
    a, b = golden_car_state_space()
    s = 2j * np.pi * n * GOLDEN_CAR_SPEED_MPS
    lhs = s[:, None, None] * np.eye(4)[None] - a[None]
    x = np.linalg.solve(lhs, np.broadcast_to(b, (n.size, 4))[..., None])[..., 0]
    stroke_rate = x[:, 1] - x[:, 3]
    return np.abs(stroke_rate) ** 2 * np.sinc(n * MOVING_AVERAGE_BASE_M) ** 2


def _estimate_spectra(
    transfer: np.ndarray, prior_psd: np.ndarray, noise_psd: float, periodogram: np.ndarray
) -> np.ndarray:
    """``diag(W P W^H)`` per frequency, (nf, 4): the estimate's spectrum under each wheel."""
    gh = np.conj(transfer.transpose(0, 2, 1))
    sz = prior_psd[:, None, None] * (transfer @ gh) + noise_psd * np.eye(N_WHEELS)[None]
    # W = S_w G^H S_z^-1, so W^H = S_z^-1 G S_w (S_z Hermitian)
    wh = np.linalg.solve(sz, transfer) * prior_psd[:, None, None]
    w = np.conj(wh.transpose(0, 2, 1))
    return np.real(((w @ periodogram) * np.conj(w)).sum(axis=2))


def iri_sensitivities(
    vehicle: VehicleParameters,
    frequency_hz: np.ndarray,
    prior_psd: np.ndarray,
    noise_psd: float,
    periodogram: np.ndarray,
    band_weight: np.ndarray,
    covariance: ParameterCovariance | None,
    load_gain_sd: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Relative IRI change of each wheel's estimate per sd of every parameter and gain.

    Parameters
    ----------
    vehicle : VehicleParameters
        The car the estimate used.
    frequency_hz : ndarray, shape (nf,)
        Frequencies (the Whittle groups' centres), Hz.
    prior_psd : ndarray, shape (nf,)
        Fitted prior road PSD there (two-sided, m^2/Hz).
    noise_psd : float
        Load noise PSD (two-sided), N^2/Hz.
    periodogram : ndarray, shape (nf, 4, 4)
        The loads' smoothed periodogram matrix there (any scale).
    band_weight : ndarray, shape (nf,)
        ``|H_gc|^2 |B|^2`` at ``frequency_hz / speed`` (module docstring).
    covariance : ParameterCovariance or None
    load_gain_sd : float
        Relative sd of each wheel's dynamic load gain.

    Returns
    -------
    sensitivity : ndarray, shape (4, k + 4)
        ``d ln IRI`` of each wheel's estimate (FL FR RL RR) per sd of the k parameters, then
        of the four gains.
    correlation : ndarray, shape (k + 4, k + 4)
    """
    names = covariance.names if covariance is not None else ()
    k = len(names)
    base_transfer = car_transfer(vehicle, frequency_hz)
    base = _estimate_spectra(base_transfer, prior_psd, noise_psd, periodogram)
    weight = band_weight[:, None] * base
    total = weight.sum(axis=0)
    total = np.where(total > 0, total, np.inf)

    def relative(spectra: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(base > 0, spectra / base - 1.0, 0.0)
        return 0.5 * (weight * ratio).sum(axis=0) / total

    out = np.zeros((N_WHEELS, k + N_WHEELS))
    for j, name in enumerate(names):
        step = float(covariance.sd[j])
        moved = [
            relative(
                _estimate_spectra(
                    car_transfer(shifted_vehicle(vehicle, name, sign * step), frequency_hz),
                    prior_psd,
                    noise_psd,
                    periodogram,
                )
            )
            for sign in (1.0, -1.0)
        ]
        out[:, j] = 0.5 * (moved[0] - moved[1])
    if load_gain_sd > 0:
        for i in range(N_WHEELS):
            moved = []
            for sign in (1.0, -1.0):
                scale = np.ones(N_WHEELS)
                scale[i] += sign * load_gain_sd
                gained = periodogram * np.outer(scale, scale)[None]
                moved.append(
                    relative(_estimate_spectra(base_transfer, prior_psd, noise_psd, gained))
                )
            out[:, k + i] = 0.5 * (moved[0] - moved[1])
    correlation = np.eye(k + N_WHEELS)
    if k:
        correlation[:k, :k] = covariance.correlation
    return out, correlation


def relative_sd(sensitivity: np.ndarray, correlation: np.ndarray) -> float:
    """``sqrt(s' R s)`` of one sensitivity row."""
    s = np.asarray(sensitivity, dtype=float)
    return float(np.sqrt(max(s @ correlation @ s, 0.0)))
