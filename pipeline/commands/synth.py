"""``synth``: write synthetic drives with known truth in the raw format.

``synth sample`` rewrites the bundled sample set (calibration sessions of the sample gauges and
the two sample drives). ``synth drive ID`` writes one drive with the given road class, seed and
options, e.g. for benchmarks and fleets, and adds it to the drives of ``params.yaml`` (so that
``run --drive ID`` and ``dvc repro`` analyse it; ``--no-register``: not).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json

from pipeline.errors import InputError, did_you_mean
from pipeline.io.raw_writer import write_calibration_session, write_raw_drive
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths, check_id
from pipeline.synth.drive import DriveSpec, sample_calibration_sessions, synthesize_drive

#: The bundled sample drives (``synth sample``).
SAMPLE_SPECS: tuple[DriveSpec, ...] = (
    DriveSpec(
        drive_id="sample-expressway-b",
        road_class="B",
        seed=11,
        road_name="Expressway test stretch (ISO 8608 class B), profiler survey",
        road_source="survey",
        survey_offset_m=37.5,
        n_dropouts=3,
        n_spikes=6,
        strain_format="csv",
    ),
    DriveSpec(
        drive_id="sample-rural-c",
        road_class="C",
        seed=22,
        date=dt.date(2026, 12, 3),
        road_name="Rural road (ISO 8608 class C), height sensors on the car",
        road_source="onboard",
        n_dropouts=2,
        n_spikes=4,
        strain_format="parquet",
    ),
)


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "synth",
        help="write synthetic drives (known truth) for tests, demos and benchmarks",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="synth_command", metavar="WHAT")
    sub.required = True
    sample = sub.add_parser(
        "sample", help="rewrite the bundled sample drives and calibration sessions in raw/"
    )
    sample.set_defaults(func=run_sample)
    drive = sub.add_parser(
        "drive", help="one synthetic drive into raw/drives/ID, added to the drives of params.yaml"
    )
    drive.add_argument("drive_id", metavar="ID", help="drive id: the folder raw/drives/ID")
    drive.add_argument(
        "--road-class",
        default="B",
        choices=list("ABCDEFGH"),
        help="ISO 8608 road class of the synthetic road (default B)",
    )
    drive.add_argument(
        "--seed", type=int, default=0, help="random seed: the same seed, the same drive"
    )
    drive.add_argument("--date", default="2026-12-01", help="drive date YYYY-MM-DD")
    drive.add_argument(
        "--road-source",
        default="survey",
        choices=["survey", "onboard"],
        help="survey: a profiler survey on its own distance axis; onboard: heights from "
        "sensors on the car, on the time axis (default survey)",
    )
    drive.add_argument(
        "--survey-offset-m",
        type=float,
        default=0.0,
        metavar="M",
        help="distance in m by which the survey starts before the drive (default 0)",
    )
    drive.add_argument(
        "--length-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="multiply the 2000 m section length (default 1)",
    )
    drive.add_argument(
        "--strain-rate-hz",
        type=float,
        default=200.0,
        metavar="HZ",
        help="sample rate of the gauge voltages in Hz (default 200)",
    )
    drive.add_argument(
        "--vehicle",
        default="sample-sedan",
        metavar="V",
        help="vehicle id: raw/vehicles/V.yaml (default sample-sedan)",
    )
    drive.add_argument(
        "--no-register",
        action="store_true",
        help="do not add the drive to the drives of params.yaml",
    )
    drive.add_argument("--json", action="store_true", help="print what was written as JSON")
    drive.set_defaults(func=run_drive)


def run_sample(args: argparse.Namespace) -> int:
    paths = Paths.at(args.root)
    for gauge_id, by_date in sample_calibration_sessions().items():
        for date, session in by_date.items():
            write_calibration_session(paths, gauge_id, date, session)
    for spec in SAMPLE_SPECS:
        vehicle = read_vehicle(paths, spec.vehicle_id)
        write_raw_drive(paths, synthesize_drive(spec, vehicle))
        print(f"wrote {paths.drive_dir(spec.drive_id)}")
    return 0


def run_drive(args: argparse.Namespace) -> int:
    paths = Paths.at(args.root)
    try:
        date = dt.date.fromisoformat(args.date)
    except ValueError:
        raise InputError("--date", "", "a date YYYY-MM-DD", repr(args.date)) from None
    if not args.length_scale > 0:
        raise InputError("--length-scale", "", "a positive number", repr(args.length_scale))
    spec = DriveSpec(
        drive_id=check_id(args.drive_id, "drive id"),
        road_class=args.road_class,
        seed=args.seed,
        date=date,
        road_source=args.road_source,
        survey_offset_m=args.survey_offset_m,
        section_length_m=2000.0 * args.length_scale,
        strain_rate_hz=args.strain_rate_hz,
        vehicle_id=args.vehicle,
    )
    check_id(args.vehicle, "--vehicle")
    if args.vehicle not in paths.vehicle_ids():
        raise InputError(
            "--vehicle",
            "",
            f"a vehicle file in {paths.raw_vehicles}",
            repr(args.vehicle),
            did_you_mean(args.vehicle, paths.vehicle_ids()),
        )
    vehicle = read_vehicle(paths, spec.vehicle_id)
    drive = synthesize_drive(spec, vehicle)
    write_raw_drive(paths, drive)
    registered = False
    if not args.no_register and paths.params.is_file():
        from pipeline.commands._drives import add_to_params

        registered = add_to_params(paths, spec.drive_id)
    summary = {
        "drive_id": spec.drive_id,
        "folder": str(paths.drive_dir(spec.drive_id)),
        "n_strain_samples": len(drive.strain),
        "duration_s": float(drive.truth.time_s[-1]),
        "distance_m": float(drive.truth.distance_m[-1]),
        "added_to_params": registered,
    }
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        print(f"wrote {summary['folder']}")
        if registered:
            print(f"added {spec.drive_id} to the drives of {paths.params}")
    return 0
