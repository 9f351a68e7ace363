"""The bottom layer: what every other package of fieldkit may import, importing none of them.

* :mod:`.errors` - the error hierarchy (:class:`~fieldkit.core.errors.FieldkitError`) and
  the standard "unknown name" error;
* :mod:`.signals` - the array contract: body-signal names, corner order, the
  :data:`~fieldkit.core.signals.Actuator` names, the measurement and diagnostics layouts;
* :mod:`.paper` - every number the paper publishes (Tables 3, 4, 6, Figs. 5, 8), for
  display and for the calibrations that name them as targets;
* :mod:`.atomic` - the one atomic-write implementation, stale-temporary cleanup, hashing;
* :mod:`.executor` - where per-run tasks run (serial, local processes, Dask);
* :mod:`.run` - the :class:`~fieldkit.core.run.Run` every stage speaks of;
* :mod:`.files`, :mod:`.schema` - bounded reading of user-named files, checks of TOML tables;
* :mod:`.data` - where the shipped data files are;
* :mod:`.progress`, :mod:`.units` - progress bars and units as people read them;
* :mod:`.numba_cache` - freshness of numba's on-disk caches;
* :mod:`.lazy` - a package's public names imported on first use.

The modules are imported by name (``from fieldkit.core.signals import CORNERS``); this
package imports none of them itself, so that importing one stays cheap.
"""

__all__ = [
    "atomic",
    "data",
    "errors",
    "executor",
    "files",
    "lazy",
    "numba_cache",
    "paper",
    "progress",
    "run",
    "schema",
    "signals",
    "units",
]
