"""The Gymnasium environment: API contract, determinism, configuration, batching."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env.env.config import EnvConfig
from ces_env.physics.layout import F_SPEED
from ces_env.roads import cosine_bump

ENV_ID = "ces_env/SemiActiveQuarterCar-v1"


def make(**kw):
    kw.setdefault("fidelity", "map")
    kw.setdefault("episode_duration_s", 0.2)
    return gym.make(ENV_ID, **kw)


def test_registered_under_both_ids_and_idempotent():
    import importlib

    importlib.reload(ces_env)  # registering twice must not raise or warn
    assert ENV_ID in gym.registry
    env = gym.make("ces_env:ces_env/SemiActiveQuarterCar-v1", fidelity="linear",
                   episode_duration_s=0.05)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("fidelity", ["map", "dynamic", "linear"])
def test_gymnasium_check_env(fidelity):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, fidelity=fidelity, episode_duration_s=0.1).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def test_stable_baselines3_check_env_without_warnings():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(ENV_ID, fidelity="map", episode_duration_s=0.1).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(env, warn=True)
    msgs = [str(w.message) for w in caught]
    assert not msgs, msgs


def _rollout(env, seed, n=50):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs]
    rewards = []
    for _ in range(n):
        obs, r, *_ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        out.append(obs)
        rewards.append(r)
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("fidelity", ["map", "dynamic"])
def test_same_seed_same_episode_new_seed_new_road(fidelity):
    a = _rollout(make(fidelity=fidelity), 7)
    b = _rollout(make(fidelity=fidelity), 7)
    c = _rollout(make(fidelity=fidelity), 8)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_pickle_round_trip_reproduces_reset_and_step():
    env = make(fidelity="dynamic").unwrapped
    env.reset(seed=3)
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.3], np.float32)
    o1, r1, *_ = env.step(a)
    o2, r2, *_ = clone.step(a)
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2
    np.testing.assert_array_equal(env.reset(seed=4)[0], clone.reset(seed=4)[0])


def test_actions_are_clipped_and_nan_raises():
    env = make().unwrapped
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([5.0], np.float32))
    assert info["current_command_a"] == pytest.approx(1.6)
    _, _, _, _, info = env.step(np.array([-5.0], np.float32))
    assert info["current_command_a"] == pytest.approx(0.3)
    _, _, _, _, info = env.step(np.array([0.0], np.float32))
    assert info["current_command_a"] == pytest.approx(0.95)
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="not finite"):
            env.step(np.array([bad], np.float32))
    amps = make(action_mode="amperes").unwrapped
    amps.reset(seed=0)
    assert amps.action_space.low[0] == pytest.approx(0.3)
    _, _, _, _, info = amps.step(np.array([1.2], np.float32))
    assert info["current_command_a"] == pytest.approx(1.2)
    _, _, _, _, info = amps.step(np.array([9.0], np.float32))
    assert info["current_command_a"] == pytest.approx(1.6)


def test_unknown_and_bad_settings_raise():
    with pytest.raises(ValueError, match="no field 'speed'"):
        make(road={"speed": 10.0})
    with pytest.raises(ValueError, match="no field 'fidelty'"):
        make(fidelty="map")
    with pytest.raises(ValueError, match=r"speed_m_s = 100.0 is outside .*\[0.5, 60.0\]"):
        make(road={"speed_m_s": 100.0})
    with pytest.raises(ValueError, match="road_class"):
        make(road={"road_class": "Z"})
    with pytest.raises(ValueError, match=r"EnvConfig.sensors.names\[1\] = 'lidar' is not one of"):
        make(sensors={"names": ("body_acceleration", "lidar")})
    env = make().unwrapped
    with pytest.raises(ValueError, match="reset option 'class'"):
        env.reset(seed=0, options={"class": "D"})
    # nested override keeps the other defaults
    cfg = EnvConfig().replace(road={"road_class": "D"})
    assert cfg.road.road_class == "D" and cfg.road.speed_m_s == 20.0
    assert EnvConfig().sensors.noise_std is not EnvConfig().sensors.noise_std


def test_truncation_termination_and_reward_terms():
    env = make(episode_duration_s=0.05)
    env.reset(seed=1)
    for k in range(50):
        obs, r, term, trunc, info = env.step(np.array([0.0], np.float32))
        assert not term
        assert trunc == (k == 49)
        assert r == pytest.approx(sum(info["rewards"].values()))
        assert all(v <= 0 for v in info["rewards"].values())
    for key in ("damper_force_n", "tyre_load_n", "deflection_m", "current_a",
                "valve_pressure_drop_pa", "cavitation", "bump_stop", "tyre_liftoff"):
        assert key in info
    assert info["failure"] is None


def test_reset_options_pin_road_class_speed():
    env = make(episode_duration_s=0.1).unwrapped
    bump = cosine_bump(0.04, 0.5)
    _, info = env.reset(seed=0, options={"road": bump, "speed_m_s": 10.0})
    assert env._road is bump and env.system.envf[0, F_SPEED] == 10.0
    env.reset(seed=0, options={"road_class": "E"})
    rough = np.std(env._road.heights_m)
    env.reset(seed=0, options={"road_class": "A"})
    assert np.std(env._road.heights_m) < rough / 10  # 4 classes = 16x in PSD, 4x in std^2


def test_dynamic_info_has_valve_internals_and_map_does_not():
    dyn = make(fidelity="dynamic").unwrapped
    _, info = dyn.reset(seed=0)
    assert "main_lift_m" in info and "pilot_lift_m" in info
    mp = make().unwrapped
    _, info = mp.reset(seed=0)
    assert "main_lift_m" not in info


def test_sensor_options():
    env = make(sensors={"names": ("body_acceleration", "deflection"),
                        "noise_std": {"body_acceleration": 0.5},
                        "quantisation": {"deflection": 1e-3},
                        "preview_distances_m": (1.0, 2.0)}).unwrapped
    obs, _ = env.reset(seed=0)
    assert env.observation_names == ("body_acceleration", "deflection", "preview_1m",
                                     "preview_2m")
    obs, *_ = env.step(np.array([0.0], np.float32))
    assert obs.shape == (4,)
    assert abs(obs[1] / 1e-3 - round(obs[1] / 1e-3)) < 1e-3
    delayed = make(sensors={"names": ("current",), "delay_steps": 5},
                   initial_current_a=0.3).unwrapped
    delayed.reset(seed=0)
    seen = [delayed.step(np.array([1.0], np.float32))[0][0] for _ in range(8)]
    assert seen[0] == pytest.approx(0.3)  # the delayed reading still shows the old current


def test_render_rgb_array():
    env = make(render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.0], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # not a blank picture


@pytest.mark.parametrize("fidelity", ["map", "dynamic"])
def test_minimal_info_is_a_documented_subset_with_the_same_trajectory(fidelity):
    """``info_mode="minimal"``: every step's info has exactly MINIMAL_INFO_KEYS, a subset
    of the full info with the same values; observations, rewards and ends identical
    (the same physics, only less is copied out); a pickled env keeps the mode."""
    from ces_env.env.config import MINIMAL_INFO_KEYS
    full = make(fidelity=fidelity, episode_duration_s=0.1)
    lean = make(fidelity=fidelity, episode_duration_s=0.1, info_mode="minimal")
    _, i_full = full.reset(seed=5)
    _, i_lean = lean.reset(seed=5)
    assert set(MINIMAL_INFO_KEYS) <= set(i_full)
    assert i_lean.keys() == i_full.keys()  # reset: the full info
    lean = pickle.loads(pickle.dumps(lean))
    for k in range(100):
        a = np.array([np.sin(k / 7.0)], np.float32)
        o1, r1, te1, tr1, i1 = full.step(a)
        o2, r2, te2, tr2, i2 = lean.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
        assert tuple(i2) == MINIMAL_INFO_KEYS
        assert {key: i1[key] for key in MINIMAL_INFO_KEYS} == i2
    assert tr1  # the episode ran to its end


@pytest.mark.parametrize("kw", [dict(fidelity="dynamic"), dict(damper_temperature_c=60.0)])
def test_full_info_has_the_documented_keys_each_with_its_value(kw):
    """The step's info, key by key (the class docstring's list, in its order): the truth
    outputs, then the derived entries; a value shifted onto the wrong key shows here."""
    from ces_env.env.shell import REWARD_TERMS
    from ces_env.physics.system import OUTPUT_NAMES
    from ces_env.physics.system_kernel import EVENT_NAMES
    env = make(**kw).unwrapped
    env.reset(seed=2)
    for _ in range(3):
        *_, info = env.step(np.array([0.4], np.float32))
    keys = list(info)
    n_truth = len(env.batch.truth_names)
    assert keys[:n_truth] == list(env.batch.truth_names)
    assert set(keys[:n_truth]) <= set(OUTPUT_NAMES)
    assert keys[n_truth:n_truth + 3] == ["weighted_body_acceleration_m_s2",
                                         "current_command_a", "time_s"]
    flags = sorted(EVENT_NAMES.items())
    assert keys[n_truth + 3:n_truth + 3 + len(flags)] == [n for _, n in flags]
    rest = keys[n_truth + 3 + len(flags):]
    thermal = "damper_temperature_c" in kw
    assert rest == ["rewards", "failure"] + (["damper_temperature_c"] if thermal else [])
    assert info["current_command_a"] == env.action_to_current(np.float32(0.4))
    assert info["time_s"] == pytest.approx(3 * env.dt)
    assert all(type(info[n]) is bool for _, n in flags)
    assert tuple(info["rewards"]) == tuple(REWARD_TERMS)
    assert info["failure"] is None
    assert info["deflection_m"] == env.system.out[0, OUTPUT_NAMES.index("deflection_m")]
    if thermal:
        assert info["damper_temperature_c"] == pytest.approx(60.0)


def test_info_mode_is_checked():
    with pytest.raises(ValueError, match="info_mode"):
        EnvConfig(info_mode="lean")
    with pytest.raises(ValueError, match="info_mode.*render_mode"):
        make(info_mode="minimal", render_mode="rgb_array")


def test_integrator_option_reaches_the_physics_and_is_validated():
    """``EnvConfig.integrator``: None keeps ROS2 (the id's behaviour), ``"ros3"`` runs the
    third-order kernels, anything else is refused by name."""
    import gymnasium as gym

    import ces_env
    from ces_env.common.validation import ValidationError

    kw = {"fidelity": "linear", "episode_duration_s": 0.05}
    assert gym.make(ces_env.ENV_ID, **kw).unwrapped.batch.system.method == "ros2"
    env = gym.make(ces_env.ENV_ID, integrator="ros3", **kw)
    assert env.unwrapped.batch.system.method == "ros3"
    env.reset(seed=0)
    env.step(env.action_space.sample())
    with pytest.raises(ValidationError, match="integrator"):
        gym.make(ces_env.ENV_ID, integrator="rk4", **kw)


def test_full_car_integrator_option_is_validated():
    """``FullCarConfig.integrator``: ``"ros3"`` needs the partitioned coupling; other
    values are refused by name."""
    from ces_env.common.validation import ValidationError
    from ces_env.env.full_car_config import FullCarConfig

    assert FullCarConfig(integrator="ros3").integrator == "ros3"
    with pytest.raises(ValidationError, match="FullCarConfig.integrator.*partitioned"):
        FullCarConfig(coupling="monolithic", integrator="ros3")
    with pytest.raises(ValidationError, match="integrator"):
        FullCarConfig(integrator="rk4")
