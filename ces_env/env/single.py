"""Gymnasium environment: a quarter car whose CES damper valve current is the action.

The environment is a thin stateful shell (the pattern of Gymnasium's functional
environments and of gymnax: pure physics over a state and a parameter object, the
environment only holding the state and the randomness) over a
:class:`ces_env.env.batch.CarBatch` of one car: the physics lives in
:mod:`ces_env.physics.system` (one compiled kernel for single and batched environments),
the sensors, reward and episode end in the compiled :mod:`ces_env.env.shell`, the road in
:mod:`ces_env.roads`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ces_env.common.validation import ValidationError, choice, integer
from ces_env.env.batch import (  # noqa: F401  (build_road, action_to_current: public here too)
    CarBatch,
    action_to_current,
    build_road,
    finite_action,
)
from ces_env.env.config import EnvConfig
from ces_env.env.render import render_frame
from ces_env.env.shell import TERMINATED, TRUNCATED


class SemiActiveQuarterCarEnv(gym.Env):
    """Quarter car with a triple-tube damper and a CES-class two-stage solenoid valve.

    Parameters
    ----------
    config : EnvConfig, optional
        The configuration (:class:`ces_env.env.config.EnvConfig`); None: the defaults.
    render_mode : {"rgb_array"}, optional
        ``render()`` returns an RGB frame (:func:`ces_env.env.render.render_frame`).
    **overrides
        Fields of ``config`` to change, nested ones as dicts
        (``road={"road_class": "D"}``); an unknown key raises ValueError naming it.

    Notes
    -----
    .. rubric:: Description

    A quarter car (docs/model.md §4) drives at constant speed over a road (ISO 8608 random,
    discrete events, sines, chirps or a measured profile; docs/model.md §5).  Its uniflow
    damper (§3) is throttled by a pilot-operated CES valve (§2) whose solenoid current is
    the action.  Three fidelities share the API: ``dynamic`` (the full valve ODE),
    ``map`` (steady valve map plus identified lag) and ``linear`` (viscous c(i)).

    .. rubric:: Action space

    ========================  ==========================  ============================
    ``action_mode``           space                       meaning
    ========================  ==========================  ============================
    ``"normalised"`` default  Box(-1, 1, (1,), float32)   ``i = i_min + (a + 1)/2 (i_max - i_min)``
    ``"amperes"``             Box(i_min, i_max, (1,))     current command [A]
    ========================  ==========================  ============================

    Defaults i_min = 0.3 A (softest), i_max = 1.6 A (hardest).  Actions outside the box
    are clipped to it (documented; ``info["current_command_a"]`` shows what was used);
    An action is exactly one finite real number (a scalar, shape (1,) or (1, 1)); NaN,
    inf, bools, complex numbers, strings and extra elements raise.  The command is held
    for one control period.

    .. rubric:: Observation space

    Box(float32) of the configured sensors (``SensorConfig.names``), in order, then the
    road preview.  Default (a production CES car):

    ============================  =======  ===========  ===================================
    sensor                        unit     range        source
    ============================  =======  ===========  ===================================
    ``body_acceleration``         m/s^2    +-50         body accelerometer
    ``wheel_acceleration``        m/s^2    +-500        wheel accelerometer
    ``deflection``                m        +-0.25       ride-height sensor (+ = extension)
    ``deflection_rate_estimate``  m/s      +-5          differentiated deflection, 1st
                                                        order filtered (30 Hz)
    ``current``                   A        0-2          delivered solenoid current
    ============================  =======  ===========  ===================================

    Also available: ``deflection_rate``, ``body_velocity``, ``wheel_velocity``,
    ``tyre_force_dynamic`` (N, +-5e4), ``road_height`` (m, +-1), and preview heights ahead
    relative to the wheel (m, +-1; white noise ``SensorConfig.preview_noise_std_m``).
    Noise, bias, delay and quantisation are configurable;
    readings saturate at the sensor range.  ``env.observation_names`` lists the order.

    .. rubric:: Rewards

    ``r = r_comfort + r_road_holding + r_travel + r_end_stop + r_effort`` (all <= 0):
    ``-w_c (a_w / a_ref)^2`` with a_w the Wk-weighted body acceleration (ISO 2631-1,
    filtered online), ``-w_rh (F_dyn / F_static)^2``, ``-w_t (deflection / bump
    clearance)^2``, ``-w_s`` per period in an end stop, ``-w_e (i / i_max)^2``.  Each term
    is in ``info["rewards"]``.  Weights in :class:`ces_env.env.config.RewardConfig`; with
    ``RewardConfig.per_second`` every term is also multiplied by the control period, so
    returns do not scale with ``1 / control_period_s`` (the RL task presets of
    :mod:`ces_env.env.presets`, registered as ``ces_env/SemiActiveQuarterCar-<Task>-v1``).

    The travel term takes the deflection from the static ride height (extension positive,
    as the ``deflection`` sensor; ``DamperParams.bump_clearance_m`` normalises both
    directions), not the dynamic travel about the episode's mean that the ``ces-bench``
    travel index uses (``travel_dynamic_rms_m``).  That is the right quantity for a
    per-step reward: the working space is bounded by end stops fixed relative to the
    static ride height (the bump stop ``bump_clearance_m`` below it, the rebound stop
    ``rebound_clearance_m`` above), so the room left to a stop at each step is measured
    from there; the episode's mean is not known at a step; and a law that packs the car
    down loses working space and is penalised for it, which a mean-removed travel would
    hide.  Summed over an episode of n steps the term is ``-w_t n rms(deflection)^2 /
    bump_clearance^2`` with ``rms^2 = travel_dynamic_rms^2 + ride_height_change^2``
    (:func:`ces_env.metrics.ride_metrics`): dynamic travel and pack-down both count.

    .. rubric:: Starting state

    Static equilibrium (gravity, spring preload, static gas force) at the height where
    the road starts, at rest; valve at rest at the reservoir pressure; current
    ``initial_current_a`` (default mid-range).  A seeded reset draws a new random road.

    .. rubric:: Episode end

    Truncated after ``episode_duration_s`` (10 s).  Terminated only on failure: an
    end-stop rubber crushed by more than 40 mm, an integration that diverged, a
    non-finite reward (the comfort filter) or a road preview that would run off the road
    (``info["failure"]`` says which).  A terminating step keeps the last finite state and
    observation and has a finite reward.  Stepping an episode that has ended raises
    RuntimeError until ``reset()``.

    .. rubric:: Reset options and info

    ``reset(options=...)`` accepts ``road`` (a RoadProfile or a road kind),
    ``road_class``, ``speed_m_s`` and ``current_a`` for that episode.
    ``randomize={"car.sprung_mass_kg": ("uniform", 350, 450), ...}`` draws parameters
    at each reset (docs/batched.md).

    ``info`` carries the truth at the end of the step: every name of
    :data:`ces_env.physics.system.OUTPUT_NAMES` (valve lifts and internal pressures for
    ``dynamic`` only), ``weighted_body_acceleration_m_s2``, ``current_command_a``,
    ``time_s``, the flags ``cavitation``, ``bump_stop``, ``rebound_stop``,
    ``tyre_liftoff``, ``gas_bottomed`` (the stroke displaced the reservoir gas to its
    floor: outside the gas spring's validity), ``flow_above_validated`` (the valve flow
    passed the 50 L/min the valve model is validated for,
    :data:`ces_env.physics.valve.VALID_FLOW_M3_S`, about 1.2 m/s of rebound on the
    default damper: the step is simulated, outside that validity), ``rewards`` and
    ``failure``; with a damper temperature modelled (``damper_temperature_c`` or
    ``thermal_model``, docs/model.md §15) also ``damper_temperature_c`` [degC].  With
    ``info_mode="minimal"`` a step's ``info`` holds only
    :data:`ces_env.env.config.MINIMAL_INFO_KEYS` (for training: a cheaper step).
    ``episode_duration_s`` is a whole number of control periods
    (:class:`ces_env.env.config.EnvConfig` refuses any other).

    .. rubric:: Version history

    The rule (``docs/changelog.md``): the id's version is bumped whenever the
    behaviour changes, that is the dynamics, the reward, the observation, the episode
    end or a default; additions that leave every existing configuration's behaviour
    unchanged (a new option whose default is the old behaviour) keep it.  The old ids
    stay registered as deprecated aliases (a ``FutureWarning`` naming the new id).

    v1 (issue 23): ``ces_env/SemiActiveQuarterCar-v1`` and the presets
    ``ces_env/SemiActiveQuarterCar-<Task>-v1``, one namespaced id each.  The behaviour
    is v0's as of this release; the bump marks that v0's behaviour changed across
    releases without one: pre-drawn sensor noise (256 steps at a time) changed the noise
    stream of a seed, stepping an ended episode raises instead of returning frozen
    states, the preview fails instead of clamping at the road's end (issue 11), a
    duration that is not a whole number of periods is refused (issue 22).

    v0: first release (also registered without the namespace, ``SemiActiveQuarterCar-v0``;
    both now deprecated aliases of v1).  Additions that left its behaviour unchanged:
    ``RewardConfig.per_second`` (default off) and the RL task presets (issue 10);
    ``randomize`` (default none) and the compiled sensor pipeline (issue 11); the
    ``flow_above_validated`` flag (issue 22).  v1 additions: the damper temperature
    options ``damper_temperature_c`` and ``thermal_model`` (default off; issue 24).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None,
                 **overrides: Any) -> None:
        cfg = EnvConfig.from_arguments(config, overrides)  # config="dynamic" is a TypeError
        self.config = cfg
        choice("render_mode", render_mode, (*self.metadata["render_modes"], None))
        self.render_mode = render_mode
        if render_mode is not None and cfg.info_mode != "full":
            raise ValidationError("EnvConfig.info_mode", cfg.info_mode, (
                f"must be 'full' with render_mode = {render_mode!r} (the renderer's traces "
                "read the full info)"))
        self.batch = CarBatch(cfg, 1)
        self.system = self.batch.system
        self.dt = cfg.control_period_s
        self.n_steps = self.batch.n_steps
        lo, hi = self.system.current_range_a
        self.current_range_a = (lo, hi)
        if cfg.action_mode == "normalised":
            self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        else:
            self.action_space = spaces.Box(np.float32(lo), np.float32(hi), (1,), np.float32)
        self.observation_names: tuple[str, ...] = self.batch.observation_names
        self.observation_space = spaces.Box(self.batch.low.astype(np.float32),
                                            self.batch.high.astype(np.float32),
                                            dtype=np.float32)
        self._road = None
        self._done = False
        self._history: list[tuple[float, ...]] = []
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the batch's buffers, bound once (a step is a few microseconds)."""
        self._done_view = self.batch.shell.done
        self._reward_view = self.batch.shell.reward
        self._info_row = (self.batch.info_row if self.config.info_mode == "full"
                          else self.batch.info_row_minimal)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for k in ("_done_view", "_reward_view", "_rngs", "_info_row"):
            state.pop(k, None)  # views do not survive pickling as views
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()
        if self._road is not None:
            self._rngs = (self.np_random,)

    # ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode (Gymnasium API).

        Parameters
        ----------
        seed : int, optional
            Seeds the environment's generator (a new road is drawn); None keeps it.
        options : dict, optional
            For this episode: ``road`` (a RoadProfile or a road kind), ``road_class``,
            ``speed_m_s`` [m/s] and ``current_a`` [A] (class docstring).

        Returns
        -------
        observation : ndarray
        info : dict
        """
        if seed is not None:  # an int (not a bool: seed=True is not seed 1) or None
            seed = integer("seed", seed, 0)
        plan = self.batch.reset_plan(options)  # refused options leave the generator too
        super().reset(seed=seed)
        batch = self.batch
        self._road = batch.start_car(0, self.np_random, plan,
                                     batch.prepare_car(0, plan, self.np_random))
        self._rngs = (self.np_random,)
        self._done = False
        self._history = []
        return self.batch.shell.obs[0].copy(), self.batch.info_row(0, with_rewards=False)

    # ------------------------------------------------------------------------------
    def action_to_current(self, action) -> float:
        """The current command [A] an action maps to (clipped into the range).

        :func:`action_to_current` with this env's ``action_mode`` and current range.

        Parameters
        ----------
        action : float or array_like
            One finite real number (a scalar, shape (1,) or (1, 1)).

        Returns
        -------
        float
        """
        return action_to_current(action, self.config.action_mode, self.current_range_a)

    def step(self, action):
        """Hold the action's current for one control period (Gymnasium API).

        Parameters
        ----------
        action : float or array_like
            One finite real number (class docstring, *Action space*).

        Returns
        -------
        observation : ndarray
        reward : float
        terminated : bool
            A failure ended the episode (``info["failure"]`` says which).
        truncated : bool
            ``episode_duration_s`` reached.
        info : dict
            The truth at the end of the step (class docstring).

        Raises
        ------
        RuntimeError
            Before ``reset()`` or after the episode has ended.
        """
        batch = self.batch
        if self._road is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended (terminated or truncated): call reset() "
                               "before step()")
        batch.step_single(finite_action(action), self._rngs[0])  # one compiled call
        info = self._info_row(0)
        done = int(self._done_view[0])
        terminated = done == TERMINATED
        truncated = done == TRUNCATED
        self._done = done != 0
        obs = batch.shell.obs[0].copy()
        if self.render_mode is not None:
            self._history.append(tuple(info[k] for k in (
                "body_position_m", "wheel_position_m", "road_height_m", "current_a",
                "body_acceleration_m_s2")))
            if len(self._history) > 4000:
                del self._history[:2000]
        return obs, float(self._reward_view[0]), terminated, truncated, info

    # ------------------------------------------------------------------------------
    def render(self):
        """The RGB frame of the last state and traces, or None without ``render_mode``.

        Returns
        -------
        ndarray or None
            (H, W, 3) uint8 (:func:`ces_env.env.render.render_frame`).
        """
        if self.render_mode != "rgb_array":
            return None

        return render_frame(self._history, self.dt, self.config)
