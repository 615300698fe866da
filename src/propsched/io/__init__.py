"""File input and output at the edge: guarded reads of user files (size and nesting limits
checked before parsing, :mod:`propsched.io.validate` for the physical sanity of their data)
and, from :mod:`propsched.io.folders` (the output-folder rules), atomic writes, output
locks and staging folders."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

from propsched.errors import UserError
from propsched.io.folders import (  # noqa: F401 (the writing half of the io interface)
    atomic_path,
    check_output_dir,
    check_output_file,
    clean_stale,
    output_lock,
    staged_folder,
    write_csv_atomic,
    write_json_atomic,
    write_text_atomic,
)

# ---------------------------------------------------------------- reading user files

#: largest user file read, per kind [bytes]: far above any real file of that kind, small enough
#: that parsing cannot exhaust memory or take minutes (a 50 MB propeller JSON did)
MAX_BYTES = {"propeller": 4_000_000, "nogo": 2_000_000, "mission": 20_000_000,
             "rpm schedule": 20_000_000,
             "polar": 10_000_000, "section-property": 10_000_000, "json": 20_000_000,
             "csv": 50_000_000, "powertrain": 1_000_000, "powertrain map": 10_000_000,
             "requirements": 1_000_000}
#: file-name endings a kind of file must have when another file names it (a propeller's
#: ``polar_csv``): such a path cannot make propsched read a file that is no such CSV
SUFFIXES = {"polar": (".csv", ".txt")}
#: deepest nesting of brackets allowed in a user JSON file (propsched's own files use < 6)
MAX_JSON_DEPTH = 32


def check_size(path: str | os.PathLike, kind: str) -> Path:
    """``path`` if it is a readable file no larger than ``MAX_BYTES[kind]``; UserError
    otherwise (checked before the file is parsed)."""
    path = Path(path)
    if kind in SUFFIXES and path.suffix.lower() not in SUFFIXES[kind]:
        raise UserError(f"{path}: a {kind} file must be named *{' or *'.join(SUFFIXES[kind])}; "
                        f"propsched reads a {kind} file only under such a name")
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise UserError(f"{kind} file not found: {path}") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    if not path.is_file():
        raise UserError(f"{path}: not a file (expected a {kind} file)")
    limit = MAX_BYTES[kind]
    if size > limit:
        raise UserError(f"{path}: {size / 1e6:.1f} MB is larger than any {kind} file "
                        f"propsched reads (limit {limit / 1e6:g} MB); check the file")
    return path


def json_depth(text: str) -> int:
    """Deepest bracket nesting of a JSON text, counted on the raw characters before parsing
    (brackets inside strings count too, so this is an upper bound for ordinary files)."""
    import numpy as np

    raw = np.frombuffer(text.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    step = (np.isin(raw, (ord("["), ord("{"))).astype(np.int64)
            - np.isin(raw, (ord("]"), ord("}"))))
    return int(np.cumsum(step).max(initial=0))


def load_json_text(text: str, where: str):
    """Parse a user JSON text after checking its nesting depth; UserError naming ``where``
    with the line and column of a syntax error."""
    if json_depth(text) > MAX_JSON_DEPTH:
        raise UserError(f"{where}: JSON nested deeper than {MAX_JSON_DEPTH} levels; not a "
                        "propsched file")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(f"{where}: invalid JSON at line {exc.lineno} column {exc.colno}: "
                        f"{exc.msg}") from None
    except RecursionError:  # brackets hidden in strings fooled the depth count
        raise UserError(f"{where}: JSON nested too deeply; not a propsched file") from None


def read_json(path: str | os.PathLike, kind: str = "json"):
    """Read a user JSON file: size (:data:`MAX_BYTES`) and depth (:data:`MAX_JSON_DEPTH`)
    checked before parsing, UTF-8 with or without BOM; every failure a one-line UserError."""
    path = check_size(path, kind)
    return load_json_text(_user_text(path, f"{kind} JSON", "utf-8-sig"), str(path))


def _user_text(path: Path, what: str, encoding: str = "utf-8") -> str:
    """The text of a size-checked user file; not UTF-8 or unreadable: a one-line UserError
    naming ``what`` the file should be."""
    try:
        return path.read_text(encoding=encoding)
    except UnicodeDecodeError:
        raise UserError(f"{path}: not UTF-8 text; save the {what} as UTF-8") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None


def read_toml(path: str | os.PathLike, kind: str = "requirements") -> dict:
    """Read a user TOML file: size (:data:`MAX_BYTES`) and bracket nesting checked before
    parsing, UTF-8 with or without a BOM (Windows editors write one; tomllib refuses it),
    every value within the TOML limits of :mod:`propsched.io.validate` (nesting, integer
    size, text and array length); every failure a one-line UserError."""
    import tomllib

    from propsched.io import validate

    path = check_size(path, kind)
    text = _user_text(path, f"{kind} TOML", "utf-8-sig")
    if validate.toml_depth(text) > validate.MAX_TOML_DEPTH:
        raise UserError(f"{path}: TOML nested deeper than {validate.MAX_TOML_DEPTH} levels; "
                        f"not a {kind} file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML ({exc}); fix the syntax") from None
    except RecursionError:  # brackets hidden in strings fooled the depth count
        raise UserError(f"{path}: TOML nested too deeply; not a {kind} file") from None
    validate.check_toml_values(data, str(path))
    return data


def read_text_lines(path: str | os.PathLike) -> list[str]:
    """The lines of a text file (UTF-8, a BOM tolerated; undecodable bytes replaced)."""
    return Path(path).read_text(encoding="utf-8-sig", errors="replace").splitlines()


def check_unique_columns(path: str | os.PathLike, fix: str = "keep one") -> None:
    """A CSV header naming a column twice (pandas renames the second ``thrust_N.1``, which
    then passes as another column): a one-line UserError naming the file, the header line
    (the first that is neither blank nor a ``#`` comment) and the column, then ``fix``."""
    import csv

    number, header = next(((k, line) for k, line in enumerate(read_text_lines(path), start=1)
                           if line.strip() and not line.lstrip().startswith("#")), (1, ""))
    names = [c.strip() for c in next(csv.reader([header]), [])]
    for k, name in enumerate(names):
        if name in names[:k]:
            from propsched.io.validate import excerpt

            raise UserError(f"{path}, line {number}: column {excerpt(name)} given twice; {fix}",
                            file=path, row=number, column=name)


def csv_data_line_numbers(path: str | os.PathLike) -> list[int]:
    """File line number (1-based) of each data row of a CSV read with ``comment="#"``: the
    header is the first line that is neither blank nor a ``#`` comment, and blank and comment
    lines are skipped as pandas skips them, so error messages can name the line an editor
    shows."""
    numbers = [k for k, line in enumerate(read_text_lines(path), start=1)
               if line.strip() and not line.lstrip().startswith("#")]
    return numbers[1:]


def csv_field_count_error(path: str | os.PathLike, source) -> UserError | None:
    """The one-line UserError of a CSV line with more fields than its header, naming the
    file, the file line (comment and blank lines counted, as an editor shows) and the fix;
    None when ``source`` shows no such line. ``source`` is what ``pandas.read_csv`` gave: its
    ParserError (a later data line too long: pandas names the line) or the frame it read
    (the first data line longer than the header: pandas then takes every line's first
    fields for the index, and the frame's columns are shifted)."""
    fix = "remove the extra commas (a trailing comma, or a value holding a comma: quote it)"
    if isinstance(source, Exception):
        found = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(source))
        if found is None:
            return None
        want, line, saw = (int(g) for g in found.groups())
    else:
        import pandas as pd

        if isinstance(source.index, pd.RangeIndex):
            return None
        lines = csv_data_line_numbers(path)
        want = len(source.columns)
        line, saw = (lines[0] if lines else 2), want + source.index.nlevels
    return UserError(f"{path}, line {line}: {saw} fields, the header has {want}; {fix}",
                     file=path, row=line)


def csv_comment_fields(path: str | os.PathLike) -> dict[str, str]:
    """``key: value`` pairs of the ``#`` comment lines before a CSV's header (keys lower
    case), e.g. ``# reference: paper``."""
    fields: dict[str, str] = {}
    for line in read_text_lines(path):
        text = line.strip()
        if text and not text.startswith("#"):
            break
        key, sep, value = text.lstrip("#").partition(":")
        if sep and key.strip() and " " not in key.strip():
            fields[key.strip().lower()] = value.strip()
    return fields


#: what a column name quoted in a message looks like; a header cell that does not is no
#: column name (the file is something else, and its contents are not repeated)
_COLUMN_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_ .()%/\[\]-]{0,39}$")
#: most column names quoted in one message
MAX_COLUMNS_SHOWN = 12


def found_columns_text(found) -> str:
    """``found 'a', 'b'`` for a missing-column message, with a hint when the header reads as
    one column holding another delimiter (a ';', tab or '|' separated file). Only cells that
    look like column names are quoted (at most :data:`MAX_COLUMNS_SHOWN`): a header of other
    text (a file that is no CSV of this kind) is described, never repeated."""
    found = [str(c).strip() for c in found]
    if len(found) == 1 and any(d in found[0] for d in ";\t|"):
        parts = [p.strip() for p in re.split(r"[;\t|]", found[0])]
        if all(_COLUMN_NAME.match(p) for p in parts):
            return (f"found {found[0][:80]!r} (one column: is the file separated by ';', "
                    "tabs or '|'? use commas)")
    if not found:
        return "found no header"
    if not all(_COLUMN_NAME.match(c) for c in found):
        return (f"found a first line of {len(found)} field(s) that are not column names (is "
                "it a CSV file of this kind?)")
    shown = ", ".join(repr(c) for c in found[:MAX_COLUMNS_SHOWN])
    more = f" and {len(found) - MAX_COLUMNS_SHOWN} more" if len(found) > MAX_COLUMNS_SHOWN else ""
    return f"found {shown}{more}"
