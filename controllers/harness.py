"""Evaluation harness: run controllers and policies over scenarios and seeds.

:func:`evaluate` runs every (controller, scenario, seed) episode and returns an
:class:`EvaluationResult`: the time series of each run and a tidy
:class:`MetricsTable` (one row per run, the metrics of
:func:`ces_env.metrics.ride_metrics` plus the episode return and its reward terms).

* Common random numbers: a seed is a road realisation.  Every controller of one
  comparison is run on the same environment with ``reset(seed=seed)``, so all of them
  see the same road (the env draws the road from its seeded ``np_random``).
* Controllers and policies are treated alike (:func:`controllers.base.as_controller`):
  anything with ``predict(obs, deterministic=True)`` is a policy.
* ``processes > 1`` runs the (scenario, seed) groups in worker processes (``fork``
  where available, so compiled numba code and valve maps are inherited);
  ``executor="ray"`` (or any :class:`controllers.executors.Executor`) runs them as Ray
  tasks, on this machine or a cluster.  The table is the same whatever the engine and
  the number of workers: same rows, same order, same values bit for bit (only the
  ``wall_s`` timing column differs).
* A run that raises (any exception but ``KeyboardInterrupt``, ``SystemExit`` included) is
  reported in :attr:`EvaluationResult.failures` with its controller, scenario, seed and
  traceback, and as a row whose ``status`` starts with ``error``; the other runs are
  kept.  A worker process that dies (``os._exit``, a segfault) costs only the runs of the
  (scenario, seed) group it was running: their rows read ``error: WorkerCrashed: ...``
  and a fresh worker runs the remaining groups.  A run the env terminates (physical
  failure) is a row with ``status = "terminated: ..."`` and metrics over what was
  simulated.
* Time limit: every run has one (``run_timeout_s``; default :func:`run_time_limit_s`, far
  above what any valid run needs), and a (scenario, seed) group the sum of its runs'.
  A group still running at its limit has its worker killed: its rows read
  ``error: TimeLimitExceeded: ...`` and the other groups are kept.  In this process
  (``processes <= 1``) a run cannot be stopped safely: there the default limit does not
  apply, and an explicit ``run_timeout_s`` runs the groups in one worker process.
* ``progress=True`` prints one line per finished run to stderr; a callable
  ``progress(done, total, row)`` is called instead.

Why it is over 700 lines: one idea, a run and its row (scenario, episode, metrics, the
tidy table, failures, time limits and the dispatch to the executors); about half of it
is docstrings.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ces_env.common.validation import positive
from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.metrics import ride_metrics
from ces_env.physics.reduction import reduced_valve
from controllers.base import Controller, PolicyController, as_controller
from controllers.executors import Executor, TaskFailure, make_executor
from controllers.laws import PassiveConstant

#: Columns of the time series of one run (all shape (n,), sampled each control period).
SERIES_KEYS: dict[str, str] = {
    "body_acceleration_m_s2": "body_acceleration_m_s2",
    "weighted_body_acceleration_m_s2": "weighted_body_acceleration_m_s2",
    "wheel_acceleration_m_s2": "wheel_acceleration_m_s2",
    "tyre_load_n": "tyre_load_n",
    "tyre_force_dynamic_n": "tyre_force_dynamic_n",
    "deflection_m": "deflection_m",
    "deflection_rate_m_s": "deflection_rate_m_s",
    "damper_force_n": "damper_force_n",
    "gas_force_n": "gas_force_n",
    "current_a": "current_a",
    "current_command_a": "current_command_a",
    "body_velocity_m_s": "body_velocity_m_s",
    "wheel_velocity_m_s": "wheel_velocity_m_s",
    "road_height_m": "road_height_m",
    "reward": "",
}
REWARD_TERMS = ("comfort", "road_holding", "travel", "end_stop", "effort")

#: Default time limit of a run, the fixed part [s]: room for a first numba compilation in
#: a worker (a minute or two on a cold cache) and a loaded machine.
DEFAULT_RUN_TIMEOUT_S = 600.0
#: Default time limit of a run, per simulated second [s/s].  A valid run costs about 0.02
#: s per simulated second (map valve) to 0.5 s (dynamic valve, a rough road) on a 2-core
#: machine; the integrator's work budget ends a run that would cost much more.
RUN_TIMEOUT_S_PER_SIMULATED_S = 60.0


def run_time_limit_s(duration_s: float) -> float:
    """The default wall-time limit of one run of ``duration_s`` simulated seconds.

    ``DEFAULT_RUN_TIMEOUT_S + RUN_TIMEOUT_S_PER_SIMULATED_S * duration_s``: 1200 s for a
    10 s episode, a hundred to thousands of times what a valid run needs.

    Parameters
    ----------
    duration_s : float
        Simulated length of the run [s].

    Returns
    -------
    float
        The limit [s].
    """
    return DEFAULT_RUN_TIMEOUT_S + RUN_TIMEOUT_S_PER_SIMULATED_S * float(duration_s)


# ---------------------------------------------------------------------------------------
# Scenarios
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Scenario:
    """One driving condition of a comparison.

    Attributes
    ----------
    name : str
        Label in the tables.
    fidelity : {"dynamic", "map", "linear"}
        Valve representation (:class:`ces_env.env.config.EnvConfig`).
    duration_s : float
        Episode length [s].  ISO 8608 roads need ``speed * duration >= 45.5 m`` (the
        longest ISO wavelength); shorter ones raise in ``ces_env``.
    road : mapping
        :class:`ces_env.env.config.RoadConfig` fields; default class C at 20 m/s.
    env_kwargs : mapping
        Further :class:`ces_env.env.config.EnvConfig` overrides (car, sensors, reward, ...).
    discard_s : float
        Start of each record left out of the metrics [s] (transient of the fade-in).
    """

    name: str = "C-20mps"
    fidelity: str = "dynamic"
    duration_s: float = 10.0
    road: Mapping[str, Any] = field(default_factory=lambda: {
        "kind": "iso8608", "road_class": "C", "speed_m_s": 20.0})
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    discard_s: float = 1.0

    def make_env(self):
        """A fresh (unwrapped) environment of this scenario, current in amperes."""
        kw = {"fidelity": self.fidelity, "episode_duration_s": self.duration_s,
              "road": dict(self.road), "action_mode": "amperes", **dict(self.env_kwargs)}
        return SemiActiveQuarterCarEnv(**kw)


#: The default scenario: dynamic valve, ISO 8608 class C road at 20 m/s, 10 s.
DEFAULT_SCENARIO = Scenario()


# ---------------------------------------------------------------------------------------
# Tidy table
# ---------------------------------------------------------------------------------------
class MetricsTable:
    """A tidy table: one dict per run (keys = columns), no pandas needed.

    Parameters
    ----------
    rows : iterable of dict
        The rows.
    """

    def __init__(self, rows: Iterable[Mapping[str, Any]] = ()) -> None:
        self.rows: list[dict[str, Any]] = [dict(r) for r in rows]

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    @property
    def columns(self) -> list[str]:
        """All column names, in first-seen order."""
        return list(dict.fromkeys(k for r in self.rows for k in r))

    def column(self, name: str) -> np.ndarray:
        """One column as an array (NaN / None where a row lacks it).

        Parameters
        ----------
        name : str
            The column.

        Returns
        -------
        ndarray
            Float when every value is a number, else object.
        """
        vals = [r.get(name, math.nan) for r in self.rows]
        try:
            return np.array(vals, float)
        except (TypeError, ValueError):
            return np.array(vals, object)

    def where(self, **equal: Any) -> MetricsTable:
        """Rows whose columns equal the given values.

        Parameters
        ----------
        **equal
            Column -> required value.

        Returns
        -------
        MetricsTable

        Raises
        ------
        KeyError
            A column no row of a non-empty table has (a misspelt column would otherwise
            select nothing, and a mean over it be NaN, without a word).
        """
        if self.rows:
            unknown = sorted(set(equal) - set(self.columns))
            if unknown:
                raise KeyError(f"MetricsTable has no column(s) {unknown}; columns: "
                               f"{self.columns}")
        return MetricsTable(r for r in self.rows if all(r.get(k) == v for k, v in equal.items()))

    def value(self, metric: str, **equal: Any) -> float:
        """Mean of ``metric`` over the rows matching ``equal`` (e.g. over seeds).

        Parameters
        ----------
        metric : str
            The column averaged (NaN ignored), in its own unit.
        **equal
            Row selection, as for :meth:`where`.

        Returns
        -------
        float
            NaN when no row matches.
        """
        x = self.where(**equal).column(metric)
        return float(np.nanmean(x)) if x.size else math.nan

    def summary(self, metric: str, by: Sequence[str] = ("controller", "scenario")
                ) -> dict[tuple, float]:
        """Mean of ``metric`` per group of ``by`` columns (over seeds).

        Parameters
        ----------
        metric : str
            The column averaged, in its own unit.
        by : sequence of str
            Grouping columns.

        Returns
        -------
        dict of tuple to float
            Group key -> mean (NaN when every value is NaN).
        """
        groups: dict[tuple, list[float]] = {}
        for r in self.rows:
            groups.setdefault(tuple(r.get(k) for k in by), []).append(
                float(r.get(metric, math.nan)))
        return {k: float(np.nanmean(v)) if not all(map(math.isnan, v)) else math.nan
                for k, v in groups.items()}

    def to_csv(self, path) -> None:
        """Write a CSV file with a header row.

        Parameters
        ----------
        path : str or os.PathLike
            The file.
        """
        import csv

        cols = self.columns
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=cols)
            w.writeheader()
            for r in self.rows:
                w.writerow(r)

    def to_pandas(self):
        """A ``pandas.DataFrame`` (pandas imported only here)."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.columns)

    def format(self, metrics: Sequence[str] = ("awk_rms_m_s2", "tyre_load_rms_ratio",
                                                "travel_dynamic_rms_m",
                                                "ride_height_change_m"),
               by: Sequence[str] = ("controller", "scenario")) -> str:
        """A plain-text table of the means over seeds.

        Parameters
        ----------
        metrics : sequence of str
            The columns shown.
        by : sequence of str
            Grouping columns.

        Returns
        -------
        str
        """
        sums = [self.summary(m, by) for m in metrics]
        keys = list(sums[0]) if sums else []
        head = [*by, *metrics]
        body = [[*map(str, k), *(f"{s[k]:.4g}" for s in sums)] for k in keys]
        widths = [max(len(h), *(len(b[j]) for b in body)) if body else len(h)
                  for j, h in enumerate(head)]
        lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
        lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"MetricsTable({len(self.rows)} rows, columns={self.columns})"


@dataclass
class RunFailure:
    """A run that raised: where, and why.

    Attributes
    ----------
    controller, scenario : str
        Names of the controller and scenario.
    seed : int
        The run's seed.
    error : str
        The exception, as text.
    traceback : str
        The formatted traceback.
    """

    controller: str
    scenario: str
    seed: int
    error: str
    traceback: str


@dataclass
class EvaluationResult:
    """What :func:`evaluate` returns.

    Attributes
    ----------
    table : MetricsTable
        One row per (controller, scenario, seed).
    series : dict
        ``(controller, scenario, seed) -> {name: ndarray}`` (:data:`SERIES_KEYS`, plus
        ``t_s``, ``end_stop`` and, in sensors mode, ``estimated_body_velocity_m_s`` and
        ``estimated_wheel_velocity_m_s``); empty with ``keep_series=False``.
    failures : list of RunFailure
        Runs that raised.
    wall_s : float
        Wall time of the evaluation [s].
    """

    table: MetricsTable
    series: dict[tuple[str, str, int], dict[str, np.ndarray]]
    failures: list[RunFailure]
    wall_s: float


# ---------------------------------------------------------------------------------------
# One episode
# ---------------------------------------------------------------------------------------
def run_episode(env, controller, seed: int, *, reset_options: Mapping[str, Any] | None = None,
                bind: bool = True) -> tuple[dict[str, np.ndarray], str]:
    """Run one episode; return its time series and status (``ok`` / ``terminated: ...``).

    Parameters
    ----------
    env : gymnasium.Env
        A ``ces_env`` environment (any action mode).
    controller : Controller or PolicyController
        Bound to ``env`` here when ``bind`` is true.
    seed : int
        ``env.reset(seed=seed)``: the road realisation.
    reset_options : mapping, optional
        ``env.reset(options=...)``.
    bind : bool
        Bind ``controller`` to ``env`` first.

    Returns
    -------
    series : dict of str to ndarray
    status : str
    """
    u = env.unwrapped
    if bind:
        controller.bind(u)
    obs, info = u.reset(seed=int(seed), options=dict(reset_options) if reset_options else None)
    controller.reset(seed=int(seed), obs=obs, info=info)
    n = u.n_steps
    keys = [k for k, src in SERIES_KEYS.items() if src]
    buf = np.full((len(keys), n), np.nan)
    rew = np.zeros((len(REWARD_TERMS) + 1, n))
    stop = np.zeros(n, bool)
    est = getattr(controller, "estimator", None)
    ebuf = np.full((2, n), np.nan) if est is not None else None
    status = "ok"
    k = 0
    while k < n:
        action = controller.action(obs, info)
        obs, r, term, trunc, info = u.step(action)
        for j, key in enumerate(keys):
            buf[j, k] = info[key]
        rw = info["rewards"]
        rew[0, k] = r
        for j, t in enumerate(REWARD_TERMS):
            rew[j + 1, k] = rw.get(t, 0.0)
        stop[k] = info["bump_stop"] or info["rebound_stop"]
        if ebuf is not None:
            e = est.estimate
            ebuf[0, k] = e["body_velocity"]
            ebuf[1, k] = e["wheel_velocity"]
        k += 1
        if term:
            status = f"terminated: {info.get('failure')}"
            break
        if trunc:
            break
    out = {key: buf[j, :k].copy() for j, key in enumerate(keys)}
    out["t_s"] = u.dt * np.arange(1, k + 1)
    out["reward"] = rew[0, :k].copy()
    for j, t in enumerate(REWARD_TERMS):
        out[f"reward_{t}"] = rew[j + 1, :k].copy()
    out["end_stop"] = stop[:k].copy()
    if ebuf is not None:
        out["estimated_body_velocity_m_s"] = ebuf[0, :k].copy()
        out["estimated_wheel_velocity_m_s"] = ebuf[1, :k].copy()
    return out, status


def episode_metrics(series: Mapping[str, np.ndarray], env, discard_s: float = 0.0
                    ) -> dict[str, float]:
    """:func:`ces_env.metrics.ride_metrics` of one run plus return and reward terms.

    The damper force passed on is the dissipative part (damper force less the gas
    force), so ``damper_energy_j`` is the energy the valve and checks dissipate.  The
    bump and rebound clearances of the env's damper (``config.damper``) are passed on,
    so every row with ride metrics has ``travel_bump_usage`` and ``travel_rebound_usage``
    (peak travel over the free travel to that stop) beside the dynamic travel
    ``travel_dynamic_rms_m`` and the ride-height change ``ride_height_change_m``.

    Parameters
    ----------
    series : mapping of str to ndarray
        The run's time series (:func:`run_episode`).
    env : gymnasium.Env
        The environment it ran on.
    discard_s : float
        Initial transient left out of the metrics [s].

    Returns
    -------
    dict of str to float
    """
    u = env.unwrapped
    t = series["t_s"]
    out: dict[str, float] = {"return": float(np.sum(series["reward"]))}
    for term in REWARD_TERMS:
        out[f"return_{term}"] = float(np.sum(series[f"reward_{term}"]))
    if t.size * u.dt < discard_s + 1.0 + u.dt:
        return out  # too short for the 1 s MTVV window: reward only
    m = ride_metrics(
        t, series["body_acceleration_m_s2"], series["tyre_load_n"], series["deflection_m"],
        u.config.car_params.static_tyre_load_n,
        damper_force=series["damper_force_n"] - series["gas_force_n"],
        deflection_rate=series["deflection_rate_m_s"], current=series["current_a"],
        resistance_ohm=u.config.valve.solenoid.resistance_ohm, end_stop=series["end_stop"],
        bump_clearance_m=u.config.damper.bump_clearance_m,
        rebound_clearance_m=u.config.damper.rebound_clearance_m, discard_s=discard_s)
    out.update(m)
    return out


# ---------------------------------------------------------------------------------------
# The harness
# ---------------------------------------------------------------------------------------
def _named(controllers) -> dict[str, Controller | PolicyController]:
    if isinstance(controllers, Mapping):
        items = list(controllers.items())
        out = {}
        for name, c in items:
            c = as_controller(c)
            c.name = str(name)
            out[str(name)] = c
        return out
    if isinstance(controllers, Controller | PolicyController) or callable(
            getattr(controllers, "predict", None)):
        controllers = [controllers]
    out = {}
    for c in controllers:
        c = as_controller(c)
        if c.name in out:
            raise ValueError(f"two controllers are named {c.name!r}: pass a dict to name them")
        out[c.name] = c
    return out


def _run_group(scenario: Scenario, seed: int, ctrls: dict[str, Any], keep_series: bool,
               env=None) -> list[tuple[dict, dict | None, RunFailure | None]]:
    """All controllers on one (scenario, seed): the same road for each (CRN).

    Any exception of a run but ``KeyboardInterrupt`` (``SystemExit`` included) becomes an
    error row of that run; the other controllers still run.
    """
    results = []
    try:
        if env is None:
            env = scenario.make_env()
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # noqa: BLE001 - reported per run, never lost
        tb = traceback.format_exc()
        for name in ctrls:
            results.append(_error_row(name, scenario, seed, e, tb))
        return results
    for name, ctrl in ctrls.items():
        t0 = time.perf_counter()
        try:
            series, status = run_episode(env, ctrl, seed)
            row = {"controller": name, "scenario": scenario.name, "seed": int(seed),
                   "mode": getattr(ctrl, "mode", "policy"), "fidelity": scenario.fidelity,
                   "status": status, "steps": int(series["t_s"].size)}
            if getattr(ctrl, "observes", None):  # trained agents: what they observe
                row["observes"] = ctrl.observes
            row.update(episode_metrics(series, env, scenario.discard_s))
            row["wall_s"] = time.perf_counter() - t0
            results.append((row, series if keep_series else None, None))
        except KeyboardInterrupt:
            raise
        except BaseException as e:  # noqa: BLE001 - crash isolation (SystemExit too)
            results.append(_error_row(name, scenario, seed, e, traceback.format_exc()))
    return results


def _group_task(ctrls: dict[str, Any], keep_series: bool, scenario: Scenario, seed: int
                ) -> list[tuple[dict, dict | None, RunFailure | None]]:
    """One (scenario, seed) group in a worker (the executors' task function)."""
    return _run_group(scenario, seed, ctrls, keep_series)


def _failed_group(fail: TaskFailure, scenario: Scenario, seed: int, names: Iterable[str],
                  per_run_s: float | None = None) -> list[tuple[dict, None, RunFailure]]:
    """Error rows for every controller of a group whose task produced nothing.

    ``per_run_s``: the time limit of each run [s], said in the error of a group that ran
    over its limit.
    """
    names = list(names)
    error = fail.error
    if fail.kind == "timeout" and per_run_s is not None:
        n = len(names)
        killed = error.rsplit("; ", 1)[-1] if "; " in error else "its worker was killed"
        error = (f"TimeLimitExceeded: exceeded the time limit of {per_run_s:g} s per run "
                 f"({n} run{'s' if n != 1 else ''} of this scenario and seed, "
                 f"{n * per_run_s:g} s in all; {killed})")
    out = []
    for name in names:
        row = {"controller": name, "scenario": scenario.name, "seed": int(seed),
               "fidelity": scenario.fidelity, "status": f"error: {error}"}
        out.append((row, None, RunFailure(name, scenario.name, int(seed), error,
                                          fail.traceback)))
    return out


def _error_row(name, scenario, seed, exc, tb):
    err = f"{type(exc).__name__}: {exc}"
    row = {"controller": name, "scenario": scenario.name, "seed": int(seed),
           "fidelity": scenario.fidelity, "status": f"error: {err}"}
    return row, None, RunFailure(name, scenario.name, int(seed), err, tb)


def _print_progress(done: int, total: int, row: Mapping[str, Any]) -> None:
    awk = row.get("awk_rms_m_s2", math.nan)
    print(f"[{done}/{total}] {row['controller']} | {row['scenario']} | seed {row['seed']}: "
          f"{row['status']}, a_wk {awk:.3f} m/s^2", file=sys.stderr, flush=True)


def evaluate(controllers, scenarios: Scenario | Sequence[Scenario] = DEFAULT_SCENARIO,
             seeds: int | Sequence[int] = (0,), *, processes: int | None = None,
             executor: str | Executor | None = None,
             progress: bool | Callable[[int, int, dict], None] = False,
             keep_series: bool = True,
             run_timeout_s: float | None = None) -> EvaluationResult:
    """Run every (controller, scenario, seed) episode and tabulate the metrics.

    Parameters
    ----------
    controllers : Controller, policy, sequence of them, or dict name -> one of them
        Laws of :mod:`controllers` and/or objects with ``predict(obs, deterministic)``.
    scenarios : Scenario or sequence of Scenario
        Default :data:`DEFAULT_SCENARIO`.
    seeds : int or sequence of int
        Road realisations; every controller sees the same ones.  An int ``n`` means
        ``range(n)``.
    processes : int, optional
        Worker processes for the (scenario, seed) groups; None or 1: in this process.
        With ``executor="ray"``: the CPUs of a Ray started here.
    executor : {"local", "ray"} or Executor, optional
        Where the groups run (:mod:`controllers.executors`): None or ``"local"``, this
        process or ``processes`` local workers; ``"ray"``, Ray tasks (a local Ray started
        on demand and stopped afterwards, or the one this process already runs); an
        :class:`~controllers.executors.Executor` instance (e.g.
        ``RayExecutor(address="auto")``), used and left open.
    progress : bool or callable
        True: a line per run on stderr; a callable gets ``(done, total, row)``.
    keep_series : bool
        Keep the time series of every run (about 1.4 MB per 10 s run at 1 kHz).
    run_timeout_s : float, optional
        Wall-time limit of each run [s]; a (scenario, seed) group gets the sum of its
        runs' limits, and one still running then is killed (its rows ``error:
        TimeLimitExceeded: ...``).  None: :func:`run_time_limit_s` of the scenario's
        duration on worker processes and Ray, no limit in this process (a run there
        cannot be stopped safely).  A number with ``processes <= 1``: the groups run in
        one worker process, so the controllers must pickle.

    Returns
    -------
    EvaluationResult
        Rows, series and failures in (scenario, seed, controller) order whatever the
        executor and the order in which the groups finished.

    Raises
    ------
    ValueError
        Duplicate names, an unknown ``executor``, ``processes`` beside an Executor, or a
        ``run_timeout_s`` that is not a number > 0.
    ImportError
        ``executor="ray"`` without Ray (``pip install "ces-env[scale]"``).
    """
    t0 = time.perf_counter()
    if run_timeout_s is not None:
        run_timeout_s = positive("run_timeout_s", run_timeout_s, "s")
    ctrls = _named(controllers)
    scens = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    names = [s.name for s in scens]
    if len(set(names)) != len(names):
        raise ValueError(f"scenario names must be unique, got {names}")
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    groups = [(s, seed) for s in scens for seed in seed_list]
    total = len(groups) * len(ctrls)
    report = _print_progress if progress is True else (progress or None)
    ex = make_executor(executor, processes=processes)
    owned = ex is not executor
    per_group: list[list | None] = [None] * len(groups)
    done = [0]
    per_run = [run_timeout_s if run_timeout_s is not None else run_time_limit_s(s.duration_s)
               for s, _ in groups]

    def on_result(k: int, out: Any) -> None:
        s, seed = groups[k]
        res = (_failed_group(out, s, seed, ctrls, per_run[k]) if isinstance(out, TaskFailure)
               else out)
        per_group[k] = res
        if report:
            for row, _, _ in res:
                done[0] += 1
                report(done[0], total, row)

    try:
        if ex.in_process and run_timeout_s is None:  # no limit: a run here cannot be stopped
            envs: dict[int, Any] = {}

            def run_here(ctrls_, keep, s, seed):
                if id(s) not in envs:  # one env per scenario, reset per seed
                    try:
                        envs[id(s)] = s.make_env()
                    except Exception:  # noqa: BLE001 - reported by _run_group
                        envs[id(s)] = None
                return _run_group(s, seed, ctrls_, keep, envs[id(s)])

            ex.map_groups(run_here, groups, shared=(ctrls, keep_series), on_result=on_result)
        else:
            ex.map_groups(_group_task, groups, shared=(ctrls, keep_series),
                          on_result=on_result,
                          timeout_s=[len(ctrls) * t for t in per_run])
    finally:
        if owned:
            ex.close()
    rows: list[dict] = []
    series: dict[tuple[str, str, int], dict[str, np.ndarray]] = {}
    failures: list[RunFailure] = []
    for res in per_group:
        for row, ser, fail in res or ():
            rows.append(row)
            if ser is not None:
                series[(row["controller"], row["scenario"], row["seed"])] = ser
            if fail is not None:
                failures.append(fail)
    return EvaluationResult(MetricsTable(rows), series, failures, time.perf_counter() - t0)


def best_constant_current(scenario: Scenario = DEFAULT_SCENARIO,
                          seeds: int | Sequence[int] = (0,), *,
                          objective: str = "awk_rms_m_s2",
                          currents_a: Sequence[float] | None = None,
                          processes: int | None = None,
                          executor: str | Executor | None = None,
                          run_timeout_s: float | None = None
                          ) -> tuple[float, MetricsTable]:
    """The constant current that minimises ``objective`` (mean over seeds).

    Parameters
    ----------
    scenario : Scenario
        Where to search.
    seeds : int or sequence of int
        Road realisations (the same for every current).
    objective : str
        A column of the metrics table to minimise (e.g. ``awk_rms_m_s2``,
        ``tyre_load_rms_ratio``, or ``return`` negated by the caller).
    currents_a : sequence of float, optional
        Candidates [A]; default the steady-map current grid of the valve (0.3-1.6 A in
        0.1 A steps for the default valve).
    processes : int, optional
        As :func:`evaluate`.
    executor : {"local", "ray"} or Executor, optional
        As :func:`evaluate`.
    run_timeout_s : float, optional
        Wall-time limit of each run [s], as :func:`evaluate`.

    Returns
    -------
    best_current_a : float
    table : MetricsTable
        The rows of all candidates (controller names ``passive_<i>A``).
    """
    if currents_a is None:
        cfg = scenario.make_env().config
        currents_a = reduced_valve(cfg.valve, cfg.damper, cfg.map_cache_dir).currents_a
    cands = [PassiveConstant(float(i)) for i in currents_a]
    res = evaluate(cands, scenario, seeds, processes=processes, executor=executor,
                   keep_series=False, run_timeout_s=run_timeout_s)
    means = [res.table.value(objective, controller=c.name) for c in cands]
    if all(math.isnan(m) for m in means):
        raise RuntimeError(f"no candidate produced {objective!r}: {res.failures}")
    k = int(np.nanargmin(means))
    return float(cands[k].current_a), res.table
