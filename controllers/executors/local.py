"""The local executor: this process, or a pool of worker processes with crash isolation.

Each worker has its own pipe and gets one task at a time, so a worker that dies costs
only the task it was running (:mod:`controllers.executors` describes the guarantees).
The pool, its workers and their message protocol are one mechanism, kept in this one
module.  Imports :mod:`multiprocessing` and :mod:`controllers.executors.interface`.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait as _wait_ready
from typing import Any

from controllers.executors.interface import (
    Executor,
    TaskFailure,
    call_in_process,
    failure_from,
    limit_worker_threads,
    task_limits,
    task_message,
    timeout_failure,
)


def _exit_description(code: int | None) -> str:
    """``exit code 1`` / ``signal SIGSEGV`` for a process exit code."""
    if code is None:
        return "an unknown status"
    if code < 0:
        try:
            return f"signal {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit code {code}"


def _die_with_parent(parent_pid: int | None) -> None:
    """Linux: SIGKILL this worker when its parent dies (even of SIGKILL).

    ``parent_pid`` None (a ``forkserver`` worker, whose parent is the server): nothing.
    """
    if parent_pid is None:
        return
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no prctl: best effort
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _call(payload: bytes, task: tuple) -> Any:
    """``fn(*shared, *task)`` with ``(fn, shared)`` unpickled from ``payload``."""
    fn, shared = pickle.loads(payload)
    return fn(*shared, *task)


def _worker_main(conn, parent_pid: int | None) -> None:
    """Loop of a local worker: the payload once, then ``(index, task)`` messages.

    Messages back: ``("start", i)`` when a task is received (so the parent can tell a
    crash in a task from a worker lost between tasks), then ``("ok", i, value)``,
    ``("err", i, error, traceback)`` or ``("interrupt", i)``.
    """
    _die_with_parent(parent_pid)
    limit_worker_threads()  # one torch thread per worker (fork-safe, no oversubscription)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not a handler forked from the parent
    try:
        payload = conn.recv_bytes()
        while True:
            msg = conn.recv()
            if msg is None:
                return
            i, task = msg
            conn.send(("start", i))
            conn.send_bytes(task_message(lambda task=task: _call(payload, task), (i,)))
    except (EOFError, OSError):
        return  # the parent went away


class _Worker:
    """One worker process, its pipe and the task it runs."""

    def __init__(self, ctx, payload: bytes) -> None:
        parent_conn, child_conn = ctx.Pipe(duplex=True)
        parent = os.getpid() if ctx.get_start_method() in ("fork", "spawn") else None
        self.proc = ctx.Process(target=_worker_main, args=(child_conn, parent),
                                daemon=True, name="ces-worker")
        self.proc.start()
        child_conn.close()
        self.conn = parent_conn
        self.task: int | None = None
        self.started = False
        self.deadline: float | None = None  # time.monotonic() at which its task times out
        self.alive = True
        try:
            self.conn.send_bytes(payload)
        except OSError:
            self.alive = False

    def stop(self, grace_s: float = 0.0) -> None:
        """Ask to exit (``grace_s > 0``), then terminate, then kill; reap the process."""
        if grace_s > 0 and self.alive and self.proc.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.proc.join(grace_s)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(2.0)
        if self.proc.is_alive():  # pragma: no cover - SIGTERM ignored
            self.proc.kill()
            self.proc.join(2.0)
        self.alive = False
        try:
            self.conn.close()
        except OSError:  # pragma: no cover
            pass


class LocalExecutor(Executor):
    """This process (``processes <= 1``) or a pool of local worker processes.

    Parameters
    ----------
    processes : int, optional
        Worker processes; None, 0 or 1: the tasks run in this process (a crash there
        ends the program; use 2 or more to isolate crashes), or in one worker process
        when :meth:`map_groups` is given a time limit.
    max_retries : int
        Times a task whose worker died is run again in a fresh worker before it becomes
        a :class:`TaskFailure` (default 0: a crash is reported at once; a deterministic
        crash would only repeat).
    start_method : str, optional
        ``multiprocessing`` start method; default ``fork`` where available, else
        ``spawn``.

    Raises
    ------
    ValueError
        ``processes`` < 0 or ``max_retries`` < 0.
    """

    name = "local"

    def __init__(self, processes: int | None = None, *, max_retries: int = 0,
                 start_method: str | None = None) -> None:
        if processes is not None and int(processes) < 0:
            raise ValueError(f"processes: {processes} is negative; allowed: None or an "
                             "int >= 0 (<= 1: in this process)")
        if int(max_retries) < 0:
            raise ValueError(f"max_retries: {max_retries} is negative; allowed: int >= 0")
        self.processes = int(processes or 1)
        self.max_retries = int(max_retries)
        if start_method is None:
            start_method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        if start_method not in mp.get_all_start_methods():
            raise ValueError(f"start_method: {start_method!r} is not available; allowed: "
                             f"{mp.get_all_start_methods()}")
        self.start_method = start_method

    @property
    def in_process(self) -> bool:
        """True with ``processes <= 1``."""
        return self.processes <= 1

    @property
    def workers(self) -> int:
        """The number of worker processes (1 in this process)."""
        return self.processes

    def describe(self) -> dict[str, Any]:
        """``{"name": "local", "workers": n, "in_process": bool}``."""
        return {"name": self.name, "workers": self.workers, "in_process": self.in_process}

    def __repr__(self) -> str:
        return f"LocalExecutor(processes={self.processes}, max_retries={self.max_retries})"

    def map_groups(self, fn: Callable[..., Any], tasks: Sequence[Sequence[Any]], *,
                   shared: Sequence[Any] = (),
                   on_result: Callable[[int, Any], None] | None = None,
                   timeout_s: float | Sequence[float | None] | None = None) -> list[Any]:
        """See :meth:`Executor.map_groups`; in this process with ``processes <= 1``.

        A task in this process cannot be stopped safely, so with a time limit
        (``timeout_s`` not None for some task) and ``processes <= 1`` the tasks run in
        one worker process instead (``fn`` and the arguments must then pickle).

        Parameters
        ----------
        fn : callable
            A picklable (module-level) function, unless :attr:`in_process`.
        tasks : sequence of tuple
            The per-task positional arguments.
        shared : sequence
            Positional arguments common to every task.
        on_result : callable, optional
            ``on_result(index, outcome)`` in this process as each task finishes.
        timeout_s : float or sequence of (float or None), optional
            Wall-time limit of each task [s] (:meth:`Executor.map_groups`): at the limit
            its worker is killed (SIGKILL) and the task is a :class:`TaskFailure` of kind
            ``timeout``; a fresh worker runs the next tasks.

        Returns
        -------
        list
            Per task, in task order: the function's return value, or a
            :class:`TaskFailure`.

        Raises
        ------
        ValueError
            A bad ``timeout_s`` (:func:`~controllers.executors.interface.task_limits`).
        """
        tasks = [tuple(t) for t in tasks]
        shared = tuple(shared)
        limits = task_limits(timeout_s, len(tasks))
        if self.in_process and any(t is not None for t in limits):
            return self._map_pool(fn, tasks, shared, on_result, limits, 1)
        if self.in_process:
            out = []
            for i, t in enumerate(tasks):
                out.append(call_in_process(fn, shared, t))
                if on_result is not None:
                    on_result(i, out[-1])
            return out
        return self._map_pool(fn, tasks, shared, on_result, limits, self.processes)

    def _map_pool(self, fn, tasks, shared, on_result, limits, processes) -> list[Any]:
        n = len(tasks)
        results: list[Any] = [None] * n
        if n == 0:
            return results
        finished = [False] * n

        def finish(i: int, outcome: Any) -> None:
            results[i] = outcome
            finished[i] = True
            if on_result is not None:
                on_result(i, outcome)

        try:
            payload = pickle.dumps((fn, shared), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # noqa: BLE001 - every task fails alike, none is run
            f = failure_from(exc)
            f = TaskFailure("exception", f"the function or shared arguments do not pickle: "
                            f"{f.error}", f.traceback, 0)
            for i in range(n):
                finish(i, f)
            return results
        ctx = mp.get_context(self.start_method)
        queue = deque(range(n))
        attempts = [0] * n
        workers: list[_Worker] = []
        lost = [0]  # workers lost outside a task (not a task's fault)
        try:
            while not all(finished):
                # workers for the queued and running tasks, at most `processes`
                busy_n = sum(w.task is not None for w in workers)
                while len(workers) < min(processes, len(queue) + busy_n):
                    workers.append(_Worker(ctx, payload))
                for w in workers:
                    while w.task is None and w.alive and queue:
                        i = queue.popleft()
                        try:
                            w.conn.send((i, tasks[i]))
                        except OSError:  # died while idle: not this task's fault
                            w.alive = False
                            lost[0] += 1
                            queue.appendleft(i)
                        except Exception as exc:  # noqa: BLE001 - the task does not pickle
                            f = failure_from(exc)
                            finish(i, TaskFailure("exception", f"the task does not pickle: "
                                                  f"{f.error}", f.traceback, 0))
                        else:
                            w.task, w.started = i, False
                            w.deadline = (None if limits[i] is None
                                          else time.monotonic() + limits[i])
                busy = [w for w in workers if w.task is not None]
                if busy:
                    deadlines = [w.deadline for w in busy if w.deadline is not None]
                    wait_s = (max(0.0, min(deadlines) - time.monotonic()) if deadlines
                              else None)
                    ready = _wait_ready([w.conn for w in busy]
                                        + [w.proc.sentinel for w in busy], wait_s)
                    for w in busy:
                        if w.conn in ready or w.proc.sentinel in ready:
                            self._serve(w, attempts, queue, finish, lost)
                    now = time.monotonic()
                    for w in busy:  # still running at its limit: killed, a failed task
                        if w.task is not None and w.deadline is not None \
                                and now >= w.deadline:
                            self._expire(w, limits[w.task], finish)
                for w in [w for w in workers if not w.alive]:
                    w.stop()
                    workers.remove(w)
                if lost[0] > 2 * n + self.processes:
                    raise RuntimeError("local worker processes keep dying before they "
                                       "start a task")
            for w in workers:  # normal end: ask the workers to exit
                w.stop(grace_s=2.0)
            workers = []
        finally:
            for w in workers:  # an exception (Ctrl-C, SIGTERM turned into one): no grace
                w.stop()
        return results

    @staticmethod
    def _expire(w: _Worker, limit_s: float, finish: Callable[[int, Any], None]) -> None:
        """Kill a worker whose task ran over its time limit; the task is a failure."""
        i = w.task
        pid = w.proc.pid
        w.proc.kill()  # SIGKILL: a hang in compiled code ignores anything gentler
        w.proc.join(2.0)
        w.alive = False
        w.task, w.started, w.deadline = None, False, None
        finish(i, timeout_failure(limit_s, f"worker process {pid}"))

    def _serve(self, w: _Worker, attempts: list[int], queue: deque,
               finish: Callable[[int, Any], None], lost: list[int]) -> None:
        """Read what a ready worker sent; handle its death."""
        i = w.task
        while True:
            try:
                if not w.conn.poll():
                    if w.proc.is_alive() and w.proc.exitcode is None:
                        return  # the sentinel was a false alarm: nothing to read yet
                    raise EOFError
                msg = w.conn.recv()
            except (EOFError, OSError):
                msg = None
            except Exception as exc:  # noqa: BLE001 - a result that does not unpickle
                f = failure_from(exc)
                finish(i, TaskFailure("exception", f"the result does not unpickle: "
                                      f"{f.error}", f.traceback, attempts[i]))
                w.task, w.started = None, False
                return
            if msg is None:  # the worker died
                w.alive = False
                w.proc.join(1.0)
                if w.started:
                    code = w.proc.exitcode
                    if attempts[i] <= self.max_retries:
                        queue.appendleft(i)
                    else:
                        finish(i, TaskFailure(
                            "crash", f"WorkerCrashed: worker process {w.proc.pid} died with "
                            f"{_exit_description(code)} while running this task",
                            f"the worker process died ({_exit_description(code)}) after "
                            f"{attempts[i]} attempt(s); no Python traceback exists",
                            attempts[i]))
                else:
                    queue.appendleft(i)  # lost before it started the task: innocent
                    lost[0] += 1
                w.task = None
                return
            kind = msg[0]
            if kind == "start":
                w.started = True
                attempts[i] += 1
                if not w.conn.poll():
                    return
                continue
            if kind == "ok":
                finish(i, msg[2])
            elif kind == "err":
                finish(i, TaskFailure("exception", msg[2], msg[3], attempts[i]))
            elif kind == "interrupt":
                raise KeyboardInterrupt(f"task {i} raised KeyboardInterrupt in a worker")
            w.task, w.started = None, False
            return
