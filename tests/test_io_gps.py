"""GPS latitude/longitude as the speed source.

The track is generated here, independently of pipeline.synth: a drive in local metres (a
straight, a 150 m radius curve, a straight, with acceleration and braking), turned into
latitude/longitude by the local radii of curvature of the WGS84 ellipsoid (meridian M and
prime vertical N, a first-order map, not the ECEF/ENU transform the pipeline uses), with
1.5 m white fix noise. The truth is the path length in metres; haversine on the same fixes is
the cross-check. The smoother is checked against filterpy's Kalman filter and RTS smoother."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from asammdf import MDF, Signal
from filterpy.kalman import KalmanFilter

from pipeline.config import IngestSettings, load_config
from pipeline.errors import InputError
from pipeline.ingestion.drive import ingest_drive
from pipeline.ingestion.gps import MAX_INNOVATION_CORRELATION, gps_track_speed
from pipeline.ingestion.preprocess import local_enu_m
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan

ROOT = Path(__file__).resolve().parents[1]
#: The shipped params.yaml's speed plan (the test repositories copy it).
PLAN = speed_plan(load_config(ROOT / "params.yaml"))
BASE = ROOT / "tests" / "bad_inputs" / "base"
A, E2 = 6378137.0, 6.69437999014e-3


#: speed plan (s, m/s): 0 for 5 s, up to 22 m/s by 25 s, steady, braking to 0 at 110 s
PLAN_S, PLAN_MPS = [0, 5, 25, 95, 110, 120], [0, 0, 22, 22, 0, 0]


def _track(rate_hz=10.0, noise_m=1.5, seed=3, lat0=47.3, lon0=8.5, plan=(PLAN_S, PLAN_MPS)):
    t = np.arange(0.0, plan[0][-1], 1.0 / rate_hz)
    v = np.interp(t, *plan)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    radius, straight = 150.0, 600.0
    arc = np.pi / 2 * radius
    east = np.where(s < straight, s, 0.0)
    north = np.zeros_like(s)
    on_arc = (s >= straight) & (s < straight + arc)
    phi = (s[on_arc] - straight) / radius
    east[on_arc] = straight + radius * np.sin(phi)
    north[on_arc] = radius * (1 - np.cos(phi))
    after = s >= straight + arc
    east[after] = straight + radius
    north[after] = radius + (s[after] - straight - arc)
    rng = np.random.default_rng(seed)
    east = east + rng.normal(0, noise_m, t.size)
    north = north + rng.normal(0, noise_m, t.size)
    phi0 = np.radians(lat0)
    m = A * (1 - E2) / (1 - E2 * np.sin(phi0) ** 2) ** 1.5
    n = A / np.sqrt(1 - E2 * np.sin(phi0) ** 2)
    lat = lat0 + np.degrees(north / m)
    lon = lon0 + np.degrees(east / (n * np.cos(phi0)))
    return t, v, s, lat, lon


def _haversine(lat, lon, radius=6371008.8):
    p, q = np.radians(lat), np.radians(lon)
    h = np.sin(np.diff(p) / 2) ** 2 + np.cos(p[:-1]) * np.cos(p[1:]) * np.sin(np.diff(q) / 2) ** 2
    return 2 * radius * np.arcsin(np.sqrt(h))


def test_enu_distances_agree_with_haversine_on_a_noiseless_track():
    _, _, s, lat, lon = _track(noise_m=0.0)
    east, north = local_enu_m(lat, lon)
    ours = np.hypot(np.diff(east), np.diff(north)).sum()
    assert abs(ours - s[-1]) / s[-1] < 1e-4
    # the sphere is not the ellipsoid: haversine agrees to its radius error (< 0.5 %)
    assert abs(_haversine(lat, lon).sum() - ours) / ours < 5e-3


def _distance(t, speed):
    return np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])


@pytest.mark.parametrize("seed", [3, 4, 7])
def test_gps_speed_reads_zero_at_a_standstill_and_is_unbiased_while_moving(seed):
    t, v, s, lat, lon = _track(seed=seed)
    gps = gps_track_speed(t, lat, lon)
    assert np.array_equal(gps.time_s, t)
    speed = gps.speed_mps
    # the fix noise is found from the track itself, and is white
    assert abs(gps.fix_noise_m - 1.5) < 0.1
    assert max(map(abs, gps.innovation_autocorrelation)) < 0.05
    # standing (not the second after braking ends): the goal is < 0.1 m/s
    still = (t < 4.0) | (t > 111.0)
    assert np.max(speed[still]) < 0.1
    steady = (t > 30) & (t < 90)
    assert abs(np.mean(speed[steady] - v[steady])) < 0.05
    assert np.sqrt(np.mean((speed[steady] - v[steady]) ** 2)) < 0.45
    assert abs(_distance(t, speed)[-1] - s[-1]) / s[-1] < 0.005
    # summing the noisy chords instead overestimates the distance by far more than 1 %
    east, north = local_enu_m(lat, lon)
    assert np.hypot(np.diff(east), np.diff(north)).sum() > 1.05 * s[-1]


def test_gps_speed_at_1_hz_with_3_m_noise_and_a_stop_inside_the_drive():
    plan = (
        [0, 10, 30, 60, 70, 100, 110, 130, 200, 215, 240],
        [0, 0, 15, 15, 0, 0, 0, 25, 25, 0, 0],
    )
    t, _v, s, lat, lon = _track(rate_hz=1.0, noise_m=3.0, seed=11, plan=plan)
    gps = gps_track_speed(t, lat, lon)
    speed = gps.speed_mps
    assert abs(gps.fix_noise_m - 3.0) < 0.6
    stop = (t >= 73) & (t <= 98)
    assert np.max(speed[stop]) < 0.1
    assert np.all(speed[(t > 35) & (t < 55)] > 10.0)
    assert abs(np.mean(speed[(t > 140) & (t < 190)] - 25.0)) < 0.3
    assert abs(_distance(t, speed)[-1] - s[-1]) / s[-1] < 0.01


def test_the_smoother_is_the_kalman_rts_smoother_of_filterpy():
    # always moving (no zero-velocity observation): the plain constant-velocity smoother
    plan = ([0, 20, 40, 60], [8, 20, 12, 12])
    t, _, _, lat, lon = _track(seed=5, plan=plan)
    gps = gps_track_speed(t, lat, lon)
    assert not gps.still.any()
    east, north = local_enu_m(lat, lon)
    dt, q, r = 0.1, gps.accel_noise, gps.fix_noise_m**2
    smoothed = []
    for z in (east, north):
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.F = np.array([[1.0, dt], [0.0, 1.0]])
        kf.H = np.array([[1.0, 0.0]])
        kf.R = np.array([[r]])
        kf.Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        kf.x = np.array([z[0], 0.0])
        kf.P = np.diag([r, 1e8 * r])
        mean, cov, _, _ = kf.batch_filter(z)
        xs, ps, _, _ = kf.rts_smoother(mean, cov)
        smoothed.append((xs[:, 1], ps[:, 1, 1]))
    (ve, pe), (vn, pn) = smoothed
    # the variance across the direction of travel (east and north share it) removed
    reference = np.sqrt(np.maximum(ve**2 + vn**2 - (pe + pn) / 2, 0.0))
    # filterpy starts from the first fix as a measured position: the first seconds differ
    settled = t > 6.0
    assert np.max(np.abs(gps.speed_mps[settled] - reference[settled])) < 1e-3
    assert np.allclose(gps.speed_sd_mps[settled], np.sqrt(pe[settled]), rtol=1e-3)


def test_gps_gaps_are_found_with_their_length_and_bridged():
    t, _v, s, lat, lon = _track(seed=8)
    lat, lon = lat.copy(), lon.copy()
    # a tunnel on the last straight: 6 s of rows missing from the record at 22 m/s ...
    keep = ~((t > 60.0) & (t < 66.05))
    # ... and 3 s of rows with empty cells (no fix)
    lost = (t > 80.0) & (t < 83.05)
    lat[lost] = np.nan
    lon[lost] = np.nan
    gps = gps_track_speed(t[keep], lat[keep], lon[keep])
    assert [(round(g.start_s, 1), round(g.stop_s, 1), g.missing_fixes) for g in gps.gaps] == [
        (60.0, 66.1, 60),
        (80.0, 83.1, 30),
    ]
    assert abs(gps.gaps[0].chord_m - 22.0 * 6.1) < 5.0
    # the smoother puts the missing fixes back on the 10 Hz grid
    assert np.allclose(gps.time_s, t, atol=1e-9)
    inside = (t > 60.0) & (t < 66.05)
    assert np.max(np.abs(gps.speed_mps[inside] - 22.0)) < 1.0
    assert abs(_distance(t, gps.speed_mps)[-1] - s[-1]) / s[-1] < 0.005


def _gps_repository(tmp_path, noise_m=0.0, drop=None, seed=2):
    """The base drive with its speed replaced by a due-north GPS track (fixes at 10 Hz)."""
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    shutil.copytree(BASE, tmp_path / "raw" / "drives" / "tiny")
    paths = Paths.at(tmp_path)
    reference = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    speed = pd.read_csv(BASE / "speed.csv")
    t = speed["time_s"].to_numpy()
    v = speed["speed_kmh"].to_numpy() / 3.6
    s = _distance(t, v)
    rng = np.random.default_rng(seed)
    north = s + rng.normal(0.0, noise_m, t.size)
    east = rng.normal(0.0, noise_m, t.size)
    phi0 = np.radians(50.0)
    m = A * (1 - E2) / (1 - E2 * np.sin(phi0) ** 2) ** 1.5
    n = A / np.sqrt(1 - E2 * np.sin(phi0) ** 2)
    table = pd.DataFrame(
        {
            "time_s": t,
            "lat_deg": 50.0 + np.degrees(north / m),
            "lon_deg": 7.0 + np.degrees(east / (n * np.cos(phi0))),
        }
    )
    if drop is not None:
        table = table[~((t > drop[0]) & (t < drop[1]))]
    table.to_csv(paths.drive_dir("tiny") / "gps.csv", index=False, float_format="%.9f")
    meta = yaml.safe_load(paths.drive_yaml("tiny").read_text())
    meta["speed"] = {
        "file": "gps.csv",
        "time": "time_s",
        "latitude": "lat_deg",
        "longitude": "lon_deg",
    }
    paths.drive_yaml("tiny").write_text(yaml.safe_dump(meta, sort_keys=False))
    return paths, reference


def test_ingest_with_a_gps_track_instead_of_a_speed_channel(tmp_path):
    paths, reference = _gps_repository(tmp_path)
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    ours = result.signals["distance_m"].to_numpy()
    truth = reference.signals["distance_m"].to_numpy()
    assert abs(ours[-1] - truth[-1]) < 0.01 * truth[-1]
    assert np.max(np.abs(ours - truth)) < 1.0


def test_ingest_counts_a_gps_gap_and_lists_one_beyond_the_limit(tmp_path):
    # 1.5 m noise, and 3 s of fixes lost while moving at 40 km/h (rows missing)
    paths, reference = _gps_repository(tmp_path, noise_m=1.5, drop=(12.0, 15.05))
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    rows = result.quality.set_index("check")
    time = result.signals["time_s"].to_numpy()
    inside = int(((time > 12.0) & (time < 15.1)).sum())
    assert rows.loc["GPS gap bridged", "action"] == "flagged"
    assert abs(rows.loc["GPS gap bridged", "n_affected"] - inside) <= 2
    assert "longest 3.1 s" in rows.loc["GPS gap bridged", "detail"]
    assert rows.loc["GPS gap beyond limit", "action"] == "passed"
    assert rows.loc["GPS fix noise correlated", "action"] == "passed"
    assert abs(rows.loc["GPS fix noise", "value"] - 1.5) < 0.3
    # standstills read as standstills (the 0.6 m/s from 1.5 m noise hid them)
    still = reference.signals["speed_mps"].to_numpy() == 0.0
    assert np.max(result.signals["speed_mps"].to_numpy()[still]) < 0.1
    truth = reference.signals["distance_m"].to_numpy()
    assert abs(result.signals["distance_m"].to_numpy()[-1] - truth[-1]) < 0.02 * truth[-1]

    tight = ingest_drive(paths, "tiny", IngestSettings(max_gps_gap_s=2.0), plan=PLAN)
    rows = tight.quality.set_index("check")
    assert rows.loc["GPS gap bridged", "action"] == "passed"
    assert rows.loc["GPS gap beyond limit", "action"] == "flagged"
    assert rows.loc["GPS gap beyond limit", "n_affected"] == inside
    assert "12-15.1 s (3.1 s, drive distance" in rows.loc["GPS gap beyond limit", "detail"]
    (start, stop), *others = tight.gps_gaps_left_out_m
    assert not others
    distance = reference.signals["distance_m"].to_numpy()
    time = reference.signals["time_s"].to_numpy()
    assert abs(start - np.interp(12.0, time, distance)) < 2.0
    assert abs(stop - np.interp(15.1, time, distance)) < 2.0
    assert result.gps_gaps_left_out_m == ()


def test_a_long_track_fits_its_noise_on_blocks_spread_over_it():
    # 20 min at 10 Hz (more fixes than one fit block): 5 min standing, then a varying speed
    t = np.arange(0.0, 1200.0, 0.1)
    v = np.where(t < 300.0, 0.0, np.clip((t - 300.0) / 10.0, 0.0, 1.0) * (18 + 4 * np.sin(t / 40)))
    s = _distance(t, v)
    rng = np.random.default_rng(21)
    east = s + rng.normal(0.0, 2.0, t.size)
    north = rng.normal(0.0, 2.0, t.size)
    phi0 = np.radians(40.0)
    m = A * (1 - E2) / (1 - E2 * np.sin(phi0) ** 2) ** 1.5
    n = A / np.sqrt(1 - E2 * np.sin(phi0) ** 2)
    lat = 40.0 + np.degrees(north / m)
    lon = -3.7 + np.degrees(east / (n * np.cos(phi0)))
    gps = gps_track_speed(t, lat, lon)
    assert abs(gps.fix_noise_m - 2.0) < 0.1
    assert np.max(gps.speed_mps[(t > 5.0) & (t < 295.0)]) < 0.1
    moving = t > 320.0
    assert abs(np.mean(gps.speed_mps[moving] - v[moving])) < 0.05
    assert abs(_distance(t, gps.speed_mps)[-1] - s[-1]) / s[-1] < 0.003


@pytest.mark.parametrize("tau_s", [2.0, 10.0, 60.0])
def test_time_correlated_fix_noise_is_detected(tau_s):
    """Receivers' errors wander (multipath, atmosphere): a first-order Gauss-Markov error of
    1.5 m sd, which the white-noise smoother takes partly for motion. The innovations'
    autocorrelation shows it (white tracks above stay within 0.04)."""
    t = np.arange(0.0, 300.0, 0.1)
    v = np.interp(t, [0, 60, 80, 220, 240, 300], [0, 0, 20, 20, 0, 0])
    s = _distance(t, v)
    rng = np.random.default_rng(3)
    a = np.exp(-0.1 / tau_s)

    def wander():
        x = np.empty(t.size)
        x[0] = rng.normal(0.0, 1.5)
        e = rng.normal(0.0, 1.5 * np.sqrt(1 - a * a), t.size)
        for k in range(1, t.size):
            x[k] = a * x[k - 1] + e[k]
        return x

    east, north = s + wander(), wander()
    phi0 = np.radians(48.0)
    m = A * (1 - E2) / (1 - E2 * np.sin(phi0) ** 2) ** 1.5
    n = A / np.sqrt(1 - E2 * np.sin(phi0) ** 2)
    gps = gps_track_speed(
        t, 48.0 + np.degrees(north / m), 11.0 + np.degrees(east / (n * np.cos(phi0)))
    )
    assert max(map(abs, gps.innovation_autocorrelation)) > MAX_INNOVATION_CORRELATION


def test_mdf_gps_channels_in_radians_need_their_gain(tmp_path):
    paths, reference = _gps_repository(tmp_path, noise_m=1.0)
    folder = paths.drive_dir("tiny")
    fixes = pd.read_csv(folder / "gps.csv")
    mdf = MDF(version="4.10")
    t = fixes["time_s"].to_numpy()
    mdf.append(
        [
            Signal(np.radians(fixes["lat_deg"].to_numpy()), t, name="lat", unit="rad"),
            Signal(np.radians(fixes["lon_deg"].to_numpy()), t, name="lon", unit="rad"),
        ],
        comment="gps",
    )
    mdf.save(folder / "gps.mf4", overwrite=True)
    mdf.close()
    meta = yaml.safe_load(paths.drive_yaml("tiny").read_text())
    meta["speed"] = {"file": "gps.mf4", "latitude": "lat", "longitude": "lon"}
    paths.drive_yaml("tiny").write_text(yaml.safe_dump(meta, sort_keys=False))
    with pytest.raises(InputError) as caught:
        ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    assert "gps.mf4, channel lat: expected a latitude in degrees" in str(caught.value)
    assert "set speed.latitude: {name: lat, gain: 57.29577951}" in str(caught.value)
    gain = float(np.degrees(1.0))
    meta["speed"]["latitude"] = {"name": "lat", "gain": gain}
    meta["speed"]["longitude"] = {"name": "lon", "gain": gain}
    paths.drive_yaml("tiny").write_text(yaml.safe_dump(meta, sort_keys=False))
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    truth = reference.signals["distance_m"].to_numpy()
    assert abs(result.signals["distance_m"].to_numpy()[-1] - truth[-1]) < 0.02 * truth[-1]
