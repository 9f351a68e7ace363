"""fieldkit: field-data pipeline and test analysis for active hydro-pneumatic suspension trials.

Sub-packages are the stages of the pipeline, in layers (a package imports only the layers
below it; ``docs/architecture.md``): ``cli``; ``demo``; ``studies`` (the paper's simulation
studies and calibrations); ``report``; ``checks``, ``campaign``, ``ingest``; ``analysis``,
``sim``, ``store``, ``recording``; ``control``, ``sensors``; ``plant``; ``core`` (errors,
the array contract, the run, the executor, the paper's numbers).
"""

from fieldkit._version import __version__
from fieldkit.core.errors import FieldkitError

__all__ = ["FieldkitError", "__version__"]
