"""One training run and the seed protocol (imports stable-baselines3 and torch).

:func:`train_run` trains one agent and writes its bundle (:mod:`controllers.agent`
describes the files); :func:`resume_run` continues one from its latest checkpoint;
:func:`train` runs the seed protocol (``--seeds N``: N independent runs, then a summary
with the mean over runs and a 95 % bootstrap interval, :mod:`training.protocol`).

During a run, every ``eval_freq`` steps the deterministic policy plays one episode on
each validation road (:data:`training.protocol.VALIDATION_SEEDS`) with the training
normalisation statistics frozen; the validation return per second goes to the learning
curve and, when it is the best so far, the model and its statistics become the bundle's
``model.zip`` and ``vecnormalize.pkl``.  Every ``checkpoint_freq`` steps (and on Ctrl-C)
a checkpoint holds the model, the statistics, the replay buffer (off-policy) and the
curve so far.  At the end the chosen model is tested on the test roads
(:data:`training.protocol.TEST_SEEDS`), which nothing before has seen.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import platform
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from controllers.agent import (
    BUNDLE_FORMAT,
    BUNDLE_VERSION,
    CURVE_FILE,
    FINAL_DIR,
    MANIFEST_FILE,
    MODEL_FILE,
    VECNORMALIZE_FILE,
    observation_label,
)
from training.envs import VEC_ENVS, evaluate_on_seeds, make_vec_env
from training.hyperparams import (
    ALGOS,
    Hyperparams,
    algorithm_class,
    load_hyperparams,
    model_kwargs,
    validate,
)
from training.protocol import (
    MAX_RUN_SEED,
    TEST_SEED_BASE,
    bootstrap_ci,
    held_out_seeds,
    training_road_seed,
    validation_seeds,
)

log = logging.getLogger("ces_train")

RUN_CONFIG_FILE = "run_config.json"
CHECKPOINT_DIR = "checkpoints"
STATE_FILE = "state.json"
REPLAY_FILE = "replay_buffer.pkl"
SUMMARY_FILE = "summary.json"
#: Columns of ``learning_curve.csv``.
CURVE_COLUMNS = ("timesteps", "wall_s", "episodes", "train_return_per_s", "val_return_per_s",
                 "val_return_per_s_std", "val_awk_rms_m_s2", "val_tyre_load_rms_ratio",
                 "val_terminated", "best_val_return_per_s")


@dataclass(frozen=True)
class RunOptions:
    """How a run evaluates, checkpoints and reports (not the learning itself).

    Attributes
    ----------
    eval_freq : int
        Training steps between validations (0: only at the start and the end).
    n_eval_episodes : int
        Validation roads (one episode each).
    n_test_episodes : int
        Test roads of the final evaluation.
    checkpoint_freq : int
        Training steps between checkpoints (0: none, except on Ctrl-C).
    keep_checkpoints : int
        Checkpoints kept (the older ones are deleted).
    progress : bool
        A progress line on ``stream`` at every validation and every 2 % of the steps
        (at most one per 15 s between validations).
    tensorboard : bool or None
        TensorBoard logs under ``<run>/tb``; None: when ``tensorboard`` is installed.
    torch_threads : int
        ``torch.set_num_threads`` (1 is fastest for these small networks on 2 cores:
        measured 5x faster than 2 for SAC).
    vec_env : {"dummy", "batched"}
        The training envs: SB3's ``DummyVecEnv`` over single envs (default; takes the
        observation wrappers) or the compiled batch (:class:`ces_env.env.sb3.CesVecEnv`,
        the same episodes in two compiled calls a step; :func:`training.envs.make_vec_env`).
    """

    eval_freq: int = 20_000
    n_eval_episodes: int = 5
    n_test_episodes: int = 10
    checkpoint_freq: int = 50_000
    keep_checkpoints: int = 2
    progress: bool = True
    tensorboard: bool | None = None
    torch_threads: int = 1
    vec_env: str = "dummy"

    def __post_init__(self) -> None:
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"RunOptions.vec_env = {self.vec_env!r} is not one of {VEC_ENVS}")
        for name in ("eval_freq", "checkpoint_freq"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"RunOptions.{name} must be >= 0")
        for name in ("n_eval_episodes", "n_test_episodes", "keep_checkpoints",
                     "torch_threads"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"RunOptions.{name} must be >= 1")


def task_name(env_id: str) -> str:
    """``Comfort`` for ``ces_env/SemiActiveQuarterCar-Comfort-v0``, else the id's name."""
    from ces_env.env.presets import task_preset

    try:
        return task_preset(env_id).name
    except ValueError:
        return env_id.split("/")[-1].split(":")[-1]


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages a bundle depends on."""
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for p in ("ces-env", "numpy", "scipy", "gymnasium", "numba", "stable-baselines3",
              "torch", "sb3-contrib", "tensorboard"):
        try:
            out[p] = md.version(p)
        except md.PackageNotFoundError:
            out[p] = "not installed"
    return out


def _tensorboard_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("tensorboard") is not None


def _tb_dir(out: Path, options: RunOptions) -> str | None:
    """The TensorBoard directory, or None (ValueError when asked for but not installed)."""
    available = _tensorboard_available()
    if options.tensorboard and not available:
        raise ValueError("TensorBoard logs were asked for but tensorboard is not installed: "
                         "pip install tensorboard (or drop --tensorboard)")
    want = available if options.tensorboard is None else options.tensorboard
    return str(out / "tb") if want else None


def _env_record(env_id: str, env_kwargs: dict[str, Any], wrapper: str | None = None,
                road_randomization: dict[str, Any] | None = None) -> dict[str, Any]:
    """What a bundle records of its environment (the env is built once to resolve it).

    ``road`` is the id's road (validation, test, and every training episode unless
    ``road_randomization`` says otherwise: ``{"classes": [...], "speeds_m_s": [lo, hi],
    "wrapper": ...}``, what the training episodes drew from, or None).
    """
    import gymnasium as gym

    from controllers.report.runner import _jsonable

    env = gym.make(env_id, **json.loads(json.dumps(env_kwargs)))
    if road_randomization is not None:  # validates the draws against this env
        from training.envs import RoadRandomization

        RoadRandomization(env, **road_randomization)
    u = env.unwrapped
    cfg = u.config
    names = list(u.observation_names)
    if wrapper is not None:
        from controllers.observers import wrapper_class

        names = list(wrapper_class(wrapper)(env).observation_names)
    rec = {"id": env_id, "kwargs": _jsonable(env_kwargs),
           "control_period_s": float(cfg.control_period_s),
           "action_mode": cfg.action_mode, "fidelity": cfg.fidelity,
           "episode_duration_s": float(cfg.episode_duration_s),
           "road": _jsonable(dataclasses.asdict(cfg.road)),
           "sensors": _jsonable(dataclasses.asdict(cfg.sensors)),
           "reward": _jsonable(dataclasses.asdict(cfg.reward)),
           "car": cfg.car if isinstance(cfg.car, str) else _jsonable(
               dataclasses.asdict(cfg.car)),
           "observation_names": list(u.observation_names), "policy_inputs": names}
    rec["road_randomization"] = None
    if road_randomization is not None:
        from training.envs import ROAD_RANDOMIZATION

        rec["road_randomization"] = {
            **_jsonable(road_randomization), "wrapper": ROAD_RANDOMIZATION,
            "distribution": "class: equal probability over classes; speed: uniform in "
                            "speeds_m_s [m/s]; drawn at every training episode's reset"}
    env.close()
    return rec


class _Run:
    """The state of one run while it trains (model, envs, curve, best, timing)."""

    def __init__(self, hp: Hyperparams, out: Path, seed: int, total_steps: int,
                 options: RunOptions, stream: TextIO, generation: int = 0) -> None:
        self.hp, self.out, self.seed, self.total = hp, out, seed, int(total_steps)
        self.opt, self.stream, self.generation = options, stream, generation
        self.tag = f"{hp.algo} {task_name(hp.env_id)} seed {seed}"
        self.curve: list[dict[str, Any]] = []
        self.best = -math.inf
        self.best_step = -1
        self.wall_before = 0.0
        self.eval_wall = 0.0
        self.t0 = time.perf_counter()
        self.val_seeds = validation_seeds(options.n_eval_episodes)
        self.test_seeds = held_out_seeds(options.n_test_episodes)
        self.gamma = float(hp.algo_kwargs.get("gamma", 0.99))
        from training.reference_returns import reference_for

        ref = reference_for(hp.env_id, self.val_seeds, hp.env_kwargs)
        self.val_ref = "" if ref is None else "; on these roads " + ", ".join(
            f"{k} {ref['returns_per_s'][k]:+.3f}" for k in
            ("passive_softest", "best_constant", "skyhook[sensors]")
            if k in ref["returns_per_s"])
        self.next_eval = self.next_ckpt = self.next_progress = 0
        self.model: Any = None
        self.venv: Any = None
        self.vn: Any = None
        self.dt = math.nan
        self.last_line = -math.inf
        self.episodes_before = 0
        self.start_step = 0
        self.eval_wall_at_start = 0.0

    # -- timing ---------------------------------------------------------------------------
    def wall(self) -> float:
        return self.wall_before + time.perf_counter() - self.t0

    def schedule(self, t: int) -> None:
        """The next validation, checkpoint and progress line after step ``t``."""
        ef, cf = self.opt.eval_freq, self.opt.checkpoint_freq
        self.next_eval = (t // ef + 1) * ef if ef else self.total
        self.next_ckpt = (t // cf + 1) * cf if cf else math.inf
        step = max(1, self.total // 50)
        self.next_progress = (t // step + 1) * step

    # -- evaluation -----------------------------------------------------------------------
    def train_return_per_s(self) -> float:
        buf = list(getattr(self.model, "ep_info_buffer", None) or [])[-20:]
        vals = [e["r"] / (e["l"] * self.dt) for e in buf if e.get("l")]
        return float(np.mean(vals)) if vals else math.nan

    def episodes(self) -> int:
        """Training episodes finished (this run, resumes included)."""
        n = 0
        for e in getattr(self.venv.unwrapped, "envs", []):
            while e is not None and not hasattr(e, "get_episode_lengths"):
                e = getattr(e, "env", None)
            n += len(e.get_episode_lengths()) if e is not None else 0
        return self.episodes_before + n

    def validate(self, t: int) -> dict[str, Any]:
        t1 = time.perf_counter()
        res = evaluate_on_seeds(self.model, self.hp.env_id, self.hp.env_kwargs,
                                self.val_seeds, self.vn, self.hp.frame_stack,
                                wrapper=self.hp.env_wrapper)  # the id's road
        if res["return_per_s"] > self.best:
            self.best, self.best_step = res["return_per_s"], t
            self.model.save(self.out / MODEL_FILE)
            if self.vn is not None:
                self.vn.save(self.out / VECNORMALIZE_FILE)
        self.eval_wall += time.perf_counter() - t1
        row = {"timesteps": t, "wall_s": round(self.wall(), 2),
               "episodes": self.episodes(),
               "train_return_per_s": self.train_return_per_s(),
               "val_return_per_s": res["return_per_s"],
               "val_return_per_s_std": res["return_per_s_std"],
               "val_awk_rms_m_s2": res["awk_rms_m_s2"],
               "val_tyre_load_rms_ratio": res["tyre_load_rms_ratio"],
               "val_terminated": res["terminated"], "best_val_return_per_s": self.best}
        self.curve.append(row)
        self.write_curve()
        logger = getattr(self.model, "_logger", None)
        if logger is not None:
            for k in ("val_return_per_s", "val_awk_rms_m_s2", "val_tyre_load_rms_ratio",
                      "train_return_per_s"):
                logger.record(f"eval/{k}", row[k])
            logger.dump(t)
        self.print_progress(t, validated=True)
        return res

    def write_curve(self) -> None:
        with open(self.out / CURVE_FILE, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(CURVE_COLUMNS))
            w.writeheader()
            for r in self.curve:
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                            for k, v in r.items()})

    def print_progress(self, t: int, validated: bool = False) -> None:
        """A progress line: at every validation, else at most one per 15 s."""
        if not self.opt.progress:
            return
        now = time.perf_counter()
        if not validated and now - self.last_line < 15.0:
            return
        self.last_line = now
        el = self.wall()
        train_s = max(el - self.eval_wall, 1e-9)
        done = t - self.start_step
        sps = done / max(time.perf_counter() - self.t0 - self.eval_wall_since_start(), 1e-9)
        eta = (self.total - t) / sps if sps > 0 and done > 0 else math.nan
        pct = 100.0 * t / self.total
        val = ""
        if validated and self.curve:
            val = (f"  val {self.curve[-1]['val_return_per_s']:+.3f}/s, a_wk "
                   f"{self.curve[-1]['val_awk_rms_m_s2']:.3f} (best {self.best:+.3f} at "
                   f"{self.best_step:,}){self.val_ref}")
        tr = self.train_return_per_s()
        print(f"[{self.tag}] {t:>9,}/{self.total:,} {pct:3.0f}%  {sps:6.0f} steps/s  "
              f"elapsed {el / 60:5.1f} min (training {train_s / 60:.1f}), ETA "
              f"{eta / 60 if math.isfinite(eta) else math.nan:5.1f} min  train "
              f"{tr:+.3f}/s{val}", file=self.stream, flush=True)

    def eval_wall_since_start(self) -> float:
        return self.eval_wall - self.eval_wall_at_start

    # -- checkpoints ----------------------------------------------------------------------
    def checkpoint(self, t: int) -> Path:
        root = self.out / CHECKPOINT_DIR
        root.mkdir(exist_ok=True)
        final = root / f"step_{t:010d}"
        tmp = root / f".step_{t:010d}.partial"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        self.model.save(tmp / MODEL_FILE)
        if self.vn is not None:
            self.vn.save(tmp / VECNORMALIZE_FILE)
        if hasattr(self.model, "save_replay_buffer") and \
                getattr(self.model, "replay_buffer", None) is not None:
            self.model.save_replay_buffer(tmp / REPLAY_FILE)
        state = {"timesteps": t, "generation": self.generation, "curve": self.curve,
                 "best": self.best, "best_step": self.best_step, "wall_s": self.wall(),
                 "eval_wall_s": self.eval_wall, "episodes": self.episodes()}
        (tmp / STATE_FILE).write_text(json.dumps(_clean(state), indent=1))
        if final.exists():
            shutil.rmtree(final)
        tmp.rename(final)
        old = sorted(p for p in root.glob("step_*") if p.is_dir())
        for p in old[:-self.opt.keep_checkpoints]:
            shutil.rmtree(p)
        return final

    # -- the learning loop ----------------------------------------------------------------
    def learn(self, start_step: int, extra_callbacks: Sequence[Any] = ()) -> None:
        from stable_baselines3.common.callbacks import BaseCallback, CallbackList

        run = self
        self.start_step = start_step
        self.eval_wall_at_start = self.eval_wall
        # the time since the run object was made (env and model set-up, the validation at
        # step 0, which eval_wall holds) stays in the wall time
        now = time.perf_counter()
        self.wall_before += now - self.t0
        self.t0 = now

        class _Callback(BaseCallback):
            def _on_step(self) -> bool:
                t = self.num_timesteps
                if t >= run.next_eval and t < run.total:
                    run.validate(t)
                if t >= run.next_ckpt:
                    run.checkpoint(t)
                if t >= run.next_progress and t < run.next_eval:
                    run.print_progress(t)
                run.schedule(t)
                return True

        self.schedule(start_step)
        cb = CallbackList([_Callback(), *extra_callbacks])
        remaining = self.total - start_step
        if remaining <= 0:
            return
        try:
            self.model.learn(remaining, callback=cb, reset_num_timesteps=start_step == 0,
                             tb_log_name=self.hp.algo, progress_bar=False)
        except KeyboardInterrupt:
            ck = self.checkpoint(int(self.model.num_timesteps))
            print(f"\n[{self.tag}] interrupted at {self.model.num_timesteps:,} steps; "
                  f"checkpoint {ck}; continue with: ces-train train --resume {self.out}",
                  file=self.stream, flush=True)
            raise


def _clean(x: Any) -> Any:
    from controllers.report.runner import _jsonable

    return _jsonable(x)


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise FileExistsError(f"{out} exists and is not empty: pass --overwrite to "
                                  f"replace it, or --resume {out} to continue it")
        if not (out / RUN_CONFIG_FILE).is_file():
            raise FileExistsError(f"{out} is not a ces-train run directory (no "
                                  f"{RUN_CONFIG_FILE}); not replacing it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def _build_model(hp: Hyperparams, venv: Any, seed: int, tb_dir: str | None):
    cls = algorithm_class(hp.algo)
    kw = model_kwargs(hp, int(np.prod(venv.action_space.shape)))
    try:
        return cls(hp.policy, venv, seed=seed, device="cpu", verbose=0,
                   tensorboard_log=tb_dir, **kw)
    except (TypeError, ValueError) as exc:
        from training.hyperparams import HyperparamError

        raise HyperparamError(f"{hp.source} [{hp.env_id}]: {ALGOS[hp.algo]} refused the "
                              f"hyperparameters: {exc}") from None


def _check_vec_env(hp: Hyperparams, options: RunOptions) -> None:
    """Refuse, before anything is written, what the batched vec env cannot take."""
    if options.vec_env != "batched":
        return
    if hp.env_wrapper is not None:
        raise ValueError(f"vec_env = 'batched' takes no env_wrapper (got {hp.env_wrapper!r}):"
                         " observation wrappers wrap single envs; use --set "
                         "env_wrapper=null or vec_env = 'dummy'")
    if hp.road_randomization is not None:
        raise ValueError("vec_env = 'batched' takes no road randomisation: the batch resets "
                         "a car inside its step without per-episode options; use vec_env = "
                         "'dummy'")


def _setup_torch(threads: int) -> None:
    import torch

    torch.set_num_threads(int(threads))


def train_run(hp: Hyperparams, out: str | Path, seed: int = 0, total_steps: int | None = None,
              options: RunOptions = RunOptions(), command: Sequence[str] | None = None,
              callbacks: Sequence[Any] = (), overwrite: bool = False,
              stream: TextIO | None = None) -> dict[str, Any]:
    """Train one agent and write its bundle at ``out``.

    Parameters
    ----------
    hp : Hyperparams
        :func:`training.hyperparams.load_hyperparams`.
    out : str or Path
        The run (bundle) directory; must not exist or be empty (or ``overwrite``, for a
        previous run directory).
    seed : int
        The run seed, in [0, 999]: torch, the action space and the training roads
        (:func:`training.protocol.training_road_seed`).
    total_steps : int, optional
        Training steps; default the file's ``n_timesteps``.
    options : RunOptions
    command : sequence of str, optional
        The command line, recorded.
    callbacks : sequence of stable-baselines3 callbacks
        Extra callbacks (tests record transitions with one).
    stream : file-like, optional
        Progress lines; default stderr.

    Returns
    -------
    dict
        The bundle's manifest (``agent.json``).
    """
    if not 0 <= seed <= MAX_RUN_SEED:
        raise ValueError(f"seed {seed} must be in [0, {MAX_RUN_SEED}]")
    out = Path(out)
    _check_vec_env(hp, options)
    _check_out(out, overwrite)
    total = int(total_steps if total_steps is not None else hp.n_timesteps)
    if total < 1:
        raise ValueError(f"total_steps = {total}: must be >= 1")
    env_rec = _env_record(hp.env_id, hp.env_kwargs, hp.env_wrapper,
                          hp.road_randomization)  # validates them
    run_cfg = {"algo": hp.algo, "env_id": hp.env_id, "hyperparams": hp.raw,
               "hyperparams_source": hp.source, "seed": seed, "total_steps": total,
               "options": dataclasses.asdict(options),
               "command": list(command) if command is not None else None}
    (out / RUN_CONFIG_FILE).write_text(json.dumps(_clean(run_cfg), indent=1))
    _setup_torch(options.torch_threads)
    run = _Run(hp, out, seed, total, options, stream or sys.stderr)
    run.dt = env_rec["control_period_s"]
    road = training_road_seed(seed, 0)
    run.venv, run.vn = make_vec_env(hp.env_id, hp.env_kwargs, hp.n_envs, road, hp.normalize,
                                    hp.frame_stack, run.gamma, wrapper=hp.env_wrapper,
                                    vec_env=options.vec_env,
                                    road_randomization=hp.road_randomization)
    run.model = _build_model(hp, run.venv, seed, _tb_dir(out, options))
    run.venv.seed(road)  # the model seeded the envs with `seed`: training roads instead
    run.validate(0)
    run.learn(0, callbacks)
    return _finish(run, env_rec, run_cfg)


def latest_checkpoint(run_dir: str | Path) -> Path:
    """The newest checkpoint of a run directory (or ``run_dir`` itself if it is one)."""
    p = Path(run_dir)
    if (p / STATE_FILE).is_file():
        return p
    cks = sorted(q for q in (p / CHECKPOINT_DIR).glob("step_*") if (q / STATE_FILE).is_file())
    if not cks:
        raise FileNotFoundError(f"{p}: no checkpoint to resume from (checkpoints are "
                                f"written every checkpoint_freq steps and on Ctrl-C)")
    return cks[-1]


def resume_run(path: str | Path, total_steps: int | None = None,
               options: RunOptions | None = None, callbacks: Sequence[Any] = (),
               stream: TextIO | None = None) -> dict[str, Any]:
    """Continue a run from its newest checkpoint (or the checkpoint ``path``).

    The model, its optimiser state, the normalisation statistics, the replay buffer
    (off-policy), the learning curve and the best model so far are restored; the
    environments start new episodes on new training roads (the resume generation is
    part of the road seed), so a resumed run is statistically, not bitwise, the run
    that was interrupted.

    Parameters
    ----------
    path : str or Path
        The run directory or one of its checkpoints.
    total_steps : int, optional
        New total (default the run's); must exceed the checkpoint's steps to train on.
    options : RunOptions, optional
        Default the run's.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    ck = latest_checkpoint(path)
    out = ck.parent.parent if ck.parent.name == CHECKPOINT_DIR else Path(path)
    cfg = json.loads((out / RUN_CONFIG_FILE).read_text())
    state = json.loads((ck / STATE_FILE).read_text())
    hp = validate(cfg["algo"], cfg["env_id"], cfg["hyperparams"], cfg["hyperparams_source"])
    opts = options or RunOptions(**cfg["options"])
    total = int(total_steps if total_steps is not None else cfg["total_steps"])
    cfg["total_steps"] = total
    cfg.setdefault("resumed", []).append({"from": str(ck), "at_step": state["timesteps"],
                                          "command": list(sys.argv)})
    (out / RUN_CONFIG_FILE).write_text(json.dumps(_clean(cfg), indent=1))
    env_rec = _env_record(hp.env_id, hp.env_kwargs, hp.env_wrapper, hp.road_randomization)
    _setup_torch(opts.torch_threads)
    gen = int(state.get("generation", 0)) + 1
    run = _Run(hp, out, int(cfg["seed"]), total, opts, stream or sys.stderr, gen)
    run.dt = env_rec["control_period_s"]
    run.curve = list(state["curve"])
    run.best, run.best_step = float(state["best"]), int(state["best_step"])
    run.wall_before = float(state["wall_s"])
    run.eval_wall = float(state.get("eval_wall_s", 0.0))
    road = training_road_seed(run.seed, gen)
    venv, _ = make_vec_env(hp.env_id, hp.env_kwargs, hp.n_envs, road, None, 1, run.gamma,
                           wrapper=hp.env_wrapper, vec_env=opts.vec_env,
                           road_randomization=hp.road_randomization)
    if (ck / VECNORMALIZE_FILE).is_file():
        run.vn = VecNormalize.load(str(ck / VECNORMALIZE_FILE), venv)
        run.vn.training = True
        venv = run.vn
    if hp.frame_stack > 1:
        from stable_baselines3.common.vec_env import VecFrameStack

        venv = VecFrameStack(venv, hp.frame_stack)
    run.venv = venv
    cls = algorithm_class(hp.algo)
    run.model = cls.load(ck / MODEL_FILE, env=venv, device="cpu",
                         tensorboard_log=_tb_dir(out, opts))
    if (ck / REPLAY_FILE).is_file():
        run.model.load_replay_buffer(ck / REPLAY_FILE)
    run.model.set_random_seed(run.seed + 7919 * gen)
    run.venv.seed(road)
    run.episodes_before = int(state.get("episodes", 0))
    start = int(state["timesteps"])
    if start >= total:
        raise ValueError(f"{ck}: the checkpoint is at {start:,} steps, the run's total is "
                         f"{total:,}: pass a larger total_steps to train on")
    run.learn(start, callbacks)
    return _finish(run, env_rec, cfg)


def _finish(run: _Run, env_rec: dict[str, Any], run_cfg: dict[str, Any]) -> dict[str, Any]:
    """Last validation, final model, test on held-out roads, manifest."""
    t = int(run.model.num_timesteps)
    if not run.curve or run.curve[-1]["timesteps"] != t:
        run.validate(t)
    fin = run.out / FINAL_DIR
    fin.mkdir(exist_ok=True)
    run.model.save(fin / MODEL_FILE)
    if run.vn is not None:
        run.vn.save(fin / VECNORMALIZE_FILE)
    # the chosen model (best on validation) on the test roads
    from controllers.agent import load_bundle

    manifest = _manifest(run, env_rec, run_cfg, t)
    (run.out / MANIFEST_FILE).write_text(json.dumps(_clean(manifest), indent=1))
    bundle = load_bundle(run.out, "best")
    test = evaluate_on_seeds(bundle.model, run.hp.env_id, run.hp.env_kwargs, run.test_seeds,
                             bundle.normaliser, run.hp.frame_stack,
                             wrapper=run.hp.env_wrapper)
    manifest["results"]["test"] = test
    (run.out / MANIFEST_FILE).write_text(json.dumps(_clean(manifest), indent=1))
    if run.opt.progress:
        print(f"[{run.tag}] done: {t:,} steps in {run.wall() / 60:.1f} min; best validation "
              f"{run.best:+.3f}/s at {run.best_step:,}; test ({len(run.test_seeds)} roads) "
              f"{test['return_per_s']:+.3f}/s, a_wk {test['awk_rms_m_s2']:.3f} m/s^2, "
              f"tyre {test['tyre_load_rms_ratio']:.3f}  ->  {run.out}",
              file=run.stream, flush=True)
    run.venv.close()
    return manifest


def _manifest(run: _Run, env_rec: dict[str, Any], run_cfg: dict[str, Any], t: int
              ) -> dict[str, Any]:
    from controllers.report.runner import _git_revision

    hp = run.hp
    sensors = env_rec["sensors"]
    mode, text = observation_label(sensors["names"], sensors["preview_distances_m"],
                                   hp.env_wrapper)
    train_wall = run.wall() - run.eval_wall
    errors = []
    base = run.venv.unwrapped
    for e in getattr(base, "envs", []):
        w = e
        while hasattr(w, "env"):
            if hasattr(w, "errors"):
                errors.extend(w.errors)
                break
            w = w.env
    return {
        "format": BUNDLE_FORMAT, "format_version": BUNDLE_VERSION,
        "name": f"{hp.algo}-{task_name(hp.env_id)}-s{run.seed}",
        "algo": ALGOS[hp.algo],
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "model": {"best": MODEL_FILE, "final": f"{FINAL_DIR}/{MODEL_FILE}",
                  "best_step": run.best_step, "final_step": t},
        "env": env_rec,
        "observation": {"names": sensors["names"],
                        "preview_distances_m": sensors["preview_distances_m"],
                        "env_names": env_rec["observation_names"],
                        "wrapper": hp.env_wrapper,
                        "policy_inputs": env_rec["policy_inputs"],
                        "normalised": hp.normalize is not None and hp.normalize.get(
                            "norm_obs", True),
                        "frame_stack": hp.frame_stack, "mode": mode, "observes": text},
        "training": {"hyperparams": hp.raw, "hyperparams_source": hp.source,
                     "total_steps": run_cfg["total_steps"], "steps_done": t,
                     "n_envs": hp.n_envs, "command": run_cfg.get("command"),
                     "resumed": run_cfg.get("resumed", []),
                     "wall_s": run.wall(), "training_wall_s": train_wall,
                     "evaluation_wall_s": run.eval_wall,
                     "steps_per_s": t / train_wall if train_wall > 0 else None,
                     "options": run_cfg["options"], "env_errors": errors},
        "seeds": {"run_seed": run.seed,
                  "training_road_seeds": f"streams of {training_road_seed(run.seed, 0)} + k "
                                         "(env k), 1 000 000 higher per resume",
                  "validation_road_seeds": run.val_seeds, "test_road_seeds": run.test_seeds},
        "results": {"best_validation_return_per_s": run.best,
                    "final_validation": run.curve[-1] if run.curve else None},
        "learning_curve": CURVE_FILE,
        "versions": package_versions(), "git_revision": _git_revision(),
        "platform": platform.platform(),
    }


# =======================================================================================
# The seed protocol
# =======================================================================================
def train(algo: str, env_id: str, out: str | Path, *, hyperparams: str | Path | None = None,
          overrides: Sequence[str] = (), total_steps: int | None = None, seeds: int = 1,
          first_seed: int = 0, options: RunOptions = RunOptions(),
          command: Sequence[str] | None = None, overwrite: bool = False,
          stream: TextIO | None = None, executor: Any = None,
          address: str | None = None,
          road_randomization: dict[str, Any] | None = None) -> dict[str, Any]:
    """The seed protocol: ``seeds`` independent runs at ``out/seed_<s>``, then a summary.

    Run again with the same arguments after an interruption, it keeps the runs that
    finished with this configuration, resumes the one that was interrupted (from its
    newest checkpoint) and trains the rest (``overwrite`` retrains them all).

    Parameters
    ----------
    executor : {"local", "ray"} or controllers.executors.Executor, optional
        Where the runs go.  None or ``"local"``: one after the other in this process;
        ``"ray"``: one Ray task per run (``options.torch_threads`` CPUs each) on a local
        Ray started here (stopped at the end) or on the cluster at ``address``; on a
        cluster ``out`` must be a folder every node sees (a shared file system), since
        each task writes its bundle there.  An Executor instance is used as it is (a
        :class:`~controllers.executors.LocalExecutor` with workers should use
        ``start_method="spawn"``: torch is not fork-safe).  The runs, their bundles and
        the summary are the same whatever the executor (timings aside).
    address : str, optional
        With ``executor="ray"``: a running Ray cluster (``"auto"``, ``"HOST:6379"``).
    road_randomization : dict, optional
        Train on a road class and speed drawn per episode
        (:func:`training.hyperparams.with_road_randomization`).

    Returns
    -------
    dict
        The summary (also ``out/summary.json`` and ``out/summary.md``): per run its test
        and best-validation return per second, a_wk and tyre load; over runs their mean
        and 95 % bootstrap interval.

    Raises
    ------
    ValueError
        Bad seeds, an unknown ``executor``, or ``address`` without ``"ray"``.
    RuntimeError
        A run failed on the executor (the other runs finished and are kept: the same
        command trains only the failed ones again).
    """
    from controllers.executors import RayExecutor, TaskFailure, make_executor

    hp = load_hyperparams(algo, env_id, hyperparams, overrides, road_randomization)
    _check_vec_env(hp, options)
    out = Path(out)
    if seeds < 1:
        raise ValueError(f"seeds = {seeds}: must be >= 1")
    last = first_seed + seeds - 1
    if first_seed < 0 or last > MAX_RUN_SEED:
        raise ValueError(f"run seeds {first_seed}..{last} must lie in [0, {MAX_RUN_SEED}]")
    if executor == "ray":
        ex = RayExecutor(address=address, cpus_per_task=options.torch_threads)
    else:
        ex = make_executor(executor, address=address)
    out.mkdir(parents=True, exist_ok=True)
    total = int(total_steps if total_steps is not None else hp.n_timesteps)
    run_seeds = list(range(first_seed, first_seed + seeds))
    jobs = [(hp, str(out / f"seed_{s}"), s, total, options,
             list(command) if command is not None else None, overwrite) for s in run_seeds]
    try:
        if ex.in_process:  # exceptions propagate as they are (bad hyperparameters, ...)
            manifests = [_seed_run(*job, stream=stream) for job in jobs]
        else:
            stream_ = stream or sys.stderr

            def done(k: int, res: Any) -> None:
                if options.progress:
                    what = (f"failed: {res.error}" if isinstance(res, TaskFailure) else
                            f"done: test {_dig(res, ('results', 'test', 'return_per_s')):+.3f}"
                            "/s")
                    print(f"[seed {run_seeds[k]}] {ex.name} task {what}", file=stream_,
                          flush=True)

            manifests = ex.map_groups(_seed_run, jobs, on_result=done)
            bad = [(s, m) for s, m in zip(run_seeds, manifests, strict=True)
                   if isinstance(m, TaskFailure)]
            if bad:
                raise RuntimeError("run(s) failed on the executor (the others are kept; the "
                                   "same command trains the failed ones again): " + "; ".join(
                                       f"seed {s}: {m.error}" for s, m in bad))
    finally:
        if ex is not executor:
            ex.close()
    return summarise(out, manifests, stream=stream if options.progress else None)


def _seed_run(hp: Hyperparams, run_dir: str | Path, s: int, total: int, options: RunOptions,
              command: Sequence[str] | None, overwrite: bool,
              stream: TextIO | None = None) -> dict[str, Any]:
    """One run of the seed protocol: kept (finished), resumed (interrupted) or trained.

    Returns
    -------
    dict
        The run's manifest.
    """
    run_dir = Path(run_dir)
    stream_ = stream or sys.stderr
    same = not overwrite and _same_run(run_dir, hp, s, total)
    if same and (run_dir / MANIFEST_FILE).is_file():
        if options.progress:
            print(f"[seed {s}] {run_dir} already trained with this configuration: kept",
                  file=stream_, flush=True)
        return json.loads((run_dir / MANIFEST_FILE).read_text())
    if same and any((run_dir / CHECKPOINT_DIR).glob("step_*")):
        if options.progress:
            print(f"[seed {s}] {run_dir} was interrupted: resuming", file=stream_, flush=True)
        return resume_run(run_dir, total, options, stream=stream)
    return train_run(hp, run_dir, s, total, options, command, overwrite=overwrite,
                     stream=stream)


def _same_run(run_dir: Path, hp: Hyperparams, seed: int, total: int) -> bool:
    """True when ``run_dir`` holds a run of this algorithm, env, hyperparameters, seed
    and total."""
    p = run_dir / RUN_CONFIG_FILE
    if not p.is_file():
        return False
    cfg = json.loads(p.read_text())
    return (cfg.get("algo") == hp.algo and cfg.get("env_id") == hp.env_id
            and cfg.get("hyperparams") == _clean(hp.raw) and cfg.get("seed") == seed
            and cfg.get("total_steps") == total)


def summarise_dir(out: str | Path, stream: TextIO | None = None) -> dict[str, Any]:
    """:func:`summarise` of every finished run ``out/seed_*`` (after a resume)."""
    out = Path(out)
    runs = sorted((p for p in out.glob("seed_*") if (p / MANIFEST_FILE).is_file()),
                  key=lambda p: int(p.name.split("_")[1]))
    if not runs:
        raise FileNotFoundError(f"{out}: no finished run (seed_*/{MANIFEST_FILE})")
    return summarise(out, [json.loads((p / MANIFEST_FILE).read_text()) for p in runs],
                     stream=stream)


#: Per-run figures of the summary: key -> (where in the manifest, label).
SUMMARY_FIGURES = {
    "test_return_per_s": (("results", "test", "return_per_s"), "test return [1/s]"),
    "test_awk_rms_m_s2": (("results", "test", "awk_rms_m_s2"), "test a_wk RMS [m/s^2]"),
    "test_tyre_load_rms_ratio": (("results", "test", "tyre_load_rms_ratio"),
                                 "test F_dyn/F_st RMS"),
    "best_val_return_per_s": (("results", "best_validation_return_per_s"),
                              "best validation return [1/s]"),
    "steps_per_s": (("training", "steps_per_s"), "training steps/s"),
}


def _dig(d: Any, path: Sequence[str]) -> float:
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return math.nan
        d = d[k]
    try:
        return float(d)
    except (TypeError, ValueError):
        return math.nan


def summarise(out: str | Path, manifests: Sequence[dict[str, Any]],
              stream: TextIO | None = None) -> dict[str, Any]:
    """Mean and 95 % bootstrap interval over runs; writes ``summary.json`` and ``.md``."""
    from training.reference_returns import reference_for

    out = Path(out)
    runs = []
    for m in manifests:
        row = {"name": m["name"], "seed": m["seeds"]["run_seed"]}
        row.update({k: _dig(m, p) for k, (p, _) in SUMMARY_FIGURES.items()})
        runs.append(row)
    stats = {}
    for k in SUMMARY_FIGURES:
        mean, lo, hi = bootstrap_ci([r[k] for r in runs])
        stats[k] = {"mean": mean, "ci95_low": lo, "ci95_high": hi}
    m0 = manifests[0]
    ref = reference_for(m0["env"]["id"], m0["seeds"]["test_road_seeds"], m0["env"]["kwargs"])
    summary = {"algo": m0["algo"], "env_id": m0["env"]["id"], "n_runs": len(runs),
               "runs": runs, "over_runs": stats,
               "test_road_seeds": m0["seeds"]["test_road_seeds"],
               "reference_returns": ref,
               "note": "mean over runs with a 95 % percentile bootstrap interval (10 000 "
                       "resamples); the interval needs at least 2 runs"}
    (out / SUMMARY_FILE).write_text(json.dumps(_clean(summary), indent=1))
    text = summary_markdown(summary)
    (out / "summary.md").write_text(text + "\n")
    if stream is not None:
        print(text, file=stream, flush=True)
    return summary


def summary_markdown(summary: dict[str, Any]) -> str:
    """The summary as a Markdown table (runs, then mean [95 % CI])."""
    keys = list(SUMMARY_FIGURES)
    head = ["run", *(SUMMARY_FIGURES[k][1] for k in keys)]
    lines = [f"{summary['algo']} on {summary['env_id']}: {summary['n_runs']} run(s); test "
             f"roads {summary['test_road_seeds'][0]}..{summary['test_road_seeds'][-1]}", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in summary["runs"]:
        lines.append("| " + " | ".join([r["name"], *(f"{r[k]:.4g}" for k in keys)]) + " |")

    def fmt(s):
        if not math.isfinite(s["ci95_low"]):
            return f"{s['mean']:.4g}"
        return f"{s['mean']:.4g} [{s['ci95_low']:.4g}, {s['ci95_high']:.4g}]"

    lines.append("| mean [95 % CI] | " + " | ".join(fmt(summary["over_runs"][k])
                                                     for k in keys) + " |")
    ref = summary.get("reference_returns")
    if ref:
        lines += ["", "Reference returns on the same test roads (per second; "
                  "training/data/reference_returns.json):", ""]
        for name, v in ref["returns_per_s"].items():
            lines.append(f"- {name}: {v:+.4f}/s (a_wk {ref['awk_rms_m_s2'][name]:.3f} m/s^2)")
    return "\n".join(lines)


__all__ = ["RunOptions", "TEST_SEED_BASE", "latest_checkpoint", "resume_run", "summarise",
           "summarise_dir", "train", "train_run"]
