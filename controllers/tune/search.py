"""The optimisers of the gain tuning: a grid and local refinement, or Optuna's TPE.

Both minimise a function of bounded variables (:class:`~controllers.tune.space.Variable`)
that evaluates a *batch* of points at once, so a grid or an Optuna batch runs as one
harness call: :func:`minimise` (a coarse grid over the unit cube, then
:func:`scipy.optimize.minimize_scalar` or bounded Nelder-Mead, :mod:`scipy.optimize`) and
:func:`optuna_minimise` (Optuna's seeded TPE sampler, asked in fixed-size batches).  They
know nothing of laws or roads.  Imports numpy, scipy and (lazily) Optuna.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from controllers.tune.space import Variable

#: Objective value of a set of gains with a run that raised or that the env terminated:
#: finite (the local searches need ordered, finite values) and far above any real one.
FAILURE_VALUE = 1.0e6
#: Search options (grid points per variable, most refinement evaluations) by dimension.
SEARCH_OPTIONS = {"full": {1: (9, 12), 2: (5, 25)}, "quick": {1: (5, 6), 2: (3, 10)}}
#: Search methods: the grid and local refinement (:func:`minimise`), or Optuna's TPE
#: (:func:`optuna_minimise`).
SEARCHES = ("grid", "optuna")
#: Gain sets Optuna proposes per harness call (a search option: not the worker count).
TRIALS_PER_BATCH = 4


@dataclass
class SearchResult:
    """What :func:`minimise` returns.

    Attributes
    ----------
    best : dict
        The best point found, ``{variable name: value}``.
    value : float
        Its objective value.
    history : list of (dict, float)
        Every distinct point evaluated and its value, in order.
    """

    best: dict[str, float]
    value: float
    history: list[tuple[dict[str, float], float]]

    @property
    def n_evaluations(self) -> int:
        """Distinct points evaluated."""
        return len(self.history)


def minimise(fun: Callable[[list[dict[str, float]]], Sequence[float]],
             variables: Sequence[Variable], *, grid_points: int | None = None,
             max_refine_evals: int | None = None, xatol: float = 5e-3,
             progress: Callable[[str], None] | None = None) -> SearchResult:
    """Minimise a function of bounded variables: a coarse grid, then a local refinement.

    Parameters
    ----------
    fun : callable
        ``fun(points) -> values``: evaluates a batch (list of ``{name: value}``) at once,
        so the grid stage can run as one harness call.
    variables : sequence of Variable
        The box (one or two variables; more work but the grid grows as ``n^d``).
    grid_points : int, optional
        Grid points per variable, the box's ends included (>= 3); default
        :data:`SEARCH_OPTIONS` ``"full"``.
    max_refine_evals : int, optional
        Most evaluations of the refinement (>= 0); default as ``grid_points``.
    xatol : float
        Tolerance of the refinement, as a fraction of each variable's (log) range.
    progress : callable, optional
        Gets a line of text per evaluation batch.

    Returns
    -------
    SearchResult
        The best point of the whole history (grid included), which is never outside the
        box.

    Notes
    -----
    One variable: the grid's best point ``u_k`` brackets the refinement to
    ``[u_{k-1}, u_{k+1}]``, searched by :func:`scipy.optimize.minimize_scalar`
    (``method="bounded"``).  Several: bounded Nelder-Mead from ``u_k`` with an initial
    simplex of half a grid step along each axis.  Repeated points are not re-evaluated.
    """
    from scipy.optimize import minimize, minimize_scalar

    variables = tuple(variables)
    d = len(variables)
    if d < 1:
        raise ValueError("minimise needs at least one variable")
    names = [v.name for v in variables]
    if len(set(names)) != d:
        raise ValueError(f"variable names must be unique, got {names}")
    dflt_n, dflt_r = SEARCH_OPTIONS["full"][min(d, 2)]
    n = dflt_n if grid_points is None else int(grid_points)
    r = dflt_r if max_refine_evals is None else int(max_refine_evals)
    if n < 3:
        raise ValueError(f"grid_points = {n}: need >= 3 per variable")
    if r < 0:
        raise ValueError(f"max_refine_evals = {r}: need >= 0")
    say = progress or (lambda line: None)
    memo: dict[tuple[float, ...], float] = {}
    history: list[tuple[dict[str, float], float]] = []

    def point(u) -> dict[str, float]:
        return {v.name: v.from_unit(x) for v, x in zip(variables, u, strict=True)}

    def batch(us: list[tuple[float, ...]]) -> list[float]:
        keys = [tuple(round(min(max(float(x), 0.0), 1.0), 12) for x in u) for u in us]
        new = list(dict.fromkeys(k for k in keys if k not in memo))
        if new:
            pts = [point(k) for k in new]
            vals = [float(x) for x in fun(pts)]
            if len(vals) != len(pts):
                raise ValueError(f"fun returned {len(vals)} values for {len(pts)} points")
            for k, p, f in zip(new, pts, vals, strict=True):
                f = f if math.isfinite(f) else FAILURE_VALUE
                memo[k] = f
                history.append((p, f))
        return [memo[k] for k in keys]

    def one(u) -> float:
        n_before = len(history)
        f = batch([tuple(np.atleast_1d(u))])[0]
        if len(history) > n_before:
            say(f"refine, evaluation {len(history)}: {format_point(history[-1][0])} -> {f:.5g}")
        return f

    axis = np.linspace(0.0, 1.0, n)
    grid = [tuple(float(x) for x in u) for u in np.array(
        np.meshgrid(*([axis] * d), indexing="ij")).reshape(d, -1).T]
    t0 = time.perf_counter()
    vals = batch(grid)
    k = int(np.argmin(vals))
    say(f"grid of {len(grid)}: best {format_point(point(grid[k]))} -> {vals[k]:.5g} "
        f"({time.perf_counter() - t0:.1f} s)")
    if r > 0:
        if d == 1:
            j = int(round(grid[k][0] * (n - 1)))
            lo, hi = axis[max(j - 1, 0)], axis[min(j + 1, n - 1)]
            minimize_scalar(lambda u: one((u,)), bounds=(float(lo), float(hi)),
                            method="bounded", options={"xatol": xatol, "maxiter": r})
        else:
            x0 = np.array(grid[k])
            h = 0.5 / (n - 1)
            simplex = [x0]
            for i in range(d):
                e = x0.copy()
                e[i] = e[i] + h if e[i] + h <= 1.0 else e[i] - h
                simplex.append(e)
            minimize(one, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * d,
                     options={"initial_simplex": np.array(simplex), "maxfev": r,
                              "xatol": xatol, "fatol": 1e-9})
    best_p, best_f = min(history, key=lambda pf: pf[1])
    return SearchResult(dict(best_p), float(best_f), history)


def format_point(p: Mapping[str, float]) -> str:
    """``name=value, ...`` of a point, for progress lines and tables.

    Parameters
    ----------
    p : mapping of str to float
        Variable name -> value.

    Returns
    -------
    str
        Values to 4 significant digits, in ``p``'s order.
    """
    return ", ".join(f"{k}={v:.4g}" for k, v in p.items())


def optuna_minimise(fun: Callable[[list[dict[str, float]]], Sequence[float]],
                    variables: Sequence[Variable], *, n_trials: int,
                    trials_per_batch: int = TRIALS_PER_BATCH, seed: int = 0,
                    progress: Callable[[str], None] | None = None) -> SearchResult:
    """Minimise a function of bounded variables with Optuna's TPE sampler, in batches.

    Parameters
    ----------
    fun : callable
        As :func:`minimise`: ``fun(points) -> values`` for a batch of points.
    variables : sequence of Variable
        The box; a ``log`` variable is sampled on a log scale.
    n_trials : int
        Points evaluated in all (>= 1).
    trials_per_batch : int
        Points asked before their values are told (one ``fun`` call; >= 1).  Fixed, so
        the search does not depend on how many workers evaluate a batch.
    seed : int
        Seed of the sampler: the same arguments give the same history.
    progress : callable, optional
        Gets a line of text per batch.

    Returns
    -------
    SearchResult
        The best point of the history (non-finite values count as
        :data:`FAILURE_VALUE`).

    Raises
    ------
    ImportError
        Optuna is not installed (``pip install "ces-env[search]"``).
    ValueError
        ``n_trials`` or ``trials_per_batch`` < 1, or no variable.
    """
    try:
        import optuna
    except ImportError:
        raise ImportError('search="optuna" needs Optuna, which is not installed: '
                          'pip install "ces-env[search]"') from None
    variables = tuple(variables)
    if not variables:
        raise ValueError("optuna_minimise needs at least one variable")
    if int(n_trials) < 1:
        raise ValueError(f"n_trials: {n_trials}; allowed: an int >= 1")
    if int(trials_per_batch) < 1:
        raise ValueError(f"trials_per_batch: {trials_per_batch}; allowed: an int >= 1")
    say = progress or (lambda line: None)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=int(seed)))
    history: list[tuple[dict[str, float], float]] = []
    t0 = time.perf_counter()
    while len(history) < int(n_trials):
        k = min(int(trials_per_batch), int(n_trials) - len(history))
        trials = [study.ask() for _ in range(k)]
        pts = [{v.name: float(t.suggest_float(v.name, v.lower, v.upper, log=v.log))
                for v in variables} for t in trials]
        vals = [float(x) for x in fun(pts)]
        if len(vals) != len(pts):
            raise ValueError(f"fun returned {len(vals)} values for {len(pts)} points")
        for t, p, f in zip(trials, pts, vals, strict=True):
            f = f if math.isfinite(f) else FAILURE_VALUE
            study.tell(t, f)
            history.append((p, f))
        best_p, best_f = min(history, key=lambda pf: pf[1])
        say(f"optuna, {len(history)}/{int(n_trials)} trials: best {format_point(best_p)} -> "
            f"{best_f:.5g} ({time.perf_counter() - t0:.1f} s)")
    best_p, best_f = min(history, key=lambda pf: pf[1])
    return SearchResult(dict(best_p), float(best_f), history)
