# GENERATED from pipeline/registry.py by `python -m pipeline.registry`: do not edit by hand
# (tests/test_dvc_contract.py fails when this file and the registry differ).
# One stage per step, each over all drives in params.yaml (looping inside Python); code deps
# are the files of the modules each stage imports.
stages:
  ingest:
    cmd: python -m pipeline stage ingest
    deps:
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/errors.py
      - pipeline/ingestion/__init__.py
      - pipeline/ingestion/drive.py
      - pipeline/ingestion/gps.py
      - pipeline/ingestion/preprocess.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/erd.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/quality.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance.py
      - pipeline/stages/__init__.py
      - pipeline/stages/ingest.py
      - pipeline/units.py
    params:
      - drives
      - ingest
      - segmentation.speed_classes_kmh
      - segmentation.class_tolerance_kmh
    outs:
      - processed/signals:
          persist: true
      - processed/profile:
          persist: true
      - processed/quality/ingest:
          persist: true
  calibrate:
    cmd: python -m pipeline stage calibrate
    deps:
      - raw/calibration
      - pipeline/__init__.py
      - pipeline/calibration/fit.py
      - pipeline/calibration/select.py
      - pipeline/calibration/session.py
      - pipeline/calibration/settings.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/calibration.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/paths.py
      - pipeline/schema.py
      - pipeline/stages/__init__.py
      - pipeline/stages/calibrate.py
    params:
      - calibration
    outs:
      - processed/calibration
  loads:
    cmd: python -m pipeline stage loads
    deps:
      - processed/signals
      - processed/calibration
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/calibration/branch.py
      - pipeline/calibration/branch_kernel.py
      - pipeline/calibration/drive_loads.py
      - pipeline/calibration/fit.py
      - pipeline/calibration/inverse.py
      - pipeline/calibration/select.py
      - pipeline/calibration/session.py
      - pipeline/calibration/settings.py
      - pipeline/calibration/wheel_loads.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/calibration.py
      - pipeline/io/drive.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/vehicle.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/quality.py
      - pipeline/schema.py
      - pipeline/stages/__init__.py
      - pipeline/stages/loads.py
      - pipeline/units.py
      - pipeline/vehicle/__init__.py
      - pipeline/vehicle/parameters.py
    params:
      - drives
      - loads
      - ingest.max_static_load_error
      - ingest.standstill_speed_mps
    outs:
      - processed/loads:
          persist: true
      - processed/quality/loads:
          persist: true
  smooth:
    cmd: python -m pipeline stage smooth
    deps:
      - processed/loads
      - processed/signals
      - pipeline/__init__.py
      - pipeline/calibration/wheel_loads.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/parquet.py
      - pipeline/paths.py
      - pipeline/quality.py
      - pipeline/schema.py
      - pipeline/smoothing/channel.py
      - pipeline/smoothing/drive.py
      - pipeline/smoothing/general.py
      - pipeline/smoothing/models.py
      - pipeline/smoothing/noise.py
      - pipeline/smoothing/resonant.py
      - pipeline/smoothing/spikes.py
      - pipeline/smoothing/whittle.py
      - pipeline/stages/__init__.py
      - pipeline/stages/smooth.py
      - pipeline/statespace.py
    params:
      - drives
      - smoothing
      - ingest.standstill_speed_mps
    outs:
      - processed/smoothed:
          persist: true
      - processed/quality/smooth:
          persist: true
  segment:
    cmd: python -m pipeline stage segment
    deps:
      - processed/signals
      - processed/smoothed
      - processed/profile
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/analysis/matched.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/vehicle.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/quality.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/alignment.py
      - pipeline/segmentation/distance_map.py
      - pipeline/segmentation/drive_alignment.py
      - pipeline/segmentation/sections.py
      - pipeline/stages/__init__.py
      - pipeline/stages/segment.py
      - pipeline/units.py
      - pipeline/vehicle/__init__.py
      - pipeline/vehicle/full_car.py
      - pipeline/vehicle/integrate.py
      - pipeline/vehicle/parameters.py
      - pipeline/vehicle/quarter_car.py
      - pipeline/vehicle/simulate.py
      - pipeline/vehicle/switching.py
      - pipeline/vehicle/tyre.py
    params:
      - drives
      - segmentation
      - alignment
      - ingest.standstill_speed_mps
    outs:
      - processed/sections:
          persist: true
      - processed/alignment:
          persist: true
      - processed/quality/segment:
          persist: true
  identify:
    cmd: python -m pipeline stage identify
    deps:
      - processed/signals
      - processed/smoothed
      - processed/sections
      - processed/alignment
      - processed/profile
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/analysis/matched.py
      - pipeline/calibration/wheel_loads.py
      - pipeline/errors.py
      - pipeline/identification/__init__.py
      - pipeline/identification/core.py
      - pipeline/identification/frequency.py
      - pipeline/identification/model.py
      - pipeline/identification/output.py
      - pipeline/identification/road_noise.py
      - pipeline/identification/settings.py
      - pipeline/identification/static.py
      - pipeline/identification/timedomain.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/vehicle.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/quality.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance_map.py
      - pipeline/stages/__init__.py
      - pipeline/stages/identify.py
      - pipeline/units.py
      - pipeline/vehicle/__init__.py
      - pipeline/vehicle/full_car.py
      - pipeline/vehicle/integrate.py
      - pipeline/vehicle/parameters.py
      - pipeline/vehicle/quarter_car.py
      - pipeline/vehicle/simulate.py
      - pipeline/vehicle/switching.py
      - pipeline/vehicle/tyre.py
    params:
      - drives
      - identification
      - ingest.standstill_speed_mps
    outs:
      - processed/identification:
          persist: true
  road_estimate:
    cmd: python -m pipeline stage road_estimate
    deps:
      - processed/signals
      - processed/smoothed
      - processed/sections
      - processed/profile
      - processed/alignment
      - processed/identification
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/vehicle.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/quality.py
      - pipeline/road/iri.py
      - pipeline/road/psd.py
      - pipeline/road/roughness.py
      - pipeline/road/statistics.py
      - pipeline/road_estimate/estimate.py
      - pipeline/road_estimate/model.py
      - pipeline/road_estimate/reference.py
      - pipeline/road_estimate/uncertainty.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance_map.py
      - pipeline/stages/__init__.py
      - pipeline/stages/road_estimate.py
      - pipeline/statespace.py
      - pipeline/units.py
      - pipeline/vehicle/__init__.py
      - pipeline/vehicle/full_car.py
      - pipeline/vehicle/integrate.py
      - pipeline/vehicle/parameters.py
      - pipeline/vehicle/switching.py
      - pipeline/vehicle/tyre.py
    params:
      - drives
      - road_estimate
      - identification.load_gain_sd
    outs:
      - processed/road_estimate:
          persist: true
      - processed/road_estimate_roughness:
          persist: true
      - processed/road_estimate_intervals:
          persist: true
      - processed/quality/road_estimate:
          persist: true
  roughness:
    cmd: python -m pipeline stage roughness
    deps:
      - processed/profile
      - processed/sections
      - processed/alignment
      - processed/road_estimate_roughness
      - processed/road_estimate_intervals
      - raw/drives
      - pipeline/__init__.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/road/iri.py
      - pipeline/road/psd.py
      - pipeline/road/roughness.py
      - pipeline/road/statistics.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance_map.py
      - pipeline/stages/__init__.py
      - pipeline/stages/roughness.py
      - pipeline/units.py
    params:
      - drives
      - roughness
    outs:
      - processed/roughness:
          persist: true
      - processed/roughness_intervals:
          persist: true
  simulate:
    cmd: python -m pipeline stage simulate
    deps:
      - processed/signals
      - processed/profile
      - processed/sections
      - processed/alignment
      - processed/identification
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/analysis/matched.py
      - pipeline/analysis/tyre_effects.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/parquet.py
      - pipeline/io/simulated.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/vehicle.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/quality.py
      - pipeline/road/psd.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance_map.py
      - pipeline/stages/__init__.py
      - pipeline/stages/simulate.py
      - pipeline/synth/road.py
      - pipeline/units.py
      - pipeline/vehicle/__init__.py
      - pipeline/vehicle/full_car.py
      - pipeline/vehicle/integrate.py
      - pipeline/vehicle/parameters.py
      - pipeline/vehicle/quarter_car.py
      - pipeline/vehicle/simulate.py
      - pipeline/vehicle/switching.py
      - pipeline/vehicle/tyre.py
      - pipeline/vehicle/tyre_stats.py
    params:
      - drives
      - simulation
      - comparison.reference_model
      - comparison.reference_tyre_model
    outs:
      - processed/simulated:
          persist: true
      - processed/tyre_effects:
          persist: true
      - processed/quality/simulate:
          persist: true
  compare:
    cmd: python -m pipeline stage compare
    deps:
      - processed/signals
      - processed/smoothed
      - processed/simulated
      - processed/sections
      - processed/roughness
      - processed/profile
      - processed/alignment
      - processed/identification
      - processed/quality/loads
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/analysis/compare.py
      - pipeline/analysis/rainflow.py
      - pipeline/analysis/rainflow_kernel.py
      - pipeline/analysis/statistics.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/parquet.py
      - pipeline/io/simulated.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/vehicle.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/road/iri.py
      - pipeline/road/psd.py
      - pipeline/road/roughness.py
      - pipeline/road/statistics.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance_map.py
      - pipeline/segmentation/sections.py
      - pipeline/stages/__init__.py
      - pipeline/stages/compare.py
      - pipeline/units.py
      - pipeline/vehicle/__init__.py
      - pipeline/vehicle/parameters.py
    params:
      - drives
      - comparison
      - report
    outs:
      - processed/comparison:
          persist: true
    metrics:
      - processed/metrics:
          cache: false
          persist: true
  report:
    cmd: python -m pipeline stage report
    deps:
      - processed/signals
      - processed/profile
      - processed/loads
      - processed/smoothed
      - processed/sections
      - processed/alignment
      - processed/roughness
      - processed/roughness_intervals
      - processed/road_estimate
      - processed/simulated
      - processed/comparison
      - processed/identification
      - processed/calibration
      - processed/quality/ingest
      - processed/quality/loads
      - processed/quality/smooth
      - processed/quality/segment
      - processed/quality/simulate
      - processed/quality/road_estimate
      - raw/drives
      - raw/vehicles
      - pipeline/__init__.py
      - pipeline/analysis/compare.py
      - pipeline/analysis/rainflow.py
      - pipeline/analysis/rainflow_kernel.py
      - pipeline/analysis/statistics.py
      - pipeline/calibration/fit.py
      - pipeline/calibration/inverse.py
      - pipeline/calibration/select.py
      - pipeline/calibration/session.py
      - pipeline/calibration/settings.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/calibration.py
      - pipeline/io/drive.py
      - pipeline/io/hashing.py
      - pipeline/io/parquet.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/vehicle.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/report/calibration.py
      - pipeline/report/columns.py
      - pipeline/report/decimate.py
      - pipeline/report/drive.py
      - pipeline/report/figures.py
      - pipeline/report/html.py
      - pipeline/report/provenance.py
      - pipeline/report/road.py
      - pipeline/report/vehicle.py
      - pipeline/road/iri.py
      - pipeline/road/psd.py
      - pipeline/road/roughness.py
      - pipeline/road/statistics.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance_map.py
      - pipeline/segmentation/sections.py
      - pipeline/stages/__init__.py
      - pipeline/stages/report.py
      - pipeline/units.py
      - pipeline/vehicle/__init__.py
      - pipeline/vehicle/integrate.py
      - pipeline/vehicle/modal.py
      - pipeline/vehicle/parameters.py
      - pipeline/vehicle/quarter_car.py
      - pipeline/vehicle/switching.py
    params:
      - drives
      - comparison
      - report
    outs:
      - reports/drives:
          persist: true
      - reports/calibration:
          persist: true
  fleet:
    cmd: python -m pipeline stage fleet
    deps:
      - processed/comparison
      - raw/drives
      - pipeline/__init__.py
      - pipeline/analysis/fleet.py
      - pipeline/errors.py
      - pipeline/io/atomic.py
      - pipeline/io/drive.py
      - pipeline/io/sources.py
      - pipeline/io/tables.py
      - pipeline/io/timestamps.py
      - pipeline/io/yaml.py
      - pipeline/paths.py
      - pipeline/report/decimate.py
      - pipeline/report/figures.py
      - pipeline/report/fleet.py
      - pipeline/report/html.py
      - pipeline/report/provenance.py
      - pipeline/schema.py
      - pipeline/segmentation/__init__.py
      - pipeline/segmentation/distance_map.py
      - pipeline/stages/__init__.py
      - pipeline/stages/fleet.py
      - pipeline/units.py
    params:
      - drives
      - comparison.reference_model
      - comparison.reference_tyre_model
    outs:
      - reports/fleet

# PNG figures of the reports, for `dvc plots show` / `dvc plots diff` (images shown as they are).
plots:
  - reports/drives
  - reports/fleet
