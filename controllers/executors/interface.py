"""The executor interface: :class:`Executor` and what a task without a result becomes.

An executor runs ``fn(*shared, *task)`` for every task and hands back one outcome per
task in task order: the function's value or a :class:`TaskFailure`
(:mod:`controllers.executors` describes the contract).  Imports the standard library only.
"""

from __future__ import annotations

import math
import numbers
import os
import pickle
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TaskFailure:
    """A task that produced no result.

    Attributes
    ----------
    kind : {"crash", "exception", "timeout"}
        ``crash``: the worker running it died (or a Ray worker/node was lost and the
        retries ran out); ``exception``: the function raised (or its arguments or result
        did not pickle); ``timeout``: it ran over its time limit (``timeout_s`` of
        :meth:`Executor.map_groups`) and its worker was killed.
    error : str
        One line, ``"<Type>: <message>"`` (e.g. ``"WorkerCrashed: worker process 1234
        died with exit code 1 while running this task"``, ``"TimeLimitExceeded: ..."``).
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
    kind : {"crash", "exception", "timeout"}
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
                   on_result: Callable[[int, Any], None] | None = None,
                   timeout_s: float | Sequence[float | None] | None = None) -> list[Any]:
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
        timeout_s : float or sequence of (float or None), optional
            Wall-time limit of each task [s] (one for all, or one per task; None: no
            limit).  A task still running at its limit has its worker killed and becomes
            a :class:`TaskFailure` of kind ``timeout`` (never retried).  The time counts
            from when the task is handed to a worker (its arguments' unpickling
            included).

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


#: Torch threads of a worker process: one, so that workers, one per core, do not
#: oversubscribe the cores (the ``torch_threads`` default of ``ces-train``), and so that a
#: worker forked from a process that used torch never enters an OpenMP parallel region
#: (GNU OpenMP does not survive a fork: the child would hang).
WORKER_TORCH_THREADS = 1


def limit_worker_threads(threads: int = WORKER_TORCH_THREADS) -> None:
    """Keep a worker process's torch (and OpenMP) to ``threads`` threads.

    Called at the start of every worker (local) and every task (Ray).  Torch already
    imported (a forked worker): ``torch.set_num_threads(threads)``; not yet imported:
    ``OMP_NUM_THREADS`` is set to ``threads`` unless the environment sets it, so a torch
    imported later (an agent unpickled in the worker) starts with that many.  Torch is
    never imported here.

    Parameters
    ----------
    threads : int
        Threads per worker (at least 1).
    """
    threads = max(1, int(threads))
    torch = sys.modules.get("torch")
    if torch is not None and hasattr(torch, "set_num_threads"):
        try:
            if torch.get_num_threads() != threads:
                torch.set_num_threads(threads)
        except Exception:  # noqa: BLE001, S110 - best effort: a partly imported torch
            pass
    else:
        os.environ.setdefault("OMP_NUM_THREADS", str(threads))


def task_limits(timeout_s: float | Sequence[float | None] | None, n: int
                ) -> list[float | None]:
    """The per-task time limits of a ``map_groups`` call, checked.

    Parameters
    ----------
    timeout_s : float or sequence of (float or None), optional
        One limit for every task, one per task, or None (no limit) [s].
    n : int
        The number of tasks.

    Returns
    -------
    list of (float or None)
        ``n`` limits [s], each > 0 or None.

    Raises
    ------
    ValueError
        A limit that is not a number > 0 (a bool, NaN, zero or negative), or a sequence
        whose length is not ``n``.
    """
    if timeout_s is None:
        return [None] * n
    if isinstance(timeout_s, str | bytes) or not isinstance(timeout_s, Sequence):
        items: list[Any] = [timeout_s] * n
    else:
        items = list(timeout_s)
        if len(items) != n:
            raise ValueError(f"timeout_s: {len(items)} limits for {n} tasks; allowed: one "
                             "number, or one per task")
    out: list[float | None] = []
    for t in items:
        if t is None:
            out.append(None)
            continue
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not t > 0 \
                or math.isnan(t):
            raise ValueError(f"timeout_s: {t!r} is not a time limit; allowed: a number > 0 "
                             "[s] or None")
        out.append(float(t))
    return out


def timeout_failure(limit_s: float, where: str) -> TaskFailure:
    """The :class:`TaskFailure` of a task that ran over its time limit.

    Parameters
    ----------
    limit_s : float
        The limit it ran over [s].
    where : str
        What was killed (e.g. ``"worker process 1234"``).

    Returns
    -------
    TaskFailure
        Kind ``timeout``; the error ``"TimeLimitExceeded: the task ran over its time limit
        of <limit> s; <where> was killed"``.
    """
    return TaskFailure("timeout", f"TimeLimitExceeded: the task ran over its time limit "
                       f"of {limit_s:g} s; {where} was killed",
                       f"the task was still running after {limit_s:g} s (a hang or an "
                       f"endless loop?); {where} was killed, so no Python traceback exists")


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
