"""The Ray executor: tasks as Ray remote tasks on a local Ray or an existing cluster.

Ray is imported only here, and only when a :class:`RayExecutor` is made (``pip install
"ces-env[scale]"``); the core package imports without it.  An address where no cluster
answers fails in one line (:class:`RayConnectionError`) within
:data:`CONNECT_TIMEOUT_S`, before any run; without an address a fresh local Ray is
started (``ray.init(address="local")``), never one another program left running (unless
``RAY_ADDRESS`` names it).  Imports :mod:`controllers.executors.interface` (and Ray,
lazily).
"""

from __future__ import annotations

import math
import os
import pickle
import socket
import time
from collections.abc import Callable, Sequence
from typing import Any

from controllers.executors.interface import (
    Executor,
    TaskFailure,
    failure_from,
    limit_worker_threads,
    task_limits,
    task_message,
    timeout_failure,
)

#: How to install Ray (the ``scale`` extra).
RAY_INSTALL_HINT = 'pip install "ces-env[scale]"'

#: Longest wait [s] for a cluster's address to accept a connection (checked before
#: ``ray.init``, which can retry for minutes).
CONNECT_TIMEOUT_S = 10.0


class RayConnectionError(ConnectionError, ValueError):
    """No Ray cluster answers at the address (a ``ConnectionError`` and a ``ValueError``).

    Parameters
    ----------
    address : str
        The address asked for.
    reason : str
        One line: what was tried and what happened.

    Attributes
    ----------
    address, reason : str
        As given; the message is ``address '<address>': <reason>``.
    """

    def __init__(self, address: str, reason: str) -> None:
        self.address = address
        self.reason = reason
        super().__init__(f"address {address!r}: {reason}")

    def __reduce__(self):  # picklable with its two fields
        return (type(self), (self.address, self.reason))


def _host_port(text: str) -> tuple[str, int] | None:
    """``HOST:PORT`` (``[v6]:PORT``) as (host, port); None when it is not of that form."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        return None
    return host, int(port)


def check_address(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Check that something accepts connections at a Ray address, within ``timeout_s``.

    ``"auto"`` is resolved as Ray resolves it (``RAY_ADDRESS``, then the cluster ``ray
    start`` left on this machine); ``ray://HOST:PORT`` and ``HOST:PORT`` are tried with a
    TCP connection (also at the address Ray uses for this machine's own host names).

    Parameters
    ----------
    address : str
        ``"auto"``, ``"HOST:PORT"`` or ``"ray://HOST:PORT"`` (``"local"``, a new local
        Ray, passes unchecked).
    timeout_s : float
        The longest wait, all attempts together [s].

    Raises
    ------
    RayConnectionError
        Not of those forms, no cluster found (``"auto"``), or nothing accepts a
        connection there within ``timeout_s`` (refused, unreachable, timed out).
    """
    target = address
    if address == "local":  # ray.init starts a new local Ray
        return
    if address == "auto":
        try:
            from ray._private.services import canonicalize_bootstrap_address

            target = canonicalize_bootstrap_address("auto")
        except ConnectionError as exc:
            raise RayConnectionError(address, str(exc).splitlines()[0]) from None
        except Exception:  # noqa: BLE001 - a Ray without this helper: ray.init decides
            return
        if target is None:
            return
    parsed = _host_port(target[len("ray://"):] if target.startswith("ray://") else target)
    if parsed is None:
        raise RayConnectionError(address, "is not auto, HOST:PORT or ray://HOST:PORT "
                                 "(e.g. 127.0.0.1:6379)")
    hosts = [parsed[0]]
    if not target.startswith("ray://"):
        try:  # Ray connects to this machine's own names at its node address
            from ray._private.services import resolve_ip_for_localhost

            hosts.append(resolve_ip_for_localhost(parsed[0]))
        except Exception:  # noqa: BLE001, S110 - the given host is tried anyway
            pass
    deadline = time.monotonic() + float(timeout_s)
    errors = []
    for host in dict.fromkeys(hosts):
        left = deadline - time.monotonic()
        if left <= 0:
            break
        try:
            with socket.create_connection((host, parsed[1]), timeout=left):
                return
        except TimeoutError:
            errors.append(f"{host}:{parsed[1]}: no answer")
        except OSError as exc:
            errors.append(f"{host}:{parsed[1]}: {exc.strerror or exc}")
    raise RayConnectionError(address, (
        f"no Ray cluster answers ({'; '.join(errors) or 'no time left'}; waited up to "
        f"{float(timeout_s):g} s): start one with `ray start --head` or check the address"))


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"the 'ray' executor needs Ray, which is not installed: "
                          f"{RAY_INSTALL_HINT}  ({exc})") from None
    return ray


def _ray_task(payload: bytes, task: bytes, threads: int = 1) -> bytes:
    """Body of a Ray task: everything pickled by us, so results are plain objects.

    ``threads``: the torch threads of the task (its ``cpus_per_task``).
    """
    limit_worker_threads(threads)

    def call() -> Any:
        fn, shared = pickle.loads(payload)
        args = pickle.loads(task)
        return fn(*shared, *args)

    return task_message(call)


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
    RayConnectionError
        Nothing answers at ``address`` within :data:`CONNECT_TIMEOUT_S`
        (:func:`check_address`); a ``ValueError`` too.

    Notes
    -----
    Without ``address`` and with no Ray running in this process, a new local Ray is
    started (``address="local"``): a cluster another program left running on this
    machine is never joined, unless the ``RAY_ADDRESS`` environment variable names it.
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
        if address is not None:
            check_address(address)  # and when nothing answers at the address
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
            else:  # a fresh local Ray, not a cluster left running (unless RAY_ADDRESS)
                kw.setdefault("address", None if os.environ.get("RAY_ADDRESS") else "local")
                if self.num_cpus is not None:
                    kw["num_cpus"] = self.num_cpus
            try:
                ray.init(**kw)
            except Exception as exc:
                if self.address is None:
                    raise
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                raise RayConnectionError(self.address, f"ray.init failed: "
                                         f"{type(exc).__name__}: {first}") from None
            self._started_here = True
        return ray

    def connect(self) -> RayExecutor:
        """Start or join Ray now (otherwise done by the first :meth:`map_groups`).

        Returns
        -------
        RayExecutor
            ``self``.

        Raises
        ------
        RayConnectionError
            ``ray.init`` failed at the given address.
        """
        self._ray()
        return self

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
                   on_result: Callable[[int, Any], None] | None = None,
                   timeout_s: float | Sequence[float | None] | None = None) -> list[Any]:
        """See :meth:`Executor.map_groups`; a lost worker reruns its task (``max_retries``).

        With a time limit, at most :attr:`workers` tasks are submitted at a time (so a
        task starts when it is submitted, unless other work holds the cluster's CPUs) and
        a task's time counts from its submission; a task over its limit is cancelled
        with ``ray.cancel(force=True)``, which kills its worker process.

        Parameters
        ----------
        fn : callable
            A picklable (module-level) function, unless :attr:`in_process`.
        tasks : sequence of tuple
            The per-task positional arguments.
        shared : sequence
            Positional arguments common to every task (put in the object store once).
        on_result : callable, optional
            ``on_result(index, outcome)`` in this process as each task finishes.
        timeout_s : float or sequence of (float or None), optional
            Wall-time limit of each task [s], counted from its submission: over it, the
            task is a :class:`TaskFailure` of kind ``timeout``.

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
        n = len(tasks)
        limits = task_limits(timeout_s, n)
        ray = self._ray()
        from ray import cloudpickle

        results: list[Any] = [None] * n
        if n == 0:
            return results
        remote = ray.remote(max_retries=self.max_retries, retry_exceptions=False,
                            num_cpus=self.cpus_per_task)(_ray_task)
        payload = ray.put(cloudpickle.dumps((fn, tuple(shared))))
        threads = max(1, int(self.cpus_per_task))
        timed = any(t is not None for t in limits)
        window = max(1, self.workers) if timed else n  # in flight at once
        index: dict[Any, int] = {}
        deadline: dict[Any, float] = {}
        pending: list[Any] = []
        queued = iter(range(n))

        def submit() -> None:
            while len(pending) < window:
                i = next(queued, None)
                if i is None:
                    return
                ref = remote.remote(payload, cloudpickle.dumps(tasks[i]), threads)
                index[ref] = i
                if limits[i] is not None:
                    deadline[ref] = time.monotonic() + limits[i]
                pending.append(ref)

        def finish(ref, outcome) -> None:
            i = index[ref]
            results[i] = outcome
            if on_result is not None:
                on_result(i, outcome)

        try:
            submit()
            while pending:
                due = [deadline[r] for r in pending if r in deadline]
                wait_s = max(0.0, min(due) - time.monotonic()) if due else None
                ready, pending[:] = ray.wait(pending, num_returns=1, timeout=wait_s)
                for ref in ready:
                    finish(ref, self._outcome(ray, ref))
                now = time.monotonic()
                for ref in [r for r in pending if r in deadline and now >= deadline[r]]:
                    pending.remove(ref)
                    try:  # kills the worker process running it
                        ray.cancel(ref, force=True)
                    except Exception:  # noqa: BLE001, S110 - reported as a timeout anyway
                        pass
                    finish(ref, timeout_failure(limits[index[ref]], "its Ray worker process"))
                submit()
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
            f = failure_from(exc, "crash", self.max_retries + 1)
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
