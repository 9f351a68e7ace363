"""Reading small files a user names (channel maps, plans, sidecars, calibrations) safely.

A path in a configuration file may point anywhere: at ``/dev/zero`` (endless), at a FIFO
(``open`` blocks until a writer appears) or at a file far larger than any configuration.
:func:`read_bounded_bytes` looks before it opens: it follows symlinks with ``stat``, accepts
only a regular file no larger than ``max_bytes``, opens it without blocking and reads at most
``max_bytes + 1`` bytes, so a file that grows after the ``stat`` is refused too.

This module imports only :mod:`fieldkit.core.errors`, so every layer can use it.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable
from pathlib import Path

from fieldkit.core.errors import FieldkitError

MIB = 1024**2
DEFAULT_MAX_BYTES = 16 * MIB
"""Largest configuration file read by default [bytes]."""


def read_bounded_bytes(
    path: str | Path,
    *,
    max_bytes: int = DEFAULT_MAX_BYTES,
    what: str = "file",
    error: Callable[[str], FieldkitError] = FieldkitError,
) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` [bytes].

    Parameters
    ----------
    path
        The file (symlinks are followed).
    max_bytes
        Size limit [bytes].
    what
        What the file is, for the message (``"channel map"``, ``"sidecar"`` ...).
    error
        Builds the error from its message (the caller's error class).

    Raises
    ------
    FieldkitError
        Built by ``error``, naming the file: it is missing or unreadable, not a regular
        file (a directory, a device, a FIFO, a socket), or larger than ``max_bytes``.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as err:
        raise error(f"{what} {p}: cannot be read: {err.strerror or err}") from err
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} {p}: is not a regular file (a {file_kind(st.st_mode)}); give a file")
    if st.st_size > max_bytes:
        raise error(
            f"{what} {p}: is {st.st_size} bytes, more than the {max_bytes} bytes allowed "
            "for it; check the path"
        )
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(p, flags)
    except OSError as err:
        raise error(f"{what} {p}: cannot be read: {err.strerror or err}") from err
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # swapped between stat and open
            raise error(f"{what} {p}: is not a regular file; give a file")
        chunks: list[bytes] = []
        left = max_bytes + 1
        while left > 0:
            block = os.read(fd, min(left, MIB))
            if not block:
                break
            chunks.append(block)
            left -= len(block)
    except OSError as err:
        raise error(f"{what} {p}: cannot be read: {err.strerror or err}") from err
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        raise error(f"{what} {p}: grew beyond the {max_bytes} bytes allowed for it while read")
    return data


def read_bounded_text(
    path: str | Path,
    *,
    max_bytes: int = DEFAULT_MAX_BYTES,
    what: str = "file",
    error: Callable[[str], FieldkitError] = FieldkitError,
) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` [bytes].

    Raises
    ------
    FieldkitError
        As :func:`read_bounded_bytes`, and when the bytes are not UTF-8.
    """
    data = read_bounded_bytes(path, max_bytes=max_bytes, what=what, error=error)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(f"{what} {path}: is not UTF-8 text ({err})") from err


def regular_file_size(
    path: str | Path, *, what: str, error: Callable[[str], FieldkitError] = FieldkitError
) -> int:
    """The size of the regular file at ``path`` [bytes], before a library opens it: a FIFO
    would block the first read and a device be read for ever.

    Raises
    ------
    FieldkitError
        Built by ``error``, naming the file: missing or unreadable, or not a regular file
        (``what`` says what to give instead, e.g. ``"an MDF file"``).
    """
    try:
        st = os.stat(path)
    except OSError as err:
        raise error(f"{path}: cannot be read: {err.strerror or err}") from err
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: is not a regular file (a {file_kind(st.st_mode)}); give {what}")
    return int(st.st_size)


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, in words (``"regular file"``, ``"FIFO"``, ...)."""
    for test, name in (
        (stat.S_ISREG, "regular file"),
        (stat.S_ISDIR, "directory"),
        (stat.S_ISFIFO, "FIFO"),
        (stat.S_ISCHR, "character device"),
        (stat.S_ISBLK, "block device"),
        (stat.S_ISSOCK, "socket"),
    ):
        if test(mode):
            return name
    return "special file"
