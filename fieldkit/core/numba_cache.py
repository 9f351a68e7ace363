"""Keep numba's on-disk caches of the compiled loops fresh across files.

numba invalidates a cached function only when the function's own file changes, not when a
function it calls (and inlines) from another file changes. A compiled loop that calls into
other modules therefore hashes the source folders it depends on and, when the digest
differs from the one stamped beside its cache, flushes the stale caches before its first
call in the process.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def folders_digest(folders: Sequence[Path]) -> str:
    """SHA-256 (hex) over the names and bytes of every ``*.py`` file in ``folders``."""
    h = hashlib.sha256()
    for folder in folders:
        for path in sorted(folder.glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


class CacheGuard:
    """Flush ``functions``' numba caches once per process when ``folders`` changed.

    Parameters
    ----------
    anchor
        The compiled function whose cache directory holds the stamp file.
    functions
        Every compiled function whose cache may be stale (``anchor`` included).
    folders
        Source folders the compiled code depends on.
    stamp_name
        File name of the digest stamp in the cache directory.
    """

    def __init__(
        self, anchor: Any, functions: Sequence[Any], folders: Sequence[Path], stamp_name: str
    ) -> None:
        self._anchor = anchor
        self._functions = tuple(functions)
        self._folders = tuple(folders)
        self._stamp_name = stamp_name
        self._checked = False

    def ensure_fresh(self) -> None:
        """Flush the stale caches (checked once per process)."""
        if self._checked:
            return
        self._checked = True
        path = getattr(getattr(self._anchor, "_cache", None), "_cache_path", None)
        if path is None:  # pragma: no cover - caching disabled
            return
        stamp = Path(path) / self._stamp_name
        digest = folders_digest(self._folders)
        try:
            if stamp.exists() and stamp.read_text() == digest:
                return
            for fn in self._functions:
                fn_cache = getattr(fn, "_cache", None)
                if fn_cache is not None:
                    fn_cache.flush()
            stamp.write_text(digest)
        except OSError:  # pragma: no cover - read-only cache dir: numba recompiles anyway
            return
