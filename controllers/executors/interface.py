"""The executor interface: :class:`Executor` and what a task without a result becomes.

An executor runs ``fn(*shared, *task)`` for every task and hands back one outcome per
task in task order: the function's value or a :class:`TaskFailure`
(:mod:`controllers.executors` describes the contract).  Imports the standard library only.
"""

from __future__ import annotations

import pickle
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TaskFailure:
    """A task that produced no result.

    Attributes
    ----------
    kind : {"crash", "exception"}
        ``crash``: the worker running it died (or a Ray worker/node was lost and the
        retries ran out); ``exception``: the function raised (or its arguments or result
        did not pickle).
    error : str
        One line, ``"<Type>: <message>"`` (e.g. ``"WorkerCrashed: worker process 1234
        died with exit code 1 while running this task"``).
    traceback : str
        The traceback where one exists, else a note.
    attempts : int
        How many times the task was started.
    """

    kind: str
    error: str
    traceback: str
    attempts: int = 1


def failure_from(exc: BaseException, kind: str = "exception", attempts: int = 1
                 ) -> TaskFailure:
    """The :class:`TaskFailure` of an exception (its one-line error and traceback).

    Parameters
    ----------
    exc : BaseException
        The exception the task raised.
    kind : {"crash", "exception"}
        As :attr:`TaskFailure.kind`.
    attempts : int
        How many times the task was started.

    Returns
    -------
    TaskFailure
    """
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return TaskFailure(kind, f"{type(exc).__name__}: {exc}", tb, attempts)


class Executor:
    """Runs ``fn(*shared, *task)`` for every task and returns the outcomes in task order.

    Subclasses implement :meth:`map_groups`; :meth:`close` releases what the executor
    started (worker processes, a Ray instance it started).  An executor is a context
    manager (``with make_executor("ray") as ex: ...``).

    Attributes
    ----------
    name : str
        ``"local"`` or ``"ray"``.
    """

    name = "executor"

    @property
    def in_process(self) -> bool:
        """True when the tasks run in this process (no pickling, objects are shared)."""
        return False

    @property
    def workers(self) -> int:
        """How many tasks run at once (at least 1)."""
        return 1

    def map_groups(self, fn: Callable[..., Any], tasks: Sequence[Sequence[Any]], *,
                   shared: Sequence[Any] = (),
                   on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
        """Run ``fn(*shared, *task)`` for each task.

        Parameters
        ----------
        fn : callable
            A picklable (module-level) function, unless :attr:`in_process`.
        tasks : sequence of tuple
            The per-task positional arguments.
        shared : sequence
            Positional arguments common to every task, pickled once per call.
        on_result : callable, optional
            ``on_result(index, outcome)`` in this process as each task finishes (in the
            order they finish: progress), ``outcome`` as in the returned list.

        Returns
        -------
        list
            Per task, in task order: the function's return value, or a
            :class:`TaskFailure`.
        """
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """What ran the tasks, for reports (JSON-ready)."""
        return {"name": self.name, "workers": self.workers}

    def close(self) -> None:
        """Release what this executor started (idempotent)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def call_in_process(fn: Callable[..., Any], shared: Sequence[Any], task: Sequence[Any]
                    ) -> Any:
    """``fn(*shared, *task)`` in this process; what escapes it (but Ctrl-C) as a failure.

    Parameters
    ----------
    fn : callable
        The task function.
    shared : sequence
        Positional arguments common to every task (first).
    task : sequence
        This task's positional arguments (after ``shared``).

    Returns
    -------
    object
        ``fn``'s return value, or a :class:`TaskFailure` (``kind="exception"``) for any
        exception but :class:`KeyboardInterrupt`, which propagates.
    """
    try:
        return fn(*shared, *task)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - SystemExit & co.: a failed task
        return failure_from(exc)


def task_message(call: Callable[[], Any], tag: tuple[Any, ...] = ()) -> bytes:
    """A worker's pickled report of ``call()``: its value, its exception or an interrupt.

    The one message a worker process (local pool or Ray task) sends back for a task:
    ``("ok", *tag, value)``, ``("err", *tag, error, traceback)`` (an exception, or a
    value that does not pickle) or ``("interrupt", *tag)`` (a ``KeyboardInterrupt``).

    Parameters
    ----------
    call : callable
        Runs the task (unpickling its function and arguments included) and returns its
        value.
    tag : tuple
        What follows the kind in every message (the local pool's task index).

    Returns
    -------
    bytes
        The pickled message.
    """
    try:
        out: tuple[Any, ...] = ("ok", *tag, call())
    except KeyboardInterrupt:
        out = ("interrupt", *tag)
    except BaseException as exc:  # noqa: BLE001 - SystemExit & co.: a failed task
        f = failure_from(exc)
        out = ("err", *tag, f.error, f.traceback)
    try:
        return pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - any pickling error of a result
        f = failure_from(exc)
        return pickle.dumps(("err", *tag, f"result does not pickle: {f.error}", f.traceback))
