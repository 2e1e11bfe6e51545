"""Batched environment: N quarter cars advanced by one compiled kernel call per step.

The physics of all N cars is one :class:`ces_env.system.QuarterCarSystem` with
``n_envs = N``; observation, reward and info of car j are made by the same code as the
single environment (a :class:`ces_env.env.SemiActiveQuarterCarEnv` shell bound to row j),
so single and batched environments cannot drift apart.  No process pool: a step costs
microseconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .config import EnvConfig
from .env import SemiActiveQuarterCarEnv
from .system import F_CMD, QuarterCarSystem, SystemNumerics


class SemiActiveQuarterCarVectorEnv(VectorEnv):
    """N independent :class:`ces_env.env.SemiActiveQuarterCarEnv` in one batch.

    Parameters
    ----------
    num_envs : int
        Batch size.
    config : EnvConfig, optional
        Shared by all cars; ``overrides`` as for the single environment.

    Notes
    -----
    Autoreset mode ``NEXT_STEP`` (Gymnasium's default): the step after a car's episode
    ended resets that car and returns its first observation with reward 0.  ``reset``
    with an integer seed seeds car j with ``seed + j``.  ``infos`` holds the single
    environment's numeric info entries as arrays (``rewards`` flattened to
    ``reward_<term>``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None,
                 **overrides: Any) -> None:
        cfg = config or EnvConfig()
        if overrides:
            cfg = cfg.replace(**overrides)
        self.config = cfg
        self.num_envs = int(num_envs)
        self.system = QuarterCarSystem(
            cfg.car_params, cfg.damper, cfg.valve, cfg.fidelity, cfg.control_period_s,
            self.num_envs, SystemNumerics(physics_substep_s=cfg.physics_substep_s),
            cfg.map_cache_dir)
        self.envs = [SemiActiveQuarterCarEnv(cfg, _system=self.system, _index=j)
                     for j in range(self.num_envs)]
        e0 = self.envs[0]
        self.single_action_space = e0.action_space
        self.single_observation_space = e0.observation_space
        self.action_space = batch_space(e0.action_space, self.num_envs)
        self.observation_space = batch_space(e0.observation_space, self.num_envs)
        self.observation_names = e0.observation_names
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        if seed is None or isinstance(seed, int | np.integer):
            seeds = [None if seed is None else int(seed) + j for j in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        results = [env.reset(seed=s, options=options) for env, s in zip(self.envs, seeds,
                                                                           strict=True)]
        self._autoreset[:] = False
        return self._batch_obs([r[0] for r in results]), self._batch_info([r[1] for r in results])

    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape[0] != self.num_envs:
            raise ValueError(f"actions must have {self.num_envs} rows, got shape "
                             f"{actions.shape}")
        envf = self.system.envf
        for j, env in enumerate(self.envs):
            if not self._autoreset[j]:
                envf[j, F_CMD] = env.action_to_current(actions[j])
        self.system.step(None, raise_on_failure=False)
        obs, infos = [], []
        rewards = np.zeros(self.num_envs)
        terms = np.zeros(self.num_envs, dtype=bool)
        truncs = np.zeros(self.num_envs, dtype=bool)
        for j, env in enumerate(self.envs):
            if self._autoreset[j]:
                o, info = env.reset()
            else:
                o, rewards[j], terms[j], truncs[j], info = env._after_physics()
            obs.append(o)
            infos.append(info)
        self._autoreset = terms | truncs
        return self._batch_obs(obs), rewards, terms, truncs, self._batch_info(infos)

    def _batch_obs(self, obs: list[np.ndarray]) -> np.ndarray:
        return np.stack(obs).astype(np.float32, copy=False)

    @staticmethod
    def _batch_info(infos: list[dict[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, val in infos[0].items():
            if key == "rewards":
                for term in val:
                    out[f"reward_{term}"] = np.array([i["rewards"].get(term, 0.0)
                                                      for i in infos])
            elif key == "failure":
                out[key] = np.array([i[key] or "" for i in infos], dtype=object)
            else:
                out[key] = np.array([i[key] for i in infos])
        return out
