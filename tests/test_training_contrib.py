"""sb3-contrib's TQC and RecurrentPPO in ces-train (issue 10), the LSTM state in the
training-time evaluation and in the harness, road randomisation of the training episodes,
and the hyperparameter files read the way rl-zoo3 reads them."""

from __future__ import annotations

import contextlib
import importlib
import inspect
import io
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import ces_env  # noqa: F401  (registers the presets)
from ces_env import TASK_IDS

COMFORT = TASK_IDS["Comfort"]
#: Short episodes keep the smoke runs quick (as tests/test_training.py).
SHORT = ["env_kwargs.episode_duration_s=2.5"]
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "training" / "hyperparams"
RR = "training.envs.RoadRandomization"
KF = "controllers.observers.EstimatorObservation"
#: Small RecurrentPPO runs: 2 envs x 128 steps per rollout, 2 epochs of 64-step minibatches.
LSTM_QUICK = ["n_envs=2", "n_steps=128", "batch_size=64", "n_epochs=2",
              "policy_kwargs.lstm_hidden_size=16"]


from test_training import (  # noqa: E402  (the same step recorder and comparison)
    Recorder,
    train_alike_on_both_vec_envs,
)


def quick_options(**kw):
    from training.run import RunOptions

    d = dict(eval_freq=0, n_eval_episodes=1, n_test_episodes=1, checkpoint_freq=0,
             progress=False, tensorboard=False)
    d.update(kw)
    return RunOptions(**d)


def run_quick(algo, out, steps, sets=(), seed=0, callbacks=(), road=None, **opts):
    from training.hyperparams import load_hyperparams
    from training.run import train_run

    hp = load_hyperparams(algo, COMFORT, overrides=[*SHORT, *sets], road_randomization=road)
    return train_run(hp, out, seed, steps, quick_options(**opts), callbacks=callbacks)


# -- registration and hyperparameter files -------------------------------------------------
def test_tqc_and_recurrent_ppo_are_registered_under_rl_zoo3_names(capsys):
    import sb3_contrib

    from training.cli import main
    from training.hyperparams import (
        ALGOS,
        HyperparamError,
        algorithm_class,
        load_hyperparams,
        model_kwargs,
    )

    assert algorithm_class("tqc") is sb3_contrib.TQC
    assert algorithm_class("ppo_lstm") is sb3_contrib.RecurrentPPO
    assert {ALGOS["tqc"], ALGOS["ppo_lstm"]} == {"TQC", "RecurrentPPO"}
    for env_id in TASK_IDS.values():
        tqc = load_hyperparams("tqc", env_id)
        lstm = load_hyperparams("ppo_lstm", env_id)
        assert (tqc.policy, lstm.policy) == ("MlpPolicy", "MlpLstmPolicy")
        assert tqc.env_wrapper == lstm.env_wrapper == KF and lstm.n_envs == 4
        assert tqc.road_randomization is None
        assert model_kwargs(lstm)["policy_kwargs"]["lstm_hidden_size"] == 64
        assert model_kwargs(tqc)["policy_kwargs"]["n_quantiles"] == 25
    with pytest.raises(HyperparamError, match=r"unknown key 'n_quantile' for TQC; allowed: "
                                              r".*top_quantiles_to_drop_per_net"):
        load_hyperparams("tqc", COMFORT, overrides=["n_quantile=10"])
    with pytest.raises(HyperparamError, match="RecurrentPPO takes 'MlpLstmPolicy'"):
        load_hyperparams("ppo_lstm", COMFORT, overrides=["policy=MlpPolicy"])
    with pytest.raises(HyperparamError, match="RecurrentPPO takes no action noise"):
        load_hyperparams("ppo_lstm", COMFORT, overrides=["noise_type=normal"])
    assert main(["keys", "--algo", "tqc"]) == 0
    assert "top_quantiles_to_drop_per_net" in capsys.readouterr().out


def _zoo_wrap(value):
    """rl-zoo3's ``get_wrapper_class``: names or one-key {name: kwargs}, applied in order."""
    items = value if isinstance(value, list) else [value]
    out = []
    for item in items:
        kwargs = {}
        if isinstance(item, dict):
            assert len(item) == 1
            item, kwargs = next(iter(item.items()))
        module, _, name = item.rpartition(".")
        out.append((getattr(importlib.import_module(module), name), kwargs))

    def wrap(env):
        for cls, kw in out:
            env = cls(env, **kw)
        return env

    return wrap


def test_hyperparameter_files_load_as_rl_zoo3_reads_them():
    """Each file read as rl_zoo3.exp_manager does (PyYAML safe_load, i.e. YAML 1.1; the
    entry of the env id; normalize and policy_kwargs strings eval-ed with ``nn``; the
    zoo keys removed; the wrappers imported and applied in order; the rest passed to the
    algorithm's constructor), and by ces-train to the same entry."""
    import torch.nn as nn

    from training.hyperparams import ALGOS, algorithm_class, load_hyperparams

    files = sorted(p.stem for p in HYPERPARAMS_DIR.glob("*.yml"))
    assert files == sorted(ALGOS) == ["ppo", "ppo_lstm", "sac", "td3", "tqc"]
    zoo_keys = {"n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs",
                "env_kwargs", "frame_stack", "env_wrapper", "noise_type", "noise_std"}
    for algo in files:
        data = yaml.safe_load((HYPERPARAMS_DIR / f"{algo}.yml").read_text())
        assert set(TASK_IDS.values()) <= set(data), algo
        params = inspect.signature(algorithm_class(algo).__init__).parameters
        for env_id in TASK_IDS.values():
            entry = dict(data[env_id])
            where = f"{algo}.yml [{env_id}]"
            assert isinstance(entry["n_timesteps"], int | float), where  # not '1e5' text
            assert int(entry["n_timesteps"]) >= 100_000
            assert entry["policy"] in ("MlpPolicy", "MlpLstmPolicy"), where
            norm = entry["normalize"]
            norm = eval(norm, {"dict": dict}) if isinstance(norm, str) else norm  # noqa: S307
            assert norm is True or set(norm) <= {"norm_obs", "norm_reward", "clip_obs",
                                                 "clip_reward", "gamma", "epsilon"}
            pk = eval(entry["policy_kwargs"], {"dict": dict, "nn": nn})  # noqa: S307
            assert isinstance(pk, dict), where
            assert isinstance(entry.get("n_envs", 1), int)
            assert isinstance(entry.get("frame_stack", 1), int)
            env = _zoo_wrap(entry["env_wrapper"])(gym.make(COMFORT, episode_duration_s=2.5))
            obs, _ = env.reset(seed=0)
            assert obs.shape == env.observation_space.shape == (7,)
            rest = {k: v for k, v in entry.items() if k not in zoo_keys}
            unknown = sorted(set(rest) - set(params))
            assert not unknown, f"{where}: {unknown} are not {ALGOS[algo]} arguments"
            for k, v in rest.items():  # YAML 1.1 reads 3e-4 as text: numbers must be numbers
                if isinstance(v, str):
                    assert v.startswith(("lin_", "auto")), f"{where}: {k} = {v!r}"
            assert load_hyperparams(algo, env_id).raw == data[env_id]


def test_rl_zoo3_wrapper_list_with_road_randomization():
    """rl-zoo3's list form of ``env_wrapper`` with kwargs: ces-train reads it as the
    observation wrapper plus road randomisation, rl-zoo3's way gives the same env."""
    from training.hyperparams import load_hyperparams, parse_env_wrappers

    text = f"""
{COMFORT}:
  env_wrapper:
    - {RR}: {{classes: [C, D], speeds_m_s: [12, 18]}}
    - {KF}
"""
    entry = yaml.safe_load(text)[COMFORT]
    assert parse_env_wrappers(entry["env_wrapper"]) == (
        KF, {"classes": ["C", "D"], "speeds_m_s": [12.0, 18.0]})
    env = _zoo_wrap(entry["env_wrapper"])(gym.make(COMFORT, episode_duration_s=2.5))
    _, info = env.reset(seed=3)
    assert info["road_class"] in ("C", "D") and 12.0 <= info["speed_m_s"] <= 18.0
    hp = load_hyperparams("ppo_lstm", COMFORT, road_randomization={"classes": ["D"],
                                                                    "speeds_m_s": 15})
    assert hp.raw["env_wrapper"] == [{RR: {"classes": ["D"], "speeds_m_s": [15.0, 15.0]}},
                                     KF]
    assert hp.env_wrapper == KF and hp.road_randomization["classes"] == ["D"]


# -- road randomisation ---------------------------------------------------------------------
def test_road_randomization_covers_the_classes_and_is_seeded():
    """Draws over B, C, D and 10-30 m/s; the episode really runs on the drawn class and
    speed; the same seed gives the same sequence, another seed another; a DummyVecEnv
    seeded s draws env k's sequence from s + k."""
    from training.envs import RoadRandomization, make_vec_env

    def draws(seed, n=40):
        env = RoadRandomization(gym.make(COMFORT, episode_duration_s=2.5))
        out = [env.reset(seed=seed)[1]]
        out += [env.reset()[1] for _ in range(n - 1)]
        assert env.draws == [(i["road_class"], i["speed_m_s"]) for i in out]
        return env, env.draws

    env, a = draws(7)
    classes = [c for c, _ in a]
    speeds = np.array([v for _, v in a])
    assert set(classes) == {"B", "C", "D"}
    assert 10.0 <= speeds.min() and speeds.max() <= 30.0 and np.ptp(speeds) > 10.0
    assert draws(7)[1] == a and draws(8)[1] != a
    # the last episode runs on what was drawn: its road's class, the car's speed
    cls, speed = a[-1]
    u = env.unwrapped
    assert u._road.name == f"iso8608-{cls}"
    x0 = None
    for _ in range(100):
        _, _, _, _, info = env.step(np.zeros(1, np.float32))
        x0 = info["distance_m"] if x0 is None else x0
    assert (info["distance_m"] - x0) / (99 * u.dt) == pytest.approx(speed, rel=1e-6)
    # explicit options win over the draws
    _, info = env.reset(options={"road_class": "A", "speed_m_s": 5.0})
    assert (info["road_class"], info["speed_m_s"]) == ("A", 5.0) and u._road.name == "iso8608-A"
    venv, _ = make_vec_env(COMFORT, {"episode_duration_s": 2.5}, 2, 100, None, 1, 0.99,
                           road_randomization={"classes": ["B", "C", "D"]})
    venv.reset()
    for k in range(2):
        w = venv.envs[k]
        while not isinstance(w, RoadRandomization):
            w = w.env
        assert w.draws == draws(100 + k, 1)[1]


def test_road_randomization_is_validated(tmp_path):
    from training.cli import main, parse_road_randomization
    from training.envs import RoadRandomization, make_vec_env, road_randomization_spec
    from training.hyperparams import HyperparamError, load_hyperparams

    assert road_randomization_spec(None) == {"classes": ["B", "C", "D"],
                                             "speeds_m_s": [10.0, 30.0]}
    bad = [({"classes": ["C", "Q"]}, r"road_randomization.classes = \['C', 'Q'\]: \['Q'\]"),
           ({"classes": []}, "road_randomization.classes"),
           ({"speeds_m_s": [0.2, 30]}, r"road_randomization.speeds_m_s = \[0.2, 30\]: must "
                                       r"satisfy 0.5 <= lo <= hi <= 60"),
           ({"speeds_m_s": [30, 10]}, "road_randomization.speeds_m_s"),
           ({"speeds_m_s": 61}, "road_randomization.speeds_m_s"),
           ({"speeds_m_s": "fast"}, "road_randomization.speeds_m_s"),
           ({"speed_m_s": [10, 20]}, r"unknown key\(s\) \['speed_m_s'\]; allowed: "
                                     r"\['classes', 'speeds_m_s', 'reward'\]")]
    for spec, msg in bad:
        with pytest.raises(ValueError, match=msg):
            road_randomization_spec(spec)
    with pytest.raises(ValueError, match="road_randomization.classes"):
        RoadRandomization(gym.make(COMFORT), classes=["Z"])
    with pytest.raises(HyperparamError, match=r"env_wrapper training.envs.RoadRandomization: "
                                              r"road_randomization.speeds_m_s"):
        load_hyperparams("sac", COMFORT, overrides=[f"env_wrapper=[{{{RR}: "
                                                    "{speeds_m_s: [5, 90]}}]"])
    with pytest.raises(HyperparamError, match="listed twice"):
        load_hyperparams("sac", COMFORT, overrides=[f"env_wrapper=[{RR}, {RR}]"])
    assert parse_road_randomization("B,C,D@10-30") == road_randomization_spec(None)
    assert parse_road_randomization("D@15")["speeds_m_s"] == [15.0, 15.0]
    with pytest.raises(ValueError, match=r"--road-randomization.classes .*\['X'\]"):
        parse_road_randomization("B,X@10-30")
    with pytest.raises(ValueError, match="LO-HI"):
        parse_road_randomization("B,C@ten")
    with pytest.raises(ValueError, match="batched' takes no road randomisation"):
        make_vec_env(COMFORT, {}, 2, 0, None, 1, 0.99, vec_env="batched",
                     road_randomization={})
    for extra, msg in ((["--road-randomization", "B,C@0.1-20"],
                        "--road-randomization.speeds_m_s"),
                       (["--road-randomization", "--vec-env", "batched", "--set",
                         "env_wrapper=null"], "batched' takes no road randomisation")):
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            rc = main(["train", "--algo", "sac", *extra, "--out", str(tmp_path / "r"),
                       "--no-progress"])
        assert rc == 2 and msg in err.getvalue(), err.getvalue()
        assert not (tmp_path / "r").exists()  # refused before anything is written


# -- TQC ------------------------------------------------------------------------------------
@pytest.mark.slow
def test_tqc_smoke_with_road_randomization(tmp_path):
    """ces-train train --algo tqc --road-randomization: the bundle records the training
    roads, loads, and plays in the harness exactly as the training-time evaluation
    measured on the preset's road; ces-train evaluate names the training roads."""
    from controllers import evaluate, load_agent
    from training.cli import main
    from training.evaluate import scenario_for, trained_roads

    out = tmp_path / "tqc"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["train", "--algo", "tqc", "--road-randomization", "B,C,D@10-30",
                   "--total-steps", "600", "--set", "learning_starts=200", *SHORT,
                   "--eval-freq", "300", "--checkpoint-freq", "0", "--eval-episodes", "1",
                   "--test-episodes", "1", "--out", str(out), "--no-tensorboard",
                   "--no-progress"])
    assert rc == 0, buf.getvalue()
    m = json.loads((out / "seed_0" / "agent.json").read_text())
    assert m["algo"] == "TQC" and m["name"] == "tqc-Comfort-s0"
    rr = m["env"]["road_randomization"]
    assert rr["classes"] == ["B", "C", "D"] and rr["speeds_m_s"] == [10.0, 30.0]
    assert rr["wrapper"] == RR and m["observation"]["wrapper"] == KF
    assert m["training"]["hyperparams"]["env_wrapper"][0] == {RR: {
        "classes": ["B", "C", "D"], "speeds_m_s": [10.0, 30.0]}}
    assert trained_roads(m) == ("ISO 8608 class B, C or D (equally likely) at 10-30 m/s "
                                "(uniform), drawn per episode")
    agent = load_agent(out / "seed_0")
    assert agent.algo == "TQC" and not agent.recurrent
    assert agent.bundle.road_randomization["classes"] == ["B", "C", "D"]
    sc = scenario_for(m["env"]["id"], m["env"]["kwargs"])  # the preset's road
    res = evaluate(agent, sc, seeds=m["seeds"]["test_road_seeds"])
    assert res.table.rows[0]["status"] == "ok"
    assert res.table.rows[0]["return"] / 2.5 == pytest.approx(
        m["results"]["test"]["return_per_s"], rel=1e-6)


@pytest.mark.slow
def test_tqc_same_seed_same_actions_and_rewards(tmp_path):
    recs = []
    for k in range(2):
        recs.append(Recorder())
        run_quick("tqc", tmp_path / f"r{k}", 200, ["learning_starts=100"],
                  callbacks=[recs[-1]], road={"classes": ["B", "C", "D"]})
    np.testing.assert_array_equal(np.concatenate(recs[0].actions),
                                  np.concatenate(recs[1].actions))
    np.testing.assert_array_equal(np.concatenate(recs[0].rewards),
                                  np.concatenate(recs[1].rewards))


# -- RecurrentPPO ---------------------------------------------------------------------------
def test_recurrent_ppo_plays_alike_in_harness_and_training_eval(tmp_path):
    """A RecurrentPPO bundle (Kalman observation) through controllers.load_agent returns
    exactly what the training-time evaluation measured: the LSTM state is carried from
    decision to decision and zeroed at each episode start in both.  Dropping the state
    changes the result (so the test can fail); a second episode on the same road after
    another road gives the first one's return (the state is reset); on a 1 ms scenario
    the LSTM advances only at the agent's 5 ms decisions."""
    from controllers import evaluate, load_agent
    from training.envs import evaluate_on_seeds
    from training.evaluate import scenario_for

    out = tmp_path / "seed_0"
    m = run_quick("ppo_lstm", out, 512, LSTM_QUICK)
    assert m["algo"] == "RecurrentPPO" and m["observation"]["wrapper"] == KF
    agent = load_agent(out)
    assert agent.recurrent and agent.name == "ppo_lstm-Comfort-s0[sensors]"
    sc = scenario_for(m["env"]["id"], m["env"]["kwargs"])
    res = evaluate(agent, sc, seeds=[20000, 20001, 20000])
    rows = res.table.rows
    assert [r["status"] for r in rows] == ["ok"] * 3
    want = m["results"]["test"]["return_per_s"]
    assert rows[0]["return"] / 2.5 == pytest.approx(want, rel=1e-6)
    assert rows[2]["return"] == pytest.approx(rows[0]["return"], rel=1e-9)
    # the training-time evaluation of several roads at once gives each road's figure
    b = agent.bundle
    both = evaluate_on_seeds(b.model, m["env"]["id"], m["env"]["kwargs"], [20000, 20001],
                             b.normaliser, wrapper=KF)
    assert both["returns_per_s"] == pytest.approx([r["return"] / 2.5 for r in rows[:2]],
                                                  rel=1e-6)
    # without the carried state the agent plays differently
    stateless = load_agent(out)
    stateless.recurrent = False
    r0 = evaluate(stateless, sc, seeds=[20000]).table.rows[0]["return"]
    assert abs(r0 - rows[0]["return"]) > 1e-6 * abs(rows[0]["return"])
    fast = scenario_for(m["env"]["id"], m["env"]["kwargs"], control_period_s=1e-3,
                        name="1ms")
    res1 = evaluate(agent, fast, seeds=[20000])
    cur = res1.series[(agent.name, "1ms", 20000)]["current_command_a"]
    assert agent.hold_steps == 5 and np.all(cur.reshape(-1, 5) == cur.reshape(-1, 5)[:, :1])
    assert res1.table.rows[0]["return"] / 2.5 == pytest.approx(want, rel=0.05)


def test_recurrent_ppo_trains_alike_on_batched_and_dummy_vec_envs(tmp_path):
    """``vec_env="batched"`` gives RecurrentPPO exactly the actions, rewards and test
    return of DummyVecEnv (the episode starts that reset the LSTM state included); the
    two runs with the same seed are also the determinism check."""
    sets = [*LSTM_QUICK, "n_envs=3", "n_steps=100", "batch_size=50", "env_wrapper=null",
            "env_kwargs.episode_duration_s=1.0"]  # 200-step episodes: two per env
    recs = train_alike_on_both_vec_envs("ppo_lstm", tmp_path, 900, sets, run=run_quick)
    assert len(recs["dummy"].rewards) == 300  # 300 steps of each env: an episode ended

