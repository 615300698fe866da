"""``propsched design``: the multi-objective design study (paper Eq. 1, section 5.2;
:mod:`propsched.design.study`): runs, output files, figures and the headline line."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from propsched.commands.common import holding_output_lock
from propsched.commands.forked import can_fork
from propsched.design import checkpoint as ckpt
from propsched.design.outputs import DesignSettings, run_design, write_outputs
from propsched.design.problem import with_mission_arrays
from propsched.design.requirements import load_requirements
from propsched.errors import UserError
from propsched.io import staged_folder
from propsched.io.folders import WriteError, remove_if_created

#: spellings accepted by --algorithms
#: the names of a design folder's results (an earlier run's that a new run into the same
#: folder does not write again are removed: the folder never mixes two runs; checkpoints/
#: is kept)
OUTPUT_NAMES = ("pareto.csv", "evaluations.csv", "hypervolume.csv", "exploration.csv",
                "design.json", "summary.json", "fig*.png")
ALIASES = {"nsgaii": "nsga2", "nsga2": "nsga2", "agemoea": "agemoea", "smsemoa": "smsemoa"}


def parse_algorithms(text: str | None) -> tuple[str, ...] | None:
    """Algorithm names of ``--algorithms`` in order, without repeats, aliases such as NSGA-II
    mapped to their names (unknown ones are kept for :class:`DesignSettings` to reject);
    None when the option is unset."""
    if text is None:
        return None
    out: list[str] = []
    for a in str(text).split(","):
        name = a.strip().lower().replace("-", "")
        name = ALIASES.get(name, name)
        if name and name not in out:
            out.append(name)
    return tuple(out)


def read_requirements(path):
    """The requirements of ``--requirements`` (None: the paper's, given to the study as None)
    and their ``[study]`` options, with the mission objective's CSV read."""
    if path is None:
        return None, load_requirements(None).study
    req = load_requirements(path)
    if req.mission is not None:
        # the schedule package's reader (imported only when a mission is asked for)
        from propsched.schedule.mission import load_mission

        m = load_mission(req.mission.file)
        req = with_mission_arrays(req, m.altitude_m, m.velocity_mps, m.thrust_N,
                                  m.duration_s)
    return req, req.study


@holding_output_lock
def run(args: argparse.Namespace) -> int:
    """Run the study and write the output folder; unset study options take the
    requirements' ``[study]`` values or the defaults or, with ``--resume``, the checkpointed
    study's values (its requirements file too)."""
    out = Path(args.out)
    path = args.requirements
    if args.resume and path is None:  # the checkpointed study's requirements file
        path = ckpt.requirements_file(out / ckpt.FOLDER)
    requirements, study = read_requirements(path)
    settings = DesignSettings.resolve(
        out, study, algorithms=parse_algorithms(args.algorithms), seeds=args.seeds,
        pop=args.pop, gen=args.gen, seed=args.seed, workers=args.workers,
        scheduler=args.scheduler, resume=args.resume, pick=args.pick,
        requirements=path)
    settings.check_pick((requirements or load_requirements(None)).objective_names)
    existed, had_checkpoints = out.exists(), (out / ckpt.FOLDER).exists()
    try:
        return _study(args, settings, requirements, out)
    except KeyboardInterrupt:
        print(f"checkpoints in {out / ckpt.FOLDER}; continue with: {_resume_command(args)}",
              file=sys.stderr)
        raise
    except (UserError, MemoryError) as exc:
        # a study that failed on its input leaves nothing of its own: checkpoints this run
        # made (io.folders: only what it created); an interrupted study, or one whose disk
        # refused the outputs, keeps them for --resume
        if not isinstance(exc, WriteError):
            remove_if_created(out / ckpt.FOLDER, had_checkpoints)
            remove_if_created(out, existed)
        raise


def _resume_command(args) -> str:
    """The command that continues this study: ``--resume --out`` with the physics options
    it was given (the checkpoints hold their outcome, not the options themselves; the
    requirements file is recorded with them)."""
    polars = getattr(args, "polars", None)
    words = ["python -m propsched"] + ([f"--polars {shlex.quote(str(polars))}"] if polars
                                       else []) + ["design --resume"]
    for flag, value in (("--compressibility", args.compressibility),
                        ("--reynolds", args.reynolds), ("--ncrit", args.ncrit)):
        if value is not None:
            words.append(f"{flag} {shlex.quote(str(value))}")
    return " ".join([*words, "--out", shlex.quote(str(args.out))])


def _study(args, settings, requirements, out: Path) -> int:
    """The study, its outputs (staged: complete or unchanged) and the headline line."""
    runs, wall = run_design(settings, out, requirements=requirements)
    if settings.resume:
        resumed = [f"{r.algorithm} seed {r.seed} "
                   + ("(complete)" if r.resumed_from >= settings.gen
                      else f"from generation {r.resumed_from}")
                   for r in runs if r.resumed_from]
        print("resumed " + ("; ".join(resumed) if resumed else "nothing (no run had "
                            "finished a generation)"))
    lost = [f"{r.algorithm} seed {r.seed}" for r in runs if not r.checkpointed]
    if lost:
        print(f"note: no checkpoints for {', '.join(lost)}: their worker does not see "
              f"{out / ckpt.FOLDER} (put --out on a folder shared by all machines to resume "
              "cluster studies)")
    # local processes share the outputs' work and draw the figures unless the runs went to
    # a remote Dask cluster
    local = settings.scheduler in (None, "", "none", "local")
    with staged_folder(out, owned=OUTPUT_NAMES) as stage:
        written = write_outputs(runs, stage, pick=settings.pick, wall_seconds=wall,
                                settings=settings, requirements=requirements,
                                workers=settings.workers if local and can_fork() else 1)
        if args.plots != "none":
            # imported when drawing: matplotlib would slow the start of every other subcommand
            from propsched.design.plots import all_figures

            all_figures(stage, written, workers=settings.workers if local else 1)
    summary = written.summary
    selected = ", ".join(f"{c.rsplit('_', 1)[0]} {v:.1f} {c.rsplit('_', 1)[1]}"
                         for c, v in summary["selected"].items())
    print(f"{summary['n_evaluations']} evaluations in {wall:.1f} s "
          f"({summary['n_evaluations'] / wall:.0f} designs/s); "
          f"{summary['n_pareto']} designs on the merged front; selected row "
          f"{summary['selected_row']}: {selected}; outputs in {out}")
    if written.propeller.operating is not None:  # what campbell and schedule will use
        print(f"design.json operating envelope: {written.propeller.operating.describe()}")
    warning = summary["feasibility"]["warning"]
    if warning:
        print(f"propsched: warning: {warning}", file=sys.stderr)
    return 0
