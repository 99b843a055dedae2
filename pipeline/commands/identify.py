"""``identify --drive ID [--json]``: the car identified from one drive's own data."""

from __future__ import annotations

import argparse
import json


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="identify the vehicle parameters from one drive (with uncertainty)",
        description=(
            "Static wheel loads, mass and CG from the standstills; suspension, tyre and body "
            "parameters from the loads over the aligned profile (Whittle likelihood of the "
            "7-DOF road-to-load response), validated on the held-out sections. Writes "
            "processed/identification/<ID>.json and .yaml (a vehicle file). Needs the "
            "segment stage's outputs."
        ),
    )
    parser.add_argument("--drive", required=True, help="drive id")
    parser.add_argument("--json", action="store_true", help="print the JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pipeline.config import load_config
    from pipeline.errors import InputError
    from pipeline.io.atomic import _json_safe
    from pipeline.paths import Paths, check_id
    from pipeline.stages import identify as stage

    paths = Paths.at(args.root)
    config = load_config(paths.params)
    drive_id = check_id(args.drive, "--drive")
    for table in ("smoothed", "sections", "alignment", "profile", "signals"):
        if not paths.table(table, drive_id).is_file():
            raise InputError(
                "--drive",
                "",
                f"processed/{table} of {drive_id} (run the stages up to segment first: "
                "python -m pipeline run --drive ID, or dvc repro)",
                "none",
            )
    stage.run_drive(config, paths, drive_id)
    if args.json:
        payload = json.loads(paths.identification_json(drive_id).read_text(encoding="utf-8"))
        print(json.dumps(_json_safe(payload), indent=2, sort_keys=True))
    else:
        payload = json.loads(paths.identification_json(drive_id).read_text(encoding="utf-8"))
        print(summary_text(payload))
    return 0


def summary_text(payload: dict) -> str:
    """A few lines for people: tyre model, each parameter with its interval, validation."""
    if payload.get("identified") is False:  # a drive without road input
        return f"drive {payload['drive_id']}: {payload['reason']}"
    lines = [f"drive {payload['drive_id']}: tyre model {payload['tyre_model']}"]

    def leaf(name, e):
        if e["identifiable"]:
            lo, hi = e["interval_95"]
            return (
                f"  {name:40s} {e['value']:12.5g}  95 % [{lo:.5g}, {hi:.5g}]"
                f"  file {e['nominal']:.5g}"
            )
        return f"  {name:40s} {e['value']:12.5g}  not identifiable ({e['reason']})"

    vehicle = payload["vehicle"]
    for name, e in vehicle.items():
        if name != "axles":
            lines.append(leaf(name, e))
    for axle, leaves in vehicle["axles"].items():
        for name, e in leaves.items():
            lines.append(leaf(f"{axle}.{name}", e))
    v = payload["validation"]
    if v["sections"]:
        lines.append(
            f"held-out sections {v['sections']}: DLC error identified "
            f"{v['dlc_relative_error']['identified']:.3f} vs file "
            f"{v['dlc_relative_error']['nominal']:.3f}; "
            f"nRMSE {v['nrmse']['identified']:.3f} vs {v['nrmse']['nominal']:.3f}"
        )
    return "\n".join(lines)
