"""The CLI's shared option contracts: the executor options of every command that takes
them, and ``fieldkit train``'s rebuild modes (validated before any work: no rebuild runs
here)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fieldkit.cli import build_parser, main
from fieldkit.sim.tuning.linear import build_command

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "recordings" / "sample"


def _usage_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``fieldkit ARGV``; assert exit status 2 and one line on stderr, return it."""
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own checks
        status = int(exc.code or 0)
    assert status == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("fieldkit")
    assert "Traceback" not in err
    return lines[0]


def _executor_commands(tmp_path: Path) -> list[list[str]]:
    return [
        ["ingest", str(SAMPLE), "--store", str(tmp_path / "s")],
        ["campaign", "simulate", "--out", str(tmp_path / "c"), "--runs", "1"],
        ["report", str(SAMPLE), "--out", str(tmp_path / "r")],
    ]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--workers", "0"], "argument --workers: '0' must be > 0"),
        (["--workers", "two"], "argument --workers: 'two' is not a number"),
        (["--cluster", "local:0"], "argument --cluster: 'local:0': expected local:N"),
        (["--cluster", "remote:2"], "argument --cluster: 'remote:2': expected local:N"),
        (["--scheduler", "10.0.0.5:8786"], "argument --scheduler: '10.0.0.5:8786': expected"),
        (["--scheduler", "tcp://h:1", "--cluster", "local:2"], "not allowed with argument"),
        (["--workers", "3", "--cluster", "local:2"], "--workers 3 contradicts --cluster"),
    ],
)
def test_every_command_validates_its_executor_options_alike(
    extra: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for argv in _executor_commands(tmp_path):
        line = _usage_error([*argv, *extra], capsys)
        assert needle in line, line
    assert not (tmp_path / "c").exists()  # refused before any work


def test_demo_takes_workers_only(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    line = _usage_error(["demo", "--root", str(tmp_path), "--cluster", "local:2"], capsys)
    assert "unrecognized arguments: --cluster local:2" in line
    assert "must be > 0" in _usage_error(
        ["demo", "--root", str(tmp_path), "--workers", "0"], capsys
    )


def test_train_help_names_the_rebuild_modes_and_their_defaults(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["train", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for needle in (
        "--build-defaults",
        "--linear",
        "--max-evals N",
        "training method (default: afsa-bp)",
        "training seed (default: 0)",
        "(default: valve; with --linear: both)",
        "(default: 200)",
        "fieldkit/data/controllers/linear_gains.json",
    ):
        assert needle in text, needle


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["train"], "--out MODEL.json is required to train one model"),
        (["train", "--build-defaults", "--linear"], "not allowed with argument"),
        (["train", "--linear", "--max-evals", "0"], "argument --max-evals: '0' must be > 0"),
        (["train", "--linear", "--actuator", "hydraulic"], "invalid choice: 'hydraulic'"),
        (["train", "--build-defaults", "--actuator", "x"], "invalid choice: 'x'"),
        (["train", "--linear", "--seed", "1"], "train --linear: --seed does not apply"),
        (["train", "--linear", "--method", "bp"], "train --linear: --method does not apply"),
        (["train", "--build-defaults", "--method", "bp"], "--method does not apply"),
        (["train", "--build-defaults", "--max-evals", "5"], "--max-evals does not apply"),
        (["train", "--max-evals", "5", "--out", "m.json"], "train: --max-evals does not apply"),
    ],
)
def test_train_refuses_a_bad_mode_or_value_before_any_work(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    argv = [a if a != "m.json" else str(tmp_path / "m.json") for a in argv]
    assert needle in _usage_error(argv, capsys)
    assert not (tmp_path / "m.json").exists()


def test_train_out_with_a_rebuild_mode_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    for mode in ("--build-defaults", "--linear"):
        line = _usage_error(["train", mode, "--out", str(tmp_path / "m.json")], capsys)
        assert f"train {mode}: --out does not apply" in line


@pytest.mark.parametrize(
    ("actuators", "max_evals", "expected"),
    [
        (("ideal", "valve"), 200, "fieldkit train --linear --max-evals 200"),
        (("valve", "ideal"), 200, "fieldkit train --linear --max-evals 200"),
        (("valve",), 50, "fieldkit train --linear --actuator valve --max-evals 50"),
    ],
)
def test_linear_gains_provenance_is_the_command_that_rebuilds_them(
    actuators: tuple[str, ...], max_evals: int, expected: str
) -> None:
    command = build_command(actuators, max_evals)
    assert command == expected
    args = build_parser().parse_args(command.split()[1:])
    assert args.command == "train"
    assert args.linear
    assert args.max_evals == max_evals
    assert (args.actuator,) == actuators if len(actuators) == 1 else args.actuator is None


@pytest.mark.parametrize("value", ["0", "2,x", "", "2.5", "-1,3"])
def test_calibrate_refuses_bad_harmonics_before_any_work(
    value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """``fieldkit campaign calibrate --harmonics`` takes whole numbers >= 1 only; anything
    else is a usage error naming the value, before a single run is simulated."""
    line = _usage_error(["campaign", "calibrate", f"--harmonics={value}"], capsys)
    assert "--harmonics" in line
    assert repr(value) in line
