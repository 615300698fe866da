"""File input and output at the edge: atomic writes (write to a temporary file in the target
folder, then rename) and guarded reads of user files (size and nesting limits checked before
parsing)."""

from __future__ import annotations

import json
import os
import re
import socket
import tempfile
from contextlib import contextmanager
from pathlib import Path

from propsched.errors import UserError


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json_atomic(path: str | os.PathLike, data) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def write_csv_atomic(path: str | os.PathLike, frame) -> None:
    """Write a pandas DataFrame to ``path`` atomically (no index column)."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


# ---------------------------------------------------------------- reading user files

#: largest user file read, per kind [bytes]: far above any real file of that kind, small enough
#: that parsing cannot exhaust memory or take minutes (a 50 MB propeller JSON did)
MAX_BYTES = {"propeller": 4_000_000, "nogo": 2_000_000, "mission": 20_000_000,
             "rpm schedule": 20_000_000,
             "polar": 10_000_000, "section-property": 10_000_000, "json": 20_000_000,
             "csv": 50_000_000, "powertrain": 1_000_000, "powertrain map": 10_000_000}
#: deepest nesting of brackets allowed in a user JSON file (propsched's own files use < 6)
MAX_JSON_DEPTH = 32


def check_size(path: str | os.PathLike, kind: str) -> Path:
    """``path`` if it is a readable file no larger than ``MAX_BYTES[kind]``; UserError
    otherwise (checked before the file is parsed)."""
    path = Path(path)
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
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise UserError(f"{path}: not UTF-8 text; save the {kind} JSON as UTF-8") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    return load_json_text(text, str(path))


# ---------------------------------------------------------------- output locations


def _probe_writable(folder: Path, what: str) -> None:
    """Create and remove a temporary file in ``folder`` (permission bits do not tell for
    root, read-only mounts or /proc)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".propsched-probe.", dir=folder)
    except OSError as exc:
        raise UserError(f"{what}: cannot write in {folder} ({exc.strerror}); choose another "
                        "location with --out") from None
    os.close(fd)
    os.unlink(tmp)


def _nearest_existing(path: Path, what: str) -> Path:
    """The nearest existing ancestor of ``path`` (UserError if that is not a folder)."""
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{what}: {path} lies under {parent}, which is a file, not a folder; "
                        "choose another location with --out")
    return parent


def check_output_dir(path: str | os.PathLike, what: str = "--out") -> Path:
    """``path`` if propsched can write a folder there (an existing writable folder, or a new
    one under a writable folder); a one-line UserError otherwise. Called before any work."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"{what}: {path} is a file, not a folder; give a folder path")
    _probe_writable(path if path.is_dir() else _nearest_existing(path, what), what)
    return path


def check_output_file(path: str | os.PathLike, what: str = "--out",
                      example: str = "out.csv") -> Path:
    """``path`` if propsched can write a file there (not a folder, in a writable folder);
    a one-line UserError otherwise. Called before any work."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{what}: {path} is a folder; give a file name (e.g. "
                        f"{path / example})")
    parent = path.parent if path.parent.is_dir() else _nearest_existing(path, what)
    _probe_writable(parent, what)
    return path


# ---------------------------------------------------------------- output folders

#: name pattern of the temporaries :func:`atomic_path` and :func:`staged_folder` leave behind
#: when a run is killed (SIGKILL, power loss)
_TEMP = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$|^\..+\.staging-[A-Za-z0-9_]{8}$")


def _lock_path(folder: Path) -> Path:
    folder = Path(os.path.abspath(folder))
    return folder.parent / f".{folder.name}.propsched-lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


@contextmanager
def output_lock(folder: str | os.PathLike, what: str = "--out"):
    """Hold the lock of output folder ``folder`` for the block: a file
    ``.<folder name>.propsched-lock`` beside it naming this host and process. A second run
    writing the same folder gets a one-line UserError; a lock left by a killed run (same
    host, process gone) is taken over. Holding the lock, the temporaries of killed runs in
    and beside the folder are removed (:func:`clean_stale`)."""
    lock = _lock_path(folder)
    created = [p for p in (lock.parent, *lock.parent.parents) if not p.exists()]
    lock.parent.mkdir(parents=True, exist_ok=True)
    me = f"{socket.gethostname()} {os.getpid()}"
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                host, pid = lock.read_text().split()
                pid = int(pid)
            except (OSError, ValueError):
                host, pid = "", -1
            if host == socket.gethostname() and not _alive(pid):
                lock.unlink(missing_ok=True)  # left by a killed run
                continue
            raise UserError(f"{what}: another propsched run (process {pid} on {host or '?'}) "
                            f"is writing {folder}; wait for it to finish or choose another "
                            f"folder (remove {lock} if no such run exists)") from None
        with os.fdopen(fd, "w") as fh:
            fh.write(me)
        break
    try:
        clean_stale(folder)
        yield Path(folder)
    finally:
        lock.unlink(missing_ok=True)
        for p in created:  # folders made only for the lock, left empty by a failed run
            try:
                p.rmdir()
            except OSError:
                break


def clean_stale(folder: str | os.PathLike, depth: int = 3) -> list[Path]:
    """Remove the temporaries killed runs left in ``folder`` (down to ``depth`` levels) and
    its staging folders beside it; call only while holding :func:`output_lock`."""
    import shutil

    folder = Path(folder)
    removed: list[Path] = []
    beside = folder.parent.glob(f".{folder.name}.staging-*") if folder.parent.is_dir() else []
    candidates = list(beside)
    level = [folder] if folder.is_dir() else []
    for _ in range(depth):
        nxt = []
        for d in level:
            for p in d.iterdir():
                if _TEMP.match(p.name):
                    candidates.append(p)
                elif p.is_dir() and not p.is_symlink():
                    nxt.append(p)
        level = nxt
    for p in candidates:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        removed.append(p)
    return removed


@contextmanager
def staged_folder(final: str | os.PathLike, last: str = "summary.json"):
    """Yield a staging folder beside ``final``; if the block succeeds, publish it: renamed
    onto ``final`` when that does not exist (the folder is then complete or absent), else
    its files moved into ``final`` one by one (each rename atomic), ``last`` last, so a
    complete ``last`` marks a complete folder. On failure the staging folder is removed."""
    import shutil

    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{final.name}.staging-", dir=final.parent))
    try:
        yield stage
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes 0700
        if not final.exists():
            os.rename(stage, final)
            return
        names = sorted((p.name for p in stage.iterdir()), key=lambda n: (n == last, n))
        for name in names:
            target = final / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(stage / name, target)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)


def read_text_lines(path: str | os.PathLike) -> list[str]:
    """The lines of a text file (UTF-8, a BOM tolerated; undecodable bytes replaced)."""
    return Path(path).read_text(encoding="utf-8-sig", errors="replace").splitlines()


def csv_data_line_numbers(path: str | os.PathLike) -> list[int]:
    """File line number (1-based) of each data row of a CSV read with ``comment="#"``: the
    header is the first line that is neither blank nor a ``#`` comment, and blank and comment
    lines are skipped as pandas skips them, so error messages can name the line an editor
    shows."""
    numbers = [k for k, line in enumerate(read_text_lines(path), start=1)
               if line.strip() and not line.lstrip().startswith("#")]
    return numbers[1:]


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


def found_columns_text(found) -> str:
    """``found 'a', 'b'`` for a missing-column message, with a hint when the header reads as
    one column holding another delimiter (a ';', tab or '|' separated file)."""
    found = [str(c) for c in found]
    text = "found " + (", ".join(repr(c) for c in found) or "no header")
    if len(found) == 1 and any(d in found[0] for d in ";\t|"):
        text += " (one column: is the file separated by ';', tabs or '|'? use commas)"
    return text
