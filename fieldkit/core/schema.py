"""Checking tables read from configuration files (channel maps, campaign plans).

One set of checks for every TOML table fieldkit reads: a key that is not known is an error
that names it and suggests the nearest valid key (a misspelt key silently ignored would leave
its default in force), and every value is checked against the type it must have. Each check
takes ``where`` (the table and key, e.g. ``"[imu] mount_rpy_deg"``) and ``error``, which
builds the caller's error class from the message, so every message names the file, the
table and the key.

This module imports only :mod:`fieldkit.core.errors` and :mod:`fieldkit.core.files`, so every layer
can use it.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable, Collection, Mapping
from pathlib import Path
from typing import Any

from fieldkit.core.errors import FieldkitError
from fieldkit.core.files import read_bounded_text

Error = Callable[[str], FieldkitError]
"""Builds the caller's error from a message."""

INT64_MAX = 2**63 - 1
"""Largest integer a value of a time in nanoseconds may hold."""


TOML_MAX_BYTES = 1024**2
"""Largest TOML configuration file read [bytes]; channel maps and plans are kilobytes."""


def load_toml(
    path: str | Path, *, what: str, error: Error, max_bytes: int = TOML_MAX_BYTES
) -> dict[str, Any]:
    """Parse a TOML file that must be a regular file of at most ``max_bytes`` [bytes].

    Raises
    ------
    FieldkitError
        Built by ``error``, naming ``what`` and the file: unreadable, not a regular file,
        too large, not UTF-8, not TOML, or nested too deeply to parse.
    """
    text = read_bounded_text(path, max_bytes=max_bytes, what=what, error=error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{what} {path}: not valid TOML: {err}") from err
    except RecursionError as err:
        raise error(f"{what} {path}: not valid TOML: nested too deeply") from err


def suggestion(name: str, valid: Collection[str]) -> str:
    """``" (did you mean 'x'?)"`` for the valid name nearest ``name``, or ``""``."""
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_keys(
    table: Mapping[str, Any],
    valid: Collection[str],
    *,
    where: str,
    error: Error,
    noun: str = "key",
) -> None:
    """Raise for the first key of ``table`` that is not in ``valid``.

    The message names the key, the nearest valid key and all valid ones.
    """
    for key in table:
        if key not in valid:
            raise error(
                f"{where} has unknown {noun} {key!r}{suggestion(str(key), valid)}; "
                f"valid {noun}s: {', '.join(valid)}"
            )


def as_table(value: Any, *, where: str, error: Error) -> dict[str, Any]:
    """``value`` when it is a table (a dict), else an error."""
    if not isinstance(value, dict):
        raise error(f"{where} must be a table, got {_show(value)}")
    return value


def as_str(value: Any, *, where: str, error: Error, max_len: int = 4096) -> str:
    """``value`` when it is a string of at most ``max_len`` characters."""
    if not isinstance(value, str):
        raise error(f"{where} must be a string, got {_show(value)}")
    if len(value) > max_len:
        raise error(f"{where} is {len(value)} characters long; at most {max_len} are allowed")
    return value


def as_int(
    value: Any, *, where: str, error: Error, lo: int | None = None, hi: int | None = None
) -> int:
    """``value`` when it is an integer (not a boolean) in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{where} must be an integer, got {_show(value)}")
    _in_range(value, lo, hi, where, error)
    return value


def as_float(
    value: Any, *, where: str, error: Error, lo: float | None = None, hi: float | None = None
) -> float:
    """``value`` as a float when it is a finite number (integers accepted) in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise error(f"{where} must be a number, got {_show(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise error(f"{where} must be finite, got {_show(value)}")
    _in_range(number, lo, hi, where, error)
    return number


def as_bool(value: Any, *, where: str, error: Error) -> bool:
    """``value`` when it is ``true`` or ``false``."""
    if not isinstance(value, bool):
        raise error(f"{where} must be true or false, got {_show(value)}")
    return value


def as_str_list(
    value: Any, *, where: str, error: Error, length: int | None = None
) -> tuple[str, ...]:
    """``value`` as a tuple when it is a list of strings (of ``length`` items if given)."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise error(f"{where} must be a list of strings, got {_show(value)}")
    if length is not None and len(value) != length:
        raise error(f"{where} must list {length} strings, got {len(value)}")
    return tuple(value)


def as_float_list(
    value: Any, *, where: str, error: Error, length: int | None = None
) -> tuple[float, ...]:
    """``value`` as a tuple of floats when it is a list of finite numbers."""
    if not isinstance(value, list):
        raise error(f"{where} must be a list of numbers, got {_show(value)}")
    if length is not None and len(value) != length:
        raise error(f"{where} must list {length} numbers, got {len(value)}")
    return tuple(as_float(v, where=f"{where}[{i}]", error=error) for i, v in enumerate(value))


def as_str_map(value: Any, *, where: str, error: Error) -> dict[str, str]:
    """``value`` when it is a table whose every value is a string."""
    table = as_table(value, where=where, error=error)
    for key, item in table.items():
        as_str(item, where=f"{where} {key!r}", error=error)
    return dict(table)


def _in_range(value: float, lo: float | None, hi: float | None, where: str, error: Error) -> None:
    if lo is not None and value < lo:
        raise error(f"{where} = {_show(value)} must be >= {lo}")
    if hi is not None and value > hi:
        raise error(f"{where} = {_show(value)} must be <= {hi}")


def _show(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a value may be a whole hostile table)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"an integer of {value.bit_length()} bits"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
