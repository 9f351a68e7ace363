"""The paper's figures: content (labels with units, lines, legends) and byte-stable files."""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from fieldkit.analysis.spectra import welch_psd
from fieldkit.control.tracking import tracking_index
from fieldkit.core.errors import ParameterError, ReportError
from fieldkit.core.units import axis_label, pretty_unit
from fieldkit.report.figures import (
    attenuation_bars,
    field_comparison,
    observer_tracking,
    psd_comparison,
    training_curves,
)
from fieldkit.report.style import CONTROLLER_STYLES, controller_style, savefig

mpl.use("Agg")

FS = 200.0


def _run(seed: int, scale: float, f0: float) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 50.0, 1.0 / FS)
    return pd.DataFrame(
        {
            "t": t,
            "body_acc": scale * (np.sin(2 * np.pi * f0 * t) + 0.2 * rng.standard_normal(t.size)),
            "pitch_acc": 0.5 * scale * np.sin(2 * np.pi * 2.0 * t),
            "roll_acc": 0.2 * scale * np.sin(2 * np.pi * 0.7 * t),
        }
    )


@pytest.fixture(scope="module")
def runs() -> dict[str, pd.DataFrame]:
    return {
        "passive": _run(0, 1.8, 2.0),
        "afsa-bp-ts": _run(1, 1.5, 0.8),
        "bp-ts": _run(2, 1.65, 0.9),
    }


def _legend_texts(ax: object) -> list[str]:
    leg = ax.get_legend()  # type: ignore[attr-defined]
    return [t.get_text() for t in leg.get_texts()]


def test_units_and_labels() -> None:
    assert pretty_unit("(m/s^2)^2/Hz") == "(m/s²)²/Hz"
    assert axis_label("Roll angle acceleration", "rad/s^2") == "Roll angle acceleration [rad/s²]"
    assert axis_label("Iteration", "") == "Iteration [-]"
    assert controller_style("afsa-bp-ts").label == "AFSA-BP&T-S"
    colours = [s.color for s in CONTROLLER_STYLES.values()]
    assert len(set(colours)) == len(colours)  # one colour per controller
    assert controller_style("my-ctrl") == controller_style("my-ctrl")  # stable fallback


def test_field_comparison_is_fig14(runs: dict[str, pd.DataFrame]) -> None:
    fig = field_comparison(runs)
    assert isinstance(fig, Figure)
    axes = fig.axes
    assert len(axes) == 6  # 3 channels x 2 controllers: panels (a)-(f)
    assert [ax.get_title(loc="left") for ax in axes] == [f"({c})" for c in "abcdef"]
    assert axes[0].get_ylabel() == "Sprung mass acceleration [m/s²]"
    assert axes[2].get_ylabel() == "Pitch angle acceleration [rad/s²]"
    assert axes[5].get_xlabel() == "Time [s]"
    for ax in axes:
        assert len(ax.get_lines()) == 2
    # Legends carry the RMS of each curve: left column AFSA-BP, right column BP (as Fig. 14).
    rms_passive = float(np.sqrt(np.mean(runs["passive"]["body_acc"] ** 2)))
    left, right = _legend_texts(axes[0]), _legend_texts(axes[1])
    assert left[0] == f"Passive (RMS {rms_passive:.3g})"
    assert left[1].startswith("AFSA-BP&T-S (RMS ")
    assert right[1].startswith("BP&T-S (RMS ")


def test_field_comparison_errors(runs: dict[str, pd.DataFrame]) -> None:
    with pytest.raises(ReportError, match="no run for the baseline 'passive'"):
        field_comparison({"bp-ts": runs["bp-ts"]})
    with pytest.raises(ReportError, match=r"the 'bp-ts' run lacks column\(s\) \['roll_acc'\]"):
        field_comparison(
            {"passive": runs["passive"], "bp-ts": runs["bp-ts"].drop(columns="roll_acc")}
        )


def test_psd_comparison_states_welch_parameters(runs: dict[str, pd.DataFrame]) -> None:
    spectra = {
        ch: {k: welch_psd(df[ch], FS, channel=ch, unit="m/s^2") for k, df in runs.items()}
        for ch in ("body_acc", "pitch_acc", "roll_acc")
    }
    fig = psd_comparison(spectra)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 3
    ax = visible[0]
    assert ax.get_xlabel() == "Frequency [Hz]"
    assert ax.get_ylabel() == "PSD [(m/s²)²/Hz]"
    assert ax.get_title() == "Sprung mass acceleration"
    assert len(ax.get_lines()) == 3
    legend = _legend_texts(ax)
    assert legend[0] == "Passive (peak 2.00 Hz)"
    assert legend[1] == "AFSA-BP&T-S (peak 0.80 Hz)"
    footer = " ".join(t.get_text() for t in fig.texts)
    assert "hann window" in footer
    assert "2000 samples (10 s)" in footer
    assert "50 % overlap" in footer


def test_attenuation_bars_are_fig11() -> None:
    ours = pd.DataFrame(
        {"bp-ts": [20.1, 6.0, 41.0], "afsa-bp-ts": [22.0, 9.5, 50.0]},
        index=["Sprung mass", "Pitch", "Roll"],
    )
    paper = pd.DataFrame(
        {"bp-ts": [20.0, 5.5, 40.6], "afsa-bp-ts": [22.4, 10.0, 50.4]},
        index=["Sprung mass", "Pitch", "Roll"],
    )
    fig = attenuation_bars(ours, reference_pct=paper)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "Attenuation rate [%]"
    assert len(ax.patches) == 6
    heights = sorted(round(p.get_height(), 6) for p in ax.patches)
    assert heights == sorted(ours.to_numpy().ravel().round(6).tolist())
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["BP&T-S", "AFSA-BP&T-S", "paper"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["Sprung mass", "Pitch", "Roll"]
    labels = {t.get_text() for t in ax.texts}
    assert {"22.0", "9.5", "50.0"} <= labels


def test_training_curves_are_fig8() -> None:
    rng = np.random.default_rng(0)
    it = np.arange(1, 101)
    curves = {
        m: final + 30.0 * np.exp(-it / 20.0) + rng.normal(0, 0.5, size=(8, it.size))
        for m, final in (("AFSA", 18.1), ("BP", 10.3), ("PSO-BP", 8.5), ("AFSA-BP", 3.9))
    }
    fig = training_curves(curves, reference_final_pct={"AFSA-BP": 3.9})
    ax = fig.axes[0]
    assert ax.get_xlabel() == "Iteration [-]"
    assert ax.get_ylabel() == "Training error rate [%]"
    assert len(ax.collections) == 4  # one spread band per method
    legend = _legend_texts(ax)
    assert len(legend) == 4
    med = np.median(curves["AFSA-BP"], axis=0)[-1]
    assert legend[3] == f"AFSA-BP (final {med:.1f} %, 8 seeds)"
    assert "25-75 percentile" in ax.get_title()


def test_observer_tracking_is_fig5() -> None:
    t = np.arange(0.0, 10.0, 1.0 / FS)
    vs = 0.1 * np.sin(2 * np.pi * 1.5 * t)
    vu = 0.3 * np.sin(2 * np.pi * 8.0 * t)
    est_s, est_u = 0.8 * vs, np.roll(vu, 2)
    fig = observer_tracking(
        t,
        {"Sprung mass velocity": (vs, est_s), "Unsprung mass velocity": (vu, est_u)},
        reference_er_pct={"Sprung mass velocity": 79.22, "Unsprung mass velocity": 81.62},
    )
    a, b = fig.axes
    assert a.get_ylabel() == "Sprung mass velocity [m/s]"
    assert b.get_xlabel() == "Time [s]"
    assert len(a.get_lines()) == 2
    assert _legend_texts(a) == ["true", "Kalman estimate"]
    er = tracking_index(vs, est_s)
    assert er == pytest.approx(80.0, rel=1e-9)  # z' = 0.8 z gives Er = 80 % (Eq. 9)
    assert a.get_title(loc="right") == f"Er = {er:.2f} % (Eq. 9); paper 79.22 %"
    with pytest.raises(ReportError, match="has 10/2000 samples for 2000 time stamps"):
        observer_tracking(t, {"x": (np.ones(10), np.ones(t.size))})


def test_savefig_is_byte_deterministic(tmp_path: Path, runs: dict[str, pd.DataFrame]) -> None:
    # 5 s of the runs keep the test fast; the property does not depend on the length.
    def build() -> Figure:
        return field_comparison(runs, window_s=(0.0, 5.0))

    formats = ("png", "svg", "pdf")
    first = savefig(build(), tmp_path / "a" / "fig14.png", formats=formats)
    second = savefig(build(), tmp_path / "b" / "fig14", formats=formats)
    assert [p.name for p in first] == ["fig14.png", "fig14.svg", "fig14.pdf"]
    for p, q in zip(first, second, strict=True):
        assert p.read_bytes() == q.read_bytes(), p.name
    svg = first[1].read_text()
    assert "<dc:date>" not in svg
    assert "Matplotlib v" not in svg
    assert b"Software" not in first[0].read_bytes()[:400]
    with pytest.raises(ParameterError, match="unknown figure format 'jpg'"):
        savefig(build(), tmp_path / "x", formats=("jpg",))
