"""Run a command on a hostile input in a child process under a memory cap and a time limit.

The child's address space is bounded with ``RLIMIT_AS`` so that a decompression bomb or
an unbounded allocation ends in ``MemoryError`` inside the child instead of the machine's
OOM killer; the wall-clock timeout turns a hang into a test failure. The result carries the
exit status (negative: the signal that ended the child), stdout, stderr and the child's
peak resident memory [bytes].

:func:`fieldkit_capped` and :func:`python_capped` fork their child from one fork server per
test session that has imported fieldkit's CLI, ingest and readers once (a fresh interpreter
spends seconds on those imports; the child behaves as ``python -m fieldkit`` otherwise).
:func:`run_capped` starts a fresh process, for tests about how a process starts (its working
folder, its console script, its environment).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import resource
import subprocess
import sys
import tempfile
import time
import traceback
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


PRELOAD = (
    "hostile",
    "fieldkit.cli",
    "fieldkit.ingest",
    "fieldkit.recording",
    "fieldkit.store",
    "fieldkit.sim.scenario",
)
"""Modules the fork server imports once; each child starts from them."""
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_CONTEXT: multiprocessing.context.ForkServerContext | None = None


def _server() -> multiprocessing.context.ForkServerContext:
    """The session's fork server, started with one BLAS thread and :data:`PRELOAD`."""
    global _CONTEXT
    if _CONTEXT is None:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(list(PRELOAD))
        saved = {name: os.environ.get(name) for name in _THREAD_ENV}
        os.environ.update(dict.fromkeys(_THREAD_ENV, "1"))
        try:
            first = ctx.Process(target=int)  # starts the server with this environment
            first.start()
            first.join()
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value
        _CONTEXT = ctx
    return _CONTEXT


def _child(
    kind: str, payload: list[str], cwd: str, cap_bytes: int, out: str, err: str, rss: str
) -> None:
    """Body of a forked child: cap, redirect, run the CLI or the code, exit with its status."""
    _limit(cap_bytes)
    os.chdir(cwd)
    for fd, name in ((1, out), (2, err)):
        target = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(target, fd)
        os.close(target)
    sys.stdout = open(1, "w", closefd=False, buffering=1)  # noqa: SIM115
    sys.stderr = open(2, "w", closefd=False, buffering=1)  # noqa: SIM115
    code = 1
    try:
        if kind == "cli":
            from fieldkit.cli import main

            sys.argv = ["fieldkit", *payload]
            code = main(payload)
        else:
            sys.argv = ["-c"]
            exec(compile(payload[0], "<hostile>", "exec"), {"__name__": "__main__"})
            code = 0
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
            peak = max(
                resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss,
            )
            Path(rss).write_text(str(peak * 1024))
    os._exit(code)


def _forked(
    kind: str,
    payload: list[str],
    *,
    cap_bytes: int = DEFAULT_CAP_BYTES,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    cwd: Path | None = None,
) -> Capped:
    with tempfile.TemporaryDirectory(prefix="hostile-") as tmp:
        out, err, rss = (os.path.join(tmp, n) for n in ("out", "err", "rss"))
        where = str(cwd if cwd is not None else Path.cwd())
        proc = _server().Process(
            target=_child, args=(kind, payload, where, cap_bytes, out, err, rss)
        )
        proc.start()
        proc.join(timeout_s)
        if proc.exitcode is None:
            proc.kill()
            proc.join()
            raise subprocess.TimeoutExpired([kind, *payload], timeout_s)
        stdout = Path(out).read_text(errors="replace") if os.path.exists(out) else ""
        stderr = Path(err).read_text(errors="replace") if os.path.exists(err) else ""
        peak = int(Path(rss).read_text()) if os.path.exists(rss) else 0
    return Capped(int(proc.exitcode), stdout, stderr, peak)


def fieldkit_capped(
    *cli_args: str | Path,
    cap_bytes: int = DEFAULT_CAP_BYTES,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    cwd: Path | None = None,
) -> Capped:
    """``fieldkit CLI_ARGS`` in a capped child forked from the session's fork server."""
    return _forked(
        "cli", [str(a) for a in cli_args], cap_bytes=cap_bytes, timeout_s=timeout_s, cwd=cwd
    )


def python_capped(
    code: str,
    *,
    cap_bytes: int = DEFAULT_CAP_BYTES,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    cwd: Path | None = None,
) -> Capped:
    """``python -c CODE`` in a capped child forked from the session's fork server."""
    return _forked("code", [code], cap_bytes=cap_bytes, timeout_s=timeout_s, cwd=cwd)
