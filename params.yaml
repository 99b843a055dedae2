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
  standstill_speed_mps: 0.3        # below it the car stands (one threshold: every stage)
  min_stop_s: 2.0                  # stops inside the drive at least this long are flagged
  speed_gap_s: 1.0                 # speed-record gaps longer than this are flagged ...
  max_speed_gap_s: 10.0            # ... and longer than this refused
  max_profile_gap_m: 1.0           # survey gaps up to this length are filled (flagged)
  min_profile_coverage: 0.5        # fraction of the drive's distance the survey must cover
  min_speed_overlap: 0.5           # fraction of the strain time span the speed record must cover
  min_strain_rate_hz: 10.0         # strain sample rates outside [min, max] mean a wrong time unit
  max_strain_rate_hz: 100000.0
  min_speed_interval_s: 0.0001     # median speed-record interval outside [min, max] (s): ditto
  max_speed_interval_s: 2.0
  max_static_load_error: 0.25      # |static wheel-load sum / (vehicle + payload_kg) weight - 1|
  max_gps_gap_s: 10.0              # GPS gaps (tunnel) bridged by the track smoother up to this

calibration:
  criterion: bic                   # bic | aic | cv (leave one cycle out)
  max_order: 3                     # highest polynomial order tried (1-3)
  hysteresis: true                 # also try models with a direction (hysteresis) term
  full_scale_N: null               # for the % FS figures; null: the session's largest load
  saturation_V: 10.0               # converter limit; readings within the margin are saturated
  saturation_margin_V: 0.001
  confidence: 0.95                 # coverage of the prediction bands in the reports

loads:                             # gauge voltages -> wheel loads (after calibrate)
  branch: estimated                # hysteresis branch from the load's direction; mean: d = 0
  branch_window_s: 0.02            # straight-line fit of the load rate for the branch
  branch_dead_band_sd: 5.0         # dead band on that rate, x its noise sd
  remove_stop_warp: true           # the stops' diagonal warp (+,-,-,+) is not zero drift

smoothing:
  model: auto                      # by BIC: local_level, local_linear_trend or resonant
  criterion: bic                   # or aic
  spike_window_s: 0.05             # one spike per cluster this long; pre-screen fit length
  spike_threshold: 6.0             # x the model's leave-one-out residual sd
  prescreen_threshold: 12.0        # gross spikes kept out of the fit (x robust residual sd)
  settle_s: 2.0                    # left out of the standstill noise estimate after a stop
  leave_s: 0.5                     # ... and before pulling away
  noise_band: [0.7, 0.95]          # moving noise floor: PSD band, fractions of Nyquist
  fit_max_s: 120.0                 # moving time the models are fitted on (8 stretches)

segmentation:
  mode: fixed_length
  section_length_m: 2000.0
  speed_classes_kmh: [40.0, 60.0, 80.0, 100.0]
  steady_tolerance_kmh: 5.0
  steady_min_fraction: 0.9         # share of samples in the band for a steady section
  min_length_m: 500.0              # shortest class run kept (speed_class mode)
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

road_estimate:                     # road profile from the wheel loads (after segment)
  grid_interval_m: 0.05            # estimated profile spacing (IRI's 250 mm average exact)
  shortest_wavelength_m: 0.5       # band limits never exceeded; a section may narrow them
  longest_wavelength_m: 80.0
  min_snr: 1.0                     # long-wave edge: prior road load spectrum / noise spectrum
  min_speed_mps: 8.0               # slower samples are not placed on the road
  margin_s: 4.0                    # filter start-up margin either side of a section
  posterior_samples: 24            # draws per section for the intervals
  interval_m: 100.0
  iri_systematic_floor_relative_sd: 0.01 # least IRI error shared by both axles (beyond posterior)
  seed: 0
  max_sample_rate_hz: 250.0        # faster loads are decimated to this rate or below first

simulation:
  models: [quarter_car, full_car]
  tyre_models: [point, line_static, line_chord, cam]   # also: line_arc, band
  texture_rms_m: 0.0005            # assumed macro-texture for the tyre-dispersion table (m)
  vehicles: [nominal, identified]  # cars simulated: the vehicle file, the identify stage's car

comparison:
  sn_slope: 4.0                    # S-N exponent m of the Miner damage (4: road-stress law)
  sn_reference_range_N: 1000.0     # S-N curve point: N_ref cycles to failure at this load range
  sn_reference_cycles: 2000000.0
  reference_model: full_car
  reference_tyre_model: point

identification:                    # the car identified from its own drive (identify stage)
  train_speeds_kmh: [40.0, 80.0]   # sections fitted; the other speed classes are held out
  tyre_models: [point, line_static, cam]   # candidates; the highest likelihood is kept
  band_hz: [0.5, 20.0]             # frequency band of the fit
  method: frequency                # Whittle likelihood of the DFTs (or: time, output error)
  max_correlation: 0.95            # beyond it with another parameter: not identifiable
  max_relative_sd: 0.1             # relative standard error beyond it (95 % beyond +-20 %): not identifiable
  smoothing_bandwidth_hz: 1.0      # moving average of the residual spectrum (noise PSD)
  estimate_tyre_damping: false     # confounded with the gauges' phase (hysteresis): file value
  min_train_s: 30.0                # less driving to fit on: nothing dynamic is estimated
  jackknife_blocks: 8              # blocks of the training sections for the jackknife variance (0: off)
  min_block_s: 10.0                # shortest jackknife block, s
  load_gain_sd: 0.005              # relative uncertainty of each wheel's dynamic load gain (hysteresis left after the loads stage's branch estimate), in the intervals
  max_train_s: 120.0               # training data fitted at most (middle of each section, shared by the speed classes; 0: all)
  max_validation_s: 0.0            # held-out driving simulated at most for the validation (shared as max_train_s; 0: all)
  road_noise: true                 # the road heights' noise by the loads' likelihood, the fit on the profile's Wiener estimate (errors in variables; false: heights taken as exact)

fleet:
  workers: 1          # drives at once, each in its own process (1: in the stage's process)
  incremental: true   # skip a drive's stage when its inputs, code and params hashes are unchanged
  retries: 1          # reruns of a drive whose worker process died

report:                            # what the comparison excludes; the reports' acceptance limits
  min_road_coverage: 0.999         # share of a section the road profile must cover to be compared
  max_static_mismatch_pct: 3.0     # measured static sum vs vehicle file weight: warn beyond it
  max_linearity_pct_fs: 1.0        # calibration acceptance limits, % of full scale ...
  max_hysteresis_pct_fs: 1.0
  max_repeatability_pct_fs: 0.5
  max_sensitivity_drift_pct: 2.0   # ... change of sensitivity between sessions, %
  max_zero_drift_mV: 5.0           # ... change of the zero between sessions, mV
