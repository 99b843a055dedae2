# Drives analysed by `dvc repro` (folders in raw/drives) and every tunable, one section per stage.
drives:
  - sample-expressway-b
  - sample-rural-c

ingest:
  max_abs_voltage_V: 10.5          # converter range; beyond it a reading is impossible
  max_speed_mps: 55.6              # 200 km/h: above it the unit is wrong (km/h read as m/s)
  max_abs_height_m: 0.5
  max_sample_interval_jitter: 0.05 # relative; strain must be sampled at a steady rate
  max_dropout_s: 1.0               # longest run of missing voltages kept (flagged); longer: refused
  standstill_speed_mps: 0.3        # below it the car stands
  min_stop_s: 2.0                  # stops inside the drive at least this long are flagged
  speed_gap_s: 1.0                 # speed-record gaps longer than this are flagged ...
  max_speed_gap_s: 10.0            # ... and longer than this refused
  max_profile_gap_m: 1.0           # survey gaps up to this length are filled (flagged)
  min_profile_coverage: 0.5        # fraction of the drive's distance the survey must cover
  min_speed_overlap: 0.5           # fraction of the strain time span the speed record must cover

calibration:
  criterion: bic                   # bic | aic | cv (leave one cycle out)
  max_order: 3                     # highest polynomial order tried (1-3)
  hysteresis: true                 # also try models with a direction (hysteresis) term
  full_scale_N: null               # for the % FS figures; null: the session's largest load
  saturation_V: 10.0               # converter limit; readings within the margin are saturated
  saturation_margin_V: 0.001
  confidence: 0.95                 # coverage of the prediction bands in the reports

smoothing:
  model: local_level
  spike_window_s: 0.05             # Savitzky-Golay fit length for spike detection
  spike_threshold: 10.0            # x robust residual sd
  standstill_speed_mps: 0.3

segmentation:
  mode: fixed_length
  section_length_m: 2000.0
  speed_classes_kmh: [40.0, 60.0, 80.0, 100.0]
  steady_tolerance_kmh: 5.0
  steady_min_fraction: 0.9         # share of samples in the band for a steady section
  min_length_m: 500.0              # shortest class run kept (speed_class mode)
  standstill_speed_mps: 0.5        # below it a sample stands (the section regime)
  class_tolerance_kmh: 10.0        # median speed to nearest class, for the nominal class
  trend_min_change_kmh: 5.0        # net change that makes a section accelerating/decelerating
  max_interruption_s: 2.0          # bridged inside a class run (speed_class mode)

alignment:                         # of a surveyed profile with the drive (segment stage)
  enabled: true
  max_offset_m: 100.0              # largest distance offset searched
  resolution_m: 0.05
  min_speed_mps: 5.0               # samples used for the cross-correlation
  model: quarter_car               # simulated (point contact) against the measured FL load
  local: true                      # refine per window: distance from speed wanders
  window_m: 250.0
  local_search_m: 1.0              # per window, around its neighbour's offset
  min_window_correlation: 0.5      # a window below it is not a node of the distance map

roughness:
  interval_m: 100.0

simulation:
  models: [quarter_car, full_car]
  tyre_models: [point, line_static, line_chord, cam]   # also: line_arc, band
  texture_rms_m: 0.0005            # assumed macro-texture for the tyre-dispersion table (m)

comparison:
  sn_slope: 4.0                    # S-N exponent m of the Miner damage (4: road-stress law)
  sn_reference_range_N: 1000.0     # S-N curve point: N_ref cycles to failure at this load range
  sn_reference_cycles: 2000000.0
  reference_model: full_car
  reference_tyre_model: point

fleet:
  workers: 1          # drives at once, each in its own process (1: in the stage's process)
  incremental: true   # skip a drive's stage when its inputs, code and params hashes are unchanged
  retries: 1          # reruns of a drive whose worker process died
