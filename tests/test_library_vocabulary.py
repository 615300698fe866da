"""The library speaks its own vocabulary (issue 24 items 1 and 5), checked on the source:

* no error raised outside ``propsched/commands/`` puts a CLI flag (``--rpm-min``) in its
  message: library errors name the Python parameter and list it in ``parameters``, and the
  commands layer restates them with its flags (``propsched.commands.flags.FLAGS``);
* every parameter a library error lists has a flag there (else the CLI would print a Python
  name the user never typed);
* only the commands layer and the configuration/runtime modules read the environment.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from propsched.commands.flags import FLAGS

SRC = Path(__file__).resolve().parents[1] / "src" / "propsched"
#: a CLI flag: two dashes and a lower-case letter, not inside a longer word
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
#: a command line quoted in backticks (`python scripts/build_polars.py --ncrit 6`) is a
#: command to run, not a parameter of the call that failed
COMMAND = re.compile(r"`[^`]*`")
#: the modules that may read the environment: the commands layer (a folder), the run
#: configuration and the process runtime (issue 24 item 1, "Must show")
ENV_ALLOWED = ("commands/", "config.py", "runtime.py")
#: parameters of the Python API only: no CLI run can raise their errors
API_ONLY = {"limits"}  # schedule_mission(limits=Limits(...)) with rpm_range etc. as well
#: the names of the os module that read or write the environment
ENV_NAMES = {"environ", "environb", "getenv", "getenvb", "putenv", "unsetenv"}


def library_modules():
    """(path relative to propsched/, parsed module) of every module outside commands/."""
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if not rel.startswith("commands/"):
            yield rel, ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _text(node: ast.AST) -> str:
    """A string literal or f-string as text, each replacement field written as ``{}``."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(_text(v) if isinstance(v, ast.Constant) else "{}" for v in node.values)
    return ""


def _is_error_call(node: ast.AST) -> bool:
    """A call of a class named ...Error / ...Unreachable (UserError, WriteError, ...)."""
    if not isinstance(node, ast.Call):
        return False
    f = node.func
    name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
    return name.endswith(("Error", "Unreachable"))


def flags_in_errors(tree: ast.AST) -> list[tuple[int, str, str]]:
    """(line, flag, text) of every CLI flag in the string literals of the raise statements
    and error constructions of ``tree`` (backquoted commands left out)."""
    found, seen = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and node.exc is not None:
            roots = [node.exc]
        elif _is_error_call(node):
            roots = [node]
        else:
            continue
        for root in roots:
            subs = list(ast.walk(root))
            parts = {id(v) for s in subs if isinstance(s, ast.JoinedStr) for v in s.values}
            for sub in subs:
                if id(sub) not in parts | seen:  # an f-string is read as one text
                    seen.add(id(sub))
                    text = COMMAND.sub("", _text(sub))
                    found += [(sub.lineno, flag, text[:80]) for flag in FLAG.findall(text)]
    return found


def environment_reads(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, name) of every read or write of the environment through the os module in
    ``tree``: ``os.environ``, ``os.getenv`` (under any alias of os) and names imported from
    os (``from os import environ``)."""
    aliases = {"os"}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            aliases |= {a.asname or a.name for a in node.names if a.name == "os"}
        elif isinstance(node, ast.ImportFrom) and node.module == "os":
            found += [(node.lineno, f"from os import {a.name}") for a in node.names
                      if a.name in ENV_NAMES]
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and node.attr in ENV_NAMES
                and isinstance(node.value, ast.Name) and node.value.id in aliases):
            found.append((node.lineno, f"{node.value.id}.{node.attr}"))
    return found


def test_the_scans_find_what_they_look_for():
    """The scanners are not vacuous: each finds its target in a small source."""
    tree = ast.parse('def f(x):\n    if x:\n        raise UserError(f"--rpm-min {x} must be '
                     'positive; rebuild with `build.py --out D`")\n'
                     '    return UserError("use --tip-mach-max")\n')
    assert [flag for _, flag, _ in flags_in_errors(tree)] == ["--rpm-min", "--tip-mach-max"]
    tree = ast.parse("import os as o\nfrom os import getenv\na = o.environ.get('X')\n")
    assert sorted(name for _, name in environment_reads(tree)) == ["from os import getenv",
                                                                   "o.environ"]


def test_no_library_error_names_a_cli_flag():
    """Library errors name their parameters (rpm_min), not the CLI's flags (--rpm-min)."""
    bad = [f"{rel}:{line}: {flag} in {text!r}" for rel, tree in library_modules()
           for line, flag, text in flags_in_errors(tree)]
    assert not bad, "CLI flags in library errors:\n" + "\n".join(bad)


def test_every_parameter_a_library_error_lists_has_a_cli_flag():
    """The literal names in ``parameters=(...)`` of library errors are all mapped by FLAGS
    (names held in variables, e.g. the limits' loop, are covered by the behaviour tests)."""
    listed = {}
    for rel, tree in library_modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.keyword) and node.arg == "parameters":
                for sub in ast.walk(node.value):
                    if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                        listed.setdefault(sub.value, f"{rel}:{sub.lineno}")
    assert len(listed) > 30  # the scan reached the library's errors
    missing = {name: where for name, where in listed.items()
               if name not in FLAGS and name not in API_ONLY}
    assert not missing, f"parameters without a CLI flag in commands/flags.py: {missing}"


def test_only_the_commands_layer_and_the_configuration_read_the_environment():
    """Issue 24 item 1, Must show: ``grep`` finds no ``os.environ`` outside the commands
    layer and the configuration module (here also :mod:`propsched.runtime`, whose process
    settings only the commands layer or ``api.configure`` apply)."""
    bad = [f"{rel}:{line}: {name}" for rel, tree in library_modules()
           if not rel.startswith(ENV_ALLOWED) and rel not in ENV_ALLOWED
           for line, name in environment_reads(tree)]
    assert not bad, "environment read outside " + ", ".join(ENV_ALLOWED) + ":\n" + \
        "\n".join(bad)
