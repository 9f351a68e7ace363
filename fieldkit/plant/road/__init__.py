"""Roads: the wheel inputs of a run, the record the simulation engine consumes.

ISO 8608 classes through the corrected Eq. (8) (:mod:`.iso`), Table 3's obstacles
(:mod:`.obstacle`), spatial road sections that many runs drive over (:mod:`.section`), all
producing :class:`~fieldkit.plant.road.inputs.WheelInputs` (heights [m] and rates [m/s]
under FL, FR, RL, RR); :func:`~fieldkit.plant.road.profile.make_wheel_inputs` builds one
run by road name. Derivations: ``docs/plant.md`` ("Roads").
"""

from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.road.iso import (
    CONVENTIONS,
    ISO8608_CLASSES,
    N_CUT_PER_M,
    N_REF_PER_M,
    Iso8608Fit,
    RoadClass,
    classify,
    eq8_psd,
    eq8_tracks,
    iso8608_psd,
    psd_factor,
    road_class,
    spatial_psd,
    third_octave_means,
)
from fieldkit.plant.road.obstacle import (
    DEFAULT_OBSTACLE,
    OBSTACLE_PRESETS,
    ObstacleSpec,
    obstacle_inputs,
    obstacle_preset,
    table3_inputs,
)
from fieldkit.plant.road.profile import CLASS_ROADS, FADE_IN_S, ROAD_NAMES, make_wheel_inputs
from fieldkit.plant.road.section import Coherence, RoadSection, drive_section

__all__ = [
    "CLASS_ROADS",
    "CONVENTIONS",
    "DEFAULT_OBSTACLE",
    "FADE_IN_S",
    "ISO8608_CLASSES",
    "N_CUT_PER_M",
    "N_REF_PER_M",
    "OBSTACLE_PRESETS",
    "ROAD_NAMES",
    "Coherence",
    "Iso8608Fit",
    "ObstacleSpec",
    "RoadClass",
    "RoadSection",
    "WheelInputs",
    "classify",
    "drive_section",
    "eq8_psd",
    "eq8_tracks",
    "iso8608_psd",
    "make_wheel_inputs",
    "obstacle_inputs",
    "obstacle_preset",
    "psd_factor",
    "road_class",
    "spatial_psd",
    "table3_inputs",
    "third_octave_means",
]
