"""Controllers and the observer they share: passive, skyhook and LQR (:mod:`.linear`), T-S
fuzzy with a fixed or variable universe (:mod:`.fuzzy`, :mod:`.fuzzy_controller`), the FNN
of Eq. (13) (:mod:`.fnn`) and its training (:mod:`.training`), the Kalman observer
(:mod:`.observer`) and the tracking index Er of Eq. (9) (:mod:`.tracking`).

Every controller commands four active forces FL..RR [N] from a compiled kernel the engine
calls inside its loop (:mod:`.kernels`); :func:`~fieldkit.control.registry.get_controller`
finds one by name. Derivations and readings of the paper: ``docs/control.md``.
"""

from fieldkit.control.base import Controller, Passive
from fieldkit.control.fuzzy import ClassicAlpha, RuleBase
from fieldkit.control.fuzzy_controller import ChannelScales, FuzzyController
from fieldkit.control.gains import force_limit, shipped_gains, tuned_lqr, tuned_skyhook
from fieldkit.control.linear import Lqr, LqrWeights, Skyhook, TuneResult
from fieldkit.control.model_io import load, load_with_provenance, save
from fieldkit.control.observer import KalmanObserver, KalmanTuning, observer_pack, plant_model
from fieldkit.control.observer_result import OUTPUT_NAMES, ObserverResult
from fieldkit.control.registry import NAMES, TWO_INPUT, get_controller
from fieldkit.control.tracking import tracking_index

__all__ = [
    "NAMES",
    "OUTPUT_NAMES",
    "TWO_INPUT",
    "ChannelScales",
    "ClassicAlpha",
    "Controller",
    "FuzzyController",
    "KalmanObserver",
    "KalmanTuning",
    "Lqr",
    "LqrWeights",
    "ObserverResult",
    "Passive",
    "RuleBase",
    "Skyhook",
    "TuneResult",
    "force_limit",
    "get_controller",
    "load",
    "load_with_provenance",
    "observer_pack",
    "plant_model",
    "save",
    "shipped_gains",
    "tracking_index",
    "tuned_lqr",
    "tuned_skyhook",
]
