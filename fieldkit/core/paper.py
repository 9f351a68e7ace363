"""The numbers the paper publishes, in one place.

Display only: tables and figures show them beside fieldkit's own results, and calibrations
that fit unpublished parameters to them name them as their targets. Nothing is tuned
toward them. Units are SI or stated in the name.
"""

from __future__ import annotations

PAPER_ER_SPRUNG_PCT = 79.22
"""Er of the sprung mass velocity estimate reported with Fig. 5 [%]."""
PAPER_ER_UNSPRUNG_PCT = 81.62
"""Er of the unsprung mass velocity estimate reported with Fig. 5 [%]."""
