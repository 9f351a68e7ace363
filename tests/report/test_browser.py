"""The HTML report opens in a real browser (headless Chromium) without errors."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.report.report_helpers import Built

CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium on PATH: apt-get install -y chromium"
)
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
)


def _chromium(tmp: Path, *args: str) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    profile = tmp / "profile"
    profile.mkdir(exist_ok=True)
    return subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _console_errors(stderr: str) -> list[str]:
    bad = ("CONSOLE", "Uncaught", "net::ERR", "Failed to load resource", "Refused to")
    return [line for line in stderr.splitlines() if any(b in line for b in bad)]


def test_dom_loads_with_all_sections_and_no_console_errors(built: Built, tmp_path: Path) -> None:
    res = _chromium(tmp_path, "--dump-dom", built.paths.html.resolve().as_uri())
    assert res.returncode == 0, res.stderr[-2000:]
    dom = res.stdout
    for key in ("summary", "field", "simulation", "comfort", "quality", "provenance"):
        assert f'<section id="{key}"' in dom
    assert 'id="table6"' in dom
    assert dom.count("<img ") == 4
    assert "<script" not in dom.lower()  # the <script> metadata stayed text
    assert "&lt;script&gt;alert(" in dom
    assert _console_errors(res.stderr) == []


def test_screenshot_shows_the_report(built: Built, tmp_path: Path) -> None:
    shot = tmp_path / "shot.png"
    res = _chromium(
        tmp_path,
        f"--screenshot={shot}",
        "--window-size=1200,2400",
        "--hide-scrollbars",
        built.paths.html.resolve().as_uri(),
    )
    assert res.returncode == 0, res.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert img.shape == (2400, 1200)
    assert img.std() > 5.0  # text, tables and figures, not a blank page
    assert _console_errors(res.stderr) == []
