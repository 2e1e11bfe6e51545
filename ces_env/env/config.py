"""Typed configuration of the environment: roads, sensors, reward and episode.

Every setting is a field of a frozen dataclass with its unit in the name; nested
overrides are dicts merged by :func:`ces_env.common.validation.merge_dataclass`, which raises on
unknown keys.  Mutable defaults are built per instance (``default_factory``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ces_env import roads as _roads
from ces_env.common.validation import (
    Bool,
    Choice,
    Int,
    Real,
    ValidationError,
    ValidationTypeError,
    check_fields,
    check_range,
    choice,
    mapping,
    merge_dataclass,
    path_like,
    real_sequence,
    text,
    text_sequence,
)
from ces_env.env.randomization import parse_distribution, resolve
from ces_env.physics.car import CAR_PRESETS, QuarterCarParams
from ces_env.physics.damper import FIDELITIES, DamperParams
from ces_env.physics.thermal import TEMPERATURE_RANGE_C, ThermalParams
from ces_env.physics.valve import ValveParams

ROAD_KINDS = ("iso8608", "bump", "pothole", "step", "sine", "chirp", "flat", "csv")
#: Largest control period [s]: the online ISO 2631-1 Wk filter of the comfort reward is
#: a digital design that needs a sampling rate of at least 50 Hz
#: (:class:`ces_env.metrics.WeightingFilter`).
MAX_CONTROL_PERIOD_S = 0.02
#: Smallest comfort reference [m/s^2]: ``(a_w / comfort_ref)^2`` with a reference below
#: 0.01 m/s^2 (30 times below ISO 2631-1's "not uncomfortable" 0.315 m/s^2) would weigh
#: the comfort term by more than 1e4 and overflow to inf at 1e-300.
MIN_COMFORT_REF_M_S2 = 0.01
#: Shortest road an episode drives on [m] (:func:`ces_env.env.batch.build_road`), and where a
#: bump, pothole or step starts on it (:data:`ces_env.roads.DEFAULT_LEAD_IN_M`).
_MIN_ROAD_M = 20.0


@dataclass(frozen=True)
class RoadConfig:
    """The road an episode is driven on (docs/model.md §5; :mod:`ces_env.roads`).

    Attributes
    ----------
    kind : str
        ``iso8608`` (random, a new realisation per seeded reset), ``bump``, ``pothole``,
        ``step``, ``sine``, ``chirp``, ``flat`` or ``csv`` (a measured profile).
    road_class : str
        ISO 8608 class A-H by the geometric-mean Gd(n0) convention (docs/model.md §5).
    gd_n0_m3 : float or None
        Custom Gd(n0) [m^3], in (0, 1]; overrides ``road_class`` when given.
    waviness : float
        ISO 8608 waviness w (2 = the standard's), in [0.5, 4].
    speed_m_s : float
        Constant forward speed [m/s], in [0.5, 60].
    dx_m : float
        Distance grid of the generated profile [m] (1 cm default, see roads), in
        [1e-3, 0.5]; at most 0.177 m for ISO 8608 roads (the band's 2.83 cycles/m) and a
        quarter of the shortest wavelength for a chirp.
    fade_in_m : float
        Random roads fade in over this distance so the car starts in equilibrium [m], in
        [0, 100].
    event_height_m, event_length_m : float
        Height (bump, step; depth for a pothole) and length of a discrete event [m]:
        height in [-0.3, 0.3] (> 0 for a bump, non-zero for a pothole or step), length
        in [0.05, 10] and at least ``dx_m`` (the event starts 10 m into a road of at least
        20 m).
    sine_amplitude_m, sine_wavelength_m : float
        Sine road amplitude and wavelength [m] (temporal frequency = speed / wavelength):
        amplitude in [0, 0.2] (> 0 for a sine or chirp), wavelength in [0.1, 1000] and at
        least 4 ``dx_m``.
    chirp_wavelength_start_m, chirp_wavelength_end_m : float
        Logarithmic chirp wavelengths [m], in [0.1, 1000] and [0.05, 1000], different.
    csv_path : str, path or None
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
        c = "RoadConfig"
        check_fields(self, {
            "kind": Choice(ROAD_KINDS), "road_class": Choice(_roads.ISO8608_CLASSES),
            "gd_n0_m3": Real(0.0, 1.0, lo_open=True, optional=True),
            "waviness": Real(0.5, 4.0), "speed_m_s": Real(0.5, 60.0),
            "dx_m": Real(1e-3, 0.5), "fade_in_m": Real(0.0, 100.0),
            "event_height_m": Real(-0.3, 0.3),
            "event_length_m": Real(0.05, _MIN_ROAD_M - _roads.DEFAULT_LEAD_IN_M),
            "sine_amplitude_m": Real(0.0, 0.2), "sine_wavelength_m": Real(0.1, 1000.0),
            "chirp_wavelength_start_m": Real(0.1, 1000.0),
            "chirp_wavelength_end_m": Real(0.05, 1000.0),
        })
        if self.csv_path is not None:
            object.__setattr__(self, "csv_path", path_like(f"{c}.csv_path", self.csv_path))
        k = self.kind
        if k == "csv" and not self.csv_path:
            raise ValidationError(f"{c}.csv_path", self.csv_path,
                                  "is required when kind = 'csv'")
        if k == "csv" and not os.path.isfile(self.csv_path):
            raise ValidationError(f"{c}.csv_path", self.csv_path,
                                  "is not a file (kind = 'csv' reads the road from it)")
        # what the road generators of ces_env.roads require, checked here rather than at
        # the first reset
        nyquist_dx = 0.5 / _roads.ISO8608_BAND_CYCLES_PER_M[1]
        if k == "iso8608" and self.dx_m > nyquist_dx:
            raise ValidationError(f"{c}.dx_m", self.dx_m, (
                f"is too coarse for an ISO 8608 road: the band reaches "
                f"{_roads.ISO8608_BAND_CYCLES_PER_M[1]} cycles/m, so dx_m <= {nyquist_dx:.4g} m"))
        if k == "bump" and self.event_height_m <= 0.0:
            raise ValidationError(f"{c}.event_height_m", self.event_height_m,
                                  "must be > 0 m for a bump (a pothole is kind 'pothole')")
        if k in ("pothole", "step") and self.event_height_m == 0.0:
            raise ValidationError(f"{c}.event_height_m", self.event_height_m,
                                  f"must be non-zero for kind {k!r} [m]")
        if k in ("bump", "pothole", "step") and self.event_length_m < self.dx_m:
            raise ValidationError(f"{c}.event_length_m", self.event_length_m,
                                  f"is shorter than dx_m = {self.dx_m!r} m: the road grid "
                                  "cannot resolve the event")
        if k == "sine" and self.dx_m > 0.25 * self.sine_wavelength_m:
            raise ValidationError(f"{c}.dx_m", self.dx_m, (
                f"does not resolve sine_wavelength_m = {self.sine_wavelength_m!r} m: allowed "
                f"dx_m <= {0.25 * self.sine_wavelength_m!r} m (4 samples per wavelength)"))
        if k in ("sine", "chirp") and self.sine_amplitude_m <= 0.0:
            raise ValidationError(f"{c}.sine_amplitude_m", self.sine_amplitude_m,
                                  f"must be > 0 m for kind {k!r}")
        if k == "chirp":
            la, lb = self.chirp_wavelength_start_m, self.chirp_wavelength_end_m
            if la == lb:
                raise ValidationError(f"{c}.chirp_wavelength_end_m", lb,
                                      "must differ from chirp_wavelength_start_m (use kind "
                                      "'sine' for one wavelength)")
            if self.dx_m > 0.25 * min(la, lb):
                raise ValidationError(f"{c}.dx_m", self.dx_m, (
                    f"does not resolve the shortest chirp wavelength {min(la, lb)!r} m: "
                    f"allowed dx_m <= {0.25 * min(la, lb)!r} m (4 samples per wavelength)"))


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
#: What a production CES car measures (docs/model.md §11): body and wheel accelerometers,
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
        White Gaussian noise per sensor, in the sensor's unit (default none), in
        [0, range width] (the width of the sensor's range in :data:`SENSORS`).
    bias : dict
        Constant offset per sensor, in the sensor's unit (default none), within +- the
        range width.
    delay_steps : int
        Transport delay of every sensor, in control periods (0 = none), in [0, 1000].
    quantisation : dict
        Quantisation step per sensor, in its unit (default none), in [0, range width].
    rate_cutoff_hz : float
        Cut-off of the first-order filter on the differentiated deflection that gives
        ``deflection_rate_estimate``, 30 Hz [est: above wheel hop, below noise], in
        [0.1, 1000].
    preview_distances_m : tuple of float
        Road heights ahead of the wheel added to the observation, relative to the height
        under the wheel [m] (e.g. a camera or a map; default none), each in [0, 100].
        Observation entries ``preview_<d>m`` after the sensors; distance 0 reads 0.
    preview_noise_std_m : float
        White Gaussian noise of every preview reading [m], independent between
        distances and steps (a height scanner's per-point error; default 0), in [0, 1].

    ``names`` and ``preview_distances_m`` are sequences (a single string or number is
    refused); the three per-sensor settings are mappings ``{sensor name: value}``.
    """

    names: tuple[str, ...] = PRODUCTION_SENSORS
    noise_std: dict[str, float] = field(default_factory=dict)
    bias: dict[str, float] = field(default_factory=dict)
    delay_steps: int = 0
    quantisation: dict[str, float] = field(default_factory=dict)
    rate_cutoff_hz: float = 30.0
    preview_distances_m: tuple[float, ...] = ()
    preview_noise_std_m: float = 0.0

    def __post_init__(self) -> None:
        c = "SensorConfig"
        names = text_sequence(f"{c}.names", self.names, tuple(SENSORS))
        prev = real_sequence(f"{c}.preview_distances_m", self.preview_distances_m, 0.0,
                             100.0, max_len=1000)
        if not names and not prev:
            raise ValidationError(f"{c}.names", self.names,
                                  "is empty and there is no preview: the observation would "
                                  "be empty")
        if len(set(names)) != len(names):
            raise ValidationError(f"{c}.names", self.names, "has duplicates")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "preview_distances_m", prev)
        # per-sensor settings in the sensor's unit, bounded by its measurement range
        for attr, signed in (("noise_std", False), ("quantisation", False), ("bias", True)):
            d = mapping(f"{c}.{attr}", getattr(self, attr), "sensor name: value")
            out = {}
            for k, v in d.items():
                where = f"{c}.{attr}[{k!r}]"
                if not isinstance(k, str) or k not in names:
                    raise ValidationError(where, v, f"names a sensor that is not in names "
                                          f"{names}")
                unit, lo, hi = SENSORS[k]
                span = hi - lo
                out[k] = check_range(where, v, -span if signed else 0.0, span, unit=unit)
            object.__setattr__(self, attr, out)
        check_fields(self, {"delay_steps": Int(0, 1000),
                            "rate_cutoff_hz": Real(0.1, 1000.0),
                            "preview_noise_std_m": Real(0.0, 1.0)})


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
        1.0 m/s^2 [std: ISO 2631-1 Annex C, "fairly uncomfortable" to "uncomfortable"],
        in [0.01, 100] (:data:`MIN_COMFORT_REF_M_S2`: a smaller reference would weigh the
        comfort term by more than 1e4).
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

        Each weight is a real number in [0, 1e6].
    per_second : bool
        False (default, v0): each term is charged per control period, so an episode's
        return grows as ``1 / control_period_s`` (-10 679 per default episode at 1 ms,
        -1 083 at 10 ms).  True: each term is multiplied by the control period [s], so
        the return is the time integral of the cost rate [1/s x s] and the weights are
        per second (``end_stop_weight`` per second in contact); the return of a policy
        is then the same at any control period.  The RL task presets
        (:mod:`ces_env.env.presets`) use it.
    """

    comfort_weight: float = 1.0
    comfort_ref_m_s2: float = 1.0
    road_holding_weight: float = 1.0
    travel_weight: float = 0.1
    end_stop_weight: float = 1.0
    effort_weight: float = 0.01
    per_second: bool = False

    def __post_init__(self) -> None:
        weight = Real(0.0, 1.0e6)
        check_fields(self, {
            "comfort_weight": weight, "road_holding_weight": weight,
            "travel_weight": weight, "end_stop_weight": weight, "effort_weight": weight,
            "comfort_ref_m_s2": Real(MIN_COMFORT_REF_M_S2, 100.0),
            "per_second": Bool(),
        })


#: ``EnvConfig.info_mode`` values.
INFO_MODES = ("full", "minimal")
#: The keys of a step's ``info`` with ``EnvConfig(info_mode="minimal")``, a subset of the
#: full ``info``: the weighted body acceleration and the dynamic tyre force (the training
#: wrappers' road-relative reward, ``training/envs.py``, and the reference returns), the
#: deflection (the reference returns' travel term), the end-stop flags and the failure
#: (the harness), the reward terms and the time.
MINIMAL_INFO_KEYS = ("weighted_body_acceleration_m_s2", "tyre_force_dynamic_n",
                     "deflection_m", "bump_stop", "rebound_stop", "time_s", "rewards",
                     "failure")


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an environment (see the env class docstring).

    Attributes
    ----------
    fidelity : {"dynamic", "map", "linear"}
        Valve representation (:mod:`ces_env.physics.system`).
    control_period_s : float
        Period the action is held for [s]: 1 ms default (a production ECU rate); 2-10 ms
        is common for RL.  In [1e-4, 0.02] (:data:`MAX_CONTROL_PERIOD_S`: the online Wk
        comfort filter needs at least 50 Hz).
    physics_substep_s : float or None
        Largest integrator substep [s], in [1e-6, control_period_s]; the control period
        must be an integer multiple of it.  None: the valve's
        ``Numerics.max_substep_s`` (1 ms) for ``dynamic``, 1 ms for ``map`` and
        ``linear``, each capped at the control period.
    integrator : {None, "ros2", "ros3"}
        The physics' integrator (``SystemNumerics.method``, docs/model.md §12): None
        (default) ROS2 for every fidelity, the behaviour of this id; ``"ros3"`` the
        third-order ROS34PW2, which takes about one substep a period with ``map`` and
        ``linear`` where ROS2 takes four, at 0.5-0.6x the cost and more accurately
        (docs/speed.md): the recommended choice for training on ``map``.
    episode_duration_s : float
        Episode length [s], in [control_period_s, 3600], a whole number of control
        periods (to 1e-9 relative; any other is refused with the nearest valid
        durations, never rounded); the episode is truncated after it.
    action_mode : {"normalised", "amperes"}
        ``normalised``: Box(-1, 1) mapped linearly onto [i_min, i_max]; ``amperes``:
        Box(i_min, i_max) in A.  Out-of-range actions are clipped; NaN/inf raise.
    initial_current_a : float or None
        Current at reset [A], inside the solenoid's range; None: the middle of the range.
    car : QuarterCarParams or str
        Parameters or a preset name of :data:`ces_env.physics.car.CAR_PRESETS`; an override dict
        (``car={"sprung_mass_kg": 300.0}``) merges into the preset.
    damper, valve : DamperParams, ValveParams
    road, sensors, reward : RoadConfig, SensorConfig, RewardConfig
    map_cache_dir : str or None
        Cache of the steady valve map (``$CES_ENV_CACHE`` or ``~/.cache/ces_env``).
    randomize : dict
        Domain randomisation: ``{dotted path: (kind, a, b)}`` drawn for each car at each
        reset from its seeded RNG, e.g. ``{"car.sprung_mass_kg": ("uniform", 350, 450),
        "valve.oil.kinematic_viscosity_m2_s": ("scale", 0.7, 1.5)}``
        (:mod:`ces_env.env.randomization`; which fields a fidelity allows:
        :meth:`ces_env.physics.system.QuarterCarSystem.set_car_params`).  Empty: every car is
        the nominal one.
    damper_temperature_c : float or None
        Damper (oil and gas) temperature at every reset [degC], in [-40, 150]: the oil's
        viscosity (Walther / ASTM D341) and density, the laminar leak and check-valve
        knee, the pilot's laminar gap flow and the gas pressure follow it (docs/model.md
        §15).  None (default): no temperature modelled, every parameter at its 40 degC
        reference (bit for bit the environment without this option).  With ``map`` and
        ``linear`` the steady map is built at this temperature (cached per temperature:
        a new temperature costs one map build).
    thermal_model : bool
        Let the damper temperature evolve with the heat it dissipates (docs/model.md
        §15.4; ``info["damper_temperature_c"]``), from ``damper_temperature_c`` (None: 40
        degC).  ``dynamic`` only (refused with ``map`` and ``linear``, whose steady map is
        made at one temperature).  Default False: no measured thermal data of this damper
        validate the lumped model.
    thermal : ThermalParams
        The lumped thermal model (:class:`ces_env.physics.thermal.ThermalParams`: heat
        capacity, heat transfer, ambient temperature, oil volume); read only when a
        temperature is modelled.
    info_mode : {"full", "minimal"}
        What the single environment's ``step`` returns as ``info``: ``"full"`` (default),
        every entry of the env class docstring (49 for ``dynamic``); ``"minimal"``, only
        :data:`MINIMAL_INFO_KEYS` (what the training wrappers, the reference returns and
        the harness read), for training, where building the full dict costs a large part
        of a step (docs/speed.md).  The trajectory and the reward are the same either way.
        ``reset`` returns the full ``info``.  Refused with a ``render_mode`` (the
        renderer's traces read the full ``info``).  The batched environments' ``info``
        arrays are not affected.
    """

    fidelity: str = "dynamic"
    control_period_s: float = 1.0e-3
    physics_substep_s: float | None = None
    integrator: str | None = None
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
    damper_temperature_c: float | None = None
    thermal_model: bool = False
    thermal: ThermalParams = field(default_factory=ThermalParams)
    info_mode: str = "full"

    def __post_init__(self) -> None:
        c = "EnvConfig"
        check_fields(self, {
            "fidelity": Choice(FIDELITIES), "action_mode": Choice(("normalised", "amperes")),
            "control_period_s": Real(1e-4, MAX_CONTROL_PERIOD_S),
            "info_mode": Choice(INFO_MODES), "integrator": Choice((None, "ros2", "ros3")),
        })
        dt = self.control_period_s
        check_fields(self, {"physics_substep_s": Real(1e-6, dt, optional=True),
                            "episode_duration_s": Real(dt, 3600.0)})
        if isinstance(self.car, str):
            choice(f"{c}.car", self.car, tuple(sorted(CAR_PRESETS)))
        elif not isinstance(self.car, QuarterCarParams):
            raise ValidationTypeError(f"{c}.car", self.car,
                                      "must be a preset name, a QuarterCarParams or a dict of "
                                      "its fields passed as an override")
        for name, cls in (("damper", DamperParams), ("valve", ValveParams),
                          ("road", RoadConfig), ("sensors", SensorConfig),
                          ("reward", RewardConfig), ("thermal", ThermalParams)):
            if not isinstance(getattr(self, name), cls):
                raise ValidationTypeError(f"{c}.{name}", getattr(self, name),
                                          f"must be a {cls.__name__} (or a dict of its fields "
                                          "passed as an override)")
        # the integrator's substep must divide the period (ces_env.physics.system.QuarterCarSystem)
        sub = self.physics_substep_s
        if sub is not None:
            ratio = dt / sub
            if abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise ValidationError(f"{c}.physics_substep_s", sub, (
                    f"must divide control_period_s = {dt!r} s into a whole number of "
                    "substeps"))
        else:
            dyn = self.fidelity == "dynamic"
            sub = min(self.valve.numerics.max_substep_s if dyn else 1.0e-3, dt)
            src = (f"{c}.valve.numerics.max_substep_s" if dyn and sub < dt else
                   "1 ms, the default of map and linear")
            ratio = dt / sub
            if abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise ValidationError(f"{c}.control_period_s", dt, (
                    f"is not a whole number of the default physics substep {sub!r} s "
                    f"({src}); set physics_substep_s to a divisor of the period"))
        # an episode is a whole number of control periods: never rounded silently
        dur = self.episode_duration_s
        periods = dur / dt
        if abs(periods - round(periods)) > 1e-9 * periods:
            near = [f"{k * dt:.10g} s" for k in (math.floor(periods), math.ceil(periods))
                    if k * dt <= 3600.0]
            raise ValidationError(f"{c}.episode_duration_s", dur, (
                f"is not a whole number of control periods ({periods:.6g} periods of "
                f"{c}.control_period_s = {dt!r} s); the nearest valid durations: "
                + " and ".join(near)))
        lo_t, hi_t = TEMPERATURE_RANGE_C
        check_fields(self, {"damper_temperature_c": Real(lo_t, hi_t, optional=True,
                                                         unit="degC"),
                            "thermal_model": Bool()})
        if self.thermal_model and self.fidelity != "dynamic":
            raise ValidationError(f"{c}.thermal_model", self.thermal_model, (
                f"cannot be True with fidelity = {self.fidelity!r}: its steady valve map is "
                "made at one temperature (set damper_temperature_c for a fixed "
                "temperature, or use fidelity='dynamic' for an evolving one)"))
        if self.map_cache_dir is not None:
            object.__setattr__(self, "map_cache_dir",
                               path_like(f"{c}.map_cache_dir", self.map_cache_dir))
        rnd = mapping(f"{c}.randomize", self.randomize, "path: (kind, a, b)")
        roots = {"car": self.car_params, "damper": self.damper, "valve": self.valve}
        for path, spec in rnd.items():
            text(f"{c}.randomize key", path)
            try:
                resolve(roots, path)
                parse_distribution(path, spec)
            except ValueError as exc:
                raise ValidationError(f"{c}.randomize[{path!r}]", spec, str(exc),
                                      message=f"{c}.randomize: {exc}") from None
        object.__setattr__(self, "randomize", rnd)
        if self.initial_current_a is not None:
            s = self.valve.solenoid
            check_fields(self, {"initial_current_a": Real(s.current_min_a, s.current_max_a)})
        # the episode's road must fit the road generators' grid (ces_env.roads.MAX_SAMPLES)
        road = self.road
        length = road.speed_m_s * self.episode_duration_s + max(
            self.sensors.preview_distances_m, default=0.0) + 5.0
        if road.kind != "csv" and length / road.dx_m > _roads.MAX_SAMPLES:
            raise ValidationError(f"{c}.episode_duration_s", self.episode_duration_s, (
                f"at road.speed_m_s = {road.speed_m_s!r} m/s needs a road of {length:.4g} m, "
                f"more than {_roads.MAX_SAMPLES} samples at road.dx_m = {road.dx_m!r} m "
                "(shorten the episode or raise dx_m)"))

    def _merge_base(self, name: str) -> Any:
        """What an override dict for ``name`` merges into (:func:`merge_dataclass`)."""
        return self.car_params if name == "car" else getattr(self, name)

    @classmethod
    def from_arguments(cls, config: Any = None, overrides: Mapping[str, Any] | None = None
                       ) -> EnvConfig:
        """The configuration an environment's ``(config, **overrides)`` arguments give.

        Parameters
        ----------
        config : EnvConfig or None
            None: the defaults.
        overrides : mapping, optional
            Fields to change, nested ones as dicts (:meth:`replace`).

        Raises
        ------
        ValidationTypeError
            ``config`` is not an EnvConfig (e.g. ``config="dynamic"``: settings go in the
            keyword overrides, ``fidelity="dynamic"``).
        """
        if config is None:
            config = cls()
        elif not isinstance(config, EnvConfig):
            raise ValidationTypeError("config", config, (
                "must be an EnvConfig or None; pass settings as keyword overrides instead "
                "(e.g. fidelity='dynamic', road={'road_class': 'D'})"))
        return config.replace(**overrides) if overrides else config

    @property
    def thermal_options(self) -> dict[str, Any]:
        """The damper-temperature keywords of :class:`ces_env.physics.system.QuarterCarSystem`
        (``temperature_c``, ``thermal_model``, ``thermal``)."""
        return {"temperature_c": self.damper_temperature_c,
                "thermal_model": self.thermal_model, "thermal": self.thermal}

    @property
    def car_params(self) -> QuarterCarParams:
        """The car, a preset resolved."""
        return CAR_PRESETS[self.car] if isinstance(self.car, str) else self.car

    def replace(self, **changes: Any) -> EnvConfig:
        """A copy with fields changed.

        Parameters
        ----------
        **changes
            New field values, nested dataclasses by dicts
            (``replace(road={"road_class": "D"})``).

        Returns
        -------
        EnvConfig

        Raises
        ------
        ValidationError
            An unknown key (named, with the known ones) or a bad value.
        """
        return merge_dataclass(self, changes)


def whole_periods_s(duration_s: float, control_period_s: float | None = None) -> float:
    """``duration_s`` rounded up to a whole number (>= 1) of control periods [s].

    For code that derives an episode's length from something else (a number of road
    periods, a settling time): :class:`EnvConfig` refuses a duration that is not a whole
    number of control periods.

    Parameters
    ----------
    duration_s : float
        The least duration wanted [s], > 0.
    control_period_s : float, optional
        The control period [s], > 0; None: :class:`EnvConfig`'s default (1 ms).

    Returns
    -------
    float
        ``ceil(duration_s / control_period_s) * control_period_s`` [s] (a duration
        already whole to 1e-9 relative is kept at its count).
    """
    dt = EnvConfig.control_period_s if control_period_s is None else check_range(
        "control_period_s", control_period_s, 0.0, lo_open=True)
    periods = check_range("duration_s", duration_s, 0.0, lo_open=True) / dt
    return max(1, math.ceil(periods - 1e-9 * periods)) * dt

