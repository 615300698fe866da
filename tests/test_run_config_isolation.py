"""A run's configuration stays with the run: ``main()`` gives back the process configuration
and every ``PROPSCHED_*`` variable it set, and the caches of analysis points key on the
configuration they were built under (the suite's order-dependent failures of 2026-12-22:
a test left the process compressibility "off", and test_api then compared the API under it
with the CLI under the default)."""

from __future__ import annotations

import os
import shutil

from propsched.analysis import rotor_key
from propsched.cli import main
from propsched.commands.main import check_environment
from propsched.config import (
    ENV_NAMES,
    THREADS_ENV,
    RunConfig,
    from_environment,
    process_config,
    use,
)
from propsched.geometry import load_propeller
from propsched.polars import bundled_database_path


def test_main_gives_back_the_threads_variable_and_the_configuration(monkeypatch, capsys):
    """``--threads`` and the physics options are exported for the run's worker processes and
    taken back when main() returns (an in-process caller keeps its own environment)."""
    for name in (*ENV_NAMES, THREADS_ENV):
        monkeypatch.delenv(name, raising=False)
    before = process_config()
    assert main(["--threads", "1", "polars", "list", "--match", "naca4412"]) == 0
    assert "naca4412" in capsys.readouterr().out.lower()
    leaked = [n for n in (*ENV_NAMES, THREADS_ENV) if n in os.environ]
    assert leaked == []
    assert process_config() == before


def test_the_rotor_key_names_the_database_of_the_active_configuration(tmp_path):
    """The database part of :func:`propsched.analysis.rotor_key` (path, size, mtime) is that
    of the configuration in force, not of the first one the process used."""
    prop = load_propeller(None)
    copies = []
    for name in ("a.npz", "b.npz"):
        copies.append(tmp_path / name)
        shutil.copyfile(bundled_database_path(), copies[-1])
    for copy in copies:
        with use(RunConfig(polars=str(copy))):
            assert rotor_key(prop)[2][0] == str(copy.resolve())
    assert rotor_key(prop)[2][0] == str(bundled_database_path().resolve())


def test_an_empty_variable_is_unset(monkeypatch):
    """Every PROPSCHED_* variable the commands layer reads counts as unset when empty (the
    shell's ``PROPSCHED_X= propsched ...``): the defaults, no error; a value in bad form is
    refused (tests/fuzz_inputs.py BAD_ENVIRONMENT)."""
    assert from_environment(dict.fromkeys(ENV_NAMES, "")) == RunConfig()
    monkeypatch.setenv(THREADS_ENV, "")
    check_environment(None)  # no UserError
