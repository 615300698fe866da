"""The CLI's flags for the library's parameters: a library error names the Python argument
or limit at fault (:attr:`propsched.errors.UserError.parameters`), and the CLI prints it
restated with the flag the user typed (:func:`in_cli_terms`, called where
:func:`propsched.commands.main.main` catches the error). No heavy imports: it runs on the
error path of every subcommand."""

from __future__ import annotations

from propsched.errors import UserError

#: the CLI flag of each library parameter (Python argument or limit name) a library error
#: names (:attr:`propsched.errors.UserError.parameters`): the CLI restates the error with
#: these, so its one line names the flag the user typed
FLAGS = {
    # operating limits (schedule.limits.Limits, envelope.resolve) and the Campbell range
    "rpm_min": "--rpm-min", "rpm_max": "--rpm-max",
    "beta75_min_rad": "--beta75-min-deg", "beta75_max_rad": "--beta75-max-deg",
    "beta75_min": "--beta75-min-deg", "beta75_max": "--beta75-max-deg",
    "tip_mach_max": "--tip-mach-max", "max_rpm_step": "--max-rpm-step",
    "max_pitch_step_rad": "--max-pitch-step",
    "operating_range": "--operating-range",
    # analyze (analysis.performance_columns, api.analyze)
    "altitude_m": "--altitude", "rpm_range": "--rpm-min/--rpm-max",
    "rpm": "--rpm", "velocity_mps": "--velocity", "J": "--J", "beta75_deg": "--beta75-deg",
    "pitch_offset_deg": "--pitch-offset-deg", "thrust_N": "--thrust-N",
    "beta75_range_deg": "--beta75-min-deg/--beta75-max-deg",
    "beta75_range_deg[0]": "--beta75-min-deg", "beta75_range_deg[1]": "--beta75-max-deg",
    # campbell
    "rpm_step": "--rpm-step", "modes": "--modes", "orders": "--orders", "margin": "--margin",
    "blades": "--blades", "sections": "--sections",
    # design
    "algorithms": "--algorithms", "seeds": "--seeds", "pop": "--pop", "gen": "--gen",
    "seed": "--seed", "workers": "--workers", "scheduler": "--scheduler", "pick": "--pick",
    "resume": "--resume", "out": "--out", "requirements": "--requirements",
    # schedule
    "levels": "--levels", "baselines": "--baseline", "reference_rpm": "--reference-rpm",
    "past_tip_mach": "--baseline-past-tip-mach", "bands": "--nogo", "mode": "--mode",
    "objective": "--objective", "powertrain": "--powertrain",
    # the run's physics and resources (config.RunConfig)
    "compressibility": "--compressibility", "polars": "--polars", "ncrit": "--ncrit",
}


def in_cli_terms(exc: UserError) -> UserError:
    """``exc`` restated with the CLI's flags (:data:`FLAGS`) for the parameters it names."""
    return exc.renamed(FLAGS)


def restate(text: str, parameters: tuple[str, ...] | None = None) -> str:
    """A library text that is not an exception (a reason or fix in summary.json, a note)
    restated with the CLI's flags for ``parameters`` (default: the operating limits,
    :data:`propsched.schedule.limits.LIMIT_PARAMETERS`)."""
    if parameters is None:
        from propsched.schedule.limits import LIMIT_PARAMETERS as parameters
    return str(UserError(text, parameters=parameters).renamed(FLAGS))
