"""Fixtures of the report tests: one report built for the whole session."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.report.report_helpers import Built, build_test_report


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> Built:
    """The report of :func:`~tests.report.report_helpers.report_campaign`, built once."""
    return build_test_report(Path(tmp_path_factory.mktemp("report")))
