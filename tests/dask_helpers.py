"""Settings of the tests that start a Dask LocalCluster."""

from __future__ import annotations

SHORT_TIMEOUTS = {
    "distributed.comm.timeouts.connect": "10s",
    "distributed.comm.timeouts.tcp": "30s",  # distributed asserts >= 11 s (keep-alive probes)
    "distributed.scheduler.allowed-failures": 3,
}
"""Short enough that a hung test fails in seconds, long enough for a loaded 2-core box."""
