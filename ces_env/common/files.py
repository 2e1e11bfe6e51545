"""Result files: the one output-directory guard and the atomic writers of every command.

Every command that writes a directory of results (``ces-valve bench``,
``ces-damper dyno``, ``ces-bench``) follows one rule, :func:`check_out_dir`:

* a path that exists and is not a directory (a file, a dangling link) is refused;
* an existing directory that holds anything is refused unless ``overwrite``
  (``--overwrite``); an empty directory counts as a new one (nothing in it can be lost);
* with ``overwrite`` the files are replaced atomically: each is written under a
  temporary name beside its final one (``<name>.part``) and renamed over it when complete
  (:func:`atomic_write_text` and the writers built on it), so an interrupted run leaves
  every file either the old one or the new one, never half-written.

``ces-bench`` builds on this rule (:func:`controllers.report.directory.check_out_dir`): it
replaces the whole directory at once, so ``--overwrite`` is only allowed on a directory
that is a ces-bench report.

May import the standard library only (a figure comes from the caller's
matplotlib, which :func:`save_figure` imports only to close it).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["check_out_dir", "out_dir_problem", "make_out_dir", "atomic_write_text",
           "atomic_write_json", "atomic_write_csv", "atomic_write_records_csv", "save_figure"]


def check_out_dir(out: str | os.PathLike, overwrite: bool, *,
                  error: type[FileExistsError] = FileExistsError) -> Path:
    """Refuse an output directory that the rule of this module does not allow.

    Parameters
    ----------
    out : path-like
        The output directory (need not exist).
    overwrite : bool
        Whether an existing, non-empty directory may have its files replaced.
    error : FileExistsError subclass
        What is raised (``ces-bench`` raises its ``ReportExistsError``).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    FileExistsError
        ``out`` exists and is not a directory; or it is a non-empty directory and
        ``overwrite`` is false.
    """
    out = Path(out)
    if not (out.exists() or out.is_symlink()):
        return out
    if not out.is_dir():
        raise error(f"output path {out} exists and is not a directory")
    if not overwrite and any(out.iterdir()):
        raise error(f"output directory {out} exists and is not empty; pass --overwrite "
                    "(overwrite=True) to replace its files, or choose another --out")
    return out


def out_dir_problem(out: str | os.PathLike, overwrite: bool, option: str = "--out") -> str | None:
    """What :func:`check_out_dir` refuses, in a command line's words only.

    :func:`check_out_dir` speaks to both (``--overwrite (overwrite=True)``); a command
    checks its ``--out`` with this first.

    Parameters
    ----------
    out : path-like
        The ``option``'s value.
    overwrite : bool
        ``--overwrite`` was given.
    option : str
        The option that named ``out``.

    Returns
    -------
    str or None
        ``"--out DIR exists and is not empty; pass --overwrite to replace its files, or
        choose another --out"`` (or: is not a directory); None when ``out`` is fine.
    """
    try:
        check_out_dir(out, overwrite)
    except FileExistsError:
        if Path(out).is_dir():
            return (f"{option} {out} exists and is not empty; pass --overwrite to replace "
                    f"its files, or choose another {option}")
        return f"{option} {out} exists and is not a directory"
    return None


def make_out_dir(out: str | os.PathLike, overwrite: bool) -> Path:
    """:func:`check_out_dir`, then create the directory (and its parents) if missing.

    Parameters
    ----------
    out : path-like
        The output directory (need not exist).
    overwrite : bool
        Whether an existing, non-empty directory may have its files replaced.

    Returns
    -------
    Path
        ``out``, which now exists.

    Raises
    ------
    FileExistsError
        As for :func:`check_out_dir`.
    """
    out = check_out_dir(out, overwrite)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _part(path: Path, suffix: str = "") -> Path:
    return path.with_name(path.name + ".part" + suffix)


def atomic_write_text(path: str | os.PathLike, text: str, *, newline: str | None = None
                      ) -> Path:
    """Write ``text`` to ``<path>.part`` and rename it to ``path`` when complete.

    Parameters
    ----------
    path : path-like
        The file; its folder must exist.
    text : str
        The content (UTF-8 where the platform's default encoding is).
    newline : str, optional
        As for :func:`open` (``""``: line ends written as they are in ``text``).

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    tmp = _part(path)
    try:
        with open(tmp, "w", newline=newline) as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_json(path: str | os.PathLike, data: Any, **dumps: Any) -> Path:
    """``json.dumps(data, **dumps)`` written by :func:`atomic_write_text`.

    Parameters
    ----------
    path : path-like
        The file; its folder must exist.
    data : Any
        A JSON-serialisable object.
    **dumps
        Keyword arguments of :func:`json.dumps` (``indent``, ``sort_keys``, ...).

    Returns
    -------
    Path
        ``path``.
    """
    return atomic_write_text(path, json.dumps(data, **dumps))


def atomic_write_csv(path: str | os.PathLike, header: Sequence[str], rows: Any,
                     fmt: str = ".6g") -> Path:
    """A numeric table as CSV: a header line, then each row's values formatted by ``fmt``.

    Parameters
    ----------
    path : path-like
    header : sequence of str
        Column names (units in the names).
    rows : 2-d array-like of float
    fmt : str
        Format specification of every value (default 6 significant digits).
    """
    lines = [",".join(header)]
    lines += [",".join(f"{v:{fmt}}" for v in row) for row in rows]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def atomic_write_records_csv(path: str | os.PathLike, rows: Sequence[Mapping[str, Any]]
                             ) -> Path:
    """Records (mappings) as a CSV table (:class:`csv.DictWriter`, ``\\r\\n`` line ends).

    The columns are every key of every row, in order of first appearance; a row that lacks
    a column, and a NaN or infinite float, is an empty cell.

    Parameters
    ----------
    path : path-like
        The file; its folder must exist.
    rows : sequence of mapping
        The records, column name to value.

    Returns
    -------
    Path
        ``path``.
    """
    cols = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=cols, restval="")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue(), newline="")


def save_figure(fig: Any, path: str | os.PathLike, dpi: float = 110) -> Path:
    """Save a matplotlib figure under a temporary name, rename it when complete, close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path-like
        The file; its suffix picks the format (``.png``).
    dpi : float
        Resolution [dots per inch].
    """
    import matplotlib.pyplot as plt

    path = Path(path)
    tmp = _part(path, path.suffix)
    try:
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path

