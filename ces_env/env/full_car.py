"""The full-car Gymnasium environments: one car, and N cars as a vector environment.

:class:`SemiActiveFullCarEnv` (``ces_env/SemiActiveFullCar-v1``) and
:class:`SemiActiveFullCarVectorEnv` (its ``vector_entry_point``) are a
:class:`ces_env.env.full_car_batch.FullCarBatch` of one and of N, as the quarter car's
single and vector environments are a :class:`ces_env.env.batch.CarBatch`: they cannot
drift apart.  The action mapping is the quarter car's
(:func:`ces_env.env.batch.actions_to_currents`, one current per corner), the seeds,
reset masks and ``_key`` info masks of the vector form are the quarter car's vector
environment's (:mod:`ces_env.env.vector`).  No physics here.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ces_env.common.validation import (
    ValidationError,
    ValidationTypeError,
    choice,
    integer,
    mapping,
)
from ces_env.env.batch import actions_to_currents
from ces_env.env.full_car_batch import FullCarBatch
from ces_env.env.full_car_config import FullCarConfig
from ces_env.env.shell import TERMINATED, TRUNCATED
from ces_env.env.vector import check_reset_mask, check_seeds, with_masks


def corner_currents(actions: Any, n_cars: int | None, action_mode: str,
                    current_range_a: tuple[float, float]) -> np.ndarray:
    """The four corners' current commands [A] of one action, or of N cars' actions.

    Parameters
    ----------
    actions : array_like
        A real array of shape ``(4,)`` or ``(1, 4)`` (one car, ``n_cars`` None) or
        ``(N, 4)`` (``n_cars`` = N): one command per corner, CORNERS order (FL, FR, RL,
        RR).
    n_cars : int or None
        None for a single environment's action, else the batch size.
    action_mode : {"normalised", "amperes"}
        As for :func:`ces_env.env.batch.action_to_current`.
    current_range_a : (float, float)
        ``(i_min, i_max)`` [A].

    Returns
    -------
    ndarray
        ``(4,)`` or ``(N, 4)`` currents [A], clipped into the range (the quarter car's
        mapping, :func:`ces_env.env.batch.actions_to_currents`, per corner).

    Raises
    ------
    TypeError
        (:class:`ces_env.common.validation.ValidationTypeError`) Not a real array.
    ValueError
        A wrong shape, or a NaN or infinite entry.
    """
    shapes = ((4,), (1, 4)) if n_cars is None else ((n_cars, 4),)
    name = "action" if n_cars is None else "actions"
    allowed = ("allowed: a real array of shape " + " or ".join(map(str, shapes))
               + ", one current command per corner (FL, FR, RL, RR)")
    if isinstance(actions, str | bytes | dict) or actions is None:
        raise ValidationTypeError(name, actions, f"is a {type(actions).__name__}; " + allowed)
    try:
        a = np.asarray(actions)
    except (TypeError, ValueError) as exc:
        raise ValidationTypeError(name, actions, f"is not an array ({exc}); "
                                  + allowed) from None
    if a.shape not in shapes:
        raise ValidationError(name, actions, f"has shape {a.shape}; " + allowed)
    flat = actions_to_currents(a.reshape(-1), a.size, action_mode, current_range_a)
    return flat.reshape(4) if n_cars is None else flat.reshape(n_cars, 4)


def _spaces(batch: FullCarBatch, action_mode: str) -> tuple[spaces.Box, spaces.Box]:
    lo, hi = batch.current_range_a
    if action_mode == "normalised":
        act = spaces.Box(-1.0, 1.0, (4,), np.float32)
    else:
        act = spaces.Box(np.float32(lo), np.float32(hi), (4,), np.float32)
    obs = spaces.Box(batch.low.astype(np.float32), batch.high.astype(np.float32),
                     dtype=np.float32)
    return act, obs


class SemiActiveFullCarEnv(gym.Env):
    """A full car with four CES dampers: one current command per corner.

    Parameters
    ----------
    config : FullCarConfig, optional
        Everything that defines the environment (:class:`ces_env.env.full_car_config.
        FullCarConfig`); None: the defaults.
    render_mode : None
        No rendering.
    **overrides
        Fields of ``config`` to change, nested ones as dicts (``road={"road_class":
        "D"}``); an unknown key raises ValueError naming it.

    Notes
    -----
    .. rubric:: Action

    ``Box(-1, 1, (4,))``, one entry per corner in CORNERS order (FL, FR, RL, RR), each
    mapped linearly onto the solenoid's current range as the quarter car's
    (``i = i_min + (a + 1) / 2 (i_max - i_min)``); ``action_mode="amperes"``:
    ``Box(i_min, i_max, (4,))`` in A.  Out-of-box entries are clipped; NaN or inf raise.

    .. rubric:: Observation (float32, 21 entries, :data:`OBSERVATION_NAMES`)

    The production sensors of a semi-active car: heave [m/s^2], pitch and roll
    [rad/s^2] accelerations derived from three vertical body accelerometers on the FL,
    FR and RL strut domes (each read, noised and saturated at +-50 m/s^2, then the 3 x 3
    rigid-body kinematics solved); the four wheel (hub) accelerations [m/s^2, +-500];
    the four height-sensor deflections [m, +-0.25, extension positive]; their
    differentiated, 30 Hz filtered rates [m/s, +-5]; the ESC cluster's lateral and
    longitudinal accelerations at the centre of gravity [m/s^2, +-50] (the manoeuvre's
    inertial input plus the gravity the tilted body adds); the four commands held over
    the last period [A].  docs/environment.md has the table.

    .. rubric:: Reward (docs/model.md §9.1)

    ``r = r_c + r_rh + r_t + r_s + r_e <= 0`` with the quarter car's weights
    (:class:`ces_env.env.config.RewardConfig`): comfort from the ISO 2631-1 vibration
    total value at the driver's seat (Wk vertical, We roll and pitch, factors 1, 0.63 and
    0.40 m/rad), road holding, travel and effort as the mean over the four corners of the
    quarter car's normalised squares, the end-stop term the share of corners with a stop
    in contact.  ``info["rewards"]`` holds the five weighted parts.

    .. rubric:: Episode

    Starts in static equilibrium with the rear axle on the road's first sample (a seeded
    reset draws a new two-track road); truncated after ``episode_duration_s``; terminated
    on an integration failure, an end stop crushed by more than 40 mm at any corner, or
    a non-finite reward or observation (``info["failure"]`` says which).  Stepping an
    ended episode raises RuntimeError until ``reset()``.  Reset options: ``road`` (a
    TwoTrackRoad or a road kind), ``road_class``, ``speed_m_s`` (not with a manoeuvre)
    and ``current_a``.

    .. rubric:: Version history

    v1 (issue 25): the corners are integrated apart and coupled through the body once a
    control period (``FullCarConfig.coupling="partitioned"``, docs/model.md §14.2): 0.4x
    v0's cost per step with ``dynamic`` corners, 0.7x with ``map``, each corner about as
    accurate as the quarter car at the same tolerance; trajectories differ from v0's
    within the integration tolerance.
    ``coupling="monolithic"`` gives v0's dynamics.  ``ces_env/SemiActiveFullCar-v0`` is
    a deprecated alias of v1.

    v0 (issue 25): first release.  The versioning rule is the quarter car's
    (docs/changelog.md).
    """

    metadata = {"render_modes": []}

    def __init__(self, config: FullCarConfig | None = None, render_mode: str | None = None,
                 **overrides: Any) -> None:
        cfg = FullCarConfig.from_arguments(config, overrides)
        self.config = cfg
        choice("render_mode", render_mode, (None,))
        self.render_mode = render_mode
        self.batch = FullCarBatch(cfg, 1)
        self.system = self.batch.system
        self.dt = cfg.control_period_s
        self.n_steps = self.batch.n_steps
        self.current_range_a = self.batch.current_range_a
        self.action_space, self.observation_space = _spaces(self.batch, cfg.action_mode)
        self.observation_names: tuple[str, ...] = self.batch.observation_names
        self._started = False
        self._done = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode (Gymnasium API).

        Parameters
        ----------
        seed : int, optional
            Seeds the environment's generator (a new two-track road is drawn).
        options : dict, optional
            ``road``, ``road_class``, ``speed_m_s`` [m/s], ``current_a`` [A].

        Returns
        -------
        observation : ndarray float32 (21,)
        info : dict
        """
        if seed is not None:
            seed = integer("seed", seed, 0)
        plan = self.batch.reset_plan(options)
        super().reset(seed=seed)
        self.batch.reset_cars([0], [self.np_random], plan)
        self._started = True
        self._done = False
        return self.batch.obs[0].copy(), self.batch.info_row(0, with_rewards=False)

    def action_to_currents(self, action: Any) -> np.ndarray:
        """The four corners' current commands [A] an action maps to.

        Parameters
        ----------
        action : array_like
            Shape (4,) or (1, 4), real.

        Returns
        -------
        ndarray (4,)
        """
        return corner_currents(action, None, self.config.action_mode, self.current_range_a)

    def step(self, action):
        """Hold the action's four currents for one control period (Gymnasium API).

        Parameters
        ----------
        action : array_like
            Shape (4,) (class docstring, *Action*).

        Returns
        -------
        observation : ndarray
        reward : float
        terminated : bool
        truncated : bool
        info : dict

        Raises
        ------
        RuntimeError
            Before ``reset()`` or after the episode has ended.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended (terminated or truncated): call reset() "
                               "before step()")
        cur = self.action_to_currents(action)
        b = self.batch
        b.step(cur[None, :], (self.np_random,))
        done = int(b.done[0])
        self._done = done != 0
        return (b.obs[0].copy(), float(b.reward[0]), done == TERMINATED, done == TRUNCATED,
                b.info_row(0))


class SemiActiveFullCarVectorEnv(VectorEnv):
    """N independent :class:`SemiActiveFullCarEnv` in one batch.

    Parameters
    ----------
    num_envs : int
        Batch size.
    config : FullCarConfig, optional
        Shared by all cars.
    **overrides
        Fields of ``config`` to change.

    Notes
    -----
    As the quarter car's :class:`ces_env.env.vector.SemiActiveQuarterCarVectorEnv`:
    autoreset ``NEXT_STEP`` (the step after a car ended resets it, reward 0, its action
    ignored); an integer seed seeds car j with ``seed + j`` (N single environments seeded
    ``seed + j`` give the same episodes); ``options={"reset_mask": mask}`` resets only the
    masked cars; a refused reset changes nothing.  ``infos`` holds the single
    environment's entries as arrays with one row per car (per-corner entries (N, 4);
    ``rewards`` flattened to ``reward_<term>``; ``failure`` as strings, ``""`` for none),
    each with its boolean ``_key`` mask (:func:`ces_env.env.vector.with_masks`).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: FullCarConfig | None = None,
                 **overrides: Any) -> None:
        cfg = FullCarConfig.from_arguments(config, overrides)
        self.config = cfg
        self.batch = FullCarBatch(cfg, integer("num_envs", num_envs, 1, 25000))
        self.system = self.batch.system
        self.num_envs = self.batch.n_cars
        self.single_action_space, self.single_observation_space = _spaces(
            self.batch, cfg.action_mode)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.observation_names = self.batch.observation_names
        self.rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._was_reset = False

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None):
        """Reset all cars, or those of ``options["reset_mask"]``; all or none.

        Parameters
        ----------
        seed : int or sequence of int or None, optional
            As :func:`ces_env.env.vector.check_seeds`.
        options : dict, optional
            ``reset_mask`` and the single environment's reset options.

        Returns
        -------
        observations : ndarray (N, 21)
        infos : dict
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
        self.batch.reset_cars(cars, rngs, plan)
        for j, rng in zip(cars, rngs, strict=True):
            self.rngs[j] = rng
        self._autoreset[mask] = False
        self._was_reset = True
        return self.batch.obs.copy(), with_masks(self.batch.info_arrays(), mask)

    def step(self, actions):
        """Advance every car one control period.

        Parameters
        ----------
        actions : array_like (N, 4)

        Returns
        -------
        tuple
            Batched ``(observations, rewards, terminations, truncations, infos)``.
        """
        if not self._was_reset:
            raise RuntimeError("call reset() before step()")
        b = self.batch
        currents = corner_currents(actions, self.num_envs, self.config.action_mode,
                                   b.current_range_a)
        resetting = self._autoreset.copy()
        any_reset = bool(resetting.any())
        if any_reset:
            plan = b.reset_plan(None)
            for j in np.flatnonzero(resetting):
                b.start_car(int(j), self.rngs[j], plan, b.prepare_car(plan, self.rngs[j]))
        b.step(currents, self.rngs, resetting if any_reset else None)
        terminated = b.done == TERMINATED
        truncated = b.done == TRUNCATED
        infos = with_masks(b.info_arrays(), np.ones(self.num_envs, dtype=bool))
        self._autoreset = terminated | truncated
        return b.obs.copy(), b.reward.copy(), terminated, truncated, infos
