"""Episode ends, driven to each documented one (issue 13).

The class docstring of :class:`ces_env.env.single.SemiActiveQuarterCarEnv` (*Episode end*):
truncated after ``episode_duration_s``; terminated only on physical failure, an end-stop
rubber crushed by more than 40 mm or an integration that diverged (``info["failure"]``
says which; the last finite state is kept).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env.physics.layout import C_MS, NUM_ATOL, NUM_RTOL

#: Crush depth beyond the clearance that ends an episode [m] (env docstring: 40 mm).
CRUSH_M = 0.040


def _drive(env, action: float = -1.0, max_steps: int = 100_000) -> list[tuple]:
    """Step with a constant action until the episode ends; every step's 5-tuple."""
    steps = []
    for _ in range(max_steps):
        out = env.step(np.array([action], np.float32))
        steps.append(out)
        if out[2] or out[3]:
            return steps
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("fidelity, dt, duration", [
    ("map", 1e-3, 0.2), ("map", 4e-3, 0.2), ("linear", 2e-3, 0.1), ("dynamic", 1e-3, 0.05)])
def test_time_limit_truncates_after_the_episode_duration(fidelity, dt, duration):
    env = gym.make(ces_env.ENV_ID, fidelity=fidelity, control_period_s=dt,
                   episode_duration_s=duration)
    for seed in (0, 1):  # a second episode after reset ends alike
        env.reset(seed=seed)
        steps = _drive(env, action=0.0)
        assert len(steps) == round(duration / dt)
        assert not any(s[2] for s in steps)  # never terminated
        assert [s[3] for s in steps] == [False] * (len(steps) - 1) + [True]
        info = steps[-1][4]
        assert info["time_s"] == pytest.approx(duration, rel=1e-9)
        assert info["failure"] is None
        assert np.isfinite(steps[-1][1])
        with pytest.raises(RuntimeError, match="reset"):  # the episode has ended
            env.step(np.array([0.0], np.float32))


def test_crushed_bump_stop_terminates():
    """A 25 cm bump, 1 m long, at 20 m/s on the softest setting drives the wheel 40 mm into
    the bump rubber (measured: 103 mm of compression at the 60 mm clearance)."""
    env = gym.make(ces_env.ENV_ID, fidelity="map", episode_duration_s=2.0,
                   road={"kind": "bump", "event_height_m": 0.25, "event_length_m": 1.0,
                         "speed_m_s": 20.0})
    env.reset(seed=0)
    steps = _drive(env)
    limit = -(env.unwrapped.config.damper.bump_clearance_m + CRUSH_M)
    *before, (obs, reward, term, trunc, info) = steps
    assert term and not trunc
    assert info["failure"].startswith("end stop crushed")
    assert info["deflection_m"] < limit and info["bump_stop"]
    # it ends at the first step past the limit, not later, and well before the time limit
    assert all(s[4]["deflection_m"] >= limit for s in before)
    assert all(not s[2] and not s[3] for s in before)
    assert len(steps) < env.unwrapped.n_steps
    assert np.isfinite(reward) and np.all(np.isfinite(obs))


def test_crushed_rebound_stop_terminates():
    """A 30 cm drop at 20 m/s with soft rebound rubbers (2 kN/m) lets the wheel hang 40 mm
    into the rebound rubber (the default 50 kN/m rubbers hold it at 96 mm, inside)."""
    env = gym.make(ces_env.ENV_ID, fidelity="map", episode_duration_s=2.0,
                   damper={"stop_rate_n_per_m": 2.0e3},
                   road={"kind": "step", "event_height_m": -0.3, "event_length_m": 0.5,
                         "speed_m_s": 20.0})
    env.reset(seed=0)
    steps = _drive(env)
    limit = env.unwrapped.config.damper.rebound_clearance_m + CRUSH_M
    *before, (_, _, term, trunc, info) = steps
    assert term and not trunc
    assert info["failure"].startswith("end stop crushed")
    assert info["deflection_m"] > limit and info["rebound_stop"]
    assert all(s[4]["deflection_m"] <= limit for s in before)


def _break_the_integrator(env) -> dict:
    """Make the integration fail the way a diverging one ends, with its step size shrinking
    below the minimum: every parameter of the configuration is validated, so no
    configuration does; the integrator's tolerances in the compiled settings are set to
    1e-300, an error control that no substep can meet.  Returns the settings to restore."""
    static = env.unwrapped.system._static
    saved = {k: float(static[k]) for k in (NUM_ATOL, NUM_RTOL)}
    static[NUM_ATOL] = static[NUM_RTOL] = 1e-300
    return saved


@pytest.mark.parametrize("fidelity", ["dynamic", "map", "linear"])
def test_failed_integration_terminates_and_keeps_the_last_finite_state(fidelity):
    env = gym.make(ces_env.ENV_ID, fidelity=fidelity, episode_duration_s=0.5)
    env.reset(seed=0)
    for _ in range(20):
        obs, _, _, _, info = env.step(np.array([0.0], np.float32))
    sysm = env.unwrapped.system
    y_before = sysm.y.copy()
    saved = _break_the_integrator(env)
    obs2, reward, term, trunc, info2 = env.step(np.array([0.0], np.float32))
    assert term and not trunc
    assert info2["failure"].startswith("integration: integrator step size fell below")
    # no substep was accepted: the kept state is the one the step started from, and the
    # observation, the truth and the reward are those of that finite state
    np.testing.assert_array_equal(sysm.y, y_before)
    np.testing.assert_array_equal(obs2, obs)
    assert info2["deflection_m"] == info["deflection_m"]
    assert np.isfinite(info2["damper_force_n"]) and np.isfinite(reward)
    assert reward == pytest.approx(sum(info2["rewards"].values()))
    # the episode has ended: stepping on is refused until a reset
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], np.float32))
    for k, v in saved.items():
        sysm._static[k] = v
    env.reset(seed=0)
    _, r, term, _, info = env.step(np.array([0.0], np.float32))
    assert not term and info["failure"] is None and np.isfinite(r)


def test_a_non_finite_state_terminates_with_a_finite_reward():
    """A body mass of 1e-300 kg (edited into the compiled parameters) makes the body's
    acceleration overflow: the integration diverges and the outputs are not finite; the
    episode terminates and the learner still gets a finite reward."""
    env = gym.make(ces_env.ENV_ID, fidelity="dynamic", episode_duration_s=0.5)
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([0.0], np.float32))
    env.unwrapped.system.cp[0, C_MS] = 1e-300
    obs2, reward, term, trunc, info = env.step(np.array([0.0], np.float32))
    assert term and not trunc
    assert info["failure"].startswith("integration: integrator diverged")
    assert np.isfinite(reward) and all(np.isfinite(v) for v in info["rewards"].values())
    np.testing.assert_array_equal(obs2, obs)


def test_a_diverged_car_of_a_batch_terminates_alone():
    """Batched: the failed car terminates, the others are still advanced."""
    vec = gym.make_vec(ces_env.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                       fidelity="dynamic", episode_duration_s=0.5)
    vec.reset(seed=0)
    a = np.zeros((2, 1), np.float32)
    for _ in range(10):
        vec.step(a)
    vec.unwrapped.system.cp[1, C_MS] = 1e-300
    t0 = vec.unwrapped.system.t.copy()
    _, rew, term, trunc, infos = vec.step(a)
    assert list(term) == [False, True] and not trunc.any()
    assert np.isfinite(rew[0])
    assert vec.unwrapped.system.t[0] == pytest.approx(t0[0] + 1e-3)
    assert vec.unwrapped.system.t[1] == t0[1]  # not advanced
    assert infos["failure"][1].startswith("integration")
    assert not infos["failure"][0]  # no failure (the vector info fills it with "")
