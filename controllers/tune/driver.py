"""Tuning one law: :func:`tune` (baselines, search, check on the other fidelity).

:func:`tune` finds the best constant current on each fidelity (:mod:`.objective`),
searches the law's box (:mod:`.space`) on the cheap fidelity with the grid or Optuna
(:mod:`.search`), re-evaluates the best and the derived gains on the check fidelity and
returns a :class:`~controllers.tune.results.TuneResult` that records how to redo it.
Imports the harness, the executors and the other modules of :mod:`controllers.tune`.
"""

from __future__ import annotations

import dataclasses
import shlex
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ces_env.common.validation import choice
from controllers.executors import Executor, make_executor
from controllers.harness import Scenario, evaluate
from controllers.tune.objective import (
    TRAVEL_TOLERANCE,
    Baseline,
    check_objective,
    find_baseline,
    run_means,
    travel_metric,
)
from controllers.tune.results import TuneResult, package_version
from controllers.tune.search import (
    SEARCH_OPTIONS,
    SEARCHES,
    TRIALS_PER_BATCH,
    minimise,
    optuna_minimise,
)
from controllers.tune.space import law_spec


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
    choice("search", search, tuple(SEARCHES))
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
    spec = law_spec(law)
    check_objective(objective)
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
        return [run_means(res.table, name, travel) for name in ctrls]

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
        mt, md = (run_means(res.table, k, travel) for k in ("tuned", "default"))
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
        command=command, version=package_version(),
        wall_s=time.perf_counter() - t_start)
