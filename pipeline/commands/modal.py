"""``modal --vehicle FILE [--json]``: natural frequencies and damping ratios of the models."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.errors import InputError

if TYPE_CHECKING:
    from pipeline.vehicle.parameters import VehicleParameters


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "modal",
        help="natural frequencies and damping ratios of the vehicle models",
        description=(
            "Modal analysis (all wheels in contact) of the 7-DOF full car and of the front and "
            "rear quarter cars of a vehicle parameter file; modes sorted by frequency."
        ),
    )
    parser.add_argument(
        "--vehicle",
        required=True,
        metavar="FILE",
        help="vehicle parameter YAML file, e.g. raw/vehicles/sample-sedan.yaml",
    )
    parser.add_argument("--json", action="store_true", help="print the modes as JSON")
    parser.add_argument(
        "--frf-png",
        metavar="FILE",
        help="also write the front and rear quarter-car frequency responses with and without "
        "tyre damping (body, wheel, tyre force) as a PNG figure",
    )
    parser.set_defaults(func=run)


def _nearest_file(file: Path) -> str:
    """The YAML files nearest to a missing ``file`` in its folder (or in raw/vehicles)."""
    from pipeline.errors import did_you_mean

    folder = file.parent if file.parent.is_dir() else Path("raw/vehicles")
    if not folder.is_dir() or file.exists():
        return ""
    names = [str(folder / p.name) for p in folder.iterdir() if p.suffix in (".yaml", ".yml")]
    return did_you_mean(str(folder / file.name), names)


def read_vehicle(path: str) -> VehicleParameters:
    """Read and validate a vehicle YAML file; InputError for a missing or bad file."""
    import yaml

    from pipeline.vehicle.parameters import VehicleParameters

    file = Path(path)
    try:
        text = file.read_text()
    except OSError as error:
        found = error.strerror or "unreadable"
        raise InputError(path, "", "a readable vehicle file", found, _nearest_file(file)) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        raise InputError(path, where, "valid YAML", "a syntax error") from None
    return VehicleParameters.from_mapping(data, path)


def modal_summary(vehicle: VehicleParameters) -> dict:
    """JSON-able modal summary of the full car and the front and rear quarter cars."""
    from pipeline.vehicle.full_car import full_car_model
    from pipeline.vehicle.modal import modal_analysis
    from pipeline.vehicle.parameters import AXLES
    from pipeline.vehicle.quarter_car import QuarterCarParameters, quarter_car_model

    return {
        "vehicle_id": vehicle.vehicle_id,
        "full_car": modal_analysis(full_car_model(vehicle)).to_dict(),
        "quarter_car": {
            axle: modal_analysis(
                quarter_car_model(QuarterCarParameters.from_vehicle(vehicle, axle))
            ).to_dict()
            for axle in AXLES
        },
    }


def write_frf_png(vehicle: VehicleParameters, path: str) -> None:
    """Fig. 9 of the tyre-smoothing paper for this vehicle: FRFs with and without ct."""
    import numpy as np

    from pipeline.io.atomic import write_bytes
    from pipeline.report.figures import png_bytes
    from pipeline.report.vehicle import tyre_damping_figure
    from pipeline.vehicle.modal import tyre_damping_comparison
    from pipeline.vehicle.parameters import AXLES
    from pipeline.vehicle.quarter_car import QuarterCarParameters

    frequency = np.logspace(-1, 2, 400)
    responses = {}
    for axle in AXLES:
        corner = QuarterCarParameters.from_vehicle(vehicle, axle)
        for key, response in tyre_damping_comparison(corner, frequency).items():
            responses[f"{axle}, {key}"] = response
    figure = tyre_damping_figure(responses, f"Quarter cars of {vehicle.vehicle_id}")
    write_bytes(path, png_bytes(figure))


def run(args: argparse.Namespace) -> int:
    from pipeline.vehicle.parameters import AXLES

    vehicle = read_vehicle(args.vehicle)
    summary = modal_summary(vehicle)
    if args.frf_png:
        write_frf_png(vehicle, args.frf_png)
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
        return 0
    print(f"vehicle {summary['vehicle_id']}")
    blocks = [("full car", summary["full_car"])] + [
        (f"quarter car {axle}", summary["quarter_car"][axle]) for axle in AXLES
    ]
    for title, block in blocks:
        print(f"{title}:")
        for f, z in zip(block["natural_frequencies_hz"], block["damping_ratios"], strict=True):
            print(f"  {f:8.4f} Hz   damping ratio {z:.4f}")
    return 0
