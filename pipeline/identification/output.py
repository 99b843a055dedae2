"""The identification as JSON (``identify --json``, ``processed/identification/<d>.json``) and
as a vehicle file (``processed/identification/<d>.yaml``, the format of ``raw/vehicles``).

JSON shape (keys of the vehicle file; every numeric leaf present)::

    {"drive_id": ..., "tyre_model": ..., "method": ...,
     "vehicle": {"sprung_mass_kg": {"value", "sd", "identifiable", "nominal", "interval_95",
                                    "source", "interval_method", "reason",
                                    "sd_likelihood"}, ...,
                 "axles": {"front": {...}, "rear": {...}}},
     "correlation": {"names": [...], "matrix": [[...]]},
     "validation": {"sections": [...], "dlc_relative_error": {"identified", "nominal"},
                    "nrmse": {"identified", "nominal"}, "per_section": [...]},
     "static": {...}, "tyre_log_likelihood": {...}, "train_sections": [...]}

``sd`` and ``interval_95`` are null for a parameter that is not identifiable (its ``value`` is
the file value). For a dynamic parameter ``sd`` is the standard error the interval uses (the
larger of the likelihood's and the jackknife's, with the load-gain nuisance), and
``sd_likelihood`` the likelihood's (sandwich) alone.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.identification.core import Estimate, Identification
from pipeline.schema import WHEELS
from pipeline.vehicle.parameters import AXLE_KEYS, AXLES, BODY_KEYS


def _leaf(e: Estimate) -> dict[str, Any]:
    return {
        "value": float(e.value),
        "sd": None if e.sd is None else float(e.sd),
        "identifiable": bool(e.identifiable),
        "nominal": float(e.nominal),
        "interval_95": None if e.interval_95 is None else [float(v) for v in e.interval_95],
        "source": e.source,
        "interval_method": e.interval_method,
        "reason": e.reason,
        "sd_likelihood": None if e.sd_likelihood is None else float(e.sd_likelihood),
    }


def to_json(result: Identification, drive_id: str) -> dict[str, Any]:
    """The JSON mapping of ``result`` (see the module docstring)."""
    vehicle: dict[str, Any] = {"axles": {axle: {} for axle in AXLES}}
    for name, estimate in result.estimates.items():
        parts = name.split(".")
        if parts[0] == "axles":
            vehicle["axles"][parts[1]][parts[2]] = _leaf(estimate)
        else:
            vehicle[name] = _leaf(estimate)
    table = result.validation
    validation: dict[str, Any] = {
        "sections": sorted({int(s) for s in table["section_id"]}) if len(table) else [],
        "dlc_relative_error": {},
        "nrmse": {},
        "per_section": [
            {k: (v if isinstance(v, str) else float(v)) for k, v in row.items()}
            for row in table.to_dict(orient="records")
        ],
    }
    for label in ("identified", "nominal"):
        validation["dlc_relative_error"][label] = (
            float(table[f"{label}_dlc_relative_error"].mean()) if len(table) else None
        )
        validation["nrmse"][label] = float(table[f"{label}_nrmse"].mean()) if len(table) else None
    static = result.static
    track = 2.0 * result.nominal.front.half_track_m
    return {
        "drive_id": drive_id,
        "vehicle_id": result.nominal.vehicle_id,
        "tyre_model": result.tyre_model,
        "tyre_log_likelihood": dict(result.tyre_log_likelihood),
        "method": result.method,
        "vehicle": vehicle,
        "correlation": {
            "names": list(result.correlation_names),
            "matrix": np.round(result.correlation, 6).tolist(),
        },
        "validation": validation,
        "static": {
            "wheel_load_N": {
                w: {"value": float(v), "sd": float(s)}
                for w, v, s in zip(WHEELS, static.wheel_load_N, static.wheel_load_sd_N, strict=True)
            },
            "total_mass_kg": {"value": static.total_mass_kg, "sd": static.total_mass_sd_kg},
            "left_fraction": {"value": static.left_fraction, "sd": static.left_fraction_sd},
            "cg_left_of_centre_m": {
                "value": (static.left_fraction - 0.5) * track,
                "sd": static.left_fraction_sd * track,
            },
            "standstill_runs": static.n_runs,
            "standstill_samples": static.n_samples,
        },
        "train_sections": list(result.train_sections),
        "notes": list(result.notes),
    }


def to_vehicle_mapping(result: Identification, drive_id: str) -> dict[str, Any]:
    """The identified car as a ``raw/vehicles`` mapping (loadable by
    :meth:`VehicleParameters.from_mapping`; non-identifiable values are the file's)."""
    v = result.vehicle
    out: dict[str, Any] = {
        "vehicle_id": f"{v.vehicle_id}-identified-{drive_id}",
        "description": f"{v.vehicle_id} identified from drive {drive_id}",
    }
    for key in BODY_KEYS:
        out[key] = float(getattr(v, key))
    out["axles"] = {}
    for axle in AXLES:
        a = v.axle(axle)
        out["axles"][axle] = {key: float(getattr(a, key)) for key in AXLE_KEYS}
    return out
