"""The smooth stage's compute over a family of drives made outside pipeline.synth.

The drives come from ``tests/test_smoothing_generator.py`` (quarter car per corner on a random
road, load transfer on braking, its own gauge curve, noise, drift, spikes, a gap), varied in
noise (0.5-10 mV), spike size (0.05-1 V), stop (gentle, abrupt) and speed.

What the issue asks and what physics allows: at 200 Hz the load of a quarter car on a random
road has content above the noise floor up to 50-70 Hz, so no smoother can remove much of the
noise. The bound is the non-causal Wiener smoother that knows the true load spectrum
(:func:`wiener_noise_removed`): 5-7 % of the noise RMS at 0.5-2 mV, 24-35 % at 5-10 mV on these
drives. "At least 40 % removed" is therefore not reachable on them; the tests require a
positive reduction on every wheel and, where there is something to remove (>= 5 mV), at least
75 % of what the optimal smoother could.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_smoothing_generator import WHEELS, drive_metrics, make_drive, wiener_noise_removed

from pipeline.config import SmoothingSettings
from pipeline.quality import quality_frame
from pipeline.smoothing.drive import smooth_loads

FAMILY = {
    # the issue's drive: 2 mV, 0.6 V spikes, abrupt braking stop, 20 m/s
    "issue-2mV": dict(seed=1, noise_V=0.002, spike_V=0.6, stop="abrupt", v_cruise=20.0),
    "quiet-0.5mV": dict(seed=2, noise_V=0.0005, spike_V=0.05, stop="gentle", v_cruise=15.0),
    "noisy-10mV": dict(seed=3, noise_V=0.01, spike_V=1.0, stop="abrupt", v_cruise=10.0),
    "5mV-small-spikes": dict(seed=4, noise_V=0.005, spike_V=0.1, stop="gentle", v_cruise=12.0),
    # a 0.1 V spike in a 2 mV-noise channel
    "2mV-0.1V": dict(
        seed=5, noise_V=0.002, spike_V=0.1, stop="abrupt", v_cruise=12.0, cruise_s=30.0
    ),
}
QUICK = {"noisy-10mV", "2mV-0.1V"}
_CACHE: dict[str, tuple] = {}
_DRIVES: dict[str, object] = {}
#: Noise levels of the issue's family, V.
NOISE_LEVELS_V = (0.0005, 0.001, 0.002, 0.005, 0.01)


def _drive(name: str):
    if name not in _DRIVES:
        _DRIVES[name] = make_drive(**FAMILY[name])
    return _DRIVES[name]


def _run(name: str):
    if name not in _CACHE:
        drive = _drive(name)
        smoothed, rows, results = smooth_loads(drive.loads, drive.speed_mps, SmoothingSettings())
        _CACHE[name] = (
            drive,
            smoothed,
            quality_frame(rows),
            drive_metrics(drive, smoothed, results),
        )
    return _CACHE[name]


PARAMS = [pytest.param(name, marks=() if name in QUICK else pytest.mark.slow) for name in FAMILY]


@pytest.mark.parametrize("name", PARAMS)
def test_smoothed_loads_beat_the_calibrated_ones_without_changing_the_dlc(name):
    drive, _, _, metrics = _run(name)
    for wheel in WHEELS:
        m = metrics[wheel]
        assert m["rms_smoothed_N"] < m["rms_calibrated_N"], (wheel, m)
        assert m["noise_removed"] > 0.0, (wheel, m)
        if drive.noise_V >= 0.005:
            assert m["noise_removed"] >= 0.75 * m["wiener_removed"], (wheel, m)
        assert m["dlc_change"] < 0.01, (wheel, m)
        assert not m["passed_through"]


@pytest.mark.parametrize("name", PARAMS)
def test_every_big_spike_flagged_and_no_false_flags(name):
    drive, _, quality, metrics = _run(name)
    assert drive.spike_V >= 20 * drive.noise_V  # every spike in the family is >= 20 sd
    for wheel in WHEELS:
        m = metrics[wheel]
        assert m["spikes_caught"] == m["spikes_big"] == len(drive.spikes[wheel]), (wheel, m)
        # at most one false flag per 10 km: none on drives of 1-2.5 km
        assert m["spikes_false"] == 0, (wheel, m)
        rows = quality[(quality["check"] == "spike") & (quality["column"] == f"{wheel}_load_N")]
        assert sorted(rows["n_affected"]) == [1] * len(drive.spikes[wheel])
        # each row carries the spike's size (the load minus the model's interpolation): the
        # injected voltage through the gauge slope, give or take the interpolation error
        size_N = drive.spike_V / (1.0 / 1400.0)
        sizes = rows["value"].to_numpy()
        injected = (drive.loads[f"{wheel}_load_N"] - drive.clean[f"{wheel}_load_N"]).to_numpy()
        assert np.all(np.sign(sizes) == np.sign(injected[drive.spikes[wheel]]))
        assert np.all((np.abs(sizes) > 0.5 * size_N) & (np.abs(sizes) < 2.0 * size_N)), sizes


@pytest.mark.parametrize("name", PARAMS)
def test_noise_estimate_within_20_percent_and_reported_twice(name):
    _, _, quality, metrics = _run(name)
    for wheel in WHEELS:
        assert abs(metrics[wheel]["noise_error"]) < 0.2, (wheel, metrics[wheel])
        rows = quality[quality["column"] == f"{wheel}_load_N"].set_index("check")["value"]
        assert rows["measurement noise sd"] == pytest.approx(rows["noise sd (standstill)"])
        assert np.isfinite(rows["noise sd (moving)"])
        disagree = "warning: noise estimates disagree" in rows.index
        ratio = rows["noise sd (moving)"] / rows["noise sd (standstill)"]
        assert disagree == (max(ratio, 1 / ratio) > 2.0)


@pytest.mark.parametrize("name", PARAMS)
def test_model_choice_and_parameters_in_the_quality_table(name):
    _, _, quality, _ = _run(name)
    for wheel in WHEELS:
        rows = quality[quality["column"] == f"{wheel}_load_N"]
        bic = rows[rows["check"] == "model bic"]
        assert len(bic) == 3
        chosen = bic[bic["detail"].str.endswith("; chosen")]
        assert len(chosen) == 1 and chosen["value"].iloc[0] == bic["value"].min()
        # the wheel-hop model wins on a vibrating wheel (the generator's cars: body 1.1-1.3 Hz,
        # wheel hop 11-12 Hz; the fitted hop sits higher, 15-17 Hz, as it also carries the
        # road's direct f^-2 tail)
        assert chosen["detail"].iloc[0].startswith("resonant")
        params = rows[rows["check"].str.startswith("model parameter")].set_index("check")
        # the body resonance is weakly identified next to the level's random walk (fitted
        # 0.48-1.4 Hz); the wheel hop is not
        hop = params.loc["model parameter hop_frequency_Hz", "value"]
        assert 8.0 < hop < 25.0


# slow alone (five drives made, ~13 s of CPU); after the other tests here the drives are cached
@pytest.mark.slow
def test_the_issues_40_percent_is_above_the_wiener_bound():
    """The optimal smoother that knows the true load and noise spectra (non-causal Wiener,
    :func:`wiener_noise_removed`) removes less than 40 % of the noise RMS while moving on
    every drive of the family, at every noise level of the issue (0.5-10 mV) and on every
    wheel: "at least 40 % removed" is not reachable by any smoother on these drives."""
    bound = {}
    for name in FAMILY:
        drive = _drive(name)
        moving = drive.speed_mps > 1.0
        slope_N_per_V = drive.noise_sd_N / drive.noise_V
        for noise_V in NOISE_LEVELS_V:
            bound[name, noise_V] = [
                wiener_noise_removed(drive.truth_N[:, k], noise_V * slope_N_per_V[k], moving)
                for k in range(len(WHEELS))
            ]
    values = np.array(list(bound.values()))
    assert np.all(values > 0.0)
    assert values.max() < 0.40, max(bound.items(), key=lambda item: max(item[1]))
    # more noise, more to remove: the bound grows with the noise on every drive and wheel
    for name in FAMILY:
        curve = np.array([bound[name, noise_V] for noise_V in NOISE_LEVELS_V])
        assert np.all(np.diff(curve, axis=0) > 0.0), (name, curve)
