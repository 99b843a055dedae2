"""Pieces of the per-drive report: section choice, summary table, statistics, load spectra."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.report.drive import add_load_spectra, add_statistics, detail_section
from pipeline.report.html import Page

WHEELS = ("FL", "FR", "RL", "RR")


def _sections() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "section_id": [0, 1, 2],
            "start_s": [0.0, 10.0, 20.0],
            "end_s": [10.0, 20.0, 30.0],
            "start_index": [0, 1000, 2000],
            "end_index": [1000, 2000, 3000],
            "nominal_speed_kmh": [60.0, 100.0, 80.0],
            "steady": [True, False, True],
            "length_m": [2000.0, 2000.0, 2000.0],
        }
    )


def test_detail_section_is_the_fastest_steady_one():
    assert int(detail_section(_sections())["section_id"]) == 2
    assert int(detail_section(_sections().assign(steady=False))["section_id"]) in (0, 1, 2)
    assert detail_section(_sections().head(0)) is None


def _comparison(peak_slope: float) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    rows = []
    for section, speed in enumerate((40.0, 60.0, 80.0, 100.0)):
        for k, wheel in enumerate(WHEELS):
            rows.append(
                {
                    "section_id": section,
                    "wheel": wheel,
                    "model": "full_car",
                    "tyre_model": "point",
                    "steady": True,
                    "nominal_speed_kmh": speed,
                    "mean_speed_kmh": speed + rng.normal(0, 1),
                    "iri_m_per_km": 2.0 + rng.normal(0, 0.3),
                    "measured_dlc": 0.002 * speed + rng.normal(0, 0.005),
                    "simulated_dlc": 0.002 * speed + 0.02 + rng.normal(0, 0.005),
                    "measured_peak_N": 5000
                    + 300 * k
                    + peak_slope * speed / 3.6
                    + rng.normal(0, 30),
                    "simulated_peak_N": 5100 + 300 * k + rng.normal(0, 30),
                }
            )
    return pd.DataFrame(rows)


def test_statistics_section_states_the_peak_speed_verdict():
    falling = Page("t")
    add_statistics(falling, _comparison(-30.0), "full_car", "point")
    text = falling.render()
    assert "one-sided p" in text and "the peak falls with speed" in text
    assert text.count("<table>") == 2
    rising = Page("t")
    add_statistics(rising, _comparison(+30.0), "full_car", "point")
    assert "does not fall significantly" in rising.render()
    empty = Page("t")
    add_statistics(empty, _comparison(0.0).head(0), "full_car", "point")
    assert "fewer than two steady speeds" in empty.render()


def test_load_spectra_section_adds_its_figures():
    rng = np.random.default_rng(1)
    n = 3000
    smoothed = pd.DataFrame({f"{w}_load_N": 4000 + np.cumsum(rng.normal(0, 20, n)) for w in WHEELS})
    simulated = pd.DataFrame(
        {f"{w}_load_N": 4000 + np.cumsum(rng.normal(0, 20, n)) for w in WHEELS}
    )
    page = Page("t")
    added = {}

    def add(name, figure, alt, data=None):
        added[name] = (figure, data)
        page.raw(f"<p>{name}</p>")

    add_load_spectra(page, add, smoothed, simulated, "full_car / point")
    assert set(added) == {"load_spectra.png", "range_mean_FL.png"}
    panels = [ax.get_title() for ax in added["range_mean_FL.png"][0].axes if ax.get_title()]
    assert panels == ["Range-mean, FL, measured", "Range-mean, FL, simulated"]
    assert set(added["range_mean_FL.png"][1]["source"]) == {"measured", "simulated"}
    # without a simulation only the measured spectra are drawn
    added.clear()
    add_load_spectra(page, add, smoothed, simulated.head(0), "none")
    assert set(added) == {"load_spectra.png", "range_mean_FL.png"}
    assert set(added["range_mean_FL.png"][1]["source"]) == {"measured"}


def test_page_needs_no_favicon_request_and_escapes_text():
    html = Page("<drive & co>").render()
    assert '<link rel="icon" href="data:,">' in html
    assert "&lt;drive &amp; co&gt;" in html


def test_alignment_figure_marks_the_nodes_and_the_global_offset():
    from pipeline.report.figures import alignment_figure

    table = pd.DataFrame(
        {
            "offset_m": 37.2,
            "node_distance_m": [125.0, 375.0, 625.0],
            "window_offset_m": [37.4, np.nan, 37.1],
            "used": [True, False, True],
        }
    )
    ax = alignment_figure(table).axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_allclose(lines["window offset (map node)"].get_xdata(), [0.125, 0.625])
    np.testing.assert_allclose(lines["window offset (map node)"].get_ydata(), [37.4, 37.1])
    assert "window not used" in lines
    np.testing.assert_allclose(lines["global offset"].get_ydata(), [37.2, 37.2])


def test_alignment_section_warns_without_a_match_and_draws_the_map_with_one():
    from pipeline.report.drive import add_alignment

    def table(peak: float, used: list[bool]) -> pd.DataFrame:
        return pd.DataFrame(
            {
                "method": "m",
                "offset_m": 37.2,
                "peak_correlation": peak,
                "node_distance_m": [125.0, 375.0],
                "window_offset_m": [37.4, 37.1],
                "used": used,
            }
        )

    for peak, used, warned, drawn in [
        (0.12, [False, False], True, False),
        (0.12, [True, True], False, True),  # a drifting offset: the windows still match
        (0.88, [True, True], False, True),
    ]:
        page, added = Page("t"), []
        add_alignment(
            page, lambda name, figure, alt, seen=added: seen.append(name), table(peak, used)
        )
        text = page.render()
        assert ("Warning: the alignment" in text) == warned
        assert (added == ["alignment.png"]) == drawn
        assert ("distance map through 2 of 2 windows" in text) == drawn


def _drive_tables(wild_N: float = 987_654.0):
    """A small drive: two steady sections and a standstill remainder whose loads are wild."""
    from pipeline.analysis.compare import comparison_table
    from pipeline.report.drive import DriveTables

    rate, n_in, n_out = 100.0, 4000, 400
    n = n_in + n_out
    rng = np.random.default_rng(7)
    time = np.arange(n) / rate
    speed = np.where(np.arange(n) < n_in, 20.0, 0.0)
    distance = np.concatenate([np.arange(n_in) * 0.2, np.full(n_out, n_in * 0.2)])
    signals = pd.DataFrame({"time_s": time, "speed_mps": speed, "distance_m": distance})
    loads = pd.DataFrame({"time_s": time})
    sim = pd.DataFrame({"model": "full_car", "tyre_model": "point"}, index=range(n))
    for k, wheel in enumerate(WHEELS):
        signals[f"{wheel}_volt_V"] = rng.normal(1, 0.01, n)
        load = 4000 - 800 * (k >= 2) + rng.normal(0, 300, n)
        load[n_in:] = wild_N
        loads[f"{wheel}_load_N"] = load
        sim[f"{wheel}_load_N"] = load[:n] * 0.95
        sim[f"{wheel}_airborne"] = False
    sim.loc[n_in:, [f"{w}_load_N" for w in WHEELS]] = 4000.0
    smoothed = loads.copy()
    for wheel in WHEELS:
        smoothed[f"{wheel}_load_sd_N"] = 15.0
    sections = pd.DataFrame(
        {
            "section_id": [0, 1, 2],
            "start_m": [0.0, 400.0, 800.0],
            "end_m": [400.0, 800.0, 800.0],
            "length_m": [400.0, 400.0, 0.0],
            "start_s": [0.0, 20.0, 40.0],
            "end_s": [20.0, 40.0, 44.0],
            "start_index": [0, 2000, 4000],
            "end_index": [2000, 4000, 4400],
            "nominal_speed_kmh": [70.0, 70.0, np.nan],
            "mean_speed_kmh": [72.0, 72.0, 0.0],
            "steady_fraction": [1.0, 1.0, np.nan],
            "steady": [True, True, False],
            "regime": ["steady", "steady", "standstill"],
            "partial": [False, False, True],
        }
    )
    x = np.arange(0, 800, 0.1)
    profile = pd.DataFrame(
        {"distance_m": x, "left_height_m": 0.001 * np.sin(x), "right_height_m": 0.0}
    )
    roughness = pd.DataFrame(
        [
            {"section_id": s, "track": t, "start_m": a, "end_m": b, "iri_m_per_km": v}
            for s, a, b, v in ((0, 0, 400, 2.0), (1, 400, 800, 3.0), (2, 800, 800, 13.9))
            for t in ("left", "right", "mean")
        ]
    ).assign(rms_height_m=0.005, gd_n0_m3=6.4e-5, waviness=2.0, iso8608_class="B")
    intervals = pd.DataFrame(
        [
            {"track": t, "start_m": a, "end_m": a + 100.0, "iri_m_per_km": 2.5}
            for t in ("left", "right")
            for a in range(0, 800, 100)
        ]
        + [{"track": "left", "start_m": 800.0, "end_m": 800.3, "iri_m_per_km": 77.7}]
    )
    comparison = comparison_table(
        smoothed,
        sim,
        sections,
        roughness,
        measured_static_N={w: 4000.0 for w in WHEELS},
        simulated_static_N={w: 3700.0 for w in WHEELS},
    )
    quality = pd.DataFrame(
        {
            "stage": ["loads", "ingest"],
            "check": ["static sum minus vehicle weight", "missing voltage"],
            "column": ["all wheels", "FL_volt_V"],
            "action": ["measured", "flagged"],
            "n_affected": [0, 3],
            "n_total": [0, n],
            "value": [1200.0, np.nan],
            "detail": ["N", "empty cells"],
        }
    )
    alignment = pd.DataFrame({"method": ["none"], "offset_m": [0.0], "peak_correlation": [np.nan]})
    return DriveTables(
        drive_id="d1",
        vehicle_id="car",
        date="2026-12-01",
        road_name="test road",
        signals=signals,
        profile=profile,
        loads=loads,
        smoothed=smoothed,
        sections=sections,
        alignment=alignment,
        roughness=roughness,
        roughness_intervals=intervals,
        simulated=sim,
        comparison=comparison,
        quality=quality,
        calibrations={},
        vehicle_weight_N=14000.0,
    )


def test_the_page_shows_nothing_of_an_excluded_section_and_lists_it(monkeypatch):
    import io
    import re

    from pipeline.report import figures
    from pipeline.report.drive import build_drive_report, speed_class_summary

    # the figures' data are checked, not their pixels (rasterising takes seconds)
    monkeypatch.setattr(figures, "png_bytes", lambda figure, dpi=150: b"\x89PNG")
    tables = _drive_tables()
    page, files = build_drive_report(tables, "full_car", "point")
    # the standstill remainder is listed with its reason ...
    excluded = page[page.index('id="excluded-sections"') :]
    assert "standstill; zero length" in excluded[:3000]
    # ... and no number of it reaches a table, the summary or a figure's data
    assert "987.7" not in page and "13.9" not in page and "77.7" not in page
    for name, content in files.items():
        if name.endswith(".parquet") and name != "data/comparison.parquet":
            data = pd.read_parquet(io.BytesIO(content)).select_dtypes("number")
            assert not (data.abs() > 9e5).any().any(), name
            assert not (data == 77.7).any().any(), name
    summary = speed_class_summary(tables.comparison, tables.roughness, "full_car", "point")
    assert list(summary["sections"]) == [2]
    assert summary["IRI [m/km]"].iloc[0] == pytest.approx(2.5)
    # the static mismatch (1200 N of 14000 N) is a warning at the top
    top = page[: page.index('id="contents"')]
    assert "Static mismatch +8.6 %" in top
    assert re.search(r"<b>\d+ warnings</b>", top)
    # every in-page link has its target
    ids = set(re.findall(r'id="([^"]+)"', page))
    for target in re.findall(r'href="#([^"]+)"', page):
        assert target in ids, target
    for target in re.findall(r'href="(data/[^"]+|[a-z_]+\.png)"', page):
        assert target in files, target


def test_an_identified_vehicle_gets_its_own_simulated_dlc_column():
    from pipeline.report.drive import speed_class_summary

    tables = _drive_tables()
    nominal = tables.comparison.assign(vehicle="nominal")
    identified = nominal.assign(
        vehicle="identified",
        simulated_dlc_vehicle_static=nominal["simulated_dlc_vehicle_static"] * 0.5,
    )
    both = pd.concat([identified, nominal], ignore_index=True)
    summary = speed_class_summary(both, tables.roughness, "full_car", "point")
    columns = list(summary.columns)
    # the drive's answer (the identified car) first, the nominal one beside it
    assert columns.index("DLC simulated, identified [-]") + 1 == columns.index(
        "DLC simulated, nominal [-]"
    )
    assert columns.index("bias sim-meas, identified [%]") + 1 == columns.index(
        "bias sim-meas, nominal [%]"
    )
    row = summary.iloc[0]
    assert row["DLC simulated, identified [-]"] == pytest.approx(
        0.5 * row["DLC simulated, nominal [-]"]
    )
    alone = speed_class_summary(nominal, tables.roughness, "full_car", "point")
    assert row["DLC measured [-]"] == pytest.approx(alone["DLC measured [-]"].iloc[0])
    assert row["peak simulated [kN]"] == pytest.approx(alone["peak simulated [kN]"].iloc[0])
    # the peaks and lift-off are the identified car's
    heavier = identified.assign(simulated_peak_N=identified["simulated_peak_N"] + 1000.0)
    again = speed_class_summary(
        pd.concat([heavier, nominal], ignore_index=True), tables.roughness, "full_car", "point"
    )
    assert again["peak simulated [kN]"].iloc[0] == pytest.approx(
        alone["peak simulated [kN]"].iloc[0] + 1.0
    )


def test_the_page_shows_the_identified_car_beside_the_nominal_one(monkeypatch):
    import dataclasses
    import io

    from pipeline.report import figures
    from pipeline.report.drive import build_drive_report

    monkeypatch.setattr(figures, "png_bytes", lambda figure, dpi=150: b"\x89PNG")
    tables = _drive_tables()
    nominal = tables.comparison.assign(vehicle="nominal")
    identified = nominal.assign(bias_pct=0.1, vehicle="identified")
    leaf = {
        "value": 1400.0,
        "sd": 5.0,
        "identifiable": True,
        "nominal": 1250.0,
        "interval_95": [1390.2, 1409.8],
        "source": "static",
        "interval_method": "delta",
        "reason": "",
    }
    tables = dataclasses.replace(
        tables,
        comparison=pd.concat([nominal, identified], ignore_index=True),
        identification={
            "method": "frequency",
            "tyre_model": "line_static",
            "train_sections": [0],
            "vehicle": {"sprung_mass_kg": leaf, "axles": {}},
            "validation": {
                "sections": [1],
                "dlc_relative_error": {"identified": 0.02, "nominal": 0.2},
                "nrmse": {"identified": 0.2, "nominal": 0.9},
            },
        },
    )
    page, files = build_drive_report(tables, "full_car", "point")
    top = page[: page.index('id="contents"')]
    assert top.index("DLC simulated, identified") < top.index("DLC simulated, nominal")
    assert "the identified car carries the measured static loads" in top
    cars = page[page.index('id="vehicles"') :]
    assert "sprung_mass_kg" in cars[:6000] and "1390" in cars[:6000]
    assert "2.0 % identified vs 20.0 % nominal" in cars[:3000]
    behind = pd.read_parquet(io.BytesIO(files["data/comparison.parquet"]))
    assert set(behind["vehicle"]) == {"nominal", "identified"}


def _figure(facecolor: str = "white"):
    from pipeline.report import figures

    figure, axes = figures.new_figure(6.0, 3.0, rows=2)
    figure.set_facecolor(facecolor)
    x = np.linspace(0.0, 10.0, 500)
    axes[0].plot(x, np.sin(x), label="sin")
    axes[0].set_title("a title with $10^{2}$")
    axes[0].legend()
    axes[1].semilogy(x, np.exp(x))
    axes[1].axvspan(2.0, 3.0, color="0.9", alpha=0.5)
    return figure


@pytest.mark.parametrize("facecolor", ["white", "none"])
def test_png_bytes_are_the_pixels_of_savefig(facecolor):
    """The report's PNG writer (one Agg draw, RGB when opaque, zlib level 3) gives the pixels
    and size that matplotlib's savefig gives, keeps alpha where the figure is not opaque, and
    the same bytes twice."""
    import io

    from PIL import Image

    from pipeline.report import figures

    figure = _figure(facecolor)
    ours = figures.png_bytes(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=figures.DPI, metadata={"Software": None})
    theirs = Image.open(io.BytesIO(buffer.getvalue()))
    image = Image.open(io.BytesIO(ours))
    assert image.mode == ("RGB" if facecolor == "white" else "RGBA")
    assert image.size == theirs.size == (6 * figures.DPI, 3 * figures.DPI)
    assert image.info["dpi"] == theirs.info["dpi"]
    np.testing.assert_array_equal(
        np.asarray(image.convert("RGBA")), np.asarray(theirs.convert("RGBA"))
    )
    assert figure.dpi == 100  # the figure's own dpi is restored
    assert figures.png_bytes(_figure(facecolor)) == ours
    assert b"Software" not in ours and b"tEXt" not in ours


def test_load_spectra_of_a_mask_are_those_of_the_masked_frames_and_of_all_cycles():
    """The streaming load spectra (one record at a time, a mask instead of copied frames,
    only the drawn exceedance points kept) give the tables and curves of the plain
    computation: every cycle counted, sorted and accumulated at once."""
    from pipeline.analysis.rainflow import rainflow
    from pipeline.report import figures

    rng = np.random.default_rng(7)
    n = 6000
    smoothed = pd.DataFrame({f"{w}_load_N": 4000 + np.cumsum(rng.normal(0, 30, n)) for w in WHEELS})
    simulated = pd.DataFrame({f"{w}_load_N": 4000 + rng.normal(0, 300, n) for w in WHEELS})
    smoothed.iloc[100:140, 0] = np.nan
    mask = np.ones(n, dtype=bool)
    mask[2000:2600] = False

    def run(*args):
        added = {}
        add_load_spectra(Page("t"), lambda name, f, alt, d=None: added.update({name: d}), *args)
        return added

    lean = run(smoothed, simulated, "x", mask)
    plain = run(smoothed[mask], simulated[mask], "x")
    for name in plain:
        pd.testing.assert_frame_equal(lean[name], plain[name])
    # the drawn exceedance curve: every cycle's range, largest first, cumulated
    values = simulated["RR_load_N"].to_numpy()[mask]
    cycles = rainflow(values)
    exceed, ranges = figures.exceedance_curve(cycles)
    order = np.argsort(cycles.range)[::-1]
    full = np.cumsum(cycles.count[order])
    assert ranges[0] == cycles.range.max() and exceed[-1] == full[-1] == cycles.count.sum()
    assert np.all(np.diff(ranges) <= 0) and np.all(np.diff(exceed) > 0)


def test_binned_loads_of_a_mask_are_those_of_the_masked_frame():
    from pipeline.report import figures

    rng = np.random.default_rng(3)
    n = 5000
    distance = np.cumsum(rng.uniform(0.0, 0.5, n))
    smoothed = pd.DataFrame({f"{w}_load_N": rng.normal(4000, 300, n) for w in WHEELS})
    mask = rng.uniform(size=n) > 0.3
    masked = smoothed.where(pd.Series(mask), axis=0)
    lean = figures.binned_loads(distance, smoothed, mask=mask)
    pd.testing.assert_frame_equal(lean, figures.binned_loads(distance, masked))
    # a bin's mean and quantiles are those of its own samples
    first = (distance - distance[0]) < 100.0
    values = smoothed["FL_load_N"].to_numpy()[first & mask]
    assert lean["FL_mean_N"].iloc[0] == pytest.approx(values.mean(), rel=1e-12)
    assert lean["FL_p99_N"].iloc[0] == pytest.approx(np.quantile(values, 0.99), rel=1e-12)


def test_an_estimate_file_gives_the_rows_of_a_section_as_the_table_does(tmp_path):
    from pipeline.io.parquet import write_table
    from pipeline.report.road import EstimateFile, section_rows, stretch

    rng = np.random.default_rng(5)
    n = 4000
    table = pd.DataFrame(
        {
            "distance_m": np.arange(n) * 0.1,
            "section_id": np.repeat([0, 1, 2, 3], n // 4),
            "left_height_m": rng.normal(0, 1e-3, n),
            "right_height_m": rng.normal(0, 1e-3, n),
        }
    )
    write_table(tmp_path / "e.parquet", table)
    lazy = EstimateFile(tmp_path / "e.parquet")
    assert not lazy.empty
    for section in (0, 2, 7):
        expected = table[table["section_id"] == section].reset_index(drop=True)
        got = section_rows(lazy, section).reset_index(drop=True)
        pd.testing.assert_frame_equal(got, expected, check_dtype=False)
        pd.testing.assert_frame_equal(
            stretch(lazy, section, 20.0).reset_index(drop=True),
            stretch(table, section, 20.0).reset_index(drop=True),
            check_dtype=False,
        )
    write_table(tmp_path / "none.parquet", table.head(0))
    assert EstimateFile(tmp_path / "none.parquet").empty


def test_cycles_and_crossings_of_the_turning_points_are_those_of_the_record():
    """The page counts a record's turning points once and passes them on: rainflow and level
    crossings of the turning points equal those of the record (plateaus, gaps, monotone
    runs and a short record included)."""
    from pipeline.analysis.rainflow import level_crossings, rainflow, turning_points

    rng = np.random.default_rng(11)
    record = np.round(np.cumsum(rng.normal(0, 1, 5000)), 1)  # rounding makes plateaus
    record[100:110] = np.nan
    record[2000:2300] = np.linspace(0, 50, 300)
    levels = np.linspace(np.nanmin(record), np.nanmax(record), 40)
    for values in (record, record[:2], np.array([1.0, 1.0, 2.0])):
        finite = values[np.isfinite(values)]
        points = turning_points(finite)
        a, b = rainflow(finite), rainflow(points)
        for name in ("range", "mean", "count"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(
            level_crossings(values, levels), level_crossings(points, levels)
        )
