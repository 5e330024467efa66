# The malformed-input corpus: one defect per file (the file's first line says which).
# For each file: where the (single) problem is reported, 1-based, the field path, and fragments
# of the message that must appear (what is wrong, and the fix). `dpctl validate FILE` exits 2.
# Checked by tests/test_errors.py.

# --- YAML syntax and file-level errors ------------------------------------------------------
scenario/syntax_tab_indent.yaml: {line: 16, col: 1, field: "", message: ["tab character", "spaces"]}
scenario/syntax_unclosed_list.yaml: {line: 10, col: 10, field: "", message: ["'[' is not closed", "add ']'"]}
scenario/syntax_unclosed_mapping.yaml: {line: 9, col: 10, field: "", message: ["'{' is not closed", "add '}'"]}
scenario/syntax_unclosed_quote.yaml: {line: 2, col: 7, field: "", message: ["quote is not closed"]}
scenario/syntax_bad_indent.yaml: {line: 12, col: 2, field: "", message: ["indentation", "sibling keys"]}
scenario/syntax_colon_in_value.yaml: {line: 2, col: 11, field: "", message: ["unexpected ':'", "quotes"]}
scenario/syntax_undefined_alias.yaml: {line: 16, col: 9, field: "", message: ["undefined alias 'step'", "anchor &name"]}
scenario/syntax_two_documents.yaml: {line: 20, col: 1, field: "", message: ["second YAML document", "exactly one"]}
scenario/syntax_unknown_tag.yaml: {line: 11, col: 6, field: "", message: ["unsupported YAML tag '!meters'", "remove it"]}
scenario/syntax_python_tag.yaml: {line: 2, col: 7, field: "", message: ["unsupported YAML tag '!!python/object/apply:os.system'"]}
scenario/syntax_empty.yaml: {line: 1, col: 1, field: "", message: ["no YAML data", "expected a mapping"]}
scenario/syntax_top_level_list.yaml: {line: 2, col: 1, field: "", message: ["expected a YAML mapping", "got a list"]}
scenario/syntax_not_utf8.yaml: {line: 2, col: 10, field: "", message: ["not UTF-8", "save the file as UTF-8"]}

# --- duplicate keys (PyYAML would keep the last one silently) -------------------------------
scenario/duplicate_top_level.yaml: {line: 20, col: 1, field: simulation, message: ["duplicate key 'simulation'", "first given on line 14", "delete one"]}
scenario/duplicate_nested.yaml: {line: 17, col: 3, field: simulation.dt_s, message: ["duplicate key 'dt_s'", "first given on line 16"]}
scenario/duplicate_flow.yaml: {line: 9, col: 27, field: controller.gains.k1, message: ["duplicate key 'k1'", "first given on line 9"]}

# --- unknown keys, with did-you-mean -----------------------------------------------------------
scenario/unknown_section_typo.yaml: {line: 14, col: 1, field: simulaton, message: ["unknown key 'simulaton'", "did you mean 'simulation'?"]}
scenario/unknown_nested_typo.yaml: {line: 8, col: 3, field: controller.r0, message: ["unknown key 'r0'", "did you mean 'r0_m'?"]}
scenario/unknown_criterion.yaml: {line: 19, col: 3, field: criteria.eps_mm, message: ["unknown key 'eps_mm'", "did you mean 'eps_m'?"]}
scenario/unknown_gain.yaml: {line: 9, col: 62, field: controller.gains.k9, message: ["unknown key 'k9'", "allowed keys: k1, k2, k3, k4, k5, ku, kr"]}
scenario/unknown_top_level.yaml: {line: 20, col: 1, field: author, message: ["unknown key 'author'", "allowed keys: name, description"]}

# --- wrong types -------------------------------------------------------------------------------
scenario/type_string_for_number.yaml: {line: 15, col: 15, field: simulation.duration_s, message: ["must be a number", "(got 'twenty')"]}
scenario/type_bool_for_number.yaml: {line: 11, col: 6, field: initial.x, message: ["must be a number", "(got true)"]}
scenario/type_bad_bool.yaml: {line: 7, col: 18, field: controller.knows_current, message: ["must be true or false", "(got 'maybe')"]}
scenario/type_scalar_for_section.yaml: {line: 9, col: 10, field: controller.gains, message: ["must be a mapping", "(got 4)"]}
scenario/type_empty_section.yaml: {line: 10, col: 9, field: initial, message: ["is empty", "expected a mapping"]}
scenario/type_list_for_number.yaml: {line: 5, col: 18, field: current.direction_deg, message: ["must be a number", "(got a list)"]}
scenario/type_number_for_name.yaml: {line: 2, col: 7, field: name, message: ["must be text", "(got 2024)", "quotes"]}
scenario/type_float_for_int.yaml: {line: 17, col: 21, field: simulation.max_events_per_s, message: ["must be a whole number", "(got 2.5)"]}
scenario/type_bad_choice.yaml: {line: 9, col: 22, field: controller.velocity_feedback, message: ["must be one of relative, ground, worst_case", "did you mean 'ground'?"]}

# --- out-of-range values ---------------------------------------------------------------------
scenario/range_negative_mass.yaml: {line: 21, col: 8, field: vehicle.m11, message: ["must be > 0", "(got -5.5)"]}
scenario/range_zero_inertia.yaml: {line: 21, col: 8, field: vehicle.m33, message: ["must be > 0", "(got 0)"]}
scenario/range_positive_drag.yaml: {line: 21, col: 7, field: vehicle.Xu, message: ["must be <= 0", "(got 2.3)"]}
scenario/range_indefinite_inertia.yaml: {line: 21, col: 8, field: vehicle.m23, message: ["singular or indefinite", "|m23| < 0.7445"]}
scenario/range_step_ge_duration.yaml: {line: 16, col: 9, field: simulation.dt_s, message: ["must be smaller than duration_s (20 s)", "dt_s: 0.001"]}
scenario/range_zero_step.yaml: {line: 16, col: 9, field: simulation.dt_s, message: ["must be > 0", "(got 0)"]}
scenario/range_r0_zero.yaml: {line: 8, col: 9, field: controller.r0_m, message: ["must be > 0", "(got 0)"]}
scenario/range_r0_negative.yaml: {line: 8, col: 9, field: controller.r0_m, message: ["must be > 0", "(got -0.1)"]}
scenario/range_nan.yaml: {line: 11, col: 6, field: initial.x, message: ["finite number", "(got .nan)"]}
scenario/range_inf.yaml: {line: 15, col: 15, field: simulation.duration_s, message: ["finite number", "(got .inf)"]}
scenario/range_negative_inf.yaml: {line: 5, col: 18, field: current.direction_deg, message: ["finite number", "(got -.inf)"]}
scenario/range_nan_string.yaml: {line: 13, col: 12, field: initial.psi_deg, message: ["finite number", "(got 'nan')"]}
scenario/range_negative_speed.yaml: {line: 4, col: 14, field: current.speed_mps, message: ["must be >= 0", "(got -0.1)"]}
scenario/range_event_tolerance.yaml: {line: 17, col: 22, field: simulation.event_tolerance_s, message: ["must be <= 1e-09", "(got 0.001)"]}
scenario/range_eps_below_r0.yaml: {line: 19, col: 10, field: criteria.eps_m, message: ["at least controller.r0_m (0.15 m)", "got 0.1 m"]}
scenario/range_two_eps.yaml: {line: 20, col: 12, field: criteria.r_eps_m, message: ["either eps_m or r_eps_m, not both"]}
scenario/range_zero_hold.yaml: {line: 6, col: 48, field: current.variation.hold_s, message: ["must be > 0", "(got 0)"]}

# --- the paper's gain constraints (k3 > 1, the others > 0) -----------------------------------
scenario/gain_k3_equal_1.yaml: {line: 9, col: 31, field: controller.gains.k3, message: ["must be > 1", "got 1;", "allow_gain_violations: true"]}
scenario/gain_k3_below_1.yaml: {line: 9, col: 31, field: controller.gains.k3, message: ["must be > 1", "got 0.5", "allow_gain_violations: true"]}
scenario/gain_k1_zero.yaml: {line: 9, col: 15, field: controller.gains.k1, message: ["must be > 0", "got 0;", "allow_gain_violations: true"]}
scenario/gain_kr_negative.yaml: {line: 9, col: 59, field: controller.gains.kr, message: ["must be > 0", "got -5", "allow_gain_violations"]}
scenario/gain_block_style.yaml: {line: 11, col: 9, field: controller.gains.k4, message: ["must be > 0", "got -4"]}

# --- what the controller knows -----------------------------------------------------------------
scenario/known_current_missing.yaml: {line: 4, col: 18, field: controller.knows_current, message: ["no current section", "add current:", "knows_current: false"]}
scenario/unknown_current_no_vmax.yaml: {line: 6, col: 1, field: controller.vmax_mps, message: ["knows_current is false", "add vmax_mps"]}

# --- missing keys ------------------------------------------------------------------------------
scenario/missing_section.yaml: {line: 2, col: 1, field: initial, message: ["missing required key 'initial'"]}
scenario/missing_nested.yaml: {line: 10, col: 1, field: initial.y, message: ["missing required key 'y'", "initial y position"]}
scenario/missing_name.yaml: {line: 2, col: 1, field: name, message: ["missing required key 'name'"]}

# --- sweep files -------------------------------------------------------------------------------
sweep/sweep_syntax_error.yaml: {line: 13, col: 37, field: "", message: ["'[' is not closed"]}
sweep/sweep_duplicate_key.yaml: {line: 12, col: 3, field: sweep.combine, message: ["duplicate key 'combine'", "first given on line 11"]}
sweep/sweep_unknown_key.yaml: {line: 11, col: 3, field: sweep.combin, message: ["unknown key 'combin'", "did you mean 'combine'?"]}
sweep/sweep_bad_combine.yaml: {line: 11, col: 12, field: sweep.combine, message: ["grid, zip, random", "did you mean 'grid'?"]}
sweep/sweep_not_a_mapping.yaml: {line: 3, col: 3, field: sweep, message: ["must be a mapping"]}
sweep/sweep_unknown_path.yaml: {line: 13, col: 5, field: sweep.vary.current.directon_deg, message: ["current.directon_deg", "did you mean 'current.direction_deg'?"]}
sweep/sweep_reserved_path.yaml: {line: 13, col: 5, field: sweep.vary.name, message: ["cannot be varied"]}
sweep/sweep_range_step_zero.yaml: {line: 14, col: 34, field: sweep.vary.controller.gains.k1.range, message: ["step", "0"]}
sweep/sweep_range_wrong_way.yaml: {line: 14, col: 34, field: sweep.vary.controller.gains.k1.range, message: ["step -0.1", "flip its sign"]}
sweep/sweep_axis_two_kinds.yaml: {line: 13, col: 28, field: sweep.vary.current.direction_deg, message: ["exactly one of values", "values, range"]}
sweep/sweep_empty_values.yaml: {line: 13, col: 37, field: sweep.vary.current.direction_deg.values, message: ["at least 1"]}
sweep/sweep_distribution_with_grid.yaml: {line: 13, col: 43, field: sweep.vary.current.direction_deg.distribution, message: ["combine: random"]}
sweep/sweep_random_no_seed.yaml: {line: 3, col: 3, field: sweep, message: ["seed"]}
sweep/sweep_zip_unequal.yaml: {line: 14, col: 5, field: sweep.vary.controller.gains.k1, message: ["equal length", "3", "2"]}
sweep/sweep_base_missing_file.yaml: {line: 4, col: 9, field: sweep.base, message: ["no-such-scenario.yaml", "does not exist"]}
sweep/sweep_base_wrong_type.yaml: {line: 4, col: 9, field: sweep.base, message: ["must be text or a mapping", "(got 5)"]}
sweep/sweep_inline_base_bad_gain.yaml: {line: 8, col: 35, field: sweep.base.controller.gains.k3, message: ["must be > 1", "allow_gain_violations"]}
sweep/sweep_inline_base_no_vmax.yaml: {line: 6, col: 5, field: sweep.base.controller.vmax_mps, message: ["knows_current is false", "add vmax_mps"]}
sweep/sweep_row_invalid.yaml: {line: 13, col: 39, field: sweep.vary, message: ["row 3", "not a valid scenario", "current.speed_mps"]}
sweep/sweep_row_nan.yaml: {line: 13, col: 41, field: sweep.vary, message: ["not a valid scenario", "finite"]}
sweep/sweep_row_gain_violation.yaml: {line: 14, col: 39, field: sweep.vary, message: ["not a valid scenario", "controller.gains.k3", "must be > 1"]}
