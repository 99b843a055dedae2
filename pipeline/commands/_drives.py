"""Checks of the drive ids a user names: in ``params.yaml`` (``drives``) and on the command line.

Imported by the commands that need it inside their ``run`` (``stage --help`` imports only the
``stage`` command module).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from pipeline.config import PipelineConfig
from pipeline.errors import InputError, did_you_mean
from pipeline.paths import Paths, check_id


def _missing(paths: Paths, drive_id: str) -> str:
    """Why ``raw/drives/<drive_id>`` is not a drive folder, or "" when it is one."""
    folder = paths.drive_dir(drive_id)
    if not folder.is_dir():
        return "no such folder"
    if not (folder / "drive.yaml").is_file():
        return "a folder without drive.yaml"
    return ""


def check_listed_drives(config: PipelineConfig, paths: Paths) -> tuple[str, ...]:
    """The drives of ``params.yaml``, each with its folder ``raw/drives/<id>/drive.yaml``.

    Raises
    ------
    InputError
        Naming ``params.yaml``, the entry of ``drives`` and the nearest existing drive folders.
    """
    for index, drive_id in enumerate(config.drives, start=1):
        why = _missing(paths, drive_id)
        if why:
            others = [d for d in paths.drive_ids() if d not in config.drives]
            raise InputError(
                str(paths.params),
                f"key drives (entry {index})",
                f"a drive folder raw/drives/{drive_id} with drive.yaml",
                f"{drive_id!r}: {why}",
                did_you_mean(drive_id, others or paths.drive_ids()),
            )
    return config.drives


def check_drive_folders(paths: Paths, drive_ids: Sequence[str], option: str) -> None:
    """Each of ``drive_ids`` (named by ``option``) has a drive folder in ``raw/drives``."""
    for drive_id in drive_ids:
        check_id(drive_id, option)
        why = _missing(paths, drive_id)
        if why:
            raise InputError(
                option,
                "",
                "drive folders with drive.yaml in raw/drives",
                f"{drive_id!r}: {why}",
                did_you_mean(drive_id, paths.drive_ids()),
            )


def check_listed_drive(config: PipelineConfig, paths: Paths, drive_id: str, option: str) -> str:
    """``drive_id`` (named by ``option``) is a drive of ``params.yaml`` with its folder.

    Only the drives of ``params.yaml`` are written into the DVC-tracked output folders; any
    other is refused, with the nearest listed ids, or how to list it when its folder exists.
    """
    check_id(drive_id, option)
    if drive_id not in config.drives:
        exists = not _missing(paths, drive_id)
        fix = (
            f"add {drive_id} to the drives of {paths.params.name} (only listed drives are "
            "written to processed/ and reports/)"
            if exists
            else did_you_mean(drive_id, [*config.drives, *paths.drive_ids()])
        )
        raise InputError(
            option,
            "",
            f"a drive listed in the drives of {paths.params.name}",
            repr(drive_id),
            fix,
        )
    check_drive_folders(paths, [drive_id], option)
    return drive_id


_DRIVES_KEY = re.compile(r"^drives:\s*(#.*)?$")
_LIST_ITEM = re.compile(r"^(\s*)-\s")


def add_to_params(paths: Paths, drive_id: str) -> bool:
    """Append ``drive_id`` to the ``drives`` list of ``params.yaml``, keeping its comments.

    Returns False when it is listed already. Only a block list (one ``- id`` per line) is
    edited; any other layout is a user error that says to add the id by hand.
    """
    import yaml

    from pipeline.io.atomic import write_bytes
    from pipeline.io.yaml import read_yaml

    source = str(paths.params)
    data = read_yaml(paths.params)
    drives = data.get("drives") if isinstance(data, dict) else None
    if isinstance(drives, list) and drive_id in map(str, drives):
        return False
    lines = paths.params.read_text(encoding="utf-8").splitlines(keepends=True)
    start = next((i for i, text in enumerate(lines) if _DRIVES_KEY.match(text)), None)
    last = None
    if start is not None and isinstance(drives, list):
        for index in range(start + 1, len(lines)):
            text = lines[index]
            if _LIST_ITEM.match(text):
                last = index
            elif text.strip() and not text.lstrip().startswith("#"):
                break
    edited = None
    if last is not None:
        indent = _LIST_ITEM.match(lines[last]).group(1)
        ending = "" if lines[last].endswith("\n") else "\n"
        lines[last] = lines[last] + ending
        lines.insert(last + 1, f"{indent}- {drive_id}\n")
        edited = "".join(lines)
        if yaml.safe_load(edited).get("drives") != [*drives, drive_id]:
            edited = None
    if edited is None:
        raise InputError(
            source,
            "key drives",
            "a block list of drive ids (one '- id' per line) to add to",
            "another layout",
            f"add {drive_id} to the drives of {paths.params.name} by hand",
        )
    write_bytes(paths.params, edited.encode("utf-8"))
    return True
