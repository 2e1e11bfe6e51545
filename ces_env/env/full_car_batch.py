"""N full-car environments in one place: physics, production sensors, ISO 2631 reward, ends.

The single full-car environment (:class:`ces_env.env.full_car.SemiActiveFullCarEnv`) is a
batch of one, the batched one (:class:`ces_env.env.full_car.SemiActiveFullCarVectorEnv`) a
batch of N: both step the same :class:`FullCarBatch`, so they cannot drift apart (the
quarter car's design, :mod:`ces_env.env.batch`).  A step is one compiled call over all
cars (:meth:`ces_env.physics.full_car_system.FullCarSystem.step`) and the shell below in
numpy: the sensors, the ISO 2631-1 comfort filters, the reward and the episode's end.
The shell is not compiled: a full-car period costs 5-20 times a quarter car's in the
physics (docs/model.md §14.1), so its tens of microseconds of numpy are a small share.

Nothing here is physics: the car is :mod:`ces_env.physics.full_car_system`, the roads and
manoeuvres :mod:`ces_env.roads`, the seat kinematics, weighting filters and the
standard's factors :mod:`ces_env.metrics`.  The formulas are docs/model.md §9.1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ces_env import roads as _roads
from ces_env.common.validation import ValidationTypeError, check_range, mapping
from ces_env.env.batch import STOP_CRUSH_M
from ces_env.env.config import SENSORS
from ces_env.env.full_car_config import (
    FullCarConfig,
    build_manoeuvre,
    build_two_track_road,
    road_length_m,
)
from ces_env.env.shell import REWARD_TERMS, TERMINATED, TRUNCATED
from ces_env.metrics import WeightingFilter
from ces_env.metrics.seat import COMFORT_SEAT_FACTORS, seat_accelerations
from ces_env.physics.car import GRAVITY_M_S2
from ces_env.physics.full_car import CORNERS
from ces_env.physics.full_car_system import FullCarSystem
from ces_env.physics.layout import I_SKIP
from ces_env.physics.system import SystemNumerics
from ces_env.physics.system_kernel import EV_BUMP_STOP, EV_REBOUND_STOP, EVENT_NAMES

#: The corners whose strut domes carry the three body accelerometers [est: the layout of
#: production CDC/CES cars, two on the front domes and one on a rear dome].
BODY_ACCELEROMETER_CORNERS = ("FL", "FR", "RL")
#: Observation entries, in order (docs/environment.md, *Full car*).
OBSERVATION_NAMES: tuple[str, ...] = (
    ("heave_acceleration_m_s2", "pitch_acceleration_rad_s2", "roll_acceleration_rad_s2")
    + tuple(f"wheel_acceleration_{c}_m_s2" for c in CORNERS)
    + tuple(f"deflection_{c}_m" for c in CORNERS)
    + tuple(f"deflection_rate_estimate_{c}_m_s" for c in CORNERS)
    + ("lateral_acceleration_m_s2", "longitudinal_acceleration_m_s2")
    + tuple(f"command_{c}_a" for c in CORNERS))
#: ``reset(options=...)`` keys of the full car.
FULL_CAR_RESET_OPTIONS = ("road", "road_class", "speed_m_s", "current_a")
#: Per-corner outputs of ``info`` (shape (4,) each, CORNERS order).
CORNER_INFO = ("deflection_m", "deflection_rate_m_s", "damper_force_n", "tyre_load_n",
               "tyre_force_dynamic_n", "wheel_acceleration_m_s2", "body_acceleration_m_s2",
               "current_a")
#: Body outputs of ``info`` (floats).
BODY_INFO = ("heave_acceleration_m_s2", "pitch_acceleration_rad_s2",
             "roll_acceleration_rad_s2", "heave_m", "pitch_rad", "roll_rad",
             "heave_rate_m_s", "pitch_rate_rad_s", "roll_rate_rad_s")
#: Event flags of ``info`` (shape (4,) bool each).
EVENT_FLAGS = tuple(EVENT_NAMES.values())
_STOP_BITS = EV_BUMP_STOP | EV_REBOUND_STOP
FAIL_INTEGRATION = "integration: the state became non-finite or the step too small"
FAIL_NONFINITE = "non-finite reward or observation (comfort filters or sensors)"
#: Columns of the noise draw: 3 body, 4 wheel, 4 deflection, 2 ESC accelerometers.
_NOISE_COLUMNS = (("body_acceleration", 3), ("wheel_acceleration", 4), ("deflection", 4),
                  ("inertial_acceleration", 2))


def _range(name: str) -> float:
    """Upper end of a quarter-car sensor's symmetric range (:data:`SENSORS`)."""
    return SENSORS[name][2]


class FullCarSensors:
    """The production sensors of N full cars, read off any FullCarSystem's outputs.

    The environment's observation (:data:`OBSERVATION_NAMES`, docs/environment.md) in one
    place, so that :class:`FullCarBatch` and a trained agent played on another system
    (:class:`controllers.full_car_agent.FullCarAgentLaw` in the full-car harness) read the
    same sensors: three body accelerometers solved for heave, pitch and roll acceleration
    (docs/model.md §6.1), wheel accelerometers, height sensors and their differentiated,
    first-order filtered rates, the ESC cluster, the held commands; each noised (the
    configured ``noise_std``) and saturated at the sensor's range.

    Parameters
    ----------
    config : FullCarConfig
        The car (corner positions), the sensors and the control period (the sample
        period of the rate filter) [s].
    n_cars : int
        Cars read.
    current_range_a : (float, float)
        The solenoid's range [A] (the commands' bounds).
    """

    def __init__(self, config: FullCarConfig, n_cars: int,
                 current_range_a: tuple[float, float]) -> None:
        cfg = config
        self.dt = cfg.control_period_s
        # the body accelerometers: a_k = z'' - x_k theta'' + y_k phi'' (docs/model.md §6.1)
        pos = dict(zip(CORNERS, cfg.car.corner_positions_m, strict=True))
        geo = np.array([[1.0, -pos[c][0], pos[c][1]] for c in BODY_ACCELEROMETER_CORNERS])
        self._derive = np.linalg.inv(geo)  # (heave, pitch, roll) accelerations from a_k
        self._acc_cols = [CORNERS.index(c) for c in BODY_ACCELEROMETER_CORNERS]
        body_hi = _range("body_acceleration")
        derived_hi = np.abs(self._derive).sum(axis=1) * body_hi
        lo, hi = current_range_a
        self.high = np.concatenate((
            derived_hi, [_range("wheel_acceleration")] * 4, [_range("deflection")] * 4,
            [_range("deflection_rate_estimate")] * 4, [body_hi] * 2, [hi] * 4))
        self.low = np.concatenate((-self.high[:-4], [lo] * 4))
        s = cfg.sensors
        self._noise_std = np.concatenate([[s.noise_std.get(k, 0.0)] * m
                                          for k, m in _NOISE_COLUMNS])
        self.noisy = bool(self._noise_std.any())
        self._alpha = math.exp(-2.0 * math.pi * s.rate_cutoff_hz * self.dt)
        self._rate = np.zeros((n_cars, 4))
        self._prev_defl = np.zeros((n_cars, 4))

    def observe(self, system: Any, rows: np.ndarray, rngs: Sequence[np.random.Generator],
                inertial: np.ndarray, reset: bool, out: np.ndarray) -> np.ndarray:
        """Read the sensors of cars ``rows`` into ``out[rows]``; returns which are finite.

        Parameters
        ----------
        system : FullCarSystem
            The cars (outputs of the last step or reset).
        rows : ndarray of int
            The cars read (their rows in ``system`` and in ``out``).
        rngs : sequence of numpy.random.Generator
            One per row (its sensor noise).
        inertial : ndarray (len(rows), 2)
            The lateral and longitudinal acceleration applied [m/s^2].
        reset : bool
            The first reading of an episode (the rate filter starts at zero).
        out : ndarray float32 (N, 21)
            Where the finite readings go (a non-finite one leaves its row).

        Returns
        -------
        ndarray of bool
            Per row: whether every reading is finite.
        """
        sysm = system
        m = rows.size
        acc = sysm.corner_output("body_acceleration_m_s2")[rows][:, self._acc_cols]
        wheel = sysm.corner_output("wheel_acceleration_m_s2")[rows].copy()
        defl = sysm.corner_output("deflection_m")[rows].copy()
        pitch = sysm.body_output("pitch_rad")[rows]
        roll = sysm.body_output("roll_rad")[rows]
        ay, ax = inertial[:, 0], inertial[:, 1]
        # the ESC cluster at the centre of gravity, tilted with the body (docs/model.md §6.1)
        if np.all(np.isfinite(pitch) & np.isfinite(roll)):
            esc_x, esc_y, _ = seat_accelerations(
                np.zeros(m), np.zeros(m), np.zeros(m), 0.0, 0.0, long_acc_m_s2=ax,
                lat_acc_m_s2=ay, pitch_rad=pitch, roll_rad=roll, gravity_m_s2=GRAVITY_M_S2)
        else:
            esc_x = esc_y = np.full(m, np.nan)
        esc = np.column_stack((esc_y, esc_x))
        if self.noisy:
            noise = np.stack([r.standard_normal(self._noise_std.size) for r in rngs])
            noise *= self._noise_std
            acc = acc + noise[:, 0:3]
            wheel += noise[:, 3:7]
            defl += noise[:, 7:11]
            esc = esc + noise[:, 11:13]
        if reset:
            self._rate[rows] = 0.0
        else:
            raw = (defl - self._prev_defl[rows]) / self.dt
            self._rate[rows] = self._alpha * self._rate[rows] + (1.0 - self._alpha) * raw
        self._prev_defl[rows] = defl
        body_hi = _range("body_acceleration")
        derived = np.clip(acc, -body_hi, body_hi) @ self._derive.T
        vals = np.concatenate((derived, wheel, defl, self._rate[rows], esc,
                               sysm.commands[rows]), axis=1)
        finite = np.all(np.isfinite(vals), axis=1)
        vals = np.clip(vals, self.low, self.high)  # sensor saturation at the range
        out[rows[finite]] = vals[finite]
        return finite


class FullCarBatch:
    """N full cars of one :class:`ces_env.env.full_car_config.FullCarConfig`, stepped together.

    Parameters
    ----------
    config : FullCarConfig
        Shared by the cars.
    n_cars : int
        Batch size N, in [1, 25000].

    Attributes
    ----------
    system : FullCarSystem
        The physics.
    obs : ndarray float32 (N, 21)
        The observations (:data:`OBSERVATION_NAMES`).
    reward : ndarray (N,)
        The reward of each car's last step; ``terms`` (N, 5) its parts.
    done : ndarray int (N,)
        0 running, :data:`ces_env.env.shell.TERMINATED` or ``TRUNCATED``.
    """

    def __init__(self, config: FullCarConfig, n_cars: int) -> None:
        cfg = config
        self.config = cfg
        self.system = FullCarSystem(
            cfg.car, cfg.damper, cfg.valve, cfg.fidelity, cfg.control_period_s, n_cars,
            SystemNumerics(physics_substep_s=cfg.physics_substep_s, method=cfg.integrator),
            cfg.map_cache_dir,
            coupling=cfg.coupling)
        sysm = self.system
        n = self.n_cars = sysm.n_envs
        self.dt = cfg.control_period_s
        self.n_steps = int(round(cfg.episode_duration_s / self.dt))
        self.current_range_a = sysm.current_range_a
        man = build_manoeuvre(cfg)
        self.manoeuvre = man
        self._ax = np.zeros(1) if man is None else np.asarray(man.a_x_m_s2)
        self._ay = np.zeros(1) if man is None else np.asarray(man.a_y_m_s2)
        self.sensors = FullCarSensors(cfg, n, self.current_range_a)
        self.low, self.high = self.sensors.low, self.sensors.high
        self.observation_names = OBSERVATION_NAMES
        self.noisy = self.sensors.noisy
        lo, hi = self.current_range_a
        fs = 1.0 / self.dt
        # ISO 2631-1 Wk (vertical) and We (roll, pitch) at the driver's seat, per car
        self._filters = [(WeightingFilter("Wk", fs), WeightingFilter("We", fs),
                          WeightingFilter("We", fs)) for _ in range(n)]
        self._k_roll = COMFORT_SEAT_FACTORS["roll"]
        self._k_pitch = COMFORT_SEAT_FACTORS["pitch"]
        r = cfg.reward
        per = self.dt if r.per_second else 1.0
        self._static_load = np.asarray(cfg.car.static_wheel_loads_n)
        self._w = (per * r.comfort_weight / r.comfort_ref_m_s2 ** 2,
                   per * r.road_holding_weight, per * r.travel_weight
                   / cfg.damper.bump_clearance_m ** 2, per * r.end_stop_weight,
                   per * r.effort_weight / hi ** 2)
        self._crush = (-cfg.damper.bump_clearance_m - STOP_CRUSH_M,
                       cfg.damper.rebound_clearance_m + STOP_CRUSH_M)
        self.obs = np.zeros((n, len(OBSERVATION_NAMES)), np.float32)
        self.reward = np.zeros(n)
        self.terms = np.zeros((n, len(REWARD_TERMS)))
        self.weighted = np.zeros((n, 3))  # Wk seat z [m/s^2], We roll, pitch [rad/s^2]
        self.vibration = np.zeros(n)  # a_v of the step [m/s^2]
        self.seat_z = np.zeros(n)
        self.steps = np.zeros(n, np.int64)
        self.done = np.zeros(n, np.int64)
        self.failures: list[str | None] = [None] * n
        self.inertial = np.zeros((n, 2))  # applied a_y, a_x [m/s^2]
        self.roads: list[Any] = [None] * n

    # -- episodes -------------------------------------------------------------------
    def reset_plan(self, options: Mapping[str, Any] | None = None) -> tuple:
        """The checked reset ``options``; touches no car.

        Parameters
        ----------
        options : mapping, optional
            ``road`` (a :class:`ces_env.roads.TwoTrackRoad` or a road kind),
            ``road_class`` (sets the kind to iso8608), ``speed_m_s`` [m/s] (not with a
            manoeuvre) and ``current_a`` (every corner's initial current [A]).

        Returns
        -------
        tuple
            ``(road config, TwoTrackRoad or None, initial current [A])``.

        Raises
        ------
        ValueError
            An unknown option or a bad value.
        """
        cfg = self.config
        road_cfg, road, current = cfg.road, None, cfg.initial_current_a
        opts = {} if options is None else mapping("options", options, "option: value")
        for key in opts:
            if key not in FULL_CAR_RESET_OPTIONS:
                raise ValueError(f"reset option {key!r} is not one of {FULL_CAR_RESET_OPTIONS}")
        if "speed_m_s" in opts:
            if self.manoeuvre is not None:
                raise ValueError("reset option speed_m_s cannot change the speed of a "
                                 f"manoeuvre ({cfg.manoeuvre!r} starts at road.speed_m_s); "
                                 "set road.speed_m_s in the configuration")
            road_cfg = replace(road_cfg, speed_m_s=opts["speed_m_s"])
        if "road_class" in opts:
            road_cfg = replace(road_cfg, kind="iso8608", road_class=opts["road_class"])
        if isinstance(opts.get("road"), _roads.TwoTrackRoad):
            road = opts["road"]
            need = road_length_m(replace(cfg, road=road_cfg)) - 5.0
            if road.end_m - road.start_m < need:
                raise ValueError(f"reset option road ({road.name!r}) is "
                                 f"{road.end_m - road.start_m:.4g} m long; the episode needs "
                                 f"{need:.4g} m (wheelbase + speed x duration)")
        elif "road" in opts:
            if isinstance(opts["road"], _roads.RoadProfile):
                raise ValidationTypeError("reset option road", opts["road"], (
                    "is one RoadProfile; a full car needs a TwoTrackRoad (e.g. "
                    "ces_env.roads.TwoTrackRoad(name, left, right)) or a road kind"))
            road_cfg = replace(road_cfg, kind=opts["road"])
        current = opts.get("current_a", current)
        lo, hi = self.current_range_a
        current = 0.5 * (lo + hi) if current is None else check_range(
            "reset option current_a", current, lo, hi, unit="A")
        return road_cfg, road, current

    def prepare_car(self, plan: tuple, rng: np.random.Generator) -> Any:
        """The road of a car's next episode, drawn from ``rng``; touches no car.

        Parameters
        ----------
        plan : tuple
            :meth:`reset_plan`'s result.
        rng : numpy.random.Generator

        Returns
        -------
        TwoTrackRoad
        """
        road_cfg, road, _ = plan
        if road is not None:
            return road
        length = road_length_m(replace(self.config, road=road_cfg))
        return build_two_track_road(road_cfg, self.config.car, length, rng)

    def start_car(self, j: int, rng: np.random.Generator, plan: tuple, road: Any) -> None:
        """Start car j's episode on a prepared road: physics, filters, counters, first obs.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        rng : numpy.random.Generator
            Car j's generator (its sensor noise).
        plan : tuple
            :meth:`reset_plan`'s result.
        road : TwoTrackRoad
            :meth:`prepare_car`'s result.

        Raises
        ------
        ValueError
            The first observation is not finite.
        """
        road_cfg, _, current = plan
        sysm = self.system
        sysm.set_road(j, road)
        # the rear axle on the road's first sample
        sysm.reset(j, current, road_cfg.speed_m_s, road.start_m + self.config.car.wheelbase_m)
        self.roads[j] = road
        for f in self._filters[j]:
            f.reset()
        self.steps[j] = 0
        self.done[j] = 0
        self.failures[j] = None
        self.reward[j] = 0.0
        self.terms[j] = 0.0
        self.weighted[j] = 0.0
        self.vibration[j] = 0.0
        self.seat_z[j] = 0.0
        self.inertial[j] = (self._ay[0], self._ax[0])
        rows = np.array([j])
        if not self._observe(rows, [rng], reset=True)[0]:
            raise ValueError("reset: the first observation is not finite")

    def reset_car(self, j: int, rng: np.random.Generator,
                  options: Mapping[str, Any] | None = None) -> None:
        """Start car j's episode (``options``: :data:`FULL_CAR_RESET_OPTIONS`).

        Parameters
        ----------
        j : int
            Car index.
        rng : numpy.random.Generator
            Car j's generator: its random road and sensor noise.
        options : mapping, optional
            As for :meth:`reset_plan`.
        """
        plan = self.reset_plan(options)
        self.start_car(j, rng, plan, self.prepare_car(plan, rng))

    def reset_cars(self, cars: Sequence[int], rngs: Sequence[np.random.Generator],
                   plan: tuple | list[tuple]) -> None:
        """Reset several cars, all or none: every road is drawn before a car is touched.

        Parameters
        ----------
        cars : sequence of int
        rngs : sequence of numpy.random.Generator
            Their generators (restored if a draw is refused).
        plan : tuple or list of tuple
            :meth:`reset_plan`'s result, shared; or a list of them, one per car (the SB3
            adapter's per-car options, :class:`ces_env.env.sb3.FullCarVecEnv`).
        """
        plans = plan if isinstance(plan, list) else [plan] * len(rngs)
        states = [r.bit_generator.state for r in rngs]
        try:
            prepared = [self.prepare_car(p, r) for p, r in zip(plans, rngs, strict=True)]
        except BaseException:
            for r, state in zip(rngs, states, strict=True):
                r.bit_generator.state = state
            raise
        for j, r, p, road in zip(cars, rngs, plans, prepared, strict=True):
            self.start_car(int(j), r, p, road)

    # -- stepping -------------------------------------------------------------------
    def step(self, currents_a: np.ndarray, rngs: Sequence[np.random.Generator],
             skip: np.ndarray | None = None) -> None:
        """Physics, then sensors, reward and episode end of every car not in ``skip``.

        Parameters
        ----------
        currents_a : ndarray (N, 4)
            The commands [A], within the solenoid's range.
        rngs : sequence of numpy.random.Generator
            One per car (its sensor noise).
        skip : ndarray of bool (N,), optional
            Cars the step leaves alone (just reset by an autoreset).
        """
        sysm = self.system
        active = np.ones(self.n_cars, bool) if skip is None else ~skip
        rows = np.flatnonzero(active)
        sysm.commands[rows] = currents_a[rows]
        k = np.minimum(self.steps, self._ax.size - 1)
        ay, ax = self._ay[k], self._ax[k]
        self.inertial[rows, 0] = ay[rows]
        self.inertial[rows, 1] = ax[rows]
        sysm.ints[:, I_SKIP] = 0 if skip is None else skip
        try:
            sysm.step(None, lateral_acceleration_m_s2=ay, longitudinal_acceleration_m_s2=ax,
                      raise_on_failure=False)
        finally:
            sysm.ints[:, I_SKIP] = 0
        self.steps[rows] += 1
        self._reward(rows)
        failed = np.array([self.failures[j] is not None for j in rows], bool)
        ok = rows[~failed]
        if ok.size:
            finite = self._observe(ok, [rngs[j] for j in ok], reset=False)
            for j in ok[~finite]:
                self.failures[j] = FAIL_NONFINITE
        for j in rows:
            if self.failures[j] is not None:
                self.done[j] = TERMINATED
            elif self.steps[j] >= self.n_steps:
                self.done[j] = TRUNCATED

    def _reward(self, rows: np.ndarray) -> None:
        """Comfort filters, the five reward terms and the failure checks of ``rows``."""
        sysm = self.system
        hz = sysm.body_output("heave_acceleration_m_s2")[rows]
        pa = sysm.body_output("pitch_acceleration_rad_s2")[rows]
        ra = sysm.body_output("roll_acceleration_rad_s2")[rows]
        x_s, y_s, h_s = self.config.driver_seat_position_m
        finite = np.isfinite(hz) & np.isfinite(pa) & np.isfinite(ra)
        az = np.full(rows.size, np.nan)
        if finite.any():
            az[finite] = seat_accelerations(hz[finite], pa[finite], ra[finite], x_s, y_s,
                                            height_m=h_s)[2]
        self.seat_z[rows] = az
        for i, j in enumerate(rows):
            if finite[i]:
                wk, we_r, we_p = self._filters[j]
                self.weighted[j] = (wk.step(az[i]), we_r.step(ra[i]), we_p.step(pa[i]))
            else:
                self.weighted[j] = np.nan
        w = self.weighted[rows]
        a_v2 = w[:, 0] ** 2 + (self._k_roll * w[:, 1]) ** 2 + (self._k_pitch * w[:, 2]) ** 2
        self.vibration[rows] = np.sqrt(a_v2)
        fdyn = sysm.corner_output("tyre_force_dynamic_n")[rows]
        defl = sysm.corner_output("deflection_m")[rows]
        cur = sysm.corner_output("current_a")[rows]
        stops = (sysm.events[rows] & _STOP_BITS) != 0
        wc, wrh, wt, ws, we = self._w
        terms = np.stack((
            -wc * a_v2,
            -wrh * np.mean((fdyn / self._static_load) ** 2, axis=1),
            -wt * np.mean(defl ** 2, axis=1),
            -ws * np.mean(stops, axis=1),
            -we * np.mean(cur ** 2, axis=1)), axis=1)
        total = terms.sum(axis=1)
        status = sysm.status[rows]
        lo, hi = self._crush
        crushed = np.any((defl < lo) | (defl > hi), axis=1)
        bad = ~np.isfinite(total)
        terms[bad] = 0.0
        total[bad] = 0.0
        self.terms[rows] = terms
        self.reward[rows] = total
        for i, j in enumerate(rows):
            if status[i] != 0:
                self.failures[j] = FAIL_INTEGRATION
            elif crushed[i]:
                worst = defl[i][np.argmax(np.abs(defl[i]))]
                self.failures[j] = f"end stop crushed: deflection {worst:.4f} m"
            elif bad[i]:
                self.failures[j] = FAIL_NONFINITE
                self.weighted[j] = 0.0
                self.vibration[j] = 0.0

    def _observe(self, rows: np.ndarray, rngs: Sequence[np.random.Generator],
                 reset: bool) -> np.ndarray:
        """The sensor readings of ``rows`` into :attr:`obs`; returns which are finite."""
        return self.sensors.observe(self.system, rows, rngs, self.inertial[rows], reset,
                                    self.obs)

    # -- info -----------------------------------------------------------------------
    def info_row(self, j: int, with_rewards: bool = True) -> dict[str, Any]:
        """Car j's ``info`` dict after a step or a reset (env class docstring).

        Parameters
        ----------
        j : int
            Car index.
        with_rewards : bool
            Whether ``info["rewards"]`` holds the reward terms (else an empty dict).

        Returns
        -------
        dict
        """
        sysm = self.system
        info: dict[str, Any] = {n: sysm.corner_output(n)[j].copy() for n in CORNER_INFO}
        info.update({n: float(sysm.body_output(n)[j]) for n in BODY_INFO})
        info["seat_acceleration_z_m_s2"] = float(self.seat_z[j])
        info["weighted_seat_acceleration_z_m_s2"] = float(self.weighted[j, 0])
        info["weighted_roll_acceleration_rad_s2"] = float(self.weighted[j, 1])
        info["weighted_pitch_acceleration_rad_s2"] = float(self.weighted[j, 2])
        info["vibration_total_value_m_s2"] = float(self.vibration[j])
        info["lateral_acceleration_m_s2"] = float(self.inertial[j, 0])
        info["longitudinal_acceleration_m_s2"] = float(self.inertial[j, 1])
        info["current_command_a"] = sysm.commands[j].copy()
        info["time_s"] = float(self.steps[j] * self.dt)
        ev = sysm.events[j]
        for bit, name in EVENT_NAMES.items():
            info[name] = (ev & bit) != 0
        info["rewards"] = (dict(zip(REWARD_TERMS, self.terms[j].tolist(), strict=True))
                           if with_rewards else {})
        info["failure"] = self.failures[j]
        return info

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Every car's ``info`` as arrays (one row per car; ``rewards`` as ``reward_<term>``)."""
        sysm = self.system
        info: dict[str, np.ndarray] = {n: sysm.corner_output(n).copy() for n in CORNER_INFO}
        info.update({n: sysm.body_output(n).copy() for n in BODY_INFO})
        info["seat_acceleration_z_m_s2"] = self.seat_z.copy()
        info["weighted_seat_acceleration_z_m_s2"] = self.weighted[:, 0].copy()
        info["weighted_roll_acceleration_rad_s2"] = self.weighted[:, 1].copy()
        info["weighted_pitch_acceleration_rad_s2"] = self.weighted[:, 2].copy()
        info["vibration_total_value_m_s2"] = self.vibration.copy()
        info["lateral_acceleration_m_s2"] = self.inertial[:, 0].copy()
        info["longitudinal_acceleration_m_s2"] = self.inertial[:, 1].copy()
        info["current_command_a"] = sysm.commands.copy()
        info["time_s"] = self.steps * self.dt
        ev = sysm.events
        for bit, name in EVENT_NAMES.items():
            info[name] = (ev & bit) != 0
        for k, name in enumerate(REWARD_TERMS):
            info["reward_" + name] = self.terms[:, k].copy()
        info["failure"] = np.array(["" if f is None else f for f in self.failures], object)
        return info
