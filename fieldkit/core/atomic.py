"""Atomic file writes, for the run store and every other file fieldkit writes, and read-only
hashing.

A file is either absent or complete, never half written: it is written to a temporary file
in the *same* directory (so that the final rename stays on one file system), moved over its
final name with :func:`os.replace` (atomic on POSIX and on Windows) and, when durable (the
store's files), ``fsync``-ed before the rename and its directory after it, so that the
rename itself survives a power cut. A process killed at any moment leaves at most a stray
temporary file, which :func:`remove_stale_temps` deletes.

Temporary names start with ``.`` so that Hive-style readers (pyarrow, Dask, Spark, DuckDB),
which skip hidden files, never see a partial Parquet file.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import socket
import stat
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from fieldkit.core.errors import StoreError
from fieldkit.core.files import file_kind

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

TEMP_MARK = ".fktmp-"
"""Prefix of every temporary file the store writes (hidden, so dataset readers skip it)."""

STALE_AGE_S = 3600.0
"""Age [s] past which an unlocked temporary whose writer cannot be checked (another host, or
a name without a writer) is taken as abandoned; writing one run takes seconds."""

_HASH_CHUNK_BYTES = 1 << 20
_TEMP_NAME = re.compile(r"^\.fktmp-p(?P<pid>[0-9]+)-h(?P<host>[0-9a-f]{8})-[0-9a-f]{12}-")


def _host_tag(host: str | None = None) -> str:
    """Eight hex digits naming a host (a hash of its name: any host name fits a file name)."""
    name = socket.gethostname() if host is None else host
    return hashlib.sha256(name.encode()).hexdigest()[:8]


@dataclass(frozen=True)
class TempOwner:
    """The writer a temporary file's name records."""

    pid: int
    host_tag: str
    """:func:`_host_tag` of the writer's host."""

    @property
    def is_this_host(self) -> bool:
        """The writer ran on this host."""
        return self.host_tag == _host_tag()


def parse_temp_name(name: str) -> TempOwner | None:
    """The writer recorded in a temporary file's name, or None (not a name of this form)."""
    m = _TEMP_NAME.match(name)
    return TempOwner(int(m["pid"]), m["host"]) if m else None


def temp_path_for(final: Path, *, pid: int | None = None) -> Path:
    """A fresh temporary path beside ``final`` (same directory, hidden, unique), named after
    its writer: ``pid`` (this process by default) and this host."""
    who = os.getpid() if pid is None else pid
    return final.with_name(f"{TEMP_MARK}p{who}-h{_host_tag()}-{secrets.token_hex(6)}-{final.name}")


STORE_FILE_MODE = 0o644
"""Permission bits of a new store file (before the umask)."""
NEW_FILE_MODE = 0o666
"""Permission bits of any other new file (before the umask), as :func:`open` gives."""


def _create_locked(tmp: Path, mode: int = STORE_FILE_MODE) -> int:
    """Create ``tmp`` (it must not exist) with permission bits ``mode`` (before the umask)
    and hold an exclusive lock on it; return the fd.

    The lock lives as long as the descriptor: closing it, or the writer's death, releases
    it.
    """
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    if fcntl is not None:
        with contextlib.suppress(OSError):  # a file system without flock: the name guards
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def _fsync_file(path: Path) -> None:
    """``fsync`` a written file so that its bytes are on disk before it is renamed."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(directory: Path) -> None:
    """``fsync`` a directory so that renames and creations inside it are durable.

    A no-op where directories cannot be opened (Windows).
    """
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - Windows
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(
    final: Path, *, durable: bool = True, mode: int = STORE_FILE_MODE, create: bool = True
) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``final`` atomically.

    The caller writes the whole file to the yielded path (by any library). On leaving the
    block without an exception the file is renamed over ``final``. On an exception the
    temporary file is removed and ``final`` is left as it was.

    Parameters
    ----------
    final
        Where the file must end up. Its parent directory is created if missing.
    durable
        ``fsync`` the file before the rename and the directory after it, so that the new
        file survives a power cut (the store's files). ``False`` for outputs a command can
        write again (campaigns, recordings, models), where a reader must still never see a
        partial file but the cost of two ``fsync`` calls per file is not worth paying.
    mode
        Permission bits of the new file before the umask: :data:`STORE_FILE_MODE` or
        :data:`NEW_FILE_MODE`.
    create
        Create the temporary (empty, locked) before yielding it, so the library must open
        it for writing. ``False`` for a library that creates its file itself and refuses an
        existing one: the path is only named, and until the rename its name (this
        process's pid) keeps :func:`remove_stale_temps` away from it; ``mode`` is then the
        library's.
    """
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path_for(final)
    lock_fd = _create_locked(tmp, mode) if create else None
    try:
        yield tmp
        if durable:
            _fsync_file(tmp)
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    finally:
        if lock_fd is not None:
            os.close(lock_fd)
    if durable:
        fsync_dir(final.parent)


def write_temp(final: Path, write: Callable[[Path], None]) -> Path:
    """Write a file beside ``final`` under a hidden temporary name, ``fsync`` it, return it.

    The first half of :func:`atomic_path`, for callers that must decide later (under a
    lock) whether to :func:`publish` it. On an exception the temporary file is removed.

    The temporary is locked while ``write`` runs; between the return and :func:`publish`
    its name (this process's pid) keeps :func:`remove_stale_temps` away from it.
    """
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path_for(final)
    lock_fd = _create_locked(tmp)
    try:
        write(tmp)
        _fsync_file(tmp)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    finally:
        os.close(lock_fd)
    return tmp


def publish(tmp: Path, final: Path) -> None:
    """Move a file written by :func:`write_temp` over ``final`` (atomic) and make it durable."""
    os.replace(tmp, final)
    fsync_dir(final.parent)


def atomic_write_bytes(
    final: Path, data: bytes, *, durable: bool = True, mode: int = STORE_FILE_MODE
) -> None:
    """Write ``data`` to ``final`` atomically (see :func:`atomic_path` for the options)."""
    with atomic_path(final, durable=durable, mode=mode) as tmp, tmp.open("wb") as fh:
        fh.write(data)


def _pid_alive(pid: int) -> bool:
    """Whether a process of this pid exists on this host (another user's counts)."""
    if pid <= 0:
        return True  # not a pid a writer can have: never taken as dead
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:  # pragma: no cover - e.g. a pid out of range
        return False
    return True


def _abandoned(path: Path, now: float, max_age_s: float) -> bool:
    """No live writer can own the temporary at ``path`` (see the module docstring)."""
    owner = parse_temp_name(path.name)
    if owner is not None and owner.is_this_host:
        return not _pid_alive(owner.pid)
    try:
        age = now - path.lstat().st_mtime
    except FileNotFoundError:
        return False
    return age > max_age_s


def _unlink_if_unlocked(path: Path) -> bool:
    """Remove ``path`` when nobody holds its lock, holding the lock while removing it."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except FileNotFoundError:
        return False
    except OSError as err:
        if err.errno != errno.ELOOP:  # a symlink: not ours to follow, remove the link
            return False
        path.unlink(missing_ok=True)
        return True
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return False  # a live writer holds it
            except OSError:  # pragma: no cover - a file system without flock
                pass
        try:
            path.unlink()
        except FileNotFoundError:
            return False
        return True
    finally:
        os.close(fd)


def remove_stale_temps(root: Path, *, max_age_s: float = STALE_AGE_S) -> list[Path]:
    """Delete the temporary files under ``root`` that killed writers left; return them.

    Safe while other processes write: a temporary is removed only when it is unlocked and
    its writer is gone (pid not alive on this host) or, when that cannot be checked, it is
    older than ``max_age_s`` [s].
    """
    removed: list[Path] = []
    if not root.exists():
        return removed
    now = time.time()
    for path in sorted(root.rglob(f"{TEMP_MARK}*")):
        try:
            if not stat.S_ISREG(path.lstat().st_mode) and not path.is_symlink():
                continue
        except FileNotFoundError:
            continue
        if _abandoned(path, now, max_age_s) and _unlink_if_unlocked(path):
            removed.append(path)
    return removed


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes (hex), reading it read-only in 1 MiB chunks.

    Opened without blocking and checked to be a regular file before any read, so that a
    FIFO or a device (``/dev/zero`` behind a symlink) is refused instead of read for ever.

    Raises
    ------
    StoreError
        ``path`` is not a regular file.
    OSError
        It cannot be opened or read.
    """
    digest = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise StoreError(
                f"{path}: not a regular file (a {file_kind(mode)}); only regular files are read"
            )
        with os.fdopen(fd, "rb", closefd=False) as fh:
            while chunk := fh.read(_HASH_CHUNK_BYTES):
                digest.update(chunk)
    finally:
        os.close(fd)
    return digest.hexdigest()
