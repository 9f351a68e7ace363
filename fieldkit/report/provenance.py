"""Provenance of a report: software versions, inputs with SHA-256 hashes, parameters, seeds.

What a reader needs to reproduce the numbers: fieldkit's version, the Python and library
versions, the input files (recordings, campaign plan, store catalog) with their hashes,
every analysis parameter, every seed and the command line. No wall-clock time is recorded,
so the same inputs give the same report bytes.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

from fieldkit._version import __version__
from fieldkit.core.atomic import sha256_file
from fieldkit.core.errors import ReportError
from fieldkit.core.run import Run

_LIBRARIES = ("numpy", "scipy", "pandas", "matplotlib", "numba", "jinja2", "weasyprint")


@dataclass(frozen=True)
class InputFile:
    """One input of the analysis."""

    path: str
    sha256: str
    """SHA-256 of the file's bytes (hex)."""
    size_bytes: int | None = None
    """Size [bytes] (None when only the recorded hash is known)."""
    role: str = "input"
    """``recording``, ``campaign``, ``catalog``, ``input`` ..."""


@dataclass(frozen=True)
class Provenance:
    """Everything that determines a report's numbers."""

    fieldkit_version: str
    python_version: str
    platform: str
    libraries: Mapping[str, str]
    """Library name -> installed version (``"not installed"`` if absent)."""
    command: tuple[str, ...]
    """The command line (``sys.argv`` unless given)."""
    inputs: tuple[InputFile, ...]
    parameters: Mapping[str, str]
    """Parameter name -> value as text (dataclasses as JSON)."""
    seeds: Mapping[str, int]

    def summary_frame(self) -> pd.DataFrame:
        """Two columns, ``item`` and ``value``: versions, command, parameters, seeds."""
        rows: list[tuple[str, str]] = [
            ("fieldkit", self.fieldkit_version),
            ("python", self.python_version),
            ("platform", self.platform),
        ]
        rows += [(name, ver) for name, ver in self.libraries.items()]
        rows.append(("command", " ".join(self.command)))
        rows += [(f"parameter: {k}", v) for k, v in self.parameters.items()]
        rows += [(f"seed: {k}", str(v)) for k, v in self.seeds.items()]
        return pd.DataFrame(rows, columns=["item", "value"])

    def inputs_frame(self) -> pd.DataFrame:
        """One row per input: role, path, size [bytes], SHA-256."""
        return pd.DataFrame(
            [(i.role, i.path, i.size_bytes, i.sha256) for i in self.inputs],
            columns=["role", "path", "size_bytes", "sha256"],
        )


def _text(value: Any) -> str:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    if isinstance(value, str):
        return value
    try:
        return json.dumps(value, sort_keys=True, default=str)
    except (TypeError, ValueError):
        return repr(value)


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def collect_provenance(
    *,
    files: Iterable[str | Path | tuple[str | Path, str]] = (),
    runs: Iterable[Run] = (),
    parameters: Mapping[str, Any] | None = None,
    seeds: Mapping[str, int] | None = None,
    command: Sequence[str] | None = None,
) -> Provenance:
    """Gather the provenance of a report.

    Parameters
    ----------
    files
        Input files to hash (a path, or ``(path, role)``); a missing file is an error.
    runs
        Runs analysed: their recorded source file and SHA-256 are listed (role
        ``recording``), one row per distinct source file.
    parameters
        Parameter name -> value (dataclasses are written as JSON).
    seeds
        Seed name -> seed.
    command
        Command line; default ``sys.argv``.
    """
    inputs: list[InputFile] = []
    for item in files:
        path, role = (item, "input") if isinstance(item, str | Path) else item
        p = Path(path)
        try:
            inputs.append(InputFile(str(p), sha256_file(p), p.stat().st_size, role))
        except OSError as err:
            raise ReportError(
                f"provenance: cannot hash input {str(p)!r}: {err}; pass existing files"
            ) from err
    seen: set[tuple[str, str]] = set()
    for run in sorted(runs, key=lambda r: r.meta.run_id):
        key = (run.meta.source_file, run.meta.source_sha256)
        if key in seen or not any(key):
            continue
        seen.add(key)
        inputs.append(InputFile(run.meta.source_file, run.meta.source_sha256, None, "recording"))
    return Provenance(
        fieldkit_version=__version__,
        python_version=sys.version.split()[0],
        platform=platform.platform(),
        libraries={name: _version(name) for name in _LIBRARIES},
        command=tuple(command if command is not None else sys.argv),
        inputs=tuple(inputs),
        parameters={k: _text(v) for k, v in (parameters or {}).items()},
        seeds=dict(seeds or {}),
    )
