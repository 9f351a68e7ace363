"""Where fieldkit's shipped data files are: beside the code that reads them.

The data directory is found from this module's own file, not from whatever the name
``fieldkit`` resolves to: a folder named ``fieldkit`` in the current directory (the folder
above a clone, say) can shadow that name for ``python -m fieldkit`` and its worker
processes, while the code and its data still come from the installed package.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]
"""The directory of the fieldkit package that is running."""
DATA_DIR = PACKAGE_DIR / "data"
"""Its shipped data (controllers, campaign plans, study curves)."""


def data_path(*parts: str) -> Path:
    """``DATA_DIR / parts[0] / ...``: a shipped data file (which may be missing)."""
    return DATA_DIR.joinpath(*parts)
