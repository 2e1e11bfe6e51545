"""Keep numba's on-disk cache consistent across files.

numba invalidates a cached function only when *its own* source file changes, not when a
function it calls in another file does (a compiled kernel in ``system.py`` keeps an old
copy of ``damper.py`` code inlined).  At import, this module hashes every source file of
the package; when the hash differs from the one stamped beside the cache, the package's
cache files are removed so that everything is compiled afresh (once).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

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
