"""propsched.runtime: the process settings are applied only when configured (by the commands
layer or api.configure), never by importing or calling the library, and only the commands,
the API and the workers adopting their client's settings call configure."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from propsched import runtime

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture
def c_calls(monkeypatch):
    """Unconfigured runtime whose C-library calls are recorded instead of made."""
    calls = []
    monkeypatch.setattr(runtime, "_settings", None)
    monkeypatch.setattr(runtime, "c_call", lambda name, *args: calls.append((name, args)))
    return calls


def test_unconfigured_library_calls_change_nothing(c_calls):
    runtime.release_free_memory()
    runtime.prepare_numba(1)  # would fail on vars(1) if it looked at the owner
    assert c_calls == [] and runtime.settings() is None


def test_configure_applies_what_it_says(c_calls):
    s = runtime.configure()
    assert s == runtime.Settings() and runtime.settings() is s
    assert c_calls == [("mallopt", (runtime.M_ARENA_MAX, 1))]
    runtime.release_free_memory()
    assert c_calls[-1] == ("malloc_trim", (0,))
    with pytest.raises(TypeError):
        runtime.prepare_numba(1)  # configured: it inspects the owner's functions


def test_each_setting_can_be_turned_off(c_calls):
    runtime.configure(share_malloc_arena=False, trim_before_solve=False, numba_cache=False)
    runtime.release_free_memory()
    runtime.prepare_numba(1)
    assert c_calls == []


def test_thread_pool_is_shared_and_grows():
    a = runtime.thread_pool(1)
    assert runtime.thread_pool(1) is a
    b = runtime.thread_pool(runtime._pool_size + 1)
    assert b is not a and runtime.thread_pool(1) is b
    assert list(b.map(lambda x: 2 * x, [1, 2])) == [2, 4]


def test_c_call_of_a_missing_function_does_nothing():
    assert runtime.c_call("no_such_function_in_any_libc") is False


def test_a_fresh_process_is_configured_by_the_command_not_by_the_library():
    code = ("import numpy as np; from propsched import runtime; "
            "import propsched.schedule.problem, propsched.design.study, propsched.parallel; "
            "from propsched.bem import blocks; "
            "blocks.run_blocks(lambda b: b, [slice(0, 1), slice(1, 2)]); "
            "print(runtime.settings()); "
            "from propsched.commands.main import main; "
            "main(['polars', 'list', '--match', 'naca0012']); print(runtime.settings())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(SRC), "PATH": ""})
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "None"
    assert lines[-1] == repr(runtime.Settings())


def test_only_the_commands_the_api_and_workers_configure():
    allowed = {"commands", "api", "parallel", "runtime"}  # parallel: workers adopt the client's
    found = []
    for path in sorted((SRC / "propsched").rglob("*.py")):
        unit = path.relative_to(SRC / "propsched").parts[0].removesuffix(".py")
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and node.attr == "configure"
                    and isinstance(node.value, ast.Name) and node.value.id == "runtime"):
                found.append(unit)
                assert unit in allowed, f"{path}:{node.lineno}: runtime.configure outside " \
                                        "the commands layer and the API"
    assert {"commands", "api", "parallel"} <= set(found)  # the scan sees the real calls
