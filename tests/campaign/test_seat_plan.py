"""The seat position: ``[seat] position_m`` in campaign.toml and in the channel map, checked,
and carried into every run's metadata (``Run.meta.extra``) through the recording and ingest."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from fieldkit.analysis.exposure import DEFAULT_SEAT_POSITION_M, run_seat_position
from fieldkit.campaign.plan import (
    CampaignPlan,
    SeatPlan,
    default_plan,
    default_plan_path,
    load_plan,
    plan_to_toml,
    write_plan,
)
from fieldkit.campaign.runs import plan_runs, simulate_run
from fieldkit.campaign.synth import build_recording
from fieldkit.core.errors import IngestError, ParameterError, RecordingError
from fieldkit.core.run import SEAT_POSITION_KEY, SEAT_POSITION_SOURCE_KEY
from fieldkit.ingest.pipeline import recording_to_run
from fieldkit.recording import open_recording
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.writer import write_recording
from tests.ingest.ingest_helpers import make_recording


def test_the_shipped_plan_states_the_assumed_seat() -> None:
    plan = default_plan()
    assert plan.seat.position_m == DEFAULT_SEAT_POSITION_M
    text = default_plan_path().read_text()
    assert "[seat]" in text
    assert "ASSUMED" in text


def test_seat_round_trips_and_is_optional(tmp_path: Path) -> None:
    plan = dataclasses.replace(default_plan(), seat=SeatPlan((2.0, -0.3, 1.25)))
    again = load_plan(write_plan(plan, tmp_path / "campaign.toml"))
    assert again.seat.position_m == (2.0, -0.3, 1.25)
    none = dataclasses.replace(plan, seat=SeatPlan())
    assert "[seat]" not in plan_to_toml(none)
    assert load_plan(write_plan(none, tmp_path / "c2.toml")).seat.position_m is None


@pytest.mark.parametrize(
    ("body", "what"),
    [
        ("position_m = [1.0, 2.0]", r"\[seat\] position_m must list 3 numbers, got 2"),
        ('position_m = "1, 2, 3"', r"\[seat\] position_m must be \[x, y, z\] in metres"),
        ("position_m = [1.0, nan, 0.0]", r"\[seat\] position_m\[1\] must be finite"),
        ('position_m = [1.0, "a", 0.0]', r"\[seat\] position_m\[1\] must be a number"),
        ("position_m = [1800.0, 0.0, 900.0]", r"\[seat\] position_m x = 1800 is more than 20 m"),
        ("height_m = 1.0", r"\[seat\] has unknown key 'height_m'"),
    ],
)
def test_a_bad_seat_names_the_file_and_key(tmp_path: Path, body: str, what: str) -> None:
    path = tmp_path / "campaign.toml"
    path.write_text(plan_to_toml(default_plan()).replace("position_m = [1.8, 0.0, 1.0]", body))
    with pytest.raises(ParameterError, match=f"^{path}: {what}") as info:
        load_plan(path)
    assert "\n" not in str(info.value)


def _short_plan() -> CampaignPlan:
    p = default_plan()
    return dataclasses.replace(
        p,
        runs=dataclasses.replace(
            p.runs, controllers=("passive",), runs_per_controller=1, duration_s=3.0, lead_in_s=1.0
        ),
        seat=SeatPlan((1.6, 0.35, 1.2)),
        faults=(),
        source=str(Path("trial") / "campaign.toml"),
    )


def test_campaign_seat_reaches_the_runs_metadata(tmp_path: Path) -> None:
    plan = _short_plan()
    rec, _ = build_recording(plan, simulate_run(plan, plan_runs(plan)[0]))
    path = write_recording(rec, tmp_path / "run.mcap", format="mcap")
    run = recording_to_run(open_recording(path))
    assert run.meta.extra[SEAT_POSITION_KEY] == [1.6, 0.35, 1.2]
    assert run.meta.extra[SEAT_POSITION_SOURCE_KEY] == "campaign plan campaign.toml [seat]"
    assert run_seat_position(run) == ((1.6, 0.35, 1.2), "campaign plan campaign.toml [seat]")


def test_channel_map_seat_reaches_the_runs_metadata(tmp_path: Path) -> None:
    path = write_recording(make_recording(2.0), tmp_path / "foreign.mcap", format="mcap")
    cmap = tmp_path / "map.toml"
    cmap.write_text("version = 1\n[seat]\nposition_m = [2.1, -0.45, 1.3]\n")
    run = recording_to_run(open_recording(path, channel_map=cmap))
    assert run.meta.extra[SEAT_POSITION_KEY] == [2.1, -0.45, 1.3]
    assert run.meta.extra[SEAT_POSITION_SOURCE_KEY] == "channel map map.toml [seat]"
    # without a map: no seat in the metadata, the analysis says it assumes the default
    plain = recording_to_run(open_recording(path))
    assert SEAT_POSITION_KEY not in plain.meta.extra
    assert run_seat_position(plain)[0] == DEFAULT_SEAT_POSITION_M


@pytest.mark.parametrize(
    ("body", "what"),
    [
        ("position_m = [2.1, -0.45]", r"\[seat\] position_m must list 3 numbers"),
        ("position_m = [2100, 0, 0]", r"\[seat\] position_m x = 2100 is more than 20 m"),
        ("where = 1", r"\[seat\] has unknown key 'where'"),
    ],
)
def test_a_bad_channel_map_seat_names_the_map_and_key(tmp_path: Path, body: str, what: str) -> None:
    cmap = tmp_path / "map.toml"
    cmap.write_text(f"version = 1\n[seat]\n{body}\n")
    with pytest.raises(RecordingError, match=f"^channel map {cmap}: {what}"):
        ChannelMap.load(cmap)


def test_a_bad_seat_in_a_recordings_metadata_names_the_file() -> None:
    rec = make_recording(2.0)
    bad = dataclasses.replace(rec, metadata={**rec.metadata, SEAT_POSITION_KEY: "[1, 2]"})
    with pytest.raises(IngestError, match="metadata 'seat_position_m' must list 3 numbers"):
        recording_to_run(bad)
