"""campaign.toml: the default plan, round trip, and every validation error naming file and key."""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import pytest

from fieldkit.campaign.plan import (
    CampaignPlan,
    FaultPlan,
    default_plan,
    default_plan_path,
    load_plan,
    plan_to_toml,
    write_plan,
)
from fieldkit.core.errors import ParameterError


def test_default_plan_is_the_papers_field_trial() -> None:
    plan = default_plan()
    assert plan.runs.controllers == ("passive", "bp-ts", "afsa-bp-ts")
    assert plan.runs.runs_per_controller == 20
    assert plan.runs.duration_s == 50.0
    assert plan.runs.rest_s == 60.0
    assert plan.speed.target_kmh == 15.0
    assert plan.target_speed_mps == pytest.approx(15.0 / 3.6, rel=1e-12)
    assert plan.sprayer.actuator == "valve"
    assert plan.sprayer.sensors == "table5"
    assert plan.recording.format == "mcap"
    assert {f.kind for f in plan.faults} == {"dropout", "wrong_speed", "truncated"}
    # the file states the actuator and names the calibration command
    text = default_plan_path().read_text()
    assert 'actuator = "valve"' in text
    assert "fieldkit campaign calibrate" in text


def test_write_then_load_gives_the_same_plan(tmp_path: Path) -> None:
    plan = default_plan()
    path = write_plan(plan, tmp_path / "campaign.toml", header="test\nplan")
    again = load_plan(path)
    assert again == plan
    assert again.source == str(path)
    assert path.read_text().startswith("# test\n# plan\n")
    # and the text is stable (same plan, same bytes)
    assert plan_to_toml(again) == plan_to_toml(plan)


def test_with_runs_drops_faults_of_dropped_runs() -> None:
    plan = default_plan().with_runs(10)
    assert plan.runs.runs_per_controller == 10
    assert all(f.run < 10 for f in plan.faults)
    assert {f.kind for f in plan.faults} == {"dropout"}  # passive run 7 stays


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[section]\nlenght_m = 300.0\n",
            r"\[section\] has unknown key 'lenght_m' \(did you mean 'length_m'\?\); valid keys",
        ),
        (
            "[sektion]\n",
            r"table \[sektion\] is unknown \(did you mean 'section'\?\); valid tables",
        ),
        (
            '[runs]\ncontrollers = ["passive", "skyhok"]\n',
            r"\[runs\] controllers = 'skyhok' is unknown; valid: .*afsa-bp-ts",
        ),
        ('[runs]\nduration_s = "50"\n', r"\[runs\] duration_s must be a number, got '50'"),
        ("[runs]\nruns_per_controller = 2.5\n", r"\[runs\] runs_per_controller must be an integer"),
        ('[sprayer]\nactuator = "hydraulic"\n', r"\[sprayer\] actuator = 'hydraulic' is unknown"),
        ('[sprayer]\npreset = "nope"\n', r"\[sprayer\] preset = 'nope' is unknown"),
        ("[speed]\ntarget_kmh = -15.0\n", r"\[speed\] target_kmh = -15.0 must be > 0"),
        ("[section]\nlength_m = 100.0\n", r"\[section\] length_m = 100 m is too short"),
        ("[section.corrugation]\nleft_right_correlation = 1.5\n", r"must be in \[-1, 1\]"),
        ('[campaign]\norder = "random"\n', r"\[campaign\] order = 'random' is unknown"),
        ("[campaign]\nstart_time = 2024-06-15T09:00:00\n", r"must be an offset date-time"),
        (
            '[[faults]]\ncontroller = "passive"\nrun = 25\nkind = "dropout"\n',
            r"\[\[faults\]\] #0 \(dropout on passive run 25\) run = 25 is outside 0..19",
        ),
        (
            '[[faults]]\ncontroller = "lqr"\nrun = 1\nkind = "dropout"\n',
            r"controller = 'lqr' is not in \[runs\] controllers",
        ),
        (
            '[[faults]]\ncontroller = "passive"\nrun = 1\nkind = "wrong_speed"\nspeed_kmh = 15.5\n',
            r"speed_kmh = 15.5 km/h is inside the speed band",
        ),
        ('[[faults]]\ncontroller = "passive"\nkind = "dropout"\n', r"missing required key 'run'"),
        (
            '[[faults]]\ncontroller = "passive"\nrun = 1\nkind = "fire"\n',
            r"kind = 'fire' is unknown; valid: dropout, wrong_speed, truncated",
        ),
        ("[recording]\ncommand_rate_hz = 300.0\n", r"command_rate_hz = 300 Hz must divide"),
    ],
)
def test_invalid_plans_name_file_table_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ParameterError, match=re.escape(str(path)) + ": .*" + message):
        load_plan(path)


def test_not_toml_and_missing_file_name_the_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "[runs\n")
    with pytest.raises(ParameterError, match=re.escape(str(path)) + ": not valid TOML"):
        load_plan(path)
    missing = tmp_path / "nope.toml"
    with pytest.raises(ParameterError, match=re.escape(str(missing)) + ": cannot be read"):
        load_plan(missing)


def test_partial_file_takes_defaults(tmp_path: Path) -> None:
    plan = load_plan(
        _write(tmp_path, '[runs]\ncontrollers = ["passive"]\nruns_per_controller = 3\n')
    )
    assert plan.runs.controllers == ("passive",)
    assert plan.runs.runs_per_controller == 3
    assert plan.section == dataclasses.replace(CampaignPlan().section)
    assert plan.faults == ()


def test_fault_lookup() -> None:
    plan = default_plan()
    (f,) = plan.faults_of("bp-ts", 12)
    assert f == FaultPlan(controller="bp-ts", run=12, kind="wrong_speed", speed_kmh=12.0)
    assert plan.faults_of("bp-ts", 11) == ()


# --- hostile and faulty plans (issue 11, item 7) -----------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[runs]\nrun_per_controller = 2\n",
            (
                r"\[runs\] has unknown key 'run_per_controller' \(did you mean "
                r"'runs_per_controller'\?\); valid keys: controllers, "
            ),
        ),
        (
            '[[faults]]\ncontroler = "passive"\nrun = 1\nkind = "dropout"\n',
            r"\[faults\[0\]\] has unknown key 'controler' \(did you mean 'controller'\?\)",
        ),
        (
            "[section.corrugation]\nrms = 0.01\n",
            r"\[section\.corrugation\] has unknown key 'rms' \(did you mean 'rms_m'\?\)",
        ),
        ("[speeds]\n", r"table \[speeds\] is unknown \(did you mean 'speed'\?\)"),
        ("[xyz]\n", r"table \[xyz\] is unknown; valid tables"),
        ('[runs]\ncontrollers = "passive"\n', r"\[runs\] controllers must be a list of strings"),
        ("runs = 3\n", r"\[runs\] must be a table, got 3"),
        ("faults = 3\n", r"\[\[faults\]\] must be an array of tables"),
        ("[campaign]\nseed = true\n", r"\[campaign\] seed must be an integer, got True"),
        ("[section]\nlength_m = inf\n", r"\[section\] length_m must be finite, got inf"),
        ("[campaign]\nname = 7\n", r"\[campaign\] name must be a string, got 7"),
        (f"[campaign]\nseed = {2**70}\n", r"\[campaign\] seed = .* must be <="),
        (f"a = {'[' * 5000}{']' * 5000}\n", r"not valid TOML: nested too deeply"),
    ],
)
def test_hostile_plans_are_refused_by_key(tmp_path: Path, text: str, message: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ParameterError, match=re.escape(str(path)) + ": .*" + message):
        load_plan(path)


def test_plan_must_be_a_small_regular_file(tmp_path: Path) -> None:
    fifo = tmp_path / "campaign.toml"
    os.mkfifo(fifo)
    with pytest.raises(ParameterError, match=r"campaign\.toml: is not a regular file \(a FIFO\)"):
        load_plan(fifo)
    big = tmp_path / "big.toml"
    with big.open("wb") as fh:
        fh.truncate(2 * 1024**2)
    with pytest.raises(ParameterError, match=r"big\.toml: is 2097152 bytes, more than the"):
        load_plan(big)
    with pytest.raises(ParameterError, match=r"campaign plan /dev/zero: is not a regular file"):
        load_plan("/dev/zero")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[runs]\nrun_per_controller = 2\n", r"did you mean 'runs_per_controller'\?"),
        (None, r"is not a regular file \(a FIFO\)"),
    ],
    ids=["misspelt-key", "fifo"],
)
def test_cli_campaign_simulate_refuses_a_bad_plan(
    tmp_path: Path, text: str | None, message: str
) -> None:
    from tests.hostile import fieldkit_capped

    plan = tmp_path / "campaign.toml"
    if text is None:
        os.mkfifo(plan)
    else:
        plan.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    res = fieldkit_capped(
        "campaign", "simulate", "--plan", plan, "--out", out, "--runs", "1", timeout_s=120
    )
    res.assert_clean_failure()
    assert res.returncode != 0
    assert re.search(message, res.stderr), res.stderr
    assert str(plan) in res.stderr
