"""Gain tuning of the semi-active laws on the real valve: ``python -m controllers.tune``.

The textbook defaults of :mod:`controllers.laws` (critical dampings, an equal blend, the
geometric-mean crossover, the full current range) ignore the valve's lag and its
reachable force band.  :func:`tune` finds each law's gains by a search instead, so the
defaults can be re-derived whenever the car or the valve changes:

1. **Baseline.**  The best constant current (:func:`controllers.harness.best_constant_current`,
   the steady-map current grid) on the same roads gives the reference values of the
   objective (:class:`Baseline`).
2. **Search** on the cheap ``map`` fidelity (quasi-static valve) with common random roads:
   every set of gains runs on the same seeds, so differences between gains are not road
   noise.  The gains are mapped onto the unit cube (log scale for the gains that span a
   decade or more, :class:`Variable`); a coarse grid over the whole box picks a start,
   then a bounded local refinement finishes: :func:`scipy.optimize.minimize_scalar`
   (``method="bounded"``, Brent) between the grid neighbours for one gain, bounded
   Nelder-Mead (:func:`scipy.optimize.minimize`) from the best grid point for two
   (:func:`minimise`).  The grid makes the search global enough for the on-off laws,
   whose objectives are not smooth; the refinement gives the last digits cheaply.
3. **Check.**  The best gains, the derived defaults and the baseline are re-evaluated on
   the ``dynamic`` fidelity (the valve with its lag) and both values are reported: a
   ranking that holds on ``map`` but not on ``dynamic`` is a finding, not a bug.

Objectives (:data:`OBJECTIVES`; all are minimised, means over the seeds):

``comfort`` [m/s^2]
    ``J = a_wk (1 + P max(0, x / x_ref - (1 + tol)))``: the Wk-weighted RMS body
    acceleration ``awk_rms_m_s2``, with a penalty once the dynamic travel ``x``
    (``travel_dynamic_rms_m`` where the metrics table has it, else ``deflection_rms_m``)
    exceeds that of the best constant current for comfort, ``x_ref``, by more than
    ``tol = 10 %``.  ``P`` (``penalty_weight``, default 10) makes 1 % of excess travel
    cost 10 % of ``J``: an exterior penalty that keeps the function continuous for the
    local search while acting almost as a hard constraint.
``road_holding`` [-]
    ``J = tyre_load_rms_ratio``, the RMS dynamic tyre load over the static load
    (no travel constraint: stiffer damping, which road holding wants, lowers travel).
``balanced`` [-]
    ``J = (w a_wk / a_ref + (1 - w) F / F_ref) (1 + P max(0, x / x_ref - (1 + tol)))``,
    each metric normalised by its best constant current's value (``a_ref``, ``F_ref``),
    ``w = comfort_share`` (default 0.5), the travel penalty as ``comfort``.

Tuned laws (:data:`LAWS`; the gains are constructor keywords of the law classes):

* ``skyhook`` (:class:`~controllers.laws.SkyhookContinuous`): ``c_sky_n_s_per_m`` in
  0.1-4 x the body's critical damping ``2 sqrt(k_s m_s)``, log scale;
* ``groundhook`` (:class:`~controllers.laws.GroundhookContinuous`): ``c_gnd_n_s_per_m`` in
  0.1-4 x the wheel-hop critical damping ``2 sqrt((k_s + k_t) m_u)``, log scale;
* ``hybrid`` (:class:`~controllers.laws.HybridSkyGround`): ``alpha`` in [0, 1] and a gain
  scale ``s`` in 0.1-4 (log), ``c_sky = s 2 sqrt(k_s m_s)``,
  ``c_gnd = s 2 sqrt((k_s + k_t) m_u)``;
* ``add`` (:class:`~controllers.laws.ADD`): the hard current ``high_current_a`` in
  ``[i_min + 5 % of the range, i_max]`` (ADD has no gain; its one degree of freedom on
  this valve is how hard "hard" is);
* ``sh_add`` (:class:`~controllers.laws.MixedSHADD`): ``crossover_rad_s`` in 0.05-4 x
  ``sqrt(w_body w_hop)`` (log) and ``high_current_a`` as ``add``;
* ``lqr`` (:class:`~controllers.lqr.ClippedLQR`): ``road_holding_weight`` in 1e-3-100 and
  ``travel_weight`` in 1e-3-10 (log), with ``comfort_weight = 1`` (only ratios matter);
* ``passive`` (:class:`~controllers.laws.PassiveConstant`): ``current_a`` over the current
  range; not tuned by default, it checks the search against a brute-force grid.

The hybrid's ``alpha`` and its two gains are redundant (the force depends only on
``alpha c_sky`` and ``(1 - alpha) c_gnd``), hence one blend and one scale: every pair of
those products inside the box is reachable, with no flat direction for Nelder-Mead to
wander along.  The objectives of the on-off laws and of the clipped LQR are rough at the
0.1-0.5 % level (switching instants move with the gains), so the last digits of their
refinement lie within that roughness; a best value on a bound of the box is reported
(:attr:`TuneResult.at_bounds`).

Cost: one evaluation is one episode per seed (about 0.2 s per 10-s ``map`` episode on
one core).  On the 2-core development machine, one process, a full run of the six laws
on three 10-s seeds (about 200 evaluations and the two best-constant searches) took
3 min, ``--quick`` 1.6 min; ``--processes 2`` runs the grid batches and the baselines in
parallel, ``--executor ray [--address ADDRESS]`` runs them as Ray tasks
(:mod:`controllers.executors`; the values are the same as a local run's, so the search
takes the same path).  The gains are tuned in ``oracle`` mode unless ``--mode sensors``
is given.

Search (``search=``, ``--search``): ``grid`` (default) is the grid and local refinement
above; ``optuna`` is Optuna's TPE sampler (``pip install "ces-env[search]"``) for
``--trials N`` gain sets (default: the grid search's budget), asked in batches of
``--trials-per-batch`` (default 4) that run as one harness call each, seeded
(``--search-seed``) so a run repeats exactly.  The batch size is a search option, not the
number of workers: the same command gives the same history on a laptop and on a cluster.
Every evaluated set of gains and its value is kept in :attr:`TuneResult.history`, saved
with the best gains in the gains file.

Tuned gains live in ``controllers/data/tuned_gains.json`` (:data:`DEFAULT_GAINS_PATH`,
package data), written by the command line and read by :func:`load_tuned_gains`;
:func:`tuned_default_laws` is :func:`controllers.default_laws` with those gains.
:func:`tune` and the file record the scenario, seeds, objective, search options, the
search history, the package version and the exact command line, so a run can be redone.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import Controller
from controllers.executors import EXECUTORS, Executor, make_executor
from controllers.harness import MetricsTable, Scenario, best_constant_current, evaluate
from controllers.laws import (
    ADD,
    GroundhookContinuous,
    HybridSkyGround,
    MixedSHADD,
    PassiveConstant,
    SkyhookContinuous,
    body_critical_damping,
    sh_add_crossover,
    wheel_critical_damping,
)
from controllers.lqr import ClippedLQR

#: Where the command line writes, and :func:`load_tuned_gains` reads, the tuned gains.
DEFAULT_GAINS_PATH = Path(__file__).resolve().parent / "data" / "tuned_gains.json"
#: Objective names (module docstring).
OBJECTIVES = ("comfort", "road_holding", "balanced")
#: Laws the command line tunes by default (``passive`` is there to check the search).
TUNED_LAWS = ("skyhook", "groundhook", "hybrid", "add", "sh_add", "lqr")
#: Objective value of a set of gains with a run that raised or that the env terminated:
#: finite (the local searches need ordered, finite values) and far above any real one.
FAILURE_VALUE = 1.0e6
#: Travel allowance over the best constant current (comfort and balanced objectives).
TRAVEL_TOLERANCE = 0.10
#: Dynamic-travel metric, and the fallback where the metrics table lacks it.
TRAVEL_METRICS = ("travel_dynamic_rms_m", "deflection_rms_m")
#: Search options (grid points per variable, most refinement evaluations) by dimension.
SEARCH_OPTIONS = {"full": {1: (9, 12), 2: (5, 25)}, "quick": {1: (5, 6), 2: (3, 10)}}
#: Search methods: the grid and local refinement (:func:`minimise`), or Optuna's TPE
#: (:func:`optuna_minimise`).
SEARCHES = ("grid", "optuna")
#: Gain sets Optuna proposes per harness call (a search option: not the worker count).
TRIALS_PER_BATCH = 4
_FORMAT = "ces_env tuned gains v1"


# ---------------------------------------------------------------------------------------
# Search space
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Variable:
    """One search variable and its box.

    Attributes
    ----------
    name : str
        Name (a constructor keyword of the law, or a variable its keywords derive from).
    lower, upper : float
        Bounds, in the variable's unit.
    unit : str
        Unit, for the tables.
    log : bool
        Search ``log(x)`` uniformly (for gains spanning a decade or more).
    """

    name: str
    lower: float
    upper: float
    unit: str = ""
    log: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)
                and self.lower < self.upper):
            raise ValueError(f"Variable {self.name!r}: need finite lower < upper, got "
                             f"[{self.lower}, {self.upper}]")
        if self.log and self.lower <= 0.0:
            raise ValueError(f"Variable {self.name!r}: a log-scale variable needs lower > 0,"
                             f" got {self.lower}")

    def from_unit(self, u: float) -> float:
        """The value at ``u`` in [0, 1] (clipped) of the unit interval."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.lower)
                                  + u * (math.log(self.upper) - math.log(self.lower))))
        return float(self.lower + u * (self.upper - self.lower))

    def to_unit(self, x: float) -> float:
        """Inverse of :meth:`from_unit` (clipped to [0, 1])."""
        if self.log:
            u = (math.log(x) - math.log(self.lower)) / (math.log(self.upper)
                                                         - math.log(self.lower))
        else:
            u = (x - self.lower) / (self.upper - self.lower)
        return min(max(float(u), 0.0), 1.0)


def _identity_kwargs(values: Mapping[str, float], env) -> dict[str, float]:
    return {k: float(v) for k, v in values.items()}


@dataclass(frozen=True)
class LawSpec:
    """How to tune one law.

    Attributes
    ----------
    name : str
        The law's name in :data:`LAWS`, the command line and the gains file.
    cls : type
        The law class.
    variables : callable
        ``variables(env) -> tuple[Variable, ...]``: the search box for the (unwrapped)
        env the law will run on.
    defaults : callable
        ``defaults(env) -> dict``: the constructor keywords the law derives by itself.
    to_kwargs : callable
        ``to_kwargs(values, env) -> dict``: search variables to constructor keywords
        (default: the same names).
    keywords : tuple of str
        Constructor keywords a gains file may set for this law.
    """

    name: str
    cls: type[Controller]
    variables: Callable[[Any], tuple[Variable, ...]]
    defaults: Callable[[Any], dict[str, float]]
    keywords: tuple[str, ...]
    to_kwargs: Callable[[Mapping[str, float], Any], dict[str, float]] = _identity_kwargs

    def check_gains(self, gains: Mapping[str, Any]) -> dict[str, float]:
        """``gains`` as floats; ValueError naming any keyword the law does not take."""
        unknown = sorted(set(gains) - set(self.keywords))
        if unknown:
            raise ValueError(f"law {self.name!r} has no gain(s) {unknown}; its gains are "
                             f"{list(self.keywords)}")
        return {k: float(v) for k, v in gains.items()}

    def make(self, mode: str = "oracle", name: str | None = None,
             **gains: float) -> Controller:
        """A law instance with ``gains`` (constructor keywords; others keep defaults)."""
        kw = self.check_gains(gains)
        return self.cls(**kw, mode=mode, name=name)


def _span(env) -> tuple[float, float]:
    lo, hi = (float(x) for x in env.current_range_a)
    return lo, hi


def _hybrid_kwargs(values: Mapping[str, float], env) -> dict[str, float]:
    car = env.config.car_params
    s = float(values["gain_scale"])
    return {"alpha": float(values["alpha"]),
            "c_sky_n_s_per_m": s * body_critical_damping(car),
            "c_gnd_n_s_per_m": s * wheel_critical_damping(car)}


def _lqr_kwargs(values: Mapping[str, float], env) -> dict[str, float]:
    return {"comfort_weight": 1.0, **_identity_kwargs(values, env)}


def _hard_current(env) -> Variable:
    lo, hi = _span(env)
    return Variable("high_current_a", lo + 0.05 * (hi - lo), hi, "A")


def _one_gain_law(name: str, cls: type, key: str, critical: Callable) -> LawSpec:
    """A law with one damping gain [N s/m], searched on 0.1-4 x ``critical(car)``, log."""
    return LawSpec(
        name, cls,
        lambda env: (Variable(key, 0.1 * critical(env.config.car_params),
                              4.0 * critical(env.config.car_params), "N s/m", log=True),),
        lambda env: {key: critical(env.config.car_params)},
        (key,))


#: The tunable laws (module docstring table).
LAWS: dict[str, LawSpec] = {s.name: s for s in (
    _one_gain_law("skyhook", SkyhookContinuous, "c_sky_n_s_per_m", body_critical_damping),
    _one_gain_law("groundhook", GroundhookContinuous, "c_gnd_n_s_per_m",
                  wheel_critical_damping),
    LawSpec("hybrid", HybridSkyGround,
            lambda env: (Variable("alpha", 0.0, 1.0), Variable("gain_scale", 0.1, 4.0,
                                                               log=True)),
            lambda env: _hybrid_kwargs({"alpha": 0.5, "gain_scale": 1.0}, env),
            ("alpha", "c_sky_n_s_per_m", "c_gnd_n_s_per_m"), _hybrid_kwargs),
    LawSpec("add", ADD, lambda env: (_hard_current(env),),
            lambda env: {"high_current_a": _span(env)[1]},
            ("low_current_a", "high_current_a")),
    LawSpec("sh_add", MixedSHADD,
            lambda env: (Variable("crossover_rad_s",
                                  0.05 * sh_add_crossover(env.config.car_params),
                                  4.0 * sh_add_crossover(env.config.car_params),
                                  "rad/s", log=True), _hard_current(env)),
            lambda env: {"crossover_rad_s": sh_add_crossover(env.config.car_params),
                         "high_current_a": _span(env)[1]},
            ("crossover_rad_s", "low_current_a", "high_current_a")),
    LawSpec("lqr", ClippedLQR,
            lambda env: (Variable("road_holding_weight", 1e-3, 1e2, log=True),
                         Variable("travel_weight", 1e-3, 1e1, log=True)),
            lambda env: {"comfort_weight": env.config.reward.comfort_weight,
                         "road_holding_weight": env.config.reward.road_holding_weight,
                         "travel_weight": env.config.reward.travel_weight},
            ("comfort_weight", "road_holding_weight", "travel_weight", "force_weight"),
            _lqr_kwargs),
    LawSpec("passive", PassiveConstant,
            lambda env: (Variable("current_a", *_span(env), "A"),),
            lambda env: {"current_a": _span(env)[0]}, ("current_a",)),
)}


def _law_spec(name: str) -> LawSpec:
    if name not in LAWS:
        raise ValueError(f"unknown law {name!r}; allowed: {sorted(LAWS)}")
    return LAWS[name]


def _check_objective(name: str) -> str:
    if name not in OBJECTIVES:
        raise ValueError(f"unknown objective {name!r}; allowed: {list(OBJECTIVES)}")
    return name


# ---------------------------------------------------------------------------------------
# The optimiser
# ---------------------------------------------------------------------------------------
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
            say(f"refine, evaluation {len(history)}: {_fmt_point(history[-1][0])} -> {f:.5g}")
        return f

    axis = np.linspace(0.0, 1.0, n)
    grid = [tuple(float(x) for x in u) for u in np.array(
        np.meshgrid(*([axis] * d), indexing="ij")).reshape(d, -1).T]
    t0 = time.perf_counter()
    vals = batch(grid)
    k = int(np.argmin(vals))
    say(f"grid of {len(grid)}: best {_fmt_point(point(grid[k]))} -> {vals[k]:.5g} "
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


def _fmt_point(p: Mapping[str, float]) -> str:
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
        say(f"optuna, {len(history)}/{int(n_trials)} trials: best {_fmt_point(best_p)} -> "
            f"{best_f:.5g} ({time.perf_counter() - t0:.1f} s)")
    best_p, best_f = min(history, key=lambda pf: pf[1])
    return SearchResult(dict(best_p), float(best_f), history)


# ---------------------------------------------------------------------------------------
# Objectives
# ---------------------------------------------------------------------------------------
def travel_metric(table: MetricsTable) -> str:
    """The dynamic-travel column of ``table`` (:data:`TRAVEL_METRICS`, first present)."""
    cols = table.columns
    for name in TRAVEL_METRICS:
        if name in cols:
            return name
    raise ValueError(f"the metrics table has none of {TRAVEL_METRICS}: {cols}")


def _run_means(table: MetricsTable, controller: str, travel: str) -> dict[str, float] | None:
    """Means over seeds of the three metrics; None when any run is not ``ok``."""
    rows = table.where(controller=controller)
    if not len(rows) or any(r.get("status") != "ok" for r in rows):
        return None
    out = {"awk_rms_m_s2": rows.value("awk_rms_m_s2"),
           "tyre_load_rms_ratio": rows.value("tyre_load_rms_ratio"),
           "travel_m": rows.value(travel)}
    return out if all(math.isfinite(v) for v in out.values()) else None


@dataclass
class Baseline:
    """The best constant current on one scenario: the references of the objectives.

    Attributes
    ----------
    fidelity : str
        Valve fidelity it was found on.
    travel_metric : str
        The travel column used (:func:`travel_metric`).
    currents_a : list of float
        The candidates [A].
    metrics : list of dict
        Per candidate, the means over seeds of ``awk_rms_m_s2`` [m/s^2],
        ``tyre_load_rms_ratio`` [-] and ``travel_m`` [m] (None where a run failed).
    comfort_current_a, road_holding_current_a : float
        The best constant current for ``awk_rms_m_s2`` (from
        :func:`~controllers.harness.best_constant_current`) and for
        ``tyre_load_rms_ratio`` [A].
    awk_ref_m_s2, tyre_ref, travel_ref_m : float
        ``a_wk`` of the comfort current, tyre load ratio of the road-holding current, and
        travel of the comfort current (the objectives' ``a_ref``, ``F_ref``, ``x_ref``).
    """

    fidelity: str
    travel_metric: str
    currents_a: list[float]
    metrics: list[dict[str, float] | None]
    comfort_current_a: float
    road_holding_current_a: float
    awk_ref_m_s2: float
    tyre_ref: float
    travel_ref_m: float

    def objective(self, name: str, m: Mapping[str, float] | None, *,
                  penalty_weight: float = 10.0, comfort_share: float = 0.5) -> float:
        """Objective ``name`` (module docstring) of run means ``m`` (None: failed run).

        Returns
        -------
        float
            [m/s^2] for ``comfort``, dimensionless otherwise; :data:`FAILURE_VALUE` for a
            failed run.
        """
        _check_objective(name)
        if m is None:
            return FAILURE_VALUE
        excess = max(0.0, m["travel_m"] / self.travel_ref_m - (1.0 + TRAVEL_TOLERANCE))
        if name == "road_holding":
            return float(m["tyre_load_rms_ratio"])
        if name == "comfort":
            return float(m["awk_rms_m_s2"] * (1.0 + penalty_weight * excess))
        w = float(comfort_share)
        j = (w * m["awk_rms_m_s2"] / self.awk_ref_m_s2
             + (1.0 - w) * m["tyre_load_rms_ratio"] / self.tyre_ref)
        return float(j * (1.0 + penalty_weight * excess))

    def best_value(self, name: str, **options: float) -> tuple[float, float]:
        """(current [A], objective value) of the best constant current for ``name``."""
        vals = [self.objective(name, m, **options) for m in self.metrics]
        k = int(np.argmin(vals))
        return self.currents_a[k], vals[k]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return dataclasses.asdict(self)


def find_baseline(scenario: Scenario, seeds: Sequence[int], *,
                  processes: int | None = None,
                  executor: str | Executor | None = None) -> Baseline:
    """The best constant current on ``scenario`` (:class:`Baseline`).

    Parameters
    ----------
    scenario : Scenario
        Where (its fidelity included).
    seeds : sequence of int
        Road realisations.
    processes : int, optional
        As :func:`controllers.harness.evaluate`.
    executor : {"local", "ray"} or Executor, optional
        As :func:`controllers.harness.evaluate`.
    """
    from ces_env.physics.reduction import reduced_valve

    cfg = scenario.make_env().config
    # the candidates best_constant_current uses by default, given so the rows can be named
    currents = [float(i) for i in reduced_valve(cfg.valve, cfg.damper,
                                                cfg.map_cache_dir).currents_a]
    best, table = best_constant_current(scenario, list(seeds), objective="awk_rms_m_s2",
                                        currents_a=currents, processes=processes,
                                        executor=executor)
    travel = travel_metric(table)
    means = [_run_means(table, PassiveConstant(c).name, travel) for c in currents]
    if all(m is None for m in means):
        raise RuntimeError(f"no constant current ran on {scenario.name!r}")
    k_c = min(range(len(currents)), key=lambda k: abs(currents[k] - best))
    if means[k_c] is None:
        raise RuntimeError(f"the best constant current {best} A has failed runs")
    rh = [m["tyre_load_rms_ratio"] if m else math.inf for m in means]
    k_r = int(np.argmin(rh))
    return Baseline(scenario.fidelity, travel, currents, means, float(best), currents[k_r],
                    means[k_c]["awk_rms_m_s2"], rh[k_r], means[k_c]["travel_m"])


# ---------------------------------------------------------------------------------------
# Tuning one law
# ---------------------------------------------------------------------------------------
@dataclass
class TuneResult:
    """What :func:`tune` returns (and :meth:`save` writes).

    Attributes
    ----------
    law : str
        Name in :data:`LAWS`.
    objective : str
        One of :data:`OBJECTIVES`.
    gains : dict
        Best gains, as constructor keywords of the law class (units in their names).
    fidelity, check_fidelity : str
        Where it searched, where it re-evaluated (None: no check).
    values : dict
        Objective of the best gains by fidelity (``{"map": ..., "dynamic": ...}``):
        [m/s^2] for ``comfort``, dimensionless otherwise.
    default_gains : dict
        The law's derived defaults (what it uses with no gains given).
    default_values : dict
        Objective of the derived defaults by fidelity.
    baseline : dict
        By fidelity: the best constant current of the objective (``current_a``), its
        objective value (``value``) and the :class:`Baseline` fields (``references``).
    metrics : dict
        By fidelity, means over seeds of ``awk_rms_m_s2``, ``tyre_load_rms_ratio``,
        ``travel_m`` for ``"tuned"`` and ``"default"`` gains.
    n_evaluations : int
        Distinct gain sets evaluated in the search (each over every seed).
    history : list of (dict, float)
        The search: gains (constructor keywords) and objective value, in order.
    variables : list of dict
        The search box (:class:`Variable` fields).
    at_bounds : list of str
        Search variables whose best value lies on a bound of the box: the optimum may lie
        outside it (or the law cannot beat the bound's limit, e.g. skyhook tending to the
        softest current), worth a look before the gains become defaults.
    config : dict
        Scenario, seeds, mode, search and objective options: everything :func:`tune` got.
    command : str or None
        The command line that redoes this (None where the scenario has no CLI form).
    version : str
        ``ces_env.__version__``.
    wall_s : float
        Wall time [s].
    """

    law: str
    objective: str
    gains: dict[str, float]
    fidelity: str
    check_fidelity: str | None
    values: dict[str, float]
    default_gains: dict[str, float]
    default_values: dict[str, float]
    baseline: dict[str, dict[str, Any]]
    metrics: dict[str, dict[str, dict[str, float] | None]]
    n_evaluations: int
    history: list[tuple[dict[str, float], float]]
    variables: list[dict[str, Any]]
    at_bounds: list[str]
    config: dict[str, Any]
    command: str | None
    version: str
    wall_s: float = 0.0

    @property
    def value(self) -> float:
        """Objective of the best gains on the search fidelity."""
        return self.values[self.fidelity]

    @property
    def check_value(self) -> float | None:
        """Objective of the best gains on the check fidelity (None: no check)."""
        return None if self.check_fidelity is None else self.values[self.check_fidelity]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (history as lists)."""
        d = dataclasses.asdict(self)
        d["history"] = [[dict(g), float(v)] for g, v in self.history]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TuneResult:
        """Inverse of :meth:`to_dict`; unknown or missing fields raise."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"TuneResult has no field(s) {unknown}")
        kw = dict(d)
        kw["history"] = [(dict(g), float(v)) for g, v in d.get("history", [])]
        return cls(**kw)

    def save(self, path: str | os.PathLike) -> Path:
        """Write JSON atomically (a temp file in the same folder, then ``os.replace``)."""
        return _write_json_atomic(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> TuneResult:
        """Read a file written by :meth:`save`."""
        return cls.from_dict(json.loads(Path(path).read_text()))


def _write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(obj, fh, indent=1, allow_nan=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; the file is package data
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _scenario_config(s: Scenario) -> dict[str, Any]:
    return {"name": s.name, "fidelity": s.fidelity, "duration_s": s.duration_s,
            "road": dict(s.road), "env_kwargs": dict(s.env_kwargs), "discard_s": s.discard_s}


def _scenario_argv(s: Scenario) -> list[str] | None:
    """CLI flags that rebuild ``s`` (None where the CLI cannot express it)."""
    road = dict(s.road)
    if (s.env_kwargs or road.get("kind", "iso8608") != "iso8608"
            or set(road) - {"kind", "road_class", "speed_m_s"}):
        return None
    sc = default_scenario(road_class=road.get("road_class", "C"),
                          speed_m_s=float(road.get("speed_m_s", 20.0)),
                          duration_s=s.duration_s, discard_s=s.discard_s)
    if sc.name != s.name:
        return None
    return ["--road-class", str(road.get("road_class", "C")), "--speed-m-s",
            f"{float(road.get('speed_m_s', 20.0)):g}", "--duration-s", f"{s.duration_s:g}",
            "--discard-s", f"{s.discard_s:g}"]


def default_scenario(*, road_class: str = "C", speed_m_s: float = 20.0,
                     duration_s: float = 10.0, discard_s: float = 1.0) -> Scenario:
    """The tuning scenario: ISO 8608 road (default class C at 20 m/s, 10 s, first second
    left out), as :data:`controllers.harness.DEFAULT_SCENARIO` and
    ``python -m controllers.compare`` build it.

    Parameters
    ----------
    road_class : str
        ISO 8608 class.
    speed_m_s : float
        Speed [m/s]; ``speed * duration`` must be >= 45.5 m (ISO 8608 wavelengths).
    duration_s, discard_s : float
        Episode length and the start left out of the metrics [s].
    """
    return Scenario(name=f"{road_class}-{speed_m_s:g}mps", fidelity="map",
                    duration_s=float(duration_s),
                    road={"kind": "iso8608", "road_class": road_class,
                          "speed_m_s": float(speed_m_s)},
                    discard_s=float(discard_s))


def _package_version() -> str:
    from ces_env import __version__

    return str(__version__)


def tune(law: str, *, scenario: Scenario | None = None, seeds: Sequence[int] = (0, 1, 2),
         objective: str = "comfort", fidelity: str = "map",
         check_fidelity: str | None = "dynamic", mode: str = "oracle",
         grid_points: int | None = None, max_refine_evals: int | None = None,
         quick: bool = False, penalty_weight: float = 10.0, comfort_share: float = 0.5,
         processes: int | None = None, baselines: Mapping[str, Baseline] | None = None,
         progress: Callable[[str], None] | None = None,
         command: str | None = None, executor: str | Executor | None = None,
         search: str = "grid", n_trials: int | None = None,
         trials_per_batch: int = TRIALS_PER_BATCH, search_seed: int = 0) -> TuneResult:
    """Search one law's gains on ``fidelity``, then re-evaluate them on ``check_fidelity``.

    Parameters
    ----------
    law : str
        A key of :data:`LAWS` (ValueError listing them otherwise).
    scenario : Scenario, optional
        Road, duration, discard and env overrides; its fidelity is replaced by
        ``fidelity`` / ``check_fidelity``.  Default :func:`default_scenario` (ISO 8608
        class C at 20 m/s, 10 s, first second left out).
    seeds : sequence of int
        Road realisations, the same for every set of gains (common random numbers).
    objective : {"comfort", "road_holding", "balanced"}
        Module docstring; ValueError listing them otherwise.
    fidelity, check_fidelity : {"map", "dynamic", "linear"}
        Valve fidelity of the search and of the check (None: no check).
    mode : {"oracle", "sensors"}
        The laws' measurement mode.
    grid_points, max_refine_evals : int, optional
        :func:`minimise` options; default :data:`SEARCH_OPTIONS` (``"quick"`` with
        ``quick=True``) for the law's number of variables.
    quick : bool
        Coarser grid and shorter refinement.
    penalty_weight : float
        ``P`` of the travel penalty (module docstring).
    comfort_share : float
        ``w`` of the ``balanced`` objective, in [0, 1].
    processes : int, optional
        Worker processes of the batch evaluations (grid, baseline); as
        :func:`controllers.harness.evaluate`.
    baselines : mapping, optional
        ``{fidelity: Baseline}`` already found on this scenario and these seeds (the
        command line shares them between laws); missing ones are searched.
    progress : callable, optional
        Gets a line of text per evaluation batch.
    command : str, optional
        The command line to record; default the equivalent ``python -m controllers.tune``.
    executor : {"local", "ray"} or Executor, optional
        Where the batch evaluations run (:mod:`controllers.executors`); with None or
        ``"local"``, ``processes`` local workers.  An Executor instance is used and left
        open (share one between laws); one made here is closed at the end.
    search : {"grid", "optuna"}
        The grid and local refinement (:func:`minimise`), or Optuna's TPE sampler
        (:func:`optuna_minimise`, ``pip install "ces-env[search]"``).
    n_trials : int, optional
        Optuna: gain sets evaluated; default the grid search's budget
        (``grid_points ** d + max_refine_evals``).
    trials_per_batch : int
        Optuna: gain sets per harness call (a search option, not the worker count).
    search_seed : int
        Optuna: seed of the sampler.

    Returns
    -------
    TuneResult

    Raises
    ------
    ValueError
        An unknown law, objective, search or executor, or a bad option value.
    """
    if search not in SEARCHES:
        raise ValueError(f"search: unknown value {search!r}; allowed: {list(SEARCHES)}")
    ex = make_executor(executor, processes=processes)
    try:
        return _tune(law, scenario, seeds, objective, fidelity, check_fidelity, mode,
                     grid_points, max_refine_evals, quick, penalty_weight, comfort_share,
                     processes, baselines, progress, command, ex, search, n_trials,
                     trials_per_batch, search_seed)
    finally:
        if ex is not executor:
            ex.close()


def _tune(law, scenario, seeds, objective, fidelity, check_fidelity, mode, grid_points,
          max_refine_evals, quick, penalty_weight, comfort_share, processes, baselines,
          progress, command, ex, search, n_trials, trials_per_batch, search_seed
          ) -> TuneResult:
    t_start = time.perf_counter()
    spec = _law_spec(law)
    _check_objective(objective)
    if not 0.0 <= comfort_share <= 1.0:
        raise ValueError(f"comfort_share = {comfort_share!r} must be in [0, 1]")
    if not penalty_weight >= 0.0:
        raise ValueError(f"penalty_weight = {penalty_weight!r} must be >= 0")
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty")
    base_sc = default_scenario() if scenario is None else scenario
    sc = dataclasses.replace(base_sc, fidelity=fidelity)
    fids = [fidelity] + ([check_fidelity] if check_fidelity not in (None, fidelity) else [])
    say = progress or (lambda line: None)
    opts = {"penalty_weight": float(penalty_weight), "comfort_share": float(comfort_share)}
    bases: dict[str, Baseline] = dict(baselines or {})
    for f in fids:
        if f not in bases:
            t0 = time.perf_counter()
            bases[f] = find_baseline(dataclasses.replace(base_sc, fidelity=f), seeds,
                                     executor=ex)
            say(f"[{law}] baseline on {f}: best constant {bases[f].comfort_current_a:g} A "
                f"(comfort), {bases[f].road_holding_current_a:g} A (road holding) "
                f"({time.perf_counter() - t0:.1f} s)")
    env = sc.make_env()
    variables = spec.variables(env)
    d = len(variables)
    n_dflt, r_dflt = SEARCH_OPTIONS["quick" if quick else "full"][min(d, 2)]
    n = n_dflt if grid_points is None else int(grid_points)
    r = r_dflt if max_refine_evals is None else int(max_refine_evals)
    base = bases[fidelity]

    def run(scen: Scenario, kwargs_list: list[dict[str, float]], batch: bool
            ) -> list[dict[str, float] | None]:
        ctrls = {f"{law}#{k}": spec.make(mode, name=f"{law}#{k}", **kw)
                 for k, kw in enumerate(kwargs_list)}
        res = evaluate(ctrls, scen, seeds, executor=ex if batch else None,
                       keep_series=False)
        travel = travel_metric(res.table)
        return [_run_means(res.table, name, travel) for name in ctrls]

    def fun(points: list[dict[str, float]]) -> list[float]:
        kws = [spec.to_kwargs(p, env) for p in points]
        means = run(sc, kws, batch=len(kws) > 1)
        return [base.objective(objective, m, **opts) for m in means]

    trials = int(n ** d + r) if n_trials is None else int(n_trials)
    if search == "optuna":
        found = optuna_minimise(fun, variables, n_trials=trials,
                                trials_per_batch=trials_per_batch, seed=search_seed,
                                progress=lambda line: say(f"[{law}] {line}"))
    else:
        found = minimise(fun, variables, grid_points=n, max_refine_evals=r,
                         progress=lambda line: say(f"[{law}] {line}"))
    search_name, search = search, found
    gains = spec.to_kwargs(search.best, env)
    history = [(spec.to_kwargs(p, env), v) for p, v in search.history]
    default_gains = {k: float(v) for k, v in spec.defaults(env).items()}
    at_bounds = [v.name for v in variables
                 if not 1e-9 < v.to_unit(search.best[v.name]) < 1.0 - 1e-9]
    if at_bounds:
        say(f"[{law}] note: the best {at_bounds} lie on the bounds of the search box")

    values, default_values, baseline, metrics = {}, {}, {}, {}
    for f in fids:
        scf = dataclasses.replace(base_sc, fidelity=f)
        b = bases[f]
        # the tuned gains and the law with no gains given (its true derived defaults)
        ctrls = {"tuned": spec.make(mode, name="tuned", **gains),
                 "default": spec.cls(mode=mode, name="default")}
        res = evaluate(ctrls, scf, seeds, executor=ex, keep_series=False)
        travel = travel_metric(res.table)
        mt, md = (_run_means(res.table, k, travel) for k in ("tuned", "default"))
        values[f] = b.objective(objective, mt, **opts)
        default_values[f] = b.objective(objective, md, **opts)
        cur, val = b.best_value(objective, **opts)
        baseline[f] = {"current_a": cur, "value": val, "references": b.to_dict()}
        metrics[f] = {"tuned": mt, "default": md}
        say(f"[{law}] {f}: tuned {values[f]:.5g}, default {default_values[f]:.5g}, "
            f"best constant {val:.5g} ({cur:g} A)")
    config = {"scenario": _scenario_config(base_sc), "seeds": seeds, "mode": mode,
              "objective": objective, **opts, "travel_tolerance": TRAVEL_TOLERANCE,
              "grid_points": n, "max_refine_evals": r, "quick": bool(quick),
              "processes": processes, "executor": ex.describe(), "search": search_name}
    if search_name == "optuna":
        config.update({"n_trials": trials, "trials_per_batch": int(trials_per_batch),
                       "search_seed": int(search_seed)})
    if command is None:
        argv = _scenario_argv(base_sc)
        if argv is not None:
            argv = ["--laws", law, "--objective", objective, "--seeds", *map(str, seeds),
                    *argv, "--fidelity", fidelity, "--check-fidelity",
                    str(check_fidelity).lower(), "--mode", mode, "--grid-points", str(n),
                    "--max-refine-evals", str(r), "--penalty-weight", f"{penalty_weight:g}",
                    "--comfort-share", f"{comfort_share:g}"]
            if search_name == "optuna":
                argv += ["--search", "optuna", "--trials", str(trials), "--trials-per-batch",
                         str(int(trials_per_batch)), "--search-seed", str(int(search_seed))]
            command = shlex.join(["python", "-m", "controllers.tune", *argv])
    return TuneResult(
        law=law, objective=objective, gains=gains, fidelity=fidelity,
        check_fidelity=check_fidelity if check_fidelity in fids else None, values=values,
        default_gains=default_gains, default_values=default_values, baseline=baseline,
        metrics=metrics, n_evaluations=search.n_evaluations, history=history,
        variables=[dataclasses.asdict(v) for v in variables], at_bounds=at_bounds,
        config=config,
        command=command, version=_package_version(),
        wall_s=time.perf_counter() - t_start)


# ---------------------------------------------------------------------------------------
# The gains file
# ---------------------------------------------------------------------------------------
def save_tuned_gains(results: Sequence[TuneResult], path: str | os.PathLike, *,
                     command: str | None = None) -> Path:
    """Write the gains file that :func:`load_tuned_gains` reads (atomically).

    Layout: ``{"format", "version", "command", "created_utc", "gains": {law: gains},
    "results": {law: TuneResult fields}}``.
    """
    doc = {"format": _FORMAT, "version": _package_version(), "command": command,
           "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "gains": {r.law: dict(r.gains) for r in results},
           "results": {r.law: r.to_dict() for r in results}}
    return _write_json_atomic(path, doc)


def load_tuned_gains(path: str | os.PathLike | None = None) -> dict[str, dict[str, float]]:
    """The tuned gains, ``{law: {constructor keyword: value}}``.

    Parameters
    ----------
    path : path, optional
        A file written by :func:`save_tuned_gains` (``python -m controllers.tune``).
        Default :data:`DEFAULT_GAINS_PATH`; when that file does not exist, ``{}``.

    Raises
    ------
    FileNotFoundError
        A given ``path`` does not exist.
    ValueError
        Not a gains file, or a law or keyword that :data:`LAWS` does not know.
    """
    p = DEFAULT_GAINS_PATH if path is None else Path(path)
    if path is None and not p.exists():
        return {}
    doc = json.loads(p.read_text())
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise ValueError(f"{p} is not a tuned-gains file (format {_FORMAT!r})")
    return {law: _law_spec(law).check_gains(g) for law, g in doc["gains"].items()}


def tuned_default_laws(mode: str = "oracle", path: str | os.PathLike | None = None,
                       ) -> list[Controller]:
    """:func:`controllers.default_laws` with the tuned gains overriding derived defaults.

    Each law of ``default_laws(mode)`` whose class is tuned in the gains file
    (:func:`load_tuned_gains`) is rebuilt with those gains; the others (passive ends,
    on-off skyhook and groundhook, and every law when there is no file) are unchanged.
    The names stay the default ones, so tables compare like with like.

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        As :func:`controllers.default_laws`.
    path : path, optional
        The gains file; default :data:`DEFAULT_GAINS_PATH`.
    """
    from controllers import default_laws

    tuned = load_tuned_gains(path)
    by_cls = {LAWS[name].cls: name for name in tuned if name != "passive"}
    out = []
    for ctrl in default_laws(mode, tuned=False):
        name = by_cls.get(type(ctrl))
        out.append(ctrl if name is None else LAWS[name].make(mode, name=ctrl.name,
                                                             **tuned[name]))
    return out


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------
#: The objective each law is tuned for by default (the others: ``comfort``): groundhook is
#: a road-holding law (tuned for comfort it runs to its softest bound), the hybrid blends
#: the two (tuned for comfort it becomes pure skyhook, alpha = 1).
LAW_OBJECTIVES: dict[str, str] = {"groundhook": "road_holding", "hybrid": "balanced"}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m controllers.tune``."""
    p = argparse.ArgumentParser(prog="python -m controllers.tune",
                                description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--laws", nargs="+", default=list(TUNED_LAWS), choices=sorted(LAWS),
                   metavar="LAW", help=f"laws to tune, of {sorted(LAWS)}")
    p.add_argument("--objective", default=None, choices=OBJECTIVES,
                   help="one objective for every law (default: each law's own, "
                        f"{LAW_OBJECTIVES}, comfort for the others)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--duration-s", type=float, default=10.0, help="episode length [s]")
    p.add_argument("--discard-s", type=float, default=1.0,
                   help="start of each episode left out of the metrics [s]")
    p.add_argument("--road-class", default="C", help="ISO 8608 class")
    p.add_argument("--speed-m-s", type=float, default=20.0, help="[m/s]")
    p.add_argument("--fidelity", default="map", choices=("map", "dynamic", "linear"))
    p.add_argument("--check-fidelity", default="dynamic",
                   choices=("dynamic", "map", "linear", "none"))
    p.add_argument("--mode", default="oracle", choices=("oracle", "sensors"))
    p.add_argument("--grid-points", type=int, default=None,
                   help="grid points per variable (default by dimension, see --quick)")
    p.add_argument("--max-refine-evals", type=int, default=None)
    p.add_argument("--quick", action="store_true", help="coarser grid, shorter refinement")
    p.add_argument("--penalty-weight", type=float, default=10.0)
    p.add_argument("--comfort-share", type=float, default=0.5)
    p.add_argument("--processes", type=int, default=1,
                   help="local worker processes; with --executor ray, the CPUs of the Ray "
                        "started here")
    p.add_argument("--executor", default="local", choices=EXECUTORS,
                   help="where the batch evaluations run (ray: pip install "
                        "\"ces-env[scale]\")")
    p.add_argument("--address", default=None,
                   help="with --executor ray: a running cluster (auto, HOST:6379); default "
                        "a local Ray started here")
    p.add_argument("--search", default="grid", choices=SEARCHES,
                   help="grid and local refinement, or Optuna TPE (pip install "
                        "\"ces-env[search]\")")
    p.add_argument("--trials", type=int, default=None,
                   help="optuna: gain sets per law (default: the grid search's budget)")
    p.add_argument("--trials-per-batch", type=int, default=TRIALS_PER_BATCH,
                   help="optuna: gain sets per harness call")
    p.add_argument("--search-seed", type=int, default=0, help="optuna: sampler seed")
    p.add_argument("--out", default=str(DEFAULT_GAINS_PATH), help="gains file to write")
    return p


def _table(results: Sequence[TuneResult]) -> str:
    head = ["law", "gains", "map", "dynamic", "default map", "default dyn", "best const",
            "evals", "wall s"]
    body = []
    for r in results:
        cf = r.check_fidelity
        body.append([r.law, _fmt_point(r.gains), f"{r.value:.4g}",
                     "-" if cf is None else f"{r.values[cf]:.4g}",
                     f"{r.default_values[r.fidelity]:.4g}",
                     "-" if cf is None else f"{r.default_values[cf]:.4g}",
                     f"{r.baseline[r.fidelity]['value']:.4g}", str(r.n_evaluations),
                     f"{r.wall_s:.0f}"])
    if results:
        head[2], head[4] = results[0].fidelity, f"default {results[0].fidelity}"
        cf = results[0].check_fidelity
        head[3], head[5] = (cf or "check"), f"default {cf or 'check'}"
    widths = [max(len(h), *(len(b[j]) for b in body)) if body else len(h)
              for j, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: tune the laws, write the gains file, print a table."""
    argv = list(sys.argv[1:] if argv is None else argv)
    a = build_parser().parse_args(argv)
    command = shlex.join(["python", "-m", "controllers.tune", *argv])
    sc = default_scenario(road_class=a.road_class, speed_m_s=a.speed_m_s,
                          duration_s=a.duration_s, discard_s=a.discard_s)
    check = None if a.check_fidelity == "none" else a.check_fidelity
    bases: dict[str, Baseline] = {}
    results: list[TuneResult] = []

    def say(line: str) -> None:
        print(line, flush=True)

    if a.address is not None and a.executor != "ray":
        build_parser().error(f"--address {a.address} needs --executor ray")
    try:
        ex = make_executor(a.executor, address=a.address,
                           processes=None if a.executor == "ray" and
                           (a.address is not None or a.processes == 1) else a.processes)
    except (ImportError, ValueError) as exc:
        build_parser().error(str(exc))

    print(f"tuning {a.laws} for {a.objective or 'each law its own objective'!r} on "
          f"{sc.name}, {a.duration_s:g} s, seeds {a.seeds}, search on {a.fidelity!r}, "
          f"check on {check!r}", flush=True)
    try:
        for law in dict.fromkeys(a.laws):
            objective = a.objective or LAW_OBJECTIVES.get(law, "comfort")
            r = tune(law, scenario=sc, seeds=a.seeds, objective=objective,
                     fidelity=a.fidelity, check_fidelity=check, mode=a.mode,
                     grid_points=a.grid_points, max_refine_evals=a.max_refine_evals,
                     quick=a.quick, penalty_weight=a.penalty_weight,
                     comfort_share=a.comfort_share, baselines=bases, progress=say,
                     command=command, executor=ex, search=a.search, n_trials=a.trials,
                     trials_per_batch=a.trials_per_batch, search_seed=a.search_seed)
            r.config["processes"] = a.processes
            for f in [a.fidelity] + ([check] if check else []):
                if f not in bases:
                    bases[f] = Baseline(**r.baseline[f]["references"])
            results.append(r)
            save_tuned_gains(results, a.out, command=command)
            say(f"[{law}] done in {r.wall_s:.1f} s: {_fmt_point(r.gains)}")
    finally:
        ex.close()
    print(_table(results))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
