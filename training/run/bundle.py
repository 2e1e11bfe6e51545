"""What a run's bundle records: its environment, its manifest, the package versions.

:func:`env_record` builds the environment once to resolve what the bundle must know
(control period, road, sensors, reward, car, observation names); :func:`manifest` is the
bundle's ``agent.json`` (:mod:`controllers.agent` reads it).  Imports gymnasium, the
bundle layout of :mod:`controllers.agent` and the report's JSON helpers.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from typing import TYPE_CHECKING, Any

from ces_env.common.provenance import git_revision, jsonable, package_versions
from ces_env.env.presets import task_preset
from controllers.agent import (
    BUNDLE_FORMAT,
    BUNDLE_VERSION,
    CURVE_FILE,
    FINAL_DIR,
    MODEL_FILE,
    observation_label,
)
from controllers.observers import wrapper_class
from training.envs import ROAD_RANDOMIZATION, RoadRandomization
from training.hyperparams import ALGOS
from training.protocol import training_road_seed

#: The learning-curve figure of a bundle (beside ``learning_curve.csv``).
CURVE_FIGURE = "learning_curve.png"

if TYPE_CHECKING:
    from training.run.loop import RunLoop


def task_name(env_id: str) -> str:
    """``Comfort`` for ``ces_env/SemiActiveQuarterCar-Comfort-v1``, else the id's name.

    Parameters
    ----------
    env_id : str
        An env id (with or without namespace).

    Returns
    -------
    str
        The task preset's name, or the id without namespace.
    """
    try:
        return task_preset(env_id).name
    except ValueError:
        return env_id.split("/")[-1].split(":")[-1]


def bundle_package_versions() -> dict[str, str]:
    """Versions of Python and of the packages a bundle depends on."""
    return package_versions(("ces-env", "numpy", "scipy", "gymnasium", "numba",
                             "stable-baselines3", "torch", "sb3-contrib", "tensorboard"))


def env_record(env_id: str, env_kwargs: dict[str, Any], wrapper: str | None = None,
               road_randomization: dict[str, Any] | None = None) -> dict[str, Any]:
    """What a bundle records of its environment (the env is built once to resolve it).

    ``road`` is the id's road (validation, test, and every training episode unless
    ``road_randomization`` says otherwise: ``{"classes": [...], "speeds_m_s": [lo, hi],
    "wrapper": ...}``, what the training episodes drew from, or None).

    Parameters
    ----------
    env_id : str
        The registered env id.
    env_kwargs : dict
        Its arguments (JSON-ready values).
    wrapper : str, optional
        The observation wrapper; its names are recorded as ``policy_inputs``.
    road_randomization : dict, optional
        :class:`training.envs.RoadRandomization` options (checked against the env).

    Returns
    -------
    dict
        ``id``, ``kwargs``, ``control_period_s``, ``action_mode``, ``fidelity``,
        ``episode_duration_s``, ``road``, ``sensors``, ``reward``, ``car``,
        ``observation_names``, ``policy_inputs`` and ``road_randomization``.
    """
    import gymnasium as gym


    env = gym.make(env_id, **json.loads(json.dumps(env_kwargs)))
    if road_randomization is not None:  # validates the draws against this env

        RoadRandomization(env, **road_randomization)
    u = env.unwrapped
    cfg = u.config
    names = list(u.observation_names)
    if wrapper is not None:
        names = list(wrapper_class(wrapper)(env).observation_names)
    rec = {"id": env_id, "kwargs": jsonable(env_kwargs),
           "control_period_s": float(cfg.control_period_s),
           "action_mode": cfg.action_mode, "fidelity": cfg.fidelity,
           "episode_duration_s": float(cfg.episode_duration_s),
           "road": jsonable(dataclasses.asdict(cfg.road)),
           "sensors": jsonable(dataclasses.asdict(cfg.sensors)),
           "reward": jsonable(dataclasses.asdict(cfg.reward)),
           "car": cfg.car if isinstance(cfg.car, str) else jsonable(
               dataclasses.asdict(cfg.car)),
           "observation_names": list(u.observation_names), "policy_inputs": names}
    rec["road_randomization"] = None
    if road_randomization is not None:
        rec["road_randomization"] = {
            **jsonable(road_randomization), "wrapper": ROAD_RANDOMIZATION,
            "distribution": "class: equal probability over classes; speed: uniform in "
                            "speeds_m_s [m/s]; drawn at every training episode's reset"
                            + ("; reward: comfort and tyre load relative to the drawn "
                               "road's best constant current (training.envs."
                               "RoadRandomization)" if road_randomization.get("reward")
                               else "")}
    env.close()
    return rec


def manifest(run: RunLoop, env_rec: dict[str, Any], run_cfg: dict[str, Any], t: int
             ) -> dict[str, Any]:
    """The bundle's manifest (``agent.json``) of ``run`` after ``t`` steps.

    Parameters
    ----------
    run : RunLoop
        The run (hyperparameters, seeds, curve, best model, wall times).
    env_rec : dict
        :func:`env_record` of its environment.
    run_cfg : dict
        The run's configuration (``run_config.json``: ``total_steps``, ``options``,
        ``command``, ``resumed``).
    t : int
        Training steps done.

    Returns
    -------
    dict
        The manifest that :func:`controllers.agent.read_manifest` reads.
    """

    hp = run.hp
    sensors = env_rec["sensors"]
    # the full car's sensor set is fixed (no names, no preview): its observation names
    names = sensors.get("names", env_rec["observation_names"])
    preview = sensors.get("preview_distances_m", [])
    mode, text = observation_label(names, preview, hp.env_wrapper)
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
        "observation": {"names": names, "preview_distances_m": preview,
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
        "versions": bundle_package_versions(), "git_revision": git_revision(),
        "platform": platform.platform(),
    }


def plot_learning_curve(curve: list[dict[str, Any]], path: Any, title: str = "",
                        best_step: int | None = None, select_by: str = "validation_return"
                        ) -> None:
    """Draw a run's learning curve (``learning_curve.png`` of the bundle).

    Top: the validation return per second on the env id's road and the training return
    (last 20 episodes), and, with a road-relative reward, the road-relative validation
    score (best constant current about -1); the model kept (``best_step``) marked.
    Bottom: the validation Wk RMS and the tyre load.

    Parameters
    ----------
    curve : list of dict
        The rows of ``learning_curve.csv`` (:data:`training.run.loop.CURVE_COLUMNS`).
    path : path-like
        The PNG to write (replaced).
    title : str
        Figure title (the bundle's name).
    best_step : int, optional
        The step of the model kept.
    select_by : str
        What chose it (:class:`~training.run.options.RunOptions`), for the legend.
    """
    import matplotlib

    matplotlib.use("Agg")
    import math

    import matplotlib.pyplot as plt

    if not curve:
        return
    t = [r["timesteps"] / 1e6 for r in curve]

    def col(k):
        return [float(r.get(k, math.nan)) if r.get(k) is not None else math.nan
                for r in curve]

    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True,
                                 constrained_layout=True)
    ax.plot(t, col("val_return_per_s"), "o-", ms=3, label="validation, own road")
    ax.plot(t, col("train_return_per_s"), "-", alpha=0.6, label="training (last 20 ep.)")
    rel = col("val_road_relative_per_s")
    if any(math.isfinite(v) for v in rel):
        ax.plot(t, rel, "s-", ms=3, label="validation, road-relative (all classes)")
    if best_step is not None and best_step >= 0:
        ax.axvline(best_step / 1e6, color="k", ls=":", lw=1,
                   label=f"model kept ({select_by})")
    ax.set_ylabel("return [1/s]")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title, fontsize=10)
    bx.plot(t, col("val_awk_rms_m_s2"), "o-", ms=3, color="C0", label="Wk RMS [m/s^2]")
    bx.set_ylabel("validation Wk RMS [m/s^2]")
    cx = bx.twinx()
    cx.plot(t, col("val_tyre_load_rms_ratio"), "s-", ms=3, color="C3",
            label="tyre load RMS / static")
    cx.set_ylabel("tyre load RMS / static", color="C3")
    bx.set_xlabel("training steps [millions]")
    fig.savefig(path, dpi=110)
    plt.close(fig)
