"""The paper's studies, at the top beside :mod:`fieldkit.demo`: Tables 3 and 4 and Fig. 8
(:mod:`.tables`), Fig. 5 (:mod:`.fig5`), what bounds the fuzzy controller
(:mod:`.limits`), the calibrations of the ``paper`` preset (:mod:`.calibrate_plant`) and
of the field section (:mod:`.calibrate_section`), and all of them assembled for a report
(:mod:`.suite`). Commands and readings: ``docs/studies.md``.
"""

from fieldkit.studies.calibrate_plant import (
    CalibrationResult,
    calibrate_paper_preset,
    obstacle_check,
)
from fieldkit.studies.calibrate_section import FieldCalibration, calibrate_field_section
from fieldkit.studies.fig5 import Fig5Result, fig5_study
from fieldkit.studies.limits import (
    acc_feedback_bound,
    acc_feedback_boundary,
    acc_feedback_probe,
    channel_scan,
    limits_report,
    universe_leverage,
    valve_sensitivity,
)
from fieldkit.studies.suite import StudyOutputs, run_studies
from fieldkit.studies.tables import (
    Fig8Result,
    StudyResult,
    comparison_study,
    fig8_data,
    fig8_study,
    table_controllers,
)

__all__ = [
    "CalibrationResult",
    "FieldCalibration",
    "Fig5Result",
    "Fig8Result",
    "StudyOutputs",
    "StudyResult",
    "acc_feedback_bound",
    "acc_feedback_boundary",
    "acc_feedback_probe",
    "calibrate_field_section",
    "calibrate_paper_preset",
    "channel_scan",
    "comparison_study",
    "fig5_study",
    "fig8_data",
    "fig8_study",
    "limits_report",
    "obstacle_check",
    "run_studies",
    "table_controllers",
    "universe_leverage",
    "valve_sensitivity",
]
