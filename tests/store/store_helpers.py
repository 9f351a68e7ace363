"""Builders of the run-store tests: small runs, writer child processes, dead writers'
temporaries."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fieldkit.core.atomic import temp_path_for
from fieldkit.core.run import QualityFlag, Run, RunMeta

REPO = Path(__file__).resolve().parents[2]
"""The repository root: a child's working directory, so it imports ``tests.store...``."""


def make_run(
    index: int = 0,
    *,
    controller: str = "passive",
    campaign: str = "demo",
    n: int = 400,
    seed: int = 0,
    sha: str | None = None,
    quality: list[QualityFlag] | None = None,
) -> Run:
    """Run ``index`` of ``controller`` in ``campaign``: ``n`` samples at 200 Hz of seeded
    noise, a fake source file and checksum (``sha``, default from ``index``)."""
    rng = np.random.default_rng(seed + index)
    t = np.arange(n) / 200.0
    data = pd.DataFrame(
        {
            "t": t,
            "body_acc": rng.normal(0.0, 1.8, n),
            "pitch_acc": rng.normal(0.0, 0.9, n),
            "speed": np.full(n, 15 / 3.6),
        }
    )
    meta = RunMeta(
        run_id=f"{campaign}/{controller}/{index:02d}",
        campaign=campaign,
        controller=controller,
        run_index=index,
        target_speed_mps=15 / 3.6,
        start_time_ns=1_700_000_000_000_000_000 + index,
        oil_temperature_start_degc=40.0 + index,
        source_file=f"/nowhere/{campaign}-{controller}-{index}.mcap",
        source_sha256=sha or f"{index:064x}",
        extra={"operator": "test", "seed": seed},
    )
    return Run(meta=meta, data=data, quality=list(quality or []))


def python_child(script: str, **popen: Any) -> subprocess.Popen[str]:
    """``python -c script`` started in the repository root (``-c`` puts the working
    directory on the child's import path, so the script imports this module as
    ``tests.store.store_helpers``)."""
    return subprocess.Popen([sys.executable, "-c", script], cwd=REPO, text=True, **popen)


def dead_writer_temps(part: Path, count: int = 1) -> list[Path]:
    """Make the partition folder ``part`` and return ``count`` temporary names of its
    ``part-0.parquet`` that belong to a writer on this host that has exited (its pid is
    gone); the files are not created."""
    part.mkdir(parents=True)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    return [temp_path_for(part / "part-0.parquet", pid=dead.pid) for _ in range(count)]
