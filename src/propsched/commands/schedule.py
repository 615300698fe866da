"""``propsched schedule MISSION.csv ...``: the minimum-energy rpm and pitch schedule of one
mission (:func:`propsched.api.schedule_mission`), or of a batch of missions on one
engine; writes the CSVs, summary.json and figures and prints the headline numbers."""

from __future__ import annotations

import argparse
import math
import sys
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from propsched import runtime
from propsched.api import schedule_mission
from propsched.commands.common import print_table
from propsched.commands.flags import in_cli_terms, restate
from propsched.commands.fleet import BATCH_TOTALS, batch_totals
from propsched.commands.forked import Forked, Ready, SharedQueue, can_fork
from propsched.commands.schedule_options import RENAMED_OPTIONS
from propsched.compressibility import check_tip_mach_limit
from propsched.config import RunConfig, use
from propsched.config import current as current_config
from propsched.errors import UserError
from propsched.geometry import load_propeller
from propsched.io import (
    check_output_dir,
    output_lock,
    staged_folder,
    write_csv_atomic,
    write_json_atomic,
)
from propsched.io.folders import folder_name
from propsched.parallel import EngineLost, engine
from propsched.schedule import baselines as fixed
from propsched.schedule import export
from propsched.schedule.branch import load_bands
from propsched.schedule.diagnostics import diagnose, diagnostics_lines
from propsched.schedule.limits import Limits, limits_for, provenance_line
from propsched.schedule.mission import load_mission
from propsched.schedule.result import PAPER, ScheduleResult


def _reject_renamed(args: argparse.Namespace) -> None:
    for old, new in RENAMED_OPTIONS.items():
        if getattr(args, old.lstrip("-").replace("-", "_"), None) is not None:
            raise UserError(f"{old} was renamed to {new} (blade angle at 75 % radius)")


#: the option that sets each :class:`~propsched.schedule.limits.Limits` parameter
LIMIT_OPTIONS = {"rpm_min": "--rpm-min", "rpm_max": "--rpm-max",
                 "beta75_min_rad": "--beta75-min-deg", "beta75_max_rad": "--beta75-max-deg",
                 "tip_mach_max": "--tip-mach-max", "max_rpm_step": "--max-rpm-step",
                 "max_pitch_step_rad": "--max-pitch-step"}


def limits_from_args(args: argparse.Namespace, prop) -> Limits:
    """The :class:`~propsched.schedule.limits.Limits` of the options given, else of the
    propeller's operating block, else the built-in defaults (:func:`limits_for`, the API's
    rule too; SI; it checks them, and its errors are restated with the option names); a
    tip-Mach limit beyond the compressibility model's range is refused (Mach-corrected runs)."""
    _reject_renamed(args)

    def rad(deg):
        return None if deg is None else math.radians(deg)

    try:
        limits = limits_for(
            prop.operating, rpm_min=args.rpm_min, rpm_max=args.rpm_max,
            beta75_min_rad=rad(args.beta75_min_deg), beta75_max_rad=rad(args.beta75_max_deg),
            tip_mach_max=args.tip_mach_max, max_rpm_step=args.max_rpm_step,
            max_pitch_step_rad=rad(args.max_pitch_step))
    except UserError as exc:
        raise exc.renamed(LIMIT_OPTIONS) from None
    if current_config().compressible:  # the compressibility model's range bounds the limit
        try:
            check_tip_mach_limit(limits.tip_mach_max)
        except ValueError as exc:
            raise UserError(f"--tip-mach-max: {exc}; lower it, or run with "
                            "--compressibility off (Mach-0 polars)") from None
    return limits


@dataclass(frozen=True)
class BaselineOptions:
    """The baseline options as given (plain values: a batch job rebuilds them per mission)."""

    specs: tuple[str, ...] = ()
    levels: str | None = None
    reference_rpm: float | None = None
    past_tip_mach: bool = False


def baseline_options(args: argparse.Namespace) -> tuple[str, BaselineOptions]:
    """``(mode, baseline options)``: ``--baseline`` decides the modes (multi, plus three for
    ``optimal``); without it ``--mode`` does (default both): the library's rule
    (:func:`propsched.schedule.baselines.schedule_modes`), given one of the two options."""
    if args.levels is not None and not args.levels.strip():
        raise UserError("--levels is empty; give NAME=RPM|PCT%|OTHER_LEVEL items, e.g. "
                        "climb=2405,cruise=82%,descent=82%,reference=2405")
    if args.baseline and args.mode is not None:
        raise UserError("give either --mode or --baseline (--mode three is --baseline optimal)")
    mode, specs = fixed.schedule_modes(args.mode, args.baseline or [], args.levels)
    return mode, BaselineOptions(tuple(specs), args.levels, args.reference_rpm,
                                 args.baseline_past_tip_mach)


def build_baselines(opts: BaselineOptions, mission) -> list[fixed.Baseline]:
    """The baselines of the options for one mission (:func:`propsched.schedule.baselines.
    build_baselines`; the schedule builds them again: called to refuse a bad spec before
    anything is solved)."""
    return fixed.build_baselines(opts.specs, mission, levels=opts.levels,
                                 reference_rpm=opts.reference_rpm,
                                 past_tip_mach=opts.past_tip_mach)


def _baseline_arguments(opts: BaselineOptions) -> dict:
    """The keyword arguments of :func:`propsched.api.schedule_mission` for the options."""
    return {"baselines": opts.specs, "levels": opts.levels, "reference_rpm": opts.reference_rpm,
            "past_tip_mach": opts.past_tip_mach}


def default_out_dir(mission_path) -> Path:
    """``<mission folder>/<mission stem>_out``."""
    p = Path(mission_path)
    return p.parent / f"{p.stem}_out"


def write_all(result: ScheduleResult, out_dir, plots: bool = True) -> list[Path]:
    """The result's files (:meth:`ScheduleResult.write`) and, with ``plots``, its figures."""
    written = result.write(out_dir)
    if not plots:
        return written
    # imported when drawing: matplotlib would slow the start of every other subcommand
    from propsched.schedule.plots import plot_all

    return [*written, *plot_all(result, Path(out_dir))]


#: the batch table a batch of missions writes; never read back as a mission
BATCH_SUMMARY = "batch_summary.csv"
#: the names of a schedule folder's results (an earlier run's that a new run into the same
#: folder does not write again are removed: the folder never mixes two runs)
OUTPUT_NAMES = ("schedule_*.csv", "fig*.png", "powertrain_map.png", "summary.json")
#: without --out, the folder (beside the first mission) that gets the batch table
BATCH_DIR = "batch_out"


def mission_paths(items) -> list[Path]:
    """Mission CSV paths from files and/or folders (a folder gives its ``*.csv``, sorted,
    except propsched's own :data:`BATCH_SUMMARY` of an earlier batch)."""
    paths: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(q for q in p.glob("*.csv") if q.is_file() and q.name != BATCH_SUMMARY
                           and not q.name.startswith("."))
            if not found:
                raise UserError(f"{p}: folder holds no mission CSV (*.csv)")
            paths += found
        elif p.is_file():
            paths.append(p)
        else:
            raise UserError(f"mission file not found: {p}")
    stems = [p.stem for p in paths]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise UserError(f"two missions share the name {dup[0]!r}: their output folders would "
                        "collide; rename one")
    return paths


def _pct(x: float) -> str:
    """Percent with two decimals, no '-0.00'; 'n/a' for nan (no like-for-like figure)."""
    if not math.isfinite(x):
        return "n/a"
    return f"{0.0 if abs(x) < 0.005 else x:.2f}%"


def load_powertrain_option(args: argparse.Namespace):
    """The ``--powertrain`` file (None without it), checked against ``--objective``."""
    from propsched.schedule.problem import check_objective

    powertrain = None
    if args.powertrain is not None:
        from propsched.powertrain import load_powertrain

        powertrain = load_powertrain(args.powertrain)
    check_objective(args.objective, powertrain)
    return powertrain


def headline(result: ScheduleResult) -> str:
    """The printed report: energies per mode, band costs, economy beside the paper's."""
    m = result.mission
    lines = [f"mission {m.source or m.name}: {m.n_steps} steps"
             + ("" if m.has_duration else f" (equal steps, {m.duration_s[0]:g} s each for kWh; "
                                          "economy as Eq. 24)"),
             f"propeller {result.propeller_name}; no-go bands: "
             + (", ".join(b.name for b in result.bands) if result.bands else "none")
             + f" [{result.band_source}]", provenance_line(result.limits), ""]
    lines.append(f"{'schedule':<30}{'energy kWh':>12}{'peak kW':>10}{'rpm range':>16}"
                 f"{'NLP solves':>12}{'wall s':>8}")
    for mode, oc in result.modes.items():
        rows = [(f"{mode} (no bands)", oc.table_relaxed)] if result.bands else []
        rows.append((f"{mode}" + (" (bands enforced)" if result.bands else ""), oc.table))
        for k, (name, t) in enumerate(rows):
            solves = f"{oc.problem.n_solves}" if k == len(rows) - 1 else ""
            wall = f"{oc.wall_s:.2f}" if k == len(rows) - 1 else ""
            lines.append(f"{name:<30}{export.kwh(t.energy(oc.dt)):>12.2f}"
                         f"{np.max(t.power) / 1e3:>10.1f}"
                         f"{f'{np.min(t.rpm):.0f}-{np.max(t.rpm):.0f}':>16}{solves:>12}"
                         f"{wall:>8}")
        if oc.recovery is not None:
            rec = oc.recovery
            lines.append(f"  the NLP missed the thrust of step(s) "
                         f"{', '.join(map(str, rec['missed_steps'][:10]))}, reachable in the "
                         f"exact BEM: re-solved, kept the {rec['kept']}"
                         + ("; the exact-BEM table flies them" if "resolved" in rec else "")
                         + (" -- STILL MISSED (a defect, see the checks)" if "defect" in rec
                            else ""))
        if oc.polish is not None and oc.table_nlp is not None:
            gain = oc.table_nlp.energy(oc.dt) - oc.table.energy(oc.dt)
            what = (f"{1000 * export.kwh(gain):.1f} Wh saved, {int(np.sum(oc.polish.accepted))}"
                    f" of {oc.polish.accepted.size} rpm variables moved"
                    if oc.polish.status == "polished" else oc.polish.status)
            if result.objective != "shaft" and oc.polish.status == "polished":
                what += f" (it minimises the {result.objective} objective, not shaft energy)"
            lines.append(f"  exact-BEM rpm polish: {what}")
        if oc.nearest is not None:
            lines.append(f"{'  paper rule: nearest edge':<30}"
                         f"{export.kwh(oc.energy('nearest')):>12.2f}")
        if mode == "three":
            levels = ", ".join(f"{n.split(' ', 1)[1]} {r:.0f}" for n, r in
                               zip(oc.problem.var_names, oc.rpm_var, strict=True))
            lines.append(f"  three levels [rpm]: {levels}")
            if result.assignment is not None:
                lines.append(f"  {result.assignment.headline(m)}")
    for name, fo in result.baselines.items():
        t = fo.table
        e = export.kwh(float(np.sum((t.power * m.duration_s)[fo.reachable])))
        lines.append(f"{name + ' (' + fo.baseline.kind + ')':<30}{e:>12.2f}"
                     f"{np.max(t.power) / 1e3:>10.1f}"
                     f"{f'{np.min(t.rpm):.0f}-{np.max(t.rpm):.0f}':>16}{'-':>12}"
                     f"{fo.wall_s:>8.2f}")
        if fo.level_of_step is not None:
            lines.append("  levels [rpm]: " + ", ".join(
                f"{k} {v:.0f}" for k, v in fo.baseline.levels.rpm.items()))
        lines += [f"  {restate(note)}" for note in fo.notes]
    for mode, info in result.infeasible_baselines.items():
        if mode in result.baselines:
            continue  # a fixed baseline's notes above say it
        name = {"three": "3-speed"}.get(mode, mode)
        lines.append(f"{name} baseline: NOT FEASIBLE at step(s) "
                     f"{', '.join(map(str, info['steps'][:10])) or '?'}"
                     + (f" ({', '.join(info['variables'])})" if info["variables"] else "")
                     + f": {restate(info['reason'])}")
        lines.append(f"  fix: {restate(info['fix'])}; no comparison with it (summary.json "
                     "'infeasible_baselines')")
    for r in result.restarts:
        lines.append(f"  multi re-solved from the {', '.join(r['from'])} solution(s) (worse at "
                     f"step(s) "
                     f"{', '.join(map(str, r['steps'][:10]))}): {r['energy_first_kWh']:.3f} -> "
                     f"{r['energy_restart_kWh']:.3f} kWh, kept the {r['kept']}")
    costs = [c for c in result.band_costs() if c["moved"]]
    if result.bands:
        lines.append("")
        lines.append("energy cost of each no-go band (constrained - relaxed):")
        if not costs:
            lines.append("  none: no relaxed rpm falls inside a band")
        for c in costs:
            moved = ", ".join(f"{v} ({s})" for v, s in zip(c["moved"], c["sides"], strict=True))
            lines.append(f"  {c['mode']:<6}{c['band']:<18}{1000 * c['cost_kWh']:>+10.1f} Wh   "
                         f"moved: {moved}")
    comp = result.comparison()
    if comp:
        # the paper's figures belong to the paper's mission only (a `# reference: paper`
        # header line in the mission CSV, missions/README.md)
        paper = result.mission.reference == "paper"

        def row(label, ours, theirs):
            return f"{label:<44}{ours:>11}" + (f"{theirs:>10}" if paper else "")

        lines.append("")
        lines.append(row("multi vs three-speed", "propsched", "paper"))
        lines.append(row("energy saving, no structural constraint",
                         _pct(comp["energy_saving_unconstrained_percent"]),
                         f"{PAPER['economy_unconstrained_percent']:.2f}%"))
        lines.append(row("energy saving, no-go bands enforced",
                         _pct(comp["energy_saving_constrained_percent"]),
                         f"{PAPER['economy_constrained_percent']:.2f}%"))
        lines.append(row(f"largest step saving, no constraint (step "
                         f"{comp['step_of_max_saving_unconstrained']})",
                         _pct(comp["max_step_saving_unconstrained_percent"]),
                         f"up to {PAPER['max_step_saving_percent']:.0f}%"))
        lines.append(row(f"largest step saving, bands enforced (step "
                         f"{comp['step_of_max_saving']})",
                         _pct(comp["max_step_saving_constrained_percent"]), "-"))
        lines.append(row("peak-power saving", _pct(comp["peak_power_saving_percent"]), "-"))
        lines.append("(saving = -(E_multi - E_3)/E_3, Eq. 22; per step (P_multi - P_3)/P_3, "
                     "Figs. 17/24; each row compares both schedules under the same "
                     "constraints: no bands, or bands enforced on both)")
    comps = result.baseline_comparisons()
    if comps:
        lines.append("")
        lines.append(f"{'multi vs baseline':<24}{'saving':>10}{'with bands':>12}"
                     f"{'largest step':>14}  flags")
        for name, c in comps.items():
            fo = result.baselines[name]
            flags = []
            if fo.over_tip_mach.size:
                flags.append("PAST TIP MACH")
            if fo.in_band:
                flags.append("level in no-go band")
            if c["steps_counted"] < m.n_steps:
                flags.append(f"{m.n_steps - c['steps_counted']} steps unreachable")
            lines.append(f"{name:<24}{_pct(c['energy_saving_unconstrained_percent']):>10}"
                         f"{_pct(c['energy_saving_constrained_percent']):>12}"
                         f"{_pct(c['max_step_saving_constrained_percent']):>14}  "
                         + (", ".join(flags) or "-"))
    if result.powertrain is not None:
        from propsched.schedule.powertrain_report import headline_lines

        lines += headline_lines(result)
    if result.diagnostics:
        lines.append("")
        lines += diagnostics_lines(result.diagnostics)
    return "\n".join(lines)


@dataclass(frozen=True)
class ScheduleJob:
    """One mission of a batch: everything a worker needs (plain, picklable values; paths
    absolute, resolved on the client, so a Dask worker in another folder finds them)."""

    mission: str
    propeller: str | None
    limits: Limits
    mode: str
    nogo: str
    out_dir: str | None  # None: --summary-only, the mission's folder is not written
    run_config: RunConfig = field(default_factory=RunConfig)  # physics (remote workers too)
    baselines: BaselineOptions = BaselineOptions()
    diagnostics: bool = True
    plots: bool = True
    powertrain: str | None = None  # --powertrain (a path or bundled name)
    objective: str = "shaft"
    #: the batch's no-go bands and where they came from, found once on the client (the same
    #: propeller and limits for every mission; None: the job finds them from ``nogo``)
    bands: tuple | None = None
    band_source: str = ""


def _absolute(path) -> str | None:
    return None if path is None else str(Path(path).resolve())


def _absolute_given(spec: str) -> str:
    """A ``given=FILE`` baseline spec with FILE resolved on the client (workers may run in
    another folder); other specs unchanged."""
    kind, _, value = (t.strip() for t in spec.partition("="))
    return (f"{kind}={_absolute(value)}" if kind in ("given", fixed.CONVENTIONAL) and value
            else spec)


def run_schedule_job(job: ScheduleJob) -> dict:
    """Solve one mission and write its folder (staged, so complete or absent); returns its
    headline numbers, or with ``status`` "failed" the one-line reason a user error stopped
    it (runs in a worker process or on a Dask worker), under the client's run configuration."""
    with use(job.run_config):
        return _schedule_job(job)


def _schedule_job(job: ScheduleJob) -> dict:
    row = {"mission": Path(job.mission).stem, "status": "ok", "error": ""}
    try:
        mission = load_mission(job.mission)
        prop = load_propeller(job.propeller)
        if job.bands is not None:
            bands, source = list(job.bands), job.band_source
        else:
            bands, source = load_bands(job.nogo, prop, job.propeller,
                                       rpm_range=(job.limits.rpm_min, job.limits.rpm_max))
        powertrain = load_powertrain_option(argparse.Namespace(powertrain=job.powertrain,
                                                               objective=job.objective))
        result = schedule_mission(mission, prop, limits=job.limits, mode=job.mode,
                                  bands=bands, band_source=source, progress=False,
                                  **_baseline_arguments(job.baselines),
                                  diagnostics=job.diagnostics, powertrain=powertrain,
                                  objective=job.objective)
        if job.out_dir is not None:
            with staged_folder(job.out_dir, owned=OUTPUT_NAMES) as stage:
                write_all(result, stage, plots=job.plots)
    except UserError as exc:
        return {**row, "status": "failed", "error": " ".join(str(in_cli_terms(exc)).split())}
    failures = result.check_failures()
    if failures:
        row.update({"status": "check failed", "error": "; ".join(failures)})
    comp = result.comparison()
    row.update({"steps": mission.n_steps, "out_dir": job.out_dir or "",
                "wall_s": round(result.wall_s, 3)})
    for mode, oc in result.modes.items():
        row[f"energy_{mode}_kWh"] = export.kwh(oc.energy())
    for key in ("energy_saving_unconstrained_percent", "energy_saving_constrained_percent",
                "max_step_saving_constrained_percent", "peak_power_saving_percent"):
        if key in comp:
            row[key] = comp[key]
    for name, c in result.baseline_comparisons().items():
        row[f"energy_saving_vs_{name}_percent"] = c["energy_saving_constrained_percent"]
    if result.powertrain is not None:  # fuel kg or battery kWh per schedule, and the savings
        from propsched.schedule.powertrain_report import consumption_key, summary

        pts, key = summary(result), consumption_key(result.powertrain)
        for name, tot in pts["schedules"].items():
            row[f"{name}_{key}"] = tot[key]
        what = "battery" if result.powertrain.kind == "electric" else "fuel"
        for name, c in pts["comparisons"].items():
            row[f"{what}_saving_vs_{name}_percent"] = c[f"{what}_saving_percent"]
    return row


def schedule_batch(paths: list[Path], args) -> int:
    """Several missions on one engine (``--scheduler``/``--workers``): every file and output
    folder is checked before anything is solved; each mission writes its own folder
    (``--out DIR`` -> ``DIR/<mission>``; default ``<mission>_out`` beside each mission) and
    the batch a ``batch_summary.csv`` (in ``--out``, default ``batch_out`` beside the first
    mission) with one row per mission, failures included. Exit 0, or 3 when some missions
    failed (their rows say why)."""
    mode, bopts = baseline_options(args)
    for p in paths:
        build_baselines(bopts, load_mission(p))
    prop = load_propeller(args.propeller)
    limits = limits_from_args(args, prop)
    bands, band_source = load_bands(args.nogo, prop, args.propeller,
                                    rpm_range=(limits.rpm_min, limits.rpm_max))
    load_powertrain_option(args)
    out_root = check_output_dir(Path(args.out).resolve()) if args.out else None
    out_dirs = [out_root / folder_name(p.stem, p) if out_root else default_out_dir(p.resolve())
                for p in paths]
    summary_dir = out_root or paths[0].resolve().parent / BATCH_DIR
    if args.summary_only:  # no mission folders: only the summary folder is checked, locked
        out_dirs = [None] * len(paths)
        out_root = out_root or check_output_dir(summary_dir, "batch summary folder")
    if out_root is None:
        for p, d in zip(paths, out_dirs, strict=True):
            check_output_dir(d, f"output folder of {p}")
        check_output_dir(summary_dir, "batch summary folder")
    nogo = args.nogo if args.nogo in ("auto", "none") else _absolute(args.nogo)
    bopts = replace(bopts, specs=tuple(_absolute_given(s) for s in bopts.specs))
    jobs = [ScheduleJob(mission=_absolute(p), propeller=_absolute(args.propeller),
                        limits=limits, mode=mode, nogo=nogo,
                        out_dir=None if d is None else str(d),
                        run_config=current_config(),
                        baselines=bopts, diagnostics=not args.no_diagnostics,
                        plots=args.plots != "none" and not args.summary_only,
                        powertrain=(args.powertrain if args.powertrain is None
                                    or not Path(args.powertrain).exists()
                                    else _absolute(args.powertrain)),
                        objective=args.objective,
                        # the costly --nogo auto bands once here; a FILE each job reads
                        **({"bands": tuple(bands), "band_source": band_source}
                           if str(args.nogo).lower() == "auto" else {}))
            for p, d in zip(paths, out_dirs, strict=True)]
    print(f"scheduling {len(jobs)} missions ({args.scheduler or 'in-process'}, "
          f"{args.workers} worker(s))")
    with ExitStack() as locks:
        for folder in [out_root] if out_root else [*out_dirs, summary_dir]:
            locks.enter_context(output_lock(folder))
        lost = None
        try:
            with engine(args.scheduler, args.workers) as eng:
                rows = eng.map(run_schedule_job, jobs)
        except EngineLost as exc:
            lost = exc
            rows = [exc.done.get(i, {"mission": p.stem, "status": "lost",
                                     "error": f"engine lost ({exc.cause}) before its result "
                                              "arrived; its folder is complete if present"})
                    for i, p in enumerate(paths)]
        table = pd.DataFrame(rows)
        summary_path = summary_dir / BATCH_SUMMARY
        write_csv_atomic(summary_path, table)
        if args.summary_only:
            write_json_atomic(summary_dir / BATCH_TOTALS, batch_totals(rows))
    if lost is not None:
        finished = [r["mission"] for r in rows if r["status"] == "ok"]
        raise UserError(f"--scheduler {args.scheduler}: lost the Dask cluster ({lost.cause}) "
                        f"after {len(lost.done)} of {len(jobs)} missions; finished and kept: "
                        f"{', '.join(finished) or 'none'}; the others are marked 'lost' in "
                        f"{summary_path}: run them again")
    shown = table.drop(columns=[c for c in ("out_dir", "error") if c in table])
    if args.summary_only:
        print(f"wrote {summary_dir / BATCH_TOTALS}:")
        for key, value in batch_totals(rows).items():
            print(f"  {key}: {value}")
    else:
        print_table(shown)
    print(f"wrote {summary_path}")
    failed = table[table.status != "ok"]
    for _, r in failed.iterrows():
        print(f"propsched: mission {r['mission']} failed: {r['error']}", file=sys.stderr)
    if len(failed):
        print(f"propsched: {len(failed)} of {len(table)} missions failed (see "
              f"{summary_path}); exit code 3", file=sys.stderr)
        return 3
    return 0


def run(args: argparse.Namespace) -> int:
    """Load, schedule, write outputs, print the headline numbers (several missions or a
    folder: :func:`schedule_batch`). With figures, the work runs on two processes
    (:mod:`propsched.commands.forked`): the ``--nogo auto`` Campbell bands beside the import
    of matplotlib, the two modes at once (:attr:`propsched.runtime.Settings.parallel_modes`),
    the figures shared out beside the diagnostics; the results are the same."""
    paths = mission_paths(args.mission)
    if len(paths) > 1 or args.scheduler or args.summary_only:
        return schedule_batch(paths, args)
    mission = load_mission(paths[0])
    mode, bopts = baseline_options(args)
    build_baselines(bopts, mission)  # a bad spec stops the run before the Campbell bands
    prop = load_propeller(args.propeller)
    limits = limits_from_args(args, prop)
    powertrain = load_powertrain_option(args)
    plots = args.plots != "none"
    band_args = (args.nogo, prop, args.propeller, (limits.rpm_min, limits.rpm_max))
    if plots and str(args.nogo).lower() == "auto":
        prop.polar_table()  # before the fork: both processes then share the polar database
        campbell = Forked(load_bands, *band_args)
    else:
        campbell = Ready(load_bands(*band_args))
    with campbell:
        out_dir = check_output_dir(Path(args.out) if args.out else default_out_dir(paths[0]))
        if plots:  # while the Campbell child runs: what the schedule and the figures import
            import casadi  # noqa: F401

            import propsched.schedule.plots  # noqa: F401 (the figure child inherits it)
        with output_lock(out_dir), staged_folder(out_dir, owned=OUTPUT_NAMES) as stage:
            early = _figures_while_waiting(campbell, mission, stage) if plots else ([], [])
            bands, source = campbell.result()
            with runtime.configured(parallel_modes=can_fork()):  # both modes at once
                result = schedule_mission(mission, prop, limits=limits, mode=mode,
                                          bands=bands, band_source=source, progress=True,
                                          **_baseline_arguments(bopts), diagnostics=False,
                                          diagnostics_ahead=not args.no_diagnostics,
                                          powertrain=powertrain, objective=args.objective)
            for oc in result.modes.values():
                for w in export.check_table(oc.table, mission):
                    print(f"warning ({oc.mode}): {w}")
            files = _diagnose_and_write(result, prop, stage, plots, not args.no_diagnostics,
                                        early)
            if plots and powertrain is not None:
                files += _powertrain_figure(result, stage)
            written = [out_dir / p.relative_to(stage) for p in files]
    print(headline(result))
    print(f"\nwrote {len(written)} files to {out_dir} ({result.wall_s:.1f} s)")
    return _report_checks(result, out_dir)


def _powertrain_figure(result: ScheduleResult, out_dir) -> list[Path]:
    """The schedules' operating points on the powertrain map (powertrain_map.png)."""
    from propsched.powertrain.plots import operating_points_figure
    from propsched.schedule.powertrain_report import schedules

    m = result.mission
    points = {name: (t.rpm, t.power) for name, (t, _) in schedules(result).items()
              if name != "multi_unconstrained"}
    return [operating_points_figure(result.powertrain, m.altitude_m, m.velocity_mps,
                                    m.duration_s, points, Path(out_dir) / "powertrain_map.png")]


def _figures_while_waiting(campbell, mission, out_dir) -> tuple[list[Path], list]:
    """The mission figures (they need no schedule) drawn while the Campbell child has not
    finished: ``(paths drawn, jobs left)``."""
    from propsched.schedule.plots import mission_figure_jobs

    jobs, drawn = mission_figure_jobs(mission), []
    while jobs and not campbell.ready():
        drawn.append(jobs.pop(0)(out_dir))
    return drawn, jobs


def _diagnose_and_write(result: ScheduleResult, prop, out_dir, plots: bool,
                        diagnostics: bool, early=([], [])) -> list[Path]:
    """The diagnostics (:func:`propsched.schedule.diagnostics.diagnose`), the result's files
    and, with ``plots``, the figures: a forked child draws them from a shared queue while this
    process computes the diagnostics and writes the files; then this process draws the power
    map and helps with the figures left. ``early``: the mission figures drawn already and
    those left (:func:`_figures_while_waiting`)."""
    if not plots:
        if diagnostics:
            diagnose(result, prop)
        return result.write(out_dir)
    from propsched.schedule.plots import power_map_figure, schedule_figure_jobs

    drawn, left = early
    jobs = [*left, *schedule_figure_jobs(result)]
    queue = SharedQueue(len(jobs))
    with Forked(queue.drain, jobs, out_dir) as figures:
        if diagnostics:
            diagnose(result, prop)
        written = result.write(out_dir)
        written += power_map_figure(result, out_dir)
        written += queue.drain(jobs, out_dir)
        return [*drawn, *written, *figures.result()]


def _report_checks(result: ScheduleResult, out_dir) -> int:
    """Print what :meth:`ScheduleResult.check_failures` found (one line each) and return the
    exit code: 1 when a check failed (a defect of the scheduler, not of the input; the files
    are kept for inspection, the failures are also in summary.json), else 0."""
    failures = result.check_failures()
    for f in failures:
        print(f"propsched: FAILED check: {f} (files kept in {out_dir}; please report)",
              file=sys.stderr)
    return 1 if failures else 0
