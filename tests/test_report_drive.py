"""Pieces of the per-drive report: section choice, summary table, statistics, load spectra."""

from __future__ import annotations

import numpy as np
import pandas as pd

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

    def add(name, figure, alt):
        added[name] = figure
        page.raw(f"<p>{name}</p>")

    add_load_spectra(page, add, smoothed, simulated, "full_car / point")
    assert set(added) == {
        "load_spectra.png",
        "range_mean_FL_measured.png",
        "range_mean_FL_simulated.png",
    }
    # without a simulation only the measured spectra are drawn
    added.clear()
    add_load_spectra(page, add, smoothed, simulated.head(0), "none")
    assert set(added) == {"load_spectra.png", "range_mean_FL_measured.png"}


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
