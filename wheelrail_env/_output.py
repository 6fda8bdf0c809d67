"""Output folders written whole or not at all, and single files replaced atomically.

Every command that writes a run folder (train.py, evaluate.py, ``python -m wheelrail_env simulate / estimate /
paper / episode``) does it through :func:`output_folder`::

    with output_folder(out, "estimate", known=("estimate.csv", "estimate.json")) as run:
        with run.writing("estimate.csv") as path:
            write_csv(rows, path)
        run.write_text("estimate.json", text)
    # here ``out`` holds the new files and only them; on any error it holds what it held before

The context

1. checks the destination before any work is done: the folder's parent exists or can be created and is
   writable, its file system has :data:`MIN_FREE_BYTES` free, and an existing destination holds only what a
   run of the same command wrote (it is replaced as a whole, so a folder with anything else in it is refused
   rather than deleted);
2. takes an advisory lock, ``flock`` on ``.NAME.lock`` beside the destination, held for the whole run: a
   second run on the same folder fails at once with an :class:`OutputError` naming the folder, the lock file
   and the holder's pid (the lock binds only wheelrail's runs; other programs may still write there);
3. removes what an interrupted earlier run left beside the destination (``.NAME.tmp-*`` and ``.NAME.old-*``),
   after putting the old folder back if a crash caught it moved aside (see 5.);
4. yields a :class:`RunFolder` whose :attr:`~RunFolder.path` is a new hidden sibling ``.NAME.tmp-<run id>``:
   everything is written there;
5. on success writes :data:`MANIFEST` (``run.json``: run id, command, time, sha256 of every file), fsyncs every
   file and folder in it, and puts it in place. A new destination is one ``rename``. An existing one is
   swapped with the new folder in one ``renameat2(RENAME_EXCHANGE)`` call where the system offers it (Linux
   3.15+, glibc 2.28+, local file systems), so that a reader always finds the complete old or the complete new
   folder; elsewhere the old folder is renamed aside to ``.NAME.old-<run id>`` and the new one renamed in:
   between those two renames (microseconds, SIGINT and SIGTERM blocked) the name is missing, and a crash
   there is repaired by the next run, which puts the old folder back before anything else. The old contents
   are deleted last;
6. on any error (an exception, Ctrl-C) deletes the temporary folder and leaves the destination as it was;
   an ``OSError`` (a full disk, a read-only file system) becomes an :class:`OutputError` naming the file.

A SIGKILL or a power cut at any point leaves the complete old or the complete new folder under the final
name, and at worst a hidden temporary folder that the next run on that destination removes.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime
import errno
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import sys
import uuid
from pathlib import Path
from typing import Any, Iterable, Iterator

from .errors import OutputError

if sys.platform != "win32":  # POSIX; on Windows runs are not locked
    import fcntl

#: The manifest every run folder holds: {"wheelrail_run": 1, "run_id", "command", "created", "files"}.
MANIFEST = "run.json"
#: Free space (bytes) a destination's file system must have before a run starts.
MIN_FREE_BYTES = 8 * 2**20
_RUN_ID = re.compile(r"[0-9a-f]{32}")
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def new_run_id() -> str:
    """A fresh run id (uuid4, 32 hex digits)."""
    return uuid.uuid4().hex


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_hashes(folder: str | Path, exclude: Iterable[str] = ()) -> dict[str, str]:
    """{relative POSIX path: sha256} of every file under ``folder``, sorted, but for the paths in ``exclude``."""
    folder = Path(folder)
    skip = set(exclude)
    found = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        name = path.relative_to(folder).as_posix()
        if name not in skip:
            found[name] = sha256_file(path)
    return found


# ---------------------------------------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------------------------------------
def _reason(error: OSError) -> str:
    return error.strerror or str(error) or type(error).__name__


@contextlib.contextmanager
def naming(path: str | Path) -> Iterator[Path]:
    """Attribute an ``OSError`` raised inside to ``path`` (a write's ENOSPC names no file by itself)."""
    try:
        yield Path(path)
    except OutputError:
        raise
    except OSError as error:
        if error.filename is None:
            error.filename = str(path)
        raise


# ---------------------------------------------------------------------------------------------------------
# fsync and rename
# ---------------------------------------------------------------------------------------------------------
def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError as error:
        if os.name == "nt":  # pragma: no cover - folders cannot be opened there
            return
        error.filename = error.filename or str(folder)
        raise
    try:
        os.fsync(fd)
    except OSError as error:
        if error.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):  # file systems that cannot
            raise
    finally:
        os.close(fd)


def _fsync_tree(folder: Path) -> None:
    """fsync every file and folder under ``folder``, the folder itself last."""
    for root, _dirs, files in os.walk(folder, topdown=False):
        for name in files:
            path = os.path.join(root, name)
            with naming(path), open(path, "rb") as handle:
                os.fsync(handle.fileno())
        if root != str(folder):
            _fsync_dir(Path(root))
    _fsync_dir(folder)


def _libc_exchange() -> Any:
    if not sys.platform.startswith("linux"):
        return None
    try:
        function = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    function.restype = ctypes.c_int
    return function


_EXCHANGE = _libc_exchange()


def exchange(first: Path, second: Path) -> bool:
    """Swap two existing paths in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``); False where the
    system or the file system cannot (then nothing moved)."""
    if _EXCHANGE is None:
        return False
    if _EXCHANGE(_AT_FDCWD, os.fsencode(first), _AT_FDCWD, os.fsencode(second), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EXDEV, errno.EPERM):
        return False
    raise OutputError(code, f"cannot swap {first} and {second}: {os.strerror(code)}", str(second))


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back (delivered on exit) in the calling thread, where the system allows."""
    held = {signal.SIGINT, signal.SIGTERM}
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - Windows
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


# ---------------------------------------------------------------------------------------------------------
# Single files
# ---------------------------------------------------------------------------------------------------------
@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling of ``path`` to write; on success fsync it and rename it over ``path`` (readers
    see the old file or the new one, never a part); on error delete it and leave ``path`` as it was, an
    ``OSError`` becoming an :class:`OutputError` naming ``path``."""
    path = Path(path)
    temporary = path.parent / f".{path.name}.tmp-{new_run_id()}"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        yield temporary
        with open(temporary, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, path)
        _fsync_dir(path.parent)
    except OutputError:
        _remove(temporary)
        raise
    except OSError as error:
        _remove(temporary)
        raise OutputError(error.errno, f"cannot write {path}: {_reason(error)}; it was left as it was",
                          str(path)) from error
    except BaseException:
        _remove(temporary)
        raise


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` (str as UTF-8) to ``path`` whole or not at all (see :func:`atomic_file`); returns the path."""
    payload = data.encode() if isinstance(data, str) else bytes(data)
    with atomic_file(path) as temporary:
        with open(temporary, "wb") as handle:
            handle.write(payload)
    return Path(path)


def _remove(path: Path) -> None:
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    except FileNotFoundError:
        pass


# ---------------------------------------------------------------------------------------------------------
# Checks
# ---------------------------------------------------------------------------------------------------------
def read_manifest(folder: str | Path) -> dict[str, Any] | None:
    """The run.json of a run folder, or None where there is none or it is not wheelrail's."""
    try:
        record = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or "wheelrail_run" not in record or not isinstance(record.get("files"), dict):
        return None
    return record


def verify_run(folder: str | Path) -> list[str]:
    """What is wrong with a run folder against its manifest: missing, changed and unlisted files (empty if
    it is whole)."""
    folder = Path(folder)
    record = read_manifest(folder)
    if record is None:
        return [f"{folder / MANIFEST} is missing or not a wheelrail manifest"]
    found = file_hashes(folder, exclude=(MANIFEST,))
    problems = [f"{name} is missing" for name in record["files"] if name not in found]
    problems += [f"{name} differs from its hash" for name, digest in record["files"].items()
                 if name in found and found[name] != digest]
    problems += [f"{name} is not in the manifest" for name in found if name not in record["files"]]
    return problems


def _nearest_existing(path: Path) -> Path:
    while not os.path.lexists(path) and path.parent != path:
        path = path.parent
    return path


def _megabytes(count: float) -> str:
    return f"{count / 2**20:.1f} MB"


def _check_contents(final: Path, shown: Path, command: str, known: Iterable[str]) -> None:
    if not os.path.lexists(final):
        return
    if not final.is_dir():
        raise OutputError(None, f"cannot write the run folder {shown}: it exists and is not a folder", str(shown))
    try:
        entries = sorted(os.listdir(final))
    except OSError as error:
        raise OutputError(error.errno, f"cannot read the run folder {shown}: {_reason(error)}", str(shown)) from error
    if not entries:
        return
    allowed = set(known) | {MANIFEST}
    record = read_manifest(final)
    if record is not None:
        if record.get("command") != command:
            raise OutputError(None, f"{shown} holds the outputs of '{record.get('command')}', not of '{command}': "
                              "a run replaces its folder as a whole, so choose another --out", str(shown))
        allowed |= {name.split("/", 1)[0] for name in record["files"]}
    foreign = [name for name in entries if name not in allowed]
    if foreign:
        listed = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise OutputError(None, f"{shown} holds files no '{command}' run wrote ({listed}); a run replaces its "
                          "folder as a whole, so choose another --out or move them away", str(shown))


def check_output(path: str | Path, command: str, known: Iterable[str] = (), min_free: int = MIN_FREE_BYTES
                 ) -> None:
    """Raise an :class:`OutputError` now, before any work, unless a ``command`` run could write the folder
    ``path``: its parent exists or can be created and is writable, has ``min_free`` bytes free, and an
    existing ``path`` holds only what a ``command`` run writes (``known`` names, or those of its run.json).
    Changes nothing on disk."""
    shown = Path(path)
    final = Path(os.path.realpath(shown))
    if final.parent == final:
        raise OutputError(None, f"cannot write the run folder {shown}: a file system root cannot be replaced",
                          str(shown))
    _check_contents(final, shown, command, known)
    ancestor = _nearest_existing(final.parent)
    if not ancestor.is_dir():
        raise OutputError(errno.ENOTDIR, f"cannot write the run folder {shown}: {ancestor} is not a folder",
                          str(ancestor))
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(errno.EACCES, f"cannot write the run folder {shown}: {ancestor} is not writable (a run "
                          "is written beside its folder, then swapped in)", str(ancestor))
    try:
        stats = os.statvfs(ancestor)
    except (AttributeError, OSError):  # pragma: no cover - no statvfs (Windows)
        return
    free = stats.f_bavail * stats.f_frsize
    if free < min_free:
        raise OutputError(errno.ENOSPC, f"cannot write the run folder {shown}: only {_megabytes(free)} free on "
                          f"the file system of {ancestor} (a run needs at least {_megabytes(min_free)})",
                          str(ancestor))


# ---------------------------------------------------------------------------------------------------------
# The lock
# ---------------------------------------------------------------------------------------------------------
def lock_path(path: str | Path) -> Path:
    """The advisory lock file of the run folder ``path``: ``.NAME.lock`` beside it."""
    final = Path(os.path.realpath(path))
    return final.parent / f".{final.name}.lock"


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 200, 0).decode(errors="replace").split()
    except OSError:
        text = []
    return f"pid {text[0]}" + (f" on {text[1]}" if len(text) > 1 and text[1] != socket.gethostname() else "") \
        if text else "pid unknown"


def _acquire(lock: Path, shown: Path, run_id: str) -> int | None:
    if sys.platform == "win32":  # pragma: no cover - no advisory locks there
        return None
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as error:
            raise OutputError(error.errno, f"cannot write the run folder {shown}: cannot create its lock {lock}: "
                              f"{_reason(error)}", str(lock)) from error
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            holder = _holder(fd)
            os.close(fd)
            if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputError(error.errno, f"{shown} is being written by another run ({holder}, lock {lock}); "
                                  "wait for it to end or choose another --out", str(lock)) from None
            raise OutputError(error.errno, f"cannot lock {lock}: {_reason(error)}", str(lock)) from error
        try:  # the previous holder may have deleted the file between our open and our flock
            current = os.stat(lock)
        except FileNotFoundError:
            current = None
        if current is not None and os.path.samestat(os.fstat(fd), current):
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {socket.gethostname()} {run_id}\n".encode(), 0)
    except OSError:
        pass  # the lock holds all the same; only the holder's name is lost
    return fd


def _release(lock: Path, fd: int | None) -> None:
    if fd is None:  # pragma: no cover
        return
    try:
        os.unlink(lock)  # while still held: a waiting run then finds a fresh file (see _acquire)
    except OSError:
        pass
    os.close(fd)


# ---------------------------------------------------------------------------------------------------------
# Run folders
# ---------------------------------------------------------------------------------------------------------
class RunFolder:
    """The run being written: :attr:`path` is the temporary folder that becomes :attr:`final`."""

    def __init__(self, final: Path, shown: Path, path: Path, run_id: str, command: str) -> None:
        self.final = final
        """Where the folder goes (symbolic links resolved)."""
        self.shown = shown
        """The destination as the caller named it (what messages say)."""
        self.path = path
        """The temporary folder to write into."""
        self.run_id = run_id
        self.command = command

    def __repr__(self) -> str:
        return f"RunFolder({str(self.shown)!r}, run_id={self.run_id!r})"

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    @contextlib.contextmanager
    def writing(self, name: str) -> Iterator[Path]:
        """Yield the temporary path of the file ``name`` (its folders created); an ``OSError`` inside is
        reported as failing to write ``name`` in the destination."""
        path = self.path / name
        with naming(path):
            path.parent.mkdir(parents=True, exist_ok=True)
            yield path

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write the file ``name``; returns its temporary path."""
        with self.writing(name) as path:
            path.write_bytes(data)
        return path

    def write_text(self, name: str, text: str) -> Path:
        """Write the file ``name`` as UTF-8 text; returns its temporary path."""
        with self.writing(name) as path:
            path.write_text(text, encoding="utf-8")
        return path

    def hashes(self) -> dict[str, str]:
        """{relative path: sha256} of the files written so far."""
        return file_hashes(self.path, exclude=(MANIFEST,))

    def names(self) -> list[str]:
        """The files written so far, relative paths, sorted."""
        return list(self.hashes())

    def final_path(self, path: str | Path) -> Path:
        """Where a path inside the temporary folder will be once the run is in place."""
        try:
            return self.shown / Path(os.path.realpath(path)).relative_to(os.path.realpath(self.path))
        except ValueError:
            return Path(path)

    def _error(self, error: OSError) -> OutputError:
        target = self.final_path(error.filename) if error.filename is not None else self.shown
        return OutputError(error.errno, f"cannot write {target}: {_reason(error)}; {self.shown} was left as it was",
                           str(target))

    def _commit(self) -> None:
        manifest = {"wheelrail_run": 1, "run_id": self.run_id, "command": self.command,
                    "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                    "files": self.hashes()}
        self.write_text(MANIFEST, json.dumps(manifest, indent=2) + "\n")
        _fsync_tree(self.path)
        with _signals_held():
            if not os.path.lexists(self.final):
                os.rename(self.path, self.final)
                old = None
            elif exchange(self.path, self.final):
                old = self.path  # the temporary name now holds the previous contents
            else:
                old = self.final.parent / f".{self.final.name}.old-{self.run_id}"
                os.rename(self.final, old)
                os.rename(self.path, self.final)  # the window: a crash before this line loses the name
            _fsync_dir(self.final.parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def _leftovers(final: Path) -> list[Path]:
    pattern = re.compile(rf"\.{re.escape(final.name)}\.(tmp|old)-{_RUN_ID.pattern}")
    try:
        return sorted(final.parent / n for n in os.listdir(final.parent) if pattern.fullmatch(n))
    except OSError:
        return []


def _recover(final: Path) -> None:
    """Repair what a killed run left beside ``final`` (the lock held): put an old folder moved aside back
    where a crash left the name missing, then delete the rest."""
    leftovers = _leftovers(final)
    if not os.path.lexists(final):
        aside = [p for p in leftovers if ".old-" in p.name]
        if aside:
            latest = max(aside, key=lambda p: p.stat().st_mtime)
            os.rename(latest, final)
            leftovers.remove(latest)
    for path in leftovers:
        shutil.rmtree(path, ignore_errors=True)


@contextlib.contextmanager
def output_folder(path: str | Path, command: str, *, known: Iterable[str] = (), min_free: int = MIN_FREE_BYTES
                  ) -> Iterator[RunFolder]:
    """Write the run folder ``path`` whole or not at all: check, lock, write into a temporary sibling, fsync,
    swap in (see the module docstring). ``command`` names the kind of run (recorded in run.json; an existing
    folder of another command is refused); ``known`` lists the names a ``command`` run writes, so that a folder
    written before run.json existed may be replaced."""
    shown = Path(path)
    final = Path(os.path.realpath(shown))
    known = tuple(known)
    check_output(shown, command, known, min_free)
    run_id = new_run_id()
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(error.errno, f"cannot create {final.parent} for the run folder {shown}: "
                          f"{_reason(error)}", str(final.parent)) from error
    lock = final.parent / f".{final.name}.lock"
    fd = _acquire(lock, shown, run_id)
    temporary = final.parent / f".{final.name}.tmp-{run_id}"
    try:
        _recover(final)
        _check_contents(final, shown, command, known)  # again, now that no other run can change it
        try:
            os.mkdir(temporary)
        except OSError as error:
            raise OutputError(error.errno, f"cannot write the run folder {shown}: cannot create {temporary}: "
                              f"{_reason(error)}", str(temporary)) from error
        run = RunFolder(final, shown, temporary, run_id, command)
        try:
            yield run
            run._commit()
        except OutputError:
            raise
        except OSError as error:
            raise run._error(error) from error
    finally:
        if os.path.lexists(temporary):
            shutil.rmtree(temporary, ignore_errors=True)
        _release(lock, fd)


__all__ = ["MANIFEST", "MIN_FREE_BYTES", "RunFolder", "atomic_file", "check_output", "exchange", "file_hashes",
           "lock_path", "naming", "new_run_id", "output_folder", "read_manifest", "sha256_file",
           "verify_run", "write_atomic"]

