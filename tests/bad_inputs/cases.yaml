# The bad-input corpus: each case edits a copy of base/ (a small clean drive) or names a
# calibration session in calibration/, and states what the pipeline must say (see README.md).
#
#   edits:   list of edits applied in order to the copied drive folder (ops: see README.md)
#   command: validate (default) | calibrate (calibrate fit --data calibration/<session> --json)
#            | args (a command line, {root} = the tmp repository)
#   error:   fragments of the one-line error (file, place, expected, found); exit code 2
#   warning: fragments of a validate warning line (exit code 0), with
#   quality: {check, column, n_affected}: the row in processed/quality/ingest/tiny.parquet

# --- empty, truncated, malformed files ----------------------------------------------------
- id: strain_empty_file
  edits: [{op: write, file: strain.csv, text: ""}]
  error: [strain.csv, line 1, a header row, an empty file]
- id: strain_header_only
  edits: [{op: keep_lines, file: strain.csv, count: 1}]
  error: [strain.csv, line 2, at least one data row, none]
- id: strain_truncated_mid_row
  edits: [{op: truncate, file: strain.csv, line: 3000, keep_chars: 12}]
  error: [strain.csv, row 3000, 5 fields like the header, "found 2", truncated]
- id: speed_truncated_mid_number
  edits: [{op: truncate, file: speed.csv, line: 200, keep_chars: 3}]
  error: [speed.csv, row 200, 2 fields like the header, "found 1", truncated]
- id: road_missing_file
  edits: [{op: remove, file: road.csv}]
  error: [road.csv, an existing file, no such file]
- id: strain_semicolon_delimiter
  edits: [{op: replace, file: strain.csv, old: ",", new: ";"}]
  error: [strain.csv, column time_s, a column named time_s, "delimiter ';'"]
- id: speed_tab_delimiter
  edits: [{op: replace, file: speed.csv, old: ",", new: "\t"}]
  error: [speed.csv, column time_s, a column named time_s, "delimiter '\\t'"]
- id: strain_decimal_comma_semicolon
  edits:
    - {op: replace, file: strain.csv, old: ",", new: ";"}
    - {op: replace, file: strain.csv, old: ".", new: ","}
  error: [strain.csv, column time_s, a column named time_s, "delimiter ';'"]
- id: road_decimal_comma_unquoted
  edits: [{op: cells, file: road.csv, column: left_mm, lines: [40, 40], value: "1,25"}]
  error: [road.csv, row 40, 3 fields like the header, "found 4", decimal commas]
- id: speed_decimal_comma_quoted
  edits: [{op: cells, file: speed.csv, column: speed_kmh, lines: [60, 60], value: '"12,5"'}]
  error: [speed.csv, "row 60, column speed_kmh", a number, "'12,5'", decimal comma]

# --- missing or misnamed columns ----------------------------------------------------------
- id: strain_missing_channel
  edits: [{op: drop_column, file: strain.csv, column: RR_V}]
  error: [strain.csv, column RR_V, a column named RR_V, "found columns ['time_s', 'FL_V'"]
- id: speed_misnamed_column
  edits: [{op: replace, file: speed.csv, old: speed_kmh, new: speed_kph, count: 1}]
  error: [speed.csv, column speed_kmh, a column named speed_kmh, speed_kph]
- id: road_misnamed_axis
  edits: [{op: replace, file: road.csv, old: distance_m, new: chainage_m, count: 1}]
  error: [road.csv, column distance_m, a column named distance_m, chainage_m]
- id: strain_duplicate_column
  edits: [{op: replace, file: strain.csv, old: RL_V, new: FL_V, count: 1}]
  error: [strain.csv, column FL_V, unique column names, a duplicate]
- id: yaml_channel_names_wrong_column
  edits: [{op: set, key: strain.channels.FL, value: FL_volts}]
  error: [strain.csv, column FL_volts, a column named FL_volts, "found columns"]
- id: yaml_missing_wheel
  edits: [{op: delete, key: strain.channels.RR}]
  error: [drive.yaml, key strain.channels, "entries for FL, FR, RL, RR", "['FL', 'FR', 'RL']"]

# --- unit mismatches ----------------------------------------------------------------------
- id: strain_millivolts_declared_volts
  edits: [{op: scale, file: strain.csv, column: FL_V, factor: 1000}]
  error: [strain.csv, "row 2, column FL_V", "a voltage in V", "within [-10.5, 10.5]", "found 3"]
- id: road_millimetres_declared_metres
  edits: [{op: set, key: road.unit, value: m}]
  error: [road.csv, "row 2, column left_mm", a road height in m, "within [-0.5, 0.5]", -8.298]
- id: speed_kmh_declared_mps
  # a 100 km/h drive: 27.8 m/s read as 100 m/s is beyond the limit
  edits:
    - {op: scale, file: speed.csv, column: speed_kmh, factor: 2.5}
    - {op: set, key: speed.unit, value: m/s}
  error: [speed.csv, column speed_kmh, a speed in m/s after unit conversion, "within [0, 55.6]"]
- id: speed_kmh_declared_mps_slow
  # at 40 km/h the speeds are plausible as m/s, but the drive is 3.6 times its road profile
  # (the speed plan's 40 km/h class fits 143 km/h as km/h: refused before the survey coverage)
  edits: [{op: set, key: speed.unit, value: m/s}]
  error: [speed.csv, column speed_kmh, a top speed near the speed plan, "143 km/h", "set speed.unit: km/h"]
- id: strain_time_in_ms_declared_s
  # a 200 Hz record read as one sample every 5 s: refused on its sample interval, not as dropouts
  edits: [{op: scale, file: strain.csv, column: time_s, factor: 1000}]
  error: [strain.csv, column time_s, a strain sample interval within, "key strain.time_unit: s", "found a median interval of 5 s", "set strain.time_unit: ms"]
- id: yaml_unknown_unit
  edits: [{op: set, key: strain.unit, value: volts}]
  error: [drive.yaml, key strain.unit, "a unit in ['V', 'mV']", "'volts'"]

# --- NaN, inf, text, absurd values --------------------------------------------------------
- id: strain_nan_time
  edits: [{op: cells, file: strain.csv, column: time_s, lines: [77, 77], value: NaN}]
  error: [strain.csv, "row 77, column time_s", a time, a missing value]
- id: speed_nan_value
  edits: [{op: cells, file: speed.csv, column: speed_kmh, lines: [50, 50], value: nan}]
  error: [speed.csv, "row 50, column speed_kmh", a number, a missing value]
- id: strain_inf_value
  edits: [{op: cells, file: strain.csv, column: FR_V, lines: [300, 300], value: inf}]
  error: [strain.csv, "row 300, column FR_V", a finite number, "'inf'"]
- id: road_minus_inf_height
  edits: [{op: cells, file: road.csv, column: right_mm, lines: [7, 7], value: -inf}]
  error: [road.csv, "row 7, column right_mm", a finite number, "'-inf'"]
- id: strain_text_cell
  edits: [{op: cells, file: strain.csv, column: RL_V, lines: [12, 12], value: "n/a?"}]
  error: [strain.csv, "row 12, column RL_V", a number, "'n/a?'"]
- id: strain_absurd_voltage
  edits: [{op: cells, file: strain.csv, column: RR_V, lines: [900, 900], value: "1e9"}]
  error: [strain.csv, "row 900, column RR_V", "within [-10.5, 10.5]", "1e+09"]
- id: speed_absurd_value
  edits: [{op: cells, file: speed.csv, column: speed_kmh, lines: [80, 80], value: "900"}]
  error: [speed.csv, "row 80, column speed_kmh", "within [0, 55.6]", "250"]
- id: speed_negative
  edits: [{op: cells, file: speed.csv, column: speed_kmh, lines: [81, 81], value: "-12"}]
  error: [speed.csv, "row 81, column speed_kmh", "within [0, 55.6]", "-3.33"]
- id: road_absurd_height
  edits: [{op: cells, file: road.csv, column: left_mm, lines: [1000, 1000], value: "1e5"}]
  error: [road.csv, "row 1000, column left_mm", "within [-0.5, 0.5]", "found 100"]
- id: yaml_absurd_date
  edits: [{op: set, key: date, value: "2026-13-45"}]
  error: [drive.yaml, key date, a date YYYY-MM-DD, "'2026-13-45'"]
- id: yaml_date_before_every_calibration
  edits: [{op: set, key: date, value: "1999-01-01"}]
  error: [drive.yaml, key date, calibration session of gauge G-FL-01, "found 1999-01-01"]

# --- time axes: duplicates, backwards, rate jumps, gaps ------------------------------------
- id: strain_duplicate_time
  edits: [{op: cells, file: strain.csv, column: time_s, lines: [40, 40], value: "0.18500"}]
  error: [strain.csv, "row 40, column time_s", time increasing past 0.185 s, a repeated time]
- id: speed_backwards_time
  edits: [{op: cells, file: speed.csv, column: time_s, lines: [30, 30], value: "2.5"}]
  error: [speed.csv, "row 30, column time_s", time increasing past 2.7 s, time going backwards]
- id: road_backwards_distance
  edits: [{op: cells, file: road.csv, column: distance_m, lines: [100, 100], value: "-20.0"}]
  error: [road.csv, "row 100, column distance_m", distance increasing past, distance going backwards]
- id: strain_sample_rate_jump
  edits: [{op: shift, file: strain.csv, column: time_s, add: 0.5, from_line: 501}]
  error: [strain.csv, "row 501, column time_s", a steady sample interval of 0.005 s, "an interval of 0.505 s"]
- id: strain_rate_halved
  edits: [{op: delete_every_other, file: strain.csv, from_line: 2001}]
  error: [strain.csv, "row 2001, column time_s", a steady sample interval, "an interval of 0.01 s"]
- id: speed_long_gap
  edits: [{op: delete_lines, file: speed.csv, lines: [100, 220]}]
  error: [speed.csv, "row 100, column time_s", speed samples at most 10 s apart, "a gap of 12.2 s"]
- id: speed_short_gap
  # speed rows 14.8-16.7 s missing: strain samples strictly inside (14.7 s, 16.8 s) at 200 Hz
  edits: [{op: delete_lines, file: speed.csv, lines: [150, 169]}]
  warning: [speed record gap, speed_mps, 419 samples flagged]
  quality: {check: speed record gap, column: speed_mps, n_affected: 419}

# --- profile gaps ----------------------------------------------------------------------
- id: road_short_gap_filled
  # 5 rows of the 0.1 m survey missing (a 0.6 m step): 5 points interpolated back
  edits: [{op: delete_lines, file: road.csv, lines: [502, 506]}]
  warning: [profile gap filled, height, 5 samples flagged]
  quality: {check: profile gap filled, column: height, n_affected: 5}
- id: road_long_gap_refused
  edits: [{op: delete_lines, file: road.csv, lines: [502, 801]}]
  error: [road.csv, "row 502, column distance_m", profile points at most 1 m apart, "a gap of 30.1 m"]
- id: road_missing_heights_dropped
  # 3 empty cells (one point each) are dropped, and filled back as a short gap
  edits: [{op: cells, file: road.csv, column: left_mm, lines: [900, 902], value: ""}]
  warning: [missing height, (height), 3 samples dropped]
  quality: {check: missing height, column: height, n_affected: 3}

# --- dropouts and standstills ---------------------------------------------------------------
- id: strain_short_dropout
  # 20 empty cells = 0.1 s: usable, flagged
  edits: [{op: cells, file: strain.csv, column: FL_V, lines: [1002, 1021], value: ""}]
  warning: [missing voltage, FL_volt_V, 20 samples flagged]
  quality: {check: missing voltage, column: FL_volt_V, n_affected: 20}
- id: strain_nan_dropout
  # literal NaN cells are missing values like empty cells
  edits: [{op: cells, file: strain.csv, column: RR_V, lines: [2002, 2011], value: NaN}]
  warning: [missing voltage, RR_volt_V, 10 samples flagged]
  quality: {check: missing voltage, column: RR_volt_V, n_affected: 10}
- id: strain_long_dropout
  edits: [{op: cells, file: strain.csv, column: FL_V, lines: [1002, 1401], value: ""}]
  error: [strain.csv, "rows 1002-1401, column FL_V", dropouts (missing values) of at most 1 s, 400 missing samples (2 s)]
- id: strain_long_dropout_allowed_in_params
  # the same 2 s dropout with ingest.max_dropout_s: 3 in params.yaml: usable, flagged
  params: {ingest: {max_dropout_s: 3.0}}
  edits: [{op: cells, file: strain.csv, column: FL_V, lines: [1002, 1401], value: ""}]
  warning: [missing voltage, FL_volt_V, 400 samples flagged]
  quality: {check: missing voltage, column: FL_volt_V, n_affected: 400}
- id: strain_short_dropout_refused_in_params
  # 0.1 s of empty cells with ingest.max_dropout_s: 0.05
  params: {ingest: {max_dropout_s: 0.05}}
  edits: [{op: cells, file: strain.csv, column: FL_V, lines: [1002, 1021], value: ""}]
  error: [strain.csv, "rows 1002-1021, column FL_V", of at most 0.05 s, 20 missing samples (0.1 s)]
- id: speed_gap_flag_limit_in_params
  # speed rows 101-102 deleted: a 0.3 s gap, flagged with ingest.speed_gap_s: 0.2 (default 1 s)
  params: {ingest: {speed_gap_s: 0.2}}
  edits: [{op: delete_lines, file: speed.csv, lines: [101, 102]}]
  warning: [speed record gap, speed_mps]
  quality: {check: speed record gap, column: speed_mps, n_affected: 59}
- id: speed_zero_in_the_middle
  # the car stops from 9.8 s to 15.8 s: 1201 strain samples at 200 Hz, flagged
  edits: [{op: cells, file: speed.csv, column: speed_kmh, lines: [100, 160], value: "0.0"}]
  warning: [standstill inside the drive, speed_mps, 1201 samples flagged]
  quality: {check: standstill inside the drive, column: speed_mps, n_affected: 1201}
- id: speed_zero_throughout
  edits: [{op: scale, file: speed.csv, column: speed_kmh, factor: 0}]
  error: [speed.csv, column speed_kmh, a drive that moves, at most 0 m/s throughout]

# --- drive.yaml ---------------------------------------------------------------------------
- id: yaml_unknown_top_key
  edits: [{op: set, key: weather, value: sunny}]
  error: [drive.yaml, key weather, one of date, "'weather'"]
- id: yaml_unknown_nested_key
  edits: [{op: set, key: speed.colour, value: red}]
  error: [drive.yaml, key speed.colour, one of column, "'colour'"]
- id: yaml_unknown_vehicle
  edits: [{op: set, key: vehicle, value: no-such-car}]
  error: [drive.yaml, key vehicle, a vehicle file no-such-car.yaml, "'no-such-car'"]
- id: yaml_missing_section
  edits: [{op: delete, key: speed}]
  error: [drive.yaml, key speed, a value, nothing]
- id: yaml_empty
  edits: [{op: write, file: drive.yaml, text: "# nothing here\n"}]
  error: [drive.yaml, top level, a mapping, an empty document]
- id: yaml_syntax_error
  edits: [{op: replace, file: drive.yaml, old: "vehicle: sample-sedan", new: "vehicle: [sample-sedan", count: 1}]
  error: [drive.yaml, line, valid YAML]
- id: yaml_python_tag
  edits: [{op: replace, file: drive.yaml, old: "vehicle: sample-sedan", new: "vehicle: !!python/object/apply:os.system ['echo pwned']", count: 1}]
  error: [drive.yaml, line 3, valid YAML, could not determine a constructor]
- id: yaml_non_utf8
  edits: [{op: replace_bytes, file: drive.yaml, old: "Synthetic test road", hex: "53796e7468e974696320726f6164"}]
  error: [drive.yaml, line 5, character 17, UTF-8 text, the byte 0xe9]
- id: strain_non_utf8
  edits: [{op: replace_bytes, file: strain.csv, old: "time_s,FL_V", hex: "74696d655f732cff4c5f56"}]
  error: [strain.csv, line 1, character 8, UTF-8 text, the byte 0xff]

# --- ids and paths --------------------------------------------------------------------------
- id: yaml_drive_id_traversal
  edits: [{op: set, key: drive_id, value: ../../etc}]
  error: [drive.yaml, key drive_id, "'tiny' (the folder name)", "'../../etc'"]
- id: yaml_file_traversal
  edits: [{op: set, key: strain.file, value: ../../../params.yaml}]
  error: [drive.yaml, key strain.file, a file inside the drive folder, "'../../../params.yaml'"]
- id: yaml_file_absolute
  edits: [{op: set, key: road.file, value: /etc/passwd}]
  error: [drive.yaml, key road.file, a file inside the drive folder, "'/etc/passwd'"]
- id: yaml_vehicle_traversal
  edits: [{op: set, key: vehicle, value: ../vehicles/sample-sedan}]
  error: [drive.yaml, key vehicle, no path separators, "'../vehicles/sample-sedan'"]
- id: yaml_gauge_with_separator
  edits: [{op: set, key: strain.gauges.FL, value: G-FL-01/../../x}]
  error: [drive.yaml, key strain.gauges.FL, no path separators, "'G-FL-01/../../x'"]
- id: cli_drive_id_traversal
  command: args
  args: [--root, "{root}", run, --drive, ../../etc]
  error: [--drive, "no path separators or '..'", "'../../etc'"]
- id: cli_report_drive_with_separator
  command: args
  args: [--root, "{root}", report, --drive, a/b]
  error: [--drive, "no path separators or '..'", "'a/b'"]

# --- ERD profiles ------------------------------------------------------------------------
- id: erd_channel_count_exceeds_names
  edits:
    - {op: copy, src: files/erd_three_channels_two_names.erd, file: road.erd}
    - {op: set, key: road, value: {file: road.erd, axis: distance, unit: mm, tracks: {left: LEFT, right: RIGHT}}}
  error: [road.erd, line 4, 3 channel names, found 2]
- id: erd_row_with_extra_value
  edits:
    - {op: copy, src: files/erd_row_with_three_values.erd, file: road.erd}
    - {op: set, key: road, value: {file: road.erd, axis: distance, unit: mm, tracks: {left: LEFT, right: RIGHT}}}
  error: [road.erd, line 11, 2 values, found 3]
- id: erd_fewer_rows_than_npts
  edits:
    - {op: copy, src: files/erd_fewer_rows_than_npts.erd, file: road.erd}
    - {op: set, key: road, value: {file: road.erd, axis: distance, unit: mm, tracks: {left: LEFT, right: RIGHT}}}
  error: [road.erd, 12 data rows (NPTS), found 10]
- id: erd_one_channel_for_two_tracks
  edits:
    - {op: copy, src: files/erd_one_channel.erd, file: road.erd}
    - {op: set, key: road, value: {file: road.erd, axis: distance, unit: mm, tracks: {left: LEFT, right: RIGHT}}}
  error: [drive.yaml, key road.tracks.right, "a channel of road.erd: ['LEFT']", "'RIGHT'"]

# --- calibration sessions (calibrate fit --data FILE --json) -------------------------------
- {id: cal_too_few_points, command: calibrate, session: too_few_points.csv,
   error: [too_few_points.csv, lines 2-3, at least 3 calibration readings, found 2]}
- {id: cal_header_only, command: calibrate, session: header_only.csv,
   error: [header_only.csv, line 2, at least 3 calibration readings, found 0]}
- {id: cal_empty_file, command: calibrate, session: empty.csv,
   error: [empty.csv, line 1, a header row, an empty file]}
- {id: cal_one_load_level, command: calibrate, session: one_load_level.csv,
   error: [one_load_level.csv, column load_kg, at least two distinct load levels, found 1 level]}
- {id: cal_missing_voltage_column, command: calibrate, session: missing_voltage_column.csv,
   error: [missing_voltage_column.csv, columns, voltage_V, missing voltage_V]}
- {id: cal_load_columns_disagree, command: calibrate, session: both_load_columns_disagree.csv,
   error: [both_load_columns_disagree.csv, columns, both agreeing, disagree]}
- {id: cal_unknown_direction, command: calibrate, session: unknown_direction.csv,
   error: [unknown_direction.csv, "row 6, column direction", "'up' or 'down'", "'sideways'"]}
- {id: cal_negative_load, command: calibrate, session: negative_load.csv,
   error: [negative_load.csv, "row 4, column load_kg", a load >= 0, "'-100.000000'"]}
- {id: cal_text_voltage, command: calibrate, session: text_voltage.csv,
   error: [text_voltage.csv, "row 8, column voltage_V", a finite number, "'1.7x'"]}
- {id: cal_infinite_voltage, command: calibrate, session: infinite_voltage.csv,
   error: [infinite_voltage.csv, "row 7, column voltage_V", a finite number, "'inf'"]}
- {id: cal_fractional_cycle, command: calibrate, session: fractional_cycle.csv,
   error: [fractional_cycle.csv, "row 5, column cycle", an integer cycle, "'1.5'"]}
- {id: cal_semicolon, command: calibrate, session: semicolon.csv,
   error: [semicolon.csv, line 1, comma-separated columns, delimiter not a comma]}
- {id: cal_non_utf8, command: calibrate, session: non_utf8.csv,
   error: [non_utf8.csv, line 8, UTF-8 text, the byte 0xe9]}

# --- physical plausibility: what units alone cannot catch (issue 16) ----------------------
- id: strain_volts_declared_millivolts
  # V read as mV: voltages 1000 times too small, all within range; the static wheel-load sum
  # then misses the vehicle's weight (stage loads, reached through `run`)
  command: args
  args: [--root, "{root}", run, --drive, tiny, --quiet]
  edits: [{op: set, key: strain.unit, value: mV}]
  error: [drive.yaml, key strain.unit, a static wheel-load sum within 25% of the vehicle's weight, "voltages in V declared as mV? set strain.unit: V"]
- id: strain_static_sum_beyond_limit_without_payload
  # 400 kg on board not declared: the static sum is 30 % above the vehicle file's weight
  command: args
  args: [--root, "{root}", run, --drive, tiny, --quiet]
  params: {ingest: {max_static_load_error: 0.01}}
  edits: [{op: set, key: payload_kg, value: 600}]
  error: [drive.yaml, key strain.unit, "within 1% of the vehicle's weight", "payload_kg 600 kg", "or declare the load on board as payload_kg"]
- id: validate_strain_volts_declared_millivolts
  # the same mistake caught by `validate` (which fits the gauges' sessions in memory) before
  # anything is processed
  edits: [{op: set, key: strain.unit, value: mV}]
  error: [drive.yaml, key strain.unit, a static wheel-load sum within 25% of the vehicle's weight, "-117 %", "voltages in V declared as mV? set strain.unit: V"]
- id: validate_static_sum_beyond_limit_without_payload
  # and the undeclared load on board, by `validate`
  params: {ingest: {max_static_load_error: 0.01}}
  edits: [{op: set, key: payload_kg, value: 600}]
  error: [drive.yaml, key strain.unit, "within 1% of the vehicle's weight", "payload_kg 600 kg", "or declare the load on board as payload_kg"]
- id: speed_mps_declared_kmh
  # a 40 km/h drive written in m/s (11.1) read as km/h: the drive shrinks 3.6 times
  edits: [{op: scale, file: speed.csv, column: speed_kmh, factor: 0.2777777778}]
  error: [speed.csv, column speed_kmh, a top speed near the speed plan, "as m/s", "set speed.unit: m/s"]
- id: speed_mps_declared_kmh_no_speed_plan_match
  # the same with no speed plan near 40 km/h: the survey is 3.6 times the drive's length
  params: {segmentation: {speed_classes_kmh: [300.0]}}
  edits:
    - {op: scale, file: speed.csv, column: speed_kmh, factor: 0.2777777778}
    - {op: keep_lines, file: road.csv, count: 1602}
  error: [speed.csv, column speed_kmh, "a drive of about the survey's", "as m/s", "set speed.unit: m/s"]
- id: speed_time_in_ms_declared_s
  # a 10 Hz speed record read as one sample every 100 s: refused on its interval, not as a gap
  edits: [{op: scale, file: speed.csv, column: time_s, factor: 1000}]
  error: [speed.csv, column time_s, a speed sample interval within, "found a median interval of 100 s", "set speed.time_unit: ms"]
- id: strain_time_in_s_declared_ms
  edits: [{op: set, key: strain.time_unit, value: ms}]
  error: [strain.csv, column time_s, a strain sample interval within, "5e-06 s", "set strain.time_unit: s"]
- id: road_survey_covers_part_of_the_drive
  # the survey ends at 117 m of the drive's 160.6 m (73 %): flagged, the covered range recorded
  edits: [{op: keep_lines, file: road.csv, count: 1462}]
  warning: [outside survey, distance_m, samples flagged]
  quality: {check: outside survey, column: distance_m, n_affected: 1903}
- id: road_survey_covers_under_the_limit
  params: {ingest: {min_profile_coverage: 0.9}}
  edits: [{op: keep_lines, file: road.csv, count: 1462}]
  error: [road.csv, column distance_m, a profile covering at least 90% of the drive's, "[-29, 117] m"]

# --- drive.yaml keys of the readers (issue 16) ----------------------------------------------
- id: yaml_csv_decimal_equals_delimiter
  edits: [{op: set, key: strain.csv, value: {delimiter: ",", decimal: ","}}]
  error: [drive.yaml, key strain.csv.decimal, "a decimal mark other than the delimiter ','", "','"]
- id: yaml_channel_sign_two
  edits: [{op: set, key: strain.channels.FL, value: {name: FL_V, sign: 2}}]
  error: [drive.yaml, key strain.channels.FL.sign, 1 or -1, found 2]
- id: yaml_channel_gain_zero
  edits: [{op: set, key: strain.channels.RR, value: {name: RR_V, gain: 0}}]
  error: [drive.yaml, key strain.channels.RR.gain, a non-zero gain]
- id: yaml_unknown_format
  edits: [{op: set, key: strain.format, value: xlsx}]
  error: [drive.yaml, key strain.format, "one of csv, erd, mdf, parquet, tdms", "'xlsx'"]
- id: yaml_gps_latitude_only
  edits:
    - {op: delete, key: speed.column}
    - {op: set, key: speed.latitude, value: lat_deg}
  error: [drive.yaml, key speed.longitude, a GPS track (speed.latitude and speed.longitude), nothing]
- id: yaml_epoch_in_speed_only
  edits: [{op: set, key: speed.epoch, value: true}]
  error: [drive.yaml, key speed.epoch, epoch times in the strain source too]
- id: yaml_guesses_not_confirmed
  edits: [{op: set, key: guessed, value: [strain.gauges, speed.unit]}]
  error: [drive.yaml, key guessed, no unchecked guesses, "2 to check: strain.gauges, speed.unit"]
- id: strain_unit_row_disagrees
  # the logger's unit row says mV, drive.yaml says V
  edits:
    - {op: replace, file: strain.csv, old: "time_s,FL_V,FR_V,RL_V,RR_V\n", new: "time_s,FL_V,FR_V,RL_V,RR_V\ns,mV,mV,mV,mV\n", count: 1}
    - {op: set, key: strain.csv, value: {units_line: 2}}
  error: [strain.csv, channel FL_V, "the unit 'V' that", key strain.unit, "'mV' in the file's channel metadata (set strain.unit: mV"]

# --- ISO 8601 text timestamps (issue 16) ------------------------------------------------
- id: speed_iso_text_declared_as_numbers
  edits: [{op: copy, src: files/speed_iso.csv, file: speed.csv}]
  error: [speed.csv, "row 2, column time_s", a number, "'2026-12-01T09:30:00.000+01:00'", "set the source's time_format: iso8601"]
- id: speed_iso_column_mixing_zones
  edits:
    - {op: copy, src: files/speed_iso.csv, file: speed.csv}
    - {op: set, key: speed.time_format, value: iso8601}
    - {op: cells, file: speed.csv, column: time_s, lines: [100, 100], value: "2026-12-01T09:30:09.800"}
  error: [speed.csv, "row 100, column time_s", one timestamp format per column, "'2026-12-01T09:30:09.800'", a column mixing formats]
- id: speed_iso_unparseable_row
  edits:
    - {op: copy, src: files/speed_iso.csv, file: speed.csv}
    - {op: set, key: speed.time_format, value: iso8601}
    - {op: cells, file: speed.csv, column: time_s, lines: [57, 57], value: "09:30:05.500"}
  error: [speed.csv, "row 57, column time_s", an ISO 8601 timestamp like, "speed.time_format: iso8601", "'09:30:05.500' (fix the row"]
- id: speed_iso_no_such_date
  edits:
    - {op: copy, src: files/speed_iso.csv, file: speed.csv}
    - {op: set, key: speed.time_format, value: iso8601}
    - {op: cells, file: speed.csv, column: time_s, lines: [31, 31], value: "2026-13-01T09:30:02.900+01:00"}
  error: [speed.csv, "row 31, column time_s", a valid date and time, no such date]
- id: speed_iso_clock_not_matched_to_strain
  # absolute timestamps need an absolute strain clock to be matched with
  edits:
    - {op: copy, src: files/speed_iso.csv, file: speed.csv}
    - {op: set, key: speed.time_format, value: iso8601}
  error: [drive.yaml, key speed.epoch, epoch times in the strain source too]
- id: yaml_iso_with_epoch_false
  edits:
    - {op: set, key: speed.time_format, value: iso8601}
    - {op: set, key: speed.epoch, value: false}
  error: [drive.yaml, key speed.epoch, ISO 8601 timestamps are absolute times]
- id: yaml_iso_bad_time_zone
  edits:
    - {op: set, key: speed.time_format, value: iso8601}
    - {op: set, key: speed.time_zone, value: CET}
  error: [drive.yaml, key speed.time_zone, "UTC or an offset like +01:00", "'CET'"]
- id: speed_unit_row_without_units_line
  # a logger's unit row under the header, drive.yaml not told
  edits:
    - {op: replace, file: speed.csv, old: "time_s,speed_kmh\n", new: "time_s,speed_kmh\ns,km/h\n", count: 1}
  error: [speed.csv, "row 2, column time_s", a number, "'s' (a unit row? set csv.units_line: 2 in drive.yaml)"]

# --- GPS track as the speed source (issue 16) -------------------------------------------
- id: gps_tunnel_bridged
  # 3.1 s of fixes lost (rows 12.1-15.0 s missing) with 1.5 m fix noise: bridged, counted
  edits:
    - {op: copy, src: files/gps_tunnel.csv, file: gps.csv}
    - {op: set, key: speed, value: {file: gps.csv, time: time_s, latitude: lat_deg, longitude: lon_deg}}
  warning: [GPS gap bridged, speed_mps, 619 samples flagged]
  quality: {check: GPS gap bridged, column: speed_mps, n_affected: 619}
- id: gps_tunnel_beyond_limit
  params: {ingest: {max_gps_gap_s: 2.0}}
  edits:
    - {op: copy, src: files/gps_tunnel.csv, file: gps.csv}
    - {op: set, key: speed, value: {file: gps.csv, time: time_s, latitude: lat_deg, longitude: lon_deg}}
  warning: [GPS gap beyond limit, speed_mps, 619 samples flagged]
  quality: {check: GPS gap beyond limit, column: speed_mps, n_affected: 619}
- id: yaml_gps_smoothing_window_is_gone
  edits:
    - {op: copy, src: files/gps_tunnel.csv, file: gps.csv}
    - {op: set, key: speed, value: {file: gps.csv, time: time_s, latitude: lat_deg, longitude: lon_deg, smoothing_s: 3}}
  error: [drive.yaml, key speed.smoothing_s, "Kalman/RTS smoother", delete the key]

# --- mistyped ids: the nearest existing one (issue 16) ----------------------------------
- id: yaml_vehicle_typo
  edits: [{op: set, key: vehicle, value: sample-sedn}]
  error: [drive.yaml, key vehicle, "'sample-sedn'", "did you mean 'sample-sedan'?"]
- id: yaml_gauge_typo
  edits: [{op: set, key: strain.gauges.RL, value: G-RL-1}]
  error: [drive.yaml, key strain.gauges.RL, "'G-RL-1'", "did you mean 'G-RL-01'?"]
- id: params_drive_typo
  # the drive id mistyped in params.yaml: params.yaml is named, not a missing drive.yaml
  params: {drives: [tinny]}
  command: args
  args: [--root, "{root}", stage, ingest]
  error: [params.yaml, key drives (entry 1), "raw/drives/tinny", no such folder, "did you mean 'tiny'?"]
- id: gps_track_in_radians
  # the logger writes latitude/longitude in radians; read as degrees the drive is ~50x too short
  edits:
    - {op: copy, src: files/gps_tunnel.csv, file: gps.csv}
    - {op: scale, file: gps.csv, column: lat_deg, factor: 0.017453292519943295}
    - {op: scale, file: gps.csv, column: lon_deg, factor: 0.017453292519943295}
    - {op: set, key: speed, value: {file: gps.csv, time: time_s, latitude: lat_deg, longitude: lon_deg}}
  error: [gps.csv, "columns lat_deg, lon_deg", a GPS track in degrees, "in radians", "set speed.latitude and speed.longitude gain: 57.29577951"]
- id: gps_integer_degrees
  # a CAN/u-blox logger's integer degrees x 1e7
  edits:
    - {op: copy, src: files/gps_tunnel.csv, file: gps.csv}
    - {op: scale, file: gps.csv, column: lat_deg, factor: 1.0e+7}
    - {op: set, key: speed, value: {file: gps.csv, time: time_s, latitude: lat_deg, longitude: lon_deg}}
  error: [gps.csv, "row 2, column lat_deg", a latitude in degrees within, "degrees x 1e7", "set speed.latitude: {name: lat_deg, gain: 1.0e-7}"]
