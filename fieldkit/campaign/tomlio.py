"""Reading and writing the TOML of a plan: typed tables in, typed dataclasses out.

Generic over the frozen dataclasses of :mod:`fieldkit.campaign.plan`: each field's type
hint says what a TOML value must be; every error names the file, the table and the key, and
an unknown key comes with the nearest valid one (the checks live in :mod:`fieldkit.core.schema`).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import typing
from collections.abc import Callable
from typing import Any

from fieldkit.core import schema as _schema
from fieldkit.core.errors import ParameterError


def fail(source: str, where: str, what: str) -> ParameterError:
    return ParameterError(f"{source}: {where} {what}")


def _error(source: str) -> Callable[[str], ParameterError]:
    def error(message: str) -> ParameterError:
        return ParameterError(f"{source}: {message}")

    return error


def coerce(source: str, where: str, hint: Any, value: Any) -> Any:
    """Check one TOML value against a field's type hint; ints are accepted for floats."""
    error = _error(source)
    if hint is float:
        return _schema.as_float(value, where=where, error=error)
    if hint is int:
        lo = -_schema.INT64_MAX - 1
        return _schema.as_int(value, where=where, error=error, lo=lo, hi=_schema.INT64_MAX)
    if hint is str:
        return _schema.as_str(value, where=where, error=error)
    if hint is bool:
        return _schema.as_bool(value, where=where, error=error)
    if hint is dt.datetime:
        if not isinstance(value, dt.datetime) or value.tzinfo is None:
            raise fail(
                source,
                where,
                f"must be an offset date-time like 2024-06-15T09:00:00Z, got {value!r}",
            )
        return value
    if typing.get_origin(hint) is tuple:
        return _schema.as_str_list(value, where=where, error=error)
    raise fail(source, where, f"has an unsupported type {hint!r}")  # pragma: no cover


def build(cls: type, table: Any, source: str, where: str) -> Any:
    """The dataclass ``cls`` from a TOML table: unknown keys and wrong types are errors."""
    error = _error(source)
    _schema.as_table(table, where=f"[{where}]", error=error)
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.name != "source"]
    _schema.check_keys(table, names, where=f"[{where}]", error=error)
    kwargs: dict[str, Any] = {}
    for name in names:
        if name not in table:
            continue
        hint = hints[name]
        sub = f"{where}.{name}"
        if dataclasses.is_dataclass(hint):
            kwargs[name] = build(hint, table[name], source, sub)  # type: ignore[arg-type]
        else:
            kwargs[name] = coerce(source, f"[{where}] {name}", hint, table[name])
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
        and f.name not in kwargs
    ]
    if missing:
        raise fail(source, f"[{where}]", f"is missing required key {missing[0]!r}")
    return cls(**kwargs)


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, dt.datetime):
        text = value.isoformat()
        return text.replace("+00:00", "Z")
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ParameterError(f"cannot write {value!r} to TOML")  # pragma: no cover


def table_lines(header: str, obj: Any) -> list[str]:
    lines = [f"[{header}]"]
    nested: list[tuple[str, Any]] = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            nested.append((f.name, value))
        else:
            lines.append(f"{f.name} = {toml_value(value)}")
    for name, value in nested:
        lines += ["", *table_lines(f"{header}.{name}", value)]
    return lines
