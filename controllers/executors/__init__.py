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
  normally or by an exception, so no worker outlives a run.  A task still running at
  its time limit (``timeout_s``) has its worker killed (SIGKILL) and is a
  :class:`TaskFailure` of kind ``timeout``; with a limit, ``processes <= 1`` runs the
  tasks in one worker process (a task in this process cannot be stopped safely).
* :class:`RayExecutor` (``"ray"``): the tasks are Ray remote tasks on ``ray.init(address)``
  (a new local Ray started on demand when no address is given and none is running in
  this process, never a cluster left running; or an existing cluster: ``ray start
  --head`` then ``address="auto"`` or ``"HOST:6379"``; an address where nothing answers
  raises :class:`RayConnectionError` within ``CONNECT_TIMEOUT_S``).
  A lost worker or node reruns its tasks (Ray's ``max_retries``, system failures only:
  ``retry_exceptions=False``); a task still failing is a :class:`TaskFailure`.  With a
  time limit at most :attr:`~Executor.workers` tasks are in flight, each timed from its
  submission (a fresh worker's imports and the retries included) and cancelled with
  ``force=True`` (its worker killed) at the limit.
  Ray is imported only here, lazily: the core package imports without it
  (``pip install "ces-env[scale]"`` installs it).

Every worker keeps torch to one thread
(:data:`~controllers.executors.interface.WORKER_TORCH_THREADS`; a Ray task to its
``cpus_per_task``): workers, one per core, do not oversubscribe the cores,
and a worker forked from a process that used torch never enters an OpenMP parallel
region (which would hang after a fork).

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

Modules: :mod:`~controllers.executors.interface` (:class:`Executor`,
:class:`TaskFailure`), :mod:`~controllers.executors.local` (:class:`LocalExecutor`),
:mod:`~controllers.executors.ray_cluster` (:class:`RayExecutor`) and
:mod:`~controllers.executors.factory` (:func:`make_executor`); this ``__init__`` only
re-exports their public names.
"""

from controllers.executors.factory import EXECUTORS, make_executor
from controllers.executors.interface import Executor, TaskFailure
from controllers.executors.local import LocalExecutor
from controllers.executors.ray_cluster import (
    RAY_INSTALL_HINT,
    RayConnectionError,
    RayExecutor,
)

__all__ = ["EXECUTORS", "RAY_INSTALL_HINT", "Executor", "LocalExecutor",
           "RayConnectionError", "RayExecutor", "TaskFailure", "make_executor"]
