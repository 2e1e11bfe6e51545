"""RL training (issue 10): task presets, hyperparameter files, ``ces-train`` runs and
bundles, resume, determinism, crash isolation, the agent in the harness, and the core
package without torch."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env import TASK_IDS
from ces_env.env.config import RewardConfig
from ces_env.env.presets import TASK_CONTROL_PERIOD_S, TASKS, task_preset

COMFORT = TASK_IDS["Comfort"]
#: Short episodes keep the smoke runs quick (an ISO road needs >= 45.5 m: 50 m here).
SHORT = ["env_kwargs.episode_duration_s=2.5"]
#: A one-scenario ces-bench set (map, 2 s).
TINY_BENCH = """
title: tiny bench with an agent
seeds: [0]
scenarios:
  - {name: C-25mps, fidelity: map, duration_s: 2.0, discard_s: 0.5,
     road: {kind: iso8608, road_class: C, speed_m_s: 25.0}}
controllers: [passive_softest]
passive_sweep: {currents_a: [1.6], reference_current_a: 0.3}
agent_evaluation: {enabled: false}   # the 20 reserved roads: tests/test_report_evaluation.py
"""


def softest_return_per_s(env_id: str, seeds, **kw) -> float:
    env = gym.make(env_id, action_mode="amperes", **kw)
    lo = env.unwrapped.current_range_a[0]
    out = []
    for s in seeds:
        env.reset(seed=s)
        ret, n, done = 0.0, 0, False
        while not done:
            _, r, term, trunc, _ = env.step(np.array([lo], np.float32))
            ret += r
            n += 1
            done = term or trunc
        out.append(ret / (n * env.unwrapped.dt))
    return float(np.mean(out))


# -- task presets ---------------------------------------------------------------------------
def test_presets_are_registered_beside_the_default():
    for task, env_id in TASK_IDS.items():
        # one namespaced id, also reachable without the import (docs/changelog.md)
        for eid in (env_id, "ces_env:" + env_id):
            cfg = gym.make(eid).unwrapped.config
            assert (cfg.fidelity, cfg.control_period_s, cfg.episode_duration_s) == (
                "map", TASK_CONTROL_PERIOD_S, 5.0)
            assert cfg.reward.per_second and cfg.reward == TASKS[task].reward()
        assert task_preset(env_id).name == task
    assert gym.make(ces_env.ENV_ID).unwrapped.config.reward == RewardConfig()
    assert not RewardConfig().per_second  # the default env's rewards are unchanged
    vec = gym.make_vec(COMFORT, num_envs=2, vectorization_mode="vector_entry_point")
    assert vec.config == task_preset("Comfort").config()
    with pytest.raises(ValueError, match="not a task preset"):
        task_preset("Comfy")


def test_preset_overrides_merge_recursively():
    """Gymnasium's registration kwargs are a shallow update: the entry point merges."""
    cfg = gym.make(COMFORT, reward={"travel_weight": 0.2}, road={"road_class": "D"}
                   ).unwrapped.config
    base = task_preset("Comfort").config()
    assert cfg.reward.travel_weight == 0.2
    assert cfg.reward.comfort_ref_m_s2 == base.reward.comfort_ref_m_s2
    assert cfg.reward.per_second and cfg.road.road_class == "D"
    assert cfg.road.speed_m_s == base.road.speed_m_s
    with pytest.raises(ValueError, match="no field 'travel_weigth'"):
        gym.make(COMFORT, reward={"travel_weigth": 0.2})


def test_softest_scores_about_minus_one_per_second_whatever_the_period():
    """The presets' normalisation (training/reference_returns.py --calibrate), and its
    independence of the control period (RewardConfig.per_second)."""
    seeds = [11, 12, 13]
    for env_id in TASK_IDS.values():
        r5 = softest_return_per_s(env_id, seeds)
        assert -1.15 < r5 < -0.85, (env_id, r5)
    r5 = softest_return_per_s(COMFORT, seeds)
    r10 = softest_return_per_s(COMFORT, seeds, control_period_s=0.01)
    r2 = softest_return_per_s(COMFORT, seeds, control_period_s=0.002)
    assert r10 == pytest.approx(r5, rel=0.03) and r2 == pytest.approx(r5, rel=0.03)
    # without per_second the return grows as 1 / dt (what issue 10 reported)
    raw5 = softest_return_per_s(COMFORT, seeds, reward={"per_second": False})
    raw10 = softest_return_per_s(COMFORT, seeds, reward={"per_second": False},
                                 control_period_s=0.01)
    assert raw5 / raw10 == pytest.approx(2.0, rel=0.03)  # per step: twice the steps at 5 ms


# -- hyperparameters ------------------------------------------------------------------------
def test_shipped_hyperparameter_files_are_valid_for_every_preset():
    from training.hyperparams import ALGOS, load_hyperparams, model_kwargs

    for algo in ALGOS:
        for env_id in TASK_IDS.values():
            hp = load_hyperparams(algo, env_id)
            assert hp.normalize is not None and hp.n_timesteps >= 1e5
            kw = model_kwargs(hp)
            assert "policy_kwargs" in kw


def test_bad_config_names_the_key(tmp_path, capsys):
    from training.cli import main
    from training.hyperparams import HyperparamError, load_hyperparams, parse_policy_kwargs

    with pytest.raises(HyperparamError, match=r"unknown key 'learnig_rate' for SAC; "
                                              r"allowed: .*learning_rate"):
        load_hyperparams("sac", COMFORT, overrides=["learnig_rate=1e-3"])
    with pytest.raises(HyperparamError, match="'callback' is an rl-zoo3 key"):
        load_hyperparams("sac", COMFORT, overrides=["callback=foo.Bar"])
    with pytest.raises(HyperparamError, match=r"env_wrapper = 'foo.Bar': ces-train "
                                              r"supports \['controllers.observers"):
        load_hyperparams("sac", COMFORT, overrides=["env_wrapper=foo.Bar"])
    with pytest.raises(HyperparamError, match=r"normalize: unknown key\(s\) \['norm_ob'\]"):
        load_hyperparams("ppo", COMFORT, overrides=["normalize.norm_ob=false"])
    with pytest.raises(HyperparamError, match="no entry for env id 'nope-v0'"):
        load_hyperparams("td3", "nope-v0")
    with pytest.raises(HyperparamError, match="is not allowed"):
        parse_policy_kwargs("dict(net_arch=__import__('os').system('true'))")
    hp = load_hyperparams("sac", COMFORT, overrides=[
        "learning_rate=lin_1e-3", "policy_kwargs.net_arch=[32, 32]", "gamma=0.995"])
    assert hp.algo_kwargs["learning_rate"] == "lin_1e-3" and hp.algo_kwargs["gamma"] == 0.995
    assert hp.algo_kwargs["policy_kwargs"] == {"net_arch": [32, 32]}
    # the command line says the same and exits 2 before training
    rc = main(["train", "--algo", "sac", "--set", "buffer_sise=10", "--out",
               str(tmp_path / "r"), "--no-progress"])
    assert rc == 2 and "unknown key 'buffer_sise'" in capsys.readouterr().err
    rc = main(["train", "--algo", "sac", "--set", "env_kwargs.road.road_clas=D",
               "--total-steps", "10", "--out", str(tmp_path / "r2"), "--no-progress"])
    assert rc == 2 and "road_clas" in capsys.readouterr().err


@pytest.mark.parametrize(("setting", "message"), [
    ("env_kwargs.control_period_s=true", "EnvConfig.control_period_s = True is not a real"),
    ("env_kwargs.road.speed_m_s=fast", "EnvConfig.road.speed_m_s = 'fast' is not a real"),
    ("env_kwargs.episode_duration_s=2.5001",
     "EnvConfig.episode_duration_s = 2.5001 is not a whole number of control periods"),
])
def test_set_env_kwargs_refusals_name_the_field(setting, message):
    """Issue 22.1: a ``--set env_kwargs...`` override that the env refuses gives the
    field's message through the part of ces-train that builds the envs (no training)."""
    pytest.importorskip("stable_baselines3")
    from training.envs import make_vec_env
    from training.hyperparams import load_hyperparams

    hp = load_hyperparams("sac", COMFORT, overrides=[setting])
    for vec_env in ("dummy", "batched"):
        with pytest.raises(ValueError) as err:
            make_vec_env(hp.env_id, hp.env_kwargs, 2, 0, None, 1, 0.99, vec_env=vec_env)
        assert str(err.value).startswith(message), (vec_env, str(err.value))


def test_ces_train_set_env_kwargs_type_error_names_the_field(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from training.cli import main

    rc = main(["train", "--algo", "sac", "--set", "env_kwargs.control_period_s=true",
               "--total-steps", "10", "--out", str(tmp_path / "r"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "EnvConfig.control_period_s = True is not a real number" in err, err


def test_tensorboard_only_when_installed(tmp_path, monkeypatch):
    import importlib.util

    import training.run.single as single
    from training.hyperparams import load_hyperparams
    from training.run import train_run

    # the rl extra installs tensorboard: its absence is simulated
    monkeypatch.setattr(single, "_tensorboard_available", lambda: False)
    with pytest.raises(ValueError, match="tensorboard is not installed"):
        train_run(load_hyperparams("sac", COMFORT), tmp_path / "tb", 0, 10,
                  quick_options(tensorboard=True))
    assert importlib.util.find_spec("tensorboard") is not None  # the rl extra has it


def test_protocol_seeds_are_disjoint_and_bootstrap():
    from training.protocol import (
        TEST_SEEDS,
        VALIDATION_SEEDS,
        bootstrap_ci,
        training_road_seed,
    )

    train = {training_road_seed(s, g) + k for s in (0, 1, 999) for g in (0, 1)
             for k in (0, 999)}
    assert not train & set(VALIDATION_SEEDS) and not train & set(TEST_SEEDS)
    assert not set(VALIDATION_SEEDS) & set(TEST_SEEDS) and min(train) >= 1_000_000
    assert training_road_seed(1) - training_road_seed(0) == 1000  # room for 1000 envs
    with pytest.raises(ValueError):
        training_road_seed(1000)
    m, lo, hi = bootstrap_ci([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5 and 1.0 <= lo < 2.5 < hi <= 4.0
    assert bootstrap_ci([1.0, 2.0, 3.0, 4.0]) == (m, lo, hi)  # reproducible
    m1, lo1, hi1 = bootstrap_ci([0.7])
    assert m1 == 0.7 and np.isnan(lo1) and np.isnan(hi1)


def test_reserved_test_and_calibration_roads_are_disjoint_from_every_other_use():
    """Issue 21: claims are made on reserved test roads that nothing else uses."""
    from controllers.tune.driver import default_scenario  # noqa: F401 - importable
    from training.protocol import (
        SEED_RANGE_SIZE,
        TEST_SEEDS,
        calibration_seeds,
        reserved_test_seeds,
        training_road_seed,
        validation_seeds,
    )
    from training.road_references import REFERENCE_SEEDS

    reserved = set(reserved_test_seeds(SEED_RANGE_SIZE))
    cal = set(calibration_seeds(SEED_RANGE_SIZE))
    others = (set(validation_seeds(SEED_RANGE_SIZE)) | set(TEST_SEEDS) | set(REFERENCE_SEEDS)
              | {0, 1, 2}  # the gain tuning's and ces-bench's roads
              | {training_road_seed(s, g) + k for s in (0, 999) for g in (0, 1)
                 for k in (0, 999)})
    assert not reserved & cal and not reserved & others and not cal & others
    assert reserved_test_seeds() == list(range(40_000, 40_020))  # 20 by default
    with pytest.raises(ValueError, match=r"n = 0 is outside the allowed range"):
        reserved_test_seeds(0)


def test_paired_ratio_ci_against_an_independent_bootstrap():
    """The paired interval of a ratio of means against a hand-written percentile
    bootstrap that resamples the pairs (and its point estimate against the formula)."""
    from training.protocol import paired_ratio_ci

    rng = np.random.default_rng(3)
    y = rng.uniform(0.7, 1.7, 20)            # per-road Wk RMS of the yardstick
    x = y * (0.94 + 0.02 * rng.standard_normal(20))  # an agent about 6 % better
    change, lo, hi = paired_ratio_ci(x, y)
    assert change == pytest.approx(x.mean() / y.mean() - 1.0, rel=1e-12)
    idx = np.random.default_rng(7).integers(0, 20, size=(20_000, 20))
    boot = x[idx].mean(axis=1) / y[idx].mean(axis=1) - 1.0
    ref_lo, ref_hi = np.quantile(boot, [0.025, 0.975])
    assert lo < change < hi
    assert lo == pytest.approx(ref_lo, abs=0.003) and hi == pytest.approx(ref_hi, abs=0.003)
    # pairing matters: the unpaired spread of the roads is far wider than the paired one
    assert hi - lo < 0.3 * (np.std(x) / x.mean() + np.std(y) / y.mean())
    assert paired_ratio_ci(y, y) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="pair"):
        paired_ratio_ci([1.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        paired_ratio_ci([1.0, np.nan], [1.0, 1.0])


def test_goal_check_needs_the_gain_its_lower_bound_and_the_tyre_load():
    from training.evaluate import goal_check

    def rows(factor_wk, factor_tyre, noise=0.0):
        out = []
        for seed in range(20):
            a = 0.8 + 0.01 * seed
            f = 0.4 + 0.005 * seed
            out.append({"scenario": "C", "controller": "best_constant", "seed": seed,
                        "status": "ok", "awk_rms_m_s2": a, "tyre_load_rms_ratio": f})
            out.append({"scenario": "C", "controller": "agent", "seed": seed, "status": "ok",
                        "awk_rms_m_s2": a * (factor_wk + noise * (-1) ** seed),
                        "tyre_load_rms_ratio": f * factor_tyre})
        return out

    ok = goal_check(rows(0.93, 1.01), "C", "agent")
    assert ok["met"] and ok["comfort_gain"] == pytest.approx(0.07)
    assert ok["comfort"]["roads"] == 20
    assert not goal_check(rows(0.96, 1.0), "C", "agent")["met"]     # gain below 5 %
    assert not goal_check(rows(0.93, 1.03), "C", "agent")["met"]    # tyre load +3 %
    wide = goal_check(rows(0.94, 1.0, noise=0.15), "C", "agent")    # 6 %, +-15 % a road
    assert wide["comfort_gain"] >= 0.05 and wide["comfort_gain_low"] < 0.03
    assert not wide["met"]


# -- training runs --------------------------------------------------------------------------
class Recorder:
    """A stable-baselines3 callback recording every step's actions and rewards."""

    def __new__(cls):
        from stable_baselines3.common.callbacks import BaseCallback

        class _Rec(BaseCallback):
            def __init__(self):
                super().__init__()
                self.actions, self.rewards = [], []

            def _on_step(self):
                self.actions.append(np.array(self.locals["actions"], copy=True))
                self.rewards.append(np.array(self.locals["rewards"], copy=True))
                return True

        return _Rec()


def quick_options(**kw):
    from training.run import RunOptions

    d = dict(eval_freq=300, n_eval_episodes=1, n_test_episodes=1, checkpoint_freq=300,
             progress=False, tensorboard=False)
    d.update(kw)
    return RunOptions(**d)


def run_quick(algo, out, steps, sets=(), seed=0, callbacks=(), **opts):
    from training.hyperparams import load_hyperparams
    from training.run import train_run

    hp = load_hyperparams(algo, COMFORT, overrides=[*SHORT, *sets])
    return train_run(hp, out, seed, steps, quick_options(**opts), callbacks=callbacks)


@pytest.fixture(scope="module")
def sac_bundle(tmp_path_factory):
    """A SAC bundle of 600 steps (200 random), validated every 300, on 2.5 s episodes."""
    out = tmp_path_factory.mktemp("sac") / "seed_0"
    rec = Recorder()
    m = run_quick("sac", out, 600, ["learning_starts=200"], callbacks=[rec])
    return out, m, rec


def test_bundle_has_what_an_agent_needs(sac_bundle):
    from controllers.agent import CURVE_FILE, read_manifest

    out, m, _ = sac_bundle
    for f in ("agent.json", "model.zip", "vecnormalize.pkl", CURVE_FILE, "final/model.zip",
              "final/vecnormalize.pkl", "run_config.json"):
        assert (out / f).is_file(), f
    assert read_manifest(out) == json.loads((out / "agent.json").read_text())
    env = m["env"]
    assert env["id"] == COMFORT and env["control_period_s"] == TASK_CONTROL_PERIOD_S
    assert env["action_mode"] == "normalised" and env["kwargs"] == {"episode_duration_s": 2.5}
    assert m["observation"]["normalised"] and m["observation"]["mode"] == "sensors"
    assert m["training"]["hyperparams"]["learning_starts"] == 200
    assert m["seeds"]["run_seed"] == 0 and m["seeds"]["test_road_seeds"] == [20000]
    assert m["versions"]["stable-baselines3"] != "not installed"
    lines = (out / CURVE_FILE).read_text().splitlines()
    assert lines[0].startswith("timesteps,wall_s") and len(lines) == 1 + 3  # 0, 300, 600
    assert m["results"]["test"]["terminated"] == 0
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [
        "step_0000000300", "step_0000000600"]


def test_agent_plays_alike_in_harness_and_training_eval(sac_bundle):
    """The bundle through controllers.load_agent on the preset's own scenario gives the
    return the training-time evaluation measured (Kalman observation, normalisation,
    action mapping); on a 1 ms scenario it holds each decision for 5 steps (and runs the
    training's 5 ms filter at its decisions)."""
    from controllers import evaluate, load_agent
    from training.evaluate import scenario_for

    out, m, _ = sac_bundle
    agent = load_agent(out)
    assert agent.name == f"{m['name']}[sensors]" == "sac-Comfort-s0[sensors]"
    assert agent.observes == "production sensors + Kalman velocity estimates"
    sc = scenario_for(m["env"]["id"], m["env"]["kwargs"])
    res = evaluate(agent, sc, seeds=m["seeds"]["test_road_seeds"])
    row = res.table.rows[0]
    assert row["status"] == "ok" and row["mode"] == "sensors"
    assert row["observes"] == agent.observes
    assert row["return"] / 2.5 == pytest.approx(m["results"]["test"]["return_per_s"],
                                                rel=1e-6)
    fast = scenario_for(m["env"]["id"], m["env"]["kwargs"], control_period_s=1e-3,
                        name="1ms")
    res1 = evaluate(agent, fast, seeds=[20000])
    cur = res1.series[(agent.name, "1ms", 20000)]["current_command_a"]
    assert agent.hold_steps == 5 and cur.size == 2500
    assert np.all(cur.reshape(-1, 5) == cur.reshape(-1, 5)[:, :1])
    assert res1.table.rows[0]["return"] / 2.5 == pytest.approx(row["return"] / 2.5, rel=0.05)


def test_agent_refuses_another_observation(sac_bundle):
    from controllers import Scenario, evaluate, load_agent

    out, _, _ = sac_bundle
    sc = Scenario(name="preview", fidelity="map", duration_s=2.5, env_kwargs={
        "control_period_s": 0.005, "sensors": {"preview_distances_m": (1.0,)}})
    res = evaluate(load_agent(out), sc, seeds=[0])
    assert res.failures and "was trained on the observation" in res.failures[0].error


def test_same_seed_same_actions_and_rewards(sac_bundle, tmp_path):
    """stable-baselines3's determinism test, on the preset: 600 steps twice."""
    _, m, rec = sac_bundle
    rec2 = Recorder()
    m2 = run_quick("sac", tmp_path / "again", 600, ["learning_starts=200"], callbacks=[rec2])
    np.testing.assert_array_equal(np.concatenate(rec.actions), np.concatenate(rec2.actions))
    np.testing.assert_array_equal(np.concatenate(rec.rewards), np.concatenate(rec2.rewards))
    assert m2["results"]["test"]["return_per_s"] == m["results"]["test"]["return_per_s"]
    rec3 = Recorder()
    run_quick("sac", tmp_path / "other", 300, ["learning_starts=200"], seed=1,
              callbacks=[rec3], eval_freq=0, checkpoint_freq=0)
    assert not np.array_equal(np.concatenate(rec.rewards)[:300],
                              np.concatenate(rec3.rewards))


def test_interrupted_run_resumes(tmp_path):
    """Ctrl-C leaves a checkpoint; --resume continues to the total with curve, best model
    and replay buffer restored."""
    from stable_baselines3.common.callbacks import BaseCallback

    from controllers import load_agent
    from training.run import latest_checkpoint, resume_run, train

    class Interrupt(BaseCallback):
        def _on_step(self):
            if self.num_timesteps >= 450:
                raise KeyboardInterrupt
            return True

    out = tmp_path / "seed_0"
    with pytest.raises(KeyboardInterrupt):
        run_quick("sac", out, 900, ["learning_starts=200"], callbacks=[Interrupt()])
    ck = latest_checkpoint(out)
    assert ck.name == "step_0000000450" and (ck / "replay_buffer.pkl").is_file()
    assert not (out / "agent.json").exists()
    # the same ces-train train command again resumes the interrupted run
    args = dict(overrides=[*SHORT, "learning_starts=200"], total_steps=900,
                options=quick_options(progress=True))
    log = io.StringIO()
    summary = train("sac", COMFORT, tmp_path, stream=log, **args)
    assert "was interrupted: resuming" in log.getvalue()
    m = json.loads((out / "agent.json").read_text())
    assert summary["runs"][0]["name"] == m["name"]
    assert m["training"]["steps_done"] == 900 and m["model"]["final_step"] == 900
    assert [r["at_step"] for r in m["training"]["resumed"]] == [450]
    steps = [int(line.split(",")[0]) for line in
             (out / "learning_curve.csv").read_text().splitlines()[1:]]
    assert steps == [0, 300, 600, 900]
    assert load_agent(out).control_period_s == TASK_CONTROL_PERIOD_S
    with pytest.raises(ValueError, match="pass a larger total_steps"):
        resume_run(out)
    log = io.StringIO()
    train("sac", COMFORT, tmp_path, stream=log, **args)  # finished: kept, not retrained
    assert "already trained with this configuration: kept" in log.getvalue()


def test_existing_run_is_not_overwritten(sac_bundle, tmp_path):
    out, _, _ = sac_bundle
    with pytest.raises(FileExistsError, match="--overwrite"):
        run_quick("sac", out, 10)
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "a.tex").write_text("x")
    with pytest.raises(FileExistsError, match="not a ces-train run"):
        from training.hyperparams import load_hyperparams
        from training.run import train_run

        train_run(load_hyperparams("sac", COMFORT), tmp_path / "thesis", overwrite=True)


KF = "controllers.observers.EstimatorObservation"


@pytest.mark.parametrize("algo,sets", [
    ("td3", ["learning_starts=200"]),
    ("ppo", ["n_steps=150", "batch_size=50", "n_epochs=2", "frame_stack=2", "n_envs=2",
             "env_wrapper=null"]),
    ("ppo", ["n_steps=150", "batch_size=50", "n_epochs=2", "n_envs=2",
             "env_wrapper=controllers.observers.RoughnessObservation"]),
], ids=["td3", "ppo-framestack-no-kalman", "ppo-roughness"])
def test_smoke_other_algorithms(algo, sets, tmp_path):
    """Train, save the bundle, load it, evaluate it through the harness: it plays as in
    training (TD3 with the default Kalman observation: the agent runs the training
    filter at its decisions; PPO with 2 envs, raw sensors and a frame stack of 2: it
    stacks as VecFrameStack did)."""
    from controllers import evaluate, load_agent
    from training.evaluate import scenario_for

    m = run_quick(algo, tmp_path / "seed_0", 600, sets)
    agent = load_agent(tmp_path / "seed_0")
    sc = scenario_for(m["env"]["id"], m["env"]["kwargs"])
    res = evaluate(agent, sc, seeds=[20000])
    assert res.table.rows[0]["status"] == "ok"
    assert res.table.rows[0]["return"] / 2.5 == pytest.approx(
        m["results"]["test"]["return_per_s"], rel=1e-6)
    assert m["observation"]["frame_stack"] == (2 if "frame_stack=2" in sets else 1)
    if "env_wrapper=controllers.observers.RoughnessObservation" in sets:
        # the harness rebuilds the running RMS as training computed it (the return above)
        assert m["observation"]["policy_inputs"][-3:] == [
            "body_velocity_estimate", "wheel_velocity_estimate", "wheel_acceleration_rms"]
        assert agent.observes == ("production sensors + Kalman velocity estimates + wheel "
                                  "acceleration RMS")
    elif "env_wrapper=null" not in sets:
        assert m["observation"]["wrapper"] == KF
        assert m["observation"]["policy_inputs"][-2:] == ["body_velocity_estimate",
                                                          "wheel_velocity_estimate"]
        assert agent.observes == "production sensors + Kalman velocity estimates"
    else:
        assert m["observation"]["wrapper"] is None and agent.observes == "production sensors"
    assert agent.mode == "sensors"


def test_kalman_observation_estimates_the_body_velocity():
    """EstimatorObservation appends the sensors-mode filter's estimates, which follow the
    true body velocity (the information a production-sensor policy otherwise lacks)."""
    from controllers.estimator import QuarterCarKalmanFilter
    from controllers.observers import EstimatorObservation

    env = EstimatorObservation(gym.make(COMFORT, episode_duration_s=2.5))
    assert env.observation_space.shape == (7,)
    ref = QuarterCarKalmanFilter.from_env(env)
    obs, info = env.reset(seed=3)
    ref.reset(float(obs[2]))
    est, true = [], []
    for k in range(500):
        e = ref.update(float(obs[0]), float(obs[1]), float(obs[2]))
        assert obs[5] == pytest.approx(e["body_velocity"], abs=1e-6)
        if k > 50:
            est.append(obs[5])
            true.append(info["body_velocity_m_s"])
        obs, _, _, _, info = env.step(np.array([-0.5], np.float32))
    err = np.sqrt(np.mean((np.array(est) - np.array(true)) ** 2))
    assert err < 0.35 * np.sqrt(np.mean(np.square(true)))
    with pytest.raises(ValueError, match="needs the sensors"):
        EstimatorObservation(gym.make(COMFORT, sensors={"names": ["current"]}))


def test_seed_protocol_and_cli_evaluate(tmp_path):
    """ces-train train --seeds 2 writes two bundles and a summary with an interval;
    ces-train evaluate compares a bundle with the best constant and the tuned laws."""
    from training.cli import main

    out = tmp_path / "runs"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["train", "--algo", "sac", "--seeds", "2", "--total-steps", "300",
                   "--set", "learning_starts=100", *SHORT, "--eval-freq", "0",
                   "--checkpoint-freq", "0", "--eval-episodes", "1", "--test-episodes", "2",
                   "--out", str(out), "--no-tensorboard"])
    assert rc == 0, buf.getvalue()
    s = json.loads((out / "summary.json").read_text())
    assert s["n_runs"] == 2 and [r["seed"] for r in s["runs"]] == [0, 1]
    ci = s["over_runs"]["test_return_per_s"]
    assert ci["ci95_low"] <= ci["mean"] <= ci["ci95_high"]
    assert "mean [95 % CI]" in (out / "summary.md").read_text()
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["evaluate", str(out / "seed_0"), "--fidelity", "map", "--duration", "2",
                   "--discard", "0.5", "--road", "C@25", "--n-seeds", "2",
                   "--calibration-roads", "2", "--compare",
                   "passive_softest", "best_constant", "skyhook", "--out",
                   str(tmp_path / "ev")])
    text = buf.getvalue()
    assert rc == 0, text
    assert "observes production sensors" in text
    assert "test roads: 2 per scenario, seeds 40000-40001" in text
    assert "goal against the best constant on these roads" in text
    assert "goal against the best constant on the calibration roads" in text
    ev = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert set(ev["means"]["C-25mps"]) == {"sac-Comfort-s0[sensors]", "passive_softest",
                                           "best_constant", "skyhook",
                                           "best_constant[calibrated]"}
    assert ev["seeds"] == [40000, 40001] and ev["calibration_seeds"] == [30000, 30001]
    assert ev["goal"]["C-25mps"]["comfort"]["roads"] == 2
    assert ev["scenarios"][0]["control_period_s"] == 1e-3


def test_ces_bench_takes_a_bundle(sac_bundle, tmp_path):
    """ces-bench --agent BUNDLE: the bundle's normalisation and period, its row labelled
    with what it observes."""
    from controllers.report.cli import main as bench_main

    out, m, _ = sac_bundle
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY_BENCH)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = bench_main(["--config", str(cfg), "--out", str(tmp_path / "rep"), "--agent",
                         str(out), "--no-progress", "--no-frequency"])
    assert rc == 0, buf.getvalue()
    name = f"{m['name']}[sensors]"
    assert name in buf.getvalue()
    rows = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    text = json.dumps(rows)
    assert '"observes": "production sensors + Kalman velocity estimates"' in text
    assert name in text


# -- reliability ----------------------------------------------------------------------------
def test_env_error_skips_the_episode_not_the_run(caplog):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from training.envs import SkipEpisodeOnError

    class Flaky(gym.Wrapper):
        def __init__(self, env):
            super().__init__(env)
            self.calls = 0

        def step(self, action):
            self.calls += 1
            if self.calls == 7:
                raise RuntimeError("solver blew up")
            return self.env.step(action)

    def make():
        return SkipEpisodeOnError(Flaky(gym.make(COMFORT, episode_duration_s=2.5)), index=3)

    venv = DummyVecEnv([make])
    venv.seed(1234)
    venv.reset()
    with caplog.at_level("WARNING", logger="ces_train"):
        for _ in range(10):
            _, _, dones, infos = venv.step(np.zeros((1, 1), np.float32))
            if "env_error" in infos[0]:
                assert dones[0] and infos[0]["TimeLimit.truncated"]
                err = infos[0]
    assert "solver blew up" in err["env_error"]
    wrapper = venv.envs[0]
    assert wrapper.errors == [{"env_index": 3, "road_seed": 1234, "episode": 0,
                               "error": "RuntimeError: solver blew up"}]
    assert "road seed stream 1234" in caplog.text


def test_core_package_imports_without_torch():
    """A fresh interpreter with torch and stable-baselines3 blocked: ces_env (with the
    presets), controllers (with the agent module), the report and training's config
    modules import, a preset runs, a manifest reads."""
    code = (
        "import importlib.abc, sys\n"
        "BLOCKED = ('torch', 'stable_baselines3', 'sb3_contrib')\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] in BLOCKED:\n"
        "            raise ImportError(f'{name} is blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "try:\n"
        "    import torch\n"
        "    sys.exit(2)  # the block does not work\n"
        "except ImportError:\n"
        "    pass\n"
        "import gymnasium as gym, numpy as np\n"
        "import ces_env, ces_env.env.presets, controllers.report, controllers, controllers.agent\n"
        "import training, training.protocol, training.hyperparams, training.evaluate\n"
        "import training.reference_returns, training.envs, training.cli\n"
        "from training.envs import RoadRandomization  # rl-zoo3 imports it as a wrapper\n"
        "RoadRandomization(gym.make(ces_env.TASK_IDS['Comfort'])).reset(seed=0)\n"
        "from training.hyperparams import load_hyperparams, validate, ALGOS\n"
        "assert 'tqc' in ALGOS and 'ppo_lstm' in ALGOS\n"
        "e = gym.make(ces_env.TASK_IDS['Comfort'])\n"
        "e.reset(seed=0); e.step(np.zeros(1, np.float32))\n"
        "try:\n"
        "    controllers.load_agent('/nonexistent')\n"
        "except ValueError as exc:\n"
        "    assert 'not an agent bundle' in str(exc)\n"
        "sys.exit(int(any(m in sys.modules for m in BLOCKED)))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=False)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("bundle", ["ppo-comfort-s0", "ppo-road-relative-s0", "ppo-residual-s0"])
def test_shipped_agent_bundle_plays_in_the_harness(bundle):
    """The agents shipped in training/agents (issue 10 §3) load and play on `dynamic`."""
    from pathlib import Path

    import controllers
    from controllers.harness import Scenario, evaluate

    path = Path(__file__).resolve().parents[1] / "training" / "agents" / bundle
    agent = controllers.load_agent(path)
    sc = Scenario(name="C-short", fidelity="dynamic", duration_s=3.0, discard_s=0.5)
    res = evaluate([agent], sc, seeds=[20000])
    assert not res.failures, res.failures
    row = res.table.where(controller=agent.name)
    assert np.isfinite(row.column("awk_rms_m_s2")).all()
    cur = row.column("current_rms_a")
    assert np.all((cur >= 0.3) & (cur <= 1.6))


def train_alike_on_both_vec_envs(algo, tmp_path, steps, sets, run=None, **opts):
    """Train ``algo`` on DummyVecEnv and on the batch with the same seed (through ``run``,
    default :func:`run_quick`); assert the same actions, rewards and test return; return
    the step recorders by vec env."""
    run = run or run_quick
    recs, results = {}, {}
    for vec in ("dummy", "batched"):
        recs[vec] = Recorder()
        m = run(algo, tmp_path / vec, steps, sets, callbacks=[recs[vec]], vec_env=vec,
                **opts)
        results[vec] = m["results"]["test"]["return_per_s"]
    np.testing.assert_array_equal(np.concatenate(recs["dummy"].actions),
                                  np.concatenate(recs["batched"].actions))
    np.testing.assert_array_equal(np.concatenate(recs["dummy"].rewards),
                                  np.concatenate(recs["batched"].rewards))
    assert results["dummy"] == results["batched"]
    return recs


def test_batched_vec_env_trains_exactly_like_dummy_vec_env(tmp_path):
    """``vec_env="batched"`` (ces_env.env.sb3, two compiled calls a step) gives PPO the same
    episodes as DummyVecEnv over single envs: the same actions, rewards and test return."""
    sets = ["n_steps=100", "batch_size=50", "n_epochs=1", "n_envs=3", "env_wrapper=null"]
    train_alike_on_both_vec_envs("ppo", tmp_path, 600, sets, eval_freq=0, checkpoint_freq=0)
    with pytest.raises(ValueError, match="env_wrapper"):
        run_quick("ppo", tmp_path / "kf", 100, ["n_steps=50", "batch_size=50"],
                  vec_env="batched")
