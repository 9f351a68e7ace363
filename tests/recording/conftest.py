"""Shared fixtures: small recordings built in memory (the files are written in tmp_path)."""

from __future__ import annotations

import pytest

from fieldkit.recording import Recording
from tests.recording.example import example_recording


@pytest.fixture(scope="session")
def small_rec() -> Recording:
    """Two seconds of every topic of the recording contract."""
    return example_recording(2.0, seed=3)
