"""The import graph of propsched, read from the source (every import statement, module-level
and inside functions): no import circle between modules or between subpackages, lower layers
never import higher ones, only the command layer sees argparse or prints, only plot modules
load matplotlib, and a light subcommand starts without the heavy libraries."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "propsched"

#: the layers, lowest first: a unit (top-level module or subpackage of propsched) may import
#: units of strictly lower layers only; units of one layer are independent of each other
LAYERS = (
    {"propsched", "errors", "runtime"},  # runtime: process settings (commands apply them)
    {"io", "atmosphere", "parallel", "compressibility", "envelope", "config", "reynolds"},
    {"polars", "powertrain"},  # powertrain: the motor / engine models beside the BEM
    {"geometry"},
    {"bem"},
    {"analysis", "structure"},
    # design uses the blade-dynamics model for its structural constraint (design.margin);
    # structure knows nothing of the design search
    {"design"},
    {"schedule"},  # uses the no-go bands of structure
    {"plots", "report"},
    {"api"},  # the Python API (propsched/__init__ re-exports it lazily, by importlib)
    {"commands"},
    {"cli"},  # the console-script entry point
    {"__main__"},  # python -m propsched
)
LAYER_OF = {unit: k for k, layer in enumerate(LAYERS) for unit in layer}
COMMANDS = {"commands", "cli", "__main__"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _unit(module: str) -> str:
    """``propsched.design.study`` -> ``design``; ``propsched`` -> ``propsched``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _imports(module: str) -> list[tuple[str, int]]:
    """(imported name, line) of every import statement of ``module``, relative imports
    resolved, ``from a import b`` read as module ``a.b`` where that is a module."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    package = module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                out.append((sub if sub in MODULES else base, node.lineno))
    return out


def _graph() -> dict[str, set[str]]:
    return {m: {name for name, _ in _imports(m) if name in MODULES and name != m}
            for m in MODULES}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (a list of nodes, first = last), or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 finished
    path: list[str] = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_graph_is_read_from_the_source():
    # the reader must see what the package really imports, or every check below is empty
    graph = _graph()
    assert "propsched.commands.schedule" in graph
    assert "propsched.schedule.result" in graph["propsched.commands.schedule"]
    assert "propsched.polars" in graph["propsched.geometry"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_circle_between_modules():
    assert _cycle(_graph()) is None


def test_no_import_circle_between_subpackages():
    units: dict[str, set[str]] = {}
    for m, targets in _graph().items():
        units.setdefault(_unit(m), set()).update(_unit(t) for t in targets if _unit(t) !=
                                                 _unit(m))
    assert _cycle(units) is None


def test_every_unit_has_a_layer():
    assert {_unit(m) for m in MODULES} <= set(LAYER_OF)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_lower_layers_never_import_higher_ones(module):
    unit = _unit(module)
    for name, line in _imports(module):
        if not name.startswith("propsched") or name == module:
            continue
        target = _unit(name)
        if target == unit:
            continue
        assert LAYER_OF[target] < LAYER_OF[unit], (
            f"{MODULES[module]}:{line}: {unit} imports {name} (layer {LAYER_OF[target]} "
            f">= {LAYER_OF[unit]})")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_only_commands_see_argparse_print_or_plots(module):
    if _unit(module) in COMMANDS:
        return
    # the Python API is an edge like the CLI: it may call the plot modules (write_figures)
    is_plots = module.split(".")[-1] == "plots" or module == "propsched.api"
    for name, line in _imports(module):
        where = f"{MODULES[module]}:{line}"
        assert name.split(".")[0] != "argparse", f"{where}: argparse outside the commands"
        if name.split(".")[-1] == "plots" and name.startswith("propsched"):
            assert is_plots, f"{where}: {module} draws ({name}); only commands call plots"
        if name.split(".")[0] == "matplotlib":
            assert is_plots, f"{where}: matplotlib outside a plots module"
    tree = ast.parse(MODULES[module].read_text())
    prints = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Call)
              and isinstance(n.func, ast.Name) and n.func.id == "print"]
    assert not prints, f"{MODULES[module]}:{prints[0]}: print outside the commands"


def test_every_subcommand_has_its_module_in_the_command_layer():
    from propsched.commands.main import SUBCOMMANDS, build_parser

    for name, (module, _) in SUBCOMMANDS.items():
        assert module in MODULES and _unit(module) == "commands", module
        chosen = build_parser(name)._subparsers._group_actions[0].choices
        # the chosen subcommand's options were added, the others are listed by name only
        assert len(chosen[name]._actions) > 1, name
        assert all(len(p._actions) == 1 for other, p in chosen.items() if other != name)


def test_starting_a_light_subcommand_loads_no_heavy_library():
    # only the chosen subcommand's module is imported (and the plots where they draw), so
    # `polars list` does not pay for SciPy, pandas, pymoo, CasADi, matplotlib or Dask
    code = ("import sys; from propsched.commands.main import build_parser; "
            "build_parser('polars').parse_args(['polars', 'list']); "
            "print(sorted(m for m in ('matplotlib', 'dask', 'distributed', 'scipy', 'pandas', "
            "'pymoo', 'casadi') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(SRC), "PATH": ""})
    assert out.stdout.strip() == "[]"
