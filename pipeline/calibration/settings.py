"""Settings of the calibration fit (params.yaml section ``calibration``)."""

from __future__ import annotations

from dataclasses import dataclass

from pipeline.errors import InputError

CRITERIA: tuple[str, ...] = ("bic", "aic", "cv")


@dataclass(frozen=True)
class CalibrationSettings:
    """Tunables of the calibration fit; the lead's ``config.py`` builds it by field names.

    Parameters
    ----------
    criterion : {"bic", "aic", "cv"}
        Model choice: Bayesian or Akaike information criterion of the OLS fit, or
        leave-one-cycle-out cross-validation (mean squared prediction error of the held-out
        cycle; falls back to BIC for a single-cycle session).
    max_order : int
        Highest polynomial order tried (1 to 3).
    hysteresis : bool
        Whether candidate models with a hysteresis (direction) term are tried.
    full_scale_N : float or None
        Full-scale load for the % FS figures, in N; None means the largest calibration load
        of the session.
    saturation_V : float
        Converter limit in V; readings with ``|V| >= saturation_V - saturation_margin_V`` are
        treated as saturated.
    saturation_margin_V : float
        Margin below the converter limit, in V.
    confidence : float
        Coverage of the prediction bands drawn in reports (0-1).
    """

    criterion: str = "bic"
    max_order: int = 3
    hysteresis: bool = True
    full_scale_N: float | None = None
    saturation_V: float = 10.0
    saturation_margin_V: float = 1e-3
    confidence: float = 0.95

    def __post_init__(self) -> None:
        checks = (
            ("criterion", self.criterion in CRITERIA, f"one of {', '.join(CRITERIA)}"),
            ("max_order", self.max_order in (1, 2, 3), "1, 2 or 3"),
            (
                "full_scale_N",
                self.full_scale_N is None or float(self.full_scale_N) > 0,
                "a positive load in N or null",
            ),
            ("saturation_V", float(self.saturation_V) > 0, "a positive voltage"),
            ("confidence", 0 < float(self.confidence) < 1, "a number between 0 and 1"),
        )
        for name, ok, expected in checks:
            if not ok:
                raise InputError(
                    "params.yaml", f"calibration.{name}", expected, repr(getattr(self, name))
                )


BRANCHES: tuple[str, ...] = ("estimated", "mean")


@dataclass(frozen=True)
class LoadsSettings:
    """Tunables of the loads stage (params.yaml section ``loads``).

    Parameters
    ----------
    branch : {"estimated", "mean"}
        How a gauge with hysteresis is inverted on drive data: on the branch estimated from
        the load's direction (:mod:`pipeline.calibration.branch`), or on the mean branch with
        the half gap as uncertainty everywhere (the behaviour before 2026-12-16).
    branch_window_s : float
        Length of the straight-line fit of the load rate for the branch, s.
    branch_dead_band_sd : float
        Dead band on that rate, in units of its noise sd.
    remove_stop_warp : bool
        Take the diagonal warp (+, -, -, + on FL, FR, RL, RR) of the four wheels' change
        between the first and last standstill for what it is, a change of the ground under
        the car, and not for zero drift (:func:`pipeline.calibration.wheel_loads.stop_warp`).
    """

    branch: str = "estimated"
    branch_window_s: float = 0.02
    branch_dead_band_sd: float = 5.0
    remove_stop_warp: bool = True

    def __post_init__(self) -> None:
        checks = (
            ("branch", self.branch in BRANCHES, f"one of {', '.join(BRANCHES)}"),
            ("branch_window_s", float(self.branch_window_s) > 0, "a positive time in s"),
            ("branch_dead_band_sd", float(self.branch_dead_band_sd) > 0, "a positive number"),
        )
        for name, ok, expected in checks:
            if not ok:
                raise InputError(
                    "params.yaml", f"loads.{name}", expected, repr(getattr(self, name))
                )
