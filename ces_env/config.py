"""Typed configuration of the environment: roads, sensors, reward and episode.

Every setting is a field of a frozen dataclass with its unit in the name; nested
overrides are dicts merged by :func:`ces_env._validation.merge_dataclass`, which raises on
unknown keys.  Mutable defaults are built per instance (``default_factory``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from . import roads as _roads
from ._validation import finite, in_range, merge_dataclass, non_negative, positive
from .car import CAR_PRESETS, QuarterCarParams
from .damper import FIDELITIES, DamperParams
from .randomization import parse_distribution, resolve
from .valve import ValveParams

ROAD_KINDS = ("iso8608", "bump", "pothole", "step", "sine", "chirp", "flat", "csv")


def _choice(name: str, value: Any, allowed: tuple) -> Any:
    if value not in allowed:
        raise ValueError(f"{name} = {value!r} is not one of {allowed}")
    return value


@dataclass(frozen=True)
class RoadConfig:
    """The road an episode is driven on (physics.md §5; :mod:`ces_env.roads`).

    Attributes
    ----------
    kind : str
        ``iso8608`` (random, a new realisation per seeded reset), ``bump``, ``pothole``,
        ``step``, ``sine``, ``chirp``, ``flat`` or ``csv`` (a measured profile).
    road_class : str
        ISO 8608 class A-H by the geometric-mean Gd(n0) convention (physics.md §5).
    gd_n0_m3 : float or None
        Custom Gd(n0) [m^3]; overrides ``road_class`` when given.
    waviness : float
        ISO 8608 waviness w (2 = the standard's).
    speed_m_s : float
        Constant forward speed [m/s], in [0.5, 60].
    dx_m : float
        Distance grid of the generated profile [m] (1 cm default, see roads).
    fade_in_m : float
        Random roads fade in over this distance so the car starts in equilibrium [m].
    event_height_m, event_length_m : float
        Height (bump, step; depth for a pothole) and length of a discrete event [m].
    sine_amplitude_m, sine_wavelength_m : float
        Sine road amplitude and wavelength [m] (temporal frequency = speed / wavelength).
    chirp_wavelength_start_m, chirp_wavelength_end_m : float
        Logarithmic chirp wavelengths [m].
    csv_path : str or None
        File with header ``distance_m,height_m`` for ``kind="csv"``.
    """

    kind: str = "iso8608"
    road_class: str = "C"
    gd_n0_m3: float | None = None
    waviness: float = _roads.DEFAULT_WAVINESS
    speed_m_s: float = 20.0
    dx_m: float = _roads.DEFAULT_DX_M
    fade_in_m: float = 5.0
    event_height_m: float = 0.05
    event_length_m: float = 0.5
    sine_amplitude_m: float = 0.01
    sine_wavelength_m: float = 10.0
    chirp_wavelength_start_m: float = 20.0
    chirp_wavelength_end_m: float = 0.5
    csv_path: str | None = None

    def __post_init__(self) -> None:
        _choice("RoadConfig.kind", self.kind, ROAD_KINDS)
        _choice("RoadConfig.road_class", self.road_class, _roads.ISO8608_CLASSES)
        if self.gd_n0_m3 is not None:
            positive("RoadConfig.gd_n0_m3", self.gd_n0_m3)
        in_range("RoadConfig.waviness", self.waviness, 0.5, 4.0)
        in_range("RoadConfig.speed_m_s", self.speed_m_s, 0.5, 60.0)
        in_range("RoadConfig.dx_m", self.dx_m, 1e-3, 0.5)
        non_negative("RoadConfig.fade_in_m", self.fade_in_m)
        in_range("RoadConfig.event_height_m", self.event_height_m, -0.3, 0.3)
        in_range("RoadConfig.event_length_m", self.event_length_m, 0.05, 20.0)
        in_range("RoadConfig.sine_amplitude_m", self.sine_amplitude_m, 0.0, 0.2)
        in_range("RoadConfig.sine_wavelength_m", self.sine_wavelength_m, 0.1, 1000.0)
        in_range("RoadConfig.chirp_wavelength_start_m", self.chirp_wavelength_start_m,
                  0.1, 1000.0)
        in_range("RoadConfig.chirp_wavelength_end_m", self.chirp_wavelength_end_m, 0.05,
                  1000.0)
        if self.kind == "csv" and not self.csv_path:
            raise ValueError("RoadConfig.csv_path is required when kind = 'csv'")


#: Sensors an observation can hold: (unit, measurement range) [est: automotive MEMS
#: accelerometers, +-5 g body / +-50 g wheel; deflection sensors span the full stroke].
#: A reading beyond its range saturates there (documented sensor clipping).
SENSORS: dict[str, tuple[str, float, float]] = {
    "body_acceleration": ("m/s^2", -50.0, 50.0),
    "wheel_acceleration": ("m/s^2", -500.0, 500.0),
    "deflection": ("m", -0.25, 0.25),
    "deflection_rate_estimate": ("m/s", -5.0, 5.0),
    "deflection_rate": ("m/s", -5.0, 5.0),
    "current": ("A", 0.0, 2.0),
    "body_velocity": ("m/s", -5.0, 5.0),
    "wheel_velocity": ("m/s", -10.0, 10.0),
    "tyre_force_dynamic": ("N", -5.0e4, 5.0e4),
    "road_height": ("m", -1.0, 1.0),
}
#: What a production CES car measures (physics.md §7): body and wheel accelerometers,
#: a ride-height (deflection) sensor, its differentiated rate, the delivered current.
PRODUCTION_SENSORS = ("body_acceleration", "wheel_acceleration", "deflection",
                      "deflection_rate_estimate", "current")


@dataclass(frozen=True)
class SensorConfig:
    """What the observation holds and how real the sensors are.

    Attributes
    ----------
    names : tuple of str
        Sensors, in order (keys of :data:`SENSORS`); default :data:`PRODUCTION_SENSORS`.
    noise_std : dict
        White Gaussian noise per sensor, in the sensor's unit (default none).
    bias : dict
        Constant offset per sensor, in the sensor's unit (default none).
    delay_steps : int
        Transport delay of every sensor, in control periods (0 = none).
    quantisation : dict
        Quantisation step per sensor, in its unit (default none).
    rate_cutoff_hz : float
        Cut-off of the first-order filter on the differentiated deflection that gives
        ``deflection_rate_estimate``, 30 Hz [est: above wheel hop, below noise].
    preview_distances_m : tuple of float
        Road heights ahead of the wheel added to the observation, relative to the height
        under the wheel [m] (e.g. a camera or a map; default none).
    """

    names: tuple[str, ...] = PRODUCTION_SENSORS
    noise_std: dict[str, float] = field(default_factory=dict)
    bias: dict[str, float] = field(default_factory=dict)
    delay_steps: int = 0
    quantisation: dict[str, float] = field(default_factory=dict)
    rate_cutoff_hz: float = 30.0
    preview_distances_m: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        names = tuple(self.names)
        if not names and not self.preview_distances_m:
            raise ValueError("SensorConfig.names is empty: the observation would be empty")
        for n in names:
            _choice("SensorConfig.names item", n, tuple(SENSORS))
        if len(set(names)) != len(names):
            raise ValueError(f"SensorConfig.names has duplicates: {names}")
        object.__setattr__(self, "names", names)
        for attr, lo in (("noise_std", 0.0), ("quantisation", 0.0), ("bias", -math.inf)):
            d = dict(getattr(self, attr))
            for k, v in d.items():
                if k not in names:
                    raise ValueError(
                        f"SensorConfig.{attr} names sensor {k!r}, which is not in names "
                        f"{names}")
                x = finite(f"SensorConfig.{attr}[{k!r}]", v)
                if x < lo:
                    raise ValueError(f"SensorConfig.{attr}[{k!r}] = {x} must be >= {lo}")
            object.__setattr__(self, attr, d)
        if not (isinstance(self.delay_steps, int) and 0 <= self.delay_steps <= 1000):
            raise ValueError(
                f"SensorConfig.delay_steps = {self.delay_steps!r} must be an int in [0, 1000]")
        in_range("SensorConfig.rate_cutoff_hz", self.rate_cutoff_hz, 0.1, 1000.0)
        prev = tuple(float(d) for d in self.preview_distances_m)
        for d in prev:
            in_range("SensorConfig.preview_distances_m item", d, 0.0, 100.0)
        object.__setattr__(self, "preview_distances_m", prev)


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward terms; reward = -(sum of weighted, normalised costs).

    Each term is reported on its own in ``info["rewards"]`` (already weighted, <= 0).

    Attributes
    ----------
    comfort_weight : float
        On ``(a_w / comfort_ref)^2``, a_w the ISO 2631-1 Wk-weighted body acceleration,
        filtered online (:class:`ces_env.metrics.WeightingFilter`).
    comfort_ref_m_s2 : float
        1.0 m/s^2 [std: ISO 2631-1 Annex C, "fairly uncomfortable" to "uncomfortable"].
    road_holding_weight : float
        On ``(F_dyn / F_static)^2``, the dynamic tyre force over the static load.
    travel_weight : float
        On ``(deflection / bump_clearance)^2`` each step, the deflection measured from
        the static ride height (extension positive) and ``DamperParams.bump_clearance_m``
        normalising both directions.  Not the dynamic travel about the episode's mean
        (``travel_dynamic_rms_m`` of the report): the end stops are fixed relative to the
        static ride height, so the working space left at a step is measured from there,
        a step cannot know the episode's mean, and a law that packs the car down (a
        negative ``ride_height_change_m``) is penalised for the travel it loses.
    end_stop_weight : float
        Per control period with a bump or rebound stop in contact.
    effort_weight : float
        On the solenoid electrical power over its maximum, ``(i / i_max)^2``.
    per_second : bool
        False (default, v0): each term is charged per control period, so an episode's
        return grows as ``1 / control_period_s`` (-10 679 per default episode at 1 ms,
        -1 083 at 10 ms).  True: each term is multiplied by the control period [s], so
        the return is the time integral of the cost rate [1/s x s] and the weights are
        per second (``end_stop_weight`` per second in contact); the return of a policy
        is then the same at any control period.  The RL task presets
        (:mod:`ces_env.presets`) use it.
    """

    comfort_weight: float = 1.0
    comfort_ref_m_s2: float = 1.0
    road_holding_weight: float = 1.0
    travel_weight: float = 0.1
    end_stop_weight: float = 1.0
    effort_weight: float = 0.01
    per_second: bool = False

    def __post_init__(self) -> None:
        for name in ("comfort_weight", "road_holding_weight", "travel_weight",
                     "end_stop_weight", "effort_weight"):
            in_range(f"RewardConfig.{name}", getattr(self, name), 0.0, 1.0e6)
        positive("RewardConfig.comfort_ref_m_s2", self.comfort_ref_m_s2)
        if not isinstance(self.per_second, bool):
            raise ValueError(f"RewardConfig.per_second = {self.per_second!r} must be a bool")


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an environment (see the env class docstring).

    Attributes
    ----------
    fidelity : {"dynamic", "map", "linear"}
        Valve representation (:mod:`ces_env.system`).
    control_period_s : float
        Period the action is held for [s]: 1 ms default (a production ECU rate); 2-10 ms
        is common for RL.  In [1e-4, 0.1].
    physics_substep_s : float or None
        Largest integrator substep [s]; the control period must be a multiple.  None:
        0.5 ms (dynamic) or the control period up to 1 ms (map, linear).
    episode_duration_s : float
        Episode length [s]; the episode is truncated after it.
    action_mode : {"normalised", "amperes"}
        ``normalised``: Box(-1, 1) mapped linearly onto [i_min, i_max]; ``amperes``:
        Box(i_min, i_max) in A.  Out-of-range actions are clipped; NaN/inf raise.
    initial_current_a : float or None
        Current at reset [A]; None: the middle of the range.
    car : QuarterCarParams or str
        Parameters or a preset name of :data:`ces_env.car.CAR_PRESETS`.
    damper, valve : DamperParams, ValveParams
    road, sensors, reward : RoadConfig, SensorConfig, RewardConfig
    map_cache_dir : str or None
        Cache of the steady valve map (``$CES_ENV_CACHE`` or ``~/.cache/ces_env``).
    randomize : dict
        Domain randomisation: ``{dotted path: (kind, a, b)}`` drawn for each car at each
        reset from its seeded RNG, e.g. ``{"car.sprung_mass_kg": ("uniform", 350, 450),
        "valve.oil.kinematic_viscosity_m2_s": ("scale", 0.7, 1.5)}``
        (:mod:`ces_env.randomization`; which fields a fidelity allows:
        :meth:`ces_env.system.QuarterCarSystem.set_car_params`).  Empty: every car is
        the nominal one.
    """

    fidelity: str = "dynamic"
    control_period_s: float = 1.0e-3
    physics_substep_s: float | None = None
    episode_duration_s: float = 10.0
    action_mode: str = "normalised"
    initial_current_a: float | None = None
    car: QuarterCarParams | str = "benchmark"
    damper: DamperParams = field(default_factory=DamperParams)
    valve: ValveParams = field(default_factory=ValveParams)
    road: RoadConfig = field(default_factory=RoadConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    map_cache_dir: str | None = None
    randomize: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _choice("EnvConfig.fidelity", self.fidelity, FIDELITIES)
        in_range("EnvConfig.control_period_s", self.control_period_s, 1e-4, 0.1)
        if self.physics_substep_s is not None:
            in_range("EnvConfig.physics_substep_s", self.physics_substep_s, 1e-6,
                      self.control_period_s)
        in_range("EnvConfig.episode_duration_s", self.episode_duration_s,
                  self.control_period_s, 3600.0)
        _choice("EnvConfig.action_mode", self.action_mode, ("normalised", "amperes"))
        if isinstance(self.car, str):
            if self.car not in CAR_PRESETS:
                raise ValueError(
                    f"EnvConfig.car = {self.car!r} is not a preset; known: {sorted(CAR_PRESETS)}")
        elif not isinstance(self.car, QuarterCarParams):
            raise ValueError("EnvConfig.car must be a preset name or QuarterCarParams")
        for name, cls in (("damper", DamperParams), ("valve", ValveParams),
                          ("road", RoadConfig), ("sensors", SensorConfig),
                          ("reward", RewardConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"EnvConfig.{name} must be a {cls.__name__} (or a dict "
                                 "of its fields passed as an override)")
        if not isinstance(self.randomize, dict):
            raise ValueError(f"EnvConfig.randomize must be a dict {{path: (kind, a, b)}}, got "
                             f"{self.randomize!r}")
        roots = {"car": self.car_params, "damper": self.damper, "valve": self.valve}
        for path, spec in self.randomize.items():
            resolve(roots, str(path))
            parse_distribution(str(path), spec)
        if self.initial_current_a is not None:
            s = self.valve.solenoid
            in_range("EnvConfig.initial_current_a", self.initial_current_a,
                      s.current_min_a, s.current_max_a)

    @property
    def car_params(self) -> QuarterCarParams:
        """The car, a preset resolved."""
        return CAR_PRESETS[self.car] if isinstance(self.car, str) else self.car

    def replace(self, **changes: Any) -> EnvConfig:
        """A copy with fields changed; nested ones by dicts; unknown keys raise."""
        return merge_dataclass(self, changes)
