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
from typing import TypedDict

import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.container import BarContainer, ErrorbarContainer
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


LEGEND_PT = 6.5
"""Font size of legends [pt]: they sit above the axes, where space is short."""


def _legend_above(ax: Axes, *, ncols: int, align: str = "left") -> float:
    """Draw the axes' legend outside, just above the axes (never over the data); return its
    height [pt] so that titles can be moved above it."""
    _, labels = ax.get_legend_handles_labels()
    if not labels:
        return 0.0
    ncols = max(1, min(ncols, len(labels)))
    left = align == "left"
    ax.legend(
        loc="lower left" if left else "lower right",
        bbox_to_anchor=(0.0 if left else 1.0, 1.0),
        ncols=ncols,
        fontsize=LEGEND_PT,
        borderaxespad=0.2,
        borderpad=0.2,
        handlelength=1.6,
        columnspacing=1.0,
        labelspacing=0.3,
    )
    return _legend_height_pt(len(labels), ncols)


def _legend_height_pt(n_entries: int, ncols: int) -> float:
    """Height of a legend of :func:`_legend_above` [pt]: each row a text line plus the
    label spacing, the border pad above and below."""
    rows = -(-n_entries // max(ncols, 1))
    return LEGEND_PT * (rows * 1.25 + (rows - 1) * 0.3 + 2 * 0.2 + 0.2)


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
        fig = Figure(figsize=(DOUBLE_COLUMN_IN, 1.55 * len(channels) + 0.45))
        # one y scale per row (one channel), labelled once at the left: the labels of the
        # right column ran into the left column's panels
        axes = fig.subplots(len(channels), len(cols), squeeze=False, sharex=True, sharey="row")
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
                if c == 0:
                    ax.set_ylabel(axis_label(ch.quantity, ch.unit), fontsize=LEGEND_PT)
                if r == len(channels) - 1:
                    ax.set_xlabel(axis_label("Time", "s"))
                # above the panel, right of its letter: inside, it covered the curves
                _legend_above(ax, ncols=2, align="right")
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
        ncols = min(n, 3)  # the three body channels side by side
        nrows = -(-n // ncols)
        n_lines = max(len(per) for per in spectra.values())
        legend_in = _legend_height_pt(n_lines, 1) / 72.0
        fig = Figure(
            figsize=(
                DOUBLE_COLUMN_IN if n > 1 else SINGLE_COLUMN_IN * 1.4,
                (2.0 + legend_in + 0.25) * nrows + 0.45,
            )
        )
        axes = fig.subplots(nrows, ncols, squeeze=False)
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
            ax.set_ylabel(axis_label("PSD", unit))
            # the legend above the axes, the panel's titles above the legend; the quantity as
            # the title keeps the axis label short (long PSD labels ran into the next panel)
            pad = _legend_above(ax, ncols=1) + 3.0
            ax.set_title(names.get(channel, channel), fontsize="small", pad=pad)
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
    ci_low: pd.DataFrame | None = None,
    ci_high: pd.DataFrame | None = None,
    ci_centre: pd.DataFrame | None = None,
    ci_label: str = "95 % CI",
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
    ci_low, ci_high
        Confidence interval bounds [%] in the same layout (both or neither): drawn as
        error bars; NaN cells get none.
    ci_centre
        Where the interval belongs [%] (same layout; e.g. the all-runs mean when the bars
        are the best-matched runs): drawn as a filled marker with the error bar beside
        the bar; None: the error bars sit on the bars.
    ci_label
        Legend text of the error bars.

    Bars are labelled with their values [%], above the bar, its error bar and its marker.
    """
    if improvement_pct.empty:
        raise ReportError("attenuation bars: the improvement table is empty")
    if (ci_low is None) != (ci_high is None):
        raise ReportError("attenuation bars: give both ci_low and ci_high, or neither")
    metrics = list(improvement_pct.index)
    ctrls = list(improvement_pct.columns)

    def layout(df: pd.DataFrame | None, what: str, ctrl: object) -> np.ndarray | None:
        if df is None:
            return None
        if ctrl not in df.columns:
            return np.full(len(metrics), np.nan)
        missing = [m for m in metrics if m not in df.index]
        if missing:
            raise ReportError(f"attenuation bars: {what} has no row(s) {missing}")
        return df.reindex(metrics)[ctrl].to_numpy(dtype=float)

    width = 0.8 / len(ctrls)
    x = np.arange(len(metrics), dtype=float)
    with figure_style():
        fig = Figure(figsize=(SINGLE_COLUMN_IN * 1.4, 2.8))
        ax = fig.subplots()
        handles: list[Artist | BarContainer | ErrorbarContainer] = []
        ref_handle: Artist | None = None
        ci_handle: ErrorbarContainer | None = None
        has_centre = ci_centre is not None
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
            top = vals.copy()
            bottom = vals.copy()
            ref = layout(reference_pct, "reference_pct", ctrl)
            ref_x = pos - width * 0.22 if has_centre else pos
            if ref is not None and reference_pct is not None and ctrl in reference_pct.columns:
                (ref_handle,) = ax.plot(
                    ref_x,
                    ref,
                    linestyle="none",
                    marker="o",
                    markerfacecolor="none",
                    markeredgecolor="black",
                    markersize=4,
                    label=reference_label,
                )
                top, bottom = np.fmax(top, ref), np.fmin(bottom, ref)
            lo = layout(ci_low, "ci_low", ctrl)
            hi = layout(ci_high, "ci_high", ctrl)
            if lo is not None and hi is not None:
                centre = layout(ci_centre, "ci_centre", ctrl) if has_centre else vals
                assert centre is not None
                ok = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(centre)
                if ok.any():
                    cx = (pos + width * 0.22) if has_centre else pos
                    err = np.vstack([centre - lo, hi - centre])[:, ok]
                    if np.any(err < -1e-9):
                        raise ReportError(
                            f"attenuation bars: {ctrl!r} has an interval that does not "
                            "contain its centre (ci_low > value or ci_high < value)"
                        )
                    cont = ax.errorbar(
                        cx[ok],
                        centre[ok],
                        yerr=np.clip(err, 0.0, None),
                        fmt="D" if has_centre else "none",
                        markersize=2.8,
                        color="black",
                        ecolor="black",
                        elinewidth=0.8,
                        capsize=2.0,
                        label=ci_label,
                    )
                    ci_handle = cont
                    top = np.where(ok, np.fmax(top, hi), top)
                    bottom = np.where(ok, np.fmin(bottom, lo), bottom)
            # vertical value labels above everything drawn at the bar: side by side they
            # overlapped when two bars were close
            for px, v, t, b in zip(pos, vals, top, bottom, strict=True):
                if not np.isfinite(v):
                    continue
                up = v >= 0
                ax.annotate(
                    f"{v:.1f}",
                    (px, t if up else b),
                    xytext=(0, 2 if up else -2),
                    textcoords="offset points",
                    ha="center",
                    va="bottom" if up else "top",
                    rotation=90,
                    fontsize=6.0,
                )
        ax.axhline(0.0, color="black", linewidth=0.6)
        ax.set_xticks(x, [str(m) for m in metrics])
        ax.set_ylabel(axis_label(ylabel, "%"))
        ax.grid(axis="x", visible=False)
        if ref_handle is not None:
            handles.append(ref_handle)
        if ci_handle is not None:
            handles.append(ci_handle)
        ax.margins(y=0.18)  # room for the vertical labels
        # above the axes: inside, the legend covered bars
        fig.legend(
            handles=handles,
            loc="outside upper center",
            ncols=min(len(handles), 3),
            fontsize=LEGEND_PT,
        )
    return fig


class IntervalArgs(TypedDict):
    """The interval arguments of :func:`attenuation_bars`."""

    ci_low: pd.DataFrame
    ci_high: pd.DataFrame
    ci_centre: pd.DataFrame
    ci_label: str


def improvement_intervals(
    statistics: pd.DataFrame,
    metric_labels: Mapping[str, str],
    controllers: Sequence[str],
    *,
    label: str = "all runs: mean, 95 % CI",
) -> IntervalArgs:
    """The all-runs improvement and its confidence interval [%] in
    :func:`attenuation_bars`' layout, as its ``ci_low``, ``ci_high``, ``ci_centre`` and
    ``ci_label`` arguments.

    Parameters
    ----------
    statistics
        :meth:`fieldkit.analysis.field.FieldResults.statistics` (columns ``metric``,
        ``controller``, ``improvement_pct``, ``improvement_ci_low_pct``,
        ``improvement_ci_high_pct``).
    metric_labels
        Metric key -> row label of the bars' frame.
    controllers
        Columns of the bars' frame.
    label
        Legend text.
    """
    cols = ["improvement_pct", "improvement_ci_low_pct", "improvement_ci_high_pct"]
    out: dict[str, pd.DataFrame] = {}
    for name, col in zip(("ci_centre", "ci_low", "ci_high"), cols, strict=True):
        frame = pd.DataFrame(np.nan, index=list(metric_labels.values()), columns=list(controllers))
        if not statistics.empty:
            missing = [c for c in ("metric", "controller", col) if c not in statistics.columns]
            if missing:
                raise ReportError(f"improvement intervals: statistics lack column(s) {missing}")
            for rec in statistics.itertuples(index=False):
                m, c = str(rec.metric), str(rec.controller)
                if m in metric_labels and c in frame.columns:
                    frame.loc[metric_labels[m], c] = float(getattr(rec, col))
        out[name] = frame
    return IntervalArgs(
        ci_low=out["ci_low"], ci_high=out["ci_high"], ci_centre=out["ci_centre"], ci_label=label
    )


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
        pad = _legend_above(ax, ncols=2) + 3.0
        ax.set_title(band + ref, fontsize="small", pad=pad)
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
            pad = _legend_above(ax, ncols=2) + 3.0
            ax.set_title(text, loc="right", fontsize="small")
            ax.set_title(f"({_LETTERS[i]})", loc="left", fontweight="bold", pad=pad)
        axes[-1][0].set_xlabel(axis_label("Time", "s"))
    return fig
