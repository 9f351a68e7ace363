"""Best-matched run selection (§3.2 of the paper).

The paper keeps, per controller, "the test with the best environmental variable control
and the highest similarity in vibration reduction curves" without saying how. fieldkit
scores every run on six components in [0, 1] (mean speed, speed spread, oil temperature,
completeness, quality flags, and similarity: the correlation of the 0.5-5 Hz body, pitch
and roll accelerations with the other runs on a grid of distance travelled) and keeps the
run with the highest weighted mean. No component looks at the RMS. Hard gates exclude a
run first, with the reason; nothing is random, ties go by run id. The score formulas and
why correlation rather than coherence: ``docs/analysis.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields

import numpy as np
import pandas as pd
from scipy import integrate, signal

from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run
from fieldkit.core.signals import BODY_SIGNALS

COMPONENTS: tuple[str, ...] = (
    "speed_mean",
    "speed_spread",
    "oil_temperature",
    "completeness",
    "quality",
    "similarity",
)
"""Names of the score components, in table order."""

_TIE_DIGITS = 12  # total scores equal to 1e-12 are ties (floating-point noise)


@dataclass(frozen=True)
class SelectionWeights:
    """Weights of the score components (any non-negative numbers; normalised by their sum).

    The defaults give the curve similarity as much weight as the environment control
    together (0.4 against 0.2 + 0.1 + 0.1 + 0.1 + 0.1): §3.2 names both, and the similarity
    is what makes the chosen runs comparable over "the same road section".
    """

    speed_mean: float = 0.20
    """Mean ground speed against the target [-]."""
    speed_spread: float = 0.10
    """Standard deviation of the ground speed over the run [-]."""
    oil_temperature: float = 0.10
    """Oil temperature at the start against the campaign's reference [-]."""
    completeness: float = 0.10
    """Duration and finite samples against the planned run [-]."""
    quality: float = 0.10
    """Warning-level quality flags [-]."""
    similarity: float = 0.40
    """Median correlation of the curves with the other runs [-]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            w = getattr(self, f.name)
            if not (math.isfinite(w) and w >= 0.0):
                raise ParameterError(
                    f"SelectionWeights.{f.name} must be finite and >= 0, got {w!r}"
                )
        if self.total <= 0.0:
            raise ParameterError("SelectionWeights: at least one weight must be > 0")

    @property
    def total(self) -> float:
        """Sum of the weights."""
        return float(sum(getattr(self, c) for c in COMPONENTS))

    def normalised(self) -> dict[str, float]:
        """Component -> weight / sum of weights."""
        return {c: getattr(self, c) / self.total for c in COMPONENTS}


@dataclass(frozen=True)
class SelectionCriteria:
    """Scales, gates and similarity settings of the selection (units in the names)."""

    speed_tolerance_mps: float = 0.2
    """Mean-speed error at which its score is 1/e [m/s] (0.2 m/s = 0.72 km/h, ~5 % of the
    paper's 15 km/h, what a driver holds by eye)."""
    speed_spread_tolerance_mps: float = 0.1
    """Speed standard deviation at which its score is 1/e [m/s]."""
    oil_temperature_tolerance_degc: float = 3.0
    """Start-temperature difference at which its score is 1/e [degC] (oil viscosity changes
    ~2-3 %/K; the paper rests 60 s between runs to limit heating)."""
    oil_temperature_reference_degc: float | None = None
    """Reference start temperature [degC]; None: the median over the candidate runs."""
    expected_duration_s: float | None = None
    """Planned run length [s]; None: the median duration of the usable runs (50 s in §3.2)."""
    max_speed_error_fraction: float = 0.10
    """Gate: mean speed further than this fraction from the target excludes the run [-]
    (the ingest's speed band, ``QualityThresholds.speed_band_fraction``)."""
    min_completeness: float = 0.8
    """Gate: a completeness below this excludes the run [-] (a truncated recording)."""
    warning_penalty: float = 0.25
    """Quality score lost per warning-level flag [-]."""
    channels: tuple[str, ...] = BODY_SIGNALS
    """Channels compared for similarity (Table 6's three signals)."""
    band_hz: tuple[float, float] = (0.5, 5.0)
    """Band-pass before correlation [Hz]: the body modes (0.7-4 Hz)."""
    filter_order: int = 4
    """Butterworth order of the band-pass (applied forward and backward: zero phase)."""
    distance_step_m: float = 0.05
    """Distance grid step [m]; 5 Hz at 4.2 m/s is a 0.83 m wavelength, 16 grid points."""
    max_lag_m: float = 10.0
    """Largest distance shift searched between two runs [m] (start-point scatter)."""
    min_overlap_m: float = 20.0
    """Shortest common stretch of road for a pair to count [m]."""

    def __post_init__(self) -> None:
        positive = (
            "speed_tolerance_mps",
            "speed_spread_tolerance_mps",
            "oil_temperature_tolerance_degc",
            "distance_step_m",
            "min_overlap_m",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"SelectionCriteria.{name} must be > 0, got {v!r}")
        lo, hi = self.band_hz
        if not 0.0 < lo < hi:
            raise ParameterError(
                f"SelectionCriteria.band_hz must be 0 < low < high, got {self.band_hz!r}"
            )
        if self.max_lag_m < 0:
            raise ParameterError(
                f"SelectionCriteria.max_lag_m must be >= 0, got {self.max_lag_m!r}"
            )
        if not self.channels:
            raise ParameterError("SelectionCriteria.channels: give at least one channel")


@dataclass(frozen=True, eq=False)
class SelectionResult:
    """The chosen run per controller and the score table that shows why."""

    selected: Mapping[str, str]
    """Controller -> run id of its best-matched run."""
    scores: pd.DataFrame
    """One row per run (see :meth:`to_pandas`)."""
    similarity: pd.DataFrame
    """Pairwise similarity of the candidate runs (run id x run id, NaN: too little overlap)."""
    lags_m: pd.DataFrame
    """Pairwise distance lag [m] at the best correlation: row run at d matches column run
    at d + lag."""
    weights: SelectionWeights
    criteria: SelectionCriteria

    def to_pandas(self) -> pd.DataFrame:
        """The score table: run id, controller, status (``selected``/``candidate``/
        ``excluded``), reason, raw values with units, component scores, weighted total,
        rank within the controller."""
        return self.scores.copy()

    @property
    def excluded(self) -> dict[str, str]:
        """Run id -> why it was excluded."""
        ex = self.scores[self.scores["status"] == "excluded"]
        return dict(zip(ex["run_id"], ex["reason"], strict=True))

    @property
    def candidates(self) -> list[str]:
        """Run ids that passed the gates (the 'valid runs' of the all-runs statistics)."""
        ok = self.scores[self.scores["status"] != "excluded"]
        return [str(r) for r in ok["run_id"]]

    def weights_table(self) -> pd.DataFrame:
        """Component, weight, normalised weight and the scale used."""
        c = self.criteria
        scale = {
            "speed_mean": f"exp(-|error| / {c.speed_tolerance_mps:g} m/s)",
            "speed_spread": f"exp(-std / {c.speed_spread_tolerance_mps:g} m/s)",
            "oil_temperature": f"exp(-|T - T_ref| / {c.oil_temperature_tolerance_degc:g} degC)",
            "completeness": "min(1, duration / expected) x finite fraction",
            "quality": f"1 - {c.warning_penalty:g} per warning flag",
            "similarity": (
                f"median correlation, {c.band_hz[0]:g}-{c.band_hz[1]:g} Hz, by distance, "
                f"lag <= {c.max_lag_m:g} m"
            ),
        }
        norm = self.weights.normalised()
        return pd.DataFrame(
            {
                "component": list(COMPONENTS),
                "weight": [getattr(self.weights, k) for k in COMPONENTS],
                "normalised_weight": [norm[k] for k in COMPONENTS],
                "score": [scale[k] for k in COMPONENTS],
            }
        )

    def offset_to(self, run_id: str, reference: str) -> float:
        """Distance lag [m] of ``run_id`` against ``reference`` (0 for the same run)."""
        if run_id == reference:
            return 0.0
        try:
            return float(self.lags_m.at[reference, run_id])  # type: ignore[arg-type]
        except KeyError as err:
            raise AnalysisError(
                f"selection: no lag between {reference!r} and {run_id!r}; both must be "
                "candidate runs"
            ) from err

    def __str__(self) -> str:
        lines = ["Best-matched runs (§3.2):"]
        lines += [f"  {ctrl}: {rid}" for ctrl, rid in self.selected.items()]
        lines.append(f"  {len(self.excluded)} run(s) excluded")
        return "\n".join(lines)


# --- per-run environment components ---------------------------------------------------


@dataclass
class _RunFacts:
    run: Run
    speed_mean: float = math.nan
    speed_std: float = math.nan
    oil_temp: float | None = None
    duration: float = math.nan
    finite_fraction: float = math.nan
    n_warnings: int = 0
    reason: str = ""
    notes: list[str] = field(default_factory=list)


def _facts(run: Run, criteria: SelectionCriteria) -> _RunFacts:
    f = _RunFacts(run)
    meta = run.meta
    errors = [q for q in run.quality if q.severity == "error"]
    f.n_warnings = sum(q.severity == "warning" for q in run.quality)
    t = run.data["t"].to_numpy(dtype=np.float64)
    f.duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    missing = [c for c in (*criteria.channels, "speed") if c not in run.data.columns]
    if errors:
        f.reason = "quality error: " + "; ".join(
            f"{q.code}" + (f" ({q.channel})" if q.channel else "") + f": {q.message}"
            for q in errors
        )
    elif missing:
        f.reason = f"missing channel(s) {', '.join(missing)}"
    elif t.size < 2:
        f.reason = "fewer than two samples"
    if missing or t.size < 2:
        return f
    v = run.data["speed"].to_numpy(dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size:
        f.speed_mean, f.speed_std = float(v.mean()), float(v.std())
    chans = run.data[list(criteria.channels)].to_numpy(dtype=np.float64)
    f.finite_fraction = float(np.isfinite(chans).all(axis=1).mean())
    if meta.oil_temperature_start_degc is not None and math.isfinite(
        meta.oil_temperature_start_degc
    ):
        f.oil_temp = float(meta.oil_temperature_start_degc)
    elif "oil_temperature" in run.data.columns:
        oil = run.data["oil_temperature"].to_numpy(dtype=np.float64)
        oil = oil[np.isfinite(oil)]
        if oil.size:
            f.oil_temp = float(oil[0])
            f.notes.append("start oil temperature from the first logged sample")
    if f.oil_temp is None:
        f.notes.append("oil temperature not logged: its score is 0")
    target = meta.target_speed_mps
    if not f.reason:
        if not v.size:
            f.reason = "speed channel holds no finite sample"
        elif target > 0 and abs(f.speed_mean - target) > criteria.max_speed_error_fraction * target:
            f.reason = (
                f"mean speed {f.speed_mean:.3f} m/s is off the target {target:.3f} m/s by more "
                f"than {criteria.max_speed_error_fraction:.0%}"
            )
    return f


# --- similarity ------------------------------------------------------------------------


@dataclass(frozen=True)
class _DistanceSeries:
    k0: int
    """Grid index of the first sample (distance = k * step)."""
    values: np.ndarray
    """(n_channels, n_grid) band-passed channels on the distance grid."""


def _fill_nan(x: np.ndarray) -> np.ndarray:
    bad = ~np.isfinite(x)
    if not bad.any():
        return x
    if bad.all():
        return np.zeros_like(x)
    idx = np.arange(x.size)
    out = x.copy()
    out[bad] = np.interp(idx[bad], idx[~bad], x[~bad])
    return out


def _distance_series(run: Run, criteria: SelectionCriteria) -> _DistanceSeries:
    rid = run.meta.run_id
    fs = run.fs_hz
    lo, hi = criteria.band_hz
    if hi >= 0.45 * fs:
        raise AnalysisError(
            f"run {rid!r}: similarity band {lo:g}-{hi:g} Hz needs a sample rate above "
            f"{hi / 0.45:g} Hz, the run has {fs:g} Hz"
        )
    sos = signal.butter(criteria.filter_order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    if "distance" in run.data.columns:
        d = _fill_nan(run.data["distance"].to_numpy(dtype=np.float64))
    else:  # distance travelled from the speed, as the ingest derives it
        v = _fill_nan(run.data["speed"].to_numpy(dtype=np.float64))
        d = integrate.cumulative_trapezoid(v, dx=1.0 / fs, initial=0.0)
    keep = np.concatenate(([True], np.diff(d) > 0))  # standing still: keep the first sample
    d = d[keep]
    step = criteria.distance_step_m
    k0 = math.ceil(d[0] / step - 1e-9)
    k1 = math.floor(d[-1] / step + 1e-9)
    if k1 - k0 < 2:
        raise AnalysisError(f"run {rid!r}: the vehicle did not move; no distance to align on")
    grid = np.arange(k0, k1 + 1) * step
    rows = []
    for ch in criteria.channels:
        x = _fill_nan(run.data[ch].to_numpy(dtype=np.float64))
        padlen = min(x.size - 1, 3 * (2 * criteria.filter_order + 1))
        y = signal.sosfiltfilt(sos, x - x.mean(), padlen=padlen)[keep]
        rows.append(np.interp(grid, d, y))
    return _DistanceSeries(k0, np.vstack(rows))


def _sliding_pearson(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson correlation of each row of ``a`` (c, n) with every length-n window of the
    same row of ``b`` (c, m): (c, m - n + 1).

    Exact for each window: the numerator uses the demeaned ``a`` (its sum is zero, so the
    window mean of ``b`` drops out) and the window variance of ``b`` from running sums.
    The rows go through one FFT correlation along the last axis.
    """
    n = a.shape[1]
    a0 = a - a.mean(axis=1, keepdims=True)
    num = signal.fftconvolve(b, a0[:, ::-1], mode="valid", axes=1)
    zero = np.zeros((b.shape[0], 1))
    c1 = np.concatenate((zero, np.cumsum(b, axis=1)), axis=1)
    c2 = np.concatenate((zero, np.cumsum(b * b, axis=1)), axis=1)
    s1 = c1[:, n:] - c1[:, :-n]
    s2 = c2[:, n:] - c2[:, :-n]
    var_b = np.maximum(s2 - s1 * s1 / n, 0.0)
    den = np.sqrt(np.einsum("ij,ij->i", a0, a0))[:, None] * np.sqrt(var_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(den > 0, num / den, 0.0)
    return np.asarray(np.clip(r, -1.0, 1.0))


def _pair_similarity(
    a: _DistanceSeries, b: _DistanceSeries, criteria: SelectionCriteria
) -> tuple[float, float]:
    """(mean correlation over channels at the best common lag, lag [m]); NaN if too short."""
    step = criteria.distance_step_m
    lag = round(criteria.max_lag_m / step)
    lo = max(a.k0, b.k0)
    hi = min(a.k0 + a.values.shape[1], b.k0 + b.values.shape[1])  # exclusive
    n = hi - lo - 2 * lag
    if n * step < criteria.min_overlap_m:
        return math.nan, math.nan
    a_seg = a.values[:, lo + lag - a.k0 : lo + lag - a.k0 + n]
    b_seg = b.values[:, lo - b.k0 : hi - b.k0]
    r = _sliding_pearson(a_seg, b_seg)
    mean_r = r.mean(axis=0)  # one lag for all channels: they share the road
    best = int(np.argmax(mean_r))  # first maximum: deterministic
    return float(mean_r[best]), float((best - lag) * step)


# --- the selection -------------------------------------------------------------------


def _exp_score(err: float, scale: float) -> float:
    return math.exp(-abs(err) / scale) if math.isfinite(err) else 0.0


def select_best_runs(
    runs: Iterable[Run],
    *,
    weights: SelectionWeights | None = None,
    criteria: SelectionCriteria | None = None,
    controllers: Sequence[str] | None = None,
) -> SelectionResult:
    """Choose the best-matched run of each controller (§3.2); the scores: ``docs/analysis.md``.

    Parameters
    ----------
    runs
        The campaign's runs, usable or not (from a store:
        :func:`fieldkit.store.runstore.runs_from_store`).
    weights, criteria
        Component weights and the scales, gates and similarity settings.
    controllers
        Controllers to select for, in table order; default: every controller of the runs,
        ``passive`` first, then by name (a controller whose runs are all excluded is then
        left out of :attr:`SelectionResult.selected`; the score table says why).

    Raises
    ------
    AnalysisError
        When two runs share an id, or a controller named in ``controllers`` has no run
        that passes the gates.
    """
    w = weights or SelectionWeights()
    c = criteria or SelectionCriteria()
    ordered = sorted(runs, key=lambda r: r.meta.run_id)
    ids = [r.meta.run_id for r in ordered]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise AnalysisError(
            f"selection: run id(s) {dupes} occur more than once; ids must be unique"
        )
    if not ordered:
        raise AnalysisError("selection: no runs given; ingest the campaign first")
    facts = {r.meta.run_id: _facts(r, c) for r in ordered}
    usable_durations = [f.duration for f in facts.values() if not f.reason]
    expected = c.expected_duration_s or (
        float(np.median(usable_durations)) if usable_durations else math.nan
    )
    for f in facts.values():
        if not f.reason:
            comp = min(1.0, f.duration / expected) * f.finite_fraction
            if comp < c.min_completeness:
                f.reason = (
                    f"completeness {comp:.2f} below {c.min_completeness:.2f} "
                    f"({f.duration:.1f} s of {expected:.1f} s expected, "
                    f"{f.finite_fraction:.1%} finite samples)"
                )
    cand = [rid for rid in ids if not facts[rid].reason]
    series: dict[str, _DistanceSeries] = {}
    for rid in cand:
        try:
            series[rid] = _distance_series(facts[rid].run, c)
        except AnalysisError as err:
            facts[rid].reason = str(err)
    cand = [rid for rid in cand if rid in series]
    sim_a = np.full((len(cand), len(cand)), np.nan)
    lags_a = np.full((len(cand), len(cand)), np.nan)
    for i, ra in enumerate(cand):
        for j in range(i + 1, len(cand)):
            r, lag = _pair_similarity(series[ra], series[cand[j]], c)
            sim_a[i, j] = sim_a[j, i] = r
            lags_a[i, j], lags_a[j, i] = lag, -lag
    sim = pd.DataFrame(sim_a, index=cand, columns=cand)
    lags = pd.DataFrame(lags_a, index=cand, columns=cand)
    temps = [facts[rid].oil_temp for rid in cand if facts[rid].oil_temp is not None]
    t_ref = c.oil_temperature_reference_degc
    if t_ref is None and temps:
        t_ref = float(np.median(np.asarray(temps, dtype=np.float64)))
    norm = w.normalised()
    rows = []
    for rid in ids:
        f = facts[rid]
        m = f.run.meta
        row: dict[str, object] = {
            "run_id": rid,
            "controller": m.controller,
            "run_index": m.run_index,
            "status": "excluded" if f.reason else "candidate",
            "reason": f.reason,
            "speed_mean_mps": f.speed_mean,
            "speed_target_mps": m.target_speed_mps,
            "speed_std_mps": f.speed_std,
            "oil_temperature_start_degc": math.nan if f.oil_temp is None else f.oil_temp,
            "duration_s": f.duration,
            "completeness": math.nan,
            "n_warnings": f.n_warnings,
            "similarity_r": math.nan,
            "n_pairs": 0,
        }
        score: dict[str, float] = dict.fromkeys(COMPONENTS, math.nan)
        total = math.nan
        if not f.reason:
            pair_r = sim.loc[rid].drop(rid).dropna().to_numpy(dtype=np.float64)
            med = float(np.median(pair_r)) if pair_r.size else math.nan
            if not pair_r.size:
                f.notes.append("no other run overlaps enough for a similarity: its score is 0")
            completeness = min(1.0, f.duration / expected) * f.finite_fraction
            row.update(completeness=completeness, similarity_r=med, n_pairs=int(pair_r.size))
            oil_err = (
                (f.oil_temp - t_ref) if (f.oil_temp is not None and t_ref is not None) else math.nan
            )
            score = {
                "speed_mean": _exp_score(f.speed_mean - m.target_speed_mps, c.speed_tolerance_mps),
                "speed_spread": _exp_score(f.speed_std, c.speed_spread_tolerance_mps),
                "oil_temperature": _exp_score(oil_err, c.oil_temperature_tolerance_degc),
                "completeness": completeness,
                "quality": max(0.0, 1.0 - c.warning_penalty * f.n_warnings),
                "similarity": max(0.0, med) if math.isfinite(med) else 0.0,
            }
            total = sum(norm[k] * score[k] for k in COMPONENTS)
        for k in COMPONENTS:
            row[f"score_{k}"] = score[k]
        row["total"] = total
        row["notes"] = "; ".join(f.notes)
        rows.append(row)
    table = pd.DataFrame(rows)
    table["rank"] = pd.NA
    explicit = controllers is not None
    ctrl_order = list(controllers) if controllers is not None else _default_order(table)
    selected: dict[str, str] = {}
    for ctrl in ctrl_order:
        mine = table[(table["controller"] == ctrl) & (table["status"] == "candidate")]
        if mine.empty and not explicit:
            continue  # every run of it excluded: the score table says why
        if mine.empty:
            held = table[table["controller"] == ctrl]
            why = "; ".join(f"{r.run_id}: {r.reason}" for r in held.itertuples()) or "no runs"
            raise AnalysisError(
                f"selection: controller {ctrl!r} has no run that passes the gates ({why}); "
                "check the campaign's recordings"
            )
        key = mine["total"].round(_TIE_DIGITS)
        order = mine.assign(_key=-key).sort_values(["_key", "run_id"], kind="mergesort")
        table.loc[order.index, "rank"] = np.arange(1, len(order) + 1)
        best = str(order["run_id"].iloc[0])
        selected[ctrl] = best
        table.loc[table["run_id"] == best, "status"] = "selected"
    table["rank"] = table["rank"].astype("Int64")
    table.attrs["units"] = {
        "speed_mean_mps": "m/s",
        "speed_target_mps": "m/s",
        "speed_std_mps": "m/s",
        "oil_temperature_start_degc": "degC",
        "duration_s": "s",
    }
    table.attrs["weights"] = asdict(w)
    return SelectionResult(selected, table, sim, lags, w, c)


def _default_order(table: pd.DataFrame) -> list[str]:
    names = sorted(set(table["controller"].astype(str)))
    return sorted(names, key=lambda n: (n != "passive", n))
