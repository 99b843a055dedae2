"""GPS latitude/longitude as the speed source.

The track is generated here, independently of pipeline.synth: a drive in local metres (a
straight, a 150 m radius curve, a straight, with acceleration and braking), turned into
latitude/longitude by the local radii of curvature of the WGS84 ellipsoid (meridian M and
prime vertical N, a first-order map, not the ECEF/ENU transform the pipeline uses), with
1.5 m white fix noise. The truth is the path length in metres; haversine on the same fixes is
the cross-check."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from pipeline.config import IngestSettings, load_config
from pipeline.ingestion.drive import ingest_drive
from pipeline.ingestion.preprocess import gps_speed, local_enu_m
from pipeline.paths import Paths
from pipeline.stages.ingest import speed_plan

ROOT = Path(__file__).resolve().parents[1]
#: The shipped params.yaml's speed plan (the test repositories copy it).
PLAN = speed_plan(load_config(ROOT / "params.yaml"))
BASE = ROOT / "tests" / "bad_inputs" / "base"
A, E2 = 6378137.0, 6.69437999014e-3


def _track(rate_hz=10.0, noise_m=1.5, seed=3, lat0=47.3, lon0=8.5):
    t = np.arange(0.0, 120.0, 1.0 / rate_hz)
    # speed: 0 for 5 s, up to 22 m/s by 25 s, steady, braking to 0 at 110 s
    v = np.interp(t, [0, 5, 25, 95, 110, 120], [0, 0, 22, 22, 0, 0])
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


def test_gps_speed_gives_distance_and_speed_of_a_noisy_track():
    t, v, s, lat, lon = _track()
    speed = gps_speed(t, lat, lon, smoothing_s=3.0)
    distance = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    assert abs(distance[-1] - s[-1]) / s[-1] < 0.01
    steady = (t > 30) & (t < 90)
    assert np.sqrt(np.mean((speed[steady] - v[steady]) ** 2)) < 0.5
    # summing the noisy chords instead overestimates the distance by far more than 1 %
    east, north = local_enu_m(lat, lon)
    chords = np.hypot(np.diff(east), np.diff(north)).sum()
    assert chords > 1.05 * s[-1]


def test_ingest_with_a_gps_track_instead_of_a_speed_channel(tmp_path):
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    shutil.copytree(ROOT / "raw" / "vehicles", tmp_path / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", tmp_path / "raw" / "calibration")
    shutil.copytree(BASE, tmp_path / "raw" / "drives" / "tiny")
    paths = Paths.at(tmp_path)
    reference = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    # the base drive's speed integrated to a straight due-north track, as noiseless fixes
    speed = pd.read_csv(BASE / "speed.csv")
    t = speed["time_s"].to_numpy()
    v = speed["speed_kmh"].to_numpy() / 3.6
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    phi0 = np.radians(50.0)
    m = A * (1 - E2) / (1 - E2 * np.sin(phi0) ** 2) ** 1.5
    pd.DataFrame({"time_s": t, "lat_deg": 50.0 + np.degrees(s / m), "lon_deg": 7.0}).to_csv(
        paths.drive_dir("tiny") / "gps.csv", index=False, float_format="%.9f"
    )
    meta = yaml.safe_load(paths.drive_yaml("tiny").read_text())
    meta["speed"] = {
        "file": "gps.csv",
        "time": "time_s",
        "latitude": "lat_deg",
        "longitude": "lon_deg",
        "smoothing_s": 1.0,
    }
    paths.drive_yaml("tiny").write_text(yaml.safe_dump(meta, sort_keys=False))
    result = ingest_drive(paths, "tiny", IngestSettings(), plan=PLAN)
    ours = result.signals["distance_m"].to_numpy()
    truth = reference.signals["distance_m"].to_numpy()
    assert abs(ours[-1] - truth[-1]) < 0.01 * truth[-1]
    assert np.max(np.abs(ours - truth)) < 1.0
