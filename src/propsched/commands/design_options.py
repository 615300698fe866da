"""The options of ``propsched design`` (the parser only: it builds without numpy or the
libraries of the run, which :mod:`propsched.commands.design` imports when the subcommand
runs)."""

from __future__ import annotations

from propsched.commands.common import (
    LazyRun,
    add_compressibility_option,
    add_plots_option,
    positive_int,
    seed_int,
)


def add_arguments(p) -> None:
    """The options of ``propsched design`` on its subparser ``p``."""
    p.add_argument("--requirements", default=None,
                   help="the aircraft's requirements TOML (README 'Design your own "
                        "propeller'; default: the paper's, src/propsched/data/requirements/"
                        "paper.toml)")
    # study options default to None: DesignSettings.resolve fills in the requirements'
    # [study] values or the defaults, or with --resume the checkpointed study's values
    p.add_argument("--algorithms", default=None,
                   help="comma-separated: nsga2, agemoea, smsemoa (default all three)")
    p.add_argument("--seeds", type=positive_int, default=None,
                   help="independent runs per algorithm (default 5)")
    p.add_argument("--pop", type=positive_int, default=None,
                   help="population size per generation (default 100)")
    p.add_argument("--gen", type=positive_int, default=None, help="generations (default 100)")
    p.add_argument("--seed", type=seed_int, default=None, help="base random seed (default 0)")
    p.add_argument("--workers", type=positive_int, default=1,
                   help="parallel processes, or with --scheduler local the Dask workers")
    p.add_argument("--scheduler", default=None,
                   help="run the (algorithm, seed) runs on Dask: 'local' (a LocalCluster of "
                        "--workers processes) or a scheduler address tcp://HOST:PORT "
                        "(default: in-process / --workers processes)")
    p.add_argument("--resume", action="store_true",
                   help="continue the checkpointed study in --out where it stopped (same "
                        "settings; unset study options are taken from the checkpoint)")
    p.add_argument("--pick", default=None,
                   help="selection override: 'w1,w2' objective weights or a pareto.csv row index "
                        "(default: 1,1 = equal weights on the normalised P_TOC, P_Toff)")
    p.add_argument("--out", default="runs/design", help="output folder")
    add_compressibility_option(p)
    add_plots_option(p)
    p.set_defaults(func=LazyRun("propsched.commands.design"))
