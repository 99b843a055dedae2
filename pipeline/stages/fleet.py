"""Stage ``fleet``: the fleet report across all drives in params.yaml.

Lazy polars scans over the per-drive comparison tables (included sections only); the DLC
models with the section x wheel rows nested in their drive (OLS clustered by drive, and a
mixed model), for the measured and the simulated DLC.
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.analysis.fleet import fleet_models, fleet_summary, scan_comparisons
from pipeline.config import PipelineConfig
from pipeline.io.atomic import write_bytes, write_text
from pipeline.io.drive import read_drive_meta
from pipeline.paths import Paths
from pipeline.report import provenance
from pipeline.report.fleet import build_fleet_report

#: Links of the fleet page (relative to reports/fleet/).
FLEET_LINKS = {"calibration page": "../calibration/index.html"}


def run(config: PipelineConfig, paths: Paths, drive_ids: Sequence[str] | None = None) -> None:
    drives = list(drive_ids or config.drives)
    metas = {d: read_drive_meta(paths, d) for d in drives}
    # --- drives without road input (issue 21) have no comparison: left out of the models
    compared = [d for d in drives if metas[d].road is not None]
    if not compared:
        _no_comparison_page(paths, drives)
        return
    # ---
    vehicles = [metas[d].vehicle_id for d in compared]
    scans = scan_comparisons([paths.table("comparison", d) for d in compared], compared, vehicles)
    model = config.comparison.reference_model
    tyre_model = config.comparison.reference_tyre_model
    summary = fleet_summary(scans, model, tyre_model)
    models = fleet_models(scans, model, tyre_model)
    made = provenance.collect(
        paths.root, paths.params, [paths.manifest("compare", d) for d in drives]
    )
    page, files = build_fleet_report(
        summary,
        models,
        model,
        tyre_model,
        provenance=made,
        drive_links={d: f"../drives/{d}/index.html" for d in drives},
        links=FLEET_LINKS,
    )
    folder = paths.fleet_report_dir
    for name, content in sorted(files.items()):
        write_bytes(folder / name, content)
    write_text(folder / "index.html", page)
    print(f"fleet report: {folder / 'index.html'}")


def _no_comparison_page(paths: Paths, drives: Sequence[str]) -> None:
    """The fleet page when no drive has a road input, so none has a comparison."""
    from pipeline.io.drive import NOT_SIMULATED
    from pipeline.report.html import Page

    page = Page("Fleet report")
    page.paragraph(f"No drive has a comparison: {', '.join(drives)}: {NOT_SIMULATED}.", "warn")
    write_text(paths.fleet_report_dir / "index.html", page.render())
    print(f"fleet report: {paths.fleet_report_dir / 'index.html'}")
