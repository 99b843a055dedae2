"""A drive generator for the smoothing tests, written independently of ``pipeline.synth``.

Quarter car per corner (its own masses, springs, tyre) driven through ``scipy.signal.lsim`` by a
random road (leaky-integrated white noise in distance, smoothed over a contact patch; rear
wheels on the front wheels' track a wheelbase later), longitudinal load transfer on
acceleration and braking through a second-order pitch response (so an abrupt stop rocks the
car after it has stopped), an anti-alias low-pass and decimation 1 kHz -> 200 Hz, its own
quadratic gauge curve, white voltage noise, a linear voltage drift, single-sample spikes at
random moving times and one 0.3 s gap. The "clean" drive is the same without noise and spikes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import signal

WHEELS = ("FL", "FR", "RL", "RR")
FS_SIM = 1000.0
FS = 200.0
#: Gauge curve V = C0 + C1 F + C2 F^2 (V, F in N).
C0, C1, C2 = 0.25, 1.0 / 1400.0, -2.0e-9


@dataclass
class Drive:
    """Output of :func:`make_drive`; arrays at 200 Hz."""

    loads: pd.DataFrame  # the smoothing stage's input (calibrated loads)
    clean: pd.DataFrame  # the same drive without noise and spikes
    speed_mps: np.ndarray
    truth_N: np.ndarray  # (n, 4)
    spikes: dict  # wheel -> sample indices
    spike_V: float
    noise_V: float
    noise_sd_N: np.ndarray  # (4,) noise sd in N at the static load
    length_km: float


def _speed_profile(v_cruise: float, cruise_s: float, stop_decel: float, rng) -> np.ndarray:
    dt = 1.0 / FS_SIM
    phases = [
        (6.0, 0.0),
        (v_cruise / 2.0, 2.0),
        (cruise_s, 0.0),
        (v_cruise / stop_decel, -stop_decel),
        (10.0, 0.0),
        (v_cruise / 2.5, 2.5),
        (cruise_s * rng.uniform(0.7, 1.0), 0.0),
        (v_cruise / 1.5, -1.5),
        (6.0, 0.0),
    ]
    accel = np.concatenate([np.full(round(d / dt), a) for d, a in phases])
    speed = np.maximum(np.cumsum(accel) * dt, 0.0)
    speed[np.abs(speed) < 1e-9] = 0.0
    return speed


def _road(length_m: float, rng, rms_m: float, patch_m: float) -> tuple[np.ndarray, np.ndarray]:
    dx = 0.02
    x = np.arange(-10.0, length_m + 10.0, dx)
    # leaky integrator of white noise: displacement PSD ~ n^-2 above 1/(2 pi 30 m)
    leak = dx / 30.0
    h = signal.lfilter([1.0], [1.0, -(1.0 - leak)], rng.normal(size=x.size))
    patch = max(1, round(patch_m / dx))
    h = np.convolve(h, np.ones(patch) / patch, mode="same")
    h -= h.mean()
    return x, h * rms_m / h.std()


def _quarter_car(ms, mu, ks, cs, kt) -> signal.StateSpace:
    # states zs, zs', zu, zu'; input road height; output tyre deflection zr - zu
    a = np.array(
        [
            [0, 1, 0, 0],
            [-ks / ms, -cs / ms, ks / ms, cs / ms],
            [0, 0, 0, 1],
            [ks / mu, cs / mu, -(ks + kt) / mu, -cs / mu],
        ]
    )
    b = np.array([[0.0], [0.0], [0.0], [kt / mu]])
    c = np.array([[0.0, 0.0, -kt, 0.0]])
    d = np.array([[kt]])
    return signal.StateSpace(a, b, c, d)


def make_drive(
    seed: int,
    noise_V: float,
    spike_V: float,
    stop: str = "abrupt",
    v_cruise: float = 20.0,
    cruise_s: float = 50.0,
    road_rms_m: float = 0.004,
    patch_m: float = 0.15,
    spike_every_s: float = 25.0,
) -> Drive:
    """One drive (module docstring). ``stop``: "abrupt" (6.5 m/s^2) or "gentle" (1.5 m/s^2)."""
    rng = np.random.default_rng(seed)
    decel = {"abrupt": 6.5, "gentle": 1.5}[stop]
    speed = _speed_profile(v_cruise, cruise_s, decel, rng)
    dt = 1.0 / FS_SIM
    t = np.arange(speed.size) * dt
    distance = np.cumsum(speed) * dt
    accel = np.gradient(speed, dt)
    length = float(distance[-1])
    wheelbase, mass, cg_height = 2.7, 1500.0, 0.55
    # pitch: transfer follows the acceleration through a 1.4 Hz, zeta 0.35 second-order lag
    wn, zeta = 2 * np.pi * 1.4, 0.35
    pitch = signal.lti([wn**2], [1.0, 2 * zeta * wn, wn**2])
    _, transfer, _ = signal.lsim(pitch, -mass * accel * cg_height / wheelbase / 2.0, t)
    tracks = [_road(length, rng, road_rms_m, patch_m) for _ in range(2)]
    cars = {
        "front": (_quarter_car(400.0, 45.0, 25e3, 1800.0, 220e3), 3900.0),
        "rear": (_quarter_car(330.0, 40.0, 22e3, 1500.0, 200e3), 3300.0),
    }
    sos = signal.butter(4, 70.0, fs=FS_SIM, output="sos")
    step = round(FS_SIM / FS)
    truth = []
    for wheel in WHEELS:
        axle = "front" if wheel[0] == "F" else "rear"
        x_road, h_road = tracks[0 if wheel[1] == "L" else 1]
        position = distance - (wheelbase if axle == "rear" else 0.0)
        road = np.interp(position, x_road, h_road)
        system, static = cars[axle]
        _, dynamic, _ = signal.lsim(system, road - road[0], t)
        sign = 1.0 if axle == "front" else -1.0
        load = static + sign * transfer + dynamic
        truth.append(signal.sosfilt(sos, load - static, zi=None) + static)
    truth_N = np.stack(truth, axis=1)[::step]
    n = truth_N.shape[0]
    time = np.arange(n) / FS
    speed200 = speed[::step]
    distance200 = distance[::step]
    moving = np.flatnonzero(speed200 > 3.0)
    gap_start = int(moving[len(moving) // 3])
    gap = slice(gap_start, gap_start + round(0.3 * FS))
    noisy, clean, spikes = {}, {}, {}
    for k, wheel in enumerate(WHEELS):
        volts = C0 + C1 * truth_N[:, k] + C2 * truth_N[:, k] ** 2
        volts += rng.uniform(-3e-3, 3e-3) * time / time[-1]  # drift
        base = volts.copy()
        volts += rng.normal(0.0, noise_V, n)
        count = max(1, int(time[-1] / spike_every_s))
        away = (
            (moving > 10) & (moving < n - 10) & ((moving < gap.start - 5) | (moving > gap.stop + 5))
        )
        candidates = moving[away]
        index = np.sort(rng.choice(candidates, size=count, replace=False))
        volts[index] += spike_V * rng.choice([-1.0, 1.0], size=count)
        spikes[wheel] = index
        for out, v in ((noisy, volts), (clean, base)):
            v = v.copy()
            v[gap] = np.nan
            out[wheel] = (-C1 + np.sqrt(C1 * C1 - 4 * C2 * (C0 - v))) / (2 * C2)
    frames = []
    for values in (noisy, clean):
        columns = {"time_s": time, "distance_m": distance200}
        for wheel in WHEELS:
            columns[f"{wheel}_load_N"] = values[wheel]
            columns[f"{wheel}_load_sd_N"] = np.full(n, 5.0)
        frames.append(pd.DataFrame(columns))
    static = np.array([3900.0, 3900.0, 3300.0, 3300.0])
    slope = C1 + 2 * C2 * static
    return Drive(
        loads=frames[0],
        clean=frames[1],
        speed_mps=speed200,
        truth_N=truth_N,
        spikes=spikes,
        spike_V=spike_V,
        noise_V=noise_V,
        noise_sd_N=noise_V / slope,
        length_km=length / 1000.0,
    )


def wiener_noise_removed(truth_N: np.ndarray, noise_sd_N: float, moving: np.ndarray) -> float:
    """Fraction of the noise RMS the optimal (non-causal Wiener) smoother that knows the true
    load spectrum could remove: ``1 - sqrt(int S_s S_n / (S_s + S_n) / int S_n)``.

    The load spectrum is the Welch PSD over the longest moving stretch; this bounds what any
    smoother can do on loads whose content reaches up to the Nyquist frequency.
    """
    edges = np.flatnonzero(np.diff(np.concatenate([[0], moving.astype(np.int8), [0]])))
    lengths = edges[1::2] - edges[::2]
    i = int(np.argmax(lengths))
    part = truth_N[edges[2 * i] : edges[2 * i + 1]]
    _, psd = signal.welch(part, fs=FS, nperseg=min(1024, part.size), detrend="linear")
    noise_psd = 2.0 * noise_sd_N**2 / FS
    error = np.sum(psd * noise_psd / (psd + noise_psd)) / (noise_psd * psd.size)
    return float(1.0 - np.sqrt(error))


def section_dlc(load_N: np.ndarray, distance_m: np.ndarray, length_m: float = 500.0) -> np.ndarray:
    """DLC = std / mean of the load per fixed-length distance section (finite samples)."""
    ids = np.floor(distance_m / length_m).astype(int)
    out = []
    for k in np.unique(ids):
        values = load_N[(ids == k) & np.isfinite(load_N)]
        if values.size > 200:
            out.append(values.std() / values.mean())
    return np.array(out)


def drive_metrics(drive: Drive, smoothed: pd.DataFrame, results: dict) -> dict:
    """Per wheel: RMS errors, noise removed, Wiener bound, DLC change, spikes, noise error."""
    rows = {}
    moving = drive.speed_mps > 1.0
    for k, wheel in enumerate(WHEELS):
        column = f"{wheel}_load_N"
        raw = drive.loads[column].to_numpy()
        clean = drive.clean[column].to_numpy()
        out = smoothed[column].to_numpy()
        truth = drive.truth_N[:, k]
        ok = np.isfinite(raw)
        ok[drive.spikes[wheel]] = False

        def rms(x, ok=ok):
            return float(np.sqrt(np.mean(x[ok] ** 2)))

        dlc_clean = section_dlc(clean, drive.loads["distance_m"].to_numpy())
        dlc_out = section_dlc(out, drive.loads["distance_m"].to_numpy())
        result = results[wheel]
        flagged = set(result.spike_index.tolist())
        injected = set(drive.spikes[wheel].tolist())
        big = injected if drive.spike_V >= 20 * drive.noise_V else set()
        rows[wheel] = {
            "rms_calibrated_N": rms(raw - truth),
            "rms_smoothed_N": rms(out - truth),
            "noise_removed": 1.0 - rms(out - clean) / rms(raw - clean),
            "wiener_removed": wiener_noise_removed(truth, drive.noise_sd_N[k], moving),
            "dlc_change": float(np.max(np.abs(dlc_out / dlc_clean - 1.0))),
            "spikes_caught": len(big & flagged),
            "spikes_big": len(big),
            "spikes_false": len(flagged - injected),
            "noise_error": result.noise.used_sd_N / drive.noise_sd_N[k] - 1.0,
            "model": result.chosen,
            "passed_through": result.passed_through,
        }
    return rows


def test_generator_physics():
    """The generator's own facts: resonances where the parameters put them, load transfer."""
    for ms, mu, ks, cs, kt in (
        (400.0, 45.0, 25e3, 1800.0, 220e3),
        (330.0, 40.0, 22e3, 1500.0, 200e3),
    ):
        poles = np.linalg.eigvals(_quarter_car(ms, mu, ks, cs, kt).A)
        freqs = np.sort(np.unique(np.round(np.abs(poles.imag) / (2 * np.pi), 6)))
        assert 0.9 < freqs[0] < 1.6 and 10.0 < freqs[-1] < 14.0
    drive = make_drive(seed=11, noise_V=0.002, spike_V=0.6, cruise_s=10.0)
    braking = np.gradient(drive.speed_mps) < -0.02
    front = drive.truth_N[:, 0] - 3900.0
    rear = drive.truth_N[:, 2] - 3300.0
    assert front[braking].mean() > 200.0 and rear[braking].mean() < -200.0
    # the clean drive differs from the noisy one only by noise and spikes
    diff = drive.loads["FL_load_N"] - drive.clean["FL_load_N"]
    diff[drive.spikes["FL"]] = 0.0
    assert abs(np.nanstd(diff) / drive.noise_sd_N[0] - 1.0) < 0.05
