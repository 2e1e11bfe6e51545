"""Execution engines of the harness: this process, local worker processes, or Ray (issue 14).

An :class:`Executor` runs one function over a list of independent tasks and hands back
one outcome per task, **in task order**, whatever the engine and the number of workers::

    ex = make_executor("local", processes=2)
    outs = ex.map_groups(fn, [(a1,), (a2,)], shared=(big,))   # fn(big, a1), fn(big, a2)

* :class:`LocalExecutor` (``"local"``, the default): ``processes <= 1`` runs the tasks in
  this process; more runs them in that many worker processes (``fork`` where available,
  so compiled numba code and valve maps are inherited).  Each worker has its own pipe
  and gets one task at a time, so the parent always knows which task a worker was
  running: a worker that dies (``os._exit``, a segfault, the OOM killer) costs only that
  task, which becomes a :class:`TaskFailure` naming the crash (or is retried,
  ``max_retries``), and a fresh worker takes its place; the other tasks never notice.
  Workers ignore SIGINT (the parent handles Ctrl-C), die with their parent on Linux
  (``PR_SET_PDEATHSIG``), and are terminated when :meth:`~Executor.map_groups` leaves,
  normally or by an exception, so no worker outlives a run.
* :class:`RayExecutor` (``"ray"``): the tasks are Ray remote tasks on ``ray.init(address)``
  (a local Ray started on demand when no address is given and none is running, or an
  existing cluster: ``ray start --head`` then ``address="auto"`` or ``"HOST:6379"``).
  A lost worker or node reruns its tasks (Ray's ``max_retries``, system failures only:
  ``retry_exceptions=False``); a task still failing is a :class:`TaskFailure`.
  Ray is imported only here, lazily: the core package imports without it
  (``pip install "ces-env[scale]"`` installs it).

With workers (local or Ray), the function and the ``shared`` arguments are pickled once
per call and every task gets a fresh unpickled copy (a worker's copy never carries state
from one task to the next), so the outcome of a task does not depend on which worker ran
it or on how many there are; results travel back pickled, so arrays are ordinary writable
numpy arrays on every engine.  In this process (``processes <= 1``) the objects
themselves are used, one task after the other, as the serial harness always did.

A task's function should catch its own errors (:func:`controllers.harness.evaluate`'s
does, per run); whatever still escapes it, any ``BaseException`` but
``KeyboardInterrupt`` (``SystemExit`` included), becomes a :class:`TaskFailure` of that
task only.  A ``KeyboardInterrupt`` (Ctrl-C in this process) cancels the remaining tasks,
stops the workers and propagates.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import pickle
import signal
import sys
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait as _wait_ready
from typing import Any

#: Names :func:`make_executor` accepts.
EXECUTORS = ("local", "ray")
#: How to install Ray (the ``scale`` extra).
RAY_INSTALL_HINT = 'pip install "ces-env[scale]"'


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


def _failure_from(exc: BaseException, kind: str = "exception", attempts: int = 1
                  ) -> TaskFailure:
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return TaskFailure(kind, f"{type(exc).__name__}: {exc}", tb, attempts)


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


# =======================================================================================
# The interface
# =======================================================================================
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


def _call_in_process(fn, shared, task) -> Any:
    try:
        return fn(*shared, *task)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - SystemExit & co.: a failed task
        return _failure_from(exc)


# =======================================================================================
# Local processes
# =======================================================================================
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


def _worker_main(conn, parent_pid: int | None) -> None:
    """Loop of a local worker: the payload once, then ``(index, task)`` messages.

    Messages back: ``("start", i)`` when a task is received (so the parent can tell a
    crash in a task from a worker lost between tasks), then ``("ok", i, value)``,
    ``("err", i, error, traceback)`` or ``("interrupt", i)``.
    """
    _die_with_parent(parent_pid)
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
            try:
                fn, shared = pickle.loads(payload)
                out = ("ok", i, fn(*shared, *task))
            except KeyboardInterrupt:
                out = ("interrupt", i)
            except BaseException as exc:  # noqa: BLE001 - SystemExit & co.: a failed task
                f = _failure_from(exc)
                out = ("err", i, f.error, f.traceback)
            try:
                blob = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
            except Exception as exc:  # noqa: BLE001 - any pickling error of a result
                f = _failure_from(exc)
                blob = pickle.dumps(("err", i, f"result does not pickle: {f.error}",
                                     f.traceback))
            conn.send_bytes(blob)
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
        ends the program; use 2 or more to isolate crashes).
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
                   on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
        """See :meth:`Executor.map_groups`."""
        tasks = [tuple(t) for t in tasks]
        shared = tuple(shared)
        if self.in_process:
            out = []
            for i, t in enumerate(tasks):
                out.append(_call_in_process(fn, shared, t))
                if on_result is not None:
                    on_result(i, out[-1])
            return out
        return self._map_pool(fn, tasks, shared, on_result)

    def _map_pool(self, fn, tasks, shared, on_result) -> list[Any]:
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
            f = _failure_from(exc)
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
                while len(workers) < min(self.processes, len(queue) + busy_n):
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
                            f = _failure_from(exc)
                            finish(i, TaskFailure("exception", f"the task does not pickle: "
                                                  f"{f.error}", f.traceback, 0))
                        else:
                            w.task, w.started = i, False
                busy = [w for w in workers if w.task is not None]
                if busy:
                    ready = _wait_ready([w.conn for w in busy]
                                        + [w.proc.sentinel for w in busy])
                    for w in busy:
                        if w.conn in ready or w.proc.sentinel in ready:
                            self._serve(w, attempts, queue, finish, lost)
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
                f = _failure_from(exc)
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


# =======================================================================================
# Ray
# =======================================================================================
def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"the 'ray' executor needs Ray, which is not installed: "
                          f"{RAY_INSTALL_HINT}  ({exc})") from None
    return ray


def _ray_task(payload: bytes, task: bytes) -> bytes:
    """Body of a Ray task: everything pickled by us, so results are plain objects."""
    try:
        fn, shared = pickle.loads(payload)
        args = pickle.loads(task)
        out: tuple = ("ok", fn(*shared, *args))
    except KeyboardInterrupt:
        out = ("interrupt",)
    except BaseException as exc:  # noqa: BLE001 - SystemExit & co.: not a worker loss
        f = _failure_from(exc)
        out = ("err", f.error, f.traceback)
    try:
        return pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - a result that does not pickle
        f = _failure_from(exc)
        return pickle.dumps(("err", f"result does not pickle: {f.error}", f.traceback))


class RayExecutor(Executor):
    """Ray remote tasks, on a local Ray started on demand or on an existing cluster.

    Parameters
    ----------
    address : str, optional
        ``ray.init(address=...)``: ``"auto"`` (a cluster started on this machine with
        ``ray start --head``), ``"HOST:PORT"`` of a cluster's head, or
        ``"ray://HOST:10001"`` (Ray Client).  None: the Ray instance this process already
        runs, else a local one started here (and stopped by :meth:`close`).
    num_cpus : int, optional
        CPUs of a Ray started here (default: all of this machine's).  Not allowed with
        ``address`` (a cluster has its own size).
    max_retries : int
        Reruns of a task whose worker process or node was lost (Ray's ``max_retries``;
        exceptions are not retried).  Default 3, Ray's own default.
    cpus_per_task : float
        Ray's ``num_cpus`` of each task (Ray also sets ``OMP_NUM_THREADS`` to it).
    init_kwargs : mapping, optional
        Further ``ray.init`` keywords (e.g. ``runtime_env``).

    Raises
    ------
    ImportError
        Ray is not installed (the message says ``pip install "ces-env[scale]"``).
    ValueError
        ``num_cpus`` with ``address``, ``num_cpus`` < 1, ``max_retries`` < 0 or
        ``cpus_per_task`` <= 0.
    """

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None, *,
                 max_retries: int = 3, cpus_per_task: float = 1.0,
                 init_kwargs: dict[str, Any] | None = None) -> None:
        if address is not None and num_cpus is not None:
            raise ValueError(f"num_cpus: {num_cpus} sets the size of a Ray started here; "
                             f"with address={address!r} the cluster has its own (allowed: "
                             "num_cpus=None with an address)")
        if num_cpus is not None and int(num_cpus) < 1:
            raise ValueError(f"num_cpus: {num_cpus}; allowed: None or an int >= 1")
        if int(max_retries) < 0:
            raise ValueError(f"max_retries: {max_retries} is negative; allowed: int >= 0")
        if not float(cpus_per_task) > 0:
            raise ValueError(f"cpus_per_task: {cpus_per_task}; allowed: a number > 0")
        _import_ray()  # fail here, before any run, when Ray is missing
        self.address = address
        self.num_cpus = None if num_cpus is None else int(num_cpus)
        self.max_retries = int(max_retries)
        self.cpus_per_task = float(cpus_per_task)
        self.init_kwargs = dict(init_kwargs or {})
        self._started_here = False

    def __repr__(self) -> str:
        return (f"RayExecutor(address={self.address!r}, num_cpus={self.num_cpus}, "
                f"max_retries={self.max_retries})")

    def _ray(self):
        """Ray, initialised (connecting or starting as the parameters say)."""
        ray = _import_ray()
        if not ray.is_initialized():
            kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True}
            kw.update(self.init_kwargs)
            if self.address is not None:
                kw["address"] = self.address
            elif self.num_cpus is not None:
                kw["num_cpus"] = self.num_cpus
            ray.init(**kw)
            self._started_here = True
        return ray

    @property
    def workers(self) -> int:
        """CPUs of the Ray cluster over ``cpus_per_task`` (starts or connects to Ray)."""
        cpus = float(self._ray().cluster_resources().get("CPU", 1.0))
        return max(1, int(math.floor(cpus / self.cpus_per_task)))

    def describe(self) -> dict[str, Any]:
        """``{"name": "ray", "address": ..., "workers": n, "max_retries": k}``."""
        return {"name": self.name, "address": self.address, "workers": self.workers,
                "max_retries": self.max_retries}

    def map_groups(self, fn: Callable[..., Any], tasks: Sequence[Sequence[Any]], *,
                   shared: Sequence[Any] = (),
                   on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
        """See :meth:`Executor.map_groups`; a lost worker reruns its task (``max_retries``)."""
        ray = self._ray()
        from ray import cloudpickle

        tasks = [tuple(t) for t in tasks]
        n = len(tasks)
        results: list[Any] = [None] * n
        if n == 0:
            return results
        remote = ray.remote(max_retries=self.max_retries, retry_exceptions=False,
                            num_cpus=self.cpus_per_task)(_ray_task)
        payload = ray.put(cloudpickle.dumps((fn, tuple(shared))))
        refs = [remote.remote(payload, cloudpickle.dumps(t)) for t in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    i = index[ref]
                    results[i] = self._outcome(ray, ref)
                    if on_result is not None:
                        on_result(i, results[i])
        finally:
            for ref in pending:  # interrupted: stop what is still queued or running
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001, S110 - best effort on the way out
                    pass
        return results

    def _outcome(self, ray, ref) -> Any:
        try:
            msg = pickle.loads(ray.get(ref))
        except KeyboardInterrupt:
            raise
        except ray.exceptions.RayTaskError as exc:  # _ray_task itself failed (unpickling)
            return TaskFailure("exception", f"{type(exc.cause).__name__}: {exc.cause}"
                               if getattr(exc, "cause", None) else str(exc).splitlines()[0],
                               str(exc))
        except Exception as exc:  # noqa: BLE001 - worker or node lost, retries spent
            f = _failure_from(exc, "crash", self.max_retries + 1)
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            return TaskFailure("crash", f"{type(exc).__name__}: {first} (after "
                               f"{self.max_retries + 1} attempt(s))", f.traceback,
                               self.max_retries + 1)
        if msg[0] == "ok":
            return msg[1]
        if msg[0] == "interrupt":
            raise KeyboardInterrupt("a task raised KeyboardInterrupt in a Ray worker")
        return TaskFailure("exception", msg[1], msg[2])

    def close(self) -> None:
        """Stop the Ray instance if this executor started it (a cluster is left running)."""
        if self._started_here:
            ray = _import_ray()
            if ray.is_initialized():
                ray.shutdown()
            self._started_here = False


# =======================================================================================
# Choosing one
# =======================================================================================
def make_executor(spec: str | Executor | None = None, *, processes: int | None = None,
                  address: str | None = None) -> Executor:
    """An executor from a name, an instance or None.

    Parameters
    ----------
    spec : {"local", "ray"}, Executor or None
        None or ``"local"``: :class:`LocalExecutor` with ``processes``; ``"ray"``:
        :class:`RayExecutor` at ``address`` (``processes``: the CPUs of a Ray started
        here); an :class:`Executor` is returned as it is.
    processes : int, optional
        Local worker processes (None or 1: this process).
    address : str, optional
        Ray address; only with ``"ray"``.

    Returns
    -------
    Executor
        The caller owns a new one and should :meth:`~Executor.close` it.

    Raises
    ------
    ValueError
        An unknown name, ``address`` without ``"ray"``, or ``processes``/``address``
        beside an :class:`Executor` instance.
    ImportError
        ``"ray"`` without Ray installed.
    """
    if isinstance(spec, Executor):
        if processes is not None or address is not None:
            raise ValueError(f"processes/address: {processes!r}/{address!r} given beside an "
                             f"Executor instance ({spec!r}), which has its own; allowed: None")
        return spec
    if spec is None:
        spec = "local"
    if not isinstance(spec, str) or spec not in EXECUTORS:
        raise ValueError(f"executor: unknown value {spec!r}; allowed: "
                         f"{', '.join(map(repr, EXECUTORS))} or an Executor instance")
    if spec == "local":
        if address is not None:
            raise ValueError(f"address: {address!r} needs executor='ray' (got executor="
                             f"'local'); allowed: None with the local executor")
        return LocalExecutor(processes)
    num_cpus = int(processes) if processes is not None and address is None else None
    if processes is not None and address is not None:
        raise ValueError(f"processes: {processes} sets the CPUs of a Ray started here; a "
                         f"cluster at address={address!r} has its own (allowed: None)")
    return RayExecutor(address=address, num_cpus=num_cpus)


__all__ = ["EXECUTORS", "RAY_INSTALL_HINT", "Executor", "LocalExecutor", "RayExecutor",
           "TaskFailure", "make_executor"]
