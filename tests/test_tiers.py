"""The test tiers of tests/conftest.py: every function its e2e table names exists (a renamed
test would otherwise drop out of the table silently and slow the fast tier down), and the
markers the tiers use are declared in pyproject.toml (pytest only warns on unknown marks)."""

import ast
import tomllib
from pathlib import Path

from conftest import E2E

TESTS = Path(__file__).resolve().parent


def _test_functions(module: str) -> set[str]:
    tree = ast.parse((TESTS / f"{module}.py").read_text())
    return {n.name for n in tree.body
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.name.startswith("test")}


def test_e2e_table_names_existing_tests():
    missing = [f"{module}::{name}" for module, names in E2E.items()
               if (TESTS / f"{module}.py").exists()
               for name in names if name not in _test_functions(module)]
    missing += [f"{module}.py" for module in E2E if not (TESTS / f"{module}.py").exists()]
    assert not missing, f"tests/conftest.py E2E names tests that do not exist: {missing}"


def test_tier_markers_are_declared():
    config = tomllib.loads((TESTS.parent / "pyproject.toml").read_text())
    declared = {m.split(":")[0].strip()
                for m in config["tool"]["pytest"]["ini_options"]["markers"]}
    assert {"slow", "e2e"} <= declared
