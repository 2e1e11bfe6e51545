"""The residual policy on the tuned skyhook (issue 21: controllers.observers.SkyhookResidual).

A residual of zero must *be* the law the comparison tables call ``skyhook[sensors]``
(checked against the harness playing that law, which shares no code path with the
wrapper's action arithmetic), the sum is clipped only to the action box, and the
harness plays a residual bundle exactly as training played it.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import evaluate
from controllers.observers import OBSERVATION_WRAPPERS, RoughnessObservation, SkyhookResidual
from training.evaluate import compare_controllers, goal_scenarios

COMFORT = "ces_env/SemiActiveQuarterCar-Comfort-v1"


@pytest.fixture(scope="module")
def scenario():
    """The agents' training period (5 ms) on the map valve, class C at 20 m/s, 2 s."""
    return goal_scenarios(COMFORT, {}, fidelity="map", duration_s=2.0, control_period_s=5e-3,
                          discard_s=0.0, roads=(("C-20mps", "C", 20.0),))[0]


def _residual_env(scenario):
    env = scenario.make_env()
    return SkyhookResidual(type(env)(env.config.replace(action_mode="normalised")))


def test_zero_residual_is_the_tuned_skyhook_on_production_sensors(scenario):
    res = evaluate(compare_controllers(["skyhook[sensors]"]), scenario, [40_123],
                   keep_series=True, processes=1)
    law = np.asarray(next(iter(res.series.values()))["current_command_a"])
    env = _residual_env(scenario)
    obs, _ = env.reset(seed=40_123)
    got, priors = [], []
    done = False
    while not done:
        priors.append(float(obs[-1]))
        obs, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        got.append(info["current_command_a"])
        done = term or trunc
    assert len(got) == len(law) == 400
    # float32 actions: the currents agree to the action's rounding (1.3 A span / 2^24)
    np.testing.assert_allclose(got, law, atol=2e-5)
    assert np.ptp(law) > 0.5  # the law switches: the check is not a constant
    # the appended observation is the prior's action, in the env's action units
    u = env.unwrapped
    i = [u.action_to_current(np.array([a], np.float32)) for a in priors]
    np.testing.assert_allclose(np.asarray(i, float).reshape(-1), law, atol=2e-5)


def test_the_sum_is_clipped_to_the_action_box_only(scenario):
    env = _residual_env(scenario)
    env.reset(seed=1)
    env.prior_action = np.array([0.8], np.float32)
    np.testing.assert_array_equal(env.combine([0.5]), [1.0])
    np.testing.assert_array_equal(env.combine([-0.3]), np.float32([0.8 - 0.3]))
    np.testing.assert_array_equal(env.combine([-2.5]), [-1.0])
    names = env.observation_names
    assert names[:-1] == RoughnessObservation(scenario.make_env()).observation_names
    assert names[-1] == "skyhook_action"
    assert env.observation_space.shape == (len(names),)
    assert "controllers.observers.SkyhookResidual" in OBSERVATION_WRAPPERS


def test_a_residual_bundle_plays_in_the_harness_as_in_training(tmp_path):
    """A tiny PPO residual run: the harness's return of the bundle on the training-time
    test road equals the return the run measured there (the prior and the sum are
    rebuilt by controllers.load_agent), and the bundle says what it observes."""
    from controllers.agent import load_agent, read_manifest
    from training.evaluate import scenario_for
    from training.hyperparams import load_hyperparams
    from training.run import RunOptions, train_run

    hp = load_hyperparams("ppo", COMFORT, overrides=[
        "env_kwargs.episode_duration_s=1.0", "n_steps=64", "batch_size=32", "n_epochs=1",
        "env_wrapper=controllers.observers.SkyhookResidual"])
    out = tmp_path / "run"
    train_run(hp, out, 0, 128, RunOptions(eval_freq=0, n_eval_episodes=1, n_test_episodes=1,
                                          checkpoint_freq=0, progress=False,
                                          tensorboard=False))
    m = read_manifest(out)
    agent = load_agent(out)
    assert "tuned skyhook's action (residual policy)" in agent.observes
    sc = scenario_for(m["env"]["id"], m["env"]["kwargs"])
    res = evaluate(agent, sc, seeds=m["seeds"]["test_road_seeds"])
    row = res.table.rows[0]
    assert row["status"] == "ok"
    assert row["return"] / sc.duration_s == pytest.approx(
        m["results"]["test"]["return_per_s"], rel=1e-6)
