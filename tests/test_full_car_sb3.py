"""Issue 25: the full car under stable-baselines3 (:class:`ces_env.env.sb3.FullCarVecEnv`).

Checks: the batched adapter equals SB3's own ``DummyVecEnv`` over N single full-car
environments seeded alike, bit for bit, observations, rewards, dones, the per-corner
``info_keys`` and the ``terminal_observation`` / ``TimeLimit.truncated`` of episodes that
end inside the run (reset in the step, as ``DummyVecEnv`` does); SB3's wrappers
(``VecCheckNan`` raising, ``VecMonitor``, ``VecNormalize``) and PPO run on it; seeds and
per-car reset options are checked before any car is touched.  Short episodes (0.05 s).
"""

from __future__ import annotations

import numpy as np
import pytest

import ces_env

# The full car's compiled kernel compiles for tens of seconds from a cold numba cache: the
# module runs in `make test-slow`.
pytestmark = pytest.mark.slow
sb3 = pytest.importorskip("stable_baselines3")

ID = ces_env.FULL_CAR_ENV_ID
SHORT = {"episode_duration_s": 0.05}


def test_batched_adapter_equals_dummy_vec_env_across_resets():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ces_env.env.full_car import SemiActiveFullCarEnv
    from ces_env.env.sb3 import FullCarVecEnv, make_sb3_vec_env

    n, keys = 3, ("tyre_force_dynamic_n", "vibration_total_value_m_s2", "reward_comfort")
    ours = make_sb3_vec_env(ID, num_envs=n, seed=11, info_keys=keys, **SHORT)
    assert isinstance(ours, FullCarVecEnv) and ours.action_space.shape == (4,)
    ref = DummyVecEnv([lambda: SemiActiveFullCarEnv(**SHORT) for _ in range(n)])
    ref.seed(11)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(25):  # 10 steps an episode: two resets inside the run
        a = rng.uniform(-1.2, 1.2, (n, 4)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for a1, a2 in zip(i1, i2, strict=True):
            np.testing.assert_array_equal(a1["tyre_force_dynamic_n"],
                                          a2["tyre_force_dynamic_n"])
            assert a1["vibration_total_value_m_s2"] == a2["vibration_total_value_m_s2"]
            assert a1["reward_comfort"] == a2["rewards"]["comfort"]
            assert ("terminal_observation" in a1) == ("terminal_observation" in a2)
            if "terminal_observation" in a2:
                ended += 1
                np.testing.assert_array_equal(a1["terminal_observation"],
                                              a2["terminal_observation"])
                assert a1["TimeLimit.truncated"] is a2["TimeLimit.truncated"] is True
    assert ended == 2 * n


def test_sb3_wrappers_and_ppo_run_on_it():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor, VecNormalize

    from ces_env.env.sb3 import make_sb3_vec_env

    venv = VecNormalize(VecMonitor(VecCheckNan(make_sb3_vec_env(ID, 2, seed=0, **SHORT),
                                               raise_exception=True)))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0,
                device="cpu")
    model.learn(64)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 4)
    assert venv.venv.venv.venv.get_attr("num_envs") == [2, 2]


def test_seeds_and_options_are_checked_before_a_car_is_touched():
    from ces_env.env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(ID, 2, **SHORT)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 4), np.float32))
    for bad in (True, 0.5, -1):
        with pytest.raises((TypeError, ValueError), match=r"^seed = "):
            venv.seed(bad)
    venv.seed(3)
    venv.set_options([{}, {"current_a": 9.0}])
    states = [r.bit_generator.state for r in venv.venv.rngs]
    with pytest.raises(ValueError, match="current_a"):
        venv.reset()
    assert [r.bit_generator.state for r in venv.venv.rngs] == states
    venv.set_options([{"road_class": "D"}, {}])
    ref = make_sb3_vec_env(ID, 2, seed=3, **SHORT)
    first = venv.reset()
    np.testing.assert_array_equal(first[1], ref.reset()[1])  # car 1: same seed, no option
    assert venv.batch.roads[0] is not None
    with pytest.raises(ValueError, match="info_keys"):
        make_sb3_vec_env(ID, 1, info_keys=("nope",), **SHORT)
