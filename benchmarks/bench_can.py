"""Speed of CAN logs: writing, reading and decoding with the sprayer DBC.

A one-hour sprayer bus at the DBC's cycle times (``GroundSpeed`` at 10 Hz, ``GnssTime`` at
1 Hz) is 39 600 frames; a busy vehicle bus carries about 2000 frames/s. Run:
``.venv/bin/python benchmarks/bench_can.py [--frames N]``. It prints frames/s of
:func:`write_can_log`, of python-can's reading alone (``read_can_log`` without a DBC), of
:func:`decode_frames` (cantools) and of the whole ``read_can_log`` with the DBC, for BLF
and ASC.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from fieldkit.recording.can import SPRAYER_DBC, decode_frames, read_can_log, write_can_log
from fieldkit.recording.model import MessageStream


def streams(n: int, seed: int = 0) -> dict[str, MessageStream]:
    """``n`` GroundSpeed frames at 10 Hz and one GnssTime frame per 10 of them."""
    rng = np.random.default_rng(seed)
    t0 = 1_765_965_363_000_000_000
    t = t0 + np.arange(n, dtype=np.int64) * 100_000_000
    m = max(n // 10, 1)
    tg = t0 + 5_000_000 + np.arange(m, dtype=np.int64) * 1_000_000_000
    speed = np.clip(12.0 + np.cumsum(rng.normal(0.0, 0.1, n)), 0.0, 250.0)
    return {
        "/can/GroundSpeed": MessageStream(
            "/can/GroundSpeed",
            "dbc/GroundSpeed",
            t,
            t,
            {"speed": speed, "counter": (np.arange(n) % 16).astype(float)},
        ),
        "/can/GnssTime": MessageStream(
            "/can/GnssTime",
            "dbc/GnssTime",
            tg,
            tg,
            {
                "tow_s": np.arange(m, dtype=float),
                "week": np.full(m, 2397.0),
                "counter": (np.arange(m) % 256).astype(float),
            },
        ),
    }


def main() -> None:
    """Print the measured figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=100_000, help="GroundSpeed frames")
    args = ap.parse_args()
    s = streams(args.frames)
    total = sum(len(v) for v in s.values())
    print(f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}, {total} frames")
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".blf", ".asc"):
            path = Path(tmp) / f"bus{suffix}"
            t0 = time.perf_counter()
            write_can_log(path, s, SPRAYER_DBC)
            t1 = time.perf_counter()
            raw = read_can_log(path).messages("/can/frames")
            t2 = time.perf_counter()
            decode_frames(
                raw.log_time_ns,
                raw["arbitration_id"],
                raw["data"],
                raw["dlc"],
                SPRAYER_DBC,
                source=str(path),
            )
            t3 = time.perf_counter()
            read_can_log(path, dbc=SPRAYER_DBC)
            t4 = time.perf_counter()
            size = path.stat().st_size
            print(
                f"{suffix[1:]}: {size / total:5.1f} bytes/frame  write {total / (t1 - t0):9.0f}"
                f" frames/s  read raw {total / (t2 - t1):9.0f} frames/s  decode "
                f"{total / (t3 - t2):9.0f} frames/s  read+decode {total / (t4 - t3):9.0f} frames/s"
            )


if __name__ == "__main__":
    main()
