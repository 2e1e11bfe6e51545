"""Keep numba's on-disk cache consistent across files.

numba invalidates a cached function only when *its own* source file changes, not when a
function it calls in another file does (a compiled kernel in ``system.py`` keeps an old
copy of ``damper.py`` code inlined).  At import, this module hashes every source file of
the package; when the hash differs from the one stamped beside the cache, the package's
cache files are removed so that everything is compiled afresh (once).

:func:`compile_notice` tells the command lines whether their first compiled call will
compile (the cache is cold: a first run, or the sources changed), so that they can say so
before minutes of silence.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO

_PKG = Path(__file__).resolve().parents[1]  # the ces_env package
_STAMP = "ces_env_sources.sha256"


def sources_hash() -> str:
    """SHA-256 over the package's Python sources (names and contents)."""
    h = hashlib.sha256()
    for path in sorted(_PKG.rglob("*.py")):
        h.update(path.relative_to(_PKG).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def refresh() -> bool:
    """Remove stale numba cache files; returns True if it did."""
    cache = _PKG / "__pycache__"  # the stamp lives beside the top-level cache
    stamp = cache / _STAMP
    digest = sources_hash()
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    removed = False
    for sub in _PKG.rglob("__pycache__"):
        for f in list(sub.glob("*.nbi")) + list(sub.glob("*.nbc")):
            try:
                f.unlink()
                removed = True
            except OSError:
                pass
    try:
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba then falls back to its own rules
        pass
    return removed


def cached_overloads(dispatcher: Any) -> int | None:
    """How many compiled versions of a ``cache=True`` function its on-disk cache holds.

    Reads the function's cache index (``<module>.<function>-<line>.py<ver>.nbi``, where
    numba's own locator puts it: beside the source in ``__pycache__``, or under
    ``NUMBA_CACHE_DIR``); an index written for other sources or another numba counts as
    empty, as numba itself treats it.  Nothing is compiled.

    Parameters
    ----------
    dispatcher : numba dispatcher
        A ``@numba.njit(cache=True)`` function.

    Returns
    -------
    int or None
        The cached versions (0: the next call compiles); None when this cannot be told
        (not a caching dispatcher, or numba's cache internals differ from 0.6x's).
    """
    try:
        index = dispatcher._cache._cache_file  # numba's FunctionCache -> IndexDataCacheFile
        return len(index._load_index())
    except Exception:  # any difference in numba's internals: "cannot tell"
        return None


def cache_is_cold(dispatchers: Iterable[Any]) -> bool:
    """Whether the first call of one of ``dispatchers`` will compile (its cache is empty).

    Parameters
    ----------
    dispatchers : iterable of numba dispatchers
        The compiled entry points a command calls first (each compiles what it calls, so
        these stand for everything below them).

    Returns
    -------
    bool
        True when one of them has no cached version (:func:`cached_overloads` 0); False
        when all have one, or when it cannot be told.
    """
    return any(cached_overloads(d) == 0 for d in dispatchers)


#: Whether :func:`compile_notice` printed in this process.
_NOTICE_PRINTED = False


def compile_notice(prog: str, dispatchers: Iterable[Any], minutes: str,
                   stream: TextIO | None = None) -> bool:
    """Say once, on stderr, that the first call will compile, when the cache is cold.

    Parameters
    ----------
    prog : str
        The command's name (the message's prefix).
    dispatchers : iterable of numba dispatchers
        The command's first compiled entry points (:func:`cache_is_cold`).
    minutes : str
        How long the compilation takes, measured (``"1-2"``).
    stream : file-like, optional
        Where the line goes; default ``sys.stderr``.

    Returns
    -------
    bool
        Whether it printed (at most once per process).
    """
    global _NOTICE_PRINTED
    if _NOTICE_PRINTED or not cache_is_cold(dispatchers):
        return False
    _NOTICE_PRINTED = True
    print(f"{prog}: compiling the numba kernels (first run only, about {minutes} min; "
          "cached after) ...", file=stream or sys.stderr, flush=True)
    return True
