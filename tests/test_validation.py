"""The validation layer, strict actions and the validity flags of issue 13.

Each case is one the issue's fuzz found silently wrong or crashing with an unhelpful
error: it must now be accepted as what it says it is, or rejected with a TypeError or
ValueError that names the field by its dotted path (ces_env.common.validation).
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env.common.validation import (
    ValidationError,
    ValidationTypeError,
    check_range,
    merge_dataclass,
    unit_of,
)
from ces_env.env.batch import EVENT_FLAGS, action_to_current, actions_to_currents
from ces_env.env.config import MAX_CONTROL_PERIOD_S, EnvConfig, RewardConfig, SensorConfig
from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv
from ces_env.physics import valve as valve_mod
from ces_env.physics.car import CAR_PRESETS, QuarterCarParams
from ces_env.physics.damper import DamperParams
from ces_env.physics.integrator import (
    STATUS_WORK_BUDGET,
    WS_MAX_SUBSTEPS,
    IntegrationError,
    ros2_advance_ws,
    ros2_workspace,
    work_budget,
)
from ces_env.physics.system import QuarterCarSystem, SystemNumerics
from ces_env.physics.system_kernel import EV_FLOW_ABOVE_VALIDATED, EV_GAS_BOTTOMED, EVENT_NAMES
from ces_env.physics.valve import LPM, ModelValidityWarning, ValveModel, ValveParams
from ces_env.tools.flow_bench import sawtooth_bench

RANGE = (0.3, 1.6)


@pytest.fixture(scope="module")
def env():
    """One compiled single environment (map fidelity) for the stepping checks."""
    return SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=0.05)


# ------------------------------------------------------------------------------ types
@pytest.mark.parametrize(("overrides", "path"), [
    ({"control_period_s": "1e-3"}, "EnvConfig.control_period_s"),
    ({"car": {"sprung_mass_kg": "400"}}, "EnvConfig.car.sprung_mass_kg"),
    ({"road": {"speed_m_s": "20"}}, "EnvConfig.road.speed_m_s"),
    ({"episode_duration_s": True}, "EnvConfig.episode_duration_s"),
    ({"valve": {"friction": "no"}}, "EnvConfig.valve.friction"),
    ({"valve": {"friction": 1}}, "EnvConfig.valve.friction"),
    ({"sensors": {"noise_std": 0.1}}, "EnvConfig.sensors.noise_std"),
    ({"sensors": {"names": "deflection"}}, "EnvConfig.sensors.names"),
    ({"sensors": {"preview_distances_m": 2.0}}, "EnvConfig.sensors.preview_distances_m"),
    ({"sensors": {"delay_steps": 2.0}}, "EnvConfig.sensors.delay_steps"),
    ({"reward": {"per_second": 1}}, "EnvConfig.reward.per_second"),
    ({"damper": {"chamber_compressibility": "yes"}}, "EnvConfig.damper.chamber_compressibility"),
    ({"valve": {"pilot": {"moving_mass_kg": [3e-3]}}}, "EnvConfig.valve.pilot.moving_mass_kg"),
    ({"valve": {"numerics": {"jacobian_max_age": 10.0}}},
     "EnvConfig.valve.numerics.jacobian_max_age"),
    ({"fidelity": 3}, "EnvConfig.fidelity"),
    ({"reward": 0.5}, "EnvConfig.reward"),
    ({"randomize": [("car.sprung_mass_kg", "uniform", 1, 2)]}, "EnvConfig.randomize"),
    ({"initial_current_a": complex(1.0, 0.0)}, "EnvConfig.initial_current_a"),
])
def test_wrong_types_are_type_errors_naming_the_dotted_path(overrides, path):
    with pytest.raises(TypeError) as err:
        EnvConfig().replace(**overrides)
    assert isinstance(err.value, ValueError)  # old `except ValueError` keeps working
    assert str(err.value).startswith(path + " = "), str(err.value)
    # the front door: gymnasium.make re-raises a TypeError as type(e)(message + context);
    # the message must survive whole (issue 22: it used to end in "missing 2 required
    # positional arguments")
    with pytest.raises(TypeError) as err:
        gym.make("ces_env/SemiActiveQuarterCar-v1", **overrides)
    assert isinstance(err.value, ValidationError)
    assert str(err.value).startswith(path + " = "), str(err.value)
    assert "was raised from the environment creator" in str(err.value)


def test_validation_errors_are_constructible_from_one_message():
    for cls in (ValidationError, ValidationTypeError):
        e = cls("EnvConfig.x = 1 is wrong")
        assert str(e) == "EnvConfig.x = 1 is wrong" and e.path == "" and e.value is None
        assert str(pickle.loads(pickle.dumps(e))) == str(e)
        full = cls("EnvConfig.x", 1, "is wrong")
        assert (full.path, full.value, full.problem) == ("EnvConfig.x", 1, "is wrong")
        assert str(type(full)(str(full))) == str(full)  # the re-raise form
        with pytest.raises(TypeError, match="takes"):
            cls("EnvConfig.x", 1)  # a problem is needed with a value


@pytest.mark.parametrize(("overrides", "message"), [
    ({"reward": {"comfort_ref_m_s2": 1e-300}},
     r"EnvConfig.reward.comfort_ref_m_s2 = 1e-300 is outside the allowed range "
     r"\[0.01, 100.0\] m/s\^2"),
    ({"road": {"speed_m_s": 100.0}},
     r"EnvConfig.road.speed_m_s = 100.0 is outside the allowed range \[0.5, 60.0\] m/s"),
    ({"valve": {"pilot": {"shim_rate_n_per_m": -1.0}}},
     r"EnvConfig.valve.pilot.shim_rate_n_per_m = -1.0 is outside .* N/m"),
    ({"damper": {"gas_pressure_pa": math.nan}},
     r"EnvConfig.damper.gas_pressure_pa = nan must be finite .*Pa"),
    ({"car": {"tyre_rate_n_per_m": math.inf}}, r"EnvConfig.car.tyre_rate_n_per_m = inf"),
    ({"sensors": {"noise_std": {"deflection": 1.0}}},
     r"EnvConfig.sensors.noise_std\['deflection'\] = 1.0 is outside .*\[0.0, 0.5\] m"),
    ({"sensors": {"bias": {"lidar": 1.0}}}, r"EnvConfig.sensors.bias\['lidar'\]"),
    ({"road": {"kind": "bump", "event_height_m": -0.05}}, r"EnvConfig.road.event_height_m"),
    ({"road": {"dx_m": 0.3}}, r"EnvConfig.road.dx_m = 0.3 is too coarse"),
    ({"road": {"event_length_m": 15.0}}, r"EnvConfig.road.event_length_m = 15.0"),
    ({"control_period_s": 0.025}, r"EnvConfig.control_period_s = 0.025 is outside "
                                  r"the allowed range \[0.0001, 0.02\] s"),
    ({"physics_substep_s": 3e-4}, r"EnvConfig.physics_substep_s = 0.0003 must divide"),
    ({"car": "sportscar"}, r"EnvConfig.car = 'sportscar' is not one of"),
    ({"road": {"speed": 10.0}}, r"EnvConfig.road has no field 'speed'; known fields"),
    ({"damper": {"gas_volume_m3": 2e-5}}, r"EnvConfig.damper.gas_volume_m3 = 2e-05 is too small"),
    ({"episode_duration_s": 3600.0, "road": {"speed_m_s": 60.0, "dx_m": 1e-3}},
     r"EnvConfig.episode_duration_s = 3600.0 .* more than 50000000 samples"),
])
def test_wrong_values_name_the_dotted_path_range_and_unit(overrides, message):
    with pytest.raises(ValueError, match=message):
        EnvConfig().replace(**overrides)
    with pytest.raises(ValueError, match=message):  # and through the front door
        gym.make("ces_env/SemiActiveQuarterCar-v1", **overrides)


#: Refusals the vector entry points must pass through with the field named (issue 22.1).
FRONT_DOOR = [
    ({"control_period_s": "1e-3"}, TypeError, "EnvConfig.control_period_s = '1e-3'"),
    ({"episode_duration_s": True}, TypeError, "EnvConfig.episode_duration_s = True"),
    ({"road": {"speed_m_s": "fast"}}, TypeError, "EnvConfig.road.speed_m_s = 'fast'"),
    ({"control_period_s": 1.0}, ValueError, "EnvConfig.control_period_s = 1.0 is outside"),
    ({"road": {"speed": 10.0}}, ValueError, "EnvConfig.road has no field 'speed'"),
]


@pytest.mark.parametrize("env_id", [ces_env.ENV_ID, ces_env.TASK_IDS["Comfort"]])
@pytest.mark.parametrize(("overrides", "error", "message"), FRONT_DOOR)
def test_vector_entry_points_pass_refusals_through_with_the_field(env_id, overrides, error,
                                                                   message):
    """gym.make_vec (vector_entry_point) and the SB3 adapter keep the field's message."""
    with pytest.raises(error) as err:
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **overrides)
    assert str(err.value).startswith(message), str(err.value)
    pytest.importorskip("stable_baselines3")
    from ces_env.env.sb3 import make_sb3_vec_env

    with pytest.raises(error) as err:
        make_sb3_vec_env(env_id, 2, **overrides)
    assert str(err.value).startswith(message), str(err.value)


def test_vector_entry_points_name_config_and_unknown_ids():
    with pytest.raises(TypeError, match=r"^config = 'dynamic' must be an EnvConfig"):
        gym.make_vec(ces_env.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                     config="dynamic")
    pytest.importorskip("stable_baselines3")
    from ces_env.env.sb3 import make_sb3_vec_env

    with pytest.raises(ValueError, match=r"env id 'ces_env/Nope-v0' is not one of"):
        make_sb3_vec_env("ces_env/Nope-v0", 2)


def test_the_environment_constructor_names_config_and_rejects_bool_seeds(env):
    with pytest.raises(TypeError, match=r"^config = 'dynamic' must be an EnvConfig or None"):
        SemiActiveQuarterCarEnv(config="dynamic")
    with pytest.raises(TypeError, match=r"^config = "):
        SemiActiveQuarterCarEnv(config={"fidelity": "map"})
    with pytest.raises(TypeError, match=r"^config = 'dynamic' must be an EnvConfig or None"):
        gym.make("ces_env/SemiActiveQuarterCar-v1", config="dynamic")
    for bad in (True, 1.0, "1", -1, [1]):
        with pytest.raises((TypeError, ValueError), match=r"^seed = "):
            env.reset(seed=bad)
    obs, _ = env.reset(seed=np.int64(3))  # numpy integers are integers
    np.testing.assert_array_equal(obs, env.reset(seed=3)[0])


def test_accepted_values_are_normalised_and_defaults_stay_valid():
    assert QuarterCarParams(sprung_mass_kg=400) == QuarterCarParams()
    assert type(QuarterCarParams(sprung_mass_kg=np.float32(400.0)).sprung_mass_kg) is float
    assert SensorConfig(delay_steps=np.int64(2)).delay_steps == 2
    assert SensorConfig(preview_distances_m=np.array([1.0, 2.0])).preview_distances_m == (1.0,
                                                                                        2.0)
    # every default, preset and task preset is valid as it is
    for obj in (EnvConfig(), DamperParams(), ValveParams(), ValveParams(variant="standard"),
                SystemNumerics(), RewardConfig(), *CAR_PRESETS.values()):
        assert dataclasses.replace(obj) == obj
    for task_id in ces_env.TASK_IDS.values():
        assert gym.make(task_id).unwrapped.config.reward.comfort_ref_m_s2 > 0.01
    assert EnvConfig(control_period_s=MAX_CONTROL_PERIOD_S).control_period_s == 0.02
    # a dict for the car merges into its preset, keeping the preset's other fields
    cfg = EnvConfig(car="light").replace(car={"sprung_mass_kg": 260.0})
    assert cfg.car_params == dataclasses.replace(CAR_PRESETS["light"], sprung_mass_kg=260.0)


def test_one_range_check_and_units_from_field_names():
    assert not hasattr(valve_mod, "_check")  # the valve uses the shared helper now
    assert unit_of("EnvConfig.reward.comfort_ref_m_s2") == "m/s^2"
    assert unit_of("DamperParams.piston_leak_conductance_m3_s_pa") == "m^3/(s Pa)"
    assert unit_of("Oil.density_kg_m3") == "kg/m^3"
    assert unit_of("SensorConfig.delay_steps") == ""
    with pytest.raises(ValidationError, match=r"x_m = 2.0 is outside the allowed range "
                                              r"\(0.0, 1.0\) m"):
        check_range("x_m", 2.0, 0.0, 1.0, lo_open=True, hi_open=True)
    err = ValidationTypeError("EnvConfig.a_s", "1", "is not a real number")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is ValidationTypeError and str(back) == str(err)


def test_merge_dataclass_rebases_errors_of_nested_overrides():
    with pytest.raises(ValidationError) as err:
        merge_dataclass(ValveParams(), {"oil": {"density_kg_m3": 10.0}})
    assert err.value.path == "ValveParams.oil.density_kg_m3"
    with pytest.raises(TypeError, match=r"^EnvConfig.valve = 3 must be a mapping"):
        merge_dataclass(EnvConfig().valve, 3, "EnvConfig.valve")
    with pytest.raises(TypeError, match=r"^EnvConfig.valve = 3 must be a ValveParams"):
        EnvConfig().replace(valve=3)


def test_system_and_valve_constructors_validate():
    with pytest.raises(TypeError, match=r"^control_period_s = '1e-3'"):
        QuarterCarSystem(fidelity="map", control_period_s="1e-3")
    with pytest.raises(TypeError, match=r"^n_envs = True"):
        QuarterCarSystem(fidelity="map", n_envs=True)
    with pytest.raises(TypeError, match=r"^SystemNumerics.rtol = '1e-3'"):
        SystemNumerics(rtol="1e-3")
    with pytest.raises(TypeError, match=r"^pilot_only = 'yes'"):
        ValveModel(pilot_only="yes")
    with pytest.raises(ValueError, match=r"^ValveParams.solenoid.current_grid_a = .* must be "
                                         r"strictly increasing"):
        ValveParams().replace(solenoid={"current_grid_a": (0.0, 2.0, 1.0)})


def test_road_generators_name_their_argument():
    from ces_env import roads

    with pytest.raises(TypeError, match=r"^road_class = \[\] must be a class letter"):
        roads.iso8608_road([], length_m=100.0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"dx_m=1e-309 m needs inf samples"):
        roads.cosine_bump(0.05, 0.5, dx_m=1e-309)
    with pytest.raises(ValueError, match=r"length_m=1e-300 m is shorter than dx_m"):
        roads.cosine_bump(0.05, 1e-300)
    with pytest.raises(ValueError, match=r"dx_m=0.5 m does not resolve wavelength_m"):
        roads.sine_road(0.01, 1.0, dx_m=0.5)
    with pytest.raises(TypeError, match=r"^speed_m_s = '20'"):
        roads.cosine_bump(0.05).time_series("20", 1e-3, 1.0)
    with pytest.raises(ValueError, match=r"duration_s / dt_s = inf"):
        roads.cosine_bump(0.05).time_series(1.0, 1e-309, 1.0)


# ---------------------------------------------------------------------------- actions
@pytest.mark.parametrize("action", [0.5, 1, np.float32(0.5), np.int64(0), [0.5], [[0.5]],
                                    np.array(0.5), np.array([0.5], np.float32),
                                    np.array([[0.5]]), np.array([1], np.int8), (0.5,)])
def test_a_single_real_action_is_accepted(action):
    a = float(np.asarray(action, float).reshape(-1)[0])
    assert action_to_current(action, "normalised", RANGE) == pytest.approx(
        0.3 + 0.5 * (min(max(a, -1.0), 1.0) + 1.0) * 1.3)


@pytest.mark.parametrize(("action", "error", "message"), [
    (np.array([0.5, 0.5]), ValueError, r"has shape \(2,\)"),
    (np.array([0.5, np.nan]), ValueError, r"has shape \(2,\)"),
    (np.zeros(7, np.float32), ValueError, r"has shape \(7,\)"),
    (np.zeros((1, 2)), ValueError, r"has shape \(1, 2\)"),
    ([], ValueError, r"has shape \(0,\)"),
    (np.array([]), ValueError, r"has shape \(0,\)"),
    ("0.5", TypeError, r"is a str"),
    (["0.5"], TypeError, r"has dtype <U3"),
    (True, TypeError, r"is a bool"),
    (np.array([True]), TypeError, r"has dtype bool"),
    (0.5 + 0.1j, TypeError, r"is a complex"),
    (np.array([0.5 + 0j]), TypeError, r"has dtype complex128"),
    (None, TypeError, r"is a NoneType"),
    ({"a": 0.5}, TypeError, r"is a dict"),
    ([[0.5], [0.1, 0.2]], TypeError, r"is not an array"),
    (np.array([np.nan], np.float32), ValueError, r"is not finite"),
    (math.inf, ValueError, r"is not finite"),
])
def test_a_wrong_action_names_the_field_value_and_what_is_allowed(action, error, message):
    with pytest.raises(error, match=r"^action = .*" + message) as err:
        action_to_current(action, "normalised", RANGE)
    assert "allowed" in str(err.value)


def test_batched_actions_are_strict(env):
    np.testing.assert_allclose(actions_to_currents([[-1.0], [1.0]], 2, "normalised", RANGE),
                               [0.3, 1.6])
    np.testing.assert_allclose(actions_to_currents(np.array([0, 2], np.int32), 2, "amperes",
                                                   RANGE), [0.3, 1.6])
    for bad, error, message in (
            (np.zeros((2, 2)), ValueError, r"^actions = .*has shape \(2, 2\)"),
            (np.zeros(3), ValueError, r"^actions = .*has shape \(3,\)"),
            (np.array([True, False]), TypeError, r"^actions = .*has dtype bool"),
            (["0.1", "0.2"], TypeError, r"^actions = .*has dtype <U3"),
            (np.array([0.1, 1j]), TypeError, r"^actions = .*has dtype complex"),
            ("00", TypeError, r"^actions = '00' is a str"),
            (np.array([0.0, np.nan]), ValueError, r"^actions\[1\] = nan is not finite")):
        with pytest.raises(error, match=message):
            actions_to_currents(bad, 2, "normalised", RANGE)
    # the env reads its action through the same check, before anything is stepped
    env.reset(seed=0)
    t0 = env.system.t.copy()
    with pytest.raises(ValueError, match=r"has shape \(2,\)"):
        env.step(np.array([0.1, np.nan], np.float32))
    np.testing.assert_array_equal(env.system.t, t0)


# --------------------------------------------------------------- physics out of range
def test_a_bottomed_gas_spring_is_flagged():
    assert EVENT_NAMES[EV_GAS_BOTTOMED] == "gas_bottomed" == [
        k for k, v in EVENT_FLAGS.items() if v == EV_GAS_BOTTOMED][0]
    # the smallest gas volume this stroke allows; pushing the wheel 12 cm up (past the
    # bump stop, as a crash would) displaces more than all of it
    env = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=0.05,
                                  damper={"gas_volume_m3": 3.5e-5})
    _, info = env.reset(seed=0)
    assert info["gas_bottomed"] is False
    _, _, _, _, info = env.step(np.array([0.0], np.float32))
    assert info["gas_bottomed"] is False
    env.system.y[0, 2] += 0.12
    _, reward, term, _, info = env.step(np.array([0.0], np.float32))
    assert info["gas_bottomed"] is True and term and np.isfinite(reward)
    vec = SemiActiveQuarterCarVectorEnv(2, fidelity="map", episode_duration_s=0.05,
                                        damper={"gas_volume_m3": 3.5e-5})
    vec.reset(seed=0)
    vec.system.y[1, 2] += 0.12
    infos = vec.step(np.zeros((2, 1), np.float32))[4]
    assert list(infos["gas_bottomed"]) == [False, True]


def test_a_valve_flow_above_the_validated_range_is_flagged():
    """Issue 22.10: info["flow_above_validated"] once the valve flow passes 50 L/min."""
    assert EVENT_NAMES[EV_FLOW_ABOVE_VALIDATED] == "flow_above_validated" == [
        k for k, v in EVENT_FLAGS.items() if v == EV_FLOW_ABOVE_VALIDATED][0]
    env = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=0.05)
    _, info = env.reset(seed=0)
    assert info["flow_above_validated"] is False
    _, _, _, _, info = env.step(np.array([0.0], np.float32))
    assert info["flow_above_validated"] is False
    assert info["valve_flow_m3_s"] < valve_mod.VALID_FLOW_M3_S[1]
    # the body moving up at 3 m/s: the damper extends at about 3 m/s, the valve sees
    # the annulus flow A_ann v, about 127 L/min on the default damper
    d = DamperParams()
    a_ann = math.pi / 4 * (d.piston_diameter_m**2 - d.rod_diameter_m**2)
    assert a_ann * 3.0 > 2 * valve_mod.VALID_FLOW_M3_S[1]
    env.system.y[0, 1] += 3.0
    _, reward, _, _, info = env.step(np.array([0.0], np.float32))
    assert info["flow_above_validated"] is True and np.isfinite(reward)
    vec = SemiActiveQuarterCarVectorEnv(2, fidelity="map", episode_duration_s=0.05)
    vec.reset(seed=0)
    vec.system.y[1, 1] += 3.0
    infos = vec.step(np.zeros((2, 1), np.float32))[4]
    assert list(infos["flow_above_validated"]) == [False, True]


@pytest.mark.parametrize(("kw", "message"), [
    ({"episode_duration_s": 0.0125},
     r"EnvConfig.episode_duration_s = 0.0125 is not a whole number of control periods "
     r"\(12.5 periods of EnvConfig.control_period_s = 0.001 s\); the nearest valid "
     r"durations: 0.012 s and 0.013 s"),
    ({"control_period_s": 5e-3, "episode_duration_s": 2.501},
     r"EnvConfig.episode_duration_s = 2.501 .*nearest valid durations: 2.5 s and 2.505 s"),
    ({"control_period_s": 0.02, "episode_duration_s": 10.01},
     r"EnvConfig.episode_duration_s = 10.01 .*: 10 s and 10.02 s"),
])
def test_an_episode_is_a_whole_number_of_control_periods(kw, message):
    """Issue 22.10: a duration that is not whole periods is refused, not rounded."""
    with pytest.raises(ValueError, match=message):
        EnvConfig(**kw)
    with pytest.raises(ValueError, match=message):
        gym.make(ces_env.ENV_ID, **kw)


def test_whole_period_durations_and_the_presets_are_accepted():
    from ces_env.env.config import whole_periods_s
    from ces_env.env.presets import TASKS

    for dt, dur in ((1e-3, 10.0), (1e-3, 0.3), (1e-3, 0.03), (5e-3, 5.0), (3e-3, 0.3),
                    (1e-4, 1.2345), (0.02, 3600.0)):
        cfg = EnvConfig(control_period_s=dt, episode_duration_s=dur)
        assert cfg.episode_duration_s == dur
    for task in TASKS.values():  # the shipped presets are whole periods
        cfg = task.config()
        assert cfg.episode_duration_s / cfg.control_period_s == pytest.approx(
            round(cfg.episode_duration_s / cfg.control_period_s), rel=1e-12)
    assert whole_periods_s(0.0125) == pytest.approx(0.013, rel=1e-12)
    assert whole_periods_s(0.3) == pytest.approx(0.3, rel=1e-12)  # 299.99999999999994
    assert whole_periods_s(2.501, 5e-3) == pytest.approx(2.505, rel=1e-12)
    assert whole_periods_s(1e-6, 5e-3) == 5e-3
    EnvConfig(control_period_s=5e-3, episode_duration_s=whole_periods_s(2.501, 5e-3))
    with pytest.raises(ValueError, match="control_period_s"):
        whole_periods_s(1.0, 0.0)


def test_the_flow_bench_reports_flows_outside_the_validated_range():
    pilot = ValveModel(pilot_only=True)
    with pytest.warns(ModelValidityWarning, match=r"500 L/min, above the validated 5 L/min"):
        run = pilot.simulate(np.full(20, 1.6), 500 * LPM)
    assert not run.valid and "pilot stage alone" in run.validity[0]
    with pytest.warns(ModelValidityWarning, match=r"above the validated 50 L/min"):
        res = sawtooth_bench(q_max_lpm=80.0, ramp_s=0.02)
    assert res.run.validity
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # inside the range: no warning
        run = ValveModel().simulate(np.full(20, 1.0), 40 * LPM)
    # starting from rest into 40 L/min, the valve's first period takes about 500 substeps
    assert run.valid and 1 <= run.max_substeps_per_period < 1000


def test_a_negative_flow_hits_the_work_budget_quickly_with_the_reason():
    valve = ValveModel()
    start = time.perf_counter()
    with pytest.warns(ModelValidityWarning, match="uniflow"):
        with pytest.raises(IntegrationError) as err:
            valve.simulate(np.full(200, 1.0), -30 * LPM)
    assert time.perf_counter() - start < 5.0
    budget = work_budget(1e-3, 1e-3)
    assert (f"integration needed more than {budget} substeps over dt = 0.001 s; the inputs "
            "are probably outside the model's range") in str(err.value)


def test_the_work_budget_of_a_workspace_and_the_env_failure():
    import numba

    @numba.njit
    def rhs(t, y, args, dydt):
        dydt[0] = -1.0e4 * (y[0] - math.cos(1.0e3 * t))

    @numba.njit
    def no_projection(y, args):
        return 0

    for budget, want in ((5, STATUS_WORK_BUDGET), (None, 0)):
        work, iwork = ros2_workspace(1, max_substeps=budget)
        stats = np.zeros(5, dtype=np.int64)
        y = np.zeros(1)
        status, _ = ros2_advance_ws(rhs, no_projection, None, 0.0, y, 0.01, 1e-3, (0.0,),
                                    np.ones(1), 1e-3, 1e-3, 10, stats, work, iwork)
        assert status == want
        assert stats[4] == 5 if budget else 5 < stats[4] <= work_budget(0.01, 1e-3, 1e-3, 1e-3)
    env = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=0.05)
    env.reset(seed=0)
    env.step(np.array([1.0], np.float32))
    env.system.work[0, WS_MAX_SUBSTEPS] = 1  # this car may take one substep per period
    env.system.y[0, 1] = 2.0  # and gets a kick of 2 m/s to the body
    _, reward, term, _, info = env.step(np.array([1.0], np.float32))
    assert term and np.isfinite(reward)
    assert info["failure"].startswith("integration: integration needed more than")
    assert "outside the model's range" in info["failure"]


# ------------------------------------------------------------------ the docs and code
def test_docs_and_code_agree_on_the_clocks():
    # the dynamic default substep is the valve's max_substep_s, 1 ms (not 0.5 ms)
    assert QuarterCarSystem(fidelity="dynamic").physics_substep_s == 1e-3
    assert ValveParams().numerics.max_substep_s == 1e-3
    for doc in (EnvConfig.__doc__, SystemNumerics.__doc__):
        assert "0.5 ms" not in doc and "(1 ms)" in doc
    # the control period's documented range is the one EnvConfig enforces, and the
    # environment builds at its upper end (the Wk filter's 50 Hz)
    assert "In [1e-4, 0.02]" in " ".join(EnvConfig.__doc__.split())
    SemiActiveQuarterCarEnv(fidelity="map", control_period_s=0.02, episode_duration_s=0.1)
