"""Model-based checks on recorded runs: can the recording and the controller build be trusted?

* :mod:`.observe`: the Kalman observer (§2.2.1) on a recorded run, Er of Eq. (9) against a
  synthetic run's truth;
* :mod:`.replay`: open-loop replay, a run's sensors through a controller, its valve
  commands against the logged ones [V];
* :mod:`.road_reconstruction`: the road under a run, from its sensors or from the section;
* :mod:`.closed_loop`: every controller simulated over that road, predicted RMS and
  improvement beside the measured ones;
* :mod:`.run_checks`: the three checks over a campaign, one table each
  (:func:`fieldkit.checks.run_checks.run_checks`);
* :mod:`.tasks`: their per-run tasks on a :class:`~fieldkit.core.executor.Executor`.

The public names are imported on first use, so that a worker importing :mod:`.tasks`
stays light. Derivations and the reading of the paper: ``docs/checks.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fieldkit.core.lazy import lazy_exports

if TYPE_CHECKING:
    from fieldkit.checks.closed_loop import ClosedLoopReplay, closed_loop_replay
    from fieldkit.checks.observe import active_force_estimate, er_summary, observe_run
    from fieldkit.checks.replay import OpenLoopReplay, replay_open_loop
    from fieldkit.checks.road_reconstruction import (
        RoadReconstruction,
        RoadReconstructionSettings,
        reconstruct_road,
        road_from_section,
    )
    from fieldkit.checks.run_checks import RunChecks

_HOME = {
    "ClosedLoopReplay": "closed_loop",
    "closed_loop_replay": "closed_loop",
    "active_force_estimate": "observe",
    "er_summary": "observe",
    "observe_run": "observe",
    "OpenLoopReplay": "replay",
    "replay_open_loop": "replay",
    "RoadReconstruction": "road_reconstruction",
    "RoadReconstructionSettings": "road_reconstruction",
    "reconstruct_road": "road_reconstruction",
    "road_from_section": "road_reconstruction",
    "RunChecks": "run_checks",
}

__all__ = [
    "ClosedLoopReplay",
    "OpenLoopReplay",
    "RoadReconstruction",
    "RoadReconstructionSettings",
    "RunChecks",
    "active_force_estimate",
    "closed_loop_replay",
    "er_summary",
    "observe_run",
    "reconstruct_road",
    "replay_open_loop",
    "road_from_section",
]

__getattr__ = lazy_exports(__name__, _HOME)
