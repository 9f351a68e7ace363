"""fieldkit: field-data pipeline and test analysis for active hydro-pneumatic suspension trials.

The package is organised by pipeline stage: ``plant`` (sprayer model and roads),
``control`` (controllers, observer, training), ``recording`` (field formats),
``store`` (run store and catalog), ``analysis`` (metrics, selection, replay) and
``report`` (tables, figures, HTML/PDF).
"""

from fieldkit._version import __version__
from fieldkit.core.errors import FieldkitError

__all__ = ["FieldkitError", "__version__"]
