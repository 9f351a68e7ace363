"""Property-based fuzz of every reader: a damaged MCAP, ROS 1 bag, ROS 2 bag or CSV export
either reads (what is readable, with its problems) or raises a FieldkitError; never another
exception, a signal, a MemoryError or a hang (issue 11, "Hostile and faulty files").

Hypothesis draws the mutations (derandomized: the same examples on every run) of small good
recordings written by fieldkit's own writers: truncations, byte flips, deleted and inserted
ranges, lying integer fields (lengths, offsets, counts), and for the CSV sidecar values of
the wrong shape at any place in its JSON. The mutated files are opened by one child process
per format under a 4 GiB address-space cap (:mod:`hostile`); it writes one line per file as it
goes, so a file that kills or hangs the child is named, and the child restarts after it.
"""

from __future__ import annotations

import json
import math
import shutil
import struct
import subprocess
import textwrap
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from fieldkit.recording import write_recording
from fieldkit.recording.mcap import MAGIC
from tests.recording.example import example_recording

N_EXAMPLES = {"mcap": 80, "rosbag1": 50, "rosbag2": 40, "csv": 60}
"""Mutations per format: enough to reach every record kind, few enough for a loaded CI."""
FILE_TIMEOUT_S = 30.0
"""Time a child has for its start-up and one slow file [s]; each further file adds 0.5 s.
A child still running then is killed and the file it was opening counts as a hang."""
INTEGERS = (0, 1, 2**31 - 1, 2**32 - 1, 2**63 - 1, 2**64 - 1, 2**62)
"""Values written over integer fields: zero, one, and the edges of the 32- and 64-bit types."""
HOSTILE_JSON: tuple[Any, ...] = (
    None,
    [],
    {},
    "x",
    -1,
    0,
    2**63,
    10**30,
    1e308,
    math.nan,
    "S12094627905536",
    '=HYPERLINK("http://x","y")',
    json.loads("[" * 40 + "]" * 40),
    {"a": {"b": {"c": None}}},
)
"""Values put at random places of a sidecar: wrong types, huge numbers, a huge dtype."""


def mutation(n: int) -> Any:
    """Mutations of a byte string of ``n`` bytes (positions spread over the whole string)."""
    at = st.integers(0, max(n - 1, 0))
    return st.one_of(
        st.tuples(st.just("truncate"), at),
        st.tuples(
            st.just("flip"), st.lists(st.tuples(at, st.integers(1, 255)), min_size=1, max_size=8)
        ),
        st.tuples(st.just("delete"), at, st.integers(1, 4096)),
        st.tuples(st.just("insert"), at, st.binary(min_size=1, max_size=64)),
        st.tuples(st.just("integer"), at, st.sampled_from((4, 8)), st.sampled_from(INTEGERS)),
    )


def mutate(data: bytes, op: tuple[Any, ...]) -> bytes:
    """``data`` with the mutation ``op`` applied."""
    n = max(len(data), 1)
    kind = op[0]
    if kind == "truncate":
        return data[: op[1] % n]
    if kind == "flip":
        b = bytearray(data)
        for pos, xor in op[1]:
            if b:
                b[pos % n] ^= xor
        return bytes(b)
    if kind == "delete":
        a = op[1] % n
        return data[:a] + data[a + op[2] :]
    if kind == "insert":
        a = op[1] % n
        return data[:a] + op[2] + data[a:]
    pos, width, value = op[1] % n, op[2], op[3]
    fmt = "<I" if width == 4 else "<Q"
    raw = struct.pack(fmt, value % (1 << (8 * width)))
    return data[:pos] + raw + data[pos + width :]


def length_fields(data: bytes, fmt: str) -> list[tuple[int, int]]:
    """(offset, width [bytes]) of the length and size fields of a good file's records: MCAP
    record lengths (inside uncompressed chunks too) and chunk sizes; ROS 1 bag header, data
    and header-field lengths."""
    out: list[tuple[int, int]] = []
    if fmt == "mcap":

        def scan(start: int, end: int) -> None:
            pos = start
            while pos + 9 <= end:
                (length,) = struct.unpack_from("<Q", data, pos + 1)
                out.append((pos + 1, 8))
                if data[pos] == 0x06 and pos + 9 + 32 <= end:
                    body = pos + 9
                    out.append((body + 16, 8))  # uncompressed size
                    (n_comp,) = struct.unpack_from("<I", data, body + 28)
                    at = body + 32 + n_comp
                    out.append((at, 8))  # records length
                    if n_comp == 0:
                        scan(at + 8, min(pos + 9 + length, end))
                pos += 9 + length

        scan(len(MAGIC), len(data))
    else:
        pos = data.index(b"\n") + 1
        while pos + 4 <= len(data):
            (hlen,) = struct.unpack_from("<I", data, pos)
            out.append((pos, 4))
            field = pos + 4
            while field + 4 <= min(pos + 4 + hlen, len(data)):
                out.append((field, 4))
                field += 4 + struct.unpack_from("<I", data, field)[0]
            dpos = pos + 4 + hlen
            if dpos + 4 > len(data):
                break
            out.append((dpos, 4))
            pos = dpos + 4 + struct.unpack_from("<I", data, dpos)[0]
    return out


def set_field(data: bytes, fields: list[tuple[int, int]], index: int, value: int) -> bytes:
    """``data`` with ``value`` written over the length field ``fields[index % len]``."""
    pos, width = fields[index % len(fields)]
    raw = struct.pack("<I" if width == 4 else "<Q", value % (1 << (8 * width)))
    return data[:pos] + raw + data[pos + width :]


def json_paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every place in a JSON document (dict keys and list indices), the root first."""
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out += json_paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += json_paths(v, (*prefix, i))
    return out


def json_set(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    """A copy of ``doc`` with ``value`` at ``path``."""
    if not path:
        return value
    out = json.loads(json.dumps(doc))
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def _without_chunk_crcs(data: bytes) -> bytes:
    """Zero every chunk's CRC so that damage inside a chunk reaches the decoder."""
    out, pos = bytearray(data), len(MAGIC)
    while pos + 9 <= len(data):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if data[pos] == 0x06:
            out[pos + 9 + 24 : pos + 9 + 28] = bytes(4)
        pos += 9 + length
    return bytes(out)


@pytest.fixture(scope="module")
def goods(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Small good recordings of every format (one second of every contract topic)."""
    d = tmp_path_factory.mktemp("fuzz_formats_good")
    rec = example_recording(1.0, seed=13)
    write_recording(rec, d / "z.mcap", compression="zstd", chunk_size=16384)
    raw = write_recording(rec, d / "n.mcap", compression="none", chunk_size=16384)
    (d / "nocrc.mcap").write_bytes(_without_chunk_crcs(raw.read_bytes()))
    write_recording(rec, d / "r.bag")
    write_recording(rec, d / "bag2", format="rosbag2")
    write_recording(rec, d / "r.csv")
    return d


def known_cases(fmt: str, goods: Path) -> list[tuple[Any, ...]]:
    """Mutations always tried besides the drawn ones: the shapes issue 11 found (a record in a
    CRC-less chunk declaring 2**63-1 bytes, a chunk declaring 2**63-1 uncompressed bytes, a
    bag record header of 2**32-1 bytes, a sidecar that is null or holds a huge run index)."""
    if fmt == "mcap":
        data = (goods / "nocrc.mcap").read_bytes()
        fields = length_fields(data, fmt)
        pos = len(MAGIC)
        while data[pos] != 0x06:
            pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
        k = fields.index((pos + 1, 8))  # the first chunk's length; then its sizes, records
        return [
            ("nocrc.mcap", ("field", k + 1, 2**63 - 1)),
            ("nocrc.mcap", ("field", k + 3, 2**63 - 1)),
        ]
    if fmt == "rosbag1":
        return [("r.bag", ("field", 0, 2**32 - 1)), ("r.bag", ("field", 3, 2**31 - 1))]
    if fmt == "csv":
        side = json.loads((goods / "r.csv.json").read_text(encoding="utf-8"))
        paths = json_paths(side)
        return [("json-set", 0, None), ("json-set", paths.index(("run", "run_index")), 10**30)]
    return []


def _cases(fmt: str, goods: Path, out: Path) -> list[tuple[str, str]]:
    """Draw the mutations with hypothesis and write one file (or bag) per example.

    Returns (path to open, what was done) per example.
    """
    drawn: list[tuple[Any, ...]] = []

    def edits(name: str) -> Any:
        """Byte mutations of one good file, and for MCAP and ROS 1 lying length fields."""
        data = (goods / name).read_bytes()
        n_fields = len(length_fields(data, fmt))
        field = st.tuples(st.just("field"), st.integers(0, n_fields - 1), st.sampled_from(INTEGERS))
        return st.tuples(st.just(name), st.one_of(mutation(len(data)), field))

    if fmt == "mcap":
        strategy: Any = st.one_of(*(edits(n) for n in ("z.mcap", "nocrc.mcap", "n.mcap")))
    elif fmt == "rosbag1":
        strategy = edits("r.bag")
    elif fmt == "rosbag2":
        db3 = next((goods / "bag2").glob("*.db3"))
        yaml = goods / "bag2" / "metadata.yaml"
        strategy = st.one_of(
            st.tuples(st.just("db3"), mutation(db3.stat().st_size)),
            st.tuples(st.just("yaml"), mutation(yaml.stat().st_size)),
        )
    else:
        side = json.loads((goods / "r.csv.json").read_text(encoding="utf-8"))
        n_paths = len(json_paths(side))
        strategy = st.one_of(
            st.tuples(st.just("csv"), mutation((goods / "r.csv").stat().st_size)),
            st.tuples(st.just("json"), mutation((goods / "r.csv.json").stat().st_size)),
            st.tuples(
                st.just("json-set"), st.integers(0, n_paths - 1), st.sampled_from(HOSTILE_JSON)
            ),
        )

    def draw(ex: tuple[Any, ...]) -> None:
        drawn.append(ex)

    wrapped = given(strategy)(draw)
    for ex in known_cases(fmt, goods):
        wrapped = example(ex)(wrapped)
    settings(
        max_examples=N_EXAMPLES[fmt],
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )(wrapped)()
    cases = []
    for i, ex in enumerate(drawn):
        what = repr(ex)[:300]
        if fmt in ("mcap", "rosbag1"):
            target = out / f"m{i}{Path(ex[0]).suffix}"
            data = (goods / ex[0]).read_bytes()
            if ex[1][0] == "field":
                fields = length_fields(data, fmt)
                pos, width = fields[ex[1][1] % len(fields)]
                what = f"{ex[0]}: the {width}-byte length at byte {pos} = {ex[1][2]}"
                data = set_field(data, fields, ex[1][1], ex[1][2])
            else:
                data = mutate(data, ex[1])
            target.write_bytes(data)
        elif fmt == "rosbag2":
            target = out / f"bag{i}"
            shutil.copytree(goods / "bag2", target)
            name = "metadata.yaml" if ex[0] == "yaml" else next(target.glob("*.db3")).name
            (target / name).write_bytes(mutate((target / name).read_bytes(), ex[1]))
        else:
            d = out / f"c{i}"
            d.mkdir()
            target = d / "r.csv"
            csv_bytes = (goods / "r.csv").read_bytes()
            side_bytes = (goods / "r.csv.json").read_bytes()
            if ex[0] == "csv":
                csv_bytes = mutate(csv_bytes, ex[1])
            elif ex[0] == "json":
                side_bytes = mutate(side_bytes, ex[1])
            else:
                side = json.loads(side_bytes)
                where = json_paths(side)[ex[1]]
                side_bytes = json.dumps(json_set(side, where, ex[2])).encode()
                what = f"sidecar at {list(where)} = {ex[2]!r}"[:300]
            target.write_bytes(csv_bytes)
            (d / "r.csv.json").write_bytes(side_bytes)
        cases.append((str(target), what))
    return cases


CHILD = textwrap.dedent(
    """
    import json, sys, traceback
    from fieldkit.core.errors import FieldkitError
    from fieldkit.recording import Recording, open_recording
    paths = json.load(open(sys.argv[1]))
    first = int(sys.argv[3])
    with open(sys.argv[2], "a", encoding="utf-8") as log:
        for i in range(first, len(paths)):
            log.write(json.dumps([i, "start"]) + "\\n"); log.flush()
            try:
                rec = open_recording(paths[i])
                outcome = "ok" if isinstance(rec, Recording) else f"returned {type(rec)}"
            except FieldkitError as err:
                named = paths[i] in str(err) or paths[i].rsplit("/", 1)[-1] in str(err)
                outcome = "error" if named else "error without the file: " + str(err)[:300]
            except BaseException as err:
                tb = traceback.format_exc().strip().splitlines()
                outcome = f"ESCAPE {type(err).__name__}: {str(err)[:300]} at {tb[-3:]}"
            log.write(json.dumps([i, outcome]) + "\\n"); log.flush()
    """
)


def run_in_child(cases: list[tuple[str, str]], work: Path) -> dict[int, str]:
    """Open every case in a capped child; returns index -> outcome (``ok``, ``error`` or
    what went wrong). A case that kills the child or takes longer than
    :data:`FILE_TIMEOUT_S` is recorded as such and the child restarts after it."""
    from tests.hostile import python_capped

    paths = work / "paths.json"
    paths.write_text(json.dumps([p for p, _ in cases]), encoding="utf-8")
    log = work / "outcomes.jsonl"
    outcomes: dict[int, str] = {}
    first = 0
    while first < len(cases):
        code = CHILD.replace("sys.argv[1]", repr(str(paths)))
        code = code.replace("sys.argv[2]", repr(str(log))).replace("sys.argv[3]", repr(first))
        timeout = FILE_TIMEOUT_S + 0.5 * (len(cases) - first)  # start-up and a slow file
        try:
            res = python_capped(code, timeout_s=timeout)
            died = f"signal {-res.returncode}" if res.signalled else f"exit {res.returncode}"
            tail = res.stderr.strip().splitlines()[-3:]
        except subprocess.TimeoutExpired:
            died, tail = "a hang (timeout)", []
        started = None
        for line in log.read_text(encoding="utf-8").splitlines():
            i, what = json.loads(line)
            if what == "start":
                started = i
            else:
                outcomes[i] = what
                started = None
        if started is None:
            if len(outcomes) >= len(cases):
                break
            pytest.fail(f"the fuzz child ended before any file ({died}): {tail}")
        outcomes[started] = f"CHILD DIED: {died} {tail}"
        first = started + 1
    return outcomes


@pytest.mark.parametrize("fmt", ["mcap", "rosbag1", "rosbag2", "csv"])
def test_damaged_recordings_read_or_raise_a_fieldkit_error(
    fmt: str, goods: Path, tmp_path: Path
) -> None:
    cases = _cases(fmt, goods, tmp_path)
    assert len(cases) >= N_EXAMPLES[fmt] // 2
    outcomes = run_in_child(cases, tmp_path)
    bad = [
        f"{cases[i][1]} -> {what}"
        for i, what in sorted(outcomes.items())
        if what not in ("ok", "error")
    ]
    assert not bad, f"{len(bad)} of {len(cases)} {fmt} mutations escaped:\n" + "\n".join(bad)
    kinds = set(outcomes.values())
    assert "error" in kinds  # the mutations reach the error paths ...
    assert len(outcomes) == len(cases)
