"""Environments of a training run: the vectorised training env, crash isolation, and the
fast evaluation on fixed road seeds (imports stable-baselines3)."""

from __future__ import annotations

import copy
import logging
import math
import traceback
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

log = logging.getLogger("ces_train")


class SkipEpisodeOnError(gym.Wrapper):
    """Crash isolation: an exception in ``step`` ends the episode instead of the run.

    The error is logged with the env index, the road seed the episode's stream started
    from and the episode number; the step returns the last observation, reward 0,
    ``truncated=True`` (so the learner bootstraps instead of treating it as a terminal
    state) and ``info["env_error"]``.  The next ``reset`` starts a fresh episode.

    Parameters
    ----------
    env : gymnasium.Env
    index : int
        The env's index in its vector env (for the log).
    max_errors : int
        More errors than this in one env re-raise (a broken configuration, not a bad
        episode).
    """

    def __init__(self, env: gym.Env, index: int = 0, max_errors: int = 20) -> None:
        super().__init__(env)
        self.index = index
        self.max_errors = max_errors
        self.errors: list[dict[str, Any]] = []
        self._seed: int | None = None
        self._episode = -1
        self._last_obs = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._seed = int(seed)
        self._episode += 1
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = obs
        return obs, info

    def step(self, action):
        try:
            obs, r, term, trunc, info = self.env.step(action)
        except Exception as exc:  # noqa: BLE001 - logged, episode skipped
            rec = {"env_index": self.index, "road_seed": self._seed,
                   "episode": self._episode, "error": f"{type(exc).__name__}: {exc}"}
            self.errors.append(rec)
            log.warning("env %d (road seed stream %s, episode %d): %s; episode skipped",
                        self.index, self._seed, self._episode, rec["error"])
            log.debug("%s", traceback.format_exc())
            if len(self.errors) > self.max_errors:
                raise
            return self._last_obs, 0.0, False, True, {"env_error": rec["error"]}
        self._last_obs = obs
        return obs, r, term, trunc, info


def make_env(env_id: str, env_kwargs: Mapping[str, Any], index: int = 0,
             skip_errors: bool = True, wrapper: str | None = None) -> gym.Env:
    """One environment of ``env_id`` with ``env_kwargs`` (merged recursively by the
    ces_env entry points), its observation wrapper
    (:data:`controllers.observers.OBSERVATION_WRAPPERS`), crash-isolated and monitored."""
    from stable_baselines3.common.monitor import Monitor

    env = gym.make(env_id, **copy.deepcopy(dict(env_kwargs)))
    if wrapper is not None:
        from controllers.observers import wrapper_class

        env = wrapper_class(wrapper)(env)
    if skip_errors:
        env = SkipEpisodeOnError(env, index)
    return Monitor(env)


#: Training vector envs: ``dummy`` (SB3's DummyVecEnv over single envs, each wrapped) or
#: ``batched`` (:class:`ces_env.sb3.CesVecEnv`: all cars in two compiled calls a step).
VEC_ENVS = ("dummy", "batched")


def make_vec_env(env_id: str, env_kwargs: Mapping[str, Any], n_envs: int, road_seed: int,
                 normalize: Mapping[str, Any] | None, frame_stack: int, gamma: float,
                 training: bool = True, wrapper: str | None = None, vec_env: str = "dummy"):
    """``DummyVecEnv`` (or the batch) -> ``VecNormalize`` -> ``VecFrameStack`` (rl-zoo3's
    order).

    Parameters
    ----------
    road_seed : int
        Env k's first reset uses ``road_seed + k``; later episodes continue its stream.
    normalize : mapping or None
        ``VecNormalize`` arguments (``gamma`` defaults to the algorithm's).
    training : bool
        False: frozen statistics and raw rewards (evaluation).
    wrapper : str, optional
        Observation wrapper (:func:`make_env`).
    vec_env : {"dummy", "batched"}
        ``batched``: the cars are one :class:`ces_env.sb3.CesVecEnv` under SB3's
        ``VecMonitor`` (same episodes as ``dummy``: car k is seeded ``road_seed + k``);
        it takes no observation wrapper (those wrap single envs), and a physical failure
        ends the car's episode inside the batch instead of raising.

    Returns
    -------
    venv, vecnormalize
        The outermost wrapper, and the ``VecNormalize`` (or None).
    """
    from stable_baselines3.common.vec_env import (
        DummyVecEnv,
        VecFrameStack,
        VecMonitor,
        VecNormalize,
    )

    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env = {vec_env!r} is not one of {VEC_ENVS}")
    if vec_env == "batched":
        if wrapper is not None:
            raise ValueError(f"vec_env = 'batched' takes no env_wrapper (got {wrapper!r}): "
                             "observation wrappers wrap single envs; use vec_env = 'dummy'")
        from ces_env.sb3 import make_sb3_vec_env

        venv = VecMonitor(make_sb3_vec_env(env_id, n_envs, **copy.deepcopy(dict(env_kwargs))))
    else:
        fns = [(lambda k=k: make_env(env_id, env_kwargs, k, skip_errors=training,
                                     wrapper=wrapper))
               for k in range(n_envs)]
        venv = DummyVecEnv(fns)
    venv.seed(road_seed)
    vn = None
    if normalize is not None:
        kw = {"gamma": gamma, **dict(normalize)}
        if not training:
            kw.update(training=False, norm_reward=False)
        vn = VecNormalize(venv, **kw)
        venv = vn
    if frame_stack > 1:
        venv = VecFrameStack(venv, frame_stack)
    return venv, vn


def evaluate_on_seeds(model: Any, env_id: str, env_kwargs: Mapping[str, Any],
                      seeds: Sequence[int], normalizer: Any = None, frame_stack: int = 1,
                      deterministic: bool = True, wrapper: str | None = None
                      ) -> dict[str, Any]:
    """One episode per road seed, all at once, with frozen normalisation statistics.

    The environments are those of training (same id and kwargs), wrapped as in training
    but with the statistics of ``normalizer`` frozen and raw rewards.  Each env plays
    its first episode only.

    Parameters
    ----------
    model : stable_baselines3 model
    seeds : sequence of int
        Road seeds (:mod:`training.protocol`: validation or test).
    normalizer : VecNormalize, optional
        The training statistics (copied, not updated).
    frame_stack, wrapper
        As in training (:func:`make_vec_env`).

    Returns
    -------
    dict
        ``return_per_s`` (mean over episodes of return / duration), its ``_std``,
        ``returns_per_s`` (each episode), ``terms_per_s`` (each reward term, mean),
        ``awk_rms_m_s2`` and ``tyre_load_rms_ratio`` (RMS over all steps of the env's
        online Wk-weighted body acceleration and of F_dyn / F_static, mean over
        episodes), ``terminated`` (episodes ended by a physical failure) and
        ``seeds``.
    """
    n = len(seeds)
    if n == 0:
        raise ValueError("evaluate_on_seeds: no seeds")
    norm = None if normalizer is None else {
        "norm_obs": normalizer.norm_obs, "clip_obs": normalizer.clip_obs,
        "epsilon": normalizer.epsilon}
    venv, vn = make_vec_env(env_id, env_kwargs, n, 0, norm, frame_stack, 0.99,
                            training=False, wrapper=wrapper)
    if vn is not None:
        vn.obs_rms = copy.deepcopy(normalizer.obs_rms)
    base = venv.unwrapped
    seeds = [int(s) for s in seeds]
    if seeds == list(range(seeds[0], seeds[0] + n)):
        base.seed(seeds[0])  # env j: seeds[0] + j at the next reset
    else:
        base._seeds = seeds  # DummyVecEnv's per-env seeds of the next reset
    env0 = base.envs[0].unwrapped
    dt = float(env0.dt)
    f_static = float(env0.config.car_params.static_tyre_load_n)
    obs = venv.reset()
    done = np.zeros(n, bool)
    ret = np.zeros(n)
    steps = np.zeros(n, int)
    terms: dict[str, np.ndarray] = {}
    awk2 = np.zeros(n)
    tyre2 = np.zeros(n)
    term_fail = np.zeros(n, bool)
    state = None
    starts = np.ones(n, bool)
    while not done.all():
        act, state = model.predict(obs, state=state, episode_start=starts,
                                   deterministic=deterministic)
        obs, rew, dones, infos = venv.step(act)
        starts = dones
        for j in np.flatnonzero(~done):
            info = infos[j]
            ret[j] += float(rew[j])
            steps[j] += 1
            for k, v in info.get("rewards", {}).items():
                terms.setdefault(k, np.zeros(n))[j] += v
            awk2[j] += info["weighted_body_acceleration_m_s2"] ** 2
            tyre2[j] += (info["tyre_force_dynamic_n"] / f_static) ** 2
            if dones[j]:
                done[j] = True
                term_fail[j] = not info.get("TimeLimit.truncated", False)
    venv.close()
    dur = steps * dt
    per_s = ret / dur
    return {
        "return_per_s": float(per_s.mean()), "return_per_s_std": float(per_s.std()),
        "returns_per_s": per_s.tolist(),
        "terms_per_s": {k: float((v / dur).mean()) for k, v in terms.items()},
        "awk_rms_m_s2": float(np.mean(np.sqrt(awk2 / steps))),
        "tyre_load_rms_ratio": float(np.mean(np.sqrt(tyre2 / steps))),
        "terminated": int(term_fail.sum()), "seeds": [int(s) for s in seeds],
        "duration_s": float(dur.mean()),
    }


def finite_or_nan(x: Any) -> float:
    """``x`` as a float, NaN when it is not a finite number."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan
