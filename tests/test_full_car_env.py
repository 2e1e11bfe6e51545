"""Issue 25: the full-car environment ``ces_env/SemiActiveFullCar-v1`` and its vector form.

Checks: both environment checkers pass (Gymnasium's, stable-baselines3's, warnings as
errors); a seed reproduces an episode and another seed draws another road; the heave,
pitch and roll channels derived from the three body accelerometers equal the body's
accelerations (the rigid-body kinematics inverted); a road the same left and right with
equal actions shows no roll in the roll channel while a one-sided bump does; the ESC
channels equal the hand formula ``a_y + g phi``; the batched environment equals N single
ones step by step across autoresets; the reward parts sum to the reward and the comfort
part equals the ISO 2631-1 vibration total value rebuilt offline (``weight_signal``,
scipy's ``sosfilt``); bad configurations and actions are refused naming the field; every
info key is documented in docs/environment.md.  One fidelity (``map``, the default) and
episodes of at most 1 s: the full-car kernel compiles once (cold cache, tens of seconds).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env.env.full_car import SemiActiveFullCarEnv, SemiActiveFullCarVectorEnv
from ces_env.env.full_car_config import FullCarConfig
from ces_env.metrics import weight_signal
from ces_env.physics.car import GRAVITY_M_S2

# Every test here steps the compiled full car, whose kernel compiles for tens of seconds
# from a cold numba cache (more than the fast suite's five-minute budget can hold on two
# cores): the module runs in `make test-slow`.
pytestmark = pytest.mark.slow

ID = ces_env.FULL_CAR_ENV_ID
SHORT = {"episode_duration_s": 0.1}
DOCS = Path(__file__).resolve().parents[1] / "docs" / "environment.md"


def test_registered_with_a_vector_entry_point():
    assert ID == "ces_env/SemiActiveFullCar-v1"
    env = gym.make(ID, **SHORT)
    assert env.action_space.shape == (4,)
    assert float(env.action_space.low[0]) == -1.0 and float(env.action_space.high[0]) == 1.0
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    venv = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    assert isinstance(venv.unwrapped, SemiActiveFullCarVectorEnv)
    assert venv.reset(seed=0)[0].shape == (2, 21)


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(SemiActiveFullCarEnv(**SHORT), skip_render_check=True)


def test_stable_baselines3_check_env_without_warnings():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(SemiActiveFullCarEnv(**SHORT), warn=True)
    assert not [str(w.message) for w in caught]


def _episode(env, seed, n=30):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(7)
    out, rewards = [obs], []
    for _ in range(n):
        obs, r, *_ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        out.append(obs)
        rewards.append(r)
    return np.array(out), np.array(rewards)


def test_a_seed_reproduces_an_episode_and_another_draws_another_road():
    noisy = {"sensors": {"noise_std": {"body_acceleration": 0.05, "deflection": 1e-4}}}
    a = _episode(SemiActiveFullCarEnv(**noisy), 3)
    b = _episode(SemiActiveFullCarEnv(**noisy), 3)
    c = _episode(SemiActiveFullCarEnv(**noisy), 4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])


@pytest.fixture(scope="module")
def left_bump():
    """A 5 cm bump on the left track only, 1 s at 20 m/s, equal actions."""
    env = SemiActiveFullCarEnv(episode_duration_s=1.0, road={"kind": "event",
                                                               "event_side": "left"})
    env.reset(seed=0)
    rows = [env.step(np.full(4, 0.2, np.float32)) for _ in range(env.n_steps)]
    return env, rows


def test_derived_body_channels_invert_the_accelerometer_kinematics(left_bump):
    env, rows = left_bump
    names = env.observation_names
    for obs, _, _, _, info in rows:
        for k, key in enumerate(("heave_acceleration_m_s2", "pitch_acceleration_rad_s2",
                                 "roll_acceleration_rad_s2")):
            assert names[k] == key
            assert obs[k] == pytest.approx(info[key], rel=1e-5, abs=1e-5)
    assert max(abs(r[0][2]) for r in rows) > 0.5  # the one-sided bump rolls the body


def test_a_symmetric_road_with_equal_actions_shows_no_roll():
    env = SemiActiveFullCarEnv(episode_duration_s=1.0, road={"kind": "event",
                                                               "event_side": "both"})
    env.reset(seed=0)
    roll = heave = 0.0
    for _ in range(env.n_steps):
        obs, *_ = env.step(np.full(4, 0.2, np.float32))
        roll = max(roll, abs(float(obs[2])))
        heave = max(heave, abs(float(obs[0])))
    assert heave > 1.0  # the bump is felt
    assert roll < 1e-6 * heave


def test_esc_channels_read_the_manoeuvre_plus_the_tilt():
    env = SemiActiveFullCarEnv(episode_duration_s=2.0, manoeuvre="step_steer",
                               road={"kind": "flat"})
    env.reset(seed=0)
    for _ in range(env.n_steps):
        obs, _, _, _, info = env.step(np.zeros(4, np.float32))
    i = env.observation_names.index("lateral_acceleration_m_s2")
    want = info["lateral_acceleration_m_s2"] + GRAVITY_M_S2 * info["roll_rad"]
    assert info["lateral_acceleration_m_s2"] > 0.5 and info["roll_rad"] > 0.0
    assert obs[i] == pytest.approx(want, rel=1e-5)


def test_reward_parts_sum_and_comfort_is_the_vibration_total_value(left_bump):
    env, rows = left_bump
    cfg = env.config
    x, y, _ = cfg.driver_seat_position_m
    az, roll, pitch, comfort = [], [], [], []
    for _, r, _, _, info in rows:
        assert sum(info["rewards"].values()) == pytest.approx(r, rel=1e-12, abs=1e-15)
        az.append(info["heave_acceleration_m_s2"] - x * info["pitch_acceleration_rad_s2"]
                  + y * info["roll_acceleration_rad_s2"])
        roll.append(info["roll_acceleration_rad_s2"])
        pitch.append(info["pitch_acceleration_rad_s2"])
        comfort.append(info["rewards"]["comfort"])
        f = info["tyre_force_dynamic_n"] / np.asarray(cfg.car.static_wheel_loads_n)
        assert info["rewards"]["road_holding"] == pytest.approx(-np.mean(f ** 2), rel=1e-9)
    fs = 1.0 / cfg.control_period_s
    wz, wr, wp = (weight_signal(np.array(s), fs, k) for s, k in
                  ((az, "Wk"), (roll, "We"), (pitch, "We")))
    a_v2 = wz ** 2 + (0.63 * wr) ** 2 + (0.40 * wp) ** 2  # ISO 2631-1 clause 8.2.3
    np.testing.assert_allclose(comfort, -a_v2, rtol=1e-6, atol=1e-12)


def test_the_vector_env_equals_single_envs_step_by_step():
    n = 2
    venv = SemiActiveFullCarVectorEnv(n, **SHORT)
    singles = [SemiActiveFullCarEnv(**SHORT) for _ in range(n)]
    obs, infos = venv.reset(seed=11)
    assert np.array_equal(obs, np.stack([s.reset(seed=11 + j)[0]
                                         for j, s in enumerate(singles)]))
    assert infos["_deflection_m"].all() and infos["deflection_m"].shape == (n, 4)
    rng = np.random.default_rng(1)
    for _ in range(45):  # two autoresets
        act = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        obs, rew, term, trunc, infos = venv.step(act)
        for j, s in enumerate(singles):
            if s._done:
                want, r, te, tr = s.reset()[0], 0.0, False, False
            else:
                want, r, te, tr, info = s.step(act[j])
                assert infos["reward_comfort"][j] == info["rewards"]["comfort"]
                assert np.array_equal(infos["tyre_load_n"][j], info["tyre_load_n"])
            assert np.array_equal(obs[j], want)
            assert (rew[j], term[j], trunc[j]) == (r, te, tr)


@pytest.mark.parametrize(("overrides", "field"), [
    ({"fidelity": "exact"}, "FullCarConfig.fidelity"),
    ({"control_period_s": 0.05}, "FullCarConfig.control_period_s"),
    ({"episode_duration_s": 0.1234}, "FullCarConfig.episode_duration_s"),
    ({"road": {"kind": "gravel"}}, "FullCarConfig.road.kind"),
    ({"road": {"kind": "event", "event_kind": "bump", "event_height_m": -0.02}},
     "FullCarConfig.road.event_height_m"),
    ({"sensors": {"noise_std": {"gyro": 0.1}}}, "FullCarConfig.sensors.noise_std['gyro']"),
    ({"manoeuvre": "drift"}, "FullCarConfig.manoeuvre"),
    ({"manoeuvre": "double_lane_change", "manoeuvre_level_m_s2": 3.0},
     "FullCarConfig.manoeuvre_level_m_s2"),
    ({"manoeuvre": "braking", "manoeuvre_level_m_s2": 14.0, "road": {"speed_m_s": 5.0}},
     "FullCarConfig.manoeuvre_level_m_s2"),
    ({"driver_seat_position_m": (0.0, 0.4)}, "FullCarConfig.driver_seat_position_m"),
    ({"wheels": 3}, "FullCarConfig has no field 'wheels'"),
])
def test_bad_configuration_names_the_field(overrides, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        FullCarConfig().replace(**overrides)


def test_bad_actions_and_options_are_refused():
    env = SemiActiveFullCarEnv(**SHORT)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(TypeError, match="dtype"):
        env.step(np.array(["a"] * 4))
    with pytest.raises(ValueError, match="current_a"):
        env.reset(options={"current_a": 5.0})
    with pytest.raises(ValueError, match="not one of"):
        env.reset(options={"wind": 1.0})
    lo, hi = env.current_range_a
    np.testing.assert_allclose(env.action_to_currents([-1, 1, 0, 2]),
                               [lo, hi, 0.5 * (lo + hi), hi])  # linear, clipped


def test_every_info_key_is_documented(left_bump):
    env, rows = left_bump
    text = DOCS.read_text()
    section = text[text.index("## Full car"):]
    keys = set(rows[-1][4]) | set(env.reset(seed=0)[1])
    missing = sorted(k for k in keys if f"`{k}`" not in section)
    assert not missing, missing
    for name in env.observation_names:
        assert f"`{name}`" in section, name
