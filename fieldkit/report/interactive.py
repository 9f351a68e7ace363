"""Interactive charts of the HTML report: Plotly figures as JSON-ready dicts.

Each builder returns ``{"data": [...], "layout": {...}}``, stored in
:attr:`fieldkit.report.html.FigureBlock.chart` (or a run panel's chart) and drawn by the
Plotly.js bundle that :func:`fieldkit.report.html.render_html` inlines once, so the file
works offline.

Why Plotly: zoom, pan, hover read-outs and legend toggles on time histories and PSDs come
with every chart without code of ours; error bars (asymmetric CIs) and log axes are trace
and axis options; it renders to SVG (``scatter`` traces, not ``scattergl``: headless and
GPU-less browsers draw them the same), and it is a well-kept, MIT-licensed library whose
Python package ships the JS bundle, so no network is needed to build or to read the report.

Size and determinism: long traces are cut to a min/max envelope of at most
:data:`MAX_POINTS` points (:func:`envelope`) on a uniform grid given by ``x0``/``dx`` (no
time array is stored); :func:`chart_json` writes sorted keys and floats with
:data:`DIGITS` significant digits, so the same inputs give the same bytes.
See ``docs/report.md`` (interactive HTML).
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from fieldkit.analysis.field import FieldResults
from fieldkit.analysis.spectra import Spectrum
from fieldkit.core.errors import AnalysisError, ReportError
from fieldkit.core.units import axis_label, pretty_unit
from fieldkit.report.figures import BODY_CHANNELS, ChannelSpec
from fieldkit.report.style import PALETTE, controller_style

Chart = dict[str, Any]
"""A Plotly figure: ``{"data": [trace, ...], "layout": {...}}``."""

MAX_POINTS = 2000
"""Most points of one trace in a chart (a min/max envelope beyond it): about one point per
pixel of a full-width chart, so the envelope draws what the full trace would."""

DIGITS = 5
"""Significant digits of every float written into a chart's JSON."""

FONT = "DejaVu Sans, Helvetica, Arial, sans-serif"

SHORT_QUANTITY: Mapping[str, str] = {
    "Sprung mass acceleration": "Body acc.",
    "Pitch angle acceleration": "Pitch acc.",
    "Roll angle acceleration": "Roll acc.",
}
"""Axis titles of stacked time-history rows (a full quantity name is taller than a row)."""

_DASH = {"-": "solid", "--": "dash", "-.": "dashdot", ":": "dot"}


def text(value: object) -> str:
    """A string for a Plotly label (trace name, title, hover text): ``&``, ``<`` and ``>`` as
    entities, because Plotly reads a small subset of HTML tags in labels and a run id or
    operator note from a recording must show as the text it is."""
    return html.escape(str(value), quote=False)


def base_layout(
    title: str = "", *, x_title: str = "", y_title: str = "", height_px: int = 360
) -> dict[str, Any]:
    """The layout every chart of the report shares: axis titles (with units), legend
    above the plot area so it never covers data, white background, the report's font."""
    return {
        "title": {"text": text(title), "font": {"size": 13}, "x": 0.0, "xanchor": "left"},
        "xaxis": {"title": {"text": text(x_title)}, "zeroline": False, "automargin": True},
        "yaxis": {"title": {"text": text(y_title)}, "zeroline": False, "automargin": True},
        "height": height_px,
        "autosize": True,
        "margin": {"l": 60, "r": 16, "t": 56 if title else 30, "b": 48},
        "legend": {"orientation": "h", "y": 1.0, "yanchor": "bottom", "x": 0.0},
        "font": {"family": FONT, "size": 11},
        "paper_bgcolor": "#ffffff",
        "plot_bgcolor": "#ffffff",
        "colorway": list(PALETTE),
        "hoverlabel": {"namelength": -1},
    }


def chart(data: Sequence[Mapping[str, Any]], layout: Mapping[str, Any]) -> Chart:
    """A chart from its traces and layout (plain dicts, lists, numpy arrays and floats)."""
    return {"data": [dict(t) for t in data], "layout": dict(layout)}


# --- JSON -----------------------------------------------------------------------------


def _number(x: float) -> str:
    if not math.isfinite(x):
        return "null"  # Plotly draws a gap
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return format(x, f".{DIGITS}g")


def _dump(obj: Any, out: list[str]) -> None:
    if obj is None or isinstance(obj, bool | np.bool_):
        out.append("null" if obj is None else ("true" if obj else "false"))
    elif isinstance(obj, int | np.integer):
        out.append(str(int(obj)))
    elif isinstance(obj, float | np.floating):
        out.append(_number(float(obj)))
    elif isinstance(obj, str):
        out.append(json.dumps(obj, ensure_ascii=False))
    elif isinstance(obj, Mapping):
        out.append("{")
        for i, k in enumerate(sorted(obj, key=str)):
            out.append("," if i else "")
            out.append(json.dumps(str(k), ensure_ascii=False) + ":")
            _dump(obj[k], out)
        out.append("}")
    elif isinstance(obj, np.ndarray) and obj.dtype.kind == "f":
        out.append("[" + ",".join(_number(v) for v in obj.astype(float).tolist()) + "]")
    elif isinstance(obj, np.ndarray | list | tuple):
        out.append("[")
        for i, v in enumerate(obj.tolist() if isinstance(obj, np.ndarray) else obj):
            out.append("," if i else "")
            _dump(v, out)
        out.append("]")
    else:
        raise ReportError(
            f"chart JSON: cannot write a {type(obj).__name__} ({obj!r:.60}); give plain "
            "dicts, lists, strings, numbers or numpy arrays"
        )


def chart_json(fig: Mapping[str, Any]) -> str:
    """The chart as compact JSON, safe inside an HTML ``<script>`` element: keys sorted,
    floats to :data:`DIGITS` significant digits, non-finite numbers as ``null``, and
    ``<``, ``>``, ``&`` written as ``\\u`` escapes (no string can close the element)."""
    out: list[str] = []
    _dump(fig, out)
    s = "".join(out)
    return s.replace("&", "\\u0026").replace("<", "\\u003c").replace(">", "\\u003e")


# --- decimation -----------------------------------------------------------------------


def envelope(y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, int]:
    """A trace cut to at most ``max_points`` points for drawing: the signal in buckets of
    ``m`` samples, each bucket given as its minimum and maximum in the order they occur.

    Returns ``(values, m)``: with ``m == 1`` the values are the samples themselves; else
    point ``j`` stands for the centre of half-bucket ``j`` (``m / 2`` samples), so the
    trace is drawn on a uniform grid (``x0``, ``dx`` of :func:`uniform_x`). A bucket with
    no finite sample gives two NaN (a gap).
    """
    y = np.asarray(y, dtype=float)
    if max_points < 2:
        raise ReportError(f"envelope: max_points must be at least 2, got {max_points}")
    n = y.size
    if n <= max_points:
        return y.copy(), 1
    m = math.ceil(n / (max_points // 2))
    if m % 2:  # two half-buckets of whole samples
        m += 1
    nb = math.ceil(n / m)
    pad = np.full(nb * m, np.nan)
    pad[:n] = y
    b = pad.reshape(nb, m)
    finite = np.isfinite(b)
    lo_i = np.argmin(np.where(finite, b, np.inf), axis=1)
    hi_i = np.argmax(np.where(finite, b, -np.inf), axis=1)
    rows = np.arange(nb)
    lo, hi = b[rows, lo_i], b[rows, hi_i]
    lo_first = lo_i <= hi_i
    out = np.empty(2 * nb)
    out[0::2] = np.where(lo_first, lo, hi)
    out[1::2] = np.where(lo_first, hi, lo)
    empty = ~finite.any(axis=1)
    out[0::2][empty] = np.nan
    out[1::2][empty] = np.nan
    return out, m


def uniform_x(t0_s: float, dt_s: float, m: int) -> dict[str, float]:
    """``x0`` and ``dx`` [s] of a trace from :func:`envelope` with bucket ``m`` over samples
    starting at ``t0_s`` spaced ``dt_s``: the centres of the half-buckets."""
    if m == 1:
        return {"x0": t0_s, "dx": dt_s}
    h = m / 2
    return {"x0": t0_s + (h - 1) / 2 * dt_s, "dx": h * dt_s}


def _time_base(df: pd.DataFrame, time_column: str, who: str) -> tuple[float, float]:
    t = df[time_column].to_numpy(dtype=float)
    if t.size < 2 or not np.isfinite(t[[0, -1]]).all() or t[-1] <= t[0]:
        raise ReportError(
            f"chart: the {who!r} run's {time_column!r} column has no increasing time base"
        )
    return float(t[0]), float((t[-1] - t[0]) / (t.size - 1))


def _dash(name: str) -> str:
    ls = controller_style(name).linestyle
    if isinstance(ls, str):
        return _DASH.get(ls, "solid")
    return "dot" if ls[1][:1] == (1,) else "dashdot" if len(ls[1]) > 2 else "longdash"


def _rms(y: np.ndarray) -> float:
    y = y[np.isfinite(y)]
    return float(np.sqrt(np.mean(np.square(y)))) if y.size else math.nan


def _stacked(n: int, gap: float = 0.06) -> list[list[float]]:
    """y-domains of ``n`` rows from the top, ``gap`` apart (fractions of the plot height)."""
    h = (1.0 - gap * (n - 1)) / n
    return [
        [round(1.0 - (i + 1) * h - i * gap, 4), round(1.0 - i * (h + gap), 4)] for i in range(n)
    ]


def time_history_chart(
    runs: Mapping[str, pd.DataFrame],
    *,
    order: Sequence[str] | None = None,
    channels: Sequence[ChannelSpec] = BODY_CHANNELS,
    time_column: str = "t",
    max_points: int = MAX_POINTS,
    title: str = "",
    names: Mapping[str, str] | None = None,
    row_height_px: int = 200,
    dashed: bool = True,
) -> Chart:
    """Time histories, one row per channel on one shared time axis, one trace per run
    (zoom on one row zooms all rows): Fig. 14's best-matched runs with the controllers
    overlaid, or one run's traces in its panel.

    Parameters
    ----------
    runs
        Trace key (a controller for Fig. 14) -> the run's table with ``time_column`` [s]
        (uniformly sampled) and the channel columns.
    order
        Trace order (default: the keys of ``runs``); each key is drawn in its controller's
        colour and dash.
    channels
        Rows (default body [m/s^2], pitch and roll [rad/s^2] acceleration).
    max_points
        Most points per trace (:func:`envelope`).
    names
        Legend name per key (default: the controller's label).
    row_height_px
        Height of one row [px].
    dashed
        Draw each controller in its dash (False: solid lines, for one run alone).

    Hover shows time [s] and value with its unit; the legend gives each trace's RMS per
    channel in the hover's side label.
    """
    keys = list(order) if order is not None else list(runs)
    if not keys or not channels:
        raise ReportError("time history chart: give at least one run and one channel")
    data: list[dict[str, Any]] = []
    domains = _stacked(len(channels))
    layout = base_layout(title, height_px=row_height_px * len(channels) + 70)
    layout["hovermode"] = "x unified"
    for r, ch in enumerate(channels):
        ax = "" if r == 0 else str(r + 1)
        unit = pretty_unit(ch.unit)
        layout[f"yaxis{ax}"] = {
            "title": {
                "text": text(axis_label(SHORT_QUANTITY.get(ch.quantity, ch.quantity), ch.unit))
            },
            "domain": domains[r],
            "anchor": "x",
            "zeroline": False,
            "automargin": True,
        }
        for who in keys:
            if who not in runs:
                raise ReportError(f"time history chart: no run for {who!r}; given: {list(runs)}")
            df = runs[who]
            if ch.column not in df.columns:
                raise ReportError(f"time history chart: the {who!r} run lacks {ch.column!r}")
            t0, dt = _time_base(df, time_column, who)
            y = df[ch.column].to_numpy(dtype=float)
            vals, m = envelope(y, max_points)
            st = controller_style(who)
            name = text((names or {}).get(who, st.label))
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "name": name,
                    "legendgroup": name,
                    "showlegend": r == 0,
                    "xaxis": "x",
                    "yaxis": f"y{ax}",
                    **uniform_x(t0, dt, m),
                    "y": vals,
                    "line": {
                        "color": st.color,
                        "dash": _dash(who) if dashed else "solid",
                        "width": 1.0,
                    },
                    "hovertemplate": f"%{{y:.4g}} {text(unit)}<extra>{name}, RMS "
                    f"{_rms(y):.3g} {text(unit)}</extra>",
                }
            )
    layout["xaxis"] = {
        "title": {"text": text(axis_label("Time", "s"))},
        "anchor": f"y{len(channels) if len(channels) > 1 else ''}",
        "zeroline": False,
        "automargin": True,
        "showspikes": True,
        "spikemode": "across",
        "spikethickness": 1,
    }
    return chart(data, layout)


def psd_chart(
    spectra: Mapping[str, Mapping[str, Spectrum]],
    *,
    f_max_hz: float = 10.0,
    quantities: Mapping[str, str] | None = None,
    row_height_px: int = 220,
) -> Chart:
    """PSDs as Figs. 9b and 10b/d, log-log, one row per channel on one shared frequency axis,
    one line per controller; hover gives frequency [Hz] and PSD with its unit, the legend's
    side label the controller's main frequency.

    Parameters
    ----------
    spectra
        Channel -> controller -> :class:`Spectrum`.
    f_max_hz
        Upper frequency [Hz]; the lower end is the first bin above 0 Hz.
    quantities
        Channel -> row title (default the body channels' quantities).
    """
    if not spectra or any(not v for v in spectra.values()):
        raise ReportError("PSD chart: give at least one spectrum per channel")
    names = {c.column: c.quantity for c in BODY_CHANNELS}
    names.update(quantities or {})
    domains = _stacked(len(spectra), gap=0.08)
    layout = base_layout("", height_px=row_height_px * len(spectra) + 70)
    layout["hovermode"] = "x unified"
    data: list[dict[str, Any]] = []
    seen: set[str] = set()
    for r, (channel, per) in enumerate(spectra.items()):
        ax = "" if r == 0 else str(r + 1)
        unit = text(pretty_unit(next(iter(per.values())).psd_unit))
        layout[f"yaxis{ax}"] = {
            "title": {"text": f"{text(names.get(channel, channel))}<br>PSD [{unit}]"},
            "type": "log",
            "domain": domains[r],
            "anchor": "x",
            "exponentformat": "power",
            "automargin": True,
        }
        for ctrl, sp in per.items():
            keep = (sp.f_hz > 0) & (sp.f_hz <= f_max_hz)
            st = controller_style(ctrl)
            name = text(st.label)
            try:
                peak = f"peak {sp.main_frequency(f_max_hz=f_max_hz):.2f} Hz"
            except AnalysisError:
                peak = "no peak"
            data.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "name": name,
                    "legendgroup": name,
                    "showlegend": ctrl not in seen,
                    "xaxis": "x",
                    "yaxis": f"y{ax}",
                    "x": sp.f_hz[keep],
                    "y": sp.psd[keep],
                    "line": {"color": st.color, "dash": _dash(ctrl), "width": 1.2},
                    "hovertemplate": f"%{{y:.3g}} {unit}<extra>{name}, {peak}</extra>",
                }
            )
            seen.add(ctrl)
    layout["xaxis"] = {
        "title": {"text": text(axis_label("Frequency", "Hz"))},
        "type": "log",
        "anchor": f"y{len(spectra) if len(spectra) > 1 else ''}",
        "automargin": True,
        "hoverformat": ".3g",
    }
    return chart(data, layout)


def attenuation_chart(
    field: FieldResults,
    *,
    controllers: Sequence[str],
    best_pct: pd.DataFrame | None = None,
    reference_pct: pd.DataFrame | None = None,
    reference_label: str = "paper (Table 6)",
) -> Chart:
    """Improvement against the baseline per metric and controller: bars = the mean over all
    valid runs with its CI as error bars (:meth:`FieldResults.comparison`), diamonds = the
    best-matched runs (Table 6), open circles = the paper's Table 6.

    Parameters
    ----------
    field
        The field results (their comparisons give the all-runs improvement and CI [%]).
    controllers
        Active controllers to show, in order.
    best_pct, reference_pct
        Rows = metric labels, columns = controllers, values [%] (as
        :func:`fieldkit.report.figures.attenuation_bars` takes them); None: not drawn.
    """
    metrics = list(field.settings.metrics)
    ctrls = [c for c in controllers if c != field.settings.baseline]
    if not ctrls or not metrics:
        raise ReportError("attenuation chart: no active controller or metric to show")
    width = 0.8 / len(ctrls)
    conf = f"{field.settings.confidence:.0%}"
    marks = "; diamonds: best-matched runs (Table 6)" if best_pct is not None else ""
    marks += f"; open circles: {reference_label}" if reference_pct is not None else ""
    layout = base_layout(
        f"Bars: mean over all valid runs with {conf} CI{marks}",
        y_title=axis_label(f"Improvement against {field.label(field.settings.baseline)}", "%"),
        height_px=420,
    )
    # legend under the axis: above it, the title and the legend rows ran into each other
    layout["legend"] = {"orientation": "h", "y": -0.12, "yanchor": "top", "x": 0.0}
    layout["margin"]["b"] = 30
    layout["barmode"] = "overlay"
    layout["xaxis"].update(
        {
            "tickvals": list(range(len(metrics))),
            "ticktext": [text(m.label) for m in metrics],
            "range": [-0.6, len(metrics) - 0.4],
            "showgrid": False,
        }
    )
    layout["yaxis"]["zeroline"] = True
    data: list[dict[str, Any]] = []
    for j, ctrl in enumerate(ctrls):
        st = controller_style(ctrl)
        label = text(field.label(ctrl))
        pos = np.arange(len(metrics)) - 0.4 + width * (j + 0.5)
        est, plus, minus, hover = [], [], [], []
        for m in metrics:
            try:
                cmp = field.comparison(ctrl, m.key)
            except AnalysisError:
                est.append(math.nan)
                plus.append(math.nan)
                minus.append(math.nan)
                hover.append("no comparison")
                continue
            ci = cmp.improvement
            est.append(ci.estimate)
            plus.append(ci.high - ci.estimate)
            minus.append(ci.estimate - ci.low)
            p_text = getattr(cmp, "p_text", f"permutation p = {cmp.permutation.p_value:.2g}")
            hover.append(
                text(
                    f"{m.label}: {ci.estimate:.1f} % ({ci.confidence:.0%} CI {ci.low:.1f} to "
                    f"{ci.high:.1f} %, {ci.method}), n = {cmp.baseline_summary.n} + "
                    f"{cmp.controller_summary.n}, {p_text}"
                )
            )
        data.append(
            {
                "type": "bar",
                "name": f"{label}, all runs (CI)",
                "legendgroup": label,
                "x": pos,
                "y": np.asarray(est),
                "width": width * 0.9,
                "marker": {"color": st.color},
                "error_y": {
                    "type": "data",
                    "symmetric": False,
                    "array": np.asarray(plus),
                    "arrayminus": np.asarray(minus),
                    "color": "#222222",
                    "thickness": 1.2,
                    "width": 4,
                },
                "hovertext": hover,
                "hovertemplate": "%{hovertext}<extra>" + label + "</extra>",
            }
        )
        for frame, sym, nm, colour in (
            (best_pct, "diamond", f"{label}, best-matched run", "#ffffff"),
            (reference_pct, "circle-open", text(reference_label), "#000000"),
        ):
            if frame is None or ctrl not in frame.columns:
                continue
            vals = frame.reindex([m.label for m in metrics])[ctrl].to_numpy(dtype=float)
            data.append(
                {
                    "type": "scatter",
                    "mode": "markers",
                    "name": nm,
                    "legendgroup": nm if sym == "circle-open" else label,
                    "showlegend": sym != "circle-open" or j == 0,
                    "x": pos,
                    "y": vals,
                    "marker": {
                        "symbol": sym,
                        "size": 9,
                        "color": colour,
                        "line": {"color": "#000000", "width": 1.2},
                    },
                    "hovertemplate": "%{y:.1f} %<extra>" + nm + "</extra>",
                }
            )
    return chart(data, layout)
