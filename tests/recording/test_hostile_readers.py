"""Hostile and faulty files against the recording readers, each in a capped child process.

Every case builds its input in ``tmp_path`` and runs ``fieldkit ingest`` or the reader in a
child under an address-space cap (:mod:`hostile`): no signal, no traceback, a message that
names the file and the cause, the good recording beside a bad one still ingested, and for
the decompression bombs a peak resident memory below 2 GB (nothing is decoded).
"""

from __future__ import annotations

import json
import re
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag1 import Writer as Bag1Writer

from fieldkit.core.errors import IngestError, RecordingError
from fieldkit.recording import MessageStream, open_recording, schemas, write_recording
from fieldkit.recording.rosbag1 import METADATA_TOPIC
from tests.hostile import GIB, fieldkit_capped, python_capped
from tests.recording.example import example_recording
from tests.recording.hostile_files import (
    MIB,
    big_chunk_bomb,
    bz2_bag_bomb,
    chunk,
    many_chunks_bomb,
    mcap,
    overflow_mcap,
)

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "recordings" / "sample" / "afsa-bp-ts-01.mcap"
PEAK_BYTES = 2 * 10**9
"""Peak resident memory allowed to a child that decodes nothing [bytes]: 2 GB."""


def _batch(tmp_path: Path, *bad: Path) -> tuple[Path, Path]:
    """An ingest folder with the bad files and one good recording; the store beside it."""
    folder = tmp_path / "in"
    folder.mkdir(exist_ok=True)
    for p in bad:
        shutil.move(str(p), folder / p.name)
    shutil.copy(SAMPLE, folder / "good.mcap")
    return folder, tmp_path / "store"


def _ingest(folder: Path, store: Path, *extra: str) -> tuple[str, int, int]:
    out = fieldkit_capped("ingest", folder, "--store", store, "--workers", "1", *extra)
    out.assert_clean_failure()
    return out.stdout + out.stderr, out.returncode, out.peak_rss_bytes


def _line(text: str, name: str) -> str:
    """The failure line of the recording ``name`` in an ingest report."""
    lines = [ln for ln in text.splitlines() if f"/{name}:" in ln and "failed" in ln]
    assert lines, f"no failure line for {name}:\n{text}"
    return lines[-1]


def _good_ingested(text: str) -> bool:
    """True when the batch's summary counts the one good recording as ingested."""
    return re.search(r"\b1 ok\b", text) is not None


# --- item 1: a length near 2**63 in the compiled record scan ---------------------------


def test_record_length_near_2_pow_63_is_damage_not_a_segfault(tmp_path: Path) -> None:
    folder, store = _batch(tmp_path, overflow_mcap(tmp_path / "overflow.mcap"))
    text, status, _ = _ingest(folder, store)
    line = _line(text, "overflow.mcap")
    assert "declares 9223372036854775807 bytes" in line
    assert _good_ingested(text), text  # the batch goes on
    assert status != 0


def test_scan_records_compares_lengths_with_the_bytes_left() -> None:
    code = (
        "import struct\n"
        "import numpy as np\n"
        "from fieldkit.recording._kernels import scan_records\n"
        "for length in (2**63 - 1, 2**64 - 1, 2**63, 2**62):\n"
        "    buf = np.frombuffer(struct.pack('<BQ', 5, length) + bytes(30), dtype=np.uint8)\n"
        "    opcode, *_, end = scan_records(buf)\n"
        "    assert len(opcode) == 0, length\n"
        "    assert end == 0, length\n"
        "zeros = np.zeros(1 << 16, dtype=np.uint8)  # opcode 0x00 is invalid: no records\n"
        "assert len(scan_records(zeros)[0]) == 0\n"
        "print('ok')\n"
    )
    out = python_capped(code)
    assert not out.signalled, f"signal {-out.returncode}"
    assert out.stdout.strip() == "ok", out.stderr


def test_sequence_count_beyond_the_payload_is_refused() -> None:
    from fieldkit.recording.cdr import plan

    store = schemas.ros2_typestore()
    # ControllerState: header (stamp, frame_id ""), 3 float32, uint8, float32[] diagnostics
    body = struct.pack("<iI", 0, 0) + struct.pack("<I", 1) + b"\0" + bytes(3)
    body += bytes(12) + b"\0" + bytes(3) + struct.pack("<I", 2**32 - 1)
    with pytest.raises(ValueError, match="4294967295 elements declared"):
        plan(store, schemas.CONTROLLER_STATE, b"\0\1\0\0" + body)


# --- item 3: decompression bombs --------------------------------------------------------


def test_mcap_decompression_bombs_are_refused_before_decompressing(tmp_path: Path) -> None:
    bombs = (
        many_chunks_bomb(tmp_path / "many.mcap", n_chunks=100_000),
        big_chunk_bomb(tmp_path / "big.mcap"),
    )
    folder, store = _batch(tmp_path, *bombs)
    text, status, peak = _ingest(folder, store)
    for name in ("many.mcap", "big.mcap"):
        line = _line(text, name)
        assert "decompressed in total" in line, line
        assert "decompression bomb" in line, line
        assert "--max-decompressed" in line, line
    assert _good_ingested(text), text
    assert status != 0
    assert peak < PEAK_BYTES, peak


def test_the_limit_is_an_option_and_a_keyword(tmp_path: Path) -> None:
    small = tmp_path / "small.mcap"
    inner = struct.pack("<BQ", 0x05, 22) + bytes(22)
    small.write_bytes(mcap(*[chunk(inner, uncompressed_size=len(inner))] * 4))
    with pytest.raises(RecordingError, match=r"small\.mcap: the chunk at byte \d+ declares 31"):
        open_recording(small, max_decompressed=100)
    with pytest.raises(RecordingError, match="nothing readable"):  # exactly enough: read
        open_recording(small, max_decompressed=124)
    folder, store = _batch(tmp_path)
    text, status, _ = _ingest(folder, store, "--max-decompressed", "1000")
    assert "past its limit of 1000 bytes" in _line(text, "good.mcap")
    assert not _good_ingested(text)
    assert status != 0


def test_lz4_chunk_expanding_beyond_its_declared_size_is_bounded(tmp_path: Path) -> None:
    import lz4.frame  # type: ignore[import-untyped]

    comp = lz4.frame.LZ4FrameCompressor()
    frame = comp.begin() + b"".join(comp.compress(bytes(64 * MIB)) for _ in range(32))
    frame += comp.flush()  # 2 GiB of zeros declared as 4 KiB
    path = tmp_path / "lz4bomb.mcap"
    path.write_bytes(mcap(chunk(frame, uncompressed_size=4096, compression="lz4")))
    out = python_capped(
        "from fieldkit.recording import open_recording\n"
        "from fieldkit.core.errors import RecordingError\n"
        f"try:\n    open_recording({str(path)!r})\n"
        "except RecordingError as err:\n    print(err)\n"
    )
    out.assert_clean_failure()
    assert "lz4bomb.mcap" in out.stdout
    assert out.peak_rss_bytes < PEAK_BYTES, out.peak_rss_bytes


def test_ros1_bz2_bombs_are_refused(tmp_path: Path) -> None:
    honest = bz2_bag_bomb(tmp_path / "honest.bag", size=4 * GIB)
    lying = bz2_bag_bomb(tmp_path / "lying.bag", size=2 * GIB, declared=MIB)
    folder, store = _batch(tmp_path, honest, lying)
    text, status, peak = _ingest(folder, store)
    line = _line(text, "honest.bag")
    assert "the chunk at byte 4109 declares 4294967295 bytes" in line, line
    assert "--max-decompressed" in line
    line = _line(text, "lying.bag")
    assert "decompresses to more than the 1048576 bytes it declares" in line, line
    assert _good_ingested(text), text
    assert status != 0
    assert peak < PEAK_BYTES, peak


def test_ros2_bag_with_mcap_storage_bomb_is_refused(tmp_path: Path) -> None:
    bag = write_recording(
        example_recording(1.0, seed=2), tmp_path / "bag2", format="rosbag2", storage="mcap"
    )
    storage = next(bag.glob("*.mcap"))
    big_chunk_bomb(storage, pad=False)
    folder, store = _batch(tmp_path, bag)
    text, status, peak = _ingest(folder, store)
    line = _line(text, "bag2")
    assert "declares 1073741824 bytes" in line, line
    assert "--max-decompressed" in line
    assert _good_ingested(text), text
    assert status != 0
    assert peak < PEAK_BYTES, peak


# --- item 11: errors that hide the cause ------------------------------------------------


def _chunk_records(data: bytes) -> list[tuple[int, int]]:
    out, pos = [], 8
    while len(data) - pos >= 9:
        op = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if op == 0x06:
            out.append((pos, pos + 9 + length))
        pos += 9 + length
    return out


def test_one_byte_inserted_in_a_chunk_header_loses_only_that_chunk(tmp_path: Path) -> None:
    full = example_recording(2.0, seed=3)
    path = write_recording(full, tmp_path / "run.mcap", chunk_size=8192)
    data = path.read_bytes()
    chunks = _chunk_records(data)
    start = chunks[0][0]  # the first chunk also holds the schema and channel records
    bad = tmp_path / "inserted.mcap"
    bad.write_bytes(data[: start + 20] + b"\x5a" + data[start + 20 :])
    out = python_capped(
        "import json\n"
        "from fieldkit.recording import open_recording\n"
        f"rec = open_recording({str(bad)!r})\n"
        "print(json.dumps({'n': {t: len(s) for t, s in rec.streams.items()},\n"
        "                  'problems': [str(p) for p in rec.problems]}))\n"
    )
    out.assert_clean_failure()
    got = json.loads(out.stdout)
    text = "; ".join(got["problems"])
    assert "inserted.mcap at byte" in text, text
    assert "damaged CHUNK record" in text, text
    assert f"byte {start}" in text
    assert "summary's chunk index" in text
    imu = len(full.streams["/imu"])
    assert 0.5 * imu < got["n"]["/imu"] < imu  # every chunk but the damaged one
    assert set(got["n"]) == set(full.streams)


def test_damage_without_a_summary_is_named_in_the_missing_topic_error(tmp_path: Path) -> None:
    path = write_recording(example_recording(2.0, seed=3), tmp_path / "run.mcap")
    data = bytearray(path.read_bytes())
    start = _chunk_records(bytes(data))[0][0]
    data[-8 - 29 + 9 : -8 - 29 + 17] = bytes(8)  # the footer no longer points to a summary
    bad = tmp_path / "nosummary.mcap"
    bad.write_bytes(bytes(data[: start + 20]) + b"\x5a" + bytes(data[start + 20 :]))
    folder, store = _batch(tmp_path, bad)
    text, status, _ = _ingest(folder, store)
    line = _line(text, "nosummary.mcap")
    assert "topic '/imu' is missing" in line, line
    assert f"byte {start}" in line, line
    assert "damaged CHUNK record" in line, line
    assert status != 0


def test_nan_quaternion_is_reported_as_nan() -> None:
    from fieldkit.ingest.pipeline import _worst_norm, recording_to_run

    assert _worst_norm(np.array([1.0, np.nan, 0.9])) == "nan"
    assert _worst_norm(np.array([1.0, np.inf])) == "inf"
    assert _worst_norm(np.array([1.0, 0.0])) == "0"
    rec = example_recording(2.0, seed=3)
    imu = rec.streams["/imu"]
    assert isinstance(imu, MessageStream)
    q = imu.fields["orientation"].copy()
    q[5] = np.nan
    imu.fields["orientation"] = q
    try:
        recording_to_run(rec)  # a filled gap, flagged: or a refusal that says NaN
        message = ""
    except IngestError as err:
        message = str(err)
    assert "norm 1" not in message
    assert not message or "norm nan" in message, message


# --- item 6: fields of the wrong shape in bag metadata ----------------------------------


def _ros1_meta_bag(path: Path, text: str) -> Path:
    store = schemas.ros1_typestore()
    with Bag1Writer(path) as w:
        conn = w.add_connection(METADATA_TOPIC, "std_msgs/msg/String", typestore=store)
        msg = store.types["std_msgs/msg/String"](data=text)
        w.write(conn, 1, store.serialize_ros1(msg, "std_msgs/msg/String"))
    return path


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("[1, 2]", "metadata must be a JSON object .* got list"),
        ('"a string"', "metadata must be a JSON object .* got str"),
        ("[" * 100_000 + "]" * 100_000, "metadata is not JSON"),
        (
            json.dumps(
                {
                    "calibration": {
                        "format": "fieldkit.calibration",
                        "version": 1,
                        "channels": [],
                        "notes": ["abc"],  # dict(["abc"]) raises ValueError
                    }
                }
            ),
            "calibration unusable",
        ),
    ],
    ids=["list", "string", "deep", "calibration-notes"],
)
def test_ros1_metadata_of_the_wrong_shape_is_a_problem(tmp_path: Path, text: str, why: str) -> None:
    bag = _ros1_meta_bag(tmp_path / "meta.bag", text)
    rec = open_recording(bag)
    notes = [str(p) for p in rec.problems]
    assert any("meta.bag [/fieldkit/metadata]" in n for n in notes), notes
    assert any(re.search(why, n) for n in notes), notes


def test_ros1_run_record_of_the_wrong_shape_is_an_error(tmp_path: Path) -> None:
    bag = _ros1_meta_bag(tmp_path / "meta.bag", '{"run": [1, 2]}')
    with pytest.raises(RecordingError, match=r"meta\.bag \[/fieldkit/metadata\]: .*'run' must"):
        open_recording(bag)


@pytest.mark.parametrize(
    ("edit", "why"),
    [
        (lambda c: c.update({"fieldkit.run": "not json {"}), r"'fieldkit\.run' is not JSON"),
        (lambda c: c.update({"fieldkit.run": 7}), r"'fieldkit\.run' must be a string"),
        (lambda c: c.update({"fieldkit.calibration": ["x"]}), r"'fieldkit\.calibration' must"),
    ],
    ids=["not-json", "number", "calibration-list"],
)
def test_ros2_custom_data_of_the_wrong_shape_names_the_field(
    tmp_path: Path, edit: object, why: str
) -> None:
    bag = write_recording(example_recording(1.0, seed=2), tmp_path / "bag2", format="rosbag2")
    meta_path = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    edit(meta["rosbag2_bagfile_information"]["custom_data"])  # type: ignore[operator]
    meta_path.write_text(yaml.safe_dump(meta))
    with pytest.raises(RecordingError, match=r"bag2: metadata\.yaml custom_data field " + why):
        open_recording(bag)


def test_ros2_custom_data_not_json_fails_cleanly_in_a_batch(tmp_path: Path) -> None:
    bag = write_recording(example_recording(1.0, seed=2), tmp_path / "bag2", format="rosbag2")
    meta_path = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    meta["rosbag2_bagfile_information"]["custom_data"]["fieldkit.run"] = "{{not json"
    meta_path.write_text(yaml.safe_dump(meta))
    folder, store = _batch(tmp_path, bag)
    text, status, _ = _ingest(folder, store)
    line = _line(text, "bag2")
    assert "custom_data field 'fieldkit.run' is not JSON" in line, line
    assert "a fieldkit bug" not in text
    assert _good_ingested(text), text
    assert status != 0


@pytest.mark.parametrize(
    ("key", "value", "why"),
    [
        ("target_speed_mps", "fast", "is not a number"),
        ("run_index", "abc", "is not an integer"),
        ("run_index", str(10**30), "is outside its range"),
    ],
)
def test_mcap_run_metadata_of_the_wrong_type_fails_the_recording(
    tmp_path: Path, key: str, value: str, why: str
) -> None:
    import dataclasses

    rec = example_recording(1.0, seed=5)
    bad = write_recording(
        dataclasses.replace(rec, metadata={**rec.metadata, key: value}), tmp_path / "bad.mcap"
    )
    with pytest.raises(RecordingError, match=rf"bad\.mcap: run metadata '{key}' = .* {why}"):
        open_recording(bad)
    folder, store = _batch(tmp_path, bad)
    text, code, _ = _ingest(folder, store)
    assert code == 1, text
    assert re.search(rf"run metadata '{key}' = .* {why}", _line(text, "bad.mcap")), text
    assert _good_ingested(text), text
