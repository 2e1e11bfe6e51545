"""Running the benchmark: every controller and the passive sweep on every scenario and
seed, the variance gains, and what the report records of them (:class:`BenchResult`).

May import :mod:`controllers` (the harness, the executors, the laws),
:mod:`controllers.report.config`, :mod:`~controllers.report.agents`,
:mod:`~controllers.report.tables` and :mod:`ces_env`; the agents, the indices and tables,
the files and the report directory are modules of their own.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import platform
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ces_env import roads as _roads
from ces_env.common.provenance import git_revision, jsonable, package_versions
from ces_env.env.config import whole_periods_s
from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.physics.reduction import params_hash, steady_map
from ces_env.tools.frequency import variance_gain
from controllers import PassiveConstant
from controllers.executors import LocalExecutor, TaskFailure, make_executor
from controllers.harness import evaluate, run_time_limit_s
from controllers.report.agent_evaluation import count_runs, run_agent_evaluation
from controllers.report.agents import load_agent, make_agent_controller
from controllers.report.config import (
    REPORT_KIND,
    BenchConfig,
    FrequencySpec,
    ScenarioSpec,
    load_config,
    sweep_name,
)
from controllers.report.tables import compute_indices, summary_table


def progress_bar(total: int, stream: Any = None) -> tqdm:
    """The progress bar of a benchmark run (:mod:`tqdm`): runs done, elapsed, time left.

    Parameters
    ----------
    total : int
        Number of runs and variance gains.
    stream : file-like, optional
        Default ``sys.stderr``.  Not a terminal (a log file): a redraw at most every 10 s.
    """
    stream = stream if stream is not None else sys.stderr
    tty = bool(getattr(stream, "isatty", lambda: False)())
    return tqdm(total=max(int(total), 1), file=stream, desc="ces-bench", unit="run",
                dynamic_ncols=True, mininterval=0.2 if tty else 10.0, smoothing=0.1)


@dataclass
class BenchResult:
    """What :func:`run_bench` returns.

    Attributes
    ----------
    config : BenchConfig
    rows : list of dict
        One per run; ``group`` is ``controller`` or ``passive_sweep``.
    series : dict
        ``(controller, scenario, seed) -> {name: ndarray}`` of the trace scenarios (the
        controllers and the passive reference).
    frequency : dict
        ``name -> FrequencyResponse`` (the reference included).
    frequency_errors : dict
        ``name -> error text`` of variance-gain runs that failed.
    failures : list
        :class:`controllers.harness.RunFailure` of runs that raised.
    controller_params : dict
        ``name -> parameters`` of each controller bound to the first scenario's env.
    env_configs : dict
        ``scenario -> the full EnvConfig`` as a plain mapping.
    valve_map : ces_env.physics.reduction.SteadyMap or None
        The p-Q map of the first scenario's valve.
    meta : dict
        Versions, command, timing.
    agent_evaluation : dict
        The agents on the reserved test roads
        (:func:`controllers.report.agent_evaluation.run_agent_evaluation`); empty without
        agents.
    """

    config: BenchConfig
    rows: list[dict[str, Any]]
    series: dict[tuple[str, str, int], dict[str, np.ndarray]]
    frequency: dict[str, Any]
    frequency_errors: dict[str, str]
    failures: list[Any]
    controller_params: dict[str, dict[str, Any]]
    env_configs: dict[str, dict[str, Any]]
    valve_map: Any
    meta: dict[str, Any]
    agent_evaluation: dict[str, Any] = dataclasses.field(default_factory=dict)

    # -- aggregates ----------------------------------------------------------------------
    @property
    def controller_names(self) -> list[str]:
        """Controllers and agents, in configuration order."""
        return [c.name for c in self.config.controllers] + [a.name for a in self.config.agents]

    def mean(self, metric: str, controller: str, scenario: str) -> float:
        """Mean of ``metric`` over seeds (NaN where no run has it).

        Parameters
        ----------
        metric : str
            A metric column of :attr:`rows` (e.g. ``awk_rms_m_s2``); non-finite values
            are left out.
        controller : str
            A controller name (a sweep run's included).
        scenario : str
            A scenario name.

        Returns
        -------
        float
        """
        vals = [float(r[metric]) for r in self.rows
                if r["controller"] == controller and r["scenario"] == scenario
                and isinstance(r.get(metric), int | float) and math.isfinite(float(r[metric]))]
        return float(np.mean(vals)) if vals else math.nan

    def indices(self) -> dict[str, dict[str, float]]:
        """Indices per controller (module docstring); the sweep's reference is 1."""
        return compute_indices(self)

    @property
    def evaluation_failures(self) -> list[dict[str, Any]]:
        """Failed runs of the agent evaluation section, and agents it could not evaluate."""
        return list(self.agent_evaluation.get("failures", []))

    def summary_text(self) -> str:
        """The terminal summary table (indices, best marked with ``*``)."""
        return summary_table(self)


def _versions(with_agents: bool) -> dict[str, str]:
    pkgs = ["ces-env", "numpy", "scipy", "gymnasium", "control", "numba", "matplotlib"]
    if with_agents:
        pkgs += ["stable-baselines3", "torch"]
    return package_versions(pkgs)


def _env_config_dict(env) -> dict[str, Any]:
    cfg = env.config
    d = jsonable(dataclasses.asdict(cfg))
    d["car_params"] = jsonable(dataclasses.asdict(cfg.car_params))

    d["valve_params_hash"] = params_hash(cfg.valve)
    return d


_PARAM_SKIP = {"car", "rng", "estimator", "inverse_map", "plant", "policy", "spec",
               "last_force_request_n"}


def _controller_params(ctrl, env) -> dict[str, Any]:
    """The public numeric/text attributes of a controller bound to ``env``."""
    ctrl.bind(env)
    out: dict[str, Any] = {"class": type(ctrl).__name__}
    for k, v in vars(ctrl).items():
        if k.startswith("_") or k in _PARAM_SKIP:
            continue
        if isinstance(v, int | float | str | bool | tuple | list | dict | np.ndarray) \
                or v is None:
            out[k] = jsonable(v)
    if getattr(ctrl, "estimator", None) is not None:
        out["estimator"] = type(ctrl.estimator).__name__
    return out


def _frequency_duration_s(fspec: FrequencySpec) -> float:
    """Simulated length of each variance-gain episode [s] (one per frequency)."""
    f = np.asarray(fspec.freq_hz, float)
    periods = np.maximum(1, np.round(fspec.measure_s * f))
    return whole_periods_s(_roads.DEFAULT_LEAD_IN_M / fspec.speed_m_s + fspec.settle_s
                           + float(np.max(periods / f)) + 1.0,
                           fspec.env.get("control_period_s"))


def _frequency_task(name: str, ctrl: Any, fspec: FrequencySpec,
                    initial_current_a: float | None):
    """Variance gain of one controller (runs in a worker process)."""
    try:
        f = np.asarray(fspec.freq_hz, float)
        dur = _frequency_duration_s(fspec)
        env = SemiActiveQuarterCarEnv(fidelity=fspec.fidelity, action_mode="amperes",
                                      episode_duration_s=dur, **copy.deepcopy(fspec.env))
        ctrl.bind(env)

        class _Policy:
            def __init__(self) -> None:
                self.initial_current_a = initial_current_a

            def reset(self) -> None:
                ctrl.reset(seed=0)

            def __call__(self, obs, info):
                return ctrl.action(obs, info)

        resp = variance_gain(_Policy(), f, amplitude_m=fspec.amplitude_m,
                             speed_m_s=fspec.speed_m_s, settle_s=fspec.settle_s,
                             measure_s=fspec.measure_s, label=name, env=env)
        return name, resp, None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - reported, the others kept (SystemExit too)
        return name, None, f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"


def _build_controllers(config: BenchConfig, agent_models: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {c.name: c.build() for c in config.controllers}
    for a in config.agents:
        out[a.name] = make_agent_controller(a, *agent_models[a.name])
    return out


def _sweep_controllers(config: BenchConfig) -> dict[str, Any]:
    return {sweep_name(i): PassiveConstant(float(i), name=sweep_name(i))
            for i in config.sweep_currents_a}


def run_bench(config: BenchConfig | None = None, *, progress: bool | tqdm = False,
              agent_models: Mapping[str, Any] | None = None,
              argv: Sequence[str] | None = None, executor: Any = None,
              run_timeout_s: float | None = None) -> BenchResult:
    """Run the benchmark: every controller and the passive sweep on every scenario and
    seed, and the variance gains.

    Parameters
    ----------
    config : BenchConfig, optional
        Default :func:`load_config` (the shipped set).
    progress : bool or tqdm.tqdm
        True: a progress bar on stderr (:func:`progress_bar`); a ``tqdm`` bar: advanced
        by one per run and variance gain (and left open).
    agent_models : mapping, optional
        ``agent name -> (model, algo)`` of agents already loaded (anything with
        ``predict`` and ``action_space``); the others are loaded with :func:`load_agent`.
    argv : sequence of str, optional
        The command line, recorded in the report.
    executor : {"local", "ray"} or controllers.executors.Executor, optional
        Where the runs and the variance gains run (:mod:`controllers.executors`): None or
        ``"local"``, ``config.processes`` local worker processes; ``"ray"``, Ray tasks on
        a local Ray started here (all CPUs) and stopped at the end, or on the Ray this
        process already runs; an Executor instance (e.g. ``RayExecutor(address="auto")``),
        used and left open.  Trained agents loaded from their paths run there too, each
        agent in runs of its own (never in a group with a law or another agent), with
        one torch thread per worker
        (:data:`controllers.executors.interface.WORKER_TORCH_THREADS`); a worker
        rebuilds an agent from its path.  Agents given in ``agent_models`` (objects in
        memory, which need not pickle) run in this process, without crash isolation
        or time limit.  The rows are the same, bit for bit, whatever the executor (the
        ``wall_s`` timings aside).
    run_timeout_s : float, optional
        Wall-time limit of each run [s] (:func:`controllers.harness.evaluate`); a
        variance gain gets it once per frequency.  None: the default
        (:func:`controllers.harness.run_time_limit_s`) on worker processes and Ray,
        none in this process (``processes`` 1); a number with ``processes`` 1: the runs
        go to one worker process.

    Returns
    -------
    BenchResult
        A run that raises, whose worker dies, or that runs over its time limit is kept
        as a failure row (a variance gain: in ``frequency_errors``); the others are
        unaffected.

    Raises
    ------
    ValueError
        A ``run_timeout_s`` that is not a number > 0.
    """
    if run_timeout_s is not None:
        from ces_env.common.validation import positive

        run_timeout_s = positive("run_timeout_s", run_timeout_s, "s")
    config = config or load_config()
    local = executor is None or executor == "local"
    ex = make_executor(executor, processes=config.processes if local else None)
    bar = progress if isinstance(progress, tqdm) else (
        progress_bar(_n_tasks(config)) if progress else None)
    try:
        return _run_bench(config, bar, agent_models, argv, ex, run_timeout_s)
    finally:
        if bar is not None and bar is not progress:
            bar.close()
        if ex is not executor:
            ex.close()


def _n_tasks(config: BenchConfig) -> int:
    """Runs and variance gains of a benchmark (the length of its progress bar)."""
    names = [c.name for c in config.controllers] + [a.name for a in config.agents]
    n_sweep = len({sweep_name(i) for i in config.sweep_currents_a})
    n_runs = sum(len(s.seeds) for s in config.scenarios) * (len(names) + n_sweep)
    f = config.frequency
    n_freq = sum(f.controllers is None or n in f.controllers for n in names) + 1
    return n_runs + (n_freq if f.enabled else 0)


def _advance(bar: tqdm | None, label: str) -> None:
    """One more task done: ``label`` shown beside the bar."""
    if bar is not None:
        bar.set_postfix_str(label, refresh=False)
        bar.update(1)


def _run_bench(config: BenchConfig, bar: tqdm | None,
               agent_models: Mapping[str, Any] | None, argv: Sequence[str] | None,
               ex: Any, run_timeout_s: float | None = None) -> BenchResult:
    t_start = time.time()
    t0 = time.perf_counter()
    models = dict(agent_models or {})
    for a in config.agents:
        if a.name not in models:
            models[a.name] = load_agent(a)
    ctrls = _build_controllers(config, models)
    sweep = _sweep_controllers(config)
    # Group scenarios by (seeds, traces): one evaluate call per group.
    groups: dict[tuple[tuple[int, ...], bool], list[ScenarioSpec]] = {}
    for s in config.scenarios:
        groups.setdefault((s.seeds, s.traces), []).append(s)
    fspec = config.frequency
    f_names = [n for n in ctrls if fspec.controllers is None or n in fspec.controllers]

    def tick(done, total, row):
        _advance(bar, f"{row['controller']} | {row['scenario']} | seed {row['seed']}")

    rows: list[dict[str, Any]] = []
    series: dict[tuple[str, str, int], dict[str, np.ndarray]] = {}
    failures: list[Any] = []
    everyone = {**ctrls, **sweep}
    # Trained agents loaded from their paths run on the executor like the laws (a worker
    # rebuilds one from its path, with one torch thread), each in runs of its own: an agent
    # that crashes, exits or hangs costs its own runs only.  Agents handed over in memory
    # (agent_models) need not pickle: they run in this process.  Everyone sees the same
    # roads either way (seeds).
    agents = {a.name: ctrls[a.name] for a in config.agents}
    in_memory = {n: c for n, c in agents.items() if n in (agent_models or {})}
    pooled = {n: c for n, c in everyone.items() if n not in agents}
    here = LocalExecutor(1)
    batches = [(pooled, ex, run_timeout_s)]
    batches += [({n: c}, ex, run_timeout_s) for n, c in agents.items() if n not in in_memory]
    batches.append((in_memory, here, None))
    for (seeds, traces), scens in groups.items():
        for subset, engine, limit in batches:
            if not subset:
                continue
            res = evaluate(subset, [s.scenario for s in scens], list(seeds), executor=engine,
                           progress=tick, keep_series=traces, run_timeout_s=limit)
            for r in res.table.rows:
                group = "passive_sweep" if r["controller"] in sweep else "controller"
                rows.append({"group": group, **r})
            failures.extend(res.failures)
            for key, ser in res.series.items():
                if key[0] in ctrls or key[0] == config.reference_name:  # + the grey ref.
                    series[key] = ser
    order = {s.name: k for k, s in enumerate(config.scenarios)}
    cidx = {n: k for k, n in enumerate(everyone)}
    rows.sort(key=lambda r: (r["group"] != "controller", order[r["scenario"]],
                             cidx[r["controller"]], r["seed"]))
    t_runs = time.perf_counter() - t0

    # Variance gains (map fidelity by default), on the executor (agents here).
    freq: dict[str, Any] = {}
    ferr: dict[str, str] = {}
    t1 = time.perf_counter()
    if fspec.enabled:
        ref = config.reference_name
        fresh = _build_controllers(config, models)  # unbound copies for the workers
        tasks = [(n, fresh[n], _initial_current(fresh[n])) for n in f_names]
        tasks.append((ref, _sweep_controllers(config)[ref], float(config.reference_current_a)))
        tasks = [(n, c, fspec, i0) for n, c, i0 in tasks]
        serial = [t for t in tasks if t[0] in in_memory]  # need not pickle: here
        pooled_tasks = [t for t in tasks if t[0] not in in_memory]
        # the time limit: one run's per frequency (none in this process unless asked)
        n_f = len(fspec.freq_hz)
        f_limit = (None if ex.in_process and run_timeout_s is None else n_f * (
            run_timeout_s if run_timeout_s is not None
            else run_time_limit_s(_frequency_duration_s(fspec))))
        results = []
        for engine, batch, limit in ((ex, pooled_tasks, f_limit), (here, serial, None)):
            def done(k, out, batch=batch):
                _advance(bar, f"variance gain {batch[k][0]}")

            outs = engine.map_groups(_frequency_task, batch, on_result=done, timeout_s=limit)
            for (n, _, _, _), out in zip(batch, outs, strict=True):
                if isinstance(out, TaskFailure):
                    out = (n, None, f"{out.error}\n{out.traceback}")
                results.append(out)
        for name, resp, err in results:
            if resp is not None:
                freq[name] = resp
            else:
                ferr[name] = err
        order_f = [n for n in f_names if n in freq] + [ref]
        freq = {n: freq[n] for n in order_f if n in freq}
    t_freq = time.perf_counter() - t1

    # The agents on the reserved test roads (issue 21), on the same executor.
    evaluation: dict[str, Any] = {}
    t2 = time.perf_counter()
    if config.agents and config.agent_evaluation.enabled:
        if bar is not None:
            bar.total += count_runs(config.agent_evaluation, config.agents)
            bar.refresh()

        def tick_eval(done, total, row):
            _advance(bar, f"agent evaluation | {row['controller']} | {row['scenario']} | "
                          f"seed {row['seed']}")

        evaluation = run_agent_evaluation(config.agent_evaluation, config.agents,
                                          executor=ex, progress=tick_eval,
                                          run_timeout_s=run_timeout_s)
    t_eval = time.perf_counter() - t2

    # Parameters: the full EnvConfig of every scenario, controllers bound to the first.
    env_configs = {}
    first_env = None
    for s in config.scenarios:
        env = s.scenario.make_env()
        env_configs[s.name] = _env_config_dict(env)
        first_env = first_env or env
    fresh = _build_controllers(config, models)
    params = {}
    for n, c in fresh.items():
        try:
            params[n] = _controller_params(c, first_env)
        except Exception as exc:  # noqa: BLE001 - recorded, not fatal
            params[n] = {"error": f"{type(exc).__name__}: {exc}"}
    for a in config.agents:
        params[a.name].update({"path": str(Path(a.path).resolve()), "algo": fresh[a.name].algo,
                               "normalised_actions": fresh[a.name].normalised,
                               "bundle": Path(a.path).is_dir()})
    vmap = None
    try:
        cfg = first_env.config
        vmap = steady_map(cfg.valve, cache_dir=cfg.map_cache_dir)
    except Exception as exc:  # noqa: BLE001 - the report goes on without the map
        ferr["valve_map"] = f"{type(exc).__name__}: {exc}"
    meta = {
        "kind": REPORT_KIND,
        "title": config.title,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t_start)),
        "command": list(argv) if argv is not None else None,
        "config_source": config.source,
        "versions": _versions(bool(config.agents)),
        "git_revision": git_revision(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "processes": config.processes,
        "executor": ex.describe(),
        "seeds": list(config.seeds),
        "wall_s": {"runs": t_runs, "frequency": t_freq, "agent_evaluation": t_eval,
                   "total": time.perf_counter() - t0},
        "n_runs": len(rows),
    }
    return BenchResult(config, rows, series, freq, ferr, failures, params, env_configs, vmap,
                       meta, evaluation)


def _initial_current(ctrl) -> float | None:
    c = getattr(ctrl, "current_a", None)
    return float(c) if isinstance(c, int | float) else None
