"""Output-folder rules: what propsched creates, where, and what it may remove (the one place
they are written; docs/reference/threat-model.md explains them to users).

For an output location ``OUT`` (the ``--out`` folder, or the file of ``analyze``/``report``)
propsched creates only:

* ``OUT`` and its missing parents, the result files inside ``OUT`` (a design study also
  ``OUT/checkpoints/...``, a batch of missions ``OUT/<mission>/``);
* beside every file ``F`` it writes, while writing: ``.F.propsched-<owner>-<random>.tmp``,
  renamed onto ``F`` when complete (:func:`atomic_path`);
* beside every folder ``D`` it publishes whole, while writing: the staging folder
  ``.D.propsched-staging-<owner>-<random>/`` holding the marker file :data:`MARKER` (its
  owner and target) until it is renamed onto ``D`` or moved into it (:func:`staged_folder`);
* beside ``OUT`` while a run holds it: the lock ``.OUT.propsched-lock`` (host, process,
  process start time; :func:`output_lock`).

``<owner>`` is ``<host id>-<pid>``: 8 hex digits of the host name's SHA-256 and the process
id of the writer.

What it removes (:func:`clean_stale`, run by the holder of the lock): only entries it can
prove it created and that no live process owns: a temporary file whose name matches the
pattern above, a staging folder whose name matches and whose marker names the same owner,
and only where propsched writes (beside ``OUT`` under ``OUT``'s own name, in ``OUT`` and
:data:`CLEAN_DEPTH` - 1 levels below), never through a symbolic link. The owner must be on
this host and gone (no such process, or one started after the entry was written: a reused
pid). A file that merely looks like a temporary (``.notes.txt.abcdefgh.tmp``) is the user's.
When a run publishes a folder into one that already holds an earlier run's results (its
``summary.json``, campbell's ``nogo.json``), the earlier results that the new run does not
write again are removed (:func:`staged_folder`'s ``owned`` names: the command's own output
names, such as ``schedule_*.csv``), so the folder never mixes two runs; any other file in it
is the user's and is kept.
A lock is stale when its owner is gone or when it is empty or unreadable (propsched writes
its locks whole, by a hard link of a complete file, so a live run's lock is never empty);
a lock of another host is never taken over (the message names the file to remove).

The lock is keyed by the folder's real path (symbolic links resolved), so ``--out X`` and
``--out L`` with ``L -> X`` exclude each other; an output path through a dangling symbolic
link is refused before any work (:func:`check_output_dir`).

Files are created with mode 0666 and folders with 0777, less the process umask, applied by
the kernel (``os.open``/``os.mkdir`` with a mode): the umask is never changed, so threads
writing at the same time cannot see a wrong one.
"""

from __future__ import annotations

import errno
import fnmatch
import hashlib
import json
import os
import re
import secrets
import shutil
import socket
from contextlib import contextmanager
from pathlib import Path

from propsched.errors import UserError

#: marker file inside a staging folder: its owner and target (JSON)
MARKER = ".propsched-staging"
#: levels of an output folder searched for stale temporaries: the folder, its subfolders
#: (checkpoints/, a batch's mission folders) and theirs (checkpoints/<run>/)
CLEAN_DEPTH = 3
#: characters of a target's name kept in its temporaries' names (a file name has at most 255)
_NAME_KEPT = 80
#: errno values of a write that failed because of the disk or the file system, not propsched
DISK_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO, errno.EACCES,
                errno.EPERM, errno.ENAMETOOLONG, errno.EMLINK}

_TEMP = re.compile(r"^\.(?P<name>.+)\.propsched-(?P<host>[0-9a-f]{8})-(?P<pid>[0-9]+)"
                   r"-[0-9a-f]{8}\.tmp$")
_STAGE = re.compile(r"^\.(?P<name>.+)\.propsched-staging-(?P<host>[0-9a-f]{8})-"
                    r"(?P<pid>[0-9]+)-[0-9a-f]{8}$")


# ---------------------------------------------------------------- owners


def host_id() -> str:
    """8 hex digits naming this host in temporaries' names."""
    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]


def _owner_tag() -> str:
    return f"{host_id()}-{os.getpid()}"


def process_start(pid: int) -> float | None:
    """Start time of process ``pid`` [s since the epoch] from /proc (None where unknown)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        ticks = int(stat.rsplit(")", 1)[1].split()[19])
        boot = next(float(line.split()[1]) for line in
                    Path("/proc/stat").read_text().splitlines() if line.startswith("btime"))
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def process_alive(pid: int, since: float | None = None) -> bool:
    """Whether process ``pid`` runs and (with ``since``, a time its owner was known to run)
    started no later than ``since`` (else the pid was reused by a newer process)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        pass
    except OverflowError:
        return False
    if since is not None:
        started = process_start(pid)
        if started is not None and started > since + 2.0:
            return False
    return True


def _owner_gone(host: str, pid: int, since: float) -> bool:
    """Whether the owner (``host`` id, ``pid``) of an entry last written at ``since`` is
    provably gone: on this host and not running (a process of another host is never
    judged)."""
    return host == host_id() and not process_alive(pid, since)


# ---------------------------------------------------------------- writing


class WriteError(UserError):
    """The disk or file system refused a write (full, read-only, quota, permissions)."""


def write_error(path, exc: OSError) -> Exception:
    """The :class:`WriteError` of a write to ``path`` that the disk or file system refused,
    or ``exc`` itself for any other OSError (a bug)."""
    if exc.errno in DISK_ERRNOS:
        return WriteError(f"{path}: cannot write ({exc.strerror or os.strerror(exc.errno)}); "
                         "free space or choose another location for out (nothing was "
                         "published)", parameters=("out",))
    return exc


def make_folders(folder: Path) -> None:
    """``folder`` and its missing parents (mode 0777 less the umask)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise UserError(f"{folder}: a file is in the way of this output folder") from None
    except OSError as exc:
        raise write_error(folder, exc) from None


def _temp_name(target: Path) -> Path:
    """``.F.propsched-<owner>-<random>.tmp`` beside ``target`` (``F`` its name)."""
    return target.parent / (f".{target.name[:_NAME_KEPT]}.propsched-{_owner_tag()}-"
                            f"{secrets.token_hex(4)}.tmp")


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path`` (created empty, mode 0666 less the umask);
    rename it onto ``path`` if the block succeeds, remove it otherwise. A write the disk
    refuses (full, read-only) is a one-line UserError naming ``path``."""
    path = Path(path)
    make_folders(path.parent)
    while True:
        tmp = _temp_name(path)
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise write_error(path, exc) from None
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise write_error(path, exc) from None
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass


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


def _make_stage(final: Path) -> Path:
    """A new staging folder beside ``final`` with its marker."""
    while True:
        stage = final.parent / f".{final.name[:_NAME_KEPT]}.propsched-staging-" \
                               f"{_owner_tag()}-{secrets.token_hex(4)}"
        try:
            os.mkdir(stage, 0o777)
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise write_error(final, exc) from None
    try:
        fd = os.open(stage / MARKER, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        with os.fdopen(fd, "w") as fh:
            json.dump({"host": host_id(), "pid": os.getpid(), "target": final.name}, fh)
    except OSError as exc:
        shutil.rmtree(stage, ignore_errors=True)
        raise write_error(final, exc) from None
    return stage


def _stale_outputs(final: Path, written: set[str], owned: tuple[str, ...],
                   last: str) -> list[Path]:
    """Entries of ``final`` named like a result of the command (a name matching a glob of
    ``owned``) that this run did not write: an earlier run's results. Only in a folder that
    holds an earlier run's ``last`` (its summary: a results folder, not one of the user's
    where a file may merely share such a name), plain files only (a folder or a symbolic
    link of such a name is not propsched's), no hidden names."""
    marker = final / last
    if not owned or not marker.is_file() or marker.is_symlink():
        return []
    return sorted(p for p in final.iterdir()
                  if p.name not in written and not p.name.startswith(".")
                  and any(fnmatch.fnmatchcase(p.name, pattern) for pattern in owned)
                  and p.is_file() and not p.is_symlink())


@contextmanager
def staged_folder(final: str | os.PathLike, last: str = "summary.json",
                  owned: tuple[str, ...] = ()):
    """Yield a staging folder beside ``final``; if the block succeeds, publish it: renamed
    onto ``final`` when that does not exist (the folder is then complete or absent), else
    when ``final`` holds an earlier run's ``last``, every file of it named like a result of
    the command (a glob of ``owned``, e.g. ``"fig*.png"``) that this run did not write
    removed (an earlier run's: the folder must not mix two runs' results), then the new
    files moved in one by one (each rename atomic), ``last`` last, so a complete ``last``
    marks a complete folder. On failure the staging folder is removed and ``final`` is
    unchanged."""
    final = Path(final)
    make_folders(final.parent)
    stage = _make_stage(final)
    try:
        try:
            yield stage
        except WriteError as exc:  # name the folder being written, not its staging copy
            raise WriteError(str(exc).replace(str(stage), str(final))) from None
        (stage / MARKER).unlink()
        if not os.path.lexists(final):
            os.rename(stage, final)
            return
        names = sorted((p.name for p in stage.iterdir()), key=lambda n: (n == last, n))
        for path in _stale_outputs(final, set(names), owned, last):
            path.unlink(missing_ok=True)
        for name in names:
            target = final / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(stage / name, target)
    except OSError as exc:
        raise write_error(final, exc) from None
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)


# ---------------------------------------------------------------- output locations


def dangling_link(path: Path) -> Path | None:
    """The first component of ``path`` that is a symbolic link to nothing, or None."""
    for p in (path, *path.parents):
        if p.is_symlink() and not p.exists():
            return p
    return None


def _probe_writable(folder: Path, what: str) -> None:
    """Create and remove a temporary file in ``folder`` (permission bits do not tell for
    root, read-only mounts or /proc)."""
    probe = folder / f".propsched-probe.{_owner_tag()}-{secrets.token_hex(4)}"
    try:
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
    except OSError as exc:
        raise UserError(f"{what}: cannot write in {folder} ({exc.strerror}); choose another "
                        "location (out)", parameters=(what, "out")) from None
    probe.unlink(missing_ok=True)


def _nearest_existing(path: Path, what: str) -> Path:
    """The nearest existing ancestor of ``path`` (UserError if that is not a folder)."""
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{what}: {path} lies under {parent}, which is a file, not a folder; "
                        "choose another location (out)", parameters=(what, "out"))
    return parent


def _refuse_dangling(path: Path, what: str) -> None:
    link = dangling_link(path)
    if link is not None:
        raise UserError(f"{what}: {link} is a symbolic link to {os.readlink(link)}, which "
                        "does not exist; create its target or choose another out",
                        parameters=(what, "out"))


def check_output_dir(path: str | os.PathLike, what: str = "out") -> Path:
    """``path`` if propsched can write a folder there (an existing writable folder, or a new
    one under a writable folder, not through a dangling symbolic link); a one-line UserError
    otherwise. Called before any work."""
    path = Path(path)
    _refuse_dangling(path, what)
    if path.exists() and not path.is_dir():
        raise UserError(f"{what}: {path} is a file, not a folder; give a folder path",
                        parameters=(what,))
    _probe_writable(path if path.is_dir() else _nearest_existing(path, what), what)
    return path


def check_output_file(path: str | os.PathLike, what: str = "out",
                      example: str = "out.csv") -> Path:
    """``path`` if propsched can write a file there (not a folder, in a writable folder, not
    through a dangling symbolic link); a one-line UserError otherwise. Called before any
    work."""
    path = Path(path)
    _refuse_dangling(path, what)
    if path.is_dir():
        raise UserError(f"{what}: {path} is a folder; give a file name (e.g. "
                        f"{path / example})", parameters=(what,))
    parent = path.parent if path.parent.is_dir() else _nearest_existing(path, what)
    _probe_writable(parent, what)
    return path


#: longest name of an output folder made from a mission file's name [characters]
MAX_FOLDER_NAME = 120


def folder_name(name: str, source) -> str:
    """``name`` if it can name an output subfolder (not empty, ``.``, ``..`` or hidden, no
    path separator or control character, at most :data:`MAX_FOLDER_NAME` characters);
    a one-line UserError naming ``source`` otherwise."""
    bad = (not name or name.startswith(".") or "/" in name or "\\" in name
           or any(ord(c) < 32 for c in name) or len(name) > MAX_FOLDER_NAME)
    if bad:
        raise UserError(f"{source}: the file name gives no usable output folder name "
                        f"({name[:40]!r}); rename the file (letters, digits, '_', '-', at "
                        f"most {MAX_FOLDER_NAME} characters, not starting with '.')")
    return name


# ---------------------------------------------------------------- locks and cleanup


def lock_path(folder: str | os.PathLike) -> Path:
    """The lock file of output folder ``folder``: beside its real path (links resolved)."""
    real = Path(os.path.realpath(folder))
    return real.parent / f".{real.name}.propsched-lock"


def _my_lock_text() -> str:
    return f"{socket.gethostname()} {os.getpid()} {process_start(os.getpid()) or 0:.2f}\n"


def _create_lock(lock: Path) -> bool:
    """Create ``lock`` whole (a complete file hard-linked into place); False if it exists."""
    tmp = _temp_name(lock)
    try:
        fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        with os.fdopen(fd, "w") as fh:
            fh.write(_my_lock_text())
        try:
            os.link(tmp, lock)
            return True
        except FileExistsError:
            return False
    except OSError as exc:
        raise write_error(lock, exc) from None
    finally:
        tmp.unlink(missing_ok=True)


def _lock_owner(lock: Path) -> tuple[str, int, float] | None:
    """(host, pid, start) written in ``lock``; None when it is empty or unreadable."""
    try:
        host, pid, start = lock.read_text(errors="replace").split()
        return host, int(pid), float(start)
    except (OSError, ValueError):
        return None


def _stale_lock(lock: Path) -> bool:
    owner = _lock_owner(lock)
    if owner is None:
        return True  # locks are written whole: an empty or garbled one is no live run's
    host, pid, start = owner
    if host != socket.gethostname():
        return False
    return not process_alive(pid, start if start > 0 else None)


def _remove_if_same(path: Path, inode: int) -> None:
    """Remove ``path`` if it is still the file ``inode`` judged stale (not a newer one)."""
    try:
        if os.lstat(path).st_ino == inode:
            path.unlink()
    except FileNotFoundError:
        pass


@contextmanager
def output_lock(folder: str | os.PathLike, what: str = "out"):
    """Hold the lock of output folder ``folder`` for the block (:func:`lock_path`). A second
    run writing the same folder (under any name) gets a one-line UserError; a stale lock
    (module docstring) is taken over. Holding the lock, the stale temporaries of killed
    runs in and beside the folder are removed (:func:`clean_stale`). Folders made only to
    hold the lock are removed again when the block fails."""
    lock = lock_path(folder)
    created = [p for p in (lock.parent, *lock.parent.parents) if not p.exists()]
    make_folders(lock.parent)
    for _ in range(3):
        if _create_lock(lock):
            break
        try:
            inode = os.lstat(lock).st_ino
        except FileNotFoundError:
            continue
        if _stale_lock(lock):
            _remove_if_same(lock, inode)
            continue
        host, pid, _ = _lock_owner(lock) or ("?", -1, 0)
        raise UserError(f"{what}: another propsched run (process {pid} on {host}) is writing "
                        f"{folder}; wait for it to finish or choose another folder (remove "
                        f"{lock} if no such run exists)", parameters=(what,))
    else:
        raise UserError(f"{what}: could not take the lock {lock}; retry", parameters=(what,))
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


def _stale_temp(entry: os.DirEntry) -> bool:
    m = _TEMP.match(entry.name)
    if not m or not entry.is_file(follow_symlinks=False):
        return False
    return _owner_gone(m["host"], int(m["pid"]), entry.stat(follow_symlinks=False).st_mtime)


def _stale_stage(entry: os.DirEntry) -> bool:
    m = _STAGE.match(entry.name)
    if not m or not entry.is_dir(follow_symlinks=False):
        return False
    try:
        marker = json.loads(Path(entry.path, MARKER).read_text())
        ours = marker.get("host") == m["host"] and marker.get("pid") == int(m["pid"])
        written = os.lstat(Path(entry.path, MARKER)).st_mtime
    except (OSError, ValueError, AttributeError):
        return False  # no marker of ours: not provably propsched's
    return ours and _owner_gone(m["host"], int(m["pid"]), written)


def _entries(folder: Path) -> list[os.DirEntry]:
    try:
        with os.scandir(folder) as it:
            return list(it)
    except OSError:
        return []


def clean_stale(folder: str | os.PathLike, depth: int = CLEAN_DEPTH) -> list[Path]:
    """Remove the stale temporaries and staging folders of killed runs (module docstring):
    beside ``folder`` those of ``folder`` itself, inside it down to ``depth`` levels; call
    only while holding :func:`output_lock`. Returns what was removed."""
    folder = Path(folder)
    real = Path(os.path.realpath(folder))  # --out itself may be a link; links below it not
    removed: list[Path] = []
    candidates = []
    for name, parent in {(folder.name, folder.parent), (real.name, real.parent)}:
        mine = (f".{name[:_NAME_KEPT]}.propsched-", f"..{name}.propsched-lock")
        candidates += [e for e in _entries(parent) if e.name.startswith(mine)]
    level = [real] if real.is_dir() else []
    for _ in range(depth):
        nxt = []
        for d in level:
            for e in _entries(d):
                if _TEMP.match(e.name) or _STAGE.match(e.name):
                    candidates.append(e)
                elif e.is_dir(follow_symlinks=False):
                    nxt.append(Path(e.path))
        level = nxt
    for e in candidates:
        if _stale_temp(e):
            Path(e.path).unlink(missing_ok=True)
        elif _stale_stage(e):
            shutil.rmtree(e.path, ignore_errors=True)
        else:
            continue
        removed.append(Path(e.path))
    return removed


def remove_if_created(path: Path, existed: bool) -> None:
    """Remove the folder ``path`` if this run created it (``existed`` False when the run
    started): a failed run leaves no folder of its own behind."""
    if not existed and path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
