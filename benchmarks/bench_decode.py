"""Decode speed of batched MCAP recordings: fieldkit's decoder against per-message loops.

Builds a 50 s run (every topic of the recording contract: 12 DAQ channels at 1 kHz in
10 ms blocks, IMU and magnetometer at 200 Hz, commands and controller state at 100 Hz,
speed and GNSS at 20 Hz, oil temperature at 1 Hz) in a temporary directory, writes it as
MCAP (zstd and lz4 chunks), and times on one core, medians over repeats:

* ``fieldkit``: :func:`fieldkit.recording.open_recording`, the whole file into arrays
  (chunk CRCs checked);
* ``rosbags loop``: mcap's reader iterating the messages, rosbags' ``deserialize_cdr``
  for each, values appended to lists, arrays at the end;
* ``rosbags deserialize only``: the same deserialize calls on messages already in memory
  (the stricter baseline: no file reading at all);
* ``mcap-ros2 loop``: mcap's reader with mcap-ros2-support's decoder factory,
  ``iter_decoded_messages``, values appended likewise;
* ``decompression bound``: read the file and decompress every chunk, nothing else, the
  lower bound for any decoder of the file.

Throughput is in DAQ samples per second (one sample = one channel at one instant; 600 000
in 50 s), every variant decoding every topic. Run: ``.venv/bin/python
benchmarks/bench_decode.py [--duration 50] [--repeats 7]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import struct
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def _timed(fn: Callable[[], Any], repeats: int) -> tuple[tuple[float, float], Any]:
    """Median wall time and median CPU time of this process [s], and the last result.

    CPU time is what "one core" means when other work shares the machine: wall time then
    also counts the time the process waited for a core.
    """
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return (statistics.median(walls), statistics.median(cpus)), out


def fieldkit_decode(path: Path) -> int:
    from fieldkit.recording import open_recording

    return open_recording(path).analog().n_values


def _collect(topic: str, msg: Any, out: dict[str, list[Any]]) -> None:
    """Per-message extraction into Python lists, as a per-message reader must do."""
    if topic == "/daq/analog":
        out.setdefault(topic, []).append(np.asarray(msg.volts, dtype=np.float32))
    elif topic in ("/imu",):
        out.setdefault(topic, []).append(
            (
                msg.header.stamp.sec,
                msg.header.stamp.nanosec,
                msg.linear_acceleration.x,
                msg.linear_acceleration.y,
                msg.linear_acceleration.z,
                msg.angular_velocity.x,
                msg.angular_velocity.y,
                msg.angular_velocity.z,
                msg.orientation.x,
                msg.orientation.y,
                msg.orientation.z,
                msg.orientation.w,
            )
        )
    else:
        out.setdefault(topic, []).append(msg.header.stamp.sec)


def _finish(out: dict[str, list[Any]]) -> int:
    volts = np.concatenate(out["/daq/analog"])
    for topic, rows in out.items():
        if topic != "/daq/analog":
            np.asarray(rows)
    return int(volts.size)


def rosbags_loop(path: Path) -> int:
    from mcap.reader import make_reader

    from fieldkit.recording.schemas import ros2_typestore

    store = ros2_typestore()
    out: dict[str, list[Any]] = {}
    with path.open("rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            assert schema is not None
            _collect(channel.topic, store.deserialize_cdr(message.data, schema.name), out)
    return _finish(out)


def load_messages(path: Path) -> list[tuple[str, str, bytes]]:
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        return [
            (c.topic, s.name, m.data)
            for s, c, m in make_reader(fh).iter_messages(log_time_order=False)
            if s is not None
        ]


def rosbags_deserialize_only(msgs: list[tuple[str, str, bytes]]) -> int:
    from fieldkit.recording.schemas import ros2_typestore

    store = ros2_typestore()
    out: dict[str, list[Any]] = {}
    for topic, msgtype, data in msgs:
        _collect(topic, store.deserialize_cdr(data, msgtype), out)
    return _finish(out)


def mcap_ros2_loop(path: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list[Any]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, msg in reader.iter_decoded_messages(log_time_order=False):
            _collect(channel.topic, msg, out)
    return _finish(out)


def decompression_bound(path: Path) -> int:
    """Read the file and decompress each chunk with the fastest one-shot call, nothing
    else: the floor under any decoder of the file."""
    import lz4.frame
    import zstandard

    data = path.read_bytes()
    pos, total = 8, 0
    view = memoryview(data)
    zstd = zstandard.ZstdDecompressor()
    while pos + 9 <= len(data):
        op = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if op == 0x06:  # Chunk: start, end, size, crc, compression, data length, data
            (size,) = struct.unpack_from("<Q", data, pos + 9 + 16)
            (clen,) = struct.unpack_from("<I", data, pos + 9 + 28)
            comp = bytes(view[pos + 9 + 32 : pos + 9 + 32 + clen])
            (dlen,) = struct.unpack_from("<Q", data, pos + 9 + 32 + clen)
            body = view[pos + 9 + 40 + clen : pos + 9 + 40 + clen + dlen]
            if comp == b"zstd":
                total += len(zstd.decompress(body, max_output_size=size))
            elif comp == b"lz4":
                total += len(lz4.frame.decompress(body))
            else:
                total += len(body)
        pos += 9 + length
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=50.0, help="run length [s]")
    parser.add_argument("--repeats", type=int, default=7, help="repeats of the fast variants")
    parser.add_argument("--slow-repeats", type=int, default=3, help="repeats of the loops")
    parser.add_argument("--compression", default="zstd,lz4")
    args = parser.parse_args()

    from fieldkit.recording import write_recording
    from tests.recording.example import example_recording

    rec = example_recording(args.duration, seed=0)
    samples = rec.analog().n_values
    print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(
        f"run: {args.duration:g} s, {samples} DAQ samples "
        f"({len(rec.analog().channels)} channels x {len(rec.analog())}), "
        f"{sum(len(s) if s.topic != '/daq/analog' else len(s) // 10 for s in rec.streams.values())}"
        " messages"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for comp in args.compression.split(","):
            path = write_recording(rec, Path(tmp) / f"run_{comp}.mcap", compression=comp)
            fieldkit_decode(path)  # compile / load the numba cache once
            t_fk, n = _timed(lambda p=path: fieldkit_decode(p), args.repeats)
            assert n == samples
            t_bound, _ = _timed(lambda p=path: decompression_bound(p), args.repeats)
            t_rb, n_rb = _timed(lambda p=path: rosbags_loop(p), args.slow_repeats)
            msgs = load_messages(path)
            t_rbd, _ = _timed(lambda m=msgs: rosbags_deserialize_only(m), args.slow_repeats)
            t_m2, n_m2 = _timed(lambda p=path: mcap_ros2_loop(p), args.slow_repeats)
            assert n_rb == n_m2 == samples
            size = path.stat().st_size / 1e6
            print(f"\n{comp}: {size:.2f} MB{'':12}wall [ms]  M samples/s    CPU [ms]  M samples/s")
            rows = [
                ("fieldkit", t_fk),
                ("rosbags loop", t_rb),
                ("rosbags deserialize only", t_rbd),
                ("mcap-ros2 loop", t_m2),
                ("decompression bound", t_bound),
            ]
            for name, (wall, cpu) in rows:
                print(
                    f"  {name:<26} {wall * 1e3:9.1f} {samples / wall / 1e6:10.2f}"
                    f"  {cpu * 1e3:11.1f} {samples / cpu / 1e6:10.2f}"
                )
            for label, k in (("wall", 0), ("CPU", 1)):
                fk = t_fk[k]
                print(
                    f"  {label:>4}: fieldkit is {t_rb[k] / fk:5.1f} x the rosbags loop, "
                    f"{t_rbd[k] / fk:5.1f} x rosbags deserialize only, "
                    f"{t_m2[k] / fk:5.1f} x the mcap-ros2 loop; "
                    f"{fk / t_bound[k]:4.2f} x the decompression bound"
                )


if __name__ == "__main__":
    main()
