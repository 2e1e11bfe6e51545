"""N environment cars in one place: physics, shell, per-car resets and parameters.

The single environment (:class:`ces_env.env.single.SemiActiveQuarterCarEnv`) is a batch of one,
the batched environment (:class:`ces_env.env.vector.SemiActiveQuarterCarVectorEnv`) and
the stable-baselines3 adapter (:mod:`ces_env.env.sb3`) a batch of N: all three step the same
:class:`CarBatch`, so they cannot drift apart.  A step is two compiled calls over all cars
(:meth:`ces_env.physics.system.QuarterCarSystem.step`, then :func:`ces_env.env.shell.shell_step`;
with an evolving damper temperature the physics' step also makes its compiled update,
docs/model.md §15.4); Python touches a car only when it resets (a new road, its
parameters, its noise).

Nothing here is physics: the physics is :mod:`ces_env.physics.system`, the roads
:mod:`ces_env.roads`, the comfort filter's design :mod:`ces_env.metrics`.

Why it is over 700 lines: one class, the batch whose roads, parameter draws, resets,
steps and info rows share its per-car state; about 300 lines are the numpydoc of its
methods.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ces_env import roads as _roads
from ces_env.common.validation import (
    ValidationError,
    ValidationTypeError,
    check_range,
    mapping,
)
from ces_env.env.config import SENSORS, EnvConfig, RoadConfig
from ces_env.env.fused import FUSED_KERNELS
from ces_env.env.randomization import apply, check_per_car, parse_distribution, resolve
from ces_env.env.shell import (
    FAIL_CRUSH,
    FAIL_INTEGRATION,
    FAIL_NONE,
    FAILURES,
    REWARD_TERMS,
    ShellBuffers,
    shell_reset,
    shell_step,
    shell_step_parallel,
)
from ces_env.metrics import WeightingFilter
from ces_env.physics.integrator import IntegrationError, check_status, compiled_entry
from ces_env.physics.layout import (
    F_CMD,
    I_EVENTS,
    N_OUT,
    N_OUT_COMMON,
    O_DEFL,
    O_FTDYN,
    OUTPUT_NAMES,
)
from ces_env.physics.system import QuarterCarSystem, SystemNumerics, check_per_car_field
from ces_env.physics.system_kernel import (
    EV_BUMP_STOP,
    EV_CAVITATION,
    EV_FLOW_ABOVE_VALIDATED,
    EV_GAS_BOTTOMED,
    EV_LIFTOFF,
    EV_REBOUND_STOP,
)

#: Where each sensor's true value comes from in the system outputs.
SENSOR_SOURCE = {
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
#: Event flags of ``info`` and their bits.
EVENT_FLAGS = {"cavitation": EV_CAVITATION, "bump_stop": EV_BUMP_STOP,
               "rebound_stop": EV_REBOUND_STOP, "tyre_liftoff": EV_LIFTOFF,
               "gas_bottomed": EV_GAS_BOTTOMED, "flow_above_validated": EV_FLOW_ABOVE_VALIDATED}
#: Every event bit of EVENT_FLAGS (they are 1, 2, 4, ...: one mask indexes _FLAGS).
_EVENT_MASK = sum(EVENT_FLAGS.values())
#: The flags of EVENT_FLAGS, in order, for each event mask.
_FLAGS = tuple(tuple(bool(e & bit) for bit in EVENT_FLAGS.values())
               for e in range(_EVENT_MASK + 1))
#: ``reset(options=...)`` keys.
RESET_OPTIONS = ("road", "road_class", "speed_m_s", "current_a")
STOP_CRUSH_M = 0.04  # [est] end-stop rubber fully crushed: the damper is damaged
ACTION_MODES = ("normalised", "amperes")


def build_road(cfg: RoadConfig, length_m: float, rng: np.random.Generator) -> _roads.RoadProfile:
    """The road profile of one episode (random roads drawn from ``rng``).

    Parameters
    ----------
    cfg : RoadConfig
        The road's kind and settings (``kind``: iso8608, flat, bump, pothole, step, sine,
        chirp or csv).
    length_m : float
        Distance the episode needs [m]; generated roads are at least 20 m long (an
        ISO 8608 road at least 100 m, to hold the band's longest wavelength).  A CSV road
        is read as it is.
    rng : numpy.random.Generator
        Source of the random road (ISO 8608 only).

    Returns
    -------
    RoadProfile
    """
    k = cfg.kind
    total = max(length_m, 20.0)
    if k == "iso8608":
        gd = cfg.gd_n0_m3
        # at least 100 m so the road holds the longest wavelength of the ISO band
        return _roads.iso8608_road(None if gd else cfg.road_class, gd_n0_m3=gd,
                                   waviness=cfg.waviness, length_m=max(total, 100.0),
                                   dx_m=cfg.dx_m, fade_in_m=cfg.fade_in_m, rng=rng)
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


#: dtype kinds of a real action: floating, signed and unsigned integers (not bool 'b',
#: complex 'c', strings 'U'/'S', objects 'O').
_REAL_KINDS = "fiu"
#: Shapes a single environment's action may have: one current command.
_ACTION_SHAPES = ((), (1,), (1, 1))
_ACTION_ALLOWED = ("allowed: one real number (int or float, not bool, complex or str), as a "
                   "scalar or an array of shape (1,) or (1, 1)")


def _action_value(action: Any) -> float:
    """The one real number of a single environment's action, or an error naming it."""
    if type(action) is np.ndarray:  # the common case first: a policy's (1,) array
        arr = action
        if arr.shape == (1,) and arr.dtype.kind in _REAL_KINDS:
            return float(arr[0])
    elif isinstance(action, float | int) and not isinstance(action, bool):
        return float(action)  # Python int/float, numpy float64
    elif action is None or isinstance(action, str | bytes | bool | complex | np.bool_
                                      | Mapping):
        raise ValidationTypeError("action", action, f"is a {type(action).__name__}; "
                                  + _ACTION_ALLOWED)
    else:
        try:
            arr = np.asarray(action)
        except (TypeError, ValueError) as exc:  # ragged lists and other non-arrays
            raise ValidationTypeError("action", action, f"is not an array ({exc}); "
                                      + _ACTION_ALLOWED) from None
    if arr.dtype.kind not in _REAL_KINDS:
        raise ValidationTypeError("action", action, f"has dtype {arr.dtype} (not real); "
                                  + _ACTION_ALLOWED)
    if arr.shape not in _ACTION_SHAPES:
        raise ValidationError("action", action, f"has shape {arr.shape}; "
                              + _ACTION_ALLOWED)
    return float(arr.reshape(()))


def _reward_terms(terms: list[float]) -> dict[str, float]:
    """``info["rewards"]`` from :meth:`ShellBuffers.summary`'s floats (a dict display:
    about 5x cheaper than ``dict(zip(...))``, a step's info is built every step)."""
    return {"comfort": terms[1], "road_holding": terms[2], "travel": terms[3],
            "end_stop": terms[4], "effort": terms[5]}


assert tuple(_reward_terms(list(range(7)))) == tuple(REWARD_TERMS), \
    "_reward_terms must list the terms of ces_env.env.shell.REWARD_TERMS, in order"


def action_to_current(action: Any, action_mode: str, current_range_a: tuple[float, float]
                      ) -> float:
    """The solenoid current command [A] an action of ``action_mode`` maps to.

    The one action mapping of the package: the environments and every adapter that
    feeds an environment a policy's action (:class:`controllers.PolicyController`) call
    it (or its batched twin :func:`actions_to_currents`).

    Parameters
    ----------
    action : array_like or float
        Exactly one real number: an int or float (Python or numpy), or an array of a
        real dtype (float or int) of shape ``()``, ``(1,)`` or ``(1, 1)``.
    action_mode : {"normalised", "amperes"}
        ``normalised``: ``a`` in [-1, 1], ``i = i_min + (a + 1) / 2 (i_max - i_min)``;
        ``amperes``: the current itself [A].
    current_range_a : (float, float)
        ``(i_min, i_max)`` [A] of the valve's solenoid.

    Returns
    -------
    float
        The current [A], clipped into ``current_range_a`` (an action outside the box is
        clipped to it, as documented for the environment: the only tolerance).

    Raises
    ------
    TypeError
        (:class:`ces_env.common.validation.ValidationTypeError`, also a ValueError) The action
        is not real: a bool, complex, string, None, a mapping, or an array of such.
    ValueError
        The action has more or fewer than one element (shape (2,), (0,), (1, 2), ...),
        is NaN or infinite, or ``action_mode`` is unknown.
    """
    return _clip_to_current(finite_action(action), action_mode, current_range_a)


def finite_action(action: Any) -> float:
    """The one finite real number of a single environment's action (not yet clipped).

    Parameters
    ----------
    action : array_like or float
        As for :func:`action_to_current`.

    Returns
    -------
    float
        The action's value.

    Raises
    ------
    TypeError, ValueError
        As :func:`action_to_current` (not real, not one element, not finite).
    """
    a = _action_value(action)
    if not math.isfinite(a):
        raise ValidationError("action", action, "is not finite (NaN or inf); allowed: a "
                              "finite real number (out-of-box values are clipped)")
    return a


def _clip_to_current(a: float, action_mode: str, current_range_a: tuple[float, float]
                     ) -> float:
    """The current [A] of a finite action value ``a`` (:func:`action_to_current`)."""
    lo, hi = current_range_a
    if action_mode == "normalised":
        a = min(max(a, -1.0), 1.0)
        return lo + 0.5 * (a + 1.0) * (hi - lo)
    if action_mode == "amperes":
        return min(max(a, lo), hi)
    raise ValueError(f"action_mode = {action_mode!r} is not one of {ACTION_MODES}")


def actions_to_currents(actions: Any, n_cars: int, action_mode: str,
                        current_range_a: tuple[float, float]) -> np.ndarray:
    """:func:`action_to_current` for a batch: shape (N,) or (N, 1) actions -> N currents [A].

    ``actions`` must be an array (or nested list) of a real dtype (float or int; not
    bool, complex, strings or objects) of shape ``(N,)`` or ``(N, 1)``.

    Parameters
    ----------
    actions : array_like
        One action per car, shape ``(N,)`` or ``(N, 1)``.
    n_cars : int
        Batch size N.
    action_mode : {"normalised", "amperes"}
        As for :func:`action_to_current`.
    current_range_a : (float, float)
        ``(i_min, i_max)`` [A] of the valve's solenoid.

    Returns
    -------
    ndarray (N,)
        The currents [A], clipped into ``current_range_a``.

    Raises
    ------
    TypeError
        (:class:`ces_env.common.validation.ValidationTypeError`, also a ValueError) Not a real
        array.
    ValueError
        A wrong shape, or a NaN or infinite action (naming the first such car).
    """
    allowed = (f"allowed: a real (float or int) array of shape ({n_cars},) or "
               f"({n_cars}, 1), one current command per car")
    if isinstance(actions, str | bytes | Mapping) or actions is None:
        raise ValidationTypeError("actions", actions, f"is a {type(actions).__name__}; "
                                  + allowed)
    try:
        a = np.asarray(actions)
    except (TypeError, ValueError) as exc:
        raise ValidationTypeError("actions", actions, f"is not an array ({exc}); "
                                  + allowed) from None
    if a.dtype.kind not in _REAL_KINDS:
        raise ValidationTypeError("actions", actions, f"has dtype {a.dtype} (not real); "
                                  + allowed)
    if a.shape not in ((n_cars,), (n_cars, 1)):
        raise ValidationError("actions", actions, f"has shape {a.shape}; " + allowed)
    a = a.reshape(n_cars).astype(float, copy=False)
    if not np.all(np.isfinite(a)):
        j = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ValidationError(f"actions[{j}]", float(a[j]), "is not finite (NaN or inf); "
                              "allowed: finite real numbers (out-of-box values are clipped)")
    lo, hi = current_range_a
    if action_mode == "normalised":
        return lo + 0.5 * (np.clip(a, -1.0, 1.0) + 1.0) * (hi - lo)
    if action_mode == "amperes":
        return np.clip(a, lo, hi)
    raise ValueError(f"action_mode = {action_mode!r} is not one of {ACTION_MODES}")


class CarBatch:
    """N cars of one :class:`ces_env.env.config.EnvConfig`, stepped together.

    Parameters
    ----------
    config : EnvConfig
        Shared by the cars (``config.randomize`` draws per-car parameters at resets).
    n_cars : int
        Batch size N.
    per_car : mapping, optional
        Fixed per-car parameters for studies: ``{dotted path: N values}`` (the paths of
        :mod:`ces_env.env.randomization`; N real numbers each, not bools or strings), kept
        across resets.  Every car's values are checked here, against the parameter's
        range, before any car is built.
    parallel : bool, optional
        Passed to :class:`ces_env.physics.system.QuarterCarSystem` (``prange`` over cars).

    Attributes
    ----------
    system : QuarterCarSystem
        The physics of the batch.
    shell : ShellBuffers
        Rewards, sensors and episode counters per car (``shell.obs``: observations).
    observation_names : tuple of str
        Order of the observation entries.
    """

    def __init__(self, config: EnvConfig, n_cars: int, *,
                 per_car: Mapping[str, Sequence[float]] | None = None,
                 parallel: bool | None = None) -> None:
        cfg = config
        self.config = cfg
        self.system = QuarterCarSystem(
            cfg.car_params, cfg.damper, cfg.valve, cfg.fidelity, cfg.control_period_s,
            n_cars, SystemNumerics(physics_substep_s=cfg.physics_substep_s,
                                   method=cfg.integrator),
            cfg.map_cache_dir, parallel=parallel, **cfg.thermal_options)
        self.n_cars = self.system.n_envs
        self.dt = cfg.control_period_s
        self.n_steps = int(round(cfg.episode_duration_s / self.dt))
        self.current_range_a = self.system.current_range_a
        s = cfg.sensors
        self.observation_names: tuple[str, ...] = tuple(
            list(s.names) + [f"preview_{d:g}m" for d in s.preview_distances_m])
        self.low = np.array([SENSORS[n][1] for n in s.names] + [-1.0] * len(
            s.preview_distances_m))
        self.high = np.array([SENSORS[n][2] for n in s.names] + [1.0] * len(
            s.preview_distances_m))
        self.preview_max_m = float(max(s.preview_distances_m, default=0.0))
        sources = [OUTPUT_NAMES.index(SENSOR_SOURCE[n]) for n in s.names]
        self.wk = WeightingFilter("Wk", 1.0 / self.dt)
        self.shell = ShellBuffers(
            self.n_cars, self.wk.design.sos, sources, self.low, self.high,
            [s.noise_std.get(n, 0.0) for n in s.names], [s.bias.get(n, 0.0) for n in s.names],
            [s.quantisation.get(n, 0.0) for n in s.names], s.preview_distances_m,
            s.names.index("deflection_rate_estimate") if "deflection_rate_estimate" in s.names
            else -1, s.names.index("deflection") if "deflection" in s.names else -1,
            math.exp(-2 * math.pi * s.rate_cutoff_hz * self.dt), self.dt, self.n_steps,
            s.delay_steps, EV_BUMP_STOP | EV_REBOUND_STOP, s.preview_noise_std_m)
        # the valve internals come last in OUTPUT_NAMES: only `dynamic` reports them
        self.n_truth = N_OUT if cfg.fidelity == "dynamic" else N_OUT_COMMON
        self.truth_names = OUTPUT_NAMES[:self.n_truth]
        self._info_keys = (*self.truth_names, "weighted_body_acceleration_m_s2",
                           "current_command_a", "time_s", *EVENT_FLAGS, "rewards", "failure",
                           *(("damper_temperature_c",) if self.system.thermal_on else ()))
        self._nominal = (cfg.car_params, cfg.damper, cfg.valve)
        roots = dict(zip(("car", "damper", "valve"), self._nominal, strict=True))
        self._dist = {p: parse_distribution(p, spec) for p, spec in cfg.randomize.items()}
        self._nominal_values = {p: resolve(roots, p) for p in self._dist}
        self._per_car = check_per_car({} if per_car is None else per_car, self.n_cars)
        for p in self._per_car:
            resolve(roots, p)
            if p in self._dist:
                raise ValueError(f"{p} is both randomised and fixed per car; choose one")
        for p in (*self._dist, *self._per_car):
            check_per_car_field(p, cfg.fidelity)
        for j in range(self.n_cars if self._per_car else 0):  # every car's values, now
            try:
                apply({p: float(v[j]) for p, v in self._per_car.items()}, *self._nominal)
            except ValueError as exc:
                raise ValidationError(f"per_car: car {j}'s parameters are refused: {exc}"
                                      ) from None
        self.car_params = [self._nominal] * self.n_cars
        for j in range(self.n_cars):
            self._set_weights(j, *self._nominal[:2])
        self._bound: tuple | None = None  # the two compiled calls, bound (step)
        self._fused: tuple | None = None  # the fused call of a batch of one (step_single)
        #: step_single uses the fused kernel when there is one (:meth:`set_fused`)
        self.fused = True

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_bound"] = None  # bound arrays would unpickle as copies
        state["_fused"] = None
        return state

    # -- parameters -----------------------------------------------------------------
    def _set_weights(self, j: int, car: Any, damper: Any) -> None:
        """Car j's reward weights and crush limits from its own car and damper."""
        r = self.config.reward
        hi = self.current_range_a[1]
        per = self.dt if r.per_second else 1.0  # RewardConfig.per_second: a time integral
        weights = (per * (r.comfort_weight / r.comfort_ref_m_s2**2),
                   per * (r.road_holding_weight / car.static_tyre_load_n**2),
                   per * (r.travel_weight / damper.bump_clearance_m**2),
                   per * r.end_stop_weight, per * (r.effort_weight / hi**2))
        self.shell.set_car(j, weights, -damper.bump_clearance_m - STOP_CRUSH_M,
                           damper.rebound_clearance_m + STOP_CRUSH_M)

    def _draw_params(self, j: int, rng: np.random.Generator) -> tuple | None:
        """Car j's parameters for its next episode (fixed per-car values, then draws);
        None: the nominal ones.  Touches no car."""
        if not (self._dist or self._per_car):
            return None
        values = {p: float(v[j]) for p, v in self._per_car.items()}
        for p, dist in self._dist.items():
            values[p] = dist.sample(rng, self._nominal_values[p])
        return apply(values, *self._nominal)

    # -- episodes -------------------------------------------------------------------
    def reset_plan(self, options: Mapping[str, Any] | None = None) -> tuple:
        """The checked reset ``options`` of :meth:`reset_car`; touches no car.

        Parameters
        ----------
        options : mapping, optional
            :data:`RESET_OPTIONS` (see :meth:`reset_car`).

        Returns
        -------
        tuple
            ``(road config, RoadProfile or None, initial current [A])``.

        Raises
        ------
        ValueError
            ``options`` is not a mapping, or holds an unknown option or a bad value.
        """
        road_cfg, road, current = self.config.road, None, self.config.initial_current_a
        opts = {} if options is None else mapping("options", options, "option: value")
        for key in opts:
            if key not in RESET_OPTIONS:
                raise ValueError(f"reset option {key!r} is not one of {RESET_OPTIONS}")
        if "speed_m_s" in opts:
            road_cfg = replace(road_cfg, speed_m_s=opts["speed_m_s"])
        if "road_class" in opts:
            road_cfg = replace(road_cfg, kind="iso8608", road_class=opts["road_class"])
        if isinstance(opts.get("road"), _roads.RoadProfile):
            road = opts["road"]
        elif "road" in opts:
            road_cfg = replace(road_cfg, kind=opts["road"])
        current = opts.get("current_a", current)
        lo, hi = self.current_range_a
        current = 0.5 * (lo + hi) if current is None else check_range(
            "reset option current_a", current, lo, hi, unit="A")
        return road_cfg, road, current

    def prepare_car(self, j: int, plan: tuple, rng: np.random.Generator) -> tuple:
        """Car j's road and parameter draws for its next episode (from ``rng``); touches no
        car.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        plan : tuple
            :meth:`reset_plan`'s result.
        rng : numpy.random.Generator
            Car j's generator (the road first, then the parameter draws).

        Returns
        -------
        tuple
            ``(road profile, (car, damper, valve) or None)`` for :meth:`start_car`.
        """
        road_cfg, road, _ = plan
        length = road_cfg.speed_m_s * self.config.episode_duration_s + self.preview_max_m + 5
        road = build_road(road_cfg, length, rng) if road is None else road
        return road, self._draw_params(j, rng)

    def start_car(self, j: int, rng: np.random.Generator, plan: tuple, prepared: tuple
                  ) -> _roads.RoadProfile:
        """Start car j's episode on a prepared road and parameters; returns the road.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        rng : numpy.random.Generator
            Car j's generator (its sensor noise).
        plan : tuple
            :meth:`reset_plan`'s result.
        prepared : tuple
            :meth:`prepare_car`'s result for car j.

        Returns
        -------
        RoadProfile

        Raises
        ------
        ValueError
            A first observation not finite, or a preview beyond the road.
        """
        road_cfg, _, current = plan
        road, params = prepared
        sysm = self.system
        if params is not None:
            sysm.set_car_params(j, *params)
            self.car_params[j] = params
            self._set_weights(j, params[0], params[1])
        sysm.set_road(j, road.heights_m, road.start_m, road.dx_m)
        sysm.reset(j, current, road_cfg.speed_m_s, road.start_m)
        sh = self.shell
        sh.set_road_end(j, road.start_m + road.dx_m * (road.heights_m.size - 1))
        sh.refill_noise(j, rng)
        if shell_reset(j, *sh.args(sysm)) != FAIL_NONE:
            raise ValueError("reset: the first observation is not finite or the road preview "
                             f"({self.preview_max_m} m) reaches beyond the road")
        return road

    def reset_car(self, j: int, rng: np.random.Generator,
                  options: Mapping[str, Any] | None = None) -> _roads.RoadProfile:
        """Start car j's episode; returns its road.  ``options``: :data:`RESET_OPTIONS`.

        Every option is checked, and the road and parameters drawn, before the car is
        touched: a refused reset leaves the car as it was.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        rng : numpy.random.Generator
            Car j's generator: its random road, parameter draws and sensor noise.
        options : mapping, optional
            ``road`` (a :class:`ces_env.roads.RoadProfile`, or a road kind),
            ``road_class`` (an ISO 8608 class; sets the kind to iso8608), ``speed_m_s``
            [m/s] and ``current_a`` (the initial current [A], in the solenoid's range;
            default the configured one, else mid-range).

        Returns
        -------
        RoadProfile
            The road of the episode.

        Raises
        ------
        ValueError
            An unknown option, a current outside the solenoid's range, or a first
            observation that is not finite or whose preview reaches beyond the road.
        """
        plan = self.reset_plan(options)
        return self.start_car(j, rng, plan, self.prepare_car(j, plan, rng))

    def reset_cars(self, cars: Sequence[int], rngs: Sequence[np.random.Generator],
                   plans: Sequence[tuple]) -> None:
        """Reset several cars, all or none: every road and parameter draw is made before
        the first car is touched.

        Parameters
        ----------
        cars : sequence of int
            The cars to reset.
        rngs : sequence of numpy.random.Generator
            Their generators, advanced in place (restored if a draw is refused).
        plans : sequence of tuple
            Their :meth:`reset_plan` results.

        Raises
        ------
        ValueError
            As for :meth:`reset_car` (only :meth:`start_car`'s refusal comes after a car
            was touched).
        """
        states = [r.bit_generator.state for r in rngs]
        try:
            prepared = [self.prepare_car(int(j), p, r)
                        for j, p, r in zip(cars, plans, rngs, strict=True)]
        except BaseException:
            for r, state in zip(rngs, states, strict=True):
                r.bit_generator.state = state
            raise
        for j, p, r, prep in zip(cars, plans, rngs, prepared, strict=True):
            self.start_car(int(j), r, p, prep)

    def set_commands(self, currents_a: np.ndarray | float, mask: np.ndarray | None = None
                     ) -> None:
        """Current commands [A] (already clipped) for the next step; ``mask``: only these.

        Parameters
        ----------
        currents_a : ndarray (N,) or float
            The commands [A], within the solenoid's range (not checked here).
        mask : ndarray of bool (N,), optional
            Only the cars where it is true take their command; None: every car.
        """
        if mask is None:
            self.system.commands[:] = currents_a
        else:
            self.system.commands[mask] = np.asarray(currents_a)[mask]

    def step(self, rngs: Sequence[np.random.Generator]) -> int:
        """Physics then shell for every car not marked ``I_SKIP``; returns cars that ended.

        Parameters
        ----------
        rngs : sequence of numpy.random.Generator
            One per car: refills the sensor noise of a car that has used its rows up.

        Returns
        -------
        int
            The number of cars whose episode ended (terminated or truncated) this step.
        """
        sysm = self.system
        sh = self.shell
        bound = self._bound
        physics = sysm.step_kernel
        if bound is None or bound[2] is not sysm.roads or bound[3] is not physics:
            # set_road may grow the store, set_method switch the kernel: bind again
            args = sh.args(sysm)
            kernel = shell_step_parallel if sysm.parallel else shell_step
            bound = self._bound = (sysm.bound_step(),
                                   functools.partial(compiled_entry(kernel, args), *args),
                                   sysm.roads, physics)
        bound[0]()
        if sh.noisy:
            for j in sh.noise_exhausted():
                sh.refill_noise(int(j), rngs[int(j)])
        return int(bound[1]())

    def step_single(self, action: float, rng: np.random.Generator) -> int:
        """:meth:`step` of a batch of one, from a finite action, in one compiled call.

        The action is mapped to the current as :func:`action_to_current` does (the
        batch's ``action_mode``, clipped into the box), then physics and shell run in the
        fused kernel of :mod:`ces_env.env.fused`: bit for bit what
        ``set_commands(action_to_current(...))`` and :meth:`step` do.  A system without a
        fused kernel (a parallel one, or one whose damper temperature evolves) takes
        that unfused path.

        Parameters
        ----------
        action : float
            The action's value, finite (:func:`finite_action`).
        rng : numpy.random.Generator
            The car's generator (refills its sensor noise).

        Returns
        -------
        int
            1 when the episode ended this step, else 0.
        """
        sysm = self.system
        sh = self.shell
        fused = self._fused
        kernel = sysm.step_kernel
        if fused is None or fused[1] is not sysm.roads or fused[2] is not kernel:
            # set_road may grow the store, set_method switch the kernel: bind again
            fused = self._fused = (self._bind_fused(), sysm.roads, kernel)
        if fused[0] is None:
            sysm.commands[0] = _clip_to_current(action, self.config.action_mode,
                                                self.current_range_a)
            return self.step((rng,))
        if sh.car_noise_exhausted(0):
            sh.refill_noise(0, rng)  # the shell reads it; the physics does not touch it
        return int(fused[0](action))

    def set_fused(self, fused: bool) -> None:
        """Whether :meth:`step_single` uses the fused kernel (default True) or the
        unfused path (the same step, bit for bit; for benchmarks that compare the two).

        Parameters
        ----------
        fused : bool
            True: the fused kernel where the system has one.
        """
        self.fused = bool(fused)
        self._fused = None

    def _bind_fused(self):
        """The fused kernel with the batch's arrays bound (None: none for this system)."""
        sysm = self.system
        ts = sysm.thermal_state
        kernel = FUSED_KERNELS.get(sysm.step_kernel)
        if (not self.fused or self.n_cars != 1 or kernel is None
                or (ts is not None and ts.evolving)):
            return None
        lo, hi = self.current_range_a
        args = (*sysm.kernel_arguments(), *self.shell.buffers(),
                self.config.action_mode == "normalised", float(lo), float(hi))
        return functools.partial(compiled_entry(kernel, (*args, 0.0)), *args)

    def done(self, j: int) -> bool:
        """Whether car j's episode has ended (terminated or truncated).

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.

        Returns
        -------
        bool
        """
        return bool(self.shell.done[j] != 0)

    def failure(self, j: int) -> str | None:
        """Why car j's episode terminated, in words (None: it did not).

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.

        Returns
        -------
        str or None
            The reason (an integration failure says what the integrator reports, a crushed
            end stop the deflection [m]).
        """
        code = int(self.shell.failure_code[j])
        if code == 0:
            return None
        sysm = self.system
        if code == FAIL_INTEGRATION:
            try:
                check_status(int(sysm.status[j]), float(sysm.failure_time_s[j]), sysm.y[j],
                             sysm.state_names, **sysm.integration_settings())
            except IntegrationError as e:
                return f"integration: {e}"
        if code == FAIL_CRUSH:
            return f"end stop crushed: deflection {sysm.output('deflection_m')[j]:.4f} m"
        return FAILURES[code]

    def info_row(self, j: int, with_rewards: bool = True) -> dict[str, Any]:
        """Car j's ``info`` dict (env class docstring) after a step or a reset.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        with_rewards : bool
            Whether ``info["rewards"]`` holds the reward terms (else an empty dict).

        Returns
        -------
        dict
            The true outputs, the weighted body acceleration [m/s^2], the current command
            [A], the time [s], the event flags, the reward terms, the failure (and
            ``damper_temperature_c`` [degC] when a temperature is modelled).
        """
        sysm = self.system
        vals = sysm.out[j, :self.n_truth].tolist()
        terms, (steps, _, fail, _) = self.shell.summary(j)
        vals.append(terms[0])
        vals.append(float(sysm.envf[j, F_CMD]))  # the command (sysm.commands[j], cheaper)
        vals.append(steps * self.dt)
        vals.extend(_FLAGS[int(sysm.ints[j, I_EVENTS]) & _EVENT_MASK])
        vals.append(_reward_terms(terms) if with_rewards else {})
        vals.append(self.failure(j) if fail else None)
        vals.extend([float(sysm.damper_temperature_c[j])] if sysm.thermal_on else [])
        # as many values as keys (tests/test_env.py); strict=True would cost 0.4 us a step
        return dict(zip(self._info_keys, vals, strict=False))

    def info_row_minimal(self, j: int) -> dict[str, Any]:
        """Car j's minimal ``info`` after a step: the keys of
        :data:`ces_env.env.config.MINIMAL_INFO_KEYS`, same values as :meth:`info_row`.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.

        Returns
        -------
        dict
            The weighted body acceleration [m/s^2], the dynamic tyre force [N], the
            deflection [m], the end-stop flags, the time [s], the reward terms and the
            failure (None when none).
        """
        out = self.system.out[j]
        terms, (steps, _, fail, _) = self.shell.summary(j)
        ev = int(self.system.ints[j, I_EVENTS])
        return {"weighted_body_acceleration_m_s2": terms[0],
                "tyre_force_dynamic_n": float(out[O_FTDYN]),
                "deflection_m": float(out[O_DEFL]),
                "bump_stop": bool(ev & EV_BUMP_STOP), "rebound_stop": bool(ev & EV_REBOUND_STOP),
                "time_s": steps * self.dt,
                "rewards": _reward_terms(terms),
                "failure": self.failure(j) if fail else None}

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Every car's ``info`` as arrays (``rewards`` flattened to ``reward_<term>``)."""
        sysm = self.system
        sh = self.shell
        truth = sysm.out[:, :self.n_truth].copy()
        info: dict[str, np.ndarray] = {n: truth[:, k] for k, n in enumerate(self.truth_names)}
        info["weighted_body_acceleration_m_s2"] = sh.weighted_acceleration.copy()
        info["current_command_a"] = sysm.commands.copy()
        info["time_s"] = sh.steps * self.dt
        ev = sysm.events
        for name, bit in EVENT_FLAGS.items():
            info[name] = (ev & bit) != 0
        for name in REWARD_TERMS:
            info["reward_" + name] = sh.term(name).copy()
        fail = np.full(self.n_cars, "", dtype=object)
        for j in np.flatnonzero(sh.failure_code):
            fail[j] = self.failure(int(j))
        info["failure"] = fail
        info.update({"damper_temperature_c": sysm.damper_temperature_c.copy()}
                    if sysm.thermal_on else {})
        return info

    def skip(self, mask: np.ndarray | None) -> None:
        """Mark cars the next step leaves alone (None: none).

        Parameters
        ----------
        mask : ndarray (N,), optional
            Non-zero for the cars to skip; None: step every car.
        """
        self.system.skip[:] = 0 if mask is None else mask
