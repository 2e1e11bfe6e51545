"""The Ray executor: tasks as Ray remote tasks on a local Ray or an existing cluster.

Ray is imported only here, and only when a :class:`RayExecutor` is made (``pip install
"ces-env[scale]"``); the core package imports without it.  Imports
:mod:`controllers.executors.interface` (and Ray, lazily).
"""

from __future__ import annotations

import math
import pickle
from collections.abc import Callable, Sequence
from typing import Any

from controllers.executors.interface import Executor, TaskFailure, failure_from, task_message

#: How to install Ray (the ``scale`` extra).
RAY_INSTALL_HINT = 'pip install "ces-env[scale]"'


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"the 'ray' executor needs Ray, which is not installed: "
                          f"{RAY_INSTALL_HINT}  ({exc})") from None
    return ray


def _ray_task(payload: bytes, task: bytes) -> bytes:
    """Body of a Ray task: everything pickled by us, so results are plain objects."""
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
        """See :meth:`Executor.map_groups`; a lost worker reruns its task (``max_retries``).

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

        Returns
        -------
        list
            Per task, in task order: the function's return value, or a
            :class:`TaskFailure`.
        """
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
