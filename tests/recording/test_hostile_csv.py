"""CSV exports whose sidecar or cells have shapes the schema does not allow, and run
metadata out of range: each is a RecordingError naming the file and the field, never an
"unexpected ... (a fieldkit bug)" (issue 11, item 6)."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

import pytest

from fieldkit.core.errors import RecordingError
from fieldkit.recording import Recording, open_recording, write_recording
from fieldkit.recording.model import decode_metadata
from tests.recording.example import example_recording

TIB = 1024**4


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, dict[str, Any]]:
    """The CSV text and the sidecar of a small good export."""
    d = tmp_path_factory.mktemp("hostile_csv")
    path = write_recording(example_recording(1.0, seed=4), d / "r.csv")
    side = json.loads((d / "r.csv.json").read_text(encoding="utf-8"))
    return path.read_text(encoding="utf-8"), side


def _write(d: Path, csv_text: str, side: Any = None, raw: str | None = None) -> Path:
    path = d / "r.csv"
    path.write_text(csv_text, encoding="utf-8")
    (d / "r.csv.json").write_text(raw if raw is not None else json.dumps(side), encoding="utf-8")
    return path


def _sidecar_case(side: dict[str, Any], case: str) -> dict[str, Any] | str:
    s = copy.deepcopy(side)
    imu = s["streams"]["/imu"]["fields"]["angular_velocity"]
    analog = s["streams"]["/daq/analog"]
    if case == "list":
        return "[1, 2]"
    if case == "null":
        return "null"
    if case == "deep":
        return "[" * 100_000 + "]" * 100_000
    if case == "dtype-11TiB":
        imu["dtype"] = f"S{11 * TIB}"
    elif case == "dtype-object":
        imu["dtype"] = "O"
    elif case == "ndim":
        imu["ndim"] = 5
    elif case == "columns-missing":
        imu["columns"] = ["nope"]
    elif case == "streams-list":
        s["streams"] = [1]
    elif case == "stream-string":
        s["streams"]["/imu"] = "x"
    elif case == "kind":
        s["streams"]["/imu"]["kind"] = "video"
    elif case == "period":
        analog["sample_period_ns"] = 0
    elif case == "block":
        analog["block_size"] = 10**30
    elif case == "channels-list":
        analog["channels"] = ["acc_fl [V]"]
    elif case == "run-list":
        s["run"] = [1]
    elif case == "run-number":
        s["run"]["campaign"] = 5
    elif case == "run-index":
        s["run"]["run_index"] = str(10**30)
    elif case == "speed-nan":
        s["run"]["target_speed_mps"] = "nan"
    elif case == "speed-negative":
        s["run"]["target_speed_mps"] = "-3.0"
    elif case == "start-time":
        s["run"]["start_time_ns"] = str(2**64)
    return s


SIDECAR_CASES = {
    "list": r"r\.csv\.json: not a fieldkit\.csv version 1 sidecar",
    "null": r"r\.csv\.json: not a fieldkit\.csv version 1 sidecar",
    "deep": r"r\.csv\.json: the sidecar's JSON is nested too deeply",
    "dtype-11TiB": r"r\.csv\.json: sidecar streams\['/imu'\] fields\['angular_velocity'\] dtype "
    r"'S12094627905536' is not a numeric dtype of at most 8 bytes",
    "dtype-object": r"fields\['angular_velocity'\] dtype 'O' is not a numeric dtype",
    "ndim": r"fields\['angular_velocity'\] ndim = 5 must be <= 2",
    "columns-missing": r"fields\['angular_velocity'\] columns: columns \['nope'\] are not in",
    "streams-list": r"r\.csv\.json: sidecar streams must be a table, got \[1\]",
    "stream-string": r"sidecar streams\['/imu'\] must be a table, got 'x'",
    "kind": r"sidecar streams\['/imu'\] kind must be 'analog' or 'messages', got 'video'",
    "period": r"streams\['/daq/analog'\] sample_period_ns = 0 must be >= 1",
    "block": r"streams\['/daq/analog'\] block_size = 1{31} must be <= 10000000",
    "channels-list": r"streams\['/daq/analog'\] channels must be a table",
    "run-list": r"r\.csv: the run metadata must be a map of names to strings, got list",
    "run-number": r"r\.csv: run metadata 'campaign' must be a string in the file, got int",
    "run-index": r"r\.csv: run metadata 'run_index' = '1{31}' is outside its range \[0, 1e\+06\]",
    "speed-nan": r"run metadata 'target_speed_mps' = 'nan' is not finite",
    "speed-negative": r"run metadata 'target_speed_mps' = '-3\.0' is outside its range",
    "start-time": r"run metadata 'start_time_ns' = '18446744073709551616' is outside its range",
}


@pytest.mark.parametrize("case", list(SIDECAR_CASES))
def test_sidecar_fields_are_checked(
    tmp_path: Path, good: tuple[str, dict[str, Any]], case: str
) -> None:
    csv_text, side = good
    bad = _sidecar_case(side, case)
    path = _write(
        tmp_path,
        csv_text,
        None if isinstance(bad, str) else bad,
        bad if isinstance(bad, str) else None,
    )
    pattern = SIDECAR_CASES[case].replace("1{31}", "1" + "0" * 30)
    with pytest.raises(RecordingError, match=re.escape(str(tmp_path)) + ".*" + pattern):
        open_recording(path)


@pytest.mark.parametrize(
    ("cell", "shown"),
    [("xx1767225600004000000", "'xx1767225600004000000'"), ("1e30", "'1e30'"), ("", "''")],
)
def test_corrupt_time_cell_names_line_and_column(
    tmp_path: Path, good: tuple[str, dict[str, Any]], cell: str, shown: str
) -> None:
    csv_text, side = good
    lines = csv_text.split("\n")
    lines[5] = cell + lines[5][lines[5].index(",") :]
    path = _write(tmp_path, "\n".join(lines), side)
    with pytest.raises(
        RecordingError,
        match=re.escape(f"{path}: line 6, column 't_ns': {shown} is not a time in integer "),
    ):
        open_recording(path)


def test_corrupt_value_cell_names_line_and_column(
    tmp_path: Path, good: tuple[str, dict[str, Any]]
) -> None:
    csv_text, side = good
    lines = csv_text.split("\n")
    cells = lines[3].split(",")
    cells[1] = "3.3V!"
    lines[3] = ",".join(cells)
    path = _write(tmp_path, "\n".join(lines), side)
    with pytest.raises(
        RecordingError, match=r"r\.csv \[/daq/analog\]: line 4, column 'acc_fl \[V\]': '3\.3V!'"
    ):
        open_recording(path)


def test_the_good_export_still_reads(tmp_path: Path, good: tuple[str, dict[str, Any]]) -> None:
    csv_text, side = good
    rec = open_recording(_write(tmp_path, csv_text, side))
    assert isinstance(rec, Recording)
    assert rec.metadata["run_index"] == example_recording(1.0, seed=4).metadata["run_index"]


def test_metadata_schema_applies_to_every_format(tmp_path: Path) -> None:
    rec = example_recording(1.0, seed=4)
    rec.metadata["run_index"] = 10**30
    path = write_recording(rec, tmp_path / "r.mcap")
    try:  # the MCAP reader keeps the rest of the file and reports the field as a problem
        problems = [str(p) for p in open_recording(path).problems]
    except RecordingError as err:
        problems = [str(err)]
    assert any(re.search(r"r\.mcap: run metadata 'run_index' = '1000", p) for p in problems)
    with pytest.raises(RecordingError, match=r"f: run metadata key .* must be a name of 1 to"):
        decode_metadata({"": "x"}, source="f")
    with pytest.raises(RecordingError, match=r"f: run metadata 'seed' = '1\.5' is not an integer"):
        decode_metadata({"seed": "1.5"}, source="f")
    with pytest.raises(RecordingError, match=r"f: run metadata 'operator_notes' is 70000 char"):
        decode_metadata({"operator_notes": "x" * 70_000}, source="f")
    with pytest.raises(RecordingError, match=r"f: the run metadata holds 1001 keys; at most"):
        decode_metadata({f"k{i}": "" for i in range(1001)}, source="f")


def test_cli_ingest_names_file_and_field(tmp_path: Path, good: tuple[str, dict[str, Any]]) -> None:
    """Through ``fieldkit ingest``: one line per bad file naming the field, no "fieldkit bug",
    and no Parquet left in the store for a run the catalog refused."""
    from tests.hostile import fieldkit_capped

    csv_text, side = good
    recs = tmp_path / "recs"
    expect = {}
    for case in ("list", "null", "deep", "dtype-11TiB", "run-index"):
        d = recs / case
        d.mkdir(parents=True)
        bad = _sidecar_case(side, case)
        _write(
            d,
            csv_text,
            None if isinstance(bad, str) else bad,
            bad if isinstance(bad, str) else None,
        )
        expect[case] = SIDECAR_CASES[case].replace("1{31}", "1" + "0" * 30)
    d = recs / "t_ns"
    d.mkdir()
    lines = csv_text.split("\n")
    lines[5] = "xx" + lines[5]
    _write(d, "\n".join(lines), side)
    expect["t_ns"] = r"line 6, column 't_ns': 'xx\d+' is not a time in integer nanoseconds"
    store = tmp_path / "store"
    res = fieldkit_capped("ingest", recs, "--store", store, "--workers", "1", timeout_s=240)
    res.assert_clean_failure()
    out = res.stdout + res.stderr
    assert "a fieldkit bug" not in out, out
    assert res.returncode != 0
    for case, pattern in expect.items():
        assert re.search(re.escape(str(recs / case)) + ".*" + pattern, out), (case, out)
    assert not list(store.rglob("*.parquet")), "a refused run left its Parquet in the store"
