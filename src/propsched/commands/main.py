"""The ``propsched`` parser and its exit codes.

* 0: done.
* 2: a user mistake (:class:`propsched.errors.UserError`, a missing file): one line
  ``propsched: error: ...`` on stderr.
* 1: anything else is a bug in propsched: one line naming the exception and where it was
  raised, the full traceback with ``PROPSCHED_DEBUG=1``.
* 130: interrupted (Ctrl-C).
* 0 as well when the reader of stdout closes the pipe early (``polars list | head``).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from propsched import __version__
from propsched.commands.flags import in_cli_terms
from propsched.commands.help import HelpFormatter
from propsched.errors import InputWarning, UserError

if TYPE_CHECKING:
    from propsched.config import RunConfig

# propsched.runtime, propsched.config and propsched.io.folders (dataclasses, concurrent
# futures, hashlib, ...: ~70 ms) are imported by the functions that run a command, after
# the arguments are parsed, so that ``--help`` and ``--version`` do without them.

#: the environment variable naming the polar database, ``propsched.polars.DATABASE_ENV``
#: (spelled out here so that ``--help`` and ``--version`` do not load numpy with
#: propsched.polars; tests/test_cli_startup.py checks that the two agree)
DATABASE_ENV = "PROPSCHED_POLARS"

#: the BEM thread count (``propsched.config.THREADS_ENV``, spelled out here for the same
#: reason; tests/test_cli_startup.py checks that the two agree)
THREADS_ENV = "PROPSCHED_THREADS"

#: set to 1 to print the full traceback of an internal error
DEBUG_ENV = "PROPSCHED_DEBUG"

#: subcommand -> (its module, one-line help). Only the module of the subcommand being run is
#: imported (with the libraries it needs), so that ``polars list`` does not load SciPy, pandas
#: and pymoo for the other subcommands' parsers.
SUBCOMMANDS = {
    "analyze": ("propsched.commands.analyze_options",
                "BEM performance of a propeller at given operating points"),
    "polars": ("propsched.commands.polars", "browse the airfoil polar database"),
    "design": ("propsched.commands.design_options",
               "multi-objective propeller design search (paper Eq. 1)"),
    "campbell": ("propsched.commands.campbell_options",
                 "blade natural frequencies vs rpm, Campbell diagram, no-go bands"),
    "schedule": ("propsched.commands.schedule_options",
                 "minimum-energy rpm and pitch schedule over a mission"),
    "report": ("propsched.commands.report", "one self-contained HTML page of a run folder"),
}


#: subcommand -> example command lines ending its --help
EXAMPLES = {
    "analyze": ["propsched analyze --rpm 2000 --velocity 0,30,60 --thrust-N 1500",
                "propsched analyze my_prop.json --rpm 1800 --velocity 50 --beta75-deg 30 "
                "--out perf.csv"],
    "polars": ["propsched polars list --match naca65", "propsched polars show NACA653218 "
               "--plot naca653218.png"],
    "design": ["propsched design --pop 20 --gen 5 --seeds 1 --algorithms nsga2 --out runs/d",
               "propsched design --resume --out runs/d"],
    "campbell": ["propsched campbell --out runs/campbell",
                 "propsched campbell runs/d/design.json --operating-range 800,3000 "
                 "--out runs/d/campbell"],
    "schedule": ["propsched schedule missions/reference_103.csv --out runs/ref103",
                 "propsched schedule my_mission.csv --propeller runs/d/design.json "
                 "--nogo runs/d/campbell/nogo.json --mode multi"],
    "report": ["propsched report runs/ref103", "propsched report runs/d --out d.html"],
}

#: top-level options that take a value (skipped when finding the subcommand in argv)
_VALUE_OPTIONS = ("--polars", "--threads")


def _chosen(argv: list[str]) -> str | None:
    """The subcommand named in ``argv``: the first word that is neither an option nor the
    value of a top-level option (:data:`_VALUE_OPTIONS`), or None."""
    skip = False
    for a in argv:
        if skip:
            skip = False
        elif a in _VALUE_OPTIONS:
            skip = True
        elif not a.startswith("-"):
            return a if a in SUBCOMMANDS else None
    return None


def examples_epilog(name: str) -> str:
    """The "examples:" block ending the help of subcommand ``name``."""
    return "examples:\n" + "\n".join(f"  {line}" for line in EXAMPLES.get(name, []))


class OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose usage errors are one line ``propsched: error: ...`` naming the
    subcommand's ``--help`` (exit 2), instead of a usage block."""

    def error(self, message: str):
        print(f"propsched: error: {_one_line(message)} (see `{self.prog} --help`)",
              file=sys.stderr)
        sys.exit(2)


def build_parser(chosen: str | None = None) -> argparse.ArgumentParser:
    """The parser, with the options of subcommand ``chosen`` (the others are listed with
    their help line only)."""
    parser = OneLineParser(
        prog="propsched", formatter_class=HelpFormatter,
        description="Propeller design, blade dynamics and minimum-energy mission scheduling.",
        epilog="examples:\n  propsched schedule missions/reference_103.csv --out runs/ref103"
               "\n  propsched SUBCOMMAND --help",
    )
    parser.add_argument("--version", action="version", version=f"propsched {__version__}")
    parser.add_argument("--polars", metavar="FILE", default=None,
                        help="polar database (.npz) to use instead of the one shipped with "
                             f"propsched; same as setting ${DATABASE_ENV} "
                             "(default: the bundled database)")
    parser.add_argument("--threads", metavar="N", type=_thread_count, default=None,
                        help="threads for large batches of BEM operating points (long "
                             "missions, power maps); same as setting $PROPSCHED_THREADS; 1 "
                             "switches threading off (default: the usable CPUs)")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", required=True)
    for name, (module, text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=text, description=text, epilog=examples_epilog(name),
                           formatter_class=HelpFormatter)
        if name == chosen:
            importlib.import_module(module).add_arguments(p)
    return parser


#: most BEM threads (--threads, $PROPSCHED_THREADS): beyond it, a typo
MAX_THREADS = 1024


def _thread_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_THREADS:
        raise argparse.ArgumentTypeError(f"--threads {text[:20]!r}: give a whole number "
                                         f"1 .. {MAX_THREADS}")
    return n


def check_environment(args: argparse.Namespace) -> None:
    """The PROPSCHED_THREADS variable in its form, before any work: one line naming it (the
    physics variables are read and checked by :func:`run_config`)."""
    threads = os.environ.get(THREADS_ENV, "").strip()
    if threads:
        try:
            _thread_count(threads)
        except argparse.ArgumentTypeError:
            raise UserError(f"${THREADS_ENV}={threads[:20]!r}: give a whole number of threads "
                            f"1 .. {MAX_THREADS} (1 = no threading), or unset it") from None


def run_config(args) -> RunConfig:
    """The run's :class:`~propsched.config.RunConfig`: the ``PROPSCHED_*`` environment, then
    the command-line options ``--polars``, ``--compressibility``, ``--reynolds``, ``--ncrit``;
    where none of them chose the database, the transition setting the input file names
    (:func:`_ncrit_named_by_input`), else the default."""
    from propsched.config import from_environment
    from propsched.polars import resolve_database_path  # numpy: not for --help

    cfg = from_environment(os.environ)
    changes = {}
    model = getattr(args, "compressibility", None)
    if model is not None:
        changes["compressibility"] = {"on": "karman-tsien"}.get(model, model)
    for name in ("reynolds", "ncrit"):
        if getattr(args, name, None) is not None:
            changes[name] = getattr(args, name)
    if getattr(args, "polars", None) is not None:
        changes["polars"] = str(resolve_database_path(args.polars).resolve())
    cfg = cfg.replace(**changes)
    if cfg.ncrit is None and cfg.polars is None:  # neither option nor environment chose
        named = _ncrit_named_by_input(args)
        if named is not None:
            cfg = cfg.replace(ncrit=named)
    resolve_database_path(None, cfg)  # a missing database fails here, with its message
    return cfg


def _ncrit_named_by_input(args) -> float | None:
    """The transition setting the command's input names: the requirements' ``[polars]
    ncrit`` (``design``) or the propeller file's ``"polars": {"ncrit": N}`` (``analyze``,
    ``schedule``: a designed propeller is flown on the polars it was designed with)."""
    if getattr(args, "requirements", None) is not None:
        from propsched.design.requirements import load_requirements

        return load_requirements(args.requirements).ncrit
    if getattr(args, "propeller", None) is not None:
        from propsched.geometry import propeller_ncrit

        return propeller_ncrit(args.propeller)
    return None


def use_run_config(cfg: RunConfig) -> None:
    """Make ``cfg`` this process's configuration and export it to the environment, which the
    worker processes this run starts inherit."""
    from propsched.config import ENV_NAMES, set_process_config, to_environment

    set_process_config(cfg)
    for name in ENV_NAMES:
        os.environ.pop(name, None)
    os.environ.update(to_environment(cfg))


def _restore_run_config(cfg: RunConfig, environ: dict, bem_threads: int | None = None) -> None:
    """Undo :func:`use_run_config` and ``--threads`` (an in-process caller of :func:`main`,
    e.g. a test, keeps its own configuration, environment and BEM thread setting)."""
    from propsched import runtime
    from propsched.config import set_process_config

    set_process_config(cfg)
    runtime.set_bem_threads(bem_threads)
    for name, value in environ.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


#: longest error line printed [characters]: a message quoting a huge value is cut here
MAX_MESSAGE = 600


def _one_line(text: str) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= MAX_MESSAGE else line[:MAX_MESSAGE] + " [...]"


def internal_error_message(exc: BaseException) -> str:
    """``propsched: internal error ...: ExcType: message (at FILE:LINE in FUNC)``; the place is
    the innermost frame, and the innermost propsched frame when that lies outside propsched
    (in numpy, say)."""
    frames = traceback.extract_tb(exc.__traceback__)
    package = str(Path(__file__).resolve().parents[1])
    places = []
    if frames:
        places.append(frames[-1])
        ours = [f for f in frames if str(Path(f.filename).resolve()).startswith(package)]
        if ours and ours[-1] is not frames[-1]:
            places.append(ours[-1])
    where = "; ".join(f"{f.filename}:{f.lineno} in {f.name}" for f in places)
    return (f"propsched: internal error (a bug in propsched, please report): "
            f"{type(exc).__name__}: {_one_line(exc)}" + (f" (at {where})" if where else ""))


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the process exit code (see the module docstring)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(_chosen(argv)).parse_args(argv)  # --help, --version: exit here
    from propsched import runtime
    from propsched.config import ENV_NAMES, process_config, threads_from_environment
    from propsched.io.folders import DISK_ERRNOS

    runtime.configure()  # the process settings of a run (threads' arena, heap trim, numba cache)
    saved = (process_config(),
             {name: os.environ.get(name) for name in (*ENV_NAMES, THREADS_ENV)},
             runtime.bem_threads_setting())
    try:
        check_environment(args)
        use_run_config(run_config(args))
        runtime.set_bem_threads(args.threads if args.threads is not None
                                else threads_from_environment(os.environ))
        with warnings.catch_warnings():  # restores the handler for an in-process caller
            warnings.showwarning = _warning_printer(warnings.showwarning)
            code = int(args.func(args) or 0)
        sys.stdout.flush()  # inside the try: a closed pipe is reported here, not at exit
        return code
    except BrokenPipeError:
        # the reader of stdout went away (`propsched polars list | head`): stop quietly;
        # stdout goes to devnull so that the interpreter's final flush cannot fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except UserError as exc:  # the library names its parameters, the CLI its flags
        print(f"propsched: error: {_one_line(in_cli_terms(exc))}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"propsched: error: file not found: {exc.filename}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.filename is None and exc.errno not in DISK_ERRNOS:  # not about a file: a bug
            return _internal_error(exc)
        # the disk filled up, a folder went read-only during the run, ...
        print(f"propsched: error: {_one_line(exc.filename or 'writing the outputs')}: "
              f"{exc.strerror or os.strerror(exc.errno)}", file=sys.stderr)
        return 2
    except MemoryError:
        print("propsched: error: out of memory; make the problem smaller (fewer steps, "
              "operating points, --pop or --elements)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("propsched: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - every other exception is a bug: say so, exit 1
        return _internal_error(exc)
    finally:
        _restore_run_config(*saved)


def _warning_printer(default):
    """A ``warnings.showwarning`` that prints an :class:`~propsched.errors.InputWarning` as
    one line ``propsched: warning: ...`` (no file, line and source of the warning call; the
    library parameters it names restated with the CLI's flags) and leaves every other
    warning to ``default``."""

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, InputWarning):
            text = in_cli_terms(UserError(str(message),
                                          parameters=getattr(message, "parameters", ())))
            print(f"propsched: warning: {_one_line(text)}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    return show


def _internal_error(exc: BaseException) -> int:
    """Report a bug in propsched (one line, the traceback with PROPSCHED_DEBUG=1); exit 1."""
    print(internal_error_message(exc), file=sys.stderr)
    if os.environ.get(DEBUG_ENV, "") not in ("", "0"):
        traceback.print_exception(exc, file=sys.stderr)
    else:
        print(f"propsched: set {DEBUG_ENV}=1 for the full traceback", file=sys.stderr)
    return 1
