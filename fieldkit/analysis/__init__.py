"""Analysis of runs: metrics, spectra, ISO 2631-1 comfort and statistics over runs.

* :mod:`~fieldkit.analysis.metrics` - RMS, peak-to-peak over a window, improvement rate
  (positive = better, Tables 4/6).
* :mod:`~fieldkit.analysis.spectra` - Welch PSD with stated parameters, band power, main
  frequency.
* :mod:`~fieldkit.analysis.comfort` - ISO 2631-1 weightings (Wk, Wd, We, Wc, Wj), weighted
  RMS, VDV, MTVV, crest factor.
* :mod:`~fieldkit.analysis.statistics` - summaries, bootstrap CIs, Welch and permutation
  tests, effect size between controllers.
* :mod:`~fieldkit.analysis.selection` - best-matched run per controller (§3.2) with a score
  table.
* :mod:`~fieldkit.analysis.field` - Table 6 from the best-matched runs, all-runs statistics,
  ISO 2631-1 per controller.
* :mod:`~fieldkit.analysis.tables` - :class:`ComparisonTable` (fieldkit beside the paper's
  published numbers, :mod:`fieldkit.core.paper`).

Derivations and the readings of ISO 2631-1 and of the paper: ``docs/analysis.md``.
"""

from fieldkit.analysis.comfort import (
    WEIGHTINGS,
    ComfortResult,
    DigitalWeighting,
    WeightingSpec,
    apply_weighting,
    comfort,
    crest_factor,
    digital_weighting,
    mtvv,
    running_rms,
    vdv,
    weighting,
)
from fieldkit.analysis.field import FieldResults, FieldSettings, analyse_field
from fieldkit.analysis.metrics import improvement_rate, ptp, relative_change, rms, select_window
from fieldkit.analysis.selection import (
    SelectionCriteria,
    SelectionResult,
    SelectionWeights,
    select_best_runs,
)
from fieldkit.analysis.spectra import Spectrum, WelchSettings, band_power, main_frequency, welch_psd
from fieldkit.analysis.statistics import (
    ConfidenceInterval,
    ControllerComparison,
    Summary,
    TestResult,
    bootstrap_ci,
    cohens_d,
    compare_controllers,
    hedges_g,
    improvement_ci,
    permutation_test,
    summarize,
    welch_t_test,
)
from fieldkit.analysis.tables import ComparisonTable, MetricSpec

__all__ = [
    "WEIGHTINGS",
    "ComfortResult",
    "ComparisonTable",
    "ConfidenceInterval",
    "ControllerComparison",
    "DigitalWeighting",
    "FieldResults",
    "FieldSettings",
    "MetricSpec",
    "SelectionCriteria",
    "SelectionResult",
    "SelectionWeights",
    "Spectrum",
    "Summary",
    "TestResult",
    "WeightingSpec",
    "WelchSettings",
    "analyse_field",
    "apply_weighting",
    "band_power",
    "bootstrap_ci",
    "cohens_d",
    "comfort",
    "compare_controllers",
    "crest_factor",
    "digital_weighting",
    "hedges_g",
    "improvement_ci",
    "improvement_rate",
    "main_frequency",
    "mtvv",
    "permutation_test",
    "ptp",
    "relative_change",
    "rms",
    "running_rms",
    "select_best_runs",
    "select_window",
    "summarize",
    "vdv",
    "weighting",
    "welch_psd",
    "welch_t_test",
]
