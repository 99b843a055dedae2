"""Vehicle-model figures and tables: quarter-car frequency responses with and without tyre
damping; the nominal and the identified car side by side."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from pipeline.report.figures import new_figure
from pipeline.vehicle.modal import QuarterCarFrequencyResponse


def tyre_damping_figure(responses: dict[str, QuarterCarFrequencyResponse], title: str) -> Figure:
    """Body and wheel displacement transmissibility and dynamic tyre force per metre of road,
    for each response (e.g. with and without tyre damping), against frequency (log-log)."""
    figure, axes = new_figure(8, 8, rows=3)
    quantities = (
        ("body_displacement", "body / road [-]"),
        ("wheel_displacement", "wheel / road [-]"),
        ("tyre_force_N_per_m", "tyre force / road [kN/m]"),
    )
    for ax, (name, label) in zip(axes, quantities, strict=True):
        for key, response in responses.items():
            values = np.abs(getattr(response, name))
            if name == "tyre_force_N_per_m":
                values = values * 1e-3
            ax.loglog(response.frequency_hz, values, label=key)
        ax.set_ylabel(label)
        ax.grid(True, which="both", lw=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("frequency [Hz]")
    return figure


def parameter_table(identification: dict) -> pd.DataFrame:
    """The nominal and the identified car, one row per numeric key of the vehicle file.

    ``identification`` is the identify stage's JSON (:func:`pipeline.identification.output.
    to_json`). Columns: the key (``axles.front.`` prefixed for an axle's), the file value,
    the identified value (the file's where not identifiable), the 95 % interval, whether the
    drive determined it, where the value came from (static loads, dynamic fit, the file) and
    why a key was not estimated.
    """
    vehicle = identification.get("vehicle", {})
    leaves = [(key, leaf) for key, leaf in vehicle.items() if key != "axles"]
    for axle, keys in vehicle.get("axles", {}).items():
        leaves += [(f"axles.{axle}.{key}", leaf) for key, leaf in keys.items()]
    rows = []
    for key, leaf in leaves:
        interval = leaf.get("interval_95") or (None, None)
        rows.append(
            {
                "parameter": key,
                "nominal": float(leaf.get("nominal", leaf["value"])),
                "identified": float(leaf["value"]),
                "95 % low": np.nan if interval[0] is None else float(interval[0]),
                "95 % high": np.nan if interval[1] is None else float(interval[1]),
                "identified / nominal [-]": float(leaf["value"])
                / float(leaf.get("nominal", leaf["value"]))
                if float(leaf.get("nominal", leaf["value"])) != 0
                else np.nan,
                "identifiable": "yes" if leaf.get("identifiable") else "no",
                "source": str(leaf.get("source", "")),
                "interval / reason": str(
                    leaf.get("interval_method", "")
                    if leaf.get("identifiable")
                    else leaf.get("reason", "")
                ),
            }
        )
    return pd.DataFrame(rows)
