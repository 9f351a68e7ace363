"""Trained fuzzy controllers to and from JSON (no pickle), with their provenance.

File layout (``format = "fieldkit-controller"``, ``format_version = 1``)::

    {
      "format": "fieldkit-controller", "format_version": 1,
      "controller": {... FuzzyController.describe() ..., "fnn_theta": [...126 floats...],
                     "observer": [...packed observer...]},
      "provenance": {"fieldkit_version": "...", "method": "afsa-bp", "seed": 0,
                     "hyper": {...}, "data": {...}, "tuning": {...},
                     "final_error_rate": 3.2, "error_rate_definition": "..."}
    }

Version 2 is version 1 plus ``"state_gain"`` (the full-state consequent, a 4 x n list):
files that carry one are written as version 2, so that a fieldkit reading only version 1
refuses them instead of running the controller without its state term; files without one
stay version 1. This fieldkit reads both.

``final_error_rate`` is in percent (definition in
:mod:`fieldkit.control.training.target`). Floats are written with ``repr`` precision, so
``load(save(m))`` reproduces the kernel parameter vector bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fieldkit._version import __version__
from fieldkit.control.fuzzy import ClassicAlpha, RuleBase
from fieldkit.control.fuzzy_controller import ChannelScales, FuzzyController
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_write_bytes
from fieldkit.core.errors import ControllerError, FieldkitError
from fieldkit.core.files import MIB, read_bounded_text

FORMAT = "fieldkit-controller"
FORMAT_VERSION = 2
"""Newest file version written (only when the controller has a state gain)."""
MAX_MODEL_BYTES = 16 * MIB
"""Largest controller file read [bytes]; larger files are refused unread."""
_READABLE_VERSIONS: tuple[int, ...] = (1, 2)


def controller_to_dict(
    controller: FuzzyController, provenance: dict[str, Any] | None = None
) -> dict[str, Any]:
    """JSON-able dict of a fuzzy controller and its provenance."""
    body = controller.describe()
    body["fnn_theta"] = None if controller.fnn_theta is None else controller.fnn_theta.tolist()
    body["observer"] = controller.observer.tolist()
    prov = {"fieldkit_version": __version__, **(provenance or {})}
    return {
        "format": FORMAT,
        "format_version": 1 if controller.state_gain is None else FORMAT_VERSION,
        "controller": body,
        "provenance": prov,
    }


def controller_from_dict(doc: dict[str, Any], source: str = "<dict>") -> FuzzyController:
    """Inverse of :func:`controller_to_dict`; ``source`` names the file in errors."""
    if doc.get("format") != FORMAT:
        raise ControllerError(
            f"{source}: not a fieldkit controller file (format {doc.get('format')!r})"
        )
    if doc.get("format_version") not in _READABLE_VERSIONS:
        raise ControllerError(
            f"{source}: controller file version {doc.get('format_version')!r} is not supported "
            f"(this fieldkit reads versions {', '.join(map(str, _READABLE_VERSIONS))}); retrain "
            "with this version"
        )
    try:
        c = doc["controller"]
        theta = c.get("fnn_theta")
        k = c.get("state_gain")
        return FuzzyController(
            observer=np.asarray(c["observer"], dtype=float),
            geometry=tuple(float(v) for v in c["geometry_m"]),  # type: ignore[arg-type]
            c_eq_nspm=float(c["c_eq_nspm"]),
            scales=tuple(ChannelScales(**s) for s in c["scales"]),
            rules=RuleBase(**c["rules"]),
            universe=str(c["universe"]),
            alpha=ClassicAlpha(**c["alpha"]),
            fnn_theta=None if theta is None else np.asarray(theta, dtype=float),
            allocation=str(c["allocation"]),
            gamma=float(c["gamma"]),
            f_max_n=float("inf") if c.get("f_max_n") is None else float(c["f_max_n"]),
            label=str(c["name"]),
            rate_hz=float(c["rate_hz"]),
            state_gain=None if k is None else np.asarray(k, dtype=float),
        )
    except FieldkitError as err:
        raise ControllerError(f"{source}: invalid controller parameters: {err}") from err
    except (KeyError, TypeError, ValueError) as err:
        raise ControllerError(f"{source}: malformed controller file ({err!r})") from err


def save(
    controller: FuzzyController, path: str | Path, provenance: dict[str, Any] | None = None
) -> Path:
    """Write ``controller`` (and its provenance) to ``path`` as JSON; returns the path."""
    path = Path(path)
    doc = controller_to_dict(controller, provenance)
    text = json.dumps(doc, indent=1) + "\n"
    try:  # atomic: a reader sees the old file or the new one
        atomic_write_bytes(path, text.encode("utf-8"), durable=False, mode=NEW_FILE_MODE)
    except OSError as err:
        raise ControllerError(f"cannot write controller file {str(path)!r}: {err}") from err
    return path


def load(path: str | Path) -> FuzzyController:
    """Read a controller file written by :func:`save`."""
    controller, _ = load_with_provenance(path)
    return controller


def load_with_provenance(path: str | Path) -> tuple[FuzzyController, dict[str, Any]]:
    """Read a controller file; returns ``(controller, provenance)``."""
    path = Path(path)
    if not path.exists():
        raise ControllerError(f"controller file {str(path)!r} does not exist")
    # a regular file of bounded size: a FIFO, a device or a huge file is refused, not read
    text = read_bounded_text(
        path, max_bytes=MAX_MODEL_BYTES, what="controller file", error=ControllerError
    )
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as err:
        raise ControllerError(f"cannot read controller file {str(path)!r}: {err}") from err
    if not isinstance(doc, dict):
        raise ControllerError(
            f"{path}: not a fieldkit controller file (top level is not an object)"
        )
    return controller_from_dict(doc, str(path)), dict(doc.get("provenance", {}))
