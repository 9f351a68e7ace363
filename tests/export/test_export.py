"""Exported runs read back with each format's own library (no fieldkit reader) give the same
channels, units and values; the SI MCAP decodes in mcap_ros2 and rosbags; the shipped
PlotJuggler and Foxglove layouts reference only topics the exporter writes; the CLI's
selection and exit statuses."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from fieldkit.cli import EXPORT_FORMATS, main
from fieldkit.core.errors import ParameterError
from fieldkit.core.run import Run
from fieldkit.export import FORMATS, export_run, export_store, run_file_name, select_runs
from fieldkit.export.mcap import SAMPLE_TYPE, VALUE_FIELD, topic_for
from fieldkit.ingest.pipeline import recording_to_run
from fieldkit.store import RunStore
from tests.ingest.ingest_helpers import make_recording

REPO = Path(__file__).resolve().parents[2]
LAYOUTS = REPO / "recordings" / "layouts"
EXTRA = "strain_a"
"""A channel fieldkit has no name for, kept by its own name (as ingest keeps one)."""


def _run(controller: str = "passive", index: int = 0, duration_s: float = 2.0) -> Run:
    run = recording_to_run(make_recording(duration_s, run_index=index, controller=controller))
    rng = np.random.default_rng(index)
    run.data[EXTRA] = rng.normal(0.0, 1e-4, len(run.data))
    run.units[EXTRA] = "m/m"
    return run


@pytest.fixture(scope="module")
def run() -> Run:
    """A demo-like run: every derived channel of ingest plus one extra analog channel."""
    return _run()


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> RunStore:
    s = RunStore(tmp_path_factory.mktemp("store"))
    for controller, index in (("passive", 0), ("passive", 1), ("bp-ts", 0)):
        s.put(_run(controller, index, 1.0))
    return s


def _names(run: Run) -> list[str]:
    return [c for c in run.data.columns if c != "t"]


def _assert_same(got: np.ndarray, want: np.ndarray, name: str) -> None:
    np.testing.assert_array_equal(np.asarray(got, dtype=np.float64), want, err_msg=name)


def test_csv_round_trip(run: Run, tmp_path: Path) -> None:
    path = export_run(run, "csv", tmp_path / "run.csv")
    assert not path.read_bytes().startswith(b"\xef\xbb\xbf")  # no BOM (docs/export.md)
    table = pd.read_csv(path)
    parsed = [re.fullmatch(r"(.+) \[(.*)\]", str(c)) for c in table.columns]
    assert all(parsed)
    names = [m.group(1) for m in parsed if m]
    units = {m.group(1): m.group(2) for m in parsed if m}
    assert names == ["t", *_names(run)]
    assert units == {n: run.units[n] for n in names}
    for col, name in zip(table.columns, names, strict=True):
        _assert_same(table[col].to_numpy(), run.data[name].to_numpy(), name)


def test_parquet_round_trip_with_units_in_the_schema(run: Run, tmp_path: Path) -> None:
    path = export_run(run, "parquet", tmp_path / "run.parquet")
    table = pq.read_table(path)
    assert table.column_names == list(run.data.columns)
    for f in table.schema:
        assert f.metadata[b"unit"].decode() == run.units[f.name]
    meta = json.loads(table.schema.metadata[b"fieldkit.meta"])
    assert meta["run_id"] == run.meta.run_id
    df = table.to_pandas()
    for name in run.data.columns:
        _assert_same(df[name].to_numpy(), run.data[name].to_numpy(), name)


def test_mdf4_opens_in_asammdf_with_units_and_values(run: Run, tmp_path: Path) -> None:
    from asammdf import MDF

    path = export_run(run, "mf4", tmp_path / "run.mf4")
    with MDF(path) as mdf:
        assert mdf.version.startswith("4.")
        held = set(mdf.channels_db) - {"time"}  # asammdf's master channel, t [s]
        assert held == set(_names(run))
        t = run.data["t"].to_numpy()
        for name in _names(run):
            sig = mdf.get(name)
            assert sig.unit == run.units[name], name
            _assert_same(sig.samples, run.data[name].to_numpy(), name)
            _assert_same(sig.timestamps, t, f"{name} time")
        assert run.meta.run_id in mdf.header.comment
        assert mdf.header.start_time.timestamp() == run.meta.start_time_ns // 10**9


def test_tdms_round_trip_with_unit_strings(run: Run, tmp_path: Path) -> None:
    from nptdms import TdmsFile

    path = export_run(run, "tdms", tmp_path / "run.tdms")
    tdms = TdmsFile.read(path)
    group = tdms["run"]
    assert [c.name for c in group.channels()] == list(run.data.columns)
    for ch in group.channels():
        assert ch.properties["unit_string"] == run.units[ch.name]
        _assert_same(ch[:], run.data[ch.name].to_numpy(), ch.name)
    doc = json.loads(tdms.properties["fieldkit.run"])
    assert doc["meta"]["run_id"] == run.meta.run_id
    assert doc["units"] == run.units


def _expected_stamps(run: Run) -> np.ndarray:
    t = run.data["t"].to_numpy()
    return run.meta.start_time_ns + np.rint(t * 1e9).astype(np.int64)


def test_si_mcap_decodes_in_mcap_ros2(run: Run, tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = export_run(run, "mcap", tmp_path / "run.mcap")
    got: dict[str, list[float]] = {}
    stamps: dict[str, list[int]] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        units = {c.topic: c.metadata["unit"] for c in summary.channels.values()}
        assert {s.name for s in summary.schemas.values()} == {SAMPLE_TYPE}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            got.setdefault(channel.topic, []).append(getattr(decoded, VALUE_FIELD))
            st = decoded.header.stamp
            stamps.setdefault(channel.topic, []).append(st.sec * 10**9 + st.nanosec)
            assert message.log_time == stamps[channel.topic][-1]
    assert set(got) == {topic_for(n) for n in _names(run)}
    want_t = _expected_stamps(run)
    for name in _names(run):
        topic = topic_for(name)
        assert units[topic] == run.units[name]
        _assert_same(np.array(got[topic]), run.data[name].to_numpy(), name)
        np.testing.assert_array_equal(stamps[topic], want_t)


def test_si_mcap_decodes_in_rosbags(run: Run, tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    path = export_run(run, "mcap", tmp_path / "run.mcap")
    got: dict[str, list[float]] = {}
    with AnyReader([path]) as reader:
        assert {c.msgtype for c in reader.connections} == {SAMPLE_TYPE}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got.setdefault(conn.topic, []).append(msg.value)
    for name in _names(run):
        _assert_same(np.array(got[topic_for(name)]), run.data[name].to_numpy(), name)


def _mcap_topics(path: Path) -> set[str]:
    from mcap.reader import make_reader

    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    return {c.topic for c in summary.channels.values()}


def test_layouts_reference_only_topics_the_exporter_writes(run: Run, tmp_path: Path) -> None:
    topics = _mcap_topics(export_run(run, "mcap", tmp_path / "run.mcap"))
    curves = [c.get("name", "") for c in ET.parse(LAYOUTS / "plotjuggler.xml").iter("curve")]
    assert len(curves) >= 13  # body_acc, pitch, roll, 4 corners, 4 deflections, 4 pressures
    for curve in curves:
        topic, _, field = curve.rpartition("/")
        assert topic in topics, curve
        assert field == VALUE_FIELD, curve
    panels = json.loads((LAYOUTS / "foxglove.json").read_text())["configById"]
    paths = [p["value"] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]]
    assert sorted(paths) == sorted(c.replace("/value", ".value") for c in curves)
    for value in paths:
        topic, _, field = value.partition(".")
        assert topic in topics, value
        assert field == VALUE_FIELD, value
    wanted = {"body_acc", "pitch", "roll"} | {
        f"{k}_{c}" for k in ("corner_acc", "defl", "pressure") for c in ("fl", "fr", "rl", "rr")
    }
    assert {topic_for(n) for n in wanted} <= {c.rpartition("/")[0] for c in curves}


def test_store_selection_and_file_names(store: RunStore, tmp_path: Path) -> None:
    files = export_store(store, "parquet", tmp_path / "passive", controller="passive")
    assert [f.name for f in files] == ["test_passive_00.parquet", "test_passive_01.parquet"]
    for f in files:
        rid = json.loads(pq.read_schema(f).metadata[b"fieldkit.meta"])["run_id"]
        assert run_file_name(rid, "parquet") == f.name
    every = export_store(store, "csv", tmp_path / "all")
    assert len(every) == len(store.runs()) == 3
    with pytest.raises(ParameterError, match="holds controllers: bp-ts, passive"):
        select_runs(store, controller="lqr")
    with pytest.raises(ParameterError, match="test/passive/00"):
        select_runs(store, run_id="test/passive/99")


def test_cli_formats_are_the_exporters() -> None:
    assert tuple(FORMATS) == EXPORT_FORMATS


def test_cli_export_exit_statuses(
    store: RunStore, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def export(*args: str) -> int:
        return main(["export", str(store.root), *args])

    one = tmp_path / "one.tdms"
    assert export("--run", "test/bp-ts/00", "--format", "tdms", "--out", str(one)) == 0
    assert one.is_file()
    out = tmp_path / "ctl"
    assert export("--controller", "bp-ts", "--format", "mf4", "--out", str(out)) == 0
    assert [p.name for p in out.iterdir()] == ["test_bp-ts_00.mf4"]
    capsys.readouterr()
    assert export("--run", "nope", "--format", "csv", "--out", str(one)) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "test/passive/01" in err
    assert export("--controller", "lqr", "--format", "csv", "--out", str(out)) == 2
    assert "bp-ts, passive" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    bad = blocker / "run.csv"
    assert export("--run", "test/bp-ts/00", "--format", "csv", "--out", str(bad)) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert str(bad) in err
    assert main(["export", str(tmp_path / "none"), "--format", "csv", "--out", str(out)]) == 2


def test_a_failed_write_leaves_no_file_and_keeps_the_old_one(
    run: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from fieldkit.export import ExportError

    clash = Run(meta=run.meta, data=run.data.assign(**{"a b": 1.0, "a_b": 2.0}), units={})
    with pytest.raises(ExportError, match="both map to topic /fieldkit/a_b"):
        export_run(clash, "mcap", tmp_path / "clash.mcap")
    target = export_run(run, "csv", tmp_path / "run.csv")
    before = target.read_bytes()

    def half_then_fail(self: pd.DataFrame, path: Path, **_: object) -> None:
        Path(path).write_text("t [s]\n0.0\n")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", half_then_fail)
    with pytest.raises(OSError, match="No space"):
        export_run(run, "csv", target)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
