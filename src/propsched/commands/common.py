"""Helpers shared by the subcommands: option types and table printing."""

from __future__ import annotations

import argparse
import functools
import importlib
import math
from typing import TYPE_CHECKING

from propsched.io import check_output_dir, output_lock

if TYPE_CHECKING:  # pandas only where a table is printed: the parsers build without it
    import pandas as pd

#: Points of one A:B:STEP range at most (a typo such as 0:100:0.001 would else run for minutes).
MAX_RANGE_POINTS = 100_000


def number(text: str) -> float:
    """argparse type of one finite number (nan and inf are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _whole(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, got {text!r}"
                                         ) from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
    return value


#: largest count any option takes (workers, elements, generations): beyond it, a typo
MAX_COUNT = 1_000_000


def positive_int(text: str) -> int:
    """argparse type of a whole number 1 .. :data:`MAX_COUNT` (counts: workers, elements,
    generations)."""
    value = _whole(text, 1)
    if value > MAX_COUNT:
        raise argparse.ArgumentTypeError(f"must be <= {MAX_COUNT}, got {value}")
    return value


def count_at_most(limit: int):
    """argparse type of a whole number 1 .. ``limit``."""

    def count(text: str) -> int:
        value = _whole(text, 1)
        if value > limit:
            raise argparse.ArgumentTypeError(f"must be <= {limit}, got {value}")
        return value

    count.__name__ = "count"
    return count


def seed_int(text: str) -> int:
    """argparse type of a random seed: a whole number >= 0."""
    return _whole(text, 0)


def floats(text: str) -> list[float]:
    """argparse type of a non-empty comma-separated list of finite numbers (``"3,4.5,7"``)."""
    values = [number(v) for v in text.split(",") if v.strip()]
    if not values:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
    return values


def add_compressibility_option(p: argparse.ArgumentParser) -> None:
    """The physics options ``--compressibility``, ``--reynolds``, ``--ncrit`` (read by
    :func:`propsched.commands.main.main` into the run's :class:`propsched.config.RunConfig`;
    unset: ``$PROPSCHED_COMPRESSIBILITY``/``_REYNOLDS``/``_NCRIT`` or the defaults)."""
    p.add_argument("--compressibility",
                   choices=["on", "off", "karman-tsien", "prandtl-glauert"], default=None,
                   help="correct the section polars to each element's Mach number (on = "
                        "karman-tsien: Karman-Tsien lift in the attached range, stall lift "
                        "reduced with Mach as XROTOR does, Korn/Lock drag rise; valid to "
                        "element Mach 0.9, beyond it flagged; default on); prandtl-glauert: "
                        "the former lift rule; off = the paper's Mach-0 polars")
    p.add_argument("--reynolds", choices=["flight", "station"], default=None,
                   help="section Reynolds number: flight = each element's chord x relative "
                        "speed / kinematic viscosity at the flight condition, polars "
                        "interpolated in ln Re between the database levels (default); "
                        "station = the paper's fixed 're' of each station in the propeller "
                        "file")
    p.add_argument("--ncrit", type=number, default=None,
                   help="transition setting (e^N Ncrit) of the bundled polar database: 6 "
                        "(default, propeller-like: matches measured propellers) or 9 "
                        "(XFOIL's low-turbulence tunnel); another N: build its database with "
                        "scripts/build_polars.py --ncrit N and give it with --polars "
                        "(docs/theory/polars.md)")


def number_list(text: str) -> list[float]:
    """argparse type of numbers and ranges, comma separated: ``"2,5,10"``, ``"0:120:5"``
    (A to B inclusive in steps of STEP), ``"0:50:10,75"``."""
    out: list[float] = []
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        parts = item.split(":")
        try:
            nums = [number(x) for x in parts]
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(
                f"expected finite numbers or ranges A:B:STEP, got {item!r}") from None
        if len(nums) == 1:
            out.append(nums[0])
            continue
        if len(nums) != 3 or not nums[2] > 0 or nums[1] < nums[0]:
            raise argparse.ArgumentTypeError(
                f"range {item!r} must be A:B:STEP with A <= B and STEP > 0")
        a, b, step = nums
        n = math.floor((b - a) / step + 1e-9) + 1
        if n > MAX_RANGE_POINTS:
            raise argparse.ArgumentTypeError(f"range {item!r} has {n} points (at most "
                                             f"{MAX_RANGE_POINTS}); use a larger STEP")
        out.extend(a + step * k for k in range(n))
    if not out:
        raise argparse.ArgumentTypeError("expected at least one number")
    return out


def add_plots_option(p) -> None:
    """``--plots png|none`` on a subcommand's parser ``p`` (``args.plots``)."""
    p.add_argument("--plots", choices=["png", "none"], default="png",
                   help="figures: png (default) or none (no drawing, no matplotlib import)")


class LazyRun:
    """``args.func`` of a subcommand whose ``run(args)`` lives in ``module``, imported when
    the subcommand runs, not when its parser is built: ``--help`` and a usage error do not
    load numpy and the libraries of the run (picklable, like the module-level function it
    stands for)."""

    def __init__(self, module: str):
        self.module = module

    def __call__(self, args: argparse.Namespace) -> int:
        return importlib.import_module(self.module).run(args)


def print_table(frame: pd.DataFrame, digits: int = 4) -> None:
    """Print a table without its index, floats to ``digits`` significant digits."""
    print(frame.to_string(index=False, float_format=lambda x: f"{x:.{digits}g}"))


def holding_output_lock(run):
    """Decorate a subcommand's ``run(args)`` writing the folder ``args.out``: the folder is
    checked first (:func:`~propsched.io.check_output_dir`) and locked during the run
    (:func:`~propsched.io.output_lock`: a second run on it stops with one line, temporaries
    of killed runs are removed)."""

    @functools.wraps(run)
    def locked(args: argparse.Namespace) -> int:
        with output_lock(check_output_dir(args.out)):
            return run(args)

    return locked
