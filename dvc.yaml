# One stage per step, each over all drives in params.yaml (looping inside Python).
# Paths here must agree with pipeline/paths.py (tests/test_dvc_contract.py checks it).
stages:
  ingest:
    cmd: python -m pipeline stage ingest
    deps:
      - raw/drives
      - raw/vehicles
      - pipeline/stages/ingest.py
      - pipeline/preprocess.py
      - pipeline/quality.py
      - pipeline/io
      - pipeline/segmentation/distance.py
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - ingest
      - segmentation               # the speed plan, for the speed-unit check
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
      - pipeline/stages/calibrate.py
      - pipeline/calibration
      - pipeline/io
      - pipeline/report/calibration.py
      - pipeline/config.py
      - pipeline/paths.py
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
      - pipeline/stages/loads.py
      - pipeline/wheel_loads.py
      - pipeline/calibration
      - pipeline/vehicle/parameters.py
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - ingest                     # max_static_load_error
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
      - pipeline/stages/smooth.py
      - pipeline/smoothing
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - smoothing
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
      - pipeline/stages/segment.py
      - pipeline/segmentation
      - pipeline/vehicle
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - segmentation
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
      - pipeline/stages/identify.py
      - pipeline/identification
      - pipeline/vehicle
      - pipeline/analysis/matched.py
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - identification
    outs:
      - processed/identification:
          persist: true
  roughness:
    cmd: python -m pipeline stage roughness
    deps:
      - processed/profile
      - processed/sections
      - processed/alignment
      - pipeline/stages/roughness.py
      - pipeline/road
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - roughness
    outs:
      - processed/roughness:
          persist: true
      - processed/roughness_intervals:
          persist: true
  road_estimate:
    cmd: python -m pipeline stage road_estimate
    deps:
      - processed/signals
      - processed/smoothed
      - processed/sections
      - processed/profile
      - processed/alignment
      - raw/drives
      - raw/vehicles
      - pipeline/stages/road_estimate.py
      - pipeline/stages/roughness.py
      - pipeline/road_estimate
      - pipeline/road
      - pipeline/vehicle
      - pipeline/segmentation
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - road_estimate
    outs:
      - processed/road_estimate:
          persist: true
      - processed/road_estimate_roughness:
          persist: true
      - processed/road_estimate_intervals:
          persist: true
      - processed/quality/road_estimate:
          persist: true
  simulate:
    cmd: python -m pipeline stage simulate
    deps:
      - processed/signals
      - processed/profile
      - processed/sections
      - processed/alignment
      - raw/drives
      - raw/vehicles
      - pipeline/stages/simulate.py
      - pipeline/vehicle
      - pipeline/analysis/matched.py
      - pipeline/analysis/tyre_effects.py
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
    params:
      - drives
      - simulation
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
      - processed/smoothed
      - processed/simulated
      - processed/sections
      - processed/roughness
      - processed/profile
      - processed/alignment
      - raw/drives
      - raw/vehicles
      - processed/quality/loads
      - pipeline/stages/compare.py
      - pipeline/analysis
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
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
      - processed/simulated
      - processed/tyre_effects
      - processed/comparison
      - processed/calibration
      - processed/metrics
      - processed/quality/ingest
      - processed/quality/loads
      - processed/quality/smooth
      - processed/quality/segment
      - processed/quality/simulate
      - processed/quality/road_estimate
      - raw/drives
      - pipeline/stages/report.py
      - pipeline/report
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
      - pipeline/schema.py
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
      - processed/roughness
      - processed/sections
      - processed/metrics
      - pipeline/stages/fleet.py
      - pipeline/analysis
      - pipeline/report
      - pipeline/io
      - pipeline/config.py
      - pipeline/paths.py
    params:
      - drives
    outs:
      - reports/fleet

# PNG figures of the reports, for `dvc plots show` / `dvc plots diff` (images are shown as they are).
plots:
  - reports/drives
  - reports/fleet
