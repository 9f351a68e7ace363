"""The paper's figures from plain inputs: Figs. 5, 8, 9b/10b/d, 11 and 14.

Every function takes pandas / numpy inputs (and :class:`~fieldkit.analysis.spectra.Spectrum`
objects for PSDs), builds a :class:`matplotlib.figure.Figure` in the fieldkit style
(:mod:`fieldkit.report.style`) without touching pyplot's global state, and returns it. Axes
carry ``Quantity [unit]`` labels; controllers are drawn in their fixed colours and line
styles; PSD figures state their Welch parameters in the figure. Save with
:func:`fieldkit.report.style.savefig`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.container import BarContainer
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from numpy.typing import ArrayLike

from fieldkit.analysis.spectra import Spectrum
from fieldkit.control.tracking import tracking_index
from fieldkit.core.errors import ReportError
from fieldkit.core.units import axis_label
from fieldkit.report.style import (
    DOUBLE_COLUMN_IN,
    PALETTE,
    SINGLE_COLUMN_IN,
    controller_style,
    figure_style,
)


@dataclass(frozen=True)
class ChannelSpec:
    """A channel to plot: column name, axis quantity and unit."""

    column: str
    quantity: str
    unit: str


BODY_CHANNELS: tuple[ChannelSpec, ...] = (
    ChannelSpec("body_acc", "Sprung mass acceleration", "m/s^2"),
    ChannelSpec("pitch_acc", "Pitch angle acceleration", "rad/s^2"),
    ChannelSpec("roll_acc", "Roll angle acceleration", "rad/s^2"),
)
"""The three evaluation signals of Tables 3, 4 and 6 (Eq. 12), in the run store's names."""

_LETTERS = "abcdefghijklmnopqrstuvwxyz"


def _panel_letter(ax: Axes, i: int) -> None:
    ax.set_title(f"({_LETTERS[i]})", loc="left", fontweight="bold")


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def field_comparison(
    runs: Mapping[str, pd.DataFrame],
    *,
    baseline: str = "passive",
    controllers: Sequence[str] | None = None,
    channels: Sequence[ChannelSpec] = BODY_CHANNELS,
    time_column: str = "t",
    window_s: tuple[float, float] | None = None,
) -> Figure:
    """Fig. 14 (a)-(f): each controller against the baseline, one row per channel.

    Parameters
    ----------
    runs
        Controller name -> table of the run (the best-matched run) with ``time_column`` [s]
        and the channel columns.
    baseline
        Controller drawn in every panel (the passive suspension).
    controllers
        Column order (default: every key of ``runs`` but the baseline, in order; the paper's
        Fig. 14 puts ``afsa-bp-ts`` left, ``bp-ts`` right).
    channels
        Rows, by default body, pitch and roll acceleration.
    time_column
        Time column [s].
    window_s
        Optional ``(start, end)`` [s] to show.

    Legends give each curve's RMS over the plotted window, in the channel's unit.
    """
    if baseline not in runs:
        raise ReportError(
            f"Fig. 14: no run for the baseline {baseline!r}; runs given: {list(runs)}"
        )
    cols = list(controllers) if controllers is not None else [k for k in runs if k != baseline]
    if not cols:
        raise ReportError("Fig. 14: no controller to compare with the baseline")
    for name in (baseline, *cols):
        if name not in runs:
            raise ReportError(f"Fig. 14: no run for controller {name!r}; runs given: {list(runs)}")
        missing = [c.column for c in channels if c.column not in runs[name].columns]
        if time_column not in runs[name].columns:
            missing.append(time_column)
        if missing:
            raise ReportError(f"Fig. 14: the {name!r} run lacks column(s) {missing}")
    with figure_style():
        fig = Figure(figsize=(DOUBLE_COLUMN_IN, 1.9 * len(channels) + 0.3))
        axes = fig.subplots(len(channels), len(cols), squeeze=False, sharex=True)
        for r, ch in enumerate(channels):
            for c, name in enumerate(cols):
                ax = axes[r][c]
                for who in (baseline, name):
                    df = runs[who]
                    t = df[time_column].to_numpy(dtype=float)
                    y = df[ch.column].to_numpy(dtype=float)
                    if window_s is not None:
                        keep = (t >= window_s[0]) & (t < window_s[1])
                        t, y = t[keep], y[keep]
                    st = controller_style(who)
                    lw = 0.8 if who == baseline else 1.0
                    ax.plot(
                        t,
                        y,
                        color=st.color,
                        linestyle=st.linestyle,
                        linewidth=lw,
                        label=f"{st.label} (RMS {_rms(y):.3g})",
                    )
                ax.set_ylabel(axis_label(ch.quantity, ch.unit))
                if r == len(channels) - 1:
                    ax.set_xlabel(axis_label("Time", "s"))
                ax.legend(loc="upper right")
                _panel_letter(ax, r * len(cols) + c)
    return fig


def psd_comparison(
    spectra: Mapping[str, Mapping[str, Spectrum]],
    *,
    f_max_hz: float = 10.0,
    quantities: Mapping[str, str] | None = None,
) -> Figure:
    """PSD comparison as Figs. 9b and 10b/d: one panel per channel, one line per controller.

    Parameters
    ----------
    spectra
        Channel -> controller -> :class:`Spectrum` (from :func:`fieldkit.analysis.welch_psd`).
    f_max_hz
        Upper frequency limit [Hz] (the paper shows 0 - 10 Hz).
    quantities
        Channel -> axis quantity (default: the channel name, or the body channel names).

    The Welch parameters are written under the panels; legend entries give each curve's
    main frequency [Hz].
    """
    if not spectra or any(not v for v in spectra.values()):
        raise ReportError("PSD figure: give at least one spectrum per channel")
    names = {c.column: c.quantity for c in BODY_CHANNELS}
    names.update(quantities or {})
    descriptions = sorted({s.describe() for per in spectra.values() for s in per.values()})
    with figure_style():
        n = len(spectra)
        fig = Figure(
            figsize=(SINGLE_COLUMN_IN * min(n, 2) * 0.95 + 0.2, 2.4 * ((n + 1) // 2) + 0.5)
        )
        axes = fig.subplots((n + 1) // 2, min(n, 2), squeeze=False)
        flat = [ax for row in axes for ax in row]
        for i, (channel, per) in enumerate(spectra.items()):
            ax = flat[i]
            for ctrl, spec in per.items():
                st = controller_style(ctrl)
                ax.plot(
                    spec.f_hz,
                    spec.psd,
                    color=st.color,
                    linestyle=st.linestyle,
                    label=f"{st.label} (peak {spec.main_frequency(f_max_hz=f_max_hz):.2f} Hz)",
                )
            unit = next(iter(per.values())).psd_unit
            ax.set_xlim(0.0, f_max_hz)
            ax.set_ylim(bottom=0.0)
            ax.set_xlabel(axis_label("Frequency", "Hz"))
            # the quantity as the panel's title, the axis label short: long PSD labels ran
            # into the neighbouring panel
            ax.set_title(names.get(channel, channel), fontsize="small")
            ax.set_ylabel(axis_label("PSD", unit))
            ax.legend(loc="upper right", fontsize="x-small")
            _panel_letter(ax, i)
        for ax in flat[n:]:
            ax.set_visible(False)
        lines = [ln for d in descriptions for ln in textwrap.wrap(d, 120)]
        fig.text(0.5, 0.0, "\n".join(lines), ha="center", va="bottom", fontsize=6.0)
        engine = fig.get_layout_engine()
        if isinstance(engine, ConstrainedLayoutEngine):  # leave room for the Welch text
            h = 0.11 * len(lines) / fig.get_figheight()
            engine.set(rect=(0, h, 1, 1 - h))
    return fig


def attenuation_bars(
    improvement_pct: pd.DataFrame,
    *,
    reference_pct: pd.DataFrame | None = None,
    ylabel: str = "Attenuation rate",
    reference_label: str = "paper",
) -> Figure:
    """Fig. 11: attenuation (improvement) rate per metric and controller, as grouped bars.

    Parameters
    ----------
    improvement_pct
        Rows = metrics (e.g. ``"Sprung mass acceleration"``), columns = controllers,
        values = improvement rate [%] (positive = better than passive).
    reference_pct
        The paper's values in the same layout, drawn as open markers beside fieldkit's bars.
    ylabel
        Axis quantity (unit is %).
    reference_label
        Legend text of the reference markers.

    Bars are labelled with their values [%].
    """
    if improvement_pct.empty:
        raise ReportError("attenuation bars: the improvement table is empty")
    metrics = list(improvement_pct.index)
    ctrls = list(improvement_pct.columns)
    width = 0.8 / len(ctrls)
    x = np.arange(len(metrics), dtype=float)
    with figure_style():
        fig = Figure(figsize=(SINGLE_COLUMN_IN * 1.4, 2.6))
        ax = fig.subplots()
        handles: list[Artist | BarContainer] = []
        ref_handle: Artist | None = None
        for j, ctrl in enumerate(ctrls):
            st = controller_style(str(ctrl))
            pos = x - 0.4 + width * (j + 0.5)
            vals = improvement_pct[ctrl].to_numpy(dtype=float)
            bars = ax.bar(
                pos,
                vals,
                width * 0.92,
                color=st.color,
                hatch=st.hatch,
                edgecolor="white",
                linewidth=0.0,
                label=st.label,
            )
            handles.append(bars)
            # vertical value labels: side by side they overlapped when two bars were close
            ax.bar_label(
                bars, labels=[f"{v:.1f}" for v in vals], fontsize=6.0, padding=2, rotation=90
            )
            if reference_pct is not None and ctrl in reference_pct.columns:
                ref = reference_pct.reindex(metrics)[ctrl].to_numpy(dtype=float)
                (ref_handle,) = ax.plot(
                    pos,
                    ref,
                    linestyle="none",
                    marker="o",
                    markerfacecolor="none",
                    markeredgecolor="black",
                    markersize=4,
                    label=reference_label,
                )
        ax.axhline(0.0, color="black", linewidth=0.6)
        ax.set_xticks(x, [str(m) for m in metrics])
        ax.set_ylabel(axis_label(ylabel, "%"))
        ax.grid(axis="x", visible=False)
        if ref_handle is not None:
            handles.append(ref_handle)
        ax.margins(y=0.15)  # room for the vertical labels
        # above the axes, one row: inside, the legend covered bars
        fig.legend(
            handles=handles, loc="outside upper center", ncols=len(handles), fontsize="x-small"
        )
    return fig


def training_curves(
    curves: Mapping[str, ArrayLike],
    *,
    band_pct: tuple[float, float] = (25.0, 75.0),
    reference_final_pct: Mapping[str, float] | None = None,
    ylabel: str = "Training error rate",
) -> Figure:
    """Fig. 8: training error rate against iteration, median over seeds with a spread band.

    Parameters
    ----------
    curves
        Method name (``"AFSA"``, ``"BP"``, ``"PSO-BP"``, ``"AFSA-BP"``) -> array of shape
        (n_seeds, n_iterations) of the error rate [%] (a 1-D array is one seed).
    band_pct
        Percentiles of the band across seeds (default the interquartile range).
    reference_final_pct
        The paper's final error rates [%] by method, drawn as dotted horizontal lines.

    The legend gives each method's final median [%].
    """
    if not curves:
        raise ReportError("training curves: no curves given")
    palette = PALETTE
    with figure_style():
        fig = Figure(figsize=(SINGLE_COLUMN_IN * 1.4, 2.6))
        ax = fig.subplots()
        for i, (method, arr) in enumerate(curves.items()):
            y = np.atleast_2d(np.asarray(arr, dtype=float))
            if y.shape[1] < 1 or not np.all(np.isfinite(y)):
                raise ReportError(f"training curves: {method!r} has no or non-finite values")
            it = np.arange(1, y.shape[1] + 1)
            med = np.median(y, axis=0)
            colour = palette[i % len(palette)]
            n = y.shape[0]
            # earlier curves drawn wider: AFSA-BP's first phase is AFSA itself (same seed), and
            # a curve of equal width would hide the one under it
            ax.plot(
                it,
                med,
                color=colour,
                linewidth=max(2.4 - 0.45 * i, 0.9),
                label=f"{method} (final {med[-1]:.1f} %, {n} seeds)",
            )
            if n > 1:
                lo, hi = np.percentile(y, band_pct, axis=0)
                ax.fill_between(it, lo, hi, color=colour, alpha=0.2, linewidth=0)
            if reference_final_pct and method in reference_final_pct:
                ax.axhline(reference_final_pct[method], color=colour, linestyle=":", linewidth=0.8)
        ax.set_xlabel(axis_label("Iteration", ""))
        ax.set_ylabel(axis_label(ylabel, "%"))
        # log axes: the global phases (AFSA, PSO: ~100 iterations) and the final rates of a
        # few per cent are both visible beside 1500 BP epochs
        ax.set_xscale("log")
        ax.set_yscale("log")
        band = f"band: {band_pct[0]:g}-{band_pct[1]:g} percentile over seeds"
        ref = "; dotted: paper's final values" if reference_final_pct else ""
        ax.set_title(band + ref, fontsize="small")
        ax.legend(loc="upper right")
    return fig


def observer_tracking(
    t_s: ArrayLike,
    panels: Mapping[str, tuple[ArrayLike, ArrayLike]],
    *,
    unit: str = "m/s",
    reference_er_pct: Mapping[str, float] | None = None,
    window_s: tuple[float, float] | None = None,
) -> Figure:
    """Fig. 5: true against Kalman-estimated velocities, with the tracking index Er (Eq. 9).

    Parameters
    ----------
    t_s
        Time [s].
    panels
        Quantity (``"Sprung mass velocity"``, ``"Unsprung mass velocity"``) -> (true,
        estimate), both in ``unit``.
    unit
        Unit of the signals.
    reference_er_pct
        The paper's Er by quantity [%] (79.22, 81.62), shown beside fieldkit's.
    window_s
        Optional ``(start, end)`` [s] to plot; Er is always over the whole series.
    """
    t = np.asarray(t_s, dtype=float)
    if not panels:
        raise ReportError("observer tracking: no panels given")
    with figure_style():
        fig = Figure(figsize=(DOUBLE_COLUMN_IN, 1.9 * len(panels) + 0.3))
        axes = fig.subplots(len(panels), 1, squeeze=False, sharex=True)
        for i, (quantity, (true, est)) in enumerate(panels.items()):
            z, ze = np.asarray(true, dtype=float), np.asarray(est, dtype=float)
            if z.shape != t.shape or ze.shape != t.shape:
                raise ReportError(
                    f"observer tracking: {quantity!r} has {z.size}/{ze.size} samples for "
                    f"{t.size} time stamps"
                )
            er = tracking_index(z, ze, name=quantity)
            keep = (
                np.ones(t.size, bool)
                if window_s is None
                else (t >= window_s[0]) & (t < window_s[1])
            )
            ax = axes[i][0]
            ax.plot(t[keep], z[keep], color="#555555", linewidth=1.0, label="true")
            ax.plot(t[keep], ze[keep], color="#D55E00", linestyle="--", label="Kalman estimate")
            ax.set_ylabel(axis_label(quantity, unit))
            text = f"Er = {er:.2f} % (Eq. 9)"
            if reference_er_pct and quantity in reference_er_pct:
                text += f"; paper {reference_er_pct[quantity]:.2f} %"
            ax.set_title(text, loc="right", fontsize="small")
            ax.legend(loc="upper left")
            _panel_letter(ax, i)
        axes[-1][0].set_xlabel(axis_label("Time", "s"))
    return fig
