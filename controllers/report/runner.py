"""Running the benchmark: agents, the harness calls, variance gains, indices and tables."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
import traceback
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.report.config import (
    _LOWER_IS_BETTER,
    AGENT_ALGOS,
    INDEX_COLUMNS,
    REPORT_KIND,
    SCENARIO_METRICS,
    AgentSpec,
    BenchConfig,
    ConfigError,
    FrequencySpec,
    ScenarioSpec,
    load_config,
    sweep_name,
)


# =======================================================================================
# Agents (stable-baselines3, loaded lazily)
# =======================================================================================
def _sb3_algo_from_zip(path: str) -> str | None:
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        mod = data.get("policy_class", {}).get("__module__", "")
    except Exception:  # noqa: BLE001 - fall back to trying the algorithms
        return None
    for algo in AGENT_ALGOS:
        if f".{algo.lower()}." in f".{mod}.":
            return algo
    return None


def load_agent(spec: AgentSpec):
    """Load an agent bundle or a saved stable-baselines3 model (imports torch).

    Parameters
    ----------
    spec : AgentSpec
        ``path`` a bundle directory (``ces-train``, :mod:`controllers.agent`): the
        model with its normalisation statistics and control period; or a bare ``.zip``,
        which runs with raw observations at the scenario's period (a warning says so).

    Returns
    -------
    model : controllers.agent.AgentBundle or stable_baselines3 model
    algo : str

    Raises
    ------
    ConfigError
        The file is missing, stable-baselines3 is not installed, or no algorithm loads it.
    """
    p = Path(spec.path)
    if p.is_dir():
        from controllers.agent import is_bundle, load_bundle

        if not is_bundle(p):
            raise ConfigError(f"agent {spec.name!r}: {spec.path} is a directory but not an "
                              "agent bundle (no agent.json)")
        try:
            bundle = load_bundle(p)
        except (ValueError, ImportError) as exc:
            raise ConfigError(f"agent {spec.name!r}: {exc}") from None
        return bundle, bundle.algo
    if not p.is_file():
        raise ConfigError(f"agent {spec.name!r}: no file {spec.path!r}")
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise ConfigError("an agent needs stable-baselines3: pip install 'ces-env[rl]'"
                          ) from None
    algos = [spec.algo] if spec.algo else []
    guess = _sb3_algo_from_zip(spec.path)
    algos += [a for a in ([guess] if guess else []) + list(AGENT_ALGOS) if a not in algos]
    errors = []
    for algo in algos:
        try:
            return getattr(sb3, algo).load(spec.path, device="cpu"), algo
        except Exception as exc:  # noqa: BLE001 - try the next algorithm
            errors.append(f"{algo}: {type(exc).__name__}: {exc}")
            if spec.algo:
                break
    raise ConfigError(f"agent {spec.name!r}: {spec.path} does not load as "
                      f"{'/'.join(algos)}: " + "; ".join(errors))


def make_agent_controller(spec: AgentSpec, model: Any = None, algo: str | None = None):
    """A :class:`controllers.PolicyController` for a trained agent.

    A bundle (:class:`controllers.agent.AgentBundle`) is played by
    :class:`controllers.agent.AgentController`: its saved normalisation, its control
    period (held inside the scenario's), and a ``mode`` (what it observes) in each row.
    A bare model: the agent's action space decides how its actions are read
    (:func:`controllers.base.infer_action_mode`): Box(-1, 1) is the environment's
    ``normalised`` mode (mapped linearly onto the current range by the environment's own
    mapping), Box(i_min, i_max) amperes; anything else is refused; it sees raw
    observations and decides every scenario period, which a warning states.  The
    controller pickles as its path (worker processes reload it).

    Parameters
    ----------
    spec : AgentSpec
    model : object, optional
        An already loaded model (anything with ``predict`` and ``action_space``); default
        :func:`load_agent`.
    algo : str, optional
        Recorded in the report.

    Raises
    ------
    ConfigError
        The model's action space is not a CES current command.
    """
    from controllers.base import PolicyController

    class AgentController(PolicyController):
        """A trained agent (see :func:`make_agent_controller`)."""

        def __init__(self, spec: AgentSpec, model: Any, algo: str | None) -> None:
            super().__init__(model, name=spec.name)
            self.spec, self.algo = spec, algo

        def __reduce__(self):
            return (make_agent_controller, (self.spec, None, self.algo))

    if model is None:
        model, algo = load_agent(spec)
    from controllers.agent import AgentBundle
    from controllers.agent import AgentController as BundleController

    try:
        if isinstance(model, AgentBundle):
            return BundleController(model, name=spec.name)
        ctrl = AgentController(spec, model, algo)
    except ValueError as exc:
        raise ConfigError(f"agent {spec.name!r}: {exc}") from None
    if Path(spec.path).suffix == ".zip" and Path(spec.path).is_file():
        ctrl.warning = (f"{spec.path} is a bare model, not a ces-train bundle: no "
                        "observation-normalisation statistics and no training control "
                        "period are known, so it sees raw observations and decides every "
                        "scenario period; if it was trained with VecNormalize or at another "
                        "period its figures are wrong (save agents as bundles: ces-train)")
        warnings.warn(ctrl.warning, stacklevel=2)
    return ctrl


# =======================================================================================
# Running
# =======================================================================================
class ProgressBar:
    """A text progress bar on a stream (a line per 5 % when it is not a terminal).

    Parameters
    ----------
    total : int
        Number of units of work.
    stream : file-like
        Default ``sys.stderr``.
    width : int
        Characters of the bar.
    """

    def __init__(self, total: int, stream: Any = None, width: int = 28) -> None:
        self.total = max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.done = 0
        self.t0 = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_pct = -100.0

    def update(self, n: int = 1, label: str = "") -> None:
        """Advance by ``n`` units and redraw."""
        self.done = min(self.done + n, self.total)
        frac = self.done / self.total
        el = time.perf_counter() - self.t0
        eta = el / frac - el if frac > 0 else math.nan
        bar = "#" * int(round(frac * self.width))
        line = (f"[{bar:<{self.width}}] {self.done}/{self.total} {100 * frac:3.0f}%  "
                f"{el:5.0f} s elapsed, ~{eta:3.0f} s left  {label}")
        if self._tty:
            self.stream.write("\r" + line[:150].ljust(150))
            if self.done >= self.total:
                self.stream.write("\n")
        elif 100 * frac - self._last_pct >= 5 or self.done >= self.total:
            self._last_pct = 100 * frac
            self.stream.write(line + "\n")
        self.stream.flush()


@dataclass
class BenchResult:
    """What :func:`run_bench` returns.

    Attributes
    ----------
    config : BenchConfig
    rows : list of dict
        One per run; ``group`` is ``controller`` or ``passive_sweep``.
    series : dict
        ``(controller, scenario, seed) -> {name: ndarray}`` of the trace scenarios.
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

    # -- aggregates ----------------------------------------------------------------------
    @property
    def controller_names(self) -> list[str]:
        """Controllers and agents, in configuration order."""
        return [c.name for c in self.config.controllers] + [a.name for a in self.config.agents]

    def mean(self, metric: str, controller: str, scenario: str) -> float:
        """Mean of ``metric`` over seeds (NaN where no run has it)."""
        vals = [float(r[metric]) for r in self.rows
                if r["controller"] == controller and r["scenario"] == scenario
                and isinstance(r.get(metric), int | float) and math.isfinite(float(r[metric]))]
        return float(np.mean(vals)) if vals else math.nan

    def indices(self) -> dict[str, dict[str, float]]:
        """Indices per controller (module docstring); the sweep's reference is 1."""
        return compute_indices(self)

    def summary_text(self) -> str:
        """The terminal summary table (indices, best marked with ``*``)."""
        return summary_table(self)


def _versions(with_agents: bool) -> dict[str, str]:
    import importlib.metadata as md

    pkgs = ["ces-env", "numpy", "scipy", "gymnasium", "control", "numba", "matplotlib"]
    if with_agents:
        pkgs += ["stable-baselines3", "torch"]
    out = {"python": platform.python_version()}
    for p in pkgs:
        try:
            out[p] = md.version(p)
        except md.PackageNotFoundError:
            out[p] = "not installed"
    return out


def _git_revision() -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                             text=True, timeout=5)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, capture_output=True, text=True, timeout=5)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def _jsonable(x: Any) -> Any:
    """Plain JSON types: numpy to lists/floats, NaN/inf to None, tuples to lists."""
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, int | str | bool) or x is None:
        return x
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return _jsonable(dataclasses.asdict(x))
    return repr(x)


def _env_config_dict(env) -> dict[str, Any]:
    cfg = env.config
    d = _jsonable(dataclasses.asdict(cfg))
    d["car_params"] = _jsonable(dataclasses.asdict(cfg.car_params))
    from ces_env.physics.reduction import params_hash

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
            out[k] = _jsonable(v)
    if getattr(ctrl, "estimator", None) is not None:
        out["estimator"] = type(ctrl.estimator).__name__
    return out


def _frequency_task(name: str, ctrl: Any, fspec: FrequencySpec,
                    initial_current_a: float | None):
    """Variance gain of one controller (runs in a worker process)."""
    from ces_env import roads as _roads
    from ces_env.env.single import SemiActiveQuarterCarEnv
    from ces_env.tools.frequency import variance_gain

    try:
        f = np.asarray(fspec.freq_hz, float)
        periods = np.maximum(1, np.round(fspec.measure_s * f))
        dur = (_roads.DEFAULT_LEAD_IN_M / fspec.speed_m_s + fspec.settle_s
               + float(np.max(periods / f)) + 1.0)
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
    from controllers import PassiveConstant

    return {sweep_name(i): PassiveConstant(float(i), name=sweep_name(i))
            for i in config.sweep_currents_a}


def run_bench(config: BenchConfig | None = None, *, progress: bool | ProgressBar = False,
              agent_models: Mapping[str, Any] | None = None,
              argv: Sequence[str] | None = None, executor: Any = None) -> BenchResult:
    """Run the benchmark: every controller and the passive sweep on every scenario and
    seed, and the variance gains.

    Parameters
    ----------
    config : BenchConfig, optional
        Default :func:`load_config` (the shipped set).
    progress : bool or ProgressBar
        True: a progress bar on stderr.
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
        used and left open.  Trained agents always run in this process (torch is not
        fork-safe).  The rows are the same, bit for bit, whatever the executor (the
        ``wall_s`` timings aside).

    Returns
    -------
    BenchResult
        A run that raises, or whose worker dies, is kept as a failure row; the others are
        unaffected.
    """
    from controllers.executors import make_executor

    config = config or load_config()
    local = executor is None or executor == "local"
    ex = make_executor(executor, processes=config.processes if local else None)
    try:
        return _run_bench(config, progress, agent_models, argv, ex)
    finally:
        if ex is not executor:
            ex.close()


def _run_bench(config: BenchConfig, progress: bool | ProgressBar,
               agent_models: Mapping[str, Any] | None, argv: Sequence[str] | None,
               ex: Any) -> BenchResult:
    from controllers.executors import LocalExecutor, TaskFailure
    from controllers.harness import evaluate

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
    n_runs = sum(len(v) * len(k[0]) for k, v in groups.items()) * (len(ctrls) + len(sweep))
    fspec = config.frequency
    f_names = [n for n in ctrls if fspec.controllers is None or n in fspec.controllers]
    n_freq = (len(f_names) + 1) if fspec.enabled else 0
    bar = progress if isinstance(progress, ProgressBar) else (
        ProgressBar(n_runs + n_freq) if progress else None)

    def tick(done, total, row):
        if bar is not None:
            bar.update(1, f"{row['controller']} | {row['scenario']} | seed {row['seed']}")

    rows: list[dict[str, Any]] = []
    series: dict[tuple[str, str, int], dict[str, np.ndarray]] = {}
    failures: list[Any] = []
    everyone = {**ctrls, **sweep}
    # Trained agents (torch) run in this process: torch is not fork-safe, a forked worker
    # that runs a policy can deadlock.  Everyone sees the same roads either way (seeds).
    agents = {a.name: ctrls[a.name] for a in config.agents}
    pooled = {n: c for n, c in everyone.items() if n not in agents}
    here = LocalExecutor(1)
    for (seeds, traces), scens in groups.items():
        for subset, engine in ((pooled, ex), (agents, here)):
            if not subset:
                continue
            res = evaluate(subset, [s.scenario for s in scens], list(seeds), executor=engine,
                           progress=tick, keep_series=traces)
            for r in res.table.rows:
                group = "passive_sweep" if r["controller"] in sweep else "controller"
                rows.append({"group": group, **r})
            failures.extend(res.failures)
            for key, ser in res.series.items():
                if key[0] in ctrls:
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
        serial = [t for t in tasks if t[0] in agents]  # torch: not in forked workers
        pooled_tasks = [t for t in tasks if t[0] not in agents]
        results = []
        for engine, batch in ((ex, pooled_tasks), (here, serial)):
            def done(k, out, batch=batch):
                if bar is not None:
                    bar.update(1, f"variance gain {batch[k][0]}")

            outs = engine.map_groups(_frequency_task, batch, on_result=done)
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
        from ces_env.physics.reduction import steady_map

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
        "git_revision": _git_revision(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "processes": config.processes,
        "executor": ex.describe(),
        "seeds": list(config.seeds),
        "wall_s": {"runs": t_runs, "frequency": t_freq,
                   "total": time.perf_counter() - t0},
        "n_runs": len(rows),
    }
    return BenchResult(config, rows, series, freq, ferr, failures, params, env_configs, vmap,
                       meta)


# =======================================================================================
# The output directory of a command-line run: a lock, and what killed runs left behind
# =======================================================================================
def _stale_dirs(out: Path) -> list[Path]:
    """Remove the hidden directories earlier runs to ``out`` left beside it.

    ``.<name>.partial-*`` (a report being written when its run was killed) are deleted;
    ``.<name>.old-*`` (the previous report, moved aside by ``--overwrite`` just before the
    new one replaced it) is moved back to ``out`` when ``out`` is missing (the newest
    one), else deleted.  Symbolic links and files are left alone.

    Returns
    -------
    list of Path
        What was removed or restored.
    """
    parent = out.parent
    partial, old = f".{out.name}.partial-", f".{out.name}.old-"
    try:
        entries = [p for p in parent.iterdir() if p.is_dir() and not p.is_symlink()]
    except OSError:
        return []
    done: list[Path] = []
    for p in entries:
        if p.name.startswith(partial):
            shutil.rmtree(p, ignore_errors=True)
            done.append(p)
    olds = sorted((p for p in entries if p.name.startswith(old)),
                  key=lambda p: p.stat().st_mtime, reverse=True)
    if olds and not out.exists() and not out.is_symlink():
        os.replace(olds[0], out)
        done.append(olds.pop(0))
    for p in olds:
        shutil.rmtree(p, ignore_errors=True)
        done.append(p)
    return done


@contextlib.contextmanager
def report_dir_lock(out: str | os.PathLike) -> Iterator[list[Path]]:
    """Hold the folder of a report directory for one run; first clean up stale leftovers.

    Every ``ces-bench`` run holds a shared ``flock`` on the folder that holds ``out``
    for its whole length.  A run that can take it exclusively first is the only one
    there, so the hidden directories of earlier runs to ``out`` (``.<name>.partial-*``,
    ``.<name>.old-*``: left by a run killed with SIGKILL or a power cut, which no
    ``finally`` can clean) are stale and are removed (:func:`_stale_dirs`); while another
    run holds the folder they are left alone.  Where locks are not available (no
    ``fcntl``, a file system without ``flock``) nothing is cleaned.

    Parameters
    ----------
    out : path-like
        The report directory (need not exist).

    Yields
    ------
    list of Path
        The directories removed (or restored to ``out``).
    """
    out = Path(out)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield []
        return
    try:
        fd = os.open(out.parent if str(out.parent) else ".", os.O_RDONLY)
    except OSError:  # no folder yet: nothing can be stale there
        yield []
        return
    try:
        cleaned: list[Path] = []
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # another run holds it (or no flock here): leave everything
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_SH)
        else:
            try:
                cleaned = _stale_dirs(out)
            finally:
                fcntl.flock(fd, fcntl.LOCK_SH)
        yield cleaned
    finally:
        os.close(fd)


def _initial_current(ctrl) -> float | None:
    c = getattr(ctrl, "current_a", None)
    return float(c) if isinstance(c, int | float) else None


# =======================================================================================
# Indices and tables
# =======================================================================================
def compute_indices(result: BenchResult) -> dict[str, dict[str, float]]:
    """Indices per controller and for the sweep (see the module docstring).

    Returns
    -------
    dict
        ``name -> {index key of INDEX_COLUMNS: value}``; NaN where not available.
    """
    from ces_env.tools.frequency import band_indices

    cfg = result.config
    ref = cfg.reference_name
    ride = [s.name for s in cfg.scenarios if not s.is_event]
    events = [s.name for s in cfg.scenarios if s.is_event]
    names = result.controller_names + cfg.sweep_names

    def rel(metric, c, scens):
        vals = []
        for s in scens:
            r = result.mean(metric, ref, s)
            x = result.mean(metric, c, s)
            if r > 0 and math.isfinite(x):
                vals.append(x / r)
        return float(np.mean(vals)) if vals else math.nan

    def absmean(metric, c, scens):
        vals = [result.mean(metric, c, s) for s in scens]
        vals = [v for v in vals if math.isfinite(v)]
        return float(np.mean(vals)) if vals else math.nan

    out = {}
    fref = result.frequency.get(ref)
    for c in names:
        d = {"comfort": rel("awk_rms_m_s2", c, ride),
             "road_holding": rel("tyre_load_rms_ratio", c, ride),
             "travel": rel("travel_dynamic_rms_m", c, ride),
             "event_vdv": rel("vdv_m_s175", c, events),
             "J_comfort": math.nan, "J_road_holding": math.nan,
             "awk_rms_m_s2": absmean("awk_rms_m_s2", c, ride),
             "current_rms_a": absmean("current_rms_a", c, [s.name for s in cfg.scenarios])}
        resp = result.frequency.get(c)
        if resp is not None and fref is not None:
            try:
                bi = band_indices(resp, fref)
                d["J_comfort"], d["J_road_holding"] = bi["comfort"], bi["road_holding"]
            except ValueError:
                pass
        out[c] = d
    return out


def best_of(indices: Mapping[str, Mapping[str, float]], names: Sequence[str]
            ) -> dict[str, set[str]]:
    """Per index column, the controller(s) with the lowest finite value.

    ``current_rms_a`` is not ranked (a cost, not a goal).
    """
    best: dict[str, set[str]] = {}
    for key in INDEX_COLUMNS:
        if key == "current_rms_a":
            best[key] = set()
            continue
        vals = {n: indices[n][key] for n in names if math.isfinite(indices[n][key])}
        if not vals:
            best[key] = set()
            continue
        m = min(vals.values())
        best[key] = {n for n, v in vals.items() if v <= m * (1 + 1e-9) + 1e-15}
    return best


_COUNTS = ("liftoff_events", "end_stop_hits")


def _fmt(x: float, digits: int = 3) -> str:
    if not isinstance(x, int | float) or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}" if abs(x) >= 10 ** (-digits + 1) or x == 0 else f"{x:.3g}"


def _status_counts(result: BenchResult, name: str) -> str:
    bad = [r["status"] for r in result.rows if r["controller"] == name and r["status"] != "ok"]
    return "" if not bad else f"{len(bad)} not ok"


def index_table_rows(result: BenchResult) -> tuple[list[str], list[list[str]], list[list[bool]]]:
    """Heading, cells and best flags of the indices table (controllers, then reference)."""
    idx = result.indices()
    names = result.controller_names
    best = best_of(idx, names)
    ref = result.config.reference_name
    head = ["controller", *(h for h, _ in INDEX_COLUMNS.values()), "runs"]
    body, flags = [], []
    for n in [*names, ref]:
        label = n if n != ref else f"{n} (reference)"
        body.append([label, *(_fmt(idx[n][k]) for k in INDEX_COLUMNS),
                     _status_counts(result, n) or "ok"])
        flags.append([False, *(n in best[k] for k in INDEX_COLUMNS), False])
    return head, body, flags


def summary_table(result: BenchResult) -> str:
    """Plain-text indices table for the terminal; ``*`` marks the best of each column."""
    head, body, flags = index_table_rows(result)
    cells = [[c + ("*" if f else "") for c, f in zip(row, fl, strict=True)]
             for row, fl in zip(body, flags, strict=True)]
    widths = [max(len(h), *(len(r[j]) for r in cells)) for j, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) if j == 0 else h.rjust(w)
                       for j, (h, w) in enumerate(zip(head, widths, strict=True)))]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append("  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                               for j, (c, w) in enumerate(zip(r, widths, strict=True))))
    cfg = result.config
    lines.append(f"indices: lower is better, passive {cfg.reference_current_a:.2f} A = 1; "
                 "* best of the controllers in the column")
    return "\n".join(lines)


def scenario_table(result: BenchResult, scenario: str) -> tuple[list[str], list[list[str]],
                                                                 list[list[bool]]]:
    """Means over seeds of :data:`SCENARIO_METRICS` for one scenario (best flagged)."""
    from ces_env.metrics import comfort_label

    names = result.controller_names + [result.config.reference_name]
    means = {n: {m: result.mean(m, n, scenario) for m in SCENARIO_METRICS} for n in names}
    best = {}
    for m in SCENARIO_METRICS:
        vals = [means[n][m] for n in result.controller_names if math.isfinite(means[n][m])]
        best[m] = min(vals) if (vals and m in _LOWER_IS_BETTER) else None
    head = ["controller", *SCENARIO_METRICS.values(), "ISO 2631-1 comfort"]
    body, flags = [], []
    for n in names:
        a = means[n]["awk_rms_m_s2"]
        label = " / ".join(comfort_label(a)) if math.isfinite(a) else "-"
        body.append([n, *(f"{means[n][m]:.3g}" if m in _COUNTS and math.isfinite(means[n][m])
                          else _fmt(means[n][m]) for m in SCENARIO_METRICS), label])
        flags.append([False, *(n in result.controller_names and best[m] is not None
                               and means[n][m] <= best[m] * (1 + 1e-9)
                               for m in SCENARIO_METRICS), False])
    return head, body, flags


