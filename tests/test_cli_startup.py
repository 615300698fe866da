"""Start-up cost of the CLI (issue #26 item 5): ``--help``, ``--version`` and the help of the
light subcommands parse without importing numpy (nor anything that needs it). Checked through
``sys.modules`` of a fresh interpreter, not by timing."""

import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

HEAVY = ("numpy", "scipy", "pandas", "matplotlib", "casadi", "pymoo", "numba", "dask")


def _loaded_after(argv: list[str]) -> tuple[str, list[str]]:
    """(stdout, heavy modules loaded) after ``propsched ARGV`` parsed in a fresh process."""
    code = ("import sys\n"
            "from propsched.commands.main import main\n"
            "try:\n"
            f"    main({argv!r})\n"
            "except SystemExit:\n"
            "    pass\n"
            f"print('loaded:', *sorted(m for m in {HEAVY!r} if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(SRC), "PATH": ""})
    *text, loaded = out.stdout.strip().splitlines()
    assert loaded.startswith("loaded:"), out.stdout
    return "\n".join(text), loaded.split()[1:]


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["polars", "--help"],
                                  ["polars", "list", "--help"], ["report", "--help"],
                                  ["analyze", "--help"], ["design", "--help"],
                                  ["campbell", "--help"], ["schedule", "--help"]])
def test_help_and_version_load_no_numpy(argv):
    text, loaded = _loaded_after(argv)
    assert text  # the help or the version was printed
    assert loaded == []


def test_every_subcommand_is_covered_and_its_parser_builds_without_numpy():
    """Every subcommand's parser (all of them at once, as the docs' CLI reference builds
    them) loads none of the heavy libraries; a usage error neither (the run is imported only
    when the subcommand runs)."""
    from propsched.commands.main import SUBCOMMANDS

    code = ("import sys\n"
            "from propsched.commands.main import SUBCOMMANDS, build_parser\n"
            "for name in SUBCOMMANDS:\n"
            "    build_parser(name)\n"
            f"print('loaded:', *sorted(m for m in {HEAVY!r} if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(SRC), "PATH": ""})
    assert out.stdout.strip() == "loaded:", out.stdout
    assert set(SUBCOMMANDS) == {"analyze", "polars", "design", "campbell", "schedule",
                                "report"}  # each has its --help case above
    _, loaded = _loaded_after(["schedule", "--no-such-option"])
    assert loaded == []


def test_a_subcommand_runs_its_module_when_it_runs(tmp_path):
    """The parser's ``func`` imports the run module only when called, and it is the run of
    that subcommand (a real run of ``analyze``: numpy loaded then, the table printed)."""
    text, loaded = _loaded_after(["analyze", "--rpm", "2000", "--velocity", "50",
                                  "--beta75-deg", "30"])
    assert "numpy" in loaded
    assert "rpm" in text and "thrust_N" in text


def test_help_names_the_database_variable_of_the_polars_module():
    # main.py spells the variable out so as not to import propsched.polars (numpy)
    from propsched.commands import main
    from propsched.polars import DATABASE_ENV

    assert main.DATABASE_ENV == DATABASE_ENV
    from propsched.config import THREADS_ENV

    assert main.THREADS_ENV == THREADS_ENV
    assert f"${DATABASE_ENV}" in " ".join(main.build_parser().format_help().split())
