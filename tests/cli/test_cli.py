"""The CLI contract: help on every subcommand, version, errors as one line."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from fieldkit import __version__
from fieldkit.cli import build_parser, main


def _subcommands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sorted(sub.choices)  # type: ignore[arg-type]


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"fieldkit {__version__}"


@pytest.mark.parametrize("command", _subcommands())
def test_every_subcommand_has_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: fieldkit")
    assert command in out


def test_no_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2
    assert "required" in capsys.readouterr().err


def test_console_script_entry_point_runs() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "fieldkit", "--version"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert __version__ in done.stdout


def _parsers() -> list[argparse.ArgumentParser]:
    from fieldkit.cli import _all_parsers

    return list(_all_parsers(build_parser()))


@pytest.mark.parametrize("parser", _parsers(), ids=lambda p: p.prog)
def test_every_help_states_each_default_and_the_exit_statuses(
    parser: argparse.ArgumentParser,
) -> None:
    text = parser.format_help()
    assert "exit status: 0 everything done; 1 a run-time error" in " ".join(text.split())
    formatter = parser._get_formatter()
    for action in parser._actions:
        skip = (argparse._HelpAction, argparse._VersionAction, argparse._StoreTrueAction)
        if not action.option_strings or action.required or isinstance(action, skip):
            continue
        shown = str(formatter._get_help_string(action))
        assert "default" in shown, f"{parser.prog} {action.option_strings[0]}: {shown!r}"
