"""Long CLI work shows progress on a terminal (stderr a TTY) and nothing without one."""

from __future__ import annotations

import dataclasses
import fcntl
import os
import pty
import select
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

from fieldkit.campaign import default_plan
from fieldkit.campaign.plan import write_plan

SAMPLE = Path(__file__).resolve().parents[2] / "recordings" / "sample"


def tiny_plan(path: Path) -> Path:
    """Three controllers x 1 s runs, no faults."""
    p = default_plan()
    runs = dataclasses.replace(p.runs, duration_s=1.0, lead_in_s=0.5)
    write_plan(dataclasses.replace(p, runs=runs, faults=()), path)
    return path


def on_a_terminal(
    args: list[str], cwd: Path, *, until: str | None = None, timeout_s: float = 300.0
) -> tuple[int | None, str, str]:
    """Run ``python -m fieldkit ARGS`` with stderr on a pseudo-terminal (stdout a pipe);
    returns (exit status, stdout, what the terminal showed). With ``until``, the child is
    stopped once the terminal shows that text (exit status None)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # 24 x 120
    env = {**os.environ, "TERM": "xterm"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "fieldkit", *args],
        cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave, env=env,
    )  # fmt: skip
    os.close(slave)
    shown = b""
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # EIO: the child closed the terminal
                    break
                if not chunk:
                    break
                shown += chunk
                if until is not None and until.encode() in shown:
                    proc.kill()
                    proc.wait()
                    return None, "", shown.decode(errors="replace")
            elif proc.poll() is not None:
                break
        else:
            proc.kill()
            raise AssertionError(f"fieldkit {args} did not finish in {timeout_s} s: {shown!r}")
        out = proc.communicate(timeout=60)[0].decode(errors="replace")
    finally:
        os.close(master)
    return proc.returncode, out, shown.decode(errors="replace")


def test_campaign_simulate_shows_progress_on_a_terminal(tmp_path: Path) -> None:
    plan = tiny_plan(tmp_path / "tiny.toml")
    code, out, shown = on_a_terminal(
        ["campaign", "simulate", "--out", "c", "--runs", "1", "--plan", str(plan)], tmp_path
    )
    assert code == 0, shown
    assert "simulate:" in shown, shown
    assert "3/3" in shown, shown
    assert "paper-field/" in shown  # the run that finished last
    assert "campaign 'paper-field'" in out
    assert "simulate:" not in out


def test_campaign_simulate_is_quiet_without_a_terminal(tmp_path: Path) -> None:
    plan = tiny_plan(tmp_path / "tiny.toml")
    res = subprocess.run(
        [sys.executable, "-m", "fieldkit", "campaign", "simulate", "--out", "c", "--runs", "1",
         "--plan", str(plan), "--workers", "1"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""


@pytest.fixture(scope="module")
def sample_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The committed sample, ingested."""
    from fieldkit.ingest import ingest_directory
    from fieldkit.store import RunStore

    root = tmp_path_factory.mktemp("progress") / "store"
    ingest_directory(SAMPLE, RunStore(root), workers=1, progress=False)
    return root


def test_report_shows_progress_on_a_terminal(sample_store: Path, tmp_path: Path) -> None:
    # stopped once the bar has moved past its first stage: the rest is the same bar
    code, _, shown = on_a_terminal(
        ["report", str(sample_store), "--out", "r"], tmp_path, until="field analysis"
    )
    assert code is None, shown
    assert "report:" in shown, shown
    assert "/9" in shown, shown


def test_report_is_quiet_without_a_terminal(sample_store: Path, tmp_path: Path) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "fieldkit", "report", str(sample_store), "--out", "r"],
        cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "report:" not in res.stderr, res.stderr
    assert "\r" not in res.stderr, res.stderr
    assert "wrote " in res.stdout
