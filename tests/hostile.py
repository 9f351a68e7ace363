"""Run a command on a hostile input in a child process under a memory cap and a time limit.

The child's address space is bounded with ``RLIMIT_AS`` so that a decompression bomb or
an unbounded allocation ends in ``MemoryError`` inside the child instead of the machine's
OOM killer; the wall-clock timeout turns a hang into a test failure. The result carries the
exit status (negative: the signal that ended the child), stdout, stderr and the child's
peak resident memory [bytes].
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

GIB = 1024**3
DEFAULT_CAP_BYTES = 4 * GIB
"""Address-space cap of a hostile-input child [bytes]: the issue's 4 GiB bound."""
DEFAULT_TIMEOUT_S = 180.0
"""Wall-clock limit of a hostile-input child [s]; generous for a loaded 2-core machine."""


@dataclass(frozen=True)
class Capped:
    """What a capped child did."""

    returncode: int
    stdout: str
    stderr: str
    peak_rss_bytes: int

    @property
    def signalled(self) -> bool:
        """True when a signal (segfault, kill) ended the child."""
        return self.returncode < 0

    def assert_clean_failure(self) -> None:
        """The child failed as fieldkit should: one message, no traceback, no signal."""
        assert not self.signalled, f"child died by signal {-self.returncode}: {self.stderr}"
        assert "Traceback" not in self.stderr, self.stderr
        assert "MemoryError" not in self.stderr, self.stderr
        assert "a fieldkit bug" not in self.stderr, self.stderr


def _limit(cap_bytes: int) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (cap_bytes, cap_bytes))


def run_capped(
    args: Sequence[str | Path],
    *,
    cap_bytes: int = DEFAULT_CAP_BYTES,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    cwd: Path | None = None,
    env: dict[str, str] | None = None,
) -> Capped:
    """Run ``args`` (argv, the executable first) under the cap; raises on a timeout.

    The child is reaped with ``os.wait4`` so its own peak RSS is known exactly.
    """
    child_env = dict(os.environ if env is None else env)
    # One BLAS thread: the cap then bounds the data, not per-thread arenas.
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        child_env.setdefault(name, "1")
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(
            [str(a) for a in args],
            stdout=out,
            stderr=err,
            stdin=subprocess.DEVNULL,
            cwd=cwd,
            env=child_env,
            preexec_fn=lambda: _limit(cap_bytes),
        )
        deadline = time.monotonic() + timeout_s
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                proc.kill()
                os.wait4(proc.pid, 0)
                raise subprocess.TimeoutExpired([str(a) for a in args], timeout_s)
            time.sleep(0.02)
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        stdout = out.read().decode(errors="replace")
        stderr = err.read().decode(errors="replace")
    return Capped(proc.returncode, stdout, stderr, usage.ru_maxrss * 1024)


def fieldkit_capped(*cli_args: str | Path, **kwargs: object) -> Capped:
    """``fieldkit CLI_ARGS`` in a capped child (``python -m fieldkit``)."""
    return run_capped([sys.executable, "-m", "fieldkit", *cli_args], **kwargs)  # type: ignore[arg-type]


def python_capped(code: str, **kwargs: object) -> Capped:
    """``python -c CODE`` in a capped child."""
    return run_capped([sys.executable, "-c", code], **kwargs)  # type: ignore[arg-type]
