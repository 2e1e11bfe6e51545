"""Batched environment: N quarter cars, every step two compiled calls over all of them.

The cars are one :class:`ces_env.env.batch.CarBatch` (the single environment is a batch of
one, so single and batched environments cannot drift apart): actions are mapped to
currents by one vectorised call, the physics of all N cars is one kernel call (spread
over numba's threads for large batches), observation, reward, termination and
truncation one more; ``infos`` are arrays, never per-car dicts.  Python touches a car
only when it resets.  No process pool: a car-step costs about a microsecond.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ces_env.env.batch import CarBatch, actions_to_currents
from ces_env.env.config import EnvConfig
from ces_env.env.shell import TERMINATED, TRUNCATED


class SemiActiveQuarterCarVectorEnv(VectorEnv):
    """N independent :class:`ces_env.env.single.SemiActiveQuarterCarEnv` in one batch.

    Parameters
    ----------
    num_envs : int
        Batch size.
    config : EnvConfig, optional
        Shared by all cars; ``overrides`` as for the single environment
        (``randomize={path: (kind, a, b)}`` draws per-car parameters at each reset).
    per_car : mapping, optional
        Fixed per-car parameters ``{dotted path: num_envs values}``
        (:class:`ces_env.env.batch.CarBatch`).
    parallel : bool, optional
        Spread the physics over numba's threads (default: for 64 cars or more).
    **overrides
        Fields of ``config`` to change, nested ones as dicts; an unknown key raises
        ValueError naming it.

    Notes
    -----
    Autoreset mode ``NEXT_STEP`` (Gymnasium's default): the step after a car's episode
    ended resets that car and returns its first observation with reward 0 (its action
    is ignored).  ``reset`` with an integer seed seeds car j with ``seed + j`` (so N
    single environments seeded ``seed + j`` give the same episodes);
    ``options={"reset_mask": mask}`` resets only the masked cars.  ``infos`` holds the
    single environment's info entries as arrays (``rewards`` flattened to
    ``reward_<term>``, ``failure`` as strings, ``""`` for none).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, *,
                 per_car: Mapping[str, Sequence[float]] | None = None,
                 parallel: bool | None = None, **overrides: Any) -> None:
        cfg = EnvConfig.from_arguments(config, overrides)  # config="dynamic" is a TypeError
        self.config = cfg
        self.batch = CarBatch(cfg, num_envs, per_car=per_car, parallel=parallel)
        self.system = self.batch.system
        self.num_envs = self.batch.n_cars
        lo, hi = self.batch.current_range_a
        if cfg.action_mode == "normalised":
            single_action = spaces.Box(-1.0, 1.0, (1,), np.float32)
        else:
            single_action = spaces.Box(np.float32(lo), np.float32(hi), (1,), np.float32)
        self.single_action_space = single_action
        self.single_observation_space = spaces.Box(self.batch.low.astype(np.float32),
                                                   self.batch.high.astype(np.float32),
                                                   dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.observation_names = self.batch.observation_names
        self.rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._was_reset = False

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None):
        """Reset all cars, or those of ``options["reset_mask"]``.

        Parameters
        ----------
        seed : int or sequence of int or None, optional
            An int seeds car j with ``seed + j``; a sequence gives one seed per car.
        options : dict, optional
            ``reset_mask`` (bool per car) and the single environment's reset options.

        Returns
        -------
        observations : ndarray
        infos : dict
        """
        opts = dict(options or {})
        mask = opts.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(self.num_envs, bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != bool:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},), got {mask!r}")
        if seed is None or isinstance(seed, int | np.integer):
            if isinstance(seed, bool):
                raise ValueError(f"seed = {seed!r} must be an int, a list of ints or None")
            seeds = [None if seed is None else int(seed) + j for j in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        for j in np.flatnonzero(mask):
            if seeds[j] is not None:
                self.rngs[j] = seeding.np_random(int(seeds[j]))[0]
            self.batch.reset_car(int(j), self.rngs[j], opts)
        self._autoreset[mask] = False
        self._was_reset = True
        return self.batch.shell.obs.copy(), self.batch.info_arrays()

    def step(self, actions):
        """Advance every car one control period.

        Parameters
        ----------
        actions : array_like
            One action per car.

        Returns
        -------
        tuple
            Batched ``(observations, rewards, terminations, truncations, infos)``.
        """
        if not self._was_reset:
            raise RuntimeError("call reset() before step()")
        batch = self.batch
        currents = actions_to_currents(actions, self.num_envs, self.config.action_mode,
                                       batch.current_range_a)
        resetting = self._autoreset
        any_reset = bool(resetting.any())
        if any_reset:
            for j in np.flatnonzero(resetting):
                batch.reset_car(int(j), self.rngs[j])
            batch.skip(resetting)
            batch.set_commands(currents, ~resetting)
        else:
            batch.set_commands(currents)
        batch.step(self.rngs)
        if any_reset:
            batch.skip(None)
        # a car reset this step was left alone by the step: its reset cleared its reward
        # terms and its done state, so it reports reward 0 and neither end
        sh = batch.shell
        rewards = sh.reward.copy()
        terminated = sh.done == TERMINATED
        truncated = sh.done == TRUNCATED
        infos = batch.info_arrays()
        self._autoreset = terminated | truncated
        return sh.obs.copy(), rewards, terminated, truncated, infos
