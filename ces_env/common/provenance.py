"""What a result file records of where it came from: JSON-safe values, package versions,
the git revision.

Used by the ``ces-bench`` report, ``ces-train`` bundles and evaluations, and the reference
returns, so that every result file records the same facts the same way.  May import the
standard library and numpy only.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
import platform
import subprocess
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: The repository root of a source checkout (an installed package has no ``.git`` there).
_REPO_ROOT = Path(__file__).resolve().parents[2]


def jsonable(x: Any) -> Any:
    """``x`` as plain JSON types.

    Parameters
    ----------
    x : Any
        A mapping, sequence, numpy array or scalar, dataclass instance, or plain value.

    Returns
    -------
    Any
        Mappings with ``str`` keys, lists for tuples and arrays, Python scalars for numpy
        scalars, ``None`` for NaN and infinities (JSON has neither), a dataclass as its
        ``asdict``, and ``repr(x)`` for anything else.
    """
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, int | str | bool) or x is None:
        return x
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return jsonable(dataclasses.asdict(x))
    return repr(x)


def package_versions(packages: Iterable[str]) -> dict[str, str]:
    """Python's version and each package's installed version.

    Parameters
    ----------
    packages : iterable of str
        Distribution names (``"numpy"``, ``"stable-baselines3"``).

    Returns
    -------
    dict of str to str
        ``{"python": ..., name: version or "not installed"}``.
    """
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_revision() -> str | None:
    """The checkout's ``git rev-parse HEAD``, with ``+dirty`` when tracked files changed.

    Returns
    -------
    str or None
        None outside a git checkout or without git.
    """
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=_REPO_ROOT,
                             capture_output=True, text=True, timeout=5)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=_REPO_ROOT, capture_output=True, text=True, timeout=5)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


__all__ = ["git_revision", "jsonable", "package_versions"]
