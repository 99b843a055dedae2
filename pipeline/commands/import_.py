"""``import FILE [FILE ...] --drive ID``: list the channels of raw files and register a drive.

Each file's channels are listed (group, name, unit, rate, samples); the files are copied into
``raw/drives/<ID>/``, a ``drive.yaml`` skeleton is written with every mapping that could be
guessed from channel names and units, and the drive is added to ``params.yaml``. The guessed
keys are listed under ``guessed:`` in drive.yaml; ``validate`` refuses the drive until each has
been checked and deleted from that list (and every ``FILL-IN`` replaced).
"""

from __future__ import annotations

import argparse
import datetime as dt
import re
import shutil
from pathlib import Path

import yaml

from pipeline.errors import InputError
from pipeline.paths import Paths, check_id

FILL_IN = "FILL-IN"

_WHEEL_TOKENS: dict[str, tuple[str, ...]] = {
    "FL": ("fl", "lf", "vl", "frontleft", "leftfront"),
    "FR": ("fr", "rf", "vr", "frontright", "rightfront"),
    "RL": ("rl", "lr", "hl", "rearleft", "leftrear"),
    "RR": ("rr", "hr", "rearright", "rightrear"),
}
_SPEED = re.compile(r"speed|velocity|vehspd|geschw|^v$|^v_", re.IGNORECASE)
_LAT = re.compile(r"(^|[^a-z])(lat|latitude)([^a-z]|$)", re.IGNORECASE)
_LON = re.compile(r"(^|[^a-z])(lon|lng|long|longitude)([^a-z]|$)", re.IGNORECASE)
_DISTANCE = re.compile(r"distance|chainage|dist|station|^s$|^x$", re.IGNORECASE)
_LEFT = re.compile(r"left|links|(^|_)l($|_)", re.IGNORECASE)
_RIGHT = re.compile(r"right|rechts|(^|_)r($|_)", re.IGNORECASE)


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "import",
        help="list the channels of raw files and register them as a drive",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("files", nargs="+", help="CSV, Parquet, MDF (.mf4/.mdf/.dat) or TDMS")
    parser.add_argument("--drive", required=True, help="the new drive's id (folder name)")
    parser.add_argument("--vehicle", help="vehicle id (raw/vehicles/<V>.yaml)")
    parser.add_argument("--date", help="drive date YYYY-MM-DD (selects the calibrations)")
    parser.add_argument("--list", action="store_true", help="only list the channels; write nothing")
    parser.set_defaults(func=run)


def _tokens(name: str) -> tuple[set[str], str]:
    text = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    return set(text.split("_")), text.replace("_", "")


def wheel_of(name: str) -> str | None:
    """The wheel a channel name points to (``FL_V``, ``strain_front_left``), or None."""
    tokens, compact = _tokens(name.split("/")[-1])
    for wheel, patterns in _WHEEL_TOKENS.items():
        if any(p in tokens for p in patterns if len(p) == 2):
            return wheel
        if any(p in compact for p in patterns if len(p) > 2):
            return wheel
    return None


def _canonical(unit: str) -> str | None:
    from pipeline.io.sources import canonical_unit

    return canonical_unit(unit)


def _source_common(inv, channel) -> dict:
    """file, time, time_unit (and csv options) of a source read from ``inv``."""
    out: dict = {"file": inv.path.name}
    if inv.format in ("csv", "parquet"):
        out["time"] = inv.time_column
        unit = _time_unit(inv)
        if getattr(inv, "time_format", "number") == "iso8601":
            out["time_format"] = "iso8601"  # text timestamps; a zoneless one is taken as UTC
        elif unit != "s":
            out["time_unit"] = unit
    elif inv.format == "tdms" and channel is not None and channel.time:
        out["time"] = channel.time
    if inv.csv is not None:
        options = {}
        defaults = {"delimiter": ",", "decimal": ".", "header_line": 1, "encoding": "utf-8"}
        for key in ("delimiter", "decimal", "header_line", "units_line", "comment", "encoding"):
            value = getattr(inv.csv, key)
            if value is not None and defaults.get(key) != value:
                options[key] = value
        if options:
            out["csv"] = options
    return out


def _time_unit(inv) -> str:
    from pipeline.io.inventory import unit_from_name

    name = inv.time_column or ""
    unit = unit_from_name(name) or ("ms" if name.lower().endswith("ms") else "s")
    return unit if unit in ("s", "ms", "us", "ns") else "s"


def guess_drive(inventories, gauges: list[str]) -> tuple[dict, list[str]]:
    """The strain/speed/road sections guessed from the files' channels, and the guessed keys."""
    from pipeline.io.inventory import unit_from_name

    guessed: list[str] = []
    strain = speed = road = None
    for inv in inventories:
        by_wheel = {}
        for channel in inv.channels:
            unit = _canonical(channel.unit)
            if unit in ("V", "mV") or (not unit and re.search(r"strain|volt", channel.name, re.I)):
                wheel = wheel_of(channel.name)
                if wheel and wheel not in by_wheel:
                    by_wheel[wheel] = channel
        if strain is None and len(by_wheel) == 4:
            first = by_wheel["FL"]
            units = {_canonical(c.unit) for c in by_wheel.values()}
            strain = {
                **_source_common(inv, first),
                "unit": units.pop() if len(units) == 1 and None not in units else "V",
                "channels": {w: by_wheel[w].name for w in ("FL", "FR", "RL", "RR")},
                "gauges": {},
            }
            if inv.format == "mdf":
                strain.update(_mdf_group(inv, first))
            guessed += ["strain.channels", "strain.unit"]
        if speed is None:
            for channel in inv.channels:
                unit = _canonical(channel.unit)
                if _SPEED.search(channel.name.split("/")[-1]) and unit in ("km/h", "m/s", "mph"):
                    speed = {**_source_common(inv, channel), "column": channel.name, "unit": unit}
                    if inv.format == "mdf":
                        speed.update(_mdf_group(inv, channel))
                    guessed += ["speed.column", "speed.unit"]
                    break
        if speed is None:
            lat = next((c for c in inv.channels if _LAT.search(c.name.split("/")[-1])), None)
            lon = next((c for c in inv.channels if _LON.search(c.name.split("/")[-1])), None)
            if lat is not None and lon is not None:
                speed = {**_source_common(inv, lat), "latitude": lat.name, "longitude": lon.name}
                guessed += ["speed.latitude", "speed.longitude"]
        if road is None:
            heights = [c for c in inv.channels if _canonical(c.unit) in ("mm", "m", "ft", "in")]
            left = next((c for c in heights if _LEFT.search(c.name.split("/")[-1])), None)
            right = next((c for c in heights if _RIGHT.search(c.name.split("/")[-1])), None)
            if left is not None and right is not None:
                distance = next(
                    (c for c in inv.channels if _DISTANCE.search(c.name.split("/")[-1])), None
                )
                road = {"file": inv.path.name}
                if distance is not None:
                    road["axis"] = distance.name
                    road["axis_unit"] = _canonical(distance.unit) or "m"
                elif inv.time_column and _DISTANCE.search(inv.time_column):
                    road["axis"] = inv.time_column
                    road["axis_unit"] = unit_from_name(inv.time_column) or "m"
                elif inv.format in ("csv", "parquet"):
                    road["axis"] = inv.time_column
                    road["axis_unit"] = _time_unit(inv)
                if inv.csv is not None:
                    common = _source_common(inv, None)
                    if "csv" in common:
                        road["csv"] = common["csv"]
                road["unit"] = _canonical(left.unit)
                road["tracks"] = {"left": left.name, "right": right.name}
                guessed += ["road.axis", "road.tracks", "road.unit"]
    if strain is None:
        strain = {
            "file": FILL_IN,
            "unit": "V",
            "channels": dict.fromkeys(("FL", "FR", "RL", "RR"), FILL_IN),
            "gauges": {},
        }
    for wheel in ("FL", "FR", "RL", "RR"):
        match = [g for g in gauges if wheel_of(g) == wheel]
        strain["gauges"][wheel] = match[0] if match else FILL_IN
    guessed.append("strain.gauges")
    if speed is None:
        speed = {"file": FILL_IN, "time": FILL_IN, "column": FILL_IN, "unit": "km/h"}
    if road is None:
        road = {
            "file": FILL_IN,
            "axis": FILL_IN,
            "axis_unit": "m",
            "unit": "mm",
            "tracks": {"left": FILL_IN, "right": FILL_IN},
        }
    return {"strain": strain, "speed": speed, "road": road}, guessed


def _mdf_group(inv, channel) -> dict:
    """``group`` when the channel's name occurs in more than one MDF channel group."""
    groups = {c.group for c in inv.channels if c.name == channel.name}
    return {"group": channel.group} if len(groups) > 1 else {}


def add_to_params(path: Path, drive_id: str) -> bool:
    """Append ``drive_id`` to the ``drives:`` list of params.yaml (text edit, comments kept)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("drives:")), None)
    if start is None:
        raise InputError(str(path), "key drives", "a drives: list", "none")
    end = start + 1
    items = []
    while end < len(lines):
        line = lines[end]
        if line.lstrip().startswith("- "):
            items.append(end)
        elif line.strip() and not line.startswith((" ", "\t", "#")):
            break
        end += 1
    if any(lines[i].strip()[2:].split("#")[0].strip() == drive_id for i in items):
        return False
    at = (items[-1] + 1) if items else start + 1
    last = lines[items[-1]] if items else "  - "
    indent = last[: len(last) - len(last.lstrip())]
    lines.insert(at, f"{indent}- {drive_id}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return True


def run(args: argparse.Namespace) -> int:
    from pipeline.io.atomic import write_text
    from pipeline.io.inventory import format_inventory, inventory

    paths = Paths.at(args.root)
    drive_id = check_id(args.drive, "--drive")
    files = [Path(f).resolve() for f in args.files]
    inventories = [inventory(f) for f in files]
    for inv in inventories:
        print(format_inventory(inv))
        print()
    if args.list:
        return 0
    names = [f.name for f in files]
    if len(set(names)) != len(names):
        raise InputError("FILE", "", "files with distinct names", str(names))
    folder = paths.drive_dir(drive_id)
    if (folder / "drive.yaml").exists():
        raise InputError(
            str(folder / "drive.yaml"), "", "a new drive (no drive.yaml yet)", "an existing one"
        )
    guessed_top = []
    if args.vehicle:
        vehicle = check_id(args.vehicle, "--vehicle")
        if not paths.vehicle_yaml(vehicle).is_file():
            raise InputError(
                "--vehicle", "", f"a vehicle file in {paths.raw_vehicles}", repr(vehicle)
            )
    else:
        known = sorted(p.stem for p in paths.raw_vehicles.glob("*.yaml"))
        vehicle = known[0] if len(known) == 1 else FILL_IN
        guessed_top.append("vehicle")
    if args.date:
        try:
            date = dt.date.fromisoformat(args.date).isoformat()
        except ValueError:
            raise InputError("--date", "", "a date YYYY-MM-DD", repr(args.date)) from None
    else:
        date = next((i.start_date for i in inventories if i.start_date), None) or FILL_IN
        guessed_top.append("date")
    gauges = sorted(p.name for p in paths.raw_calibration.glob("*") if p.is_dir())
    sections, guessed = guess_drive(inventories, gauges)
    meta = {
        "drive_id": drive_id,
        "vehicle": vehicle,
        "date": date,
        "road_name": "",
        **sections,
        "guessed": guessed_top + guessed,
    }
    folder.mkdir(parents=True, exist_ok=True)
    for file in files:
        if file.parent != folder.resolve():
            shutil.copy2(file, folder / file.name)
    header = (
        f"# Written by `python -m pipeline import` from {', '.join(names)}.\n"
        "# The keys under `guessed:` were guessed from channel names and units (and FILL-IN\n"
        "# marks what could not be): check each against the logger's set-up, then delete it\n"
        "# from the list. `validate` refuses the drive while the list is not empty.\n"
    )
    write_text(folder / "drive.yaml", header + yaml.safe_dump(meta, sort_keys=False))
    print(f"wrote {folder / 'drive.yaml'}")
    if paths.params.is_file() and add_to_params(paths.params, drive_id):
        print(f"added {drive_id} to {paths.params}")
    print(f"to check: {', '.join(meta['guessed'])}")
    return 0
