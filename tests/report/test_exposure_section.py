"""The report's operator-exposure section on the in-memory test campaign."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from fieldkit.analysis.exposure import (
    DEFAULT_SEAT_SOURCE,
    EXPOSURE_ACTION_VALUE_MPS2,
    EXPOSURE_LIMIT_VALUE_MPS2,
    exposure_by_controller,
)
from fieldkit.analysis.field import FieldResults, FieldSettings, analyse_field
from fieldkit.analysis.selection import select_best_runs
from fieldkit.core.run import SEAT_POSITION_KEY, SEAT_POSITION_SOURCE_KEY, Run
from fieldkit.report.exposure import TITLE, exposure_section
from fieldkit.report.html import Section
from tests.analysis.selection_helpers import synthetic_runs


@pytest.fixture(scope="module")
def campaign() -> tuple[list[Run], FieldResults]:
    runs = synthetic_runs(n_per_controller=4)
    field = analyse_field(runs, select_best_runs(runs), settings=FieldSettings(n_resamples=999))
    return runs, field


@pytest.fixture(scope="module")
def section(campaign: tuple[list[Run], FieldResults]) -> Section:
    runs, field = campaign
    sec = exposure_section(runs, field)
    assert sec is not None
    return sec


def test_section_layout(section: Section, campaign: tuple[list[Run], FieldResults]) -> None:
    _, field = campaign
    assert (section.key, section.title) == ("exposure", TITLE)
    per_ctrl, per_run = section.tables
    assert (per_ctrl.name, per_run.name) == ("exposure", "exposure_runs")
    labels = [field.label(c) for c in field.controllers]
    assert list(per_ctrl.frame["controller"]) == labels
    for col in ("a_w_x", "k_x", "k_a_w_z", "a_v_comfort", "comfort_reaction", "a8"):
        assert col in per_ctrl.frame.columns
    for col in ("a8_ci_low", "a8_ci_high", "hours_to_eav", "hours_to_elv", "dominant_axis"):
        assert col in per_ctrl.frame.columns
    # per run: every valid run once, linked to its panel, summarised per controller in the PDF
    assert per_run.run_column == "run_id"
    assert sorted(per_run.frame["run_id"]) == sorted(field.runs["run_id"])
    assert per_run.print_frame is not None
    assert list(per_run.print_frame["controller"]) == labels
    assert per_run.print_frame["n_runs"].sum() == len(per_run.frame)
    assert "exposure_runs.csv" in per_run.print_note
    # one bullet per controller, each naming A(8) and both hours
    assert len(section.bullets) == len(labels)
    assert all("A(8) =" in b and "limit value after" in b for b in section.bullets)


def test_paragraphs_state_position_source_day_and_signal(section: Section) -> None:
    text = " ".join(section.paragraphs)
    assert "[1.8, 0.0, 1.0] m" in text
    assert DEFAULT_SEAT_SOURCE in text
    assert "assumed, not measured" in text
    assert "working day of 8 h" in text
    assert "rigid-body estimate in 11 runs" in text
    assert "pitch, roll, pitch_rate, roll_rate not held by the runs" in text
    for clause in ("§7.2.3", "§8.2.3", "§6.5", "Annex C.2.3", "2002/44/EC", "Art. 3(2)"):
        assert clause in text


def test_tables_hold_the_analysis_values(
    section: Section, campaign: tuple[list[Run], FieldResults]
) -> None:
    runs, field = campaign
    valid = [r for r in runs if r.meta.run_id in set(field.runs["run_id"])]
    res = exposure_by_controller(valid, controllers=field.controllers, n_resamples=999)
    frame = section.tables[0].frame
    np.testing.assert_allclose(frame["a8"], res.controllers["a8"], rtol=1e-12)
    np.testing.assert_allclose(frame["a8_ci_low"], res.controllers["a8_ci_low"], rtol=1e-12)
    # hours to the values are the closed form of the mean A(8) for the 8 h day
    np.testing.assert_allclose(
        frame["hours_to_elv"], 8.0 * (EXPOSURE_LIMIT_VALUE_MPS2 / frame["a8"]) ** 2, rtol=1e-12
    )


def test_figure_png_and_chart(section: Section) -> None:
    (fig,) = section.figures
    assert fig.name == "exposure_a8"
    assert fig.png.startswith(b"\x89PNG")
    assert fig.chart is not None
    bar, *lines = fig.chart["data"]
    assert bar["type"] == "bar"
    assert len(bar["y"]) == 3
    assert len(bar["error_y"]["array"]) == 3
    assert [ln["y"][0] for ln in lines] == [EXPOSURE_ACTION_VALUE_MPS2, EXPOSURE_LIMIT_VALUE_MPS2]
    assert fig.chart["layout"]["legend"]["yanchor"] == "bottom"  # above the plot area
    json.dumps(fig.chart, default=lambda a: np.asarray(a).tolist())


def test_seat_from_metadata_and_a_recorded_axis(
    campaign: tuple[list[Run], FieldResults],
) -> None:
    runs, field = campaign
    moved = []
    for r in runs:
        extra = {**r.meta.extra, SEAT_POSITION_KEY: [1.5, 0.4, 0.9]}
        extra[SEAT_POSITION_SOURCE_KEY] = "campaign plan campaign.toml [seat]"
        data = r.data.copy()
        if r.meta.controller == "passive":
            data["seat_acc_z"] = 1.1 * data["body_acc"]
        moved.append(Run(dataclasses.replace(r.meta, extra=extra), data, dict(r.units)))
    sec = exposure_section(moved, field, working_day_h=6.0)
    assert sec is not None
    text = " ".join(sec.paragraphs)
    assert "[1.5, 0.4, 0.9] m" in text
    assert "campaign plan campaign.toml [seat]" in text
    assert "assumed, not measured" not in text
    assert "recorded (z), rigid-body estimate (other axes) in 3 runs" in text
    assert "working day of 6 h" in text


def test_no_valid_run_gives_no_section(campaign: tuple[list[Run], FieldResults]) -> None:
    runs, field = campaign
    empty = dataclasses.replace(field, runs=field.runs.iloc[0:0])
    assert exposure_section(runs, empty) is None
