"""Typed configuration of the full-car environment: road, manoeuvre, sensors, episode.

:class:`FullCarConfig` is to :class:`ces_env.env.full_car.SemiActiveFullCarEnv`
what :class:`ces_env.env.config.EnvConfig` is to the quarter car: frozen dataclasses with
the unit in each field's name, validated at construction (errors name the field, the
value and the allowed range), nested overrides merged by
:func:`ces_env.common.validation.merge_dataclass`.  The reward weights are the quarter
car's :class:`ces_env.env.config.RewardConfig`, the sensor ranges its
:data:`ces_env.env.config.SENSORS`.  Here are also the two builders the environment
calls at each reset: :func:`build_two_track_road` and :func:`build_manoeuvre` (they call
:mod:`ces_env.roads`; nothing here is physics).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ces_env import roads as _roads
from ces_env.common.validation import (
    Choice,
    Real,
    ValidationError,
    ValidationTypeError,
    check_fields,
    check_range,
    mapping,
    merge_dataclass,
    path_like,
)
from ces_env.env.config import MAX_CONTROL_PERIOD_S, SENSORS, RewardConfig
from ces_env.physics.damper import FIDELITIES, DamperParams
from ces_env.physics.full_car import FullCarParams
from ces_env.physics.full_car_system import COUPLINGS
from ces_env.physics.valve import ValveParams

#: Road kinds of a full-car episode.
FULL_CAR_ROAD_KINDS = ("iso8608", "flat", "event")
#: Discrete events a two-track ``event`` road can carry (:mod:`ces_env.roads.events`).
EVENT_KINDS = ("bump", "pothole", "step")
#: Manoeuvres (:mod:`ces_env.roads.manoeuvres`), applied as inertial body loads.
MANOEUVRES = ("braking", "acceleration", "step_steer", "double_lane_change")
#: Sensor groups that can carry white noise, and the quarter-car sensor whose unit and
#: range they share (:data:`ces_env.env.config.SENSORS`): the three body accelerometers,
#: the four wheel (hub) accelerometers, the four height sensors and the ESC cluster's
#: lateral and longitudinal accelerometers (a body accelerometer's range [est]).
NOISY_SENSORS: dict[str, str] = {
    "body_acceleration": "body_acceleration",
    "wheel_acceleration": "wheel_acceleration",
    "deflection": "deflection",
    "inertial_acceleration": "body_acceleration",
}
#: Shortest road [m] an episode drives on (as the quarter car's).
_MIN_ROAD_M = 20.0


@dataclass(frozen=True)
class FullCarRoadConfig:
    """The two-track road of a full-car episode (docs/model.md §5.1).

    Attributes
    ----------
    kind : str
        ``iso8608`` (correlated left and right ISO 8608 tracks,
        :func:`ces_env.roads.iso8608_two_track`, a new pair per seeded reset), ``flat``
        or ``event`` (a bump, pothole or step on the left, right or both tracks,
        :func:`ces_env.roads.two_track_event`).
    road_class : str
        ISO 8608 class A-H (geometric-mean Gd(n0), docs/model.md §5), for ``iso8608``
        and an event's random base.
    gd_n0_m3 : float or None
        Custom Gd(n0) [m^3], in (0, 1]; overrides ``road_class``.
    waviness : float
        ISO 8608 waviness w, in [0.5, 4] (2: the standard's).
    speed_m_s : float
        Constant forward speed [m/s], in [0.5, 60] (a manoeuvre starts at it).
    dx_m : float
        Distance grid [m], in [1e-3, 0.177] (the ISO band's 2.83 cycles/m), 1 cm default.
    fade_in_m : float
        Random tracks fade in over this distance [m], in [0, 100].
    track_width_m : float or None
        Distance between the wheel tracks for the isotropic coherence [m], in [0.2, 5];
        None: the car's front track.
    event_kind : str
        ``bump``, ``pothole`` or ``step`` (for ``kind="event"``).
    event_side : str
        ``left``, ``right`` or ``both``.
    event_height_m, event_length_m : float
        Height (depth for a pothole) [m], in [-0.3, 0.3] (> 0 for a bump, non-zero
        otherwise), and length [m], in [0.05, 10] and at least ``dx_m``; the event
        starts 10 m into the road (:data:`ces_env.roads.DEFAULT_LEAD_IN_M`).
    event_base : str
        ``flat`` or ``iso8608``: the road the event is put on.
    """

    kind: str = "iso8608"
    road_class: str = "C"
    gd_n0_m3: float | None = None
    waviness: float = _roads.DEFAULT_WAVINESS
    speed_m_s: float = 20.0
    dx_m: float = _roads.DEFAULT_DX_M
    fade_in_m: float = 5.0
    track_width_m: float | None = None
    event_kind: str = "bump"
    event_side: str = "both"
    event_height_m: float = 0.05
    event_length_m: float = 0.5
    event_base: str = "flat"

    def __post_init__(self) -> None:
        c = "FullCarRoadConfig"
        nyquist = 0.5 / _roads.ISO8608_BAND_CYCLES_PER_M[1]
        check_fields(self, {
            "kind": Choice(FULL_CAR_ROAD_KINDS), "road_class": Choice(_roads.ISO8608_CLASSES),
            "gd_n0_m3": Real(0.0, 1.0, lo_open=True, optional=True),
            "waviness": Real(0.5, 4.0), "speed_m_s": Real(0.5, 60.0),
            "dx_m": Real(1e-3, nyquist), "fade_in_m": Real(0.0, 100.0),
            "track_width_m": Real(0.2, 5.0, optional=True),
            "event_kind": Choice(EVENT_KINDS), "event_side": Choice(_roads.SIDES),
            "event_height_m": Real(-0.3, 0.3),
            "event_length_m": Real(0.05, _MIN_ROAD_M - _roads.DEFAULT_LEAD_IN_M),
            "event_base": Choice(("flat", "iso8608")),
        })
        if self.kind == "event":
            if self.event_kind == "bump" and self.event_height_m <= 0.0:
                raise ValidationError(f"{c}.event_height_m", self.event_height_m,
                                      "must be > 0 m for a bump (a pothole is "
                                      "event_kind 'pothole')")
            if self.event_height_m == 0.0:
                raise ValidationError(f"{c}.event_height_m", self.event_height_m,
                                      f"must be non-zero for event_kind {self.event_kind!r} [m]")
            if self.event_length_m < self.dx_m:
                raise ValidationError(f"{c}.event_length_m", self.event_length_m,
                                      f"is shorter than dx_m = {self.dx_m!r} m: the road "
                                      "grid cannot resolve the event")


@dataclass(frozen=True)
class FullCarSensorConfig:
    """How real the full car's production sensors are (the observation's entries are fixed).

    Attributes
    ----------
    noise_std : dict
        White Gaussian noise per sensor group of :data:`NOISY_SENSORS`
        (``body_acceleration`` [m/s^2] on each of the three body accelerometers before the
        heave, pitch and roll accelerations are derived from them;
        ``wheel_acceleration`` [m/s^2]; ``deflection`` [m], before the rate estimate;
        ``inertial_acceleration`` [m/s^2], the ESC cluster's two accelerometers), each in
        [0, the width of the quarter car's sensor range] (:data:`ces_env.env.config.SENSORS`).
        Default none (noise-free), as the quarter car's.
    rate_cutoff_hz : float
        Cut-off of the first-order filter on the differentiated height-sensor reading
        (each corner's ``deflection_rate_estimate``), 30 Hz as the quarter car's
        :class:`ces_env.env.config.SensorConfig` [est], in [0.1, 1000].
    """

    noise_std: dict[str, float] = field(default_factory=dict)
    rate_cutoff_hz: float = 30.0

    def __post_init__(self) -> None:
        c = "FullCarSensorConfig"
        d = mapping(f"{c}.noise_std", self.noise_std, "sensor group: std")
        out = {}
        for k, v in d.items():
            where = f"{c}.noise_std[{k!r}]"
            if k not in NOISY_SENSORS:
                raise ValidationError(where, v, f"names no sensor group; allowed: "
                                      f"{tuple(NOISY_SENSORS)}")
            unit, lo, hi = SENSORS[NOISY_SENSORS[k]]
            out[k] = check_range(where, v, 0.0, hi - lo, unit=unit)
        object.__setattr__(self, "noise_std", out)
        check_fields(self, {"rate_cutoff_hz": Real(0.1, 1000.0)})


@dataclass(frozen=True)
class FullCarConfig:
    """Everything that defines a full-car environment (see the env class docstring).

    Attributes
    ----------
    fidelity : {"dynamic", "map", "linear"}
        Valve representation of each corner (docs/model.md §10, §14.1).  Default ``map``:
        the steady maps with the identified lag keep a full-car control period at about
        3.4 times a quarter car's, where ``dynamic`` (four 8-state valve ODEs) costs
        about 3.9 times the quarter car's ``dynamic`` (docs/model.md §14.1, *Cost*).
    control_period_s : float
        Period each action is held for [s], in [1e-4, 0.02] (the online Wk and We comfort
        filters need 50 Hz), 5 ms default (the RL task presets' period of the quarter
        car); a whole number of 1 ms substeps (``map``, ``linear``) unless
        ``physics_substep_s`` is set.
    physics_substep_s : float or None
        Largest integrator substep [s], in [1e-6, control_period_s], dividing the period;
        None: the quarter car's default per fidelity.
    coupling : {"partitioned", "monolithic"}
        How the corners and the body are integrated
        (:class:`ces_env.physics.full_car_system.FullCarSystem`, docs/model.md §14.2):
        ``partitioned`` (default) the four corners as quarter cars on their own substeps,
        coupled through the body once a control period by exact
        impulses; ``monolithic`` one integration of the whole state (the reference).
    integrator : {None, "ros2", "ros3"}
        The corners' integrator (``SystemNumerics.method``, docs/model.md §12): None
        (default) ROS2, the behaviour of this id; ``"ros3"`` the third-order ROS34PW2, with
        the partitioned coupling only (about 0.6x a ``map`` period's cost, more
        accurately; ``benchmarks/full_car_step_cost.py --methods ros2,ros3``).
    episode_duration_s : float
        Episode length [s], in [control_period_s, 3600], a whole number of control
        periods (never rounded); truncated after it.  10 s default.
    action_mode : {"normalised", "amperes"}
        ``normalised``: Box(-1, 1)^4 mapped linearly onto [i_min, i_max] per corner;
        ``amperes``: Box(i_min, i_max)^4 in A.
    initial_current_a : float or None
        Every corner's current at reset [A], inside the solenoid's range; None: mid-range.
    car : FullCarParams
        Body, geometry, axles and tyres (default the mid-size sedan of docs/model.md §14).
    damper, valve : DamperParams, ValveParams
        The damper and valve of every corner.
    road : FullCarRoadConfig
    manoeuvre : str or None
        ``braking``, ``acceleration``, ``step_steer`` or ``double_lane_change``
        (:mod:`ces_env.roads.manoeuvres`, started at ``road.speed_m_s``, sampled at the
        control period, applied as the body loads of
        :func:`ces_env.physics.full_car.manoeuvre_body_loads`); None (default): none.
    manoeuvre_level_m_s2 : float or None
        The manoeuvre's level [m/s^2]: the deceleration of ``braking``, the acceleration
        of ``acceleration`` (each in (0, 15]), the lateral acceleration of ``step_steer``
        (in [-12, 12], non-zero); None: the generator's default.  Not for
        ``double_lane_change`` (its lateral acceleration follows from the speed).
    sensors : FullCarSensorConfig
    reward : RewardConfig
        The quarter car's weights (docs/model.md §9.1 says how each applies here).
    driver_seat_position_m : tuple of 3 float
        The driver's seat point from the body's centre of gravity ``(x, y, h)`` [m] (x
        forward, y left, h up), where the comfort reward's ISO 2631-1 axes are taken:
        (-0.1, 0.37, 0.0) [est: a left-hand-drive sedan's driver half a track's width
        left of the centre line, just behind the centre of gravity]; each in [-5, 5].
    map_cache_dir : str or None
        Cache of the steady valve map.
    """

    fidelity: str = "map"
    control_period_s: float = 5.0e-3
    physics_substep_s: float | None = None
    coupling: str = "partitioned"
    integrator: str | None = None
    episode_duration_s: float = 10.0
    action_mode: str = "normalised"
    initial_current_a: float | None = None
    car: FullCarParams = field(default_factory=FullCarParams)
    damper: DamperParams = field(default_factory=DamperParams)
    valve: ValveParams = field(default_factory=ValveParams)
    road: FullCarRoadConfig = field(default_factory=FullCarRoadConfig)
    manoeuvre: str | None = None
    manoeuvre_level_m_s2: float | None = None
    sensors: FullCarSensorConfig = field(default_factory=FullCarSensorConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    driver_seat_position_m: tuple[float, float, float] = (-0.1, 0.37, 0.0)
    map_cache_dir: str | None = None

    def __post_init__(self) -> None:
        c = "FullCarConfig"
        check_fields(self, {
            "fidelity": Choice(FIDELITIES), "action_mode": Choice(("normalised", "amperes")),
            "coupling": Choice(COUPLINGS), "integrator": Choice((None, "ros2", "ros3")),
            "control_period_s": Real(1e-4, MAX_CONTROL_PERIOD_S),
        })
        dt = self.control_period_s
        check_fields(self, {"physics_substep_s": Real(1e-6, dt, optional=True),
                            "episode_duration_s": Real(dt, 3600.0)})
        if self.coupling == "monolithic" and self.integrator == "ros3":
            raise ValidationError(f"{c}.integrator", self.integrator,
                                  "None or 'ros2' with coupling='monolithic' (its kernels "
                                  "are ROS2's; 'ros3' needs coupling='partitioned')")
        for name, cls in (("car", FullCarParams), ("damper", DamperParams),
                          ("valve", ValveParams), ("road", FullCarRoadConfig),
                          ("sensors", FullCarSensorConfig), ("reward", RewardConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValidationTypeError(f"{c}.{name}", getattr(self, name),
                                          f"must be a {cls.__name__} (or a dict of its fields "
                                          "passed as an override)")
        sub = self.physics_substep_s
        if sub is None:
            dyn = self.fidelity == "dynamic"
            sub = min(self.valve.numerics.max_substep_s if dyn else 1.0e-3, dt)
            where, value = f"{c}.control_period_s", dt
        else:
            where, value = f"{c}.physics_substep_s", sub
        ratio = dt / sub
        if abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValidationError(where, value, (
                f"leaves control_period_s = {dt!r} s not a whole number of physics substeps "
                f"of {sub!r} s; set physics_substep_s to a divisor of the period"))
        periods = self.episode_duration_s / dt
        if abs(periods - round(periods)) > 1e-9 * periods:
            near = [f"{k * dt:.10g} s" for k in (math.floor(periods), math.ceil(periods))
                    if k * dt <= 3600.0]
            raise ValidationError(f"{c}.episode_duration_s", self.episode_duration_s, (
                f"is not a whole number of control periods ({periods:.6g} periods of "
                f"{dt!r} s); the nearest valid durations: " + " and ".join(near)))
        if self.initial_current_a is not None:
            s = self.valve.solenoid
            check_fields(self, {"initial_current_a": Real(s.current_min_a, s.current_max_a)})
        check_fields(self, {"manoeuvre": Choice((*MANOEUVRES, None))})
        if self.manoeuvre_level_m_s2 is not None:
            if self.manoeuvre is None or self.manoeuvre == "double_lane_change":
                raise ValidationError(f"{c}.manoeuvre_level_m_s2", self.manoeuvre_level_m_s2,
                                      f"has no meaning for manoeuvre = {self.manoeuvre!r} "
                                      "(leave it None)")
        seat = tuple(self.driver_seat_position_m) if isinstance(
            self.driver_seat_position_m, list | tuple) else None
        if seat is None or len(seat) != 3:
            raise ValidationError(f"{c}.driver_seat_position_m", self.driver_seat_position_m,
                                  "must be three numbers (x, y, h) [m]")
        object.__setattr__(self, "driver_seat_position_m", tuple(
            check_range(f"{c}.driver_seat_position_m[{k}]", v, -5.0, 5.0, unit="m")
            for k, v in enumerate(seat)))
        if self.map_cache_dir is not None:
            object.__setattr__(self, "map_cache_dir",
                               path_like(f"{c}.map_cache_dir", self.map_cache_dir))
        length = road_length_m(self)
        if length / self.road.dx_m > _roads.MAX_SAMPLES:
            raise ValidationError(f"{c}.episode_duration_s", self.episode_duration_s, (
                f"at road.speed_m_s = {self.road.speed_m_s!r} m/s needs a road of "
                f"{length:.4g} m, more than {_roads.MAX_SAMPLES} samples at road.dx_m = "
                f"{self.road.dx_m!r} m (shorten the episode or raise dx_m)"))
        build_manoeuvre(self)  # a manoeuvre its generator refuses is refused here

    @classmethod
    def from_arguments(cls, config: Any = None, overrides: Mapping[str, Any] | None = None
                       ) -> FullCarConfig:
        """The configuration an environment's ``(config, **overrides)`` arguments give.

        Parameters
        ----------
        config : FullCarConfig or None
            None: the defaults.
        overrides : mapping, optional
            Fields to change, nested ones as dicts (:meth:`replace`).

        Returns
        -------
        FullCarConfig

        Raises
        ------
        ValidationTypeError
            ``config`` is not a FullCarConfig.
        """
        if config is None:
            config = cls()
        elif not isinstance(config, FullCarConfig):
            raise ValidationTypeError("config", config, (
                "must be a FullCarConfig or None; pass settings as keyword overrides "
                "instead (e.g. fidelity='linear', road={'road_class': 'D'})"))
        return config.replace(**overrides) if overrides else config

    def replace(self, **changes: Any) -> FullCarConfig:
        """A copy with fields changed (nested dataclasses by dicts).

        Parameters
        ----------
        **changes
            New field values.

        Returns
        -------
        FullCarConfig

        Raises
        ------
        ValidationError
            An unknown key or a bad value, named by its path.
        """
        return merge_dataclass(self, changes)


def road_length_m(cfg: FullCarConfig) -> float:
    """Road length an episode needs [m]: the rear axle starts on the road's first sample.

    Parameters
    ----------
    cfg : FullCarConfig

    Returns
    -------
    float
        ``L + v T + 5 m`` (wheelbase, speed times duration, a margin), at least 20 m.
    """
    return max(cfg.car.wheelbase_m + cfg.road.speed_m_s * cfg.episode_duration_s + 5.0,
               _MIN_ROAD_M)


def build_two_track_road(road: FullCarRoadConfig, car: FullCarParams, length_m: float,
                         rng: np.random.Generator) -> _roads.TwoTrackRoad:
    """The two-track road of one episode (random tracks drawn from ``rng``).

    Parameters
    ----------
    road : FullCarRoadConfig
    car : FullCarParams
        Its front track is the default track width of the coherence.
    length_m : float
        Length needed [m]; a random road is at least 100 m (the ISO band's longest
        wavelength).
    rng : numpy.random.Generator

    Returns
    -------
    TwoTrackRoad
    """
    total = max(length_m, _MIN_ROAD_M)
    track = car.track_front_m if road.track_width_m is None else road.track_width_m

    def random_road(n_m: float) -> _roads.TwoTrackRoad:
        gd = road.gd_n0_m3
        return _roads.iso8608_two_track(None if gd else road.road_class, gd_n0_m3=gd,
                                        waviness=road.waviness, length_m=max(n_m, 100.0),
                                        track_width_m=track, dx_m=road.dx_m,
                                        fade_in_m=road.fade_in_m, rng=rng)

    if road.kind == "iso8608":
        return random_road(total)
    if road.kind == "flat":
        n = int(math.ceil(total / road.dx_m)) + 1
        flat = _roads.RoadProfile("flat", 0.0, road.dx_m, np.zeros(n))
        return _roads.TwoTrackRoad("flat", flat, flat)
    h, length = road.event_height_m, road.event_length_m
    if road.event_kind == "bump":
        event = _roads.cosine_bump(h, length, total_length_m=total, dx_m=road.dx_m)
    elif road.event_kind == "pothole":
        event = _roads.pothole(abs(h), length, total_length_m=total, dx_m=road.dx_m)
    else:
        event = _roads.step(h, length, total_length_m=total, dx_m=road.dx_m)
    base = random_road(event.end_m) if road.event_base == "iso8608" else None
    return _roads.two_track_event(event, road.event_side, base=base)


def build_manoeuvre(cfg: FullCarConfig) -> _roads.InertialInput | None:
    """The configured manoeuvre sampled at the control period (None: none).

    Parameters
    ----------
    cfg : FullCarConfig

    Returns
    -------
    InertialInput or None

    Raises
    ------
    ValidationError
        The generator refuses the level or the speed (its message, under the field).
    """
    m = cfg.manoeuvre
    if m is None:
        return None
    kw: dict[str, Any] = {"speed_m_s": cfg.road.speed_m_s, "dt_s": cfg.control_period_s}
    level = cfg.manoeuvre_level_m_s2
    if level is not None:
        kw[{"braking": "decel_m_s2", "acceleration": "accel_m_s2",
            "step_steer": "lateral_m_s2"}[m]] = level
    make = {"braking": _roads.braking, "acceleration": _roads.acceleration,
            "step_steer": _roads.step_steer,
            "double_lane_change": _roads.double_lane_change}[m]
    try:
        return make(**kw)
    except ValueError as exc:
        where = ("FullCarConfig.manoeuvre_level_m_s2" if level is not None
                 else "FullCarConfig.road.speed_m_s")
        raise ValidationError(where, level if level is not None else cfg.road.speed_m_s,
                              f"is refused by the {m} manoeuvre: {exc}") from None
