"""The report directory of ``ces-bench``: what may be replaced, and the lock of a run.

The marker file every report carries (:data:`REPORT_MARKER`), the output-directory guard
(:func:`check_out_dir`: the rule of :func:`ces_env.common.files.check_out_dir`, plus
``--overwrite`` only on a report), and the lock a command-line run holds on the folder of
its report (:func:`report_dir_lock`), which also removes what killed runs left behind.
May import :mod:`ces_env.common` and :mod:`controllers.report.config` only.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from ces_env.common import files
from controllers.report.config import REPORT_KIND


class ReportExistsError(FileExistsError):
    """The report directory exists and ``overwrite`` was not given (or it is no report)."""



#: The marker file that :func:`~controllers.report.output.write_report` writes into every
#: report directory, and that :func:`check_out_dir` requires before it lets ``--overwrite``
#: replace a directory.
REPORT_MARKER = "ces-bench-report.json"
#: The marker's ``schema`` value (a version suffix, so a later format can be told apart).
REPORT_MARKER_SCHEMA = "ces-bench-report/1"


def marker_json(files: Iterable[str]) -> dict[str, Any]:
    """The content of :data:`REPORT_MARKER` for a report made of ``files``.

    Parameters
    ----------
    files : iterable of str
        The names of the files the report writer wrote into the directory (the marker
        itself left out).

    Returns
    -------
    dict
        ``{"schema": REPORT_MARKER_SCHEMA, "kind": REPORT_KIND, "files": [sorted names]}``.
    """
    return {"schema": REPORT_MARKER_SCHEMA, "kind": REPORT_KIND,
            "files": sorted(str(f) for f in files if str(f) != REPORT_MARKER)}


def _report_dir_problem(path: Path) -> str | None:
    """Why ``path`` may not be replaced as a ces-bench report, or None if it may.

    It may when it is an empty directory, or one that holds the report writer's marker
    (:data:`REPORT_MARKER`, a JSON object with ``schema`` :data:`REPORT_MARKER_SCHEMA`,
    ``kind`` :data:`REPORT_KIND` and the list of the report's ``files``) and nothing but
    those files: a directory that merely has a ``metrics.json`` is no report, and a file
    somebody added to a report would be deleted with it.
    """
    if path.is_symlink():
        return "it is a symbolic link"
    if not path.is_dir():
        return "it is not a directory"
    entries = sorted(p.name for p in path.iterdir())
    if not entries:
        return None
    marker = path / REPORT_MARKER
    try:
        data = json.loads(marker.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return f"it has no {REPORT_MARKER} (the marker every ces-bench report carries)"
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return f"its {REPORT_MARKER} is unreadable ({exc})"
    files = data.get("files") if isinstance(data, dict) else None
    if not (isinstance(data, dict) and data.get("schema") == REPORT_MARKER_SCHEMA
            and data.get("kind") == REPORT_KIND and isinstance(files, list)
            and all(isinstance(f, str) for f in files)):
        return (f"its {REPORT_MARKER} is not a ces-bench report marker (schema "
                f"{REPORT_MARKER_SCHEMA!r})")
    foreign = [n for n in entries if n != REPORT_MARKER and n not in files]
    if foreign:
        shown = ", ".join(foreign[:5]) + (" ..." if len(foreign) > 5 else "")
        return (f"it holds files the report did not write ({shown}); move them out "
                "first")
    return None


def check_out_dir(out: str | os.PathLike, overwrite: bool) -> Path:
    """The shared output-directory rule, and ``--overwrite`` only on a ces-bench report.

    First the rule of every command (:func:`ces_env.common.files.check_out_dir`: a path
    that is not a directory is refused, a non-empty directory needs ``overwrite``).  Then,
    because :func:`~controllers.report.output.write_report` replaces the whole directory
    at once, ``overwrite`` may replace only an empty directory or a ces-bench report: one
    that holds the marker :data:`REPORT_MARKER` written by the report writer and only the
    files the marker lists.

    Parameters
    ----------
    out : str or os.PathLike
        The output directory.
    overwrite : bool
        Whether an existing report there may be replaced.

    Returns
    -------
    Path
        ``out`` as a path.

    Raises
    ------
    ReportExistsError
        ``out`` is not a directory; or it is a non-empty directory and ``overwrite`` is
        false; or ``overwrite`` is true and ``out`` is not an empty or ces-bench report
        directory (a symbolic link, a directory with other files), so replacing it could
        destroy other data.
    """
    out = files.check_out_dir(out, overwrite, error=ReportExistsError)
    if overwrite and (out.exists() or out.is_symlink()):
        problem = _report_dir_problem(out)
        if problem is not None:
            raise ReportExistsError(f"{out} exists and is not a ces-bench report directory "
                                    f"({problem}); refusing to replace it")
    return out


def _stale_dirs(out: Path) -> list[Path]:
    """Remove the hidden directories earlier runs to ``out`` left beside it.

    ``.<name>.partial-*`` (a report being written when its run was killed) are deleted;
    ``.<name>.old-*`` (the previous report, moved aside by ``--overwrite`` just before the
    new one replaced it) is moved back to ``out`` when ``out`` is missing (the newest
    one), else deleted.  Symbolic links and files are left alone.

    Returns
    -------
    list of Path
        What was removed or restored.
    """
    parent = out.parent
    partial, old = f".{out.name}.partial-", f".{out.name}.old-"
    try:
        entries = [p for p in parent.iterdir() if p.is_dir() and not p.is_symlink()]
    except OSError:
        return []
    done: list[Path] = []
    for p in entries:
        if p.name.startswith(partial):
            shutil.rmtree(p, ignore_errors=True)
            done.append(p)
    olds = sorted((p for p in entries if p.name.startswith(old)),
                  key=lambda p: p.stat().st_mtime, reverse=True)
    if olds and not out.exists() and not out.is_symlink():
        os.replace(olds[0], out)
        done.append(olds.pop(0))
    for p in olds:
        shutil.rmtree(p, ignore_errors=True)
        done.append(p)
    return done


@contextlib.contextmanager
def report_dir_lock(out: str | os.PathLike) -> Iterator[list[Path]]:
    """Hold the folder of a report directory for one run; first clean up stale leftovers.

    Every ``ces-bench`` run holds a shared ``flock`` on the folder that holds ``out``
    for its whole length.  A run that can take it exclusively first is the only one
    there, so the hidden directories of earlier runs to ``out`` (``.<name>.partial-*``,
    ``.<name>.old-*``: left by a run killed with SIGKILL or a power cut, which no
    ``finally`` can clean) are stale and are removed (:func:`_stale_dirs`); while another
    run holds the folder they are left alone.  Where locks are not available (no
    ``fcntl``, a file system without ``flock``) nothing is cleaned.

    Parameters
    ----------
    out : path-like
        The report directory (need not exist).

    Yields
    ------
    list of Path
        The directories removed (or restored to ``out``).
    """
    out = Path(out)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield []
        return
    try:
        fd = os.open(out.parent if str(out.parent) else ".", os.O_RDONLY)
    except OSError:  # no folder yet: nothing can be stale there
        yield []
        return
    try:
        cleaned: list[Path] = []
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # another run holds it (or no flock here): leave everything
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_SH)
        else:
            try:
                cleaned = _stale_dirs(out)
            finally:
                fcntl.flock(fd, fcntl.LOCK_SH)
        yield cleaned
    finally:
        os.close(fd)
