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

:class:`FullCarVecEnv` is the same on the full car's batch
(:class:`ces_env.env.full_car_batch.FullCarBatch`, ``ces_env/SemiActiveFullCar-v1``, four
actions per car); the plumbing both share is :class:`BatchVecEnv`.

Importing this module needs stable-baselines3 (the ``rl`` extra); the rest of the
package does not.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from ces_env import ENV_ID, FULL_CAR_ENV_ID, TASK_IDS
from ces_env.common.validation import integer
from ces_env.env.batch import actions_to_currents
from ces_env.env.config import EnvConfig
from ces_env.env.full_car import SemiActiveFullCarVectorEnv, corner_currents
from ces_env.env.full_car_config import FullCarConfig
from ces_env.env.presets import resolve_id, task_preset
from ces_env.env.shell import TERMINATED, TRUNCATED
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv


class BatchVecEnv(VecEnv):
    """The SB3 ``VecEnv`` plumbing shared by the quarter car's and the full car's adapters.

    A subclass builds its batched Gymnasium environment (``self.venv``: ``rngs``,
    ``config.action_mode``, ``single_observation_space``, ``single_action_space``,
    ``batch``) and says how the batch is stepped and read (:meth:`_advance`,
    :meth:`_observations`, :meth:`_failure`, :meth:`_info_names`); the seeding,
    reset-in-step, ``terminal_observation`` / ``TimeLimit.truncated`` infos and the
    attribute access are here once.  Not built directly.
    """

    def _init_batch(self, venv: Any, info_keys: Sequence[str]) -> None:
        """Attach the batched environment and check ``info_keys`` against it."""
        self.venv = venv
        self.batch = venv.batch
        self.render_mode = None
        known = set(self._info_names())
        for k in info_keys:
            if k not in known:
                raise ValueError(f"info_keys entry {k!r} is not one of {sorted(known)}")
        self.info_keys = tuple(info_keys)
        VecEnv.__init__(self, venv.num_envs, venv.single_observation_space,
                        venv.single_action_space)
        self._actions: np.ndarray | None = None

    # -- what a subclass says about its batch ----------------------------------------------
    def _info_names(self) -> Sequence[str]:  # pragma: no cover - abstract
        """The ``info`` entries :attr:`info_keys` may name."""
        raise NotImplementedError

    def _observations(self) -> np.ndarray:  # pragma: no cover - abstract
        """The batch's observation array (N, n_obs), a view."""
        raise NotImplementedError

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step every car with ``actions``; return the done codes and rewards (views)."""
        raise NotImplementedError  # pragma: no cover - abstract

    def _failure(self, j: int) -> str | None:  # pragma: no cover - abstract
        """Why car j's episode was terminated."""
        raise NotImplementedError

    def _reset_all(self, rngs: list, plans: list) -> None:
        """Reset every car with its generator and reset plan (all or none)."""
        self.batch.reset_cars(range(self.num_envs), rngs, plans)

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
        self._reset_all(rngs, plans)
        venv.rngs[:] = rngs
        for j in range(n):
            self.reset_infos[j] = {}
        venv._autoreset[:] = False
        venv._was_reset = True
        self._reset_seeds()
        self._reset_options()
        return self._observations().copy()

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
        actions, self._actions = self._actions, None
        done_code, reward = self._advance(actions)
        rewards = reward.astype(np.float32)
        dones = done_code != 0
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if self.info_keys:
            arrays = self.batch.info_arrays()
            for k in self.info_keys:
                col = arrays[k]
                for j in range(self.num_envs):
                    v = col[j]  # a per-corner entry is a row (copied), a scalar a float
                    infos[j][k] = v.copy() if isinstance(v, np.ndarray) else (
                        v.item() if isinstance(v, np.generic) else v)
        view = self._observations()
        obs = view.copy()
        for j in np.flatnonzero(dones):
            j = int(j)
            infos[j]["terminal_observation"] = obs[j].copy()
            infos[j]["TimeLimit.truncated"] = bool(done_code[j] == TRUNCATED)
            if done_code[j] == TERMINATED:
                infos[j]["failure"] = self._failure(j)
            self.batch.reset_car(j, self.venv.rngs[j])
            obs[j] = view[j]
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


class CesVecEnv(BatchVecEnv):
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
    before the first :meth:`reset` raises RuntimeError.  The plumbing is
    :class:`BatchVecEnv`'s, shared with :class:`FullCarVecEnv`.
    """

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, *,
                 info_keys: Sequence[str] = (),
                 per_car: Mapping[str, Sequence[float]] | None = None,
                 parallel: bool | None = None, **overrides: Any) -> None:
        self._init_batch(SemiActiveQuarterCarVectorEnv(num_envs, config, per_car=per_car,
                                                       parallel=parallel, **overrides),
                         info_keys)

    def _info_names(self) -> Sequence[str]:
        return (*self.batch.truth_names, "weighted_body_acceleration_m_s2",
                "current_command_a", "time_s")

    def _observations(self) -> np.ndarray:
        return self.batch.shell.obs

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        batch = self.batch
        batch.set_commands(actions_to_currents(actions, self.num_envs,
                                               self.venv.config.action_mode,
                                               batch.current_range_a))
        batch.step(self.venv.rngs)
        return batch.shell.done, batch.shell.reward

    def _failure(self, j: int) -> str | None:
        return self.batch.failure(j)


class FullCarVecEnv(BatchVecEnv):
    """N full cars of :class:`ces_env.env.full_car.SemiActiveFullCarVectorEnv` as an SB3
    VecEnv (``ces_env/SemiActiveFullCar-v1``).

    Parameters
    ----------
    num_envs : int
        Batch size.
    config : FullCarConfig, optional
        Shared by all cars; ``overrides`` as for the single full-car environment.
    info_keys : sequence of str
        ``info`` entries of the single full-car environment to copy into each car's info
        dict every step (per-corner entries as arrays of shape (4,), the reward terms as
        ``reward_<term>``; e.g. ``("vibration_total_value_m_s2",)``); default none.
    **overrides
        :class:`~ces_env.env.full_car_config.FullCarConfig` fields, nested ones as dicts.

    Notes
    -----
    :class:`CesVecEnv`'s conventions (:class:`BatchVecEnv`): car j seeded ``seed + j``,
    reset inside the step that ends an episode (``terminal_observation``,
    ``TimeLimit.truncated``, ``failure`` in its info), a run equal to ``DummyVecEnv``
    over N single full-car environments seeded alike.  Actions (N, 4), one per corner.
    """

    def __init__(self, num_envs: int = 1, config: FullCarConfig | None = None, *,
                 info_keys: Sequence[str] = (), **overrides: Any) -> None:
        self._init_batch(SemiActiveFullCarVectorEnv(num_envs, config, **overrides),
                         info_keys)

    def _info_names(self) -> Sequence[str]:
        return tuple(self.batch.info_arrays())

    def _observations(self) -> np.ndarray:
        return self.batch.obs

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        batch = self.batch
        batch.step(corner_currents(actions, self.num_envs, self.venv.config.action_mode,
                                   batch.current_range_a), self.venv.rngs)
        return batch.done, batch.reward

    def _failure(self, j: int) -> str | None:
        return self.batch.failures[j]


def make_sb3_vec_env(env_id_or_config: str | EnvConfig | FullCarConfig | None = None,
                     num_envs: int = 1, seed: int | None = None, **kwargs: Any
                     ) -> CesVecEnv | FullCarVecEnv:
    """An SB3 ``VecEnv`` of ``num_envs`` cars stepped as one batch.

    Parameters
    ----------
    env_id_or_config : str or EnvConfig or FullCarConfig, optional
        A registered id of this package (the default env, an RL task preset of
        :mod:`ces_env.env.presets` (its kwargs become the config) or the full car
        ``ces_env/SemiActiveFullCar-v1``) or a config (a :class:`FullCarConfig` gives a
        :class:`FullCarVecEnv`).
    num_envs : int
        Cars in the batch.
    seed : int, optional
        Car j is seeded ``seed + j`` at the first reset (an int >= 0, :meth:`CesVecEnv.seed`).
    **kwargs
        Config overrides and :class:`CesVecEnv` options (:class:`FullCarVecEnv`:
        ``info_keys`` only).

    Returns
    -------
    CesVecEnv or FullCarVecEnv
    """
    keys = ("info_keys", "per_car", "parallel")
    env_id = resolve_id(env_id_or_config) if isinstance(env_id_or_config, str) else None
    if env_id == FULL_CAR_ENV_ID or isinstance(env_id_or_config, FullCarConfig):
        options = {k: kwargs.pop(k) for k in ("info_keys",) if k in kwargs}
        config = None if env_id is not None else env_id_or_config
        venv: CesVecEnv | FullCarVecEnv = FullCarVecEnv(num_envs, config, **options,
                                                        **kwargs)
    else:
        options = {k: kwargs.pop(k) for k in keys if k in kwargs}
        if env_id is not None:  # a deprecated id warned in resolve_id
            if env_id == ENV_ID:
                config = EnvConfig().replace(**kwargs) if kwargs else EnvConfig()
            else:
                try:
                    preset = task_preset(env_id)
                except ValueError:
                    raise ValueError(f"env id {env_id!r} is not one of this package's: "
                                     f"{[ENV_ID, *TASK_IDS.values(), FULL_CAR_ENV_ID]}"
                                     ) from None
                config = preset.config(**kwargs)  # a bad override names its field
        else:
            config = env_id_or_config or EnvConfig()
            if kwargs:
                config = config.replace(**kwargs)
        venv = CesVecEnv(num_envs, config, **options)
    if seed is not None:
        venv.seed(seed)
    return venv
