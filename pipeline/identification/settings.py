"""Settings of the ``identify`` stage (``params.yaml`` section ``identification``)."""

from __future__ import annotations

from dataclasses import dataclass

from pipeline.schema import STANDSTILL_SPEED_MPS


@dataclass(frozen=True)
class IdentificationSettings:
    """How the car is identified from its own drive.

    ``train_speeds_kmh``: the speed classes whose sections are used for the fit; every other
    section with a speed class is held out for validation. ``tyre_models``: the candidate
    contact models, the one of highest likelihood is kept. ``band_hz``: the frequency band of
    the fit. ``method``: ``"frequency"`` (Whittle likelihood of the road-to-load DFTs, the one
    kept) or ``"time"`` (output error of the exact time stepping, a sandwich covariance).
    ``max_correlation`` and ``max_relative_sd``: a parameter correlated beyond the first with
    another, or with a relative standard error beyond the second, is not identifiable and is
    kept at its file value. ``standstill_speed_mps``: below it the car stands (static loads);
    not a key of the section: the loader sets it from ``ingest.standstill_speed_mps``, the one
    standstill threshold of every stage.
    ``estimate_tyre_damping``: off by default: a tyre damping of 60 Ns/m changes the load's
    phase at the wheel hop by about 2 degrees, as much as a gauge's hysteresis does (the
    sample drives: +45 % with a 4 % standard error), so it is kept at the file value.
    ``min_train_s``: with less driving in the training sections no dynamic parameter is
    estimated (all reported not identifiable, the file values kept). ``jackknife_blocks``:
    the training sections are cut into about this many blocks (none shorter than
    ``min_block_s``) and each parameter's variance is the larger of the likelihood's and the
    delete-one-block jackknife's (fewer than 3 blocks, or 0: the likelihood's alone).
    ``load_gain_sd``: the relative standard uncertainty of each wheel's measured dynamic load
    gain (a gauge's hysteresis and nonlinearity under small fast load cycles: with the loads
    stage's estimated hysteresis branch 0.2-0.5 % left on the sample drives' FL and RL gauges
    and up to 0.4 % on the play-operator gauges of tests/test_loads_branch.py; 0.03-2 % on the
    mean branch), propagated into the dynamic parameters' covariance as a
    nuisance (0: none); the static loads are not affected. ``max_train_s``: at most this
    much of the training sections is fitted (shared by the speed classes, the middle of each
    section kept; 0: all of it): beyond it the intervals are set by the error floor (the
    jackknife, the gain nuisance), not by the amount of data. ``max_validation_s``: at most
    this much of the held-out sections is simulated for the validation (shared by the speed
    classes, the middle of each section kept, as ``max_train_s``; 0: all of it).
    ``road_noise``: the road heights' white noise level is chosen by the loads' likelihood and
    the fit made on the profile's Wiener estimate (errors in variables,
    :mod:`pipeline.identification.road_noise`; on by default); off: the measured heights taken
    as exact, which takes 1-1.5 % off both tyre stiffnesses on the synthetic chain (the noise
    attenuates the regressor). With the loads stage's estimated hysteresis branch, ``road_noise``
    on and ``load_gain_sd`` 0.005 the 24-drive chain has every tyre stiffness within 0.72 % and
    least coverage 0.958 (off, with the mean branch: front +1.07 % at 67 % coverage, because the
    FL gauge's +1.3-2.1 % dynamic gain had cancelled the noise's attenuation).
    """

    train_speeds_kmh: tuple[float, ...] = (40.0, 80.0)
    tyre_models: tuple[str, ...] = ("point", "line_static", "cam")
    band_hz: tuple[float, ...] = (0.5, 20.0)
    method: str = "frequency"
    max_correlation: float = 0.95
    max_relative_sd: float = 0.1
    standstill_speed_mps: float = STANDSTILL_SPEED_MPS
    smoothing_bandwidth_hz: float = 1.0
    estimate_tyre_damping: bool = False
    min_train_s: float = 30.0
    jackknife_blocks: int = 8
    min_block_s: float = 10.0
    load_gain_sd: float = 0.005
    max_train_s: float = 120.0
    max_validation_s: float = 0.0
    road_noise: bool = True
