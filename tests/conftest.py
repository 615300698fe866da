"""Test tiers.

* default (``pytest``): every test not marked ``slow`` (pyproject.toml's ``addopts``).
* fast (``pytest -m "not slow and not e2e"``): the edit-test loop, under 60 s on two cores.
  It leaves out the tests marked ``e2e`` here: whole subcommands, design studies, worker or
  forked processes, full mission solves and every other test that took 0.6 s or more in
  ``pytest --durations=0`` (measured 2026-12-22 on the 2-core machine at load average 3-5:
  84 of the functions below took 329 s of the 357 s default run, the rest 21 s; the
  subprocess test of test_runtime was added since).
* slow (``pytest -m slow``): heavier checks, deselected by default.

The ``e2e`` marks are kept in this one table rather than as decorators in the test files, so
that the tiers can be re-balanced without touching the tests. A function named here that no
longer exists is reported by ``test_e2e_table_names_existing_tests`` (tests/test_tiers.py).
"""

from __future__ import annotations

import os

import pytest

from propsched.config import (
    ENV_NAMES,
    RunConfig,
    process_config,
    set_process_config,
    to_environment,
    use,
)

#: test module (without ``.py``) -> its test functions (every parametrisation) in the e2e tier
E2E: dict[str, tuple[str, ...]] = {
    "test_aircraft_chain": (
        "test_electric_trainer_chain",
    ),
    "test_api": (
        "test_example_design_campbell_schedule",
        "test_schedule_accepts_load_nogo_and_matches_the_cli",
        "test_schedule_baselines_through_the_api_are_the_cli_csvs",
    ),
    "test_bem_blocks": (
        "test_blocks_equal_one_batch",
    ),
    "test_cli_analyze": (
        "test_analyze_sweeps_ranges_rpm_and_J_and_plots",
        "test_analyze_trims_the_schedule_takeoff_point_and_names_the_binding_bound",
        "test_analyze_user_errors_are_one_line_exit_2",
        "test_ranges_reject_bad_steps",
    ),
    "test_cli_exit": (
        "test_a_run_prints_everything_and_writes_complete_files",
        "test_exit_codes_and_messages_come_through",
    ),
    "test_cli_polars": (
        "test_polars_show_prints_every_re_and_plots",
    ),
    "test_compare_runs": (
        "test_design_pareto_must_be_byte_identical",
        "test_perturbed_csv_and_summary_are_reported",
    ),
    "test_dask_faults": (
        "test_no_worker_is_a_one_line_error_after_a_timeout",
    ),
    "test_design_checkpoint": (
        "test_dask_local_cluster_equals_serial",
        "test_interrupted_study_resumes_to_the_same_outputs",
        "test_killed_cli_study_resumes_with_the_same_front",
        "test_resuming_a_finished_study_recomputes_nothing",
    ),
    "test_design_margin": (
        "test_design_problem_nogo_column_is_the_margin_of_the_mil_blade",
        "test_reduced_constraint_binds_where_the_full_sweep_has_a_band",
        "test_whole_operating_range_binds_and_batch_is_per_design",
    ),
    "test_design_problem": (
        "test_fast_takeoff_search_matches_reference",
    ),
    "test_design_requirements": (
        "test_bundled_paper_file_given_explicitly_gives_the_same_front",
        "test_default_study_matches_the_hard_wired_one",
    ),
    "test_design_study": (
        "test_a_failing_run_stops_the_runs_beside_it",
        "test_cli_small_study",
        "test_figures_on_workers_equal_serial",
        "test_outputs_and_same_seed_byte_identical",
        "test_single_run_population_parallel_equals_serial",
        "test_small_budget_run_finds_feasible_designs",
    ),
    "test_forked": (
        "test_the_child_dies_with_its_parent",
        "test_the_schedule_command_writes_the_same_files_with_and_without_fork",
    ),
    "test_polar_setting_files": (
        "test_a_schedule_records_the_physics_it_was_solved_with",
    ),
    "test_schedule_parallel_modes": (
        "test_both_modes_at_once_equal_the_serial_result",
        "test_diagnose_takes_what_was_computed_ahead_only_where_it_is_its_own",
    ),
    "test_schedule_powertrain": (
        "test_cli_fuel_objective_reports_shaft_and_fuel_savings_vs_each_baseline",
        "test_motor_limits_hold_at_every_step",
    ),
    "test_schedule_reach_recovery": (
        "test_edge_missions_reached_by_the_search_are_never_refused",
        "test_designed_propeller_takeoff_is_flown_not_refused",
    ),
    "test_design_mission_pick": (
        "test_points_search_visits_the_paper_designs_and_picks_no_worse",
    ),
    "test_fuzz_inputs": (
        "test_bad_options_fail_cleanly",
        "test_corrupted_mission_csv_fails_cleanly",
        "test_corrupted_propeller_json_fails_cleanly",
        "test_hostile_input_files_fail_before_parsing",
    ),
    "test_import_graph": (
        "test_no_import_circle_between_modules",
        "test_no_import_circle_between_subpackages",
        "test_starting_a_light_subcommand_loads_no_heavy_library",
        "test_the_graph_is_read_from_the_source",
    ),
    "test_envelope": (
        "test_schedule_takes_its_limits_from_the_propeller_file_unless_an_option_is_given",
    ),
    "test_assignment": (
        "test_takeoff_the_climb_level_cannot_fly_gets_another_level",
    ),
    "test_output_folders": (
        "test_a_full_disk_is_one_line_exit_2_and_no_partial_output",
        "test_a_failed_run_leaves_no_folder_made_for_its_lock",
        "test_a_rerun_leaves_no_result_of_the_earlier_run",
        "test_a_rerun_replaces_the_files_of_an_existing_folder",
        "test_a_second_run_on_the_same_folder_is_refused",
        "test_an_interrupted_write_leaves_no_mission_folder",
        "test_leftovers_of_a_killed_run_are_cleaned",
    ),
    "test_parallel": (
        "test_bad_engine_settings_are_user_errors",
        "test_dask_local_cluster_equals_serial",
        "test_process_pool_equals_serial",
    ),
    "test_polar_shipping": (
        "test_shipped_values_match_a_fresh_build",
    ),
    "test_report": (
        "test_every_figure_is_embedded_and_every_table_listed",
    ),
    "test_runtime": (
        "test_a_fresh_process_is_configured_by_the_command_not_by_the_library",
    ),
    "test_schedule_batch": (
        "test_a_failing_mission_does_not_stop_the_batch",
        "test_dask_batch_equals_in_process_batch",
        "test_plots_none_writes_every_table_and_no_figure",
        "test_running_a_folder_twice_does_not_read_its_own_outputs",
    ),
    "test_schedule_branch": (
        "test_coupled_branch_and_bound_matches_exhaustive_enumeration",
        "test_enumeration_finds_the_better_side_where_nearest_edge_is_not_optimal",
        "test_uncoupled_enumeration_equals_per_step_brute_force_over_allowed_rpm",
    ),
    "test_schedule_checks": (
        "test_a_fixed_baseline_inside_a_band_binds_multi_only_without_bands",
        "test_a_thrust_error_above_tolerance_is_a_printed_failure",
        "test_an_infeasible_baseline_does_not_break_the_chain",
        "test_an_unreachable_fixed_baseline_does_not_break_the_chain",
        "test_only_the_baseline_asked_for_is_an_error",
        "test_random_missions_multi_never_worse_than_three",
    ),
    "test_schedule_internal_errors": (
        "test_cli_exits_1_with_the_message_on_an_injected_callback_fault",
    ),
    "test_schedule_nlp": (
        "test_per_step_nlp_optimum_equals_brute_force_within_0p1_percent",
    ),
    "test_schedule_polish": (
        "test_polish_lowers_the_exact_energy_and_is_recorded",
        "test_verification_still_compares_the_nlps_own_solution",
        "test_exact_side_check_takes_the_band_side_the_smooth_model_got_wrong",
        "test_multi_needs_no_more_power_than_three_at_any_step",
    ),
    "test_schedule_random": (
        "test_an_infeasible_mission_is_reported_as_a_failure",
        "test_random_missions_are_seeded_and_inside_the_envelope",
        "test_three_small_random_missions_match_the_brute_force",
    ),
    "test_schedule_reach": (
        "test_max_reachable_thrust_matches_a_grid_search",
        "test_three_speed_level_capped_by_another_step_names_it",
        "test_unreachable_message_quotes_the_true_maximum",
    ),
    "test_schedule_run": (
        "test_bad_options_and_files",
        "test_baselines_in_one_run_each_with_csv_economy_and_flags",
        "test_rate_limits_are_obeyed",
        "test_schedule_both_modes_end_to_end",
        "test_single_mode_and_no_bands",
    ),
    "test_structure_beam": (
        "test_non_rotating_double_tapered_cantilever_within_one_percent",
        "test_uniform_rotating_cantilever_matches_wright_1982_first_three_flap_modes",
    ),
    "test_structure_campbell": (
        "test_cli_campbell_writes_frequencies_nogo_and_plots",
    ),
    "test_schedule_fleet": (
        "test_summary_only_writes_the_totals_of_the_full_batch",
        "test_bands_found_once_for_the_batch_equal_the_jobs_own",
        "test_summary_only_of_one_mission_writes_no_mission_folder",
    ),
    "test_structure_physics": (
        "test_campbell_finds_every_crossing_an_every_frequency_search_finds",
        "test_rotating_twisted_tapered_blade_with_torsion_matches_pybmodes",
    ),
}


#: (test module, module-scoped fixture): every test using the fixture is in the e2e tier (the
#: fixture runs whole commands or studies: a design study, a design + schedule + report)
E2E_FIXTURES = {("test_design_study", "small_runs"), ("test_report", "run_dir"),
                ("test_schedule_savings", "run")}


def pytest_collection_modifyitems(config, items):
    mark = pytest.mark.e2e
    for item in items:
        module = item.path.stem
        name = getattr(item, "originalname", None) or item.name.split("[")[0]
        if name in E2E.get(module, ()) or any(
                (module, f) in E2E_FIXTURES for f in getattr(item, "fixturenames", ())):
            item.add_marker(mark)


#: the variables a run configuration travels in (commands/main.py exports them to workers)
RUN_ENV_NAMES = (*ENV_NAMES, "PROPSCHED_THREADS")


@pytest.fixture(autouse=True)
def no_leaked_run_configuration():
    """Every test gives back the process RunConfig and the PROPSCHED_* variables it found:
    a test that leaves them changed fails at its teardown, naming what it changed (and they
    are put back, so that the tests after it are not run under its physics)."""
    config = process_config()
    environ = {name: os.environ.get(name) for name in RUN_ENV_NAMES}
    yield
    leaked = []
    if process_config() != config:
        leaked.append(f"process config {process_config()} (was {config})")
        set_process_config(config)
    for name, value in environ.items():
        if os.environ.get(name) != value:
            leaked.append(f"${name}={os.environ.get(name)!r} (was {value!r})")
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
    assert not leaked, "the test leaked run state: " + "; ".join(leaked)


#: the polar physics before issue 22 (the paper's station Re, Prandtl-Glauert on the whole
#: table, the Ncrit-9 database): the setting some tests' constructed cases and expected
#: figures were derived with
FORMER_POLARS = RunConfig(reynolds="station", compressibility="prandtl-glauert", ncrit=9.0)


@pytest.fixture
def former_polars(monkeypatch):
    """Run a test under :data:`FORMER_POLARS`, in this process (``config.use``) and in the
    command-line processes it starts (the ``PROPSCHED_*`` variables the commands layer reads)."""
    for name, value in to_environment(FORMER_POLARS).items():
        monkeypatch.setenv(name, value)
    with use(FORMER_POLARS):
        yield
