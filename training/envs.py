"""Environments of a training run: the vectorised training env, crash isolation, road
randomisation, and the fast evaluation on fixed road seeds.

Importing this module needs only gymnasium and numpy (rl-zoo3 imports
:class:`RoadRandomization` from here as an ``env_wrapper``); building vector envs and
evaluating import stable-baselines3.
"""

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
    from, the episode number (and the drawn road class and speed under
    :class:`RoadRandomization`); the step returns the last observation, reward 0,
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
        self._road: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._seed = int(seed)
        self._episode += 1
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = obs
        # a road randomisation's draw, for the error record
        self._road = {k: info[k] for k in ("road_class", "speed_m_s") if k in info}
        return obs, info

    def step(self, action):
        try:
            obs, r, term, trunc, info = self.env.step(action)
        except Exception as exc:  # noqa: BLE001 - logged, episode skipped
            rec = {"env_index": self.index, "road_seed": self._seed,
                   "episode": self._episode, **self._road,
                   "error": f"{type(exc).__name__}: {exc}"}
            self.errors.append(rec)
            log.warning("env %d (road seed stream %s, episode %d): %s; episode skipped",
                        self.index, self._seed, self._episode, rec["error"])
            log.debug("%s", traceback.format_exc())
            if len(self.errors) > self.max_errors:
                raise
            return self._last_obs, 0.0, False, True, {"env_error": rec["error"]}
        self._last_obs = obs
        return obs, r, term, trunc, info


#: ``env_wrapper`` name of :class:`RoadRandomization` in hyperparameter files.
ROAD_RANDOMIZATION = "training.envs.RoadRandomization"
#: Keys of a road randomisation and their defaults.
ROAD_RANDOMIZATION_DEFAULTS: dict[str, Any] = {"classes": ["B", "C", "D"],
                                               "speeds_m_s": [10.0, 30.0]}
#: Keys of a road randomisation's optional ``reward`` (the road-relative reward of
#: :class:`RoadRandomization`) and their defaults.
ROAD_REWARD_DEFAULTS: dict[str, float] = {"tyre_price": 1.0, "price_rate": 0.0,
                                          "target_tyre_ratio": 1.0}
#: Allowed range of each ``reward`` key: tyre price [-], its step per validation [-] and
#: the target RMS tyre load over the best constant's [-].
ROAD_REWARD_RANGES: dict[str, tuple[float, float]] = {"tyre_price": (0.0, 100.0),
                                                      "price_rate": (0.0, 10.0),
                                                      "target_tyre_ratio": (0.5, 2.0)}
#: Speeds a road randomisation may draw [m/s] (``RoadConfig.speed_m_s``'s range).
ROAD_SPEED_RANGE_M_S = (0.5, 60.0)
#: Added to the reset seed for the draws' stream (independent of the road's own stream).
_DRAW_STREAM = 0x524F4144  # "ROAD"


def _mapping_with_keys(value: Any, allowed: Sequence[str], where: str) -> None:
    """Refuse ``value`` unless it is a mapping whose keys are among ``allowed``.

    The one check of the road randomisation's options and of its ``reward``: the message
    names the field and lists the allowed keys.
    """
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} = {value!r}: must be a mapping of {list(allowed)}")
    bad = sorted(set(value) - set(allowed))
    if bad:
        raise ValueError(f"{where}: unknown key(s) {bad}; allowed: {list(allowed)}")


def road_randomization_spec(value: Any, where: str = "road_randomization") -> dict[str, Any]:
    """A road randomisation validated and normalised:
    ``{"classes": [...], "speeds_m_s": [lo, hi]}``.

    Parameters
    ----------
    value : mapping or None
        ``classes`` (ISO 8608 letters, each drawn with equal probability; default B, C,
        D) and ``speeds_m_s`` (``[lo, hi]``: uniform in [lo, hi] m/s, or one number: that
        speed; default [10, 30]); None: the defaults.
    where : str
        The option's name in error messages.

    Raises
    ------
    ValueError
        An unknown key (the allowed ones listed), an empty or unknown class, or a speed
        outside [0.5, 60] m/s or an interval with lo > hi; the message names the field.
    """
    from ces_env.roads import ISO8608_CLASSES

    if value is None:
        value = {}
    _mapping_with_keys(value, [*ROAD_RANDOMIZATION_DEFAULTS, "reward"], where)
    spec = {**copy.deepcopy(ROAD_RANDOMIZATION_DEFAULTS), **dict(value)}
    classes = spec["classes"]
    if isinstance(classes, str):
        classes = [c.strip() for c in classes.split(",")] if "," in classes else [classes]
    if not isinstance(classes, Sequence) or not classes:
        raise ValueError(f"{where}.classes = {spec['classes']!r}: must be a non-empty list "
                         f"of ISO 8608 classes {list(ISO8608_CLASSES)}")
    unknown = [c for c in classes if c not in ISO8608_CLASSES]
    if unknown:
        raise ValueError(f"{where}.classes = {list(classes)!r}: {unknown} not ISO 8608 "
                         f"classes {list(ISO8608_CLASSES)}")
    speeds = spec["speeds_m_s"]
    if isinstance(speeds, int | float) and not isinstance(speeds, bool):
        speeds = [speeds, speeds]
    if not isinstance(speeds, Sequence) or isinstance(speeds, str) or len(speeds) != 2 \
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in speeds):
        raise ValueError(f"{where}.speeds_m_s = {spec['speeds_m_s']!r}: must be [lo, hi] "
                         "(uniform) or one speed [m/s]")
    lo, hi = (float(v) for v in speeds)
    s_lo, s_hi = ROAD_SPEED_RANGE_M_S
    if not (s_lo <= lo <= hi <= s_hi):
        raise ValueError(f"{where}.speeds_m_s = {list(speeds)!r}: must satisfy "
                         f"{s_lo:g} <= lo <= hi <= {s_hi:g} m/s")
    out: dict[str, Any] = {"classes": list(dict.fromkeys(str(c) for c in classes)),
                           "speeds_m_s": [lo, hi]}
    if spec.get("reward") is not None:
        out["reward"] = road_reward_spec(spec["reward"], f"{where}.reward")
    return out


def road_reward_spec(value: Any, where: str = "road_randomization.reward"
                     ) -> dict[str, float]:
    """The options of the road-relative reward validated, defaults filled in.

    Parameters
    ----------
    value : mapping
        ``tyre_price`` (the price of the relative tyre term against the relative comfort
        term, [0, 100], default 1), ``price_rate`` (the price's step per validation of
        dual ascent, [0, 10], default 0: a fixed price) and ``target_tyre_ratio`` (the
        RMS tyre load over the best constant's that dual ascent aims for, [0.5, 2],
        default 1); :class:`RoadRandomization` says how they enter the reward.
    where : str
        The option's name in error messages.

    Returns
    -------
    dict
        Every key, as float.

    Raises
    ------
    ValueError
        Not a mapping, an unknown key (the allowed ones listed), or a value that is not a
        real number in its range (naming the field, the value and the range).
    """
    from ces_env.common.validation import check_range

    _mapping_with_keys(value, list(ROAD_REWARD_DEFAULTS), where)
    out = {**ROAD_REWARD_DEFAULTS, **dict(value)}
    for key, (lo, hi) in ROAD_REWARD_RANGES.items():
        out[key] = float(check_range(f"{where}.{key}", out[key], lo, hi))
    return out


class RoadRandomization(gym.Wrapper):
    """Each episode on an ISO 8608 class and a speed drawn at reset.

    At every ``reset`` the wrapper draws a class (equal probability over ``classes``) and
    a speed (uniform in ``speeds_m_s``) and passes them to the ces_env environment as
    ``reset(options={"road_class": ..., "speed_m_s": ...})``: the road of the episode is
    then generated as usual from the env's own seeded stream, with that class and speed.
    Options given to ``reset`` explicitly win over the draws.

    The draws come from the wrapper's own generator, seeded at every seeded reset from
    the seed (a stream apart from the road's): the same seed gives the same sequence of
    classes and speeds, and a ``DummyVecEnv`` seeded ``s`` draws env k's sequence from
    ``s + k``.  Before any seeded reset it is seeded from fresh entropy (as Gymnasium
    does).  ``info["road_class"]`` and ``info["speed_m_s"]`` of the reset say what was
    drawn; :attr:`draws` keeps them all.

    In a hyperparameter file (rl-zoo3's ``env_wrapper``, kwargs as rl-zoo3 passes them)::

        env_wrapper:
          - training.envs.RoadRandomization: {classes: [B, C, D], speeds_m_s: [10, 30]}
          - controllers.observers.EstimatorObservation

    .. rubric:: Road-relative reward (``reward: {...}``)

    The goal of issue 10 is relative to each road's best constant current.  With
    ``reward`` given, the environment's comfort and road-holding terms are replaced by
    the same costs relative to the drawn road's yardstick
    (:class:`training.road_references.RoadReferences`: the comfort-best constant current
    on that class and speed, and its mean per-step costs ``A^2 = mean(a_w^2)`` and
    ``F^2 = mean(F_dyn^2)``)::

        r = -dt (a_w^2 / A^2 + lambda_c F_dyn^2 / F^2) / (1 + lambda_c)
            + the environment's travel, end-stop and effort terms

    (``dt`` the control period if the env's reward is per second, else 1), so that the
    best constant scores about -1 per second on every road and an episode's return
    measures comfort and tyre load *relative to that road's best constant*, the goal's
    own measure.  ``lambda_c`` is the tyre price of class c: ``tyre_price`` at the start;
    with ``price_rate`` > 0 the training run moves it by dual ascent on the constraint "RMS
    tyre load at most ``target_tyre_ratio`` times the best constant's" (the Lagrangian
    relaxation of constrained RL: Tessler, Mankowitz and Mannor, *Reward Constrained Policy
    Optimization*, ICLR 2019), measured on deterministic validation episodes of each class
    (:meth:`training.run.loop.RunLoop.update_tyre_prices`), and sets it here with
    :meth:`set_tyre_prices`.  The last step of an episode carries ``info["road_relative"]``:
    the class, the price the episode was charged, its mean relative comfort and tyre
    costs.  The reward uses the drawn road (privileged training information); the agent's
    observation does not change.

    Parameters
    ----------
    env : gymnasium.Env
        A ces_env environment (or a wrapper of one).
    classes, speeds_m_s
        See :func:`road_randomization_spec` (defaults B, C, D and [10, 30] m/s).
    reward : mapping, optional
        The road-relative reward's options (:func:`road_reward_spec`); None: the
        environment's own reward.
    references : training.road_references.RoadReferences, optional
        The yardstick table; default the shipped one.

    Raises
    ------
    ValueError
        A bad option (naming the field), or a draw the environment's configuration
        cannot take (e.g. a road longer than the road generator's grid at the highest
        speed), found at construction by checking the extremes.
    """

    def __init__(self, env: gym.Env, classes: Sequence[str] | None = None,
                 speeds_m_s: Sequence[float] | float | None = None,
                 reward: Mapping[str, Any] | None = None, references: Any = None) -> None:
        super().__init__(env)
        given = {k: v for k, v in (("classes", classes), ("speeds_m_s", speeds_m_s),
                                   ("reward", reward)) if v is not None}
        self.randomization = road_randomization_spec(given)
        self.classes: tuple[str, ...] = tuple(self.randomization["classes"])
        self.speed_range_m_s: tuple[float, float] = tuple(self.randomization["speeds_m_s"])
        cfg = getattr(env.unwrapped, "config", None)
        if cfg is not None:  # the extremes must fit the env (road length, sample grid)
            for speed in sorted(set(self.speed_range_m_s)):
                try:
                    cfg.replace(road={"kind": "iso8608", "road_class": self.classes[0],
                                      "speed_m_s": speed})
                except ValueError as exc:
                    raise ValueError(f"road_randomization.speeds_m_s: {speed:g} m/s does "
                                     f"not fit the environment: {exc}") from None
        self._rng: np.random.Generator | None = None
        self.draws: list[tuple[str, float]] = []
        self.reward_spec: dict[str, float] | None = self.randomization.get("reward")
        #: Tyre price of each class (road-relative reward only).
        self.tyre_prices: dict[str, float] = {}
        if self.reward_spec is not None:
            self._init_road_relative(references, cfg)

    def draw(self) -> tuple[str, float]:
        """The next (class, speed [m/s]) of the wrapper's stream."""
        if self._rng is None:
            self._rng = np.random.default_rng()
        cls = self.classes[int(self._rng.integers(len(self.classes)))]
        lo, hi = self.speed_range_m_s
        speed = float(self._rng.uniform(lo, hi)) if hi > lo else lo
        return cls, speed

    def _init_road_relative(self, references: Any, cfg: Any) -> None:
        from training.road_references import RoadReferences

        self._refs = RoadReferences() if references is None else references
        if cfg is None:
            raise ValueError("road-relative reward: needs a ces_env environment (its "
                             "configuration says the control period and the reward)")
        self._refs.check_env(cfg)
        lo, hi = self.speed_range_m_s
        for cls in self.classes:  # every draw must have a yardstick
            self._refs.lookup(cls, lo)
            self._refs.lookup(cls, hi)
        self.tyre_prices = {c: self.reward_spec["tyre_price"] for c in self.classes}
        self._dt = float(cfg.control_period_s) if cfg.reward.per_second else 1.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng([int(seed), _DRAW_STREAM])
        cls, speed = self.draw()
        opts = {"road_class": cls, "speed_m_s": speed, **dict(options or {})}
        self.draws.append((opts["road_class"], float(opts["speed_m_s"])))
        obs, info = self.env.reset(seed=seed, options=opts)
        info = dict(info)
        info["road_class"], info["speed_m_s"] = self.draws[-1]
        if self.reward_spec is not None:  # the episode's yardstick and cost sums
            self._class = info["road_class"]
            self._ref = self._refs.lookup(*self.draws[-1])
            self._sums = [0.0, 0.0, 0]
        return obs, info

    def step(self, action):
        obs, env_reward, term, trunc, info = self.env.step(action)
        if self.reward_spec is None:
            return obs, env_reward, term, trunc, info
        ref = self._ref
        comfort = float(info["weighted_body_acceleration_m_s2"]) ** 2 / ref.awk_sq_mean_m2_s4
        tyre = float(info["tyre_force_dynamic_n"]) ** 2 / ref.tyre_force_sq_mean_n2
        price = self.tyre_prices[self._class]
        terms = info["rewards"]
        kept = terms["travel"] + terms["end_stop"] + terms["effort"]
        reward = kept - self._dt * (comfort + price * tyre) / (1.0 + price)
        if not math.isfinite(reward):
            # a failing step (non-finite filter or force): the env's own reward is finite
            # by its contract and the episode ends here
            reward = float(env_reward)
        else:
            self._sums[0] += comfort
            self._sums[1] += tyre
            self._sums[2] += 1
        if term or trunc:
            sums = self._sums
            n = max(sums[2], 1)
            info = dict(info)
            info["road_relative"] = {"road_class": self._class, "tyre_price": price,
                                     "comfort_ratio_sq": sums[0] / n,
                                     "tyre_ratio_sq": sums[1] / n}
        return obs, float(reward), term, trunc, info

    def set_tyre_prices(self, prices: Mapping[str, float]) -> None:
        """Set the tyre price of some classes (the run's dual ascent calls it).

        Parameters
        ----------
        prices : mapping
            Class -> price, each in ``ROAD_REWARD_RANGES["tyre_price"]``.

        Raises
        ------
        ValueError
            No road-relative reward, a class not drawn, or a price out of range.
        """
        from ces_env.common.validation import check_range, choice

        if self.reward_spec is None:
            raise ValueError("set_tyre_prices: this road randomisation has no reward")
        lo, hi = ROAD_REWARD_RANGES["tyre_price"]
        for cls, price in prices.items():
            choice("set_tyre_prices: road_class", cls, self.classes)
            self.tyre_prices[cls] = check_range(f"tyre_prices.{cls}", price, lo, hi)


def make_env(env_id: str, env_kwargs: Mapping[str, Any], index: int = 0,
             skip_errors: bool = True, wrapper: str | None = None,
             road_randomization: Mapping[str, Any] | None = None) -> gym.Env:
    """One environment, road-randomised, observation-wrapped, crash-isolated, monitored.

    The wrappers, innermost first: :class:`RoadRandomization`, the observation wrapper
    (:data:`controllers.observers.OBSERVATION_WRAPPERS`), :class:`SkipEpisodeOnError`,
    SB3's ``Monitor``.

    Parameters
    ----------
    env_id : str
        A registered Gymnasium id (a ces_env task).
    env_kwargs : mapping
        Arguments of ``gym.make`` (copied; merged recursively by the ces_env entry
        points).
    index : int
        The env's index in its vector env (for :class:`SkipEpisodeOnError`'s log).
    skip_errors : bool
        Wrap in :class:`SkipEpisodeOnError` (training); False lets an error raise.
    wrapper : str, optional
        Name of the observation wrapper (:func:`controllers.observers.wrapper_class`).
    road_randomization : mapping, optional
        :class:`RoadRandomization` options (:func:`road_randomization_spec`); None: the
        env id's own road.

    Returns
    -------
    gymnasium.Env
        The ``Monitor`` outermost.
    """
    from stable_baselines3.common.monitor import Monitor

    env = gym.make(env_id, **copy.deepcopy(dict(env_kwargs)))
    if road_randomization is not None:
        env = RoadRandomization(env, **road_randomization_spec(road_randomization))
    if wrapper is not None:
        from controllers.observers import wrapper_class

        env = wrapper_class(wrapper)(env)
    if skip_errors:
        env = SkipEpisodeOnError(env, index)
    return Monitor(env)


#: ``info`` entries the full car's validation reads (:func:`evaluate_on_seeds`).
FULL_CAR_EVAL_INFO = ("weighted_seat_acceleration_z_m_s2", "tyre_force_dynamic_n",
                      "reward_comfort", "reward_road_holding", "reward_travel",
                      "reward_end_stop", "reward_effort")


def is_full_car(env_id: str) -> bool:
    """Whether ``env_id`` is the full car (``ces_env/SemiActiveFullCar-v1`` or its v0 alias).

    Parameters
    ----------
    env_id : str
        A registered id, optionally ``ces_env:``-prefixed.

    Returns
    -------
    bool
    """
    from ces_env import FULL_CAR_ENV_ID, current_id

    return current_id(env_id) == FULL_CAR_ENV_ID  # its deprecated v0 too


#: Training vector envs: ``dummy`` (SB3's DummyVecEnv over single envs, each wrapped) or
#: ``batched`` (:class:`ces_env.env.sb3.CesVecEnv`: all cars in two compiled calls a step).
VEC_ENVS = ("dummy", "batched")


def make_vec_env(env_id: str, env_kwargs: Mapping[str, Any], n_envs: int, road_seed: int,
                 normalize: Mapping[str, Any] | None, frame_stack: int, gamma: float,
                 training: bool = True, wrapper: str | None = None, vec_env: str = "dummy",
                 road_randomization: Mapping[str, Any] | None = None,
                 info_keys: Sequence[str] = ()):
    """``DummyVecEnv`` (or the batch) -> ``VecNormalize`` -> ``VecFrameStack`` (rl-zoo3's
    order).

    Parameters
    ----------
    env_id, env_kwargs
        The environment (:func:`make_env`).
    n_envs : int
        Number of environments (cars of the batch).
    road_seed : int
        Env k's first reset uses ``road_seed + k``; later episodes continue its stream.
    normalize : mapping or None
        ``VecNormalize`` arguments (``gamma`` defaults to the algorithm's); None: no
        normalisation.
    frame_stack : int
        Observations stacked by ``VecFrameStack``; 1 or less: no stacking.
    gamma : float
        The algorithm's discount, ``VecNormalize``'s default ``gamma``.
    training : bool
        False: frozen statistics and raw rewards (evaluation).
    wrapper : str, optional
        Observation wrapper (:func:`make_env`).
    vec_env : {"dummy", "batched"}
        ``batched``: the cars are one :class:`ces_env.env.sb3.CesVecEnv` under SB3's
        ``VecMonitor`` (same episodes as ``dummy``: car k is seeded ``road_seed + k``);
        it takes no observation wrapper (those wrap single envs) and no road
        randomisation (the batch resets a car inside its step, without per-episode
        options), and a physical failure ends the car's episode inside the batch
        instead of raising.
    road_randomization : mapping, optional
        :class:`RoadRandomization` of every env (``dummy`` only).
    info_keys : sequence of str
        ``info`` entries the batched adapter copies into each car's info (``batched``
        only; ``dummy`` envs give all of theirs).

    Returns
    -------
    venv, vecnormalize
        The outermost wrapper, and the ``VecNormalize`` (or None).

    Raises
    ------
    ValueError
        ``vec_env`` not in :data:`VEC_ENVS`, or ``batched`` with a ``wrapper`` or a
        ``road_randomization``.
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
        if road_randomization is not None:
            raise ValueError("vec_env = 'batched' takes no road randomisation "
                             f"({ROAD_RANDOMIZATION}): the batch resets a car inside its "
                             "step without per-episode options; use vec_env = 'dummy'")
        from ces_env.env.sb3 import make_sb3_vec_env

        venv = VecMonitor(make_sb3_vec_env(env_id, n_envs, info_keys=tuple(info_keys),
                                           **copy.deepcopy(dict(env_kwargs))))
    else:
        fns = [(lambda k=k: make_env(env_id, env_kwargs, k, skip_errors=training,
                                     wrapper=wrapper, road_randomization=road_randomization))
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
                      deterministic: bool = True, wrapper: str | None = None,
                      road_randomization: Mapping[str, Any] | None = None
                      ) -> dict[str, Any]:
    """One episode per road seed, all at once, with frozen normalisation statistics.

    The environments are those of training (same id and kwargs), wrapped as in training
    but with the statistics of ``normalizer`` frozen and raw rewards, on the id's own
    road (no road randomisation: validation and test figures stay comparable with the
    reference returns).  Each env plays its first episode only.

    A recurrent policy (sb3-contrib's RecurrentPPO) gets its LSTM state back at every
    step (``model.predict(obs, state=state, episode_start=starts)``) with
    ``episode_start`` true at each env's first step, so its memory starts from zero at
    the episode's start and is carried through it, as in training and as
    :class:`controllers.agent.AgentController` does in the harness; other models ignore
    both arguments.

    Parameters
    ----------
    model : stable_baselines3 model
        The policy (``predict`` with ``state`` and ``episode_start``).
    env_id, env_kwargs
        The training environment (:func:`make_env`).
    seeds : sequence of int
        Road seeds (:mod:`training.protocol`: validation or test).
    normalizer : VecNormalize, optional
        The training statistics (copied, not updated).
    frame_stack, wrapper
        As in training (:func:`make_vec_env`).
    deterministic : bool
        Deterministic actions (``model.predict``).
    road_randomization : mapping, optional
        Play on these roads instead of the id's own (:class:`RoadRandomization`; the
        dual ascent of the road-relative reward validates each class this way).

    Returns
    -------
    dict
        ``return_per_s`` (mean over episodes of return / duration), its ``_std``,
        ``returns_per_s`` (each episode), ``terms_per_s`` (each reward term, mean),
        ``awk_rms_m_s2`` and ``tyre_load_rms_ratio`` (RMS over all steps of the env's
        online Wk-weighted body acceleration and of F_dyn / F_static, mean over
        episodes; the full car: Wk at the driver's seat, and (F_dyn / F_static)^2
        averaged over the four corners before the root), ``terminated`` (episodes
        ended by a physical failure), ``seeds`` and ``duration_s`` (mean episode
        duration).

    Raises
    ------
    ValueError
        No seeds.
    """
    n = len(seeds)
    if n == 0:
        raise ValueError("evaluate_on_seeds: no seeds")
    norm = None if normalizer is None else {
        "norm_obs": normalizer.norm_obs, "clip_obs": normalizer.clip_obs,
        "epsilon": normalizer.epsilon}
    full_car = is_full_car(env_id)
    # the full car plays as one batch (the same episodes as N single envs, 4x faster)
    venv, vn = make_vec_env(env_id, env_kwargs, n, 0, norm, frame_stack, 0.99,
                            training=False, wrapper=wrapper,
                            road_randomization=road_randomization,
                            vec_env="batched" if full_car else "dummy",
                            info_keys=FULL_CAR_EVAL_INFO if full_car else ())
    if vn is not None:
        vn.obs_rms = copy.deepcopy(normalizer.obs_rms)
    base = venv.unwrapped
    seeds = [int(s) for s in seeds]
    if seeds == list(range(seeds[0], seeds[0] + n)):
        base.seed(seeds[0])  # env j: seeds[0] + j at the next reset
    else:
        base._seeds = seeds  # the VecEnv's per-env seeds of the next reset
    env0 = base.venv if full_car else base.envs[0].unwrapped
    dt = float(env0.config.control_period_s)
    f_static = np.asarray(env0.config.car.static_wheel_loads_n) if full_car else float(
        env0.config.car_params.static_tyre_load_n)
    obs = venv.reset()
    done = np.zeros(n, bool)
    ret = np.zeros(n)
    steps = np.zeros(n, int)
    terms: dict[str, np.ndarray] = {}
    awk2 = np.zeros(n)
    tyre2 = np.zeros(n)
    term_fail = np.zeros(n, bool)
    state = None  # LSTM (hidden, cell) states of a recurrent policy, one row per env
    starts = np.ones(n, bool)  # episode_start: zero the LSTM state before this step
    while not done.all():
        act, state = model.predict(obs, state=state, episode_start=starts,
                                   deterministic=deterministic)
        obs, rew, dones, infos = venv.step(act)
        starts = np.asarray(dones, bool)  # an env that ended starts a new episode
        for j in np.flatnonzero(~done):
            info = infos[j]
            ret[j] += float(rew[j])
            steps[j] += 1
            parts = info.get("rewards") or {k[len("reward_"):]: v for k, v in info.items()
                                            if k.startswith("reward_")}
            for k, v in parts.items():
                terms.setdefault(k, np.zeros(n))[j] += v
            # the full car: Wk at the driver's seat, the tyre loads' mean over the corners
            awk2[j] += info["weighted_seat_acceleration_z_m_s2" if full_car
                            else "weighted_body_acceleration_m_s2"] ** 2
            tyre2[j] += np.mean((info["tyre_force_dynamic_n"] / f_static) ** 2)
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
    """``x`` as a float, NaN when it is not a finite number.

    Parameters
    ----------
    x : object
        Anything ``float()`` may take.

    Returns
    -------
    float
        ``float(x)``, or NaN when that fails or is infinite or NaN.
    """
    try:
        v = float(x)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan
