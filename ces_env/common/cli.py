"""Exit statuses of the command-line entry points: the one error handler they share.

``ces-valve``, ``ces-damper``, ``ces-bench``, ``ces-train`` and ``python -m
controllers.tune`` run their work inside :class:`exit_status` (all with ``sigterm=True``),
which turns what goes wrong into the exit status and the one-line message of every
command:

* an exception listed as ``failed`` (e.g. a run that failed on an executor): ``prog:
  <message>`` on stderr, status 1;
* bad input, an exception listed as ``bad_input`` (a bad value, an existing output
  directory, ...): ``prog: <message>``, status 2;
* Ctrl-C (``KeyboardInterrupt``): ``prog: interrupted<detail>``, status 130;
* with ``sigterm=True``, SIGTERM is turned into a :class:`Terminated` (a
  ``KeyboardInterrupt``) raised in the main thread, so that every ``finally`` runs
  (worker processes stop): ``prog: terminated (SIGTERM)<detail>``, status 143.  A second
  SIGTERM is ignored while cleaning up; the previous handler is restored on leaving.

May import the standard library only.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import TracebackType
from typing import Any, TextIO

__all__ = ["Terminated", "exit_status"]

#: Exit statuses (the shell's 128 + signal number for the two signals).
EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 1, 2, 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that every ``finally`` runs (workers stop)."""


def _raise_terminated(signum: int, frame: Any) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM must not cut cleanup
    raise Terminated()


class exit_status:  # noqa: N801 - used as a context manager, like contextlib's
    """Run a command's work; what it raises becomes a message and an exit status.

    Use::

        with exit_status("ces-valve", bad_input=(FileExistsError,)) as status:
            summary = run_default_bench(...)
        if status.code is not None:
            return status.code

    Parameters
    ----------
    prog : str
        The command's name, the prefix of every message.
    bad_input : tuple of exception types
        Exit status 2.
    failed : tuple of exception types
        Exit status 1 (checked before ``bad_input``).
    interrupted : str
        Appended to the interruption message (``"; nothing was written"``).
    sigterm : bool
        Handle SIGTERM as a :class:`Terminated` (status 143) while inside; only in the main
        thread (elsewhere signals cannot be handled, and SIGTERM keeps its default).
    newline : bool
        Start the interruption message on a new line (after a progress bar).
    stream : file-like, optional
        Where messages go; default ``sys.stderr`` at the time of the message.

    Attributes
    ----------
    code : int or None
        The exit status of what was raised; None if nothing was.
    """

    def __init__(self, prog: str, *, bad_input: tuple[type[BaseException], ...] = (),
                 failed: tuple[type[BaseException], ...] = (), interrupted: str = "",
                 sigterm: bool = False, newline: bool = False,
                 stream: TextIO | None = None) -> None:
        self.prog = prog
        self.bad_input = tuple(bad_input)
        self.failed = tuple(failed)
        self.interrupted = interrupted
        self.sigterm = sigterm
        self.newline = newline
        self.stream = stream
        self.code: int | None = None
        self._old_term: Any = None
        self._installed = False

    def __enter__(self) -> exit_status:
        if self.sigterm and threading.current_thread() is threading.main_thread():
            self._old_term = signal.signal(signal.SIGTERM, _raise_terminated)
            self._installed = True
        return self

    def _say(self, text: str) -> None:
        print(text, file=self.stream if self.stream is not None else sys.stderr)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> bool:
        if self._installed:
            signal.signal(signal.SIGTERM, self._old_term if self._old_term is not None
                          else signal.SIG_DFL)
            self._installed = False
        if exc is None:
            return False
        if isinstance(exc, KeyboardInterrupt):
            terminated = isinstance(exc, Terminated)
            what = "terminated (SIGTERM)" if terminated else "interrupted"
            self._say(f"{chr(10) if self.newline else ''}{self.prog}: {what}"
                      f"{self.interrupted}")
            self.code = EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
            return True
        if self.failed and isinstance(exc, self.failed):
            self.code = EXIT_FAILED
        elif self.bad_input and isinstance(exc, self.bad_input):
            self.code = EXIT_BAD_INPUT
        else:
            return False
        self._say(f"{self.prog}: {exc}")
        return True
