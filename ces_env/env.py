"""Gymnasium environment: a quarter car whose CES damper valve current is the action.

The environment is a thin stateful shell (style.md): the physics lives in
:mod:`ces_env.system` (one compiled kernel for single and batched environments), the
road in :mod:`ces_env.roads`, the comfort filter in :mod:`ces_env.metrics`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import roads as _roads
from ._shell import ShellBuffers, shell_step, sos_coefficients
from .config import SENSORS, EnvConfig, RoadConfig
from .integrator import IntegrationError, compiled_entry
from .metrics import WeightingFilter
from .system import (
    EV_BUMP_STOP,
    EV_CAVITATION,
    EV_LIFTOFF,
    EV_REBOUND_STOP,
    F_CMD,
    I_EVENTS,
    I_STATUS,
    N_OUT,
    N_OUT_COMMON,
    O_AS,
    O_CUR,
    O_DEFL,
    O_FTDYN,
    O_S,
    O_ZR,
    O_ZS,
    O_ZU,
    OUTPUT_NAMES,
    QuarterCarSystem,
    SystemNumerics,
)

#: Where each sensor's true value comes from in the system outputs.
_SENSOR_SOURCE = {
    "body_acceleration": "body_acceleration_m_s2",
    "wheel_acceleration": "wheel_acceleration_m_s2",
    "deflection": "deflection_m",
    "deflection_rate": "deflection_rate_m_s",
    "deflection_rate_estimate": "deflection_m",
    "current": "current_a",
    "body_velocity": "body_velocity_m_s",
    "wheel_velocity": "wheel_velocity_m_s",
    "tyre_force_dynamic": "tyre_force_dynamic_n",
    "road_height": "road_height_m",
}
#: info entries after the truth of OUTPUT_NAMES, in the order _info writes them.
_INFO_EXTRA = ("weighted_body_acceleration_m_s2", "current_command_a", "time_s",
               "cavitation", "bump_stop", "rebound_stop", "tyre_liftoff", "rewards",
               "failure")
#: (cavitation, bump_stop, rebound_stop, tyre_liftoff) for each 4-bit event mask.
_FLAGS = tuple((bool(e & EV_CAVITATION), bool(e & EV_BUMP_STOP),
                bool(e & EV_REBOUND_STOP), bool(e & EV_LIFTOFF)) for e in range(16))
_STOP_CRUSH_M = 0.04  # [est] end-stop rubber fully crushed: the damper is damaged


def build_road(cfg: RoadConfig, length_m: float, rng: np.random.Generator) -> _roads.RoadProfile:
    """The road profile of one episode (random roads drawn from ``rng``)."""
    k = cfg.kind
    total = max(length_m, 20.0)
    if k == "iso8608":
        gd = cfg.gd_n0_m3
        # at least 100 m so the road holds the longest wavelength of the ISO band
        return _roads.iso8608_road(None if gd else cfg.road_class, gd_n0_m3=gd,
                                   waviness=cfg.waviness, length_m=max(total, 100.0),
                                   dx_m=cfg.dx_m,
                                   fade_in_m=cfg.fade_in_m, rng=rng)
    if k == "flat":
        n = int(math.ceil(total / cfg.dx_m)) + 1
        return _roads.RoadProfile("flat", 0.0, cfg.dx_m, np.zeros(n))
    if k == "bump":
        return _roads.cosine_bump(cfg.event_height_m, cfg.event_length_m,
                                  total_length_m=total, dx_m=cfg.dx_m)
    if k == "pothole":
        return _roads.pothole(abs(cfg.event_height_m), cfg.event_length_m,
                              total_length_m=total, dx_m=cfg.dx_m)
    if k == "step":
        return _roads.step(cfg.event_height_m, cfg.event_length_m, total_length_m=total,
                           dx_m=cfg.dx_m)
    if k == "sine":
        return _roads.sine_road(cfg.sine_amplitude_m, cfg.sine_wavelength_m,
                                total_length_m=total, dx_m=cfg.dx_m)
    if k == "chirp":
        lead = _roads.DEFAULT_LEAD_IN_M
        return _roads.log_chirp(cfg.sine_amplitude_m, cfg.chirp_wavelength_start_m,
                                cfg.chirp_wavelength_end_m,
                                sweep_length_m=max(total - lead, 1.0), dx_m=cfg.dx_m)
    return _roads.road_from_csv(cfg.csv_path)  # "csv"


def action_to_current(action: Any, action_mode: str, current_range_a: tuple[float, float]
                      ) -> float:
    """The solenoid current command [A] an action of ``action_mode`` maps to.

    The one action mapping of the package: the environment's :meth:`step` and every
    adapter that feeds an environment a policy's action
    (:class:`controllers.PolicyController`) call it.

    Parameters
    ----------
    action : array_like or float
        The action; its first element is used.
    action_mode : {"normalised", "amperes"}
        ``normalised``: ``a`` in [-1, 1], ``i = i_min + (a + 1) / 2 (i_max - i_min)``;
        ``amperes``: the current itself [A].
    current_range_a : (float, float)
        ``(i_min, i_max)`` [A] of the valve's solenoid.

    Returns
    -------
    float
        The current [A], clipped into ``current_range_a`` (an action outside the box is
        clipped to it, as documented for the environment).

    Raises
    ------
    ValueError
        The action is NaN or infinite, or ``action_mode`` is unknown.
    """
    try:
        a = float(action[0])
    except (TypeError, IndexError):
        a = float(np.asarray(action, dtype=float).reshape(-1)[0])
    if not math.isfinite(a):
        raise ValueError(f"action = {action!r} is not finite (NaN or inf)")
    lo, hi = current_range_a
    if action_mode == "normalised":
        a = min(max(a, -1.0), 1.0)
        return lo + 0.5 * (a + 1.0) * (hi - lo)
    if action_mode == "amperes":
        return min(max(a, lo), hi)
    raise ValueError(f"action_mode = {action_mode!r} is not one of ('normalised', 'amperes')")


class SemiActiveQuarterCarEnv(gym.Env):
    """Quarter car with a triple-tube damper and a CES-class two-stage solenoid valve.

    Description
    -----------
    A quarter car (physics.md §4) drives at constant speed over a road (ISO 8608 random,
    discrete events, sines, chirps or a measured profile; physics.md §5).  Its uniflow
    damper (§3) is throttled by a pilot-operated CES valve (§2) whose solenoid current is
    the action.  Three fidelities share the API: ``dynamic`` (the full valve ODE),
    ``map`` (steady valve map plus identified lag) and ``linear`` (viscous c(i)).

    Action space
    ------------
    ========================  ==========================  ============================
    ``action_mode``           space                       meaning
    ========================  ==========================  ============================
    ``"normalised"`` default  Box(-1, 1, (1,), float32)   ``i = i_min + (a + 1)/2 (i_max - i_min)``
    ``"amperes"``             Box(i_min, i_max, (1,))     current command [A]
    ========================  ==========================  ============================

    Defaults i_min = 0.3 A (softest), i_max = 1.6 A (hardest).  Actions outside the box
    are clipped to it (documented; ``info["current_command_a"]`` shows what was used);
    NaN or inf raises ValueError.  The command is held for one control period.

    Observation space
    -----------------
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
    relative to the wheel (m, +-1).  Noise, bias, delay and quantisation are configurable;
    readings saturate at the sensor range.  ``env.observation_names`` lists the order.

    Rewards
    -------
    ``r = r_comfort + r_road_holding + r_travel + r_end_stop + r_effort`` (all <= 0):
    ``-w_c (a_w / a_ref)^2`` with a_w the Wk-weighted body acceleration (ISO 2631-1,
    filtered online), ``-w_rh (F_dyn / F_static)^2``, ``-w_t (deflection / bump
    clearance)^2``, ``-w_s`` per period in an end stop, ``-w_e (i / i_max)^2``.  Each term
    is in ``info["rewards"]``.  Weights in :class:`ces_env.config.RewardConfig`; with
    ``RewardConfig.per_second`` every term is also multiplied by the control period, so
    returns do not scale with ``1 / control_period_s`` (the RL task presets of
    :mod:`ces_env.presets`, registered as ``ces_env/SemiActiveQuarterCar-<Task>-v0``).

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

    Starting state
    --------------
    Static equilibrium (gravity, spring preload, static gas force) at the height where
    the road starts, at rest; valve at rest at the reservoir pressure; current
    ``initial_current_a`` (default mid-range).  A seeded reset draws a new random road.

    Episode end
    -----------
    Truncated after ``episode_duration_s`` (10 s).  Terminated only on physical failure:
    an end-stop rubber crushed by more than 40 mm, or an integration that diverged
    (``info["failure"]`` says which; the last finite state is kept).

    Arguments
    ---------
    ``SemiActiveQuarterCarEnv(config=None, render_mode=None, **overrides)``:
    ``config`` an :class:`ces_env.config.EnvConfig`; ``overrides`` its fields, nested
    ones as dicts (``road={"road_class": "D"}``); unknown keys raise ValueError.
    ``reset(options=...)`` accepts ``road`` (a RoadProfile or a road kind),
    ``road_class``, ``speed_m_s`` and ``current_a`` for that episode.

    ``info`` carries the truth at the end of the step: every name of
    :data:`ces_env.system.OUTPUT_NAMES` (valve lifts and internal pressures for
    ``dynamic`` only), ``weighted_body_acceleration_m_s2``, ``current_command_a``,
    ``time_s``, the flags ``cavitation``, ``bump_stop``, ``rebound_stop``,
    ``tyre_liftoff``, ``rewards`` and ``failure``.

    Version history
    ---------------
    v0: first release.  Later additions that leave v0's behaviour unchanged:
    ``RewardConfig.per_second`` (default off) and the RL task presets registered beside
    it (issue 10).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None,
                 *, _system: QuarterCarSystem | None = None, _index: int = 0,
                 **overrides: Any) -> None:
        cfg = config or EnvConfig()
        if overrides:
            cfg = cfg.replace(**overrides)
        self.config = cfg
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is not one of "
                             f"{self.metadata['render_modes']} or None")
        self.render_mode = render_mode
        self._j = _index
        if _system is None:
            _system = QuarterCarSystem(
                cfg.car_params, cfg.damper, cfg.valve, cfg.fidelity, cfg.control_period_s,
                1, SystemNumerics(physics_substep_s=cfg.physics_substep_s),
                cfg.map_cache_dir)
        self.system = _system
        self.dt = cfg.control_period_s
        self.n_steps = int(round(cfg.episode_duration_s / self.dt))
        lo, hi = self.system.current_range_a
        self.current_range_a = (lo, hi)
        if cfg.action_mode == "normalised":
            self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        else:
            self.action_space = spaces.Box(np.float32(lo), np.float32(hi), (1,), np.float32)
        s = cfg.sensors
        names = list(s.names) + [f"preview_{d:g}m" for d in s.preview_distances_m]
        self.observation_names: tuple[str, ...] = tuple(names)
        low = [SENSORS[n][1] for n in s.names] + [-1.0] * len(s.preview_distances_m)
        high = [SENSORS[n][2] for n in s.names] + [1.0] * len(s.preview_distances_m)
        self._low = np.array(low)
        self._high = np.array(high)
        self._low_l = [float(x) for x in low]
        self._high_l = [float(x) for x in high]
        self.observation_space = spaces.Box(self._low.astype(np.float32),
                                            self._high.astype(np.float32), dtype=np.float32)
        self._src = [OUTPUT_NAMES.index(_SENSOR_SOURCE[n]) for n in s.names]
        self._rate_est_pos = (s.names.index("deflection_rate_estimate")
                              if "deflection_rate_estimate" in s.names else -1)
        self._defl_pos = s.names.index("deflection") if "deflection" in s.names else -1
        self._noise = np.array([s.noise_std.get(n, 0.0) for n in s.names])
        self._bias = np.array([s.bias.get(n, 0.0) for n in s.names])
        self._quant = np.array([s.quantisation.get(n, 0.0) for n in s.names])
        self._imperfect = bool(self._noise.any() or self._bias.any() or self._quant.any())
        self._alpha = math.exp(-2 * math.pi * s.rate_cutoff_hz * self.dt)
        self._preview = np.array(s.preview_distances_m)
        # the valve internals come last in OUTPUT_NAMES: only `dynamic` reports them
        self._n_truth = N_OUT if cfg.fidelity == "dynamic" else N_OUT_COMMON
        self._info_keys = OUTPUT_NAMES[:self._n_truth] + _INFO_EXTRA
        r = cfg.reward
        car = cfg.car_params
        per = self.dt if r.per_second else 1.0  # RewardConfig.per_second: a time integral
        self._w = tuple(per * w for w in (r.comfort_weight / r.comfort_ref_m_s2**2,
                                          r.road_holding_weight / car.static_tyre_load_n**2,
                                          r.travel_weight / cfg.damper.bump_clearance_m**2,
                                          r.end_stop_weight, r.effort_weight / hi**2))
        self._wk = WeightingFilter("Wk", 1.0 / self.dt)
        damper = cfg.damper
        self._crush_lo = -damper.bump_clearance_m - _STOP_CRUSH_M
        self._crush_hi = damper.rebound_clearance_m + _STOP_CRUSH_M
        # the compiled shell (Wk filter, reward terms, ideal sensors) and its buffers
        self._fast_obs = not (self._imperfect or self._preview.size or s.delay_steps)
        src = np.array([-1 if n == "deflection_rate_estimate" else k
                        for n, k in zip(s.names, self._src, strict=True)]
                       + [-1] * len(s.preview_distances_m), dtype=np.int64)
        self._obs_buf = np.zeros(len(names), np.float32)
        self._sb = ShellBuffers(
            self._j, sos_coefficients(self._wk.design.sos), self._w, src, self._low,
            self._high, self._rate_est_pos, (O_AS, O_FTDYN, O_DEFL, O_CUR),
            EV_BUMP_STOP | EV_REBOUND_STOP, self._alpha, self.dt)
        self._shell = shell_step
        self._road: _roads.RoadProfile | None = None
        self._k = 0
        self._history: list[tuple[float, ...]] = []
        self._delay_buf: list[np.ndarray] = []
        self._last_obs = np.zeros(len(names), np.float32)
        self._failed: str | None = None

    # ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        cfg = self.config
        road_cfg = cfg.road
        speed = road_cfg.speed_m_s
        current = cfg.initial_current_a
        road = None
        opts = dict(options or {})
        for key in opts:
            if key not in ("road", "road_class", "speed_m_s", "current_a"):
                raise ValueError(f"reset option {key!r} is not one of "
                                 "('road', 'road_class', 'speed_m_s', 'current_a')")
        if "speed_m_s" in opts:
            road_cfg = replace(road_cfg, speed_m_s=opts["speed_m_s"])
            speed = road_cfg.speed_m_s
        if "road_class" in opts:
            road_cfg = replace(road_cfg, kind="iso8608", road_class=opts["road_class"])
        if "road" in opts:
            if isinstance(opts["road"], _roads.RoadProfile):
                road = opts["road"]
            else:
                road_cfg = replace(road_cfg, kind=opts["road"])
        if "current_a" in opts:
            current = opts["current_a"]
        lo, hi = self.current_range_a
        current = 0.5 * (lo + hi) if current is None else float(current)
        length = speed * cfg.episode_duration_s + float(self._preview.max(initial=0.0)) + 5.0
        if road is None:
            road = build_road(road_cfg, length, self.np_random)
        self._road = road
        self._speed = speed
        sysm = self.system
        sysm.set_road(self._j, road.heights_m, road.start_m, road.dx_m)
        sysm.reset(self._j, current, speed, road.start_m)
        self._sb.zi[:] = 0.0
        self._k = 0
        self._failed = None
        self._prev_defl: float | None = None
        self._rate_est = 0.0
        self._history = []
        self._delay_buf = []
        outl = sysm.out[self._j].tolist()
        obs = self._observe(outl)
        self._sb.st[:] = (outl[O_DEFL], 0.0, 1.0)  # the compiled estimator starts alike
        if self._shell is shell_step:  # bind the compiled entry once (integrator.compiled_entry)
            args = (sysm.out, 0, self._sb.fbuf, self._sb.ibuf, self._obs_buf)
            shell_step(sysm.out, 0, self._sb.fbuf.copy(), self._sb.ibuf, self._obs_buf.copy())
            self._shell = compiled_entry(shell_step, args)
        info = self._info(outl, 0, 0.0, current, {})
        return obs, info

    # ------------------------------------------------------------------------------
    def action_to_current(self, action) -> float:
        """The current command [A] an action maps to (clipped into the range).

        :func:`action_to_current` with this env's ``action_mode`` and current range.
        """
        return action_to_current(action, self.config.action_mode, self.current_range_a)

    def step(self, action):
        if self._road is None:
            raise RuntimeError("call reset() before step()")
        self.system.envf[self._j, F_CMD] = self.action_to_current(action)
        if self._failed is None:
            try:
                self.system.step(None)
            except IntegrationError as e:
                self._failed = f"integration: {e}"
        return self._after_physics()

    def _after_physics(self):
        """Observation, reward and info once the physics has advanced (also vector env)."""
        j = self._j
        sysm = self.system
        if self._failed is None and sysm.ints[j, I_STATUS] != 0:
            self._failed = "integration: the state became non-finite or the step too small"
        ev = int(sysm.ints[j, I_EVENTS])
        self._k += 1
        self._shell(sysm.out, ev, self._sb.fbuf, self._sb.ibuf, self._obs_buf)
        outl = sysm.out[j].tolist()
        a_w, r_c, r_rh, r_t, r_s, r_e, reward = self._sb.terms.tolist()
        rewards = {"comfort": r_c, "road_holding": r_rh, "travel": r_t, "end_stop": r_s,
                   "effort": r_e}
        d = outl[O_DEFL]
        if (d < self._crush_lo or d > self._crush_hi) and self._failed is None:
            self._failed = f"end stop crushed: deflection {d:.4f} m"
        terminated = self._failed is not None
        truncated = (not terminated) and self._k >= self.n_steps
        if terminated:
            obs = self._last_obs
        elif self._fast_obs:
            obs = self._obs_buf.copy()
            self._last_obs = obs
        else:
            obs = self._observe(outl)
        info = self._info(outl, ev, a_w, float(sysm.envf[j, F_CMD]), rewards)
        if self.render_mode is not None:
            self._history.append((outl[O_ZS], outl[O_ZU], outl[O_ZR], outl[O_CUR],
                                  outl[O_AS]))
            if len(self._history) > 4000:
                del self._history[:2000]
        return obs, reward, terminated, truncated, info

    def _observe(self, outl: list[float]) -> np.ndarray:
        """Sensor readings: truth, then bias, noise, quantisation, saturation and delay."""
        vals = [outl[k] for k in self._src]
        if self._imperfect:
            arr = np.array(vals) + self._bias
            if self._noise.any():
                arr = arr + self._noise * self.np_random.standard_normal(arr.size)
            q = self._quant
            if q.any():
                nz = q > 0
                arr[nz] = np.round(arr[nz] / q[nz]) * q[nz]
            vals = arr.tolist()
        if self._rate_est_pos >= 0:
            defl = vals[self._defl_pos] if self._defl_pos >= 0 else outl[O_DEFL]
            if self._prev_defl is not None:
                raw = (defl - self._prev_defl) / self.dt
                self._rate_est = self._alpha * self._rate_est + (1 - self._alpha) * raw
            self._prev_defl = defl
            vals[self._rate_est_pos] = self._rate_est
        if self._preview.size:
            road = self._road
            s = outl[O_S]
            xs = road.start_m + road.dx_m * np.arange(road.heights_m.size)
            ahead = np.interp(s + self._preview, xs, road.heights_m) - np.interp(
                s, xs, road.heights_m)
            vals.extend(ahead.tolist())
        # sensors saturate at their measurement range (documented in the class docstring)
        obs = np.array([lo if v < lo else (hi if v > hi else v)
                        for v, lo, hi in zip(vals, self._low_l, self._high_l, strict=True)],
                       dtype=np.float32)
        if self.config.sensors.delay_steps:
            self._delay_buf.append(obs)
            if len(self._delay_buf) > self.config.sensors.delay_steps:
                obs = self._delay_buf.pop(0)
            else:
                obs = self._delay_buf[0]
        self._last_obs = obs
        return obs

    def _info(self, outl, ev, a_w, cmd, rewards) -> dict[str, Any]:
        """The info dict: the truth of :data:`OUTPUT_NAMES`, then the entries below."""
        if len(outl) != self._n_truth:
            outl = outl[:self._n_truth]
        outl.extend((a_w, cmd, self._k * self.dt))
        outl.extend(_FLAGS[ev & 15])
        outl.append(rewards)
        outl.append(self._failed)
        return dict(zip(self._info_keys, outl, strict=True))

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_shell"] = shell_step  # a compiled entry point does not pickle
        return state

    # ------------------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from ._render import render_frame

        return render_frame(self._history, self.dt, self.config)
