"""Issue 25: RL on the full car, from ``ces-train`` to the full-car harness.

Checks: ``train_run`` on ``ces_env/SemiActiveFullCar-v0`` (PPO on the batched adapter,
a few hundred steps on 0.5 s episodes) writes a bundle whose manifest names the full
car's observation (production sensors, mode ``sensors``) and whose test figures are
finite; :class:`controllers.full_car_agent.FullCarAgentLaw` plays that bundle in
:func:`controllers.full_car_eval.run_law` with the currents the same model gives in its
own environment on the same road (to 1e-7 A: torch's float32 pass over a batch of cars
and over one differ in the last bits) (the harness's system read by the env's sensor
code: an independent path, the env's ``step``, as the reference), holds its decision
for 5 harness steps of 1 ms, and refuses a harness period that does not divide its own;
``ces-bench --full-car --agent PATH`` plays it beside the laws and refuses a non-bundle;
the shipped ``training/agents/ppo-fullcar-s0`` loads and plays in the harness.
"""

from __future__ import annotations

import numpy as np
import pytest

import ces_env

# steps the compiled full car (tens of seconds to compile from a cold numba cache)
pytestmark = pytest.mark.slow
pytest.importorskip("stable_baselines3")

ID = ces_env.FULL_CAR_ENV_ID


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    from training.hyperparams import load_hyperparams
    from training.run import RunOptions, train_run

    out = tmp_path_factory.mktemp("fullcar") / "seed_0"
    hp = load_hyperparams("ppo", ID, overrides=["env_kwargs.episode_duration_s=0.5",
                                                "n_envs=2", "n_steps=64", "batch_size=64"])
    opts = RunOptions(eval_freq=128, n_eval_episodes=1, n_test_episodes=2,
                      checkpoint_freq=0, progress=False, tensorboard=False,
                      vec_env="batched")
    return out, train_run(hp, out, 0, 256, opts)


def test_bundle_records_the_full_car(bundle):
    from ces_env.env.full_car_batch import OBSERVATION_NAMES
    from controllers.agent import bundle_label, read_manifest

    out, man = bundle
    m = read_manifest(out)
    assert m["env"]["id"] == ID and m["env"]["fidelity"] == "map"
    assert tuple(m["observation"]["env_names"]) == OBSERVATION_NAMES
    assert m["observation"]["mode"] == "sensors"
    assert bundle_label(out).endswith("[sensors]")
    test = man["results"]["test"]
    assert len(test["returns_per_s"]) == 2 and test["terminated"] == 0
    assert 0 < test["awk_rms_m_s2"] < 5 and 0 < test["tyre_load_rms_ratio"] < 1
    assert set(test["terms_per_s"]) == {"comfort", "road_holding", "travel", "end_stop",
                                        "effort"}


def test_harness_plays_the_agent_as_its_env_does(bundle):
    from ces_env.env.full_car import SemiActiveFullCarEnv
    from controllers.full_car_agent import load_full_car_agent
    from controllers.full_car_eval import FullCarScenario, run_law

    out, _ = bundle
    law = load_full_car_agent(out)
    sc = FullCarScenario("C-5ms", duration_s=0.5, discard_s=0.1, control_period_s=5e-3)
    seeds = [7, 8]
    run = run_law(law, sc, seeds)
    assert law.hold_steps == 1
    env = SemiActiveFullCarEnv(episode_duration_s=0.5)
    b = law.bundle
    _, _, _, n_steps = sc.inputs()
    for j, seed in enumerate(seeds):
        road = sc.road(seed, env.config.car, n_steps, sc.speed_m_s)
        obs, _ = env.reset(seed=0, options={"road": road})
        for k in range(n_steps):
            x = b.normaliser.normalize_obs(obs[None, :])
            act, _ = b.model.predict(x, deterministic=True)
            obs, *_, info = env.step(act[0])
            # equal to rounding: torch's float32 forward pass of a batch of two cars
            # and of one car differ in the last bits (1e-9 A seen)
            np.testing.assert_allclose(run.signals["current_a"][k, j],
                                       info["current_command_a"], rtol=0, atol=1e-7)
    # at 1 ms the decision is held for 5 steps
    fine = FullCarScenario("C-1ms", duration_s=0.1, discard_s=0.0)
    cur = run_law(law, fine, seeds).signals["current_a"]
    assert law.hold_steps == 5
    blocks = cur.reshape(-1, 5, 2, 4)
    assert np.all(blocks == blocks[:, :1])
    assert not np.all(blocks[1:] == blocks[:1])
    with pytest.raises(ValueError, match="divide|multiple"):
        run_law(law, FullCarScenario("C-3ms", duration_s=0.1, discard_s=0.0,
                                     control_period_s=3e-3), seeds)


def test_ces_bench_full_car_takes_an_agent(bundle, tmp_path, monkeypatch):
    import json

    from controllers.report import cli
    from controllers.report import full_car as fc_report

    out, man = bundle
    tiny = fc_report._tiny_config(fidelity="map")
    monkeypatch.setattr(fc_report, "default_full_car_config", lambda fidelity="map": tiny)
    dest = tmp_path / "fc"
    assert cli.main(["--full-car", "--agent", str(out), "--out", str(dest),
                     "--no-progress"]) == 0
    rows = json.loads((dest / "metrics.json").read_text())["rows"]
    assert man["name"] in {r["law"] for r in rows}
    assert cli.main(["--full-car", "--agent", str(tmp_path), "--out", str(tmp_path / "x"),
                     "--no-progress"]) == 2  # not a bundle: refused before any run


def test_shipped_full_car_agent_plays_in_the_harness():
    from pathlib import Path

    from controllers.full_car_agent import load_full_car_agent
    from controllers.full_car_eval import FullCarScenario, run_law

    path = Path(__file__).resolve().parents[1] / "training" / "agents" / "ppo-fullcar-s0"
    law = load_full_car_agent(path)
    run = run_law(law, FullCarScenario("C-short", duration_s=1.0, discard_s=0.2), [20000])
    m = run.metrics[0]
    assert np.isfinite(m["wk_heave_seat_m_s2"]) and 0.3 <= m["current_mean_a"] <= 1.6
    assert (path / "evaluation.json").is_file() and (path / "README.md").is_file()
