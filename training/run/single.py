"""One training run: :func:`train_run` trains an agent and writes its bundle,
:func:`resume_run` continues one from its newest checkpoint.

Both build the vec env (:func:`training.envs.make_vec_env`) and the model, hand them to
the loop (:class:`training.run.loop.RunLoop`), then finish the bundle: the final model,
the test on held-out roads and the manifest (:mod:`training.run.bundle`).  Imports
stable-baselines3 and torch (lazily), :mod:`training.envs` and the other modules of
:mod:`training.run`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ces_env.common.files import atomic_write_json
from ces_env.common.provenance import jsonable
from ces_env.common.validation import ValidationError, integer, mapping, real, text
from controllers.agent import (
    FINAL_DIR,
    MANIFEST_FILE,
    MODEL_FILE,
    VECNORMALIZE_FILE,
    load_bundle,
    load_model_file,
    load_normaliser_file,
    pickle_problem,
    read_json_file,
    zip_problem,
)
from training.envs import evaluate_on_seeds, make_vec_env
from training.hyperparams import (
    ALGOS,
    HyperparamError,
    Hyperparams,
    algorithm_class,
    model_kwargs,
    validate,
)
from training.protocol import MAX_RUN_SEED, training_road_seed
from training.run.bundle import CURVE_FIGURE, env_record, manifest, plot_learning_curve
from training.run.loop import RunLoop
from training.run.options import (
    CHECKPOINT_DIR,
    DEFAULT_OPTIONS,
    REPLAY_FILE,
    RUN_CONFIG_FILE,
    STATE_FILE,
    RunOptions,
    check_vec_env,
)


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

_log = logging.getLogger("training.run")


def _check_out(out: Path, overwrite: bool) -> bool:
    """Make ``out`` ready for a fresh run; True when this call created it.

    A run directory that holds neither a bundle nor an intact checkpoint (a run refused
    or failed before its first checkpoint: nothing finished, nothing to resume) is
    replaced without ``overwrite``, with a warning, so that it does not block the
    corrected command.
    """
    if out.exists() and any(out.iterdir()):
        leftover = ((out / RUN_CONFIG_FILE).is_file() and not (out / MANIFEST_FILE).exists()
                    and not _intact_checkpoints(out))
        if leftover and not overwrite:
            _log.warning("%s holds an unfinished run with no intact checkpoint (nothing to "
                         "resume): replacing it", out)
        elif not overwrite:
            raise FileExistsError(f"{out} exists and is not empty: pass --overwrite to "
                                  f"replace it, or --resume {out} to continue it")
        if not (out / RUN_CONFIG_FILE).is_file():
            raise FileExistsError(f"{out} is not a ces-train run directory (no "
                                  f"{RUN_CONFIG_FILE}); not replacing it")
        shutil.rmtree(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    return created


def _undo_out(out: Path, created: bool) -> None:
    """Remove what a refused or failed set-up wrote in ``out`` (the directory too when
    :func:`_check_out` created it)."""
    if created:
        shutil.rmtree(out, ignore_errors=True)
        return
    for q in out.iterdir():
        shutil.rmtree(q, ignore_errors=True) if q.is_dir() else q.unlink(missing_ok=True)


def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """A run directory's ``run_config.json``, checked.

    Parameters
    ----------
    run_dir : str or Path
        The run directory.

    Returns
    -------
    dict
        ``algo``, ``env_id``, ``hyperparams``, ``hyperparams_source``, ``seed``,
        ``total_steps``, ``options`` (and ``command``, ``resumed``).

    Raises
    ------
    ValueError
        Missing, not JSON, or a field missing or of the wrong type (the message names
        the file and the field).
    """
    p = Path(run_dir) / RUN_CONFIG_FILE
    if not p.is_file():
        raise ValueError(f"{run_dir}: not a ces-train run directory (no {RUN_CONFIG_FILE})")
    cfg = read_json_file(p, "a ces-train run configuration")
    try:
        text("algo", cfg.get("algo"))
        if cfg["algo"] not in ALGOS:
            raise ValidationError("algo", cfg["algo"], f"is not one of {sorted(ALGOS)}")
        text("env_id", cfg.get("env_id"), empty=False)
        mapping("hyperparams", cfg.get("hyperparams"))
        text("hyperparams_source", cfg.get("hyperparams_source", ""))
        integer("seed", cfg.get("seed"), 0, MAX_RUN_SEED)
        integer("total_steps", cfg.get("total_steps"), 1)
        RunOptions(**mapping("options", cfg.get("options")))
    except (ValidationError, TypeError) as exc:
        raise ValueError(f"{p}: {exc} (not the run configuration ces-train writes: a "
                         "damaged or foreign file)") from None
    return cfg


def read_state(ck: str | Path) -> dict[str, Any]:
    """A checkpoint's ``state.json``, checked.

    Parameters
    ----------
    ck : str or Path
        The checkpoint directory.

    Returns
    -------
    dict
        ``timesteps``, ``curve``, ``best``, ``best_step``, ``wall_s`` (and
        ``generation``, ``eval_wall_s``, ``episodes``).

    Raises
    ------
    ValueError
        Missing, not JSON, or a field missing or of the wrong type (naming the file).
    """
    p = Path(ck) / STATE_FILE
    if not p.is_file():
        raise ValueError(f"{ck}: not a checkpoint (no {STATE_FILE})")
    state = read_json_file(p, "a ces-train checkpoint state")
    try:
        integer("timesteps", state.get("timesteps"), 0)
        integer("generation", state.get("generation", 0), 0)
        integer("best_step", state.get("best_step"), -1)
        integer("episodes", state.get("episodes", 0), 0)
        if state.get("best") is not None:  # None: -inf (JSON has no infinity)
            real("best", state["best"])
        real("wall_s", state.get("wall_s"))
        real("eval_wall_s", state.get("eval_wall_s", 0.0))
        curve = state.get("curve")
        if not isinstance(curve, list) or not all(isinstance(r, dict) for r in curve):
            raise ValidationError("curve", curve, "must be a list of learning-curve rows")
    except ValidationError as exc:
        raise ValueError(f"{p}: {exc} (not the state ces-train writes: a damaged or "
                         "foreign file)") from None
    return state


def checkpoint_problem(ck: str | Path, normalised: bool = False) -> str | None:
    """What is wrong with a checkpoint (naming the file), or None when it is intact.

    Checks that ``state.json`` reads (:func:`read_state`), that ``model.zip`` is a
    complete zip (:func:`controllers.agent.zip_problem`, every member's CRC), and that
    the statistics and the replay buffer, where present, are complete pickles
    (:func:`controllers.agent.pickle_problem`); ``normalised``: the statistics must be
    there.

    Parameters
    ----------
    ck : str or Path
        The checkpoint directory.
    normalised : bool
        The run normalises observations (``vecnormalize.pkl`` required).

    Returns
    -------
    str or None
    """
    ck = Path(ck)
    try:
        read_state(ck)
    except ValueError as exc:
        return str(exc)
    problem = zip_problem(ck / MODEL_FILE)
    if problem is not None:
        return f"{ck / MODEL_FILE}: {problem}"
    for name, required in ((VECNORMALIZE_FILE, normalised), (REPLAY_FILE, False)):
        if required or (ck / name).exists():
            problem = pickle_problem(ck / name)
            if problem is not None:
                return f"{ck / name}: {problem}"
    return None


def _intact_checkpoints(run_dir: Path, normalised: bool = False) -> list[Path]:
    cks = sorted(q for q in (run_dir / CHECKPOINT_DIR).glob("step_*") if q.is_dir())
    return [q for q in cks if checkpoint_problem(q, normalised) is None]


def intact_checkpoint(run_dir: str | Path, normalised: bool = False
                      ) -> tuple[Path, list[tuple[Path, str]]]:
    """The newest intact checkpoint of a run directory, and the newer damaged ones.

    Parameters
    ----------
    run_dir : str or Path
        The run directory.
    normalised : bool
        The run normalises observations (:func:`checkpoint_problem`).

    Returns
    -------
    checkpoint : Path
        The newest checkpoint without a problem.
    skipped : list of (Path, str)
        The newer checkpoints passed over, each with its problem.

    Raises
    ------
    FileNotFoundError
        No checkpoint at all.
    ValueError
        Every checkpoint is damaged (each named with its problem).
    """
    p = Path(run_dir)
    cks = sorted((q for q in (p / CHECKPOINT_DIR).glob("step_*") if q.is_dir()),
                 reverse=True)
    if not cks:
        raise FileNotFoundError(f"{p}: no checkpoint to resume from (checkpoints are "
                                f"written every checkpoint_freq steps and on Ctrl-C)")
    skipped: list[tuple[Path, str]] = []
    for ck in cks:
        problem = checkpoint_problem(ck, normalised)
        if problem is None:
            return ck, skipped
        skipped.append((ck, problem))
    raise ValueError(f"{p}: no intact checkpoint to resume from: "
                     + "; ".join(why for _, why in skipped)
                     + "; train it again with --overwrite")


def _build_model(hp: Hyperparams, venv: Any, seed: int, tb_dir: str | None):
    cls = algorithm_class(hp.algo)
    kw = model_kwargs(hp, int(np.prod(venv.action_space.shape)))
    try:
        return cls(hp.policy, venv, seed=seed, device="cpu", verbose=0,
                   tensorboard_log=tb_dir, **kw)
    except (TypeError, ValueError) as exc:
        raise HyperparamError(f"{hp.source} [{hp.env_id}]: {ALGOS[hp.algo]} refused the "
                              f"hyperparameters: {exc}") from None


def _setup_torch(threads: int) -> None:
    import torch

    torch.set_num_threads(int(threads))


def train_run(hp: Hyperparams, out: str | Path, seed: int = 0, total_steps: int | None = None,
              options: RunOptions = DEFAULT_OPTIONS, command: Sequence[str] | None = None,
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
    overwrite : bool
        Replace ``out`` if it holds a previous run (a directory with ``run_config.json``).
    stream : file-like, optional
        Progress lines; default stderr.

    Returns
    -------
    dict
        The bundle's manifest (``agent.json``).

    Raises
    ------
    FileExistsError
        ``out`` is not empty and not replaced (no ``overwrite``, or not a run directory;
        a run directory with neither a bundle nor an intact checkpoint, which a refused or
        failed run leaves, is replaced without ``overwrite``).
    ValueError
        A seed or ``total_steps`` out of range, options the batched vec env cannot take,
        or TensorBoard asked for but not installed (refused before anything is written;
        a failure while the run is set up, before its first training step, removes what
        it wrote).
    """
    seed = integer("seed", seed, 0, MAX_RUN_SEED)
    out = Path(out)
    check_vec_env(hp, options)
    total = int(total_steps if total_steps is not None else hp.n_timesteps)
    integer("total_steps", total, 1)
    tb_dir = _tb_dir(out, options)  # refused before anything is written
    created = _check_out(out, overwrite)
    try:  # a refused or failed set-up leaves nothing behind (the next command starts clean)
        env_rec = env_record(hp.env_id, hp.env_kwargs, hp.env_wrapper,
                             hp.road_randomization)  # validates them
        run_cfg = {"algo": hp.algo, "env_id": hp.env_id, "hyperparams": hp.raw,
                   "hyperparams_source": hp.source, "seed": seed, "total_steps": total,
                   "options": dataclasses.asdict(options),
                   "command": list(command) if command is not None else None}
        atomic_write_json(out / RUN_CONFIG_FILE, jsonable(run_cfg), indent=1)
        _setup_torch(options.torch_threads)
        run = RunLoop(hp, out, seed, total, options, stream or sys.stderr)
        run.dt = env_rec["control_period_s"]
        road = training_road_seed(seed, 0)
        run.venv, run.vn = make_vec_env(hp.env_id, hp.env_kwargs, hp.n_envs, road,
                                        hp.normalize, hp.frame_stack, run.gamma,
                                        wrapper=hp.env_wrapper, vec_env=options.vec_env,
                                        road_randomization=hp.road_randomization)
        run.model = _build_model(hp, run.venv, seed, tb_dir)
        run.venv.seed(road)  # the model seeded the envs with `seed`: training roads instead
        run.validate(0)
    except BaseException:
        _undo_out(out, created)
        raise
    run.learn(0, callbacks)
    return _finish(run, env_rec, run_cfg)


def latest_checkpoint(run_dir: str | Path) -> Path:
    """The newest checkpoint of a run directory (or ``run_dir`` itself if it is one).

    Parameters
    ----------
    run_dir : str or Path
        A run directory, or a checkpoint (a directory with ``state.json``).

    Returns
    -------
    Path
        The checkpoint directory (``checkpoints/step_<t>``).

    Raises
    ------
    FileNotFoundError
        No checkpoint.
    """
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
    """Continue a run from its newest intact checkpoint (or the checkpoint ``path``).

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
    callbacks : sequence of stable-baselines3 callbacks
        Extra callbacks (as in :func:`train_run`).
    stream : file-like, optional
        Progress lines; default stderr.

    Returns
    -------
    dict
        The bundle's manifest (``agent.json``).

    Raises
    ------
    FileNotFoundError
        No checkpoint to resume from.
    ValueError
        ``total_steps`` not above the checkpoint's steps; a damaged or foreign
        ``run_config.json``, or a damaged checkpoint (``path`` one), or every checkpoint
        damaged (each named with its problem).  A damaged newest checkpoint is passed
        over for the newest intact one (:func:`intact_checkpoint`), with a line on
        ``stream`` that says so; nothing is written before the checkpoint has loaded.
    """
    p = Path(path)
    explicit = (p / STATE_FILE).is_file()  # a checkpoint itself: no fall-back
    out = (p.parent.parent if p.parent.name == CHECKPOINT_DIR else p) if explicit else p
    cfg = read_run_config(out)
    try:
        hp = validate(cfg["algo"], cfg["env_id"], cfg["hyperparams"],
                      cfg["hyperparams_source"])
    except HyperparamError as exc:
        raise ValueError(f"{out / RUN_CONFIG_FILE}: hyperparameters: {exc}") from None
    normalised = hp.normalize is not None
    stream_ = stream or sys.stderr
    if explicit:
        ck, problem = p, checkpoint_problem(p, normalised)
        if problem is not None:
            raise ValueError(f"{problem} (resume from the run directory {out} to fall back "
                             "to its last intact checkpoint)")
    else:
        ck, skipped = intact_checkpoint(out, normalised)
        for bad, problem in skipped:
            print(f"[resume] checkpoint {bad.name} is damaged ({problem}); resuming from "
                  f"the last intact one, {ck.name}", file=stream_, flush=True)
    state = read_state(ck)
    opts = options or RunOptions(**cfg["options"])
    total = int(total_steps if total_steps is not None else cfg["total_steps"])
    start = int(state["timesteps"])
    if start >= total:
        raise ValueError(f"{ck}: the checkpoint is at {start:,} steps, the run's total is "
                         f"{total:,}: pass a larger total_steps to train on")
    env_rec = env_record(hp.env_id, hp.env_kwargs, hp.env_wrapper, hp.road_randomization)
    _setup_torch(opts.torch_threads)
    gen = int(state.get("generation", 0)) + 1
    run = RunLoop(hp, out, int(cfg["seed"]), total, opts, stream_, gen)
    run.dt = env_rec["control_period_s"]
    run.curve = list(state["curve"])
    run._logged = {int(r["timesteps"]) for r in run.curve}  # in TensorBoard already
    best = state["best"]
    run.best = float(best) if best is not None else -math.inf
    run.best_step = int(state["best_step"])
    # a checkpoint from before select_by chose by the validation return
    best_score = state.get("best_score", best)
    run.best_score = float(best_score) if best_score is not None else -math.inf
    run.wall_before = float(state["wall_s"])
    run.eval_wall = float(state.get("eval_wall_s", 0.0))
    road = training_road_seed(run.seed, gen)
    venv, _ = make_vec_env(hp.env_id, hp.env_kwargs, hp.n_envs, road, None, 1, run.gamma,
                           wrapper=hp.env_wrapper, vec_env=opts.vec_env,
                           road_randomization=hp.road_randomization)
    if (ck / VECNORMALIZE_FILE).is_file():
        vn_path = ck / VECNORMALIZE_FILE
        run.vn = load_normaliser_file(vn_path, int(np.prod(venv.observation_space.shape)))
        try:
            run.vn.set_venv(venv)
        except (ValueError, AssertionError) as exc:
            raise ValueError(f"{vn_path}: does not fit the run's environment ({exc})"
                             ) from None
        run.vn.training = True
        venv = run.vn
    if hp.frame_stack > 1:
        from stable_baselines3.common.vec_env import VecFrameStack

        venv = VecFrameStack(venv, hp.frame_stack)
    run.venv = venv
    prices = state.get("tyre_prices")
    if prices:  # the dual ascent goes on from the prices it had reached
        venv.env_method("set_tyre_prices", prices)
    cls = algorithm_class(hp.algo)
    run.model = load_model_file(cls, ck / MODEL_FILE, env=venv, device="cpu",
                                tensorboard_log=_tb_dir(out, opts))
    if (ck / REPLAY_FILE).is_file():
        try:
            run.model.load_replay_buffer(ck / REPLAY_FILE)
        except Exception as exc:  # noqa: BLE001 - any unpickling failure, named
            raise ValueError(f"{ck / REPLAY_FILE}: not the replay buffer ces-train saves "
                             f"({type(exc).__name__}: {exc})") from None
    run.model.set_random_seed(run.seed + 7919 * gen)
    run.venv.seed(road)
    run.episodes_before = int(state.get("episodes", 0))
    # recorded only now that the checkpoint has loaded: a refused resume changes nothing
    # what the resume ran with: its command, its total and its options (which the
    # manifest's training.options then reports: the run's options are the latest ones)
    cfg["total_steps"] = total
    cfg.setdefault("resumed", []).append({"from": str(ck), "at_step": start,
                                          "command": list(sys.argv), "total_steps": total,
                                          "options": dataclasses.asdict(opts)})
    cfg["options"] = dataclasses.asdict(opts)
    atomic_write_json(out / RUN_CONFIG_FILE, jsonable(cfg), indent=1)
    run.learn(start, callbacks)
    return _finish(run, env_rec, cfg)


def _finish(run: RunLoop, env_rec: dict[str, Any], run_cfg: dict[str, Any]) -> dict[str, Any]:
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

    man = manifest(run, env_rec, run_cfg, t)
    atomic_write_json(run.out / MANIFEST_FILE, jsonable(man), indent=1)
    bundle = load_bundle(run.out, "best")
    test = evaluate_on_seeds(bundle.model, run.hp.env_id, run.hp.env_kwargs, run.test_seeds,
                             bundle.normaliser, run.hp.frame_stack,
                             wrapper=run.hp.env_wrapper)
    man["results"]["test"] = test
    atomic_write_json(run.out / MANIFEST_FILE, jsonable(man), indent=1)
    plot_learning_curve(run.curve, run.out / CURVE_FIGURE, title=man["name"],
                        best_step=run.best_step, select_by=run.select_by)
    if run.opt.progress and t > run.total:
        rollout = getattr(run.model, "n_steps", 1) * run.model.n_envs  # the model's own
        print(f"[{run.tag}] {t - run.total:,} steps beyond the target of {run.total:,}: "
              f"{run.hp.algo} collects whole rollouts ({rollout:,} steps a rollout), the "
              "last one finished past the target", file=run.stream, flush=True)
    if run.opt.progress:
        print(f"[{run.tag}] done: {t:,} steps in {run.wall() / 60:.1f} min; best validation "
              f"{run.best:+.3f}/s at {run.best_step:,}; test ({len(run.test_seeds)} roads) "
              f"{test['return_per_s']:+.3f}/s, a_wk {test['awk_rms_m_s2']:.3f} m/s^2, "
              f"tyre {test['tyre_load_rms_ratio']:.3f}  ->  {run.out}",
              file=run.stream, flush=True)
    run.venv.close()
    return man
