"""stable-baselines3 adapter: the batched environment as an SB3 ``VecEnv``.

stable-baselines3 does not take a Gymnasium ``VectorEnv``; it wants its own
:class:`stable_baselines3.common.vec_env.VecEnv`, whose cars reset in the step that ends
their episode (the final observation goes to ``infos[j]["terminal_observation"]``, and
``infos[j]["TimeLimit.truncated"]`` says whether the time limit ended it), as
``DummyVecEnv`` does.  :class:`CesVecEnv` gives exactly that on a
:class:`ces_env.env.batch.CarBatch`, so N cars step in two compiled calls instead of N
Python environments.  Car j is seeded ``seed + j`` (``VecEnv.seed``), as ``DummyVecEnv``
seeds its environments, so a run on :class:`CesVecEnv` and on ``DummyVecEnv`` over N
single environments gives the same episodes.  Its ``infos`` are SB3's list of one dict
per car, as ``DummyVecEnv`` gives them: SB3 has no ``_key`` masks (those are the
Gymnasium ``VectorEnv`` convention, which :mod:`ces_env.env.vector` follows).

Importing this module needs stable-baselines3 (the ``rl`` extra); the rest of the
package does not.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ces_env import ENV_ID, TASK_IDS
from ces_env.common.validation import integer
from ces_env.env.batch import actions_to_currents
from ces_env.env.config import EnvConfig
from ces_env.env.presets import resolve_id, task_preset
from ces_env.env.shell import TERMINATED, TRUNCATED
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv


class CesVecEnv(VecEnv):
    """N cars of :class:`ces_env.env.vector.SemiActiveQuarterCarVectorEnv` as an SB3 VecEnv.

    Parameters
    ----------
    num_envs : int
        Batch size.
    config : EnvConfig, optional
        Shared by all cars; ``overrides`` as for the single environment.
    info_keys : sequence of str
        ``info`` entries of the single environment to copy into each car's info dict
        every step (e.g. ``("weighted_body_acceleration_m_s2",)``); default none, so a
        step builds no per-car data but the empty dicts SB3 requires.
    per_car : mapping of str to sequence of float, optional
        As for :class:`~ces_env.env.vector.SemiActiveQuarterCarVectorEnv`.
    parallel : bool, optional
        As for :class:`~ces_env.env.vector.SemiActiveQuarterCarVectorEnv`.
    **overrides
        :class:`EnvConfig` fields, nested ones as dicts (as for the single environment).

    Notes
    -----
    ``env_method``, ``get_attr`` and ``set_attr`` reach the batched environment itself
    (there are no N Python environments); ``get_attr`` returns its value once per car.
    The rules of the batched environment hold: :meth:`seed` takes None or an int >= 0
    (not a bool, float or string), :meth:`reset` checks every car's options and draws
    every road before it touches a car (a refused reset changes nothing), and a step
    before the first :meth:`reset` raises RuntimeError.
    """

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, *,
                 info_keys: Sequence[str] = (),
                 per_car: Mapping[str, Sequence[float]] | None = None,
                 parallel: bool | None = None, **overrides: Any) -> None:
        self.venv = SemiActiveQuarterCarVectorEnv(num_envs, config, per_car=per_car,
                                                  parallel=parallel, **overrides)
        self.batch = self.venv.batch
        self.render_mode = None
        known = set(self.batch.truth_names) | {
            "weighted_body_acceleration_m_s2", "current_command_a", "time_s"}
        for k in info_keys:
            if k not in known:
                raise ValueError(f"info_keys entry {k!r} is not one of {sorted(known)}")
        self.info_keys = tuple(info_keys)
        super().__init__(self.venv.num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    # -- VecEnv API -------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed car j with ``seed + j`` at the next :meth:`reset` (SB3's ``VecEnv.seed``).

        Parameters
        ----------
        seed : int, optional
            An int >= 0 (a Python or numpy integer, not a bool); None: a random one.

        Returns
        -------
        list of int
            The seed of each car.

        Raises
        ------
        TypeError, ValueError
            Not None nor an int >= 0 (the message starts "seed = ").
        """
        return super().seed(None if seed is None else integer("seed", seed, 0))

    def reset(self) -> np.ndarray:
        """Reset every car (seeds of :meth:`seed` and options of ``set_options`` once).

        Every car's options are checked and every road drawn before a car is touched: a
        refused reset changes nothing (the seeds and options stay pending).
        """
        venv = self.venv
        n = self.num_envs
        plans = [venv.batch.reset_plan(self._options[j] or None) for j in range(n)]
        rngs = [venv.rngs[j] if self._seeds[j] is None
                else seeding.np_random(int(self._seeds[j]))[0] for j in range(n)]
        venv.batch.reset_cars(range(n), rngs, plans)
        venv.rngs[:] = rngs
        for j in range(n):
            self.reset_infos[j] = {}
        venv._autoreset[:] = False
        venv._was_reset = True
        self._reset_seeds()
        self._reset_options()
        return self.batch.shell.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions of the next :meth:`step_wait`.

        Parameters
        ----------
        actions : ndarray
            One action per car.

        Raises
        ------
        RuntimeError
            Before the first :meth:`reset`.
        """
        if not self.venv._was_reset:
            raise RuntimeError("call reset() before step()")
        self._actions = np.asarray(actions)

    def step_wait(self):
        """Step every car; cars whose episode ended are reset in the same step."""
        if self._actions is None:
            raise RuntimeError("step_async must be called before step_wait")
        venv = self.venv
        batch = self.batch

        currents = actions_to_currents(self._actions, self.num_envs, venv.config.action_mode,
                                       batch.current_range_a)
        self._actions = None
        batch.set_commands(currents)
        batch.step(venv.rngs)
        sh = batch.shell
        done_code = sh.done
        rewards = sh.reward.astype(np.float32)
        dones = done_code != 0
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if self.info_keys:
            arrays = batch.info_arrays()
            for k in self.info_keys:
                col = arrays[k]
                for j in range(self.num_envs):
                    infos[j][k] = float(col[j])
        obs = sh.obs.copy()
        for j in np.flatnonzero(dones):
            j = int(j)
            infos[j]["terminal_observation"] = obs[j].copy()
            infos[j]["TimeLimit.truncated"] = bool(done_code[j] == TRUNCATED)
            if done_code[j] == TERMINATED:
                infos[j]["failure"] = batch.failure(j)
            batch.reset_car(j, venv.rngs[j])
            obs[j] = sh.obs[j]
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Nothing to release (no worker processes)."""

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The batched environment's attribute, once per selected car.

        Parameters
        ----------
        attr_name : str
            The attribute.
        indices : int or sequence of int, optional
            The cars (default all).

        Returns
        -------
        list
        """
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute of the batched environment (shared by every car).

        Parameters
        ----------
        attr_name : str
            The attribute.
        value : object
            Its new value.
        indices : int or sequence of int, optional
            The cars (default all).
        """
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs
                   ) -> list[Any]:
        """Call a method of the batched environment once; its result once per car.

        Parameters
        ----------
        method_name : str
            The method.
        *method_args
            Its positional arguments.
        indices : int or sequence of int, optional
            The cars (default all).
        **method_kwargs
            Its keyword arguments (an unknown one raises the method's TypeError).

        Returns
        -------
        list
        """
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        """No car is wrapped (there are no per-car environments).

        Parameters
        ----------
        wrapper_class : type
            The wrapper asked about.
        indices : int or sequence of int, optional
            The cars (default all).

        Returns
        -------
        list of bool
        """
        return [False for _ in self._get_indices(indices)]


def make_sb3_vec_env(env_id_or_config: str | EnvConfig | None = None, num_envs: int = 1,
                     seed: int | None = None, **kwargs: Any) -> CesVecEnv:
    """An SB3 ``VecEnv`` of ``num_envs`` cars stepped as one batch.

    Parameters
    ----------
    env_id_or_config : str or EnvConfig, optional
        A registered id of this package (the default env or an RL task preset of
        :mod:`ces_env.env.presets`; its kwargs become the config) or a config.
    num_envs : int
        Cars in the batch.
    seed : int, optional
        Car j is seeded ``seed + j`` at the first reset (an int >= 0, :meth:`CesVecEnv.seed`).
    **kwargs
        Config overrides and :class:`CesVecEnv` options.

    Returns
    -------
    CesVecEnv
    """
    options = {k: kwargs.pop(k) for k in ("info_keys", "per_car", "parallel") if k in kwargs}
    if isinstance(env_id_or_config, str):
        env_id = resolve_id(env_id_or_config)  # a deprecated id warns
        if env_id == ENV_ID:
            config = EnvConfig().replace(**kwargs) if kwargs else EnvConfig()
        else:
            try:
                preset = task_preset(env_id)
            except ValueError:
                raise ValueError(f"env id {env_id!r} is not one of this package's: "
                                 f"{[ENV_ID, *TASK_IDS.values()]}") from None
            config = preset.config(**kwargs)  # a bad override names its field
    else:
        config = env_id_or_config or EnvConfig()
        if kwargs:
            config = config.replace(**kwargs)
    venv = CesVecEnv(num_envs, config, **options)
    if seed is not None:
        venv.seed(seed)
    return venv
