"""Page one's verdict lines against the statistics table (``tables/statistics.csv``).

:func:`verdict_mismatches` parses every verdict line ("AFSA-BP&T-S lowers sprung-mass RMS by
62.8 % (95 % CI 62.0–63.7, n = 19 + 19, permutation p < 0.001, significant); best-matched
run 61.7 %") and compares its numbers with the statistics frame's row of the same
controller and axis against the baseline: improvement, CI bounds (to the 0.1 shown), n and
the permutation p (to the two significant digits shown). Usable on the demo::

    stats = pd.read_csv("reports/demo/tables/statistics.csv")
    assert verdict_mismatches(lead_lines, stats) == []
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from typing import Any

import pandas as pd

from fieldkit.analysis.field import AXIS_NAMES, CONTROLLER_LABELS

VERDICT = re.compile(
    r"^(?P<ctrl>.+?) (?P<verb>lowers|raises) (?P<axis>[\w-]+) RMS by (?P<est>\d+\.\d) % "
    r"\((?:indicative )?(?P<conf>\d+) % CI (?P<lo>-?\d+\.\d)(?:–| to )(?P<hi>-?\d+\.\d)"
    r".*?, n = (?P<nb>\d+) \+ (?P<nc>\d+), permutation p (?P<op>[=<]) (?P<p>[0-9.e+-]+)"
)
"""One verdict line (``fieldkit.analysis.field.Verdict.text``)."""


def parse_verdict(line: str) -> dict[str, Any]:
    """The numbers of one verdict line, with the improvement's sign restored (``raises``:
    negative) and the CI of the improvement (not of the rise)."""
    m = VERDICT.match(line.strip())
    if m is None:
        raise AssertionError(f"not a verdict line: {line!r}")
    by_label = {v: k for k, v in CONTROLLER_LABELS.items()}
    by_axis = {v: k for k, v in AXIS_NAMES.items()}
    est, lo, hi = float(m["est"]), float(m["lo"]), float(m["hi"])
    if m["verb"] == "raises":
        est, lo, hi = -est, -hi, -lo
    return {
        "controller": by_label.get(m["ctrl"], m["ctrl"]),
        "metric": by_axis.get(m["axis"], m["axis"]),
        "improvement_pct": est,
        "ci_low_pct": lo,
        "ci_high_pct": hi,
        "n_baseline": int(m["nb"]),
        "n_controller": int(m["nc"]),
        "p_op": m["op"],
        "p": float(m["p"]),
    }


def _shown(value: float, decimals: int = 1) -> float:
    return round(value + 0.0, decimals)


def verdict_mismatches(
    lines: Iterable[str], statistics: pd.DataFrame, baseline: str = "passive"
) -> list[str]:
    """Every disagreement between the verdict lines and the statistics frame (empty: they
    match). Columns used: ``metric``, ``baseline``, ``controller``, ``n_baseline``,
    ``n_controller``, ``improvement_pct``, ``improvement_ci_low_pct``,
    ``improvement_ci_high_pct``, ``p_permutation``."""
    bad: list[str] = []
    for line in lines:
        v = parse_verdict(line)
        rows = statistics[
            (statistics["controller"] == v["controller"])
            & (statistics["metric"] == v["metric"])
            & (statistics["baseline"] == baseline)
        ]
        if len(rows) != 1:
            bad.append(f"{line!r}: {len(rows)} statistics rows for {v['controller']}/{v['metric']}")
            continue
        r = rows.iloc[0]
        for key, col in (
            ("improvement_pct", "improvement_pct"),
            ("ci_low_pct", "improvement_ci_low_pct"),
            ("ci_high_pct", "improvement_ci_high_pct"),
        ):
            if abs(v[key] - _shown(float(r[col]))) > 0.051:
                bad.append(f"{line!r}: {key} {v[key]} but {col} = {r[col]}")
        bad.extend(
            f"{line!r}: {key} {v[key]} but the table has {r[key]}"
            for key in ("n_baseline", "n_controller")
            if v[key] != int(r[key])
        )
        p = float(r["p_permutation"])
        if v["p_op"] == "<":
            if not p < v["p"]:
                bad.append(f"{line!r}: p < {v['p']} but p_permutation = {p}")
        elif not math.isclose(float(f"{p:.2g}"), v["p"], rel_tol=1e-9):
            bad.append(f"{line!r}: p = {v['p']} but p_permutation = {p}")
    return bad
