"""Keep numba's on-disk cache consistent across files.

numba invalidates a cached function only when *its own* source file changes, not when a
function it calls in another file does (a compiled kernel in ``system.py`` keeps an old
copy of ``damper.py`` code inlined).  At import, this module hashes every source file of
the package; when the hash differs from the one stamped beside a cache, the package's
cache files there are removed so that everything is compiled afresh (once).  That holds
for each place numba may keep them (:func:`cache_locations`): the ``__pycache__``
folders beside the sources, the folder ``NUMBA_CACHE_DIR`` names, and numba's user-wide
cache (where it goes when ``__pycache__`` is not writable, e.g. a read-only install),
each with its own stamp.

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


def _probe() -> None:
    """A function for numba's cache locators to be built on (they read its line number)."""


def cache_locations() -> list[tuple[str, Path, list[Path]]]:
    """Where numba may keep the package's cache files: ``(name, stamp folder, folders)``.

    The in-tree ``__pycache__`` folders (the stamp in the package's own), then, for
    ``NUMBA_CACHE_DIR`` when set and for numba's user-wide cache, the folder numba's
    locator (``numba.core.caching``) gives each source folder of the package there (the
    stamp in the package's top folder's).

    Returns
    -------
    list of (str, Path, list of Path)
        One entry per location, named ``"in-tree"``, ``"NUMBA_CACHE_DIR"`` or
        ``"user-wide"``; the external ones are left out when numba's caching internals
        differ from those of numba 0.6x (nothing to compute them from).
    """
    folders = sorted({p.parent for p in _PKG.rglob("*.py")})
    locations = [("in-tree", _PKG / "__pycache__", [f / "__pycache__" for f in folders])]
    try:
        from numba.core import caching, config

        classes = ([("NUMBA_CACHE_DIR", caching.UserProvidedCacheLocator)]
                   if config.CACHE_DIR else []) + [("user-wide", caching.UserWideCacheLocator)]
        for name, cls in classes:
            paths = [Path(cls(_probe, str(f / "__init__.py")).get_cache_path())
                     for f in folders]  # one folder per source folder (its path hashed)
            locations.append((name, paths[folders.index(_PKG)], paths))
    except Exception:  # numba's internals differ: only the in-tree caches are refreshed
        pass
    return locations


def refresh() -> bool:
    """Remove stale numba cache files wherever numba keeps them; True if it did.

    Each location of :func:`cache_locations` whose stamp folder exists is checked
    against its own stamp; a location whose stamp is missing or differs loses its cache
    files (``*.nbi``, ``*.nbc``) and gets the current stamp.  A location numba has not
    created is left alone, except ``NUMBA_CACHE_DIR`` (the user asked for it: its folder
    is created and stamped, so that its first caches are not taken for stale ones).

    Returns
    -------
    bool
        Whether any cache file was removed.
    """
    digest = sources_hash()
    removed = False
    for name, root, folders in cache_locations():
        stamp = root / _STAMP
        try:
            if stamp.read_text() == digest:
                continue
        except OSError:
            pass
        if name == "NUMBA_CACHE_DIR":
            try:
                root.mkdir(parents=True, exist_ok=True)
            except OSError:
                continue
        elif name != "in-tree" and not root.is_dir():
            continue  # numba keeps nothing there
        for sub in folders:
            for f in list(sub.glob("*.nbi")) + list(sub.glob("*.nbc")):
                try:
                    f.unlink()
                    removed = True
                except OSError:
                    pass
        try:
            root.mkdir(exist_ok=True)
            stamp.write_text(digest)
        except OSError:  # a read-only place: numba does not write there either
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
