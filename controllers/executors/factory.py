"""Choosing an executor: :func:`make_executor` from a name, an instance or None.

Imports the two engines (:mod:`controllers.executors.local`,
:mod:`controllers.executors.ray_cluster`; Ray itself only when ``"ray"`` is asked for).
"""

from __future__ import annotations

from controllers.executors.interface import Executor
from controllers.executors.local import LocalExecutor
from controllers.executors.ray_cluster import RayExecutor

#: Names :func:`make_executor` accepts.
EXECUTORS = ("local", "ray")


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
