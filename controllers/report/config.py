"""Configuration of ``ces-bench``: the scenario file, validated (see :mod:`controllers.report`)."""

from __future__ import annotations

import copy
import dataclasses
import inspect
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The shipped default scenario set.
DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent.parent / "data" / "bench_default.yaml"
#: Default output directory of ``ces-bench``.
DEFAULT_OUT = "results/bench"
#: ``kind`` of a report's ``metrics.json`` meta and of its marker file (what identifies a
#: directory as a ces-bench report is the marker,
#: :data:`controllers.report.directory.REPORT_MARKER`).
REPORT_KIND = "ces-bench report"

TOP_KEYS = ("title", "seeds", "processes", "mode", "defaults", "scenarios", "controllers",
            "agents", "passive_sweep", "frequency")
SCENARIO_KEYS = ("name", "fidelity", "duration_s", "discard_s", "road", "env", "seeds",
                 "traces")
SWEEP_KEYS = ("currents_a", "reference_current_a")
FREQUENCY_KEYS = ("enabled", "fidelity", "freq_hz", "amplitude_m", "speed_m_s", "settle_s",
                  "measure_s", "controllers", "env")
AGENT_KEYS = ("path", "name", "algo")
AGENT_ALGOS = ("PPO", "SAC", "TD3", "A2C", "DDPG")
FIDELITIES = ("dynamic", "map", "linear")
MODES = ("oracle", "sensors")
#: EnvConfig fields a scenario sets through its own keys (not through ``env``).
_ENV_RESERVED = ("fidelity", "episode_duration_s", "road", "action_mode")
#: Road kinds whose metrics are shock metrics (the ``event_vdv`` index).
EVENT_ROAD_KINDS = ("bump", "pothole", "step")

#: Law name -> (class name in :mod:`controllers`, fixed constructor arguments).
LAWS: dict[str, tuple[str, dict[str, Any]]] = {
    "passive_softest": ("PassiveConstant", {"current_a": "softest"}),
    "passive_hardest": ("PassiveConstant", {"current_a": "hardest"}),
    "passive": ("PassiveConstant", {}),
    "skyhook_onoff": ("SkyhookOnOff", {}),
    "skyhook": ("SkyhookContinuous", {}),
    "groundhook_onoff": ("GroundhookOnOff", {}),
    "groundhook": ("GroundhookContinuous", {}),
    "hybrid": ("HybridSkyGround", {}),
    "add": ("ADD", {}),
    "sh_add": ("MixedSHADD", {}),
    "lqr": ("ClippedLQR", {}),
}
#: Names that expand to every law of :func:`controllers.default_laws`.
ALL_LAWS_ALIASES = ("default_laws", "all")
#: Allowed values of the laws' numeric parameters: name -> (low, high, unit, low open).
#: A value must be a real number (not a bool, NaN or inf) in the range; ``null`` keeps
#: a parameter whose default is None (a gain derived from the car, see
#: :mod:`controllers.laws`).  Currents (``current_a``, ``low_current_a``,
#: ``high_current_a``) must lie in the solenoid range of every scenario's valve (0.3-1.6 A
#: by default).  A negative skyhook or groundhook gain requests forces that the damper
#: cannot give, so the law silently becomes the softest passive setting: refused.
GAIN_RANGES: dict[str, tuple[float, float, str, bool]] = {
    "c_sky_n_s_per_m": (0.0, math.inf, "N s/m", False),
    "c_gnd_n_s_per_m": (0.0, math.inf, "N s/m", False),
    "alpha": (0.0, 1.0, "(1 = skyhook, 0 = groundhook)", False),
    "crossover_rad_s": (0.0, math.inf, "rad/s", True),
    "comfort_weight": (0.0, 1.0e6, "(dimensionless)", False),
    "road_holding_weight": (0.0, 1.0e6, "(dimensionless)", False),
    "travel_weight": (0.0, 1.0e6, "(dimensionless)", False),
    "force_weight": (0.0, 1.0e6, "(dimensionless)", False),
}
#: Parameters that are currents [A], checked against the scenarios' solenoid range.
CURRENT_PARAMS = ("current_a", "low_current_a", "high_current_a")

#: Index columns of the summary: key -> (heading, unit / meaning).
INDEX_COLUMNS: dict[str, tuple[str, str]] = {
    "comfort": ("comfort", "Wk RMS / ref., random roads"),
    "road_holding": ("road hold.", "RMS F_dyn/F_st / ref., random roads"),
    "travel": ("travel", "dynamic travel, the RMS of the deflection about its own mean "
                         "(travel_dynamic_rms_m, ride-height change left out) / ref., "
                         "random roads"),
    "event_vdv": ("event VDV", "VDV / ref., bump and pothole"),
    "J_comfort": ("J_comfort", "variance-gain band index 0.5-4 Hz"),
    "J_road_holding": ("J_road", "variance-gain band index 4-20 Hz"),
    "awk_rms_m_s2": ("a_wk [m/s^2]", "mean Wk RMS, random roads"),
    "current_rms_a": ("i_rms [A]", "mean RMS current, all scenarios"),
}
#: Columns of the per-scenario tables: metric -> heading (:func:`ces_env.metrics.ride_metrics`:
#: ``deflection_rms_m`` is measured from the static ride height and so is
#: ``sqrt(travel_dynamic_rms_m^2 + ride_height_change_m^2)``; ``ride_height_change_m`` is the
#: mean deflection, negative when packed down; ``travel_bump_usage`` the peak compression
#: over the bump clearance).
SCENARIO_METRICS: dict[str, str] = {
    "awk_rms_m_s2": "a_wk RMS [m/s^2]",
    "vdv_m_s175": "VDV [m/s^1.75]",
    "acc_peak_m_s2": "peak acc. [m/s^2]",
    "tyre_load_rms_ratio": "F_dyn/F_st RMS [-]",
    "tyre_share_below_10pct": "share F<0.1F_st [-]",
    "liftoff_events": "lift-offs",
    "deflection_rms_m": "defl. RMS [m]",
    "travel_dynamic_rms_m": "dyn. travel RMS [m]",
    "ride_height_change_m": "ride-height change [m]",
    "deflection_max_m": "defl. max [m]",
    "travel_bump_usage": "bump-travel usage [-]",
    "end_stop_hits": "end-stop hits",
    "current_rms_a": "i RMS [A]",
    "solenoid_power_mean_w": "P_sol [W]",
    "damper_power_mean_w": "P_damper [W]",
}
#: Scenario-table metrics whose best is the lowest (``ride_height_change_m`` is signed: not
#: ranked).
_LOWER_IS_BETTER = ("awk_rms_m_s2", "vdv_m_s175", "acc_peak_m_s2", "tyre_load_rms_ratio",
                    "tyre_share_below_10pct", "deflection_rms_m", "travel_dynamic_rms_m",
                    "deflection_max_m", "travel_bump_usage")


class ConfigError(ValueError):
    """A malformed scenario file: the message names the key and the allowed values."""


class ReportExistsError(FileExistsError):
    """The report directory exists and ``overwrite`` was not given (or it is no report)."""


# =======================================================================================
# Configuration
# =======================================================================================
@dataclass(frozen=True)
class ControllerSpec:
    """How to build one controller.

    Attributes
    ----------
    name : str
        Label in the tables (unique).
    law : str
        Key of :data:`LAWS`.
    params : dict
        Constructor arguments given (units in the parameter names, e.g. ``[N s/m]``).
    mode : {"oracle", "sensors"}
        Where the law's measurements come from.
    """

    name: str
    law: str
    params: dict[str, Any]
    mode: str

    def build(self):
        """A fresh, unbound controller."""
        import controllers

        cls_name, fixed = LAWS[self.law]
        cls = getattr(controllers, cls_name)
        return cls(**fixed, **self.params, mode=self.mode, name=self.name or None)


@dataclass(frozen=True)
class AgentSpec:
    """A trained stable-baselines3 agent joining the report.

    Attributes
    ----------
    path : str
        An agent bundle directory (``ces-train``; :mod:`controllers.agent`) or a bare
        saved model (``.zip``; no normalisation statistics or control period known).
    name : str
        Label in the tables.
    algo : str or None
        One of :data:`AGENT_ALGOS`; None: read from the zip.
    """

    path: str
    name: str
    algo: str | None = None


@dataclass(frozen=True)
class ScenarioSpec:
    """One scenario of the set: the harness scenario plus its seeds and trace flag.

    Attributes
    ----------
    scenario : controllers.harness.Scenario
    seeds : tuple of int
        Road realisations.
    traces : bool
        Keep the time series and plot them (event roads by default).
    """

    scenario: Any
    seeds: tuple[int, ...]
    traces: bool

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def road_kind(self) -> str:
        return str(self.scenario.road.get("kind", "iso8608"))

    @property
    def is_event(self) -> bool:
        return self.road_kind in EVENT_ROAD_KINDS


@dataclass(frozen=True)
class FrequencySpec:
    """Settings of the variance-gain runs (:func:`ces_env.tools.frequency.variance_gain`).

    Attributes
    ----------
    enabled : bool
    fidelity : str
    freq_hz : tuple of float
        Road frequencies [Hz], increasing; must span 0.5-20 Hz for the band indices.
    amplitude_m : float
        Sine amplitude [m].
    speed_m_s : float
        Speed [m/s].
    settle_s, measure_s : float
        Settling and measuring time per frequency [s].
    controllers : tuple of str or None
        Names to measure; None: all.
    env : dict
        EnvConfig overrides.
    """

    enabled: bool = True
    fidelity: str = "map"
    freq_hz: tuple[float, ...] = (0.5, 1.0, 1.5, 2.5, 4.0, 6.5, 10.0, 15.0, 20.0)
    amplitude_m: float = 0.005
    speed_m_s: float = 20.0
    settle_s: float = 1.0
    measure_s: float = 1.0
    controllers: tuple[str, ...] | None = None
    env: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class BenchConfig:
    """A resolved, validated benchmark configuration (see the module docstring).

    Attributes
    ----------
    title : str
    seeds : tuple of int
    processes : int
    mode : str
    scenarios : tuple of ScenarioSpec
    controllers : tuple of ControllerSpec
    agents : tuple of AgentSpec
    sweep_currents_a : tuple of float
        Constant currents of the passive sweep [A] (the reference included).
    reference_current_a : float
        Current of the passive reference of every index [A].
    frequency : FrequencySpec
    source : str
        Where the configuration came from (a path or ``<dict>``).
    raw : dict
        The resolved configuration as a plain mapping (``config.json``).
    """

    title: str
    seeds: tuple[int, ...]
    processes: int
    mode: str
    scenarios: tuple[ScenarioSpec, ...]
    controllers: tuple[ControllerSpec, ...]
    agents: tuple[AgentSpec, ...]
    sweep_currents_a: tuple[float, ...]
    reference_current_a: float
    frequency: FrequencySpec
    source: str
    raw: dict[str, Any]

    @property
    def sweep_names(self) -> list[str]:
        """Controller names of the sweep runs."""
        return [sweep_name(i) for i in self.sweep_currents_a]

    @property
    def reference_name(self) -> str:
        """Controller name of the reference run."""
        return sweep_name(self.reference_current_a)

    def replace(self, **changes: Any) -> BenchConfig:
        """Re-validate with top-level keys changed (e.g. ``seeds``, ``controllers``)."""
        raw = copy.deepcopy(self.raw)
        raw.update(changes)
        return parse_config(raw, source=self.source)


def sweep_name(current_a: float) -> str:
    """Controller name of a passive-sweep run at ``current_a`` [A]."""
    return f"sweep_{float(current_a):.2f}A"


def known_controllers() -> list[str]:
    """Every law name a configuration or ``--controllers`` accepts."""
    return [*LAWS, *ALL_LAWS_ALIASES]


def _default_law_names() -> list[str]:
    from controllers import default_laws

    return [c.name for c in default_laws("oracle")]


def _read_file(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the configuration {path}: {exc}") from None
    try:
        if suffix in (".yaml", ".yml"):
            try:
                from ces_env.common.yaml_io import parse_yaml
            except ImportError:
                raise ConfigError(f"{path}: reading YAML needs pyyaml (pip install pyyaml); "
                                  "or use a .toml or .json file") from None
            # YAML 1.2 floats: ``control_period_s: 2e-3`` is a number (ces_env.common.yaml_io)
            data = parse_yaml(text, source=str(path))
        elif suffix == ".toml":
            import tomllib

            data = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise ConfigError(f"{path}: unknown configuration format {suffix!r}; allowed: "
                              ".yaml, .yml, .toml, .json")
    except ConfigError:
        raise
    except ValueError as exc:
        if str(exc).startswith(str(path)):  # ces_env.common.yaml_io.YamlError names the file
            raise ConfigError(str(exc)) from None
        raise ConfigError(f"{path}: not valid {suffix[1:].upper()}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - any parser's error, with its position
        raise ConfigError(f"{path}: not valid {suffix[1:].upper()}: {exc}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping with keys {TOP_KEYS}, "
                          f"got {type(data).__name__}")
    return data


def load_config(path: str | os.PathLike | None = None) -> BenchConfig:
    """Read and validate a benchmark configuration (YAML, TOML or JSON).

    Parameters
    ----------
    path : path-like, optional
        The file; default :data:`DEFAULT_CONFIG_PATH`.

    Returns
    -------
    BenchConfig

    Raises
    ------
    ConfigError
        Unreadable or malformed file, unknown key, bad value; the message names the key
        (e.g. ``scenarios[2].road.road_class``) and the allowed values.
    """
    p = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    return parse_config(_read_file(p), source=str(p))


def _check_keys(where: str, data: Any, allowed: Sequence[str]) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where} must be a mapping with keys {list(allowed)}, got "
                          f"{data!r}")
    for k in data:
        if k not in allowed:
            raise ConfigError(f"{where}: unknown key {k!r}; allowed keys: {list(allowed)}")
    return dict(data)


def _number(where: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *,
            open_lo: bool = False) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    x = float(value) if ok else math.nan
    if not (ok and math.isfinite(x) and (x > lo if open_lo else x >= lo) and x <= hi):
        raise ConfigError(f"{where} = {value!r}: must be a number in "
                          f"{'(' if open_lo else '['}{lo:g}, {hi:g}]")
    return x


def _int(where: str, value: Any, lo: int = 0, hi: int = 2**31 - 1) -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi):
        raise ConfigError(f"{where} = {value!r}: must be an integer in [{lo}, {hi}]")
    return int(value)


def _choice(where: str, value: Any, allowed: Sequence[Any]) -> Any:
    if value not in allowed:
        raise ConfigError(f"{where} = {value!r} is not one of {list(allowed)}")
    return value


def _bool(where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where} = {value!r}: must be true or false")
    return value


def _seeds(where: str, value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        return tuple(range(_int(where, value, 1, 10_000)))
    if not isinstance(value, list | tuple) or not value:
        raise ConfigError(f"{where} = {value!r}: must be a non-empty list of integers >= 0 "
                          "(or an integer n for 0..n-1)")
    out = tuple(_int(f"{where}[{k}]", s) for k, s in enumerate(value))
    if len(set(out)) != len(out):
        raise ConfigError(f"{where} = {list(out)} has duplicates")
    return out


def _env_config_error(where: str, exc: Exception) -> ConfigError:
    return ConfigError(f"{where}: {exc}")


def _deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``over``, nested dicts merged key by key (``over`` wins)."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _check_env_overrides(where: str, env: Any) -> dict[str, Any]:
    from ces_env.env.config import EnvConfig

    names = [f.name for f in dataclasses.fields(EnvConfig) if f.name not in _ENV_RESERVED]
    env = _check_keys(where, env if env is not None else {}, names)
    return env


def _parse_scenario(k: int, data: Any, defaults: dict[str, Any],
                    seeds: tuple[int, ...]) -> ScenarioSpec:
    from ces_env.env.config import EnvConfig
    from controllers.harness import Scenario

    where = f"scenarios[{k}]"
    data = _check_keys(where, data, SCENARIO_KEYS)
    if "name" not in data:
        raise ConfigError(f"{where}: missing key 'name' (a unique label)")
    name = data["name"]
    if not isinstance(name, str) or not name.strip() or any(c in name for c in "/\\\n"):
        raise ConfigError(f"{where}.name = {name!r}: must be a non-empty string without "
                          "slashes or newlines")
    where = f"scenarios[{k}] ({name})"
    merged = {**defaults, **data}
    fidelity = _choice(f"{where}.fidelity", merged.get("fidelity", "dynamic"), FIDELITIES)
    duration = _number(f"{where}.duration_s", merged.get("duration_s", 8.0), 0.0, 3600.0,
                       open_lo=True)
    discard = _number(f"{where}.discard_s", merged.get("discard_s", 1.0), 0.0, 3600.0)
    if duration < discard + 1.0:
        raise ConfigError(f"{where}.duration_s = {duration:g} s must be at least discard_s "
                          f"+ 1 s = {discard + 1.0:g} s (the 1 s MTVV window)")
    from ces_env.env.config import RoadConfig

    road_names = [f.name for f in dataclasses.fields(RoadConfig)]
    road = {**_check_keys("defaults.road", defaults.get("road") or {}, road_names),
            **_check_keys(f"{where}.road", data.get("road") or {}, road_names)}
    road.setdefault("kind", "iso8608")
    # nested dicts merge key by key: a scenario's `damper: {...}` changes those damper
    # fields and keeps the defaults' other damper fields (not a shallow dict update)
    env = _deep_merge(_check_env_overrides("defaults.env", defaults.get("env")),
                      _check_env_overrides(f"{where}.env", data.get("env")))
    # Validate the values by building the EnvConfig the harness will build.
    try:
        EnvConfig().replace(fidelity=fidelity, episode_duration_s=duration,
                            action_mode="amperes", road=dict(road), **copy.deepcopy(env))
    except (ValueError, TypeError) as exc:
        raise _env_config_error(where, exc) from None
    kind = road["kind"]
    if kind == "iso8608":
        length = float(road.get("speed_m_s", 20.0)) * duration
        if length < 45.5:
            raise ConfigError(f"{where}: an ISO 8608 road needs road.speed_m_s x duration_s "
                              f">= 45.5 m (the longest ISO wavelength), got {length:g} m")
    sc_seeds = _seeds(f"{where}.seeds", data["seeds"]) if "seeds" in data else seeds
    traces = _bool(f"{where}.traces", data.get("traces", kind in EVENT_ROAD_KINDS))
    scen = Scenario(name=name, fidelity=fidelity, duration_s=duration, road=road,
                    env_kwargs=env, discard_s=discard)
    return ScenarioSpec(scen, sc_seeds, traces)


def _law_params(law: str) -> list[str]:
    import controllers

    cls_name, fixed = LAWS[law]
    sig = inspect.signature(getattr(controllers, cls_name).__init__)
    return [p for p in sig.parameters if p not in ("self", "mode", "name", *fixed)]


def _unknown_controller(where: str, name: Any) -> ConfigError:
    return ConfigError(f"{where}: unknown controller {name!r}; known controllers: "
                       f"{', '.join(known_controllers())}")


def _scenario_current_range(scenarios: Sequence[ScenarioSpec]) -> tuple[float, float]:
    """The solenoid current range every scenario's valve accepts [A] (intersection)."""
    from ces_env.env.config import EnvConfig

    lo, hi = -math.inf, math.inf
    for s in scenarios:
        sol = EnvConfig().replace(**copy.deepcopy(dict(s.scenario.env_kwargs))).valve.solenoid
        lo, hi = max(lo, sol.current_min_a), min(hi, sol.current_max_a)
    if not lo < hi:
        raise ConfigError(f"scenarios: the valves' current ranges do not overlap ({lo:g} to "
                          f"{hi:g} A); a controller cannot run on all of them")
    return lo, hi


def _range_text(lo: float, hi: float, unit: str, open_lo: bool) -> str:
    u = f" {unit}" if unit else ""
    if math.isinf(hi):
        return f"{'>' if open_lo else '>='} {lo:g}{u}"
    return f"in {'(' if open_lo else '['}{lo:g}, {hi:g}]{u}"


def _check_law_params(where: str, law: str, params: Mapping[str, Any],
                      current_range_a: tuple[float, float]) -> None:
    """Refuse a numeric law parameter that is not a finite real number in its range.

    The message names the parameter's dotted path, e.g. ``controllers[1].c_sky_n_s_per_m
    = -1.0: must be a finite real number >= 0 N s/m (skyhook)`` (:data:`GAIN_RANGES`).
    """
    import controllers

    cls_name, _ = LAWS[law]
    sig = inspect.signature(getattr(controllers, cls_name).__init__).parameters
    for key, value in params.items():
        path = f"{where}.{key}"
        default = sig[key].default if key in sig else inspect.Parameter.empty
        if value is None and default is None:
            continue  # the law's derived default
        if key == "current_a" and value in ("softest", "hardest"):
            continue
        if key in CURRENT_PARAMS:
            lo, hi = current_range_a
            rng = (lo, hi, "A", False)
        elif key in GAIN_RANGES:
            rng = GAIN_RANGES[key]
        elif isinstance(value, int | float) and not isinstance(value, bool):
            rng = (-math.inf, math.inf, "", False)  # a number of a law added later
        else:
            continue  # not a number: the law's constructor judges it
        real = isinstance(value, int | float) and not isinstance(value, bool)
        x = float(value) if real else math.nan
        lo, hi, unit, open_lo = rng
        if not (real and math.isfinite(x) and (x > lo if open_lo else x >= lo) and x <= hi):
            what = "a finite real number" if math.isinf(lo) and math.isinf(hi) else (
                "a finite real number " + _range_text(lo, hi, unit, open_lo))
            extra = " or 'softest' / 'hardest'" if key == "current_a" else ""
            raise ConfigError(f"{path} = {value!r}: must be {what}{extra} ({law})")


def _parse_controllers(data: Any, mode: str,
                       current_range_a: tuple[float, float] = (0.3, 1.6)
                       ) -> tuple[ControllerSpec, ...]:
    if isinstance(data, str):
        data = [data]
    if not isinstance(data, list | tuple) or not data:
        raise ConfigError(f"controllers = {data!r}: must be a non-empty list of names "
                          f"({', '.join(known_controllers())}) or mappings "
                          "{law: NAME, name: LABEL, mode: MODE, <parameters>}")
    specs: list[ControllerSpec] = []
    for k, entry in enumerate(data):
        where = f"controllers[{k}]"
        if isinstance(entry, str):
            if entry in ALL_LAWS_ALIASES:
                # the default laws as controllers.default_laws builds them: with the gains
                # tuned on this valve (controllers/data/tuned_gains.json), written into
                # each spec so that config.json re-runs exactly these gains
                # and their default names (a tuned hybrid keeps the name "hybrid")
                from controllers import default_laws
                from controllers.tune import load_tuned_gains

                tuned = load_tuned_gains()
                for law, ctrl in zip(_default_law_names(), default_laws(mode), strict=True):
                    specs.append(_make_spec(where, law, dict(tuned.get(law, {})), mode,
                                            ctrl.name, current_range_a))
                continue
            if entry not in LAWS:
                raise _unknown_controller(where, entry)
            specs.append(_make_spec(where, entry, {}, mode, None, current_range_a))
            continue
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{where} = {entry!r}: must be a law name or a mapping "
                              "{law: NAME, ...}")
        entry = dict(entry)
        if "law" not in entry:
            raise ConfigError(f"{where}: missing key 'law'; known controllers: "
                              f"{', '.join(LAWS)}")
        law = entry.pop("law")
        if law not in LAWS:
            raise _unknown_controller(f"{where}.law", law)
        m = _choice(f"{where}.mode", entry.pop("mode", mode), MODES)
        name = entry.pop("name", None)
        if name is not None and (not isinstance(name, str) or not name.strip()):
            raise ConfigError(f"{where}.name = {name!r}: must be a non-empty string")
        allowed = _law_params(law)
        for key in entry:
            if key not in allowed:
                raise ConfigError(f"{where} ({law}): unknown parameter {key!r}; allowed: "
                                  f"{['law', 'name', 'mode', *allowed]}")
        specs.append(_make_spec(where, law, entry, m, name, current_range_a))
    names = [s.name for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"controllers: the names {dup} occur more than once; give each "
                          "entry a distinct 'name'")
    for n in names:
        if n.startswith("sweep_"):
            raise ConfigError(f"controllers: the name {n!r} is reserved for the passive sweep "
                              "(names starting with 'sweep_')")
    return tuple(specs)


def _make_spec(where: str, law: str, params: dict[str, Any], mode: str,
               name: str | None, current_range_a: tuple[float, float] = (0.3, 1.6)
               ) -> ControllerSpec:
    _check_law_params(where, law, params, current_range_a)
    spec = ControllerSpec(name or "", law, dict(params), mode)
    try:
        ctrl = spec.build()
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where} ({law}): {exc}") from None
    return dataclasses.replace(spec, name=ctrl.name)


def _agent_label(path: str) -> str:
    """Default label of an agent: a bundle's ``<name>[<mode>]`` (what it observes), a
    bare model's file name."""
    if Path(path).is_dir():
        from controllers.agent import bundle_label

        try:
            return bundle_label(path)
        except (ValueError, KeyError) as exc:
            raise ConfigError(f"agent {path}: {exc}") from None
    return Path(path).stem


def _parse_agents(data: Any) -> tuple[AgentSpec, ...]:
    if data is None:
        return ()
    if not isinstance(data, list | tuple):
        raise ConfigError(f"agents = {data!r}: must be a list of mappings {{path, name, algo}}")
    out = []
    for k, entry in enumerate(data):
        where = f"agents[{k}]"
        if isinstance(entry, str):
            entry = {"path": entry}
        entry = _check_keys(where, entry, AGENT_KEYS)
        if not isinstance(entry.get("path"), str):
            raise ConfigError(f"{where}: missing key 'path' (an agent bundle directory of "
                              "ces-train, or a saved stable-baselines3 .zip)")
        algo = entry.get("algo")
        if algo is not None:
            algo = _choice(f"{where}.algo", str(algo).upper(), AGENT_ALGOS)
        name = entry.get("name") or _agent_label(entry["path"])
        out.append(AgentSpec(entry["path"], str(name), algo))
    return tuple(out)


def _parse_frequency(data: Any) -> FrequencySpec:
    where = "frequency"
    data = _check_keys(where, data if data is not None else {}, FREQUENCY_KEYS)
    d = FrequencySpec()
    enabled = _bool(f"{where}.enabled", data.get("enabled", d.enabled))
    fidelity = _choice(f"{where}.fidelity", data.get("fidelity", d.fidelity), FIDELITIES)
    f = data.get("freq_hz", list(d.freq_hz))
    if not isinstance(f, list | tuple) or len(f) < 2:
        raise ConfigError(f"{where}.freq_hz = {f!r}: must be a list of at least 2 "
                          "frequencies [Hz] in [0.1, 50]")
    freqs = tuple(_number(f"{where}.freq_hz[{k}]", x, 0.1, 50.0) for k, x in enumerate(f))
    if any(b <= a for a, b in zip(freqs, freqs[1:], strict=False)):
        raise ConfigError(f"{where}.freq_hz = {list(freqs)}: must be strictly increasing")
    amp = _number(f"{where}.amplitude_m", data.get("amplitude_m", d.amplitude_m), 0.0, 0.2,
                  open_lo=True)
    speed = _number(f"{where}.speed_m_s", data.get("speed_m_s", d.speed_m_s), 0.5, 60.0)
    if speed / freqs[-1] < 0.1:
        raise ConfigError(f"{where}: speed_m_s / max(freq_hz) = {speed / freqs[-1]:g} m is "
                          "below the shortest wavelength 0.1 m")
    settle = _number(f"{where}.settle_s", data.get("settle_s", d.settle_s), 0.0, 600.0)
    measure = _number(f"{where}.measure_s", data.get("measure_s", d.measure_s), 0.0, 600.0,
                      open_lo=True)
    ctrls = data.get("controllers", "all")
    if ctrls == "all" or ctrls is None:
        names = None
    elif isinstance(ctrls, list | tuple) and all(isinstance(c, str) for c in ctrls):
        names = tuple(ctrls)
    else:
        raise ConfigError(f"{where}.controllers = {ctrls!r}: must be 'all' or a list of "
                          "controller names")
    env = _check_env_overrides(f"{where}.env", data.get("env", {}))
    from ces_env.env.config import EnvConfig

    try:
        EnvConfig().replace(fidelity=fidelity, action_mode="amperes", **copy.deepcopy(env))
    except (ValueError, TypeError) as exc:
        raise _env_config_error(f"{where}.env", exc) from None
    return FrequencySpec(enabled, fidelity, freqs, amp, speed, settle, measure, names, env)


def parse_config(data: Mapping[str, Any], source: str = "<dict>") -> BenchConfig:
    """Validate a configuration mapping (the parsed file; see the module docstring).

    Parameters
    ----------
    data : mapping
        Top-level keys :data:`TOP_KEYS`.
    source : str
        Where it came from, prefixed to error messages.

    Returns
    -------
    BenchConfig

    Raises
    ------
    ConfigError
        Naming the key and the allowed values.
    """
    try:
        return _parse_config(data, source)
    except ConfigError as exc:
        if source != "<dict>" and not str(exc).startswith(source):
            raise ConfigError(f"{source}: {exc}") from None
        raise


def _parse_config(data: Mapping[str, Any], source: str) -> BenchConfig:
    data = _check_keys("the configuration", data, TOP_KEYS)
    title = data.get("title", "CES semi-active suspension benchmark")
    if not isinstance(title, str):
        raise ConfigError(f"title = {title!r}: must be a string")
    seeds = _seeds("seeds", data.get("seeds", [0]))
    processes = _int("processes", data.get("processes", 1), 1, 256)
    mode = _choice("mode", data.get("mode", "oracle"), MODES)
    defaults = _check_keys("defaults", data.get("defaults", {}) or {},
                           [k for k in SCENARIO_KEYS if k not in ("name", "seeds", "traces")])
    raw_scen = data.get("scenarios")
    if not isinstance(raw_scen, list | tuple) or not raw_scen:
        raise ConfigError(f"scenarios = {raw_scen!r}: must be a non-empty list of mappings "
                          f"with keys {list(SCENARIO_KEYS)}")
    scenarios = tuple(_parse_scenario(k, s, defaults, seeds) for k, s in enumerate(raw_scen))
    names = [s.name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"scenarios: the names {dup} occur more than once")
    ctrls = _parse_controllers(data.get("controllers", ["default_laws"]), mode,
                               _scenario_current_range(scenarios))
    agents = _parse_agents(data.get("agents"))
    for a in agents:
        if a.name in {c.name for c in ctrls} or a.name.startswith("sweep_"):
            raise ConfigError(f"agents: the name {a.name!r} is taken; give it another 'name'")
    sweep = _check_keys("passive_sweep", data.get("passive_sweep", {}) or {}, SWEEP_KEYS)
    cur = sweep.get("currents_a", [0.3, 0.45, 0.6, 0.8, 1.0, 1.3, 1.6])
    if not isinstance(cur, list | tuple):
        raise ConfigError(f"passive_sweep.currents_a = {cur!r}: must be a list of currents "
                          "[A] in [0.3, 1.6]")
    from ces_env.physics.valve import ValveParams

    sol = ValveParams().solenoid
    lo, hi = sol.current_min_a, sol.current_max_a
    currents = [_number(f"passive_sweep.currents_a[{k}]", c, lo, hi) for k, c in enumerate(cur)]
    ref = _number("passive_sweep.reference_current_a", sweep.get("reference_current_a", lo),
                  lo, hi)
    currents = tuple(sorted({round(c, 6) for c in [*currents, ref]}))
    freq = _parse_frequency(data.get("frequency"))
    if freq.controllers is not None:
        known = [c.name for c in ctrls] + [a.name for a in agents]
        for n in freq.controllers:
            if n not in known:
                raise ConfigError(f"frequency.controllers: unknown controller {n!r}; the "
                                  f"configured ones: {', '.join(known)}")
    raw = {
        "title": title, "seeds": list(seeds), "processes": processes, "mode": mode,
        "scenarios": [_scenario_raw(s) for s in scenarios],
        "controllers": [{"law": c.law, "name": c.name, "mode": c.mode, **c.params}
                        for c in ctrls],
        "agents": [dataclasses.asdict(a) for a in agents],
        "passive_sweep": {"currents_a": list(currents), "reference_current_a": ref},
        "frequency": {**{k: v for k, v in dataclasses.asdict(freq).items()
                         if k != "controllers"},
                      "freq_hz": list(freq.freq_hz),
                      "controllers": "all" if freq.controllers is None
                      else list(freq.controllers)},
    }
    return BenchConfig(title, seeds, processes, mode, scenarios, ctrls, agents, currents, ref,
                       freq, source, raw)


def _scenario_raw(s: ScenarioSpec) -> dict[str, Any]:
    sc = s.scenario
    return {"name": sc.name, "fidelity": sc.fidelity, "duration_s": sc.duration_s,
            "discard_s": sc.discard_s, "road": dict(sc.road), "env": dict(sc.env_kwargs),
            "seeds": list(s.seeds), "traces": s.traces}


