"""The compiled loops give the same bits whether numba compiles them in this process or
loads them from its on-disk cache: a first run after an install, a parent that compiled and
workers that load the cache, and every later run all agree.

Value-changing fastmath flags (contraction to fused multiply-add, reassociation,
approximate functions) let LLVM optimise a freshly compiled loop differently from the
cached one; the kernels are compiled without them, and this test holds them to it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from tests.hostile import run_capped

RUN = """
import hashlib
from fieldkit.sim.scenario import run_simulation
out = run_simulation(road="class-d", speed_mps=20 / 3.6, duration_s=1.0, controller="afsa-bp-ts",
                     seed=3, preset="paper", actuator="valve", convention=None, fs_hz=1000.0)
print(hashlib.sha256(out.result.to_pandas().to_numpy().tobytes()).hexdigest())
"""


def test_fresh_compile_and_cache_load_give_the_same_bits(tmp_path: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    fresh = run_capped([sys.executable, "-c", RUN], env=env, timeout_s=600)
    assert fresh.returncode == 0, fresh.stderr
    assert any((tmp_path / "numba-cache").rglob("*.nbi"))  # the first run wrote the cache
    cached = run_capped([sys.executable, "-c", RUN], env=env, timeout_s=600)
    assert cached.returncode == 0, cached.stderr
    assert fresh.stdout.strip() == cached.stdout.strip()
