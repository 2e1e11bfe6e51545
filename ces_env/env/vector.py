"""Batched environment: N quarter cars, every step two compiled calls over all of them.

The cars are one :class:`ces_env.env.batch.CarBatch` (the single environment is a batch of
one, so single and batched environments cannot drift apart): actions are mapped to
currents by one vectorised call, the physics of all N cars is one kernel call (spread
over numba's threads for large batches), observation, reward, termination and
truncation one more; ``infos`` are arrays, never per-car dicts, each key with its
Gymnasium ``_key`` mask (:func:`with_masks`).  Python touches a car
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

from ces_env.common.validation import (
    ValidationError,
    ValidationTypeError,
    integer,
    mapping,
    sequence,
)
from ces_env.env.batch import CarBatch, actions_to_currents
from ces_env.env.config import EnvConfig
from ces_env.env.shell import TERMINATED, TRUNCATED


def _extended(exc: ValidationError, allowed: str) -> ValidationError:
    """``exc`` with ``allowed`` appended to its problem (same type, path and value)."""
    return type(exc)(exc.path, exc.value, f"{exc.problem}; {allowed}")


def check_seeds(seed: Any, n_cars: int) -> list[int | None]:
    """The seeds of a batched reset, one per car, checked by the single env's rule.

    A seed is None or an int >= 0 (a Python or numpy integer; not a bool, a float, a
    string or bytes), as for :meth:`ces_env.env.single.SemiActiveQuarterCarEnv.reset`.

    Parameters
    ----------
    seed : int, sequence of (int or None), or None
        None: no car is reseeded; an int ``s``: car j is seeded ``s + j``; a list, tuple
        or 1-d array of ``n_cars`` seeds: one per car (None keeps that car's generator).
    n_cars : int
        Batch size N.

    Returns
    -------
    list of (int or None)
        ``n_cars`` seeds.

    Raises
    ------
    TypeError
        (:class:`ces_env.common.validation.ValidationTypeError`, also a ValueError) A seed
        that is not an integer, or a ``seed`` that is neither an integer nor a sequence;
        the message starts "seed = " or "seed[k] = ".
    ValueError
        A negative seed, or a sequence of the wrong length.
    """
    allowed = (f"allowed: None, an int >= 0 (car j is seeded seed + j) or a list of "
               f"{n_cars} seeds (one per car), each an int >= 0 or None")
    if seed is None:
        return [None] * n_cars
    try:
        if not isinstance(seed, list | tuple | np.ndarray):
            first = integer("seed", seed, 0)  # refuses bools, floats, strings, bytes
            return [first + j for j in range(n_cars)]
        items = sequence("seed", seed, "seeds, one per car", n_cars)
        return [None if s is None else integer(f"seed[{k}]", s, 0)
                for k, s in enumerate(items)]
    except ValidationError as exc:
        raise _extended(exc, allowed) from None


#: ``key -> "_key"``, built once per key (a step's infos have some 40 keys).
_MASK_NAMES: dict[str, str] = {}


def with_masks(infos: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    """``infos`` with Gymnasium's mask beside every key: ``infos["_key"]``, bool per car.

    The convention of ``gymnasium.vector.VectorEnv._add_info`` (what
    ``SyncVectorEnv`` returns): ``infos["_key"][j]`` says whether car j has an entry
    ``key`` this call.  Here every car has every key at a step (``mask`` all True);
    a reset with ``reset_mask`` marks only the cars it reset (the others' entries are
    their current values, as in the arrays, but not this call's information).

    Parameters
    ----------
    infos : dict
        Key -> array with one row per car (:meth:`ces_env.env.batch.CarBatch.info_arrays`).
    mask : ndarray of bool (N,)
        The cars this call's infos belong to.

    Returns
    -------
    dict
        The same dict, a ``_key`` entry added for every key: each its own writable
        array (as ``SyncVectorEnv``'s, which wrappers may update in place), the rows
        of one allocation (a copy of ``mask`` per key cost about 50 us a step, as much
        as the physics of a few cars; this, about 20 us, on 40 keys).
    """
    keys = list(infos)
    rows = np.empty((len(keys), len(mask)), dtype=bool)
    rows[:] = mask
    names = _MASK_NAMES
    for key, row in zip(keys, rows, strict=True):
        name = names.get(key)
        if name is None:
            name = names[key] = "_" + key
        infos[name] = row
    return infos


def check_reset_mask(mask: Any, n_cars: int) -> np.ndarray:
    """``options["reset_mask"]`` of a batched reset as a bool array, checked.

    Parameters
    ----------
    mask : array_like or None
        True for the cars to reset: a bool array or a list of True/False of shape
        ``(n_cars,)`` (not 0/1); None: every car.
    n_cars : int
        Batch size N.

    Returns
    -------
    ndarray of bool (N,)
        A copy.

    Raises
    ------
    TypeError
        (:class:`ces_env.common.validation.ValidationTypeError`) Not an array of bools.
    ValueError
        A wrong shape.
    """
    name = "reset option reset_mask"
    allowed = (f"allowed: a bool array (or a list of True/False) of shape ({n_cars},), one "
               "per car")
    if mask is None:
        return np.ones(n_cars, bool)
    try:
        arr = np.asarray(mask)
    except (TypeError, ValueError) as exc:  # ragged lists and other non-arrays
        raise ValidationTypeError(name, mask, f"is not an array ({exc}); " + allowed) from None
    if arr.dtype != np.bool_:
        raise ValidationTypeError(name, mask, f"has dtype {arr.dtype} (not bool); " + allowed)
    if arr.shape != (n_cars,):
        raise ValidationError(name, mask, f"has shape {arr.shape}; " + allowed)
    return arr.copy()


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
    ``options={"reset_mask": mask}`` resets only the masked cars (the first reset resets
    them all).  A reset checks its seeds (:func:`check_seeds`: the single environment's
    rule), its mask and its options, and draws every road, before it touches a car: a
    refused reset changes nothing.  ``step`` before the first ``reset`` raises
    RuntimeError.  ``infos`` holds the
    single environment's info entries as arrays (``rewards`` flattened to
    ``reward_<term>``, ``failure`` as strings, ``""`` for none), each with the boolean
    ``_key`` mask of Gymnasium's vector convention (:func:`with_masks`; the keys the
    single environment has are those of ``SyncVectorEnv`` over it, tested, except the
    nested ``rewards`` dict, flat here so that every entry is one array).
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
        """Reset all cars, or those of ``options["reset_mask"]``; all or none.

        Parameters
        ----------
        seed : int or sequence of int or None, optional
            An int >= 0 seeds car j with ``seed + j``; a list of N seeds (each an int
            >= 0 or None) gives one per car (:func:`check_seeds`).
        options : dict, optional
            ``reset_mask`` (bool per car, :func:`check_reset_mask`; the first reset must
            reset every car) and the single environment's reset options.

        Returns
        -------
        observations : ndarray
        infos : dict

        Raises
        ------
        TypeError, ValueError
            A bad seed (the message starts "seed = " or "seed[k] = "), mask or
            option; nothing was changed.
        """
        n = self.num_envs
        seeds = check_seeds(seed, n)
        opts = {} if options is None else mapping("options", options, "option: value")
        mask = check_reset_mask(opts.pop("reset_mask", None), n)
        if not self._was_reset and not mask.all():
            raise ValidationError("reset option reset_mask", mask, (
                f"leaves car(s) {np.flatnonzero(~mask).tolist()} never reset; the first "
                "reset must reset every car (omit reset_mask or set it all True)"))
        plan = self.batch.reset_plan(opts)
        cars = np.flatnonzero(mask).tolist()
        rngs = [self.rngs[j] if seeds[j] is None else seeding.np_random(seeds[j])[0]
                for j in cars]
        self.batch.reset_cars(cars, rngs, [plan] * len(cars))
        for j, rng in zip(cars, rngs, strict=True):
            self.rngs[j] = rng
        self._autoreset[mask] = False
        self._was_reset = True
        return self.batch.shell.obs.copy(), with_masks(self.batch.info_arrays(), mask)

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
        infos = with_masks(batch.info_arrays(), np.ones(self.num_envs, dtype=bool))
        self._autoreset = terminated | truncated
        return sh.obs.copy(), rewards, terminated, truncated, infos
