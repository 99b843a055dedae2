"""Self-contained HTML pages in one house style: escaped text, tables, embedded figures.

Every string that comes from inputs goes through :func:`html.escape`. Figures are PNG files
beside the page (at 150 dpi a drive's figures are 3 MB; embedded as ``data:`` URIs they made
the page that large), with the table each figure draws (Parquet and CSV) under ``data/``.

House style, the same on every page:

- column headers in words with the unit in brackets (``peak measured [kN]``), from
  :data:`DISPLAY_NAMES` where a column has an output name;
- one mark for an empty cell, :data:`EMPTY` (missing, not computed, not applicable);
- loads in kN, roughness heights in mm, Gd(n0) in 10^-6 m^3, shares in %.
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

#: The one mark of an empty cell on every page.
EMPTY = "–"

STYLE = """
body { font-family: system-ui, sans-serif; margin: 0 auto; padding: 0.6em 1.5em 2em;
  max-width: 1180px; color: #222; line-height: 1.35; }
h1 { font-size: 1.45em; margin: 0.2em 0 0.2em; }
h2 { font-size: 1.2em; margin-top: 1.8em; border-bottom: 1px solid #ccc; }
h3 { font-size: 1.02em; margin: 1.2em 0 0.3em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.4em 0; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #f0f0f0; font-weight: 600; } td.text, th.text { text-align: left; }
img { max-width: 100%; } .note { color: #555; font-size: 0.88em; }
figure { margin: 0.8em 0; } figcaption { color: #555; font-size: 0.88em; }
.warn { color: #a40; } .ok { color: #276; }
.scroll { overflow-x: auto; max-width: 100%; }
.facts { margin: 0.1em 0 0.4em; } .facts b { font-weight: 600; }
.nav { font-size: 0.9em; margin: 0 0 0.4em; } .nav a { margin-right: 1em; }
.warnings { border: 1px solid #d9a066; background: #fff6ec; padding: 0.3em 0.8em;
  margin: 0.5em 0; font-size: 0.9em; }
.warnings ul { margin: 0.2em 0; padding-left: 1.2em; }
.summary th, .summary td { padding: 3px 7px; font-size: 0.95em; }
.toc { font-size: 0.9em; columns: 3; margin: 0.3em 0; }
details { margin: 0.5em 0; } summary { cursor: pointer; color: #345; }
dl.glossary dt { font-weight: 600; margin-top: 0.4em; } dl.glossary dd { margin-left: 1.5em; }
.provenance td, .provenance th { font-size: 0.85em; }
"""

#: Output column name -> header in words with its unit, for every page.
DISPLAY_NAMES: dict[str, str] = {
    "section_id": "section",
    "wheel": "wheel",
    "track": "track",
    "model": "model",
    "tyre_model": "tyre model",
    "start_m": "start [m]",
    "end_m": "end [m]",
    "length_m": "length [m]",
    "start_s": "start [s]",
    "end_s": "end [s]",
    "nominal_speed_kmh": "speed class [km/h]",
    "mean_speed_kmh": "mean speed [km/h]",
    "steady_fraction": "steady share [-]",
    "steady": "steady",
    "regime": "regime",
    "partial": "partial",
    "included": "included",
    "exclusion_reason": "why excluded",
    "road_coverage": "road coverage [-]",
    "iri_m_per_km": "IRI [m/km]",
    "mri_m_per_km": "MRI [m/km]",
    "waviness": "waviness w [-]",
    "iso8608_class": "ISO 8608 class",
    "dominant_wavelength_m": "dominant wavelength [m]",
    "correlation_length_m": "correlation length [m]",
    "nrmse": "nRMSE [-]",
    "correlation": "correlation [-]",
    "peak_ratio": "peak ratio sim/meas [-]",
    "coherence": "coherence 0.5-20 Hz [-]",
    "damage_ratio": "damage ratio sim/meas [-]",
    "measured_dlc": "DLC measured, own static [-]",
    "simulated_dlc": "DLC simulated, own static [-]",
    "measured_dlc_vehicle_static": "DLC measured [-]",
    "simulated_dlc_vehicle_static": "DLC simulated [-]",
    "measured_fourth_power": "4th-power factor measured [-]",
    "simulated_fourth_power": "4th-power factor simulated [-]",
    "measured_damage": "damage measured [-]",
    "simulated_damage": "damage simulated [-]",
    "bias_pct": "bias sim-meas [%]",
    "psd_peak_hz_measured": "PSD peak measured [Hz]",
    "psd_peak_hz_simulated": "PSD peak simulated [Hz]",
    "n_samples": "samples",
    "std_error": "std error",
    "ci_low": "95 % low",
    "ci_high": "95 % high",
    "p_value": "p",
    "r_squared": "R² [-]",
    "t_statistic": "t",
}


def display_name(column: str) -> str:
    """The header of ``column``: :data:`DISPLAY_NAMES`, else the name with the unit suffix
    (``_N`` kN after :func:`to_display_units`, ``_m``, ``_s``, ``_kmh``, ...) in brackets."""
    if column in DISPLAY_NAMES:
        return DISPLAY_NAMES[column]
    for suffix, unit in (
        ("_kN", "kN"),
        ("_mm", "mm"),
        ("_um3", "10^-6 m³"),
        ("_pct", "%"),
        ("_kmh", "km/h"),
        ("_m", "m"),
        ("_s", "s"),
        ("_hz", "Hz"),
    ):
        if column.endswith(suffix):
            return column[: -len(suffix)].replace("_", " ") + f" [{unit}]"
    return column.replace("_", " ")


def to_display_units(frame: pd.DataFrame) -> pd.DataFrame:
    """Loads ``*_N`` -> ``*_kN``, heights ``rms_height_m`` -> mm, ``gd_n0_m3`` ->
    10^-6 m^3, ``*_fraction`` -> ``*_pct``: the units people read on the pages."""
    out = frame.copy()
    renames = {}
    for column in ("nominal_speed_kmh", "section_id"):
        values = frame[column] if column in frame else None
        if values is not None and pd.api.types.is_float_dtype(values):
            finite = values.dropna()
            if len(finite) and (finite == finite.round()).all():
                out[column] = values.astype("Int64")
    for column in frame.columns:
        if column.endswith("_N") and pd.api.types.is_numeric_dtype(frame[column]):
            out[column] = frame[column] * 1e-3
            renames[column] = column[:-2] + "_kN"
        elif column == "rms_height_m":
            out[column] = frame[column] * 1e3
            renames[column] = "rms_height_mm"
        elif column == "gd_n0_m3":
            out[column] = frame[column] * 1e6
            renames[column] = "gd_n0_um3"
        elif column.endswith("_fraction") and column != "steady_fraction":
            out[column] = frame[column] * 100.0
            renames[column] = column[: -len("_fraction")] + "_pct"
    return out.rename(columns=renames)


DISPLAY_NAMES |= {
    "rms_height_mm": "rms height [mm]",
    "gd_n0_um3": "Gd(n0) [10^-6 m³]",
    "measured_contact_loss_pct": "lift-off measured [%]",
    "simulated_contact_loss_pct": "contact loss simulated [%]",
    "simulated_airborne_pct": "lift-off simulated [%]",
    "measured_min_kN": "minimum measured [kN]",
    "simulated_min_kN": "minimum simulated [kN]",
    "measured_static_kN": "static measured [kN]",
    "simulated_static_kN": "static simulated [kN]",
    "vehicle_static_kN": "static, vehicle file [kN]",
    "measured_peak_kN": "peak measured [kN]",
    "simulated_peak_kN": "peak simulated [kN]",
    "measured_p99_kN": "p99 measured [kN]",
    "simulated_p99_kN": "p99 simulated [kN]",
    "rmse_kN": "RMSE [kN]",
    "bias_kN": "bias sim-meas [kN]",
    "rmse_unbiased_kN": "RMSE, bias removed [kN]",
    "measured_equivalent_range_kN": "equivalent range measured [kN]",
    "simulated_equivalent_range_kN": "equivalent range simulated [kN]",
}


def esc(value: object) -> str:
    """Escape any value for HTML text or attributes."""
    return html.escape(str(value), quote=True)


def anchor(text: str) -> str:
    """An id for ``text``: lower case, runs of other characters as ``-``."""
    return re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-") or "x"


def format_value(value: object, digits: int = 4) -> str:
    """Booleans as yes/no, missing (NaN, None, "") as :data:`EMPTY`, floats to ``digits``
    significant digits without switching to exponent notation between 1e-3 and 1e9 (10000 m
    stays 10000)."""
    if value is None or (isinstance(value, str) and value.strip() in ("", "none", "-", EMPTY)):
        return EMPTY
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        value = float(value)
        if math.isnan(value):
            return EMPTY
        magnitude = abs(value)
        if magnitude >= 10**digits and magnitude < 1e9:
            return f"{value:.0f}"
        if magnitude >= 1e-3 or magnitude == 0.0:
            decimals = max(digits - 1 - math.floor(math.log10(magnitude)), 0) if magnitude else 0
            return f"{value:.{decimals}f}"
        return f"{value:.{digits}g}"
    if value is pd.NA or value is pd.NaT:
        return EMPTY
    return str(value)


def table_html(
    frame: pd.DataFrame,
    digits: int = 4,
    max_rows: int = 200,
    css_class: str = "",
    rename: bool = True,
) -> str:
    """An escaped HTML table of ``frame`` (at most ``max_rows`` rows), headers in words."""
    names = [display_name(c) if rename else str(c) for c in frame.columns]
    text_columns = [
        not pd.api.types.is_numeric_dtype(frame[c]) or pd.api.types.is_bool_dtype(frame[c])
        for c in frame.columns
    ]
    text_class = ' class="text"'
    head = "".join(
        f"<th{text_class if t else ''}>{esc(n)}</th>"
        for n, t in zip(names, text_columns, strict=True)
    )
    rows = []
    for record in frame.head(max_rows).itertuples(index=False):
        cells = []
        for value in record:
            text = format_value(value, digits)
            cls = ' class="text"' if isinstance(value, str) else ""
            cells.append(f"<td{cls}>{esc(text)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    more = ""
    if len(frame) > max_rows:
        more = f'<p class="note">{len(frame) - max_rows} more rows in the Parquet output.</p>'
    cls = f' class="{esc(css_class)}"' if css_class else ""
    return (
        f'<div class="scroll"><table{cls}><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(rows)}</tbody></table></div>{more}"
    )


def image_html(
    png: bytes, alt: str, file_name: str, data_links: str = "", embed: bool = False
) -> str:
    """A figure: the PNG beside the page (``embed``: inside it as a ``data:`` URI)."""
    source = (
        f"data:image/png;base64,{base64.b64encode(png).decode('ascii')}" if embed else file_name
    )
    return (
        f'<figure id="{esc(anchor(file_name))}"><img src="{esc(source)}" '
        f'alt="{esc(alt)}"><figcaption>{esc(alt)} (<a href="{esc(file_name)}">'
        f"{esc(file_name)}</a>{data_links})</figcaption></figure>"
    )


def table_files(frame: pd.DataFrame, stem: str) -> dict[str, bytes]:
    """``data/<stem>.parquet`` and ``data/<stem>.csv`` of ``frame`` (the table behind a
    figure), as file name -> bytes."""
    parquet = io.BytesIO()
    frame.reset_index(drop=True).to_parquet(parquet, index=False)
    csv = frame.to_csv(index=False, lineterminator="\n").encode("utf-8")
    return {f"data/{stem}.parquet": parquet.getvalue(), f"data/{stem}.csv": csv}


def data_links_html(stem: str) -> str:
    return (
        f'; data: <a href="data/{esc(stem)}.parquet" download>Parquet</a>, '
        f'<a href="data/{esc(stem)}.csv" download>CSV</a>'
    )


@dataclass
class Page:
    """An HTML page built section by section; ``heading`` entries form the table of
    contents (:meth:`toc`)."""

    title: str
    parts: list[str] = field(default_factory=list)
    headings: list[tuple[str, str]] = field(default_factory=list)
    files: dict[str, bytes] = field(default_factory=dict)

    def heading(self, text: str, level: int = 2) -> str:
        """Add a heading with an id; level-2 headings enter the table of contents."""
        ident = anchor(text)
        if level == 2:
            self.headings.append((ident, text))
        self.parts.append(f'<h{level} id="{esc(ident)}">{esc(text)}</h{level}>')
        return ident

    def paragraph(self, text: str, css_class: str = "") -> None:
        cls = f' class="{esc(css_class)}"' if css_class else ""
        self.parts.append(f"<p{cls}>{esc(text)}</p>")

    def table(self, frame: pd.DataFrame, digits: int = 4, css_class: str = "") -> None:
        self.parts.append(table_html(frame, digits, css_class=css_class))

    def image(self, png: bytes, alt: str, file_name: str, data: pd.DataFrame | None = None) -> None:
        """Embed a PNG (also written beside the page as ``file_name``); with ``data``, the
        table the figure draws is written as ``data/<stem>.parquet`` and ``.csv`` and linked."""
        self.files[file_name] = png
        links = ""
        if data is not None:
            stem = file_name.rsplit(".", 1)[0]
            self.files |= table_files(data, stem)
            links = data_links_html(stem)
        self.parts.append(image_html(png, alt, file_name, links))

    def details(self, summary: str, fragment: str) -> None:
        """A folded block (``fragment`` already escaped HTML)."""
        self.parts.append(f"<details><summary>{esc(summary)}</summary>{fragment}</details>")

    def raw(self, fragment: str) -> None:
        """Add an HTML fragment that the caller has already escaped."""
        self.parts.append(fragment)

    def toc(self) -> str:
        """The table of contents of the level-2 headings (placed with :meth:`render`)."""
        items = "".join(
            f'<li><a href="#{esc(ident)}">{esc(text)}</a></li>' for ident, text in self.headings
        )
        return f'<nav aria-label="contents"><ol class="toc">{items}</ol></nav>'

    def render(self, header: str = "", toc: bool = False) -> str:
        """The page: title, ``header`` (escaped HTML shown first), the table of contents
        when ``toc``, then the parts."""
        body = "\n".join(self.parts)
        contents = self.toc() if toc and self.headings else ""
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            # no favicon request: the page stays self-contained (no 404 in the console)
            '<link rel="icon" href="data:,">'
            f"<title>{esc(self.title)}</title><style>{STYLE}</style></head>"
            f"<body><h1>{esc(self.title)}</h1>\n{header}{contents}\n{body}\n</body></html>\n"
        )
