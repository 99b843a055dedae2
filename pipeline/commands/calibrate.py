"""``calibrate``: fit, show and refit strain-gauge calibrations.

- ``calibrate fit [--gauge G ...]``: fit all gauges (the DVC stage) or the ones named.
- ``calibrate fit --data FILE [--json]``: fit one session file and print it; records nothing.
- ``calibrate show GAUGE [--json]``: the recorded fits of a gauge.
- ``calibrate refit GAUGE --data FILE [--date D] [--force]``: validate the session, store it as
  ``raw/calibration/<gauge>/<date>.csv`` and refit that gauge.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.calibration.settings import CalibrationSettings
from pipeline.errors import InputError, did_you_mean
from pipeline.io.atomic import write_bytes
from pipeline.paths import Paths, check_id

if TYPE_CHECKING:
    from pipeline.calibration.fit import CalibrationFit


def add_parser(subparsers: Any) -> None:
    """Add the ``calibrate`` command with its ``fit``, ``show`` and ``refit`` actions."""
    parser = subparsers.add_parser(
        "calibrate",
        help="fit, show or refit strain-gauge calibrations",
        description="Fit the gauge calibrations (voltage as a polynomial in the known load, "
        "model chosen by an information criterion), show them, or record a new session.",
    )
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    fit = actions.add_parser("fit", help="fit all gauges, the named ones, or one session file")
    fit.add_argument(
        "--gauge",
        action="append",
        default=None,
        metavar="G",
        help="only this gauge, a folder of raw/calibration (repeat for more)",
    )
    fit.add_argument(
        "--data",
        type=Path,
        default=None,
        metavar="FILE",
        help="fit this session CSV and print the result; records nothing",
    )
    fit.add_argument("--json", action="store_true", help="print the fits as JSON")
    show = actions.add_parser("show", help="show the recorded fits of a gauge")
    show.add_argument("gauge", metavar="GAUGE", help="gauge id: a folder of raw/calibration")
    show.add_argument("--json", action="store_true", help="print the fits as JSON")
    refit = actions.add_parser("refit", help="record a new session of a gauge and refit it")
    refit.add_argument(
        "gauge", metavar="GAUGE", help="gauge id: a folder of raw/calibration (see --new)"
    )
    refit.add_argument(
        "--data",
        type=Path,
        required=True,
        metavar="FILE",
        help="the session CSV (load_kg or load_N, voltage_V, direction, cycle)",
    )
    refit.add_argument(
        "--date",
        default=None,
        metavar="D",
        help="session date YYYY-MM-DD (default: today); valid from then on",
    )
    refit.add_argument(
        "--force", action="store_true", help="replace the session of that date if there is one"
    )
    refit.add_argument(
        "--new",
        action="store_true",
        help="the gauge is new: start raw/calibration/GAUGE (else an unknown gauge is refused)",
    )
    refit.add_argument("--json", action="store_true", help="print the gauge's fits as JSON")
    parser.set_defaults(func=run)


def _settings(paths: Paths) -> CalibrationSettings:
    """Settings from params.yaml section ``calibration`` (defaults when there is no file)."""
    if not paths.params.is_file():
        return CalibrationSettings()
    from pipeline.config import build_section
    from pipeline.io.yaml import read_yaml

    data = read_yaml(paths.params)
    section = data.get("calibration") if isinstance(data, dict) else None
    return build_section(CalibrationSettings, section, str(paths.params), "calibration")


def _known_gauge(paths: Paths, gauge_id: str, option: str, refit: bool = False) -> str:
    """``gauge_id`` if it is a folder of raw/calibration, else a user error with the nearest."""
    check_id(gauge_id, option)
    known = paths.gauge_ids()
    if gauge_id not in known:
        hint = did_you_mean(gauge_id, known)
        if refit:
            hint = f"{hint} (or --new to start a new gauge)" if hint else "--new for a new gauge"
        raise InputError(option, "", f"a gauge of {paths.raw_calibration}", repr(gauge_id), hint)
    return gauge_id


def _print(payload: Any, as_json: bool, lines: list[str]) -> None:
    if as_json:
        print(json.dumps(payload, indent=2, sort_keys=True, allow_nan=False))
    else:
        print("\n".join(lines))


def _describe(fit: CalibrationFit) -> str:
    terms = " + ".join(f"{c:.6g}*F^{k}" for k, c in enumerate(fit.coefficients))
    hyst = f", hysteresis {fit.hysteresis_V * 1000:.1f} mV" if fit.hysteresis else ""
    text = (
        f"{fit.gauge_id or '-'} {fit.session_date or ''}: {fit.model}{hyst}; V = {terms}; "
        f"R^2 {fit.r_squared:.6f}, residual sd {fit.residual_sd_V * 1000:.2f} mV, "
        f"linearity {fit.linearity_pct_fs:.2f} % FS"
    )
    for warning in fit.warnings:
        text += f"\n  warning: {warning}"
    return text


def run(args: argparse.Namespace) -> int:
    """Run one ``calibrate`` action; returns the exit code."""
    from pipeline.calibration.fit import fit_session
    from pipeline.io.calibration import (
        SESSION_ROW_OFFSET,
        check_session_date,
        read_gauge_fits,
        read_session,
    )
    from pipeline.stages import calibrate as stage

    paths = Paths.at(getattr(args, "root", None) or Path.cwd())
    if args.action == "fit" and args.data is not None:
        frame = read_session(args.data)
        try:
            date = dt.date.fromisoformat(args.data.stem)
        except ValueError:
            date = None
        fit = fit_session(
            frame,
            source=str(args.data),
            settings=_settings(paths),
            session_date=date,
            row_offset=SESSION_ROW_OFFSET,
        )
        _print(fit.summary(), args.json, [_describe(fit)])
        return 0
    if args.action == "fit":
        for gauge_id in args.gauge or ():
            _known_gauge(paths, gauge_id, "--gauge")
        fits = stage.run(paths, _settings(paths), gauges=args.gauge)
        shown = {g: f for g, f in fits.items() if args.gauge is None or g in args.gauge}
        payload = {g: [f.summary() for f in fs] for g, fs in shown.items()}
        _print(payload, args.json, [_describe(f) for fs in shown.values() for f in fs])
        return 0
    if args.action == "show" or not args.new:
        gauge_id = _known_gauge(paths, args.gauge, "GAUGE", refit=args.action == "refit")
    else:
        gauge_id = check_id(args.gauge, "GAUGE")
    if args.action == "show":
        fits = read_gauge_fits(paths.calibration_json(gauge_id))
        _print([f.summary() for f in fits], args.json, [_describe(f) for f in fits])
        return 0
    # refit
    if args.date is None:
        date = dt.date.today()
    else:
        try:
            date = dt.date.fromisoformat(args.date)
        except ValueError:
            raise InputError("--date", "", "a date YYYY-MM-DD", repr(args.date)) from None
    check_session_date(date, f"--date {date.isoformat()}")
    settings = _settings(paths)
    frame = read_session(args.data)
    fit_session(
        frame,
        source=str(args.data),
        settings=settings,
        gauge_id=gauge_id,
        session_date=date,
        row_offset=SESSION_ROW_OFFSET,
    )  # the session must be usable before it is recorded
    target = paths.calibration_session(gauge_id, date.isoformat())
    if target.exists() and not args.force:
        raise InputError(
            str(target),
            "",
            "no session of that date yet (use --force to replace)",
            "an existing session",
        )
    write_bytes(target, Path(args.data).read_bytes())
    fits = stage.run(paths, settings, gauges=[gauge_id])[gauge_id]
    latest = fits[-1] if fits else None
    _print(
        [f.summary() for f in fits],
        args.json,
        [f"stored {target}", *([_describe(latest)] if latest else [])],
    )
    return 0
