"""The road-relative reward of the training episodes, its yardstick table and the road
roughness observation (issue 10): each checked against its formula written out here, not
against the code's own numbers."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import ces_env  # noqa: F401  (registers the presets)
from ces_env import TASK_IDS

COMFORT = TASK_IDS["Comfort"]


def _table(a_c=(0.5, 0.8), f_c=(1.5e6, 2.5e6), speeds=(15.0, 20.0)):
    """A hand-made yardstick table on the presets' environment (costs chosen, not measured)."""
    from training.road_references import RoadReferences

    rows = {"speeds_m_s": list(speeds), "best_current_a": [0.4, 0.5],
            "awk_sq_mean_m2_s4": list(a_c), "tyre_force_sq_mean_n2": list(f_c)}
    d_rows = {**rows, "awk_sq_mean_m2_s4": [2 * a for a in a_c],
              "tyre_force_sq_mean_n2": [3 * f for f in f_c]}
    return RoadReferences({"env": {"task": "Comfort", "fidelity": "map",
                                   "control_period_s": 0.005, "episode_duration_s": 5.0},
                           "classes": {"C": rows, "D": d_rows}})


def test_reward_spec_is_validated():
    from training.envs import road_randomization_spec, road_reward_spec

    assert "reward" not in road_randomization_spec(None)  # the default run is unchanged
    spec = road_randomization_spec({"classes": ["C"], "reward": {"price_rate": 0.5}})
    assert spec["reward"] == {"tyre_price": 1.0, "price_rate": 0.5, "target_tyre_ratio": 1.0}
    bad = [({"price": 1}, r"unknown key\(s\) \['price'\]; allowed: \['tyre_price', "
                          r"'price_rate', 'target_tyre_ratio'\]"),
           ({"tyre_price": -1},
            r"road_randomization.reward.tyre_price = -1 is outside .*\[0.0, 100.0\]"),
           ({"target_tyre_ratio": 3}, r"target_tyre_ratio = 3 is outside .*\[0.5, 2.0\]"),
           ({"price_rate": "fast"}, "road_randomization.reward.price_rate"),
           ([1.0], "must be a mapping")]
    for value, msg in bad:
        with pytest.raises(ValueError, match=msg):
            road_reward_spec(value)
    with pytest.raises(ValueError, match=r"road_randomization.reward.tyre_price"):
        road_randomization_spec({"reward": {"tyre_price": math.nan}})


def test_yardstick_lookup_interpolates_a_power_law_exactly_and_refuses_outside():
    """Costs proportional to a power of the speed are reproduced between the tabled
    speeds (the log-log interpolation's design case); outside the table, an unknown class
    and another environment are refused, naming the field."""
    from ces_env.env.presets import task_preset

    v = np.array([15.0, 20.0])
    tab = _table(a_c=tuple(0.3 * (v / 15.0) ** 1.3), f_c=tuple(1e6 * (v / 15.0) ** 0.7))
    ref = tab.lookup("C", 17.0)
    assert ref.awk_sq_mean_m2_s4 == pytest.approx(0.3 * (17.0 / 15.0) ** 1.3, rel=1e-12)
    assert ref.tyre_force_sq_mean_n2 == pytest.approx(1e6 * (17.0 / 15.0) ** 0.7, rel=1e-12)
    assert ref.best_current_a == 0.4 and tab.lookup("C", 19.0).best_current_a == 0.5
    with pytest.raises(ValueError, match=r"speed_m_s = 21 is outside .* class C \[15, 20\]"):
        tab.lookup("C", 21.0)
    with pytest.raises(ValueError, match="road_class = 'B' is not one of"):
        tab.lookup("B", 17.0)
    tab.check_env(task_preset("Comfort").config())
    with pytest.raises(ValueError, match=r"control_period_s = 0.001.*measured at 0.005"):
        tab.check_env(task_preset("Comfort").config(control_period_s=1e-3))


def test_road_relative_reward_follows_its_formula():
    """Each step: r = travel + end_stop + effort (the env's terms) - dt (a_w^2 / A^2 +
    lambda F_dyn^2 / F^2) / (1 + lambda) with the drawn road's yardstick and its class's
    price (set between episodes as the run's dual ascent sets it); the episode's mean
    relative costs at its end."""
    from training.envs import RoadRandomization

    tab = _table()
    env = RoadRandomization(gym.make(COMFORT, episode_duration_s=0.5), classes=["C", "D"],
                            speeds_m_s=[15, 20], references=tab,
                            reward={"tyre_price": 0.7, "price_rate": 0.4,
                                    "target_tyre_ratio": 0.9})
    dt = 0.005
    assert env.tyre_prices == {"C": 0.7, "D": 0.7}
    seen = set()
    for ep in range(6):
        prices = {"C": 0.3 * ep, "D": 2.0 - 0.2 * ep}
        env.set_tyre_prices(prices)
        _, info = env.reset(seed=ep if ep == 0 else None)
        cls, speed = info["road_class"], info["speed_m_s"]
        seen.add(cls)
        ref = tab.lookup(cls, speed)
        lam = prices[cls]
        tyre_sum, comfort_sum, n, done = 0.0, 0.0, 0, False
        act = np.array([0.8 if ep % 2 else -0.8], np.float32)  # stiff, then soft
        while not done:
            _, r, term, trunc, info = env.step(act)
            c = info["weighted_body_acceleration_m_s2"] ** 2 / ref.awk_sq_mean_m2_s4
            t = info["tyre_force_dynamic_n"] ** 2 / ref.tyre_force_sq_mean_n2
            terms = info["rewards"]
            want = (terms["travel"] + terms["end_stop"] + terms["effort"]
                    - dt * (c + lam * t) / (1.0 + lam))
            assert r == pytest.approx(want, rel=1e-12, abs=1e-15)
            comfort_sum, tyre_sum, n = comfort_sum + c, tyre_sum + t, n + 1
            done = term or trunc
        rel = info["road_relative"]
        assert rel["road_class"] == cls and rel["tyre_price"] == lam
        assert rel["tyre_ratio_sq"] == pytest.approx(tyre_sum / n, rel=1e-12)
        assert rel["comfort_ratio_sq"] == pytest.approx(comfort_sum / n, rel=1e-12)
        assert env.tyre_prices == prices  # the wrapper itself never moves a price
    assert seen == {"C", "D"}
    with pytest.raises(ValueError, match="road_class = 'B' is not one of"):
        env.set_tyre_prices({"B": 1.0})
    with pytest.raises(ValueError, match=r"tyre_prices.C = 101 is outside"):
        env.set_tyre_prices({"C": 101})
    with pytest.raises(ValueError, match="has no reward"):
        RoadRandomization(gym.make(COMFORT)).set_tyre_prices({"C": 1.0})


class _ConstantPolicy:
    """A stand-in model: the same action at every decision."""

    def __init__(self, action: float) -> None:
        self.action = action

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((len(obs), 1), self.action, np.float32), None


def test_dual_ascent_moves_each_price_by_its_deterministic_validation_episodes(tmp_path):
    """RunLoop.update_tyre_prices: for each class, r = the mean over the validation roads
    at the lowest and highest speed of RMS F_dyn over the yardstick's; the new price is
    clip(lambda + rate (r^2 - target^2), 0, 100), written into every training env.  The
    tyre forces are re-measured here with plain environments at the policy's constant
    current, on the same roads."""
    import io

    from training.envs import make_vec_env
    from training.hyperparams import load_hyperparams
    from training.road_references import RoadReferences
    from training.run import RunOptions
    from training.run.loop import RunLoop

    rr = {"classes": ["C", "D"], "speeds_m_s": [15, 20],
          "reward": {"tyre_price": 1.5, "price_rate": 2.0, "target_tyre_ratio": 0.98}}
    hp = load_hyperparams("ppo", COMFORT, road_randomization=rr,
                          overrides=["env_wrapper=null", "normalize=false", "n_envs=2",
                                     "env_kwargs.episode_duration_s=1.0"])
    opts = RunOptions(n_eval_episodes=2, progress=False, tensorboard=False)
    run = RunLoop(hp, tmp_path, 0, 1000, opts, io.StringIO())
    run.venv, run.vn = make_vec_env(hp.env_id, hp.env_kwargs, 2, 0, None, 1, 0.99,
                                    road_randomization=hp.road_randomization)
    run.model = _ConstantPolicy(0.5)  # action 0.5: 1.275 A
    new = run.update_tyre_prices()
    refs = RoadReferences()
    env = gym.make(COMFORT, episode_duration_s=1.0)
    want = {}
    for cls, lam in (("C", 1.5), ("D", 1.5)):
        ratios = []
        for speed in (15.0, 20.0):
            rms = []
            for seed in run.val_seeds:
                env.reset(seed=seed, options={"road_class": cls, "speed_m_s": speed})
                f2, done = [], False
                while not done:
                    *_, term, trunc, info = env.step(np.array([0.5], np.float32))
                    f2.append(info["tyre_force_dynamic_n"] ** 2)
                    done = term or trunc
                rms.append(math.sqrt(np.mean(f2)))
            ratios.append(np.mean(rms) / math.sqrt(
                refs.lookup(cls, speed).tyre_force_sq_mean_n2))
        r = float(np.mean(ratios))
        want[cls] = min(max(lam + 2.0 * (r * r - 0.98 ** 2), 0.0), 100.0)
    assert new == pytest.approx(want, rel=1e-9)
    assert want["C"] < 1.5  # a stiff damper holds the tyre on C: its price falls
    for prices in run.venv.get_attr("tyre_prices"):
        assert prices == pytest.approx(want, rel=1e-9)
    assert run.tyre_prices() == " ".join(f"{c}:{want[c]:.4g}" for c in ("C", "D"))


class _SavingConstantPolicy(_ConstantPolicy):
    """A constant stand-in model that records where it was saved."""

    def save(self, path) -> None:
        self.saved_to = path

    _logger = None


def test_best_model_is_chosen_by_the_road_relative_score_on_every_class(tmp_path):
    """select_by='road_relative' (the default with a road-relative reward): the score is
    the mean road-relative return per second over the randomisation's classes at its
    lowest and highest speed, re-measured here with plain environments and the reward's
    formula; the model kept is the one with the best score, whatever the preset's own
    return says."""
    import io

    from training.envs import RoadRandomization, make_vec_env
    from training.hyperparams import load_hyperparams
    from training.run import RunOptions
    from training.run.loop import RunLoop

    rr = {"classes": ["C", "D"], "speeds_m_s": [15, 20], "reward": {"tyre_price": 1.0}}
    hp = load_hyperparams("ppo", COMFORT, road_randomization=rr,
                          overrides=["env_wrapper=null", "normalize=false", "n_envs=2",
                                     "env_kwargs.episode_duration_s=1.0"])
    opts = RunOptions(n_eval_episodes=2, progress=False, tensorboard=False)
    run = RunLoop(hp, tmp_path, 0, 1000, opts, io.StringIO())
    assert run.select_by == "road_relative"
    run.venv, run.vn = make_vec_env(hp.env_id, hp.env_kwargs, 2, 0, None, 1, 0.99,
                                    road_randomization=hp.road_randomization)
    run.dt = 5e-3
    scores = {}
    for step, action in enumerate((-1.0, -0.6, 0.6)):  # 0.3, 0.56, 1.34 A
        run.model = _SavingConstantPolicy(action)
        run.validate(step)
        # the score re-measured: the road-relative reward of plain wrapped envs
        per = []
        for cls in ("C", "D"):
            for speed in (15.0, 20.0):
                env = RoadRandomization(gym.make(COMFORT, episode_duration_s=1.0),
                                        classes=[cls], speeds_m_s=[speed, speed],
                                        reward=rr["reward"])
                rets = []
                for seed in run.val_seeds:
                    env.reset(seed=seed)
                    total, n, done = 0.0, 0, False
                    while not done:
                        _, r, term, trunc, _ = env.step(np.array([action], np.float32))
                        total, n, done = total + r, n + 1, term or trunc
                    rets.append(total / (n * 5e-3))
                per.append(np.mean(rets))
        scores[step] = float(np.mean(per))
        assert run.curve[-1]["val_score"] == pytest.approx(scores[step], rel=1e-6)  # float32
        assert run.curve[-1]["val_road_relative_per_s"] == run.curve[-1]["val_score"]
    best = max(scores, key=scores.get)
    assert run.best_step == best and run.best_score == pytest.approx(scores[best])
    own = [r["val_return_per_s"] for r in run.curve]
    assert int(np.argmax(own)) != best  # the preset's return would have kept another
    with pytest.raises(ValueError, match="needs a road-relative reward"):
        RunLoop(load_hyperparams("ppo", COMFORT), tmp_path, 0, 1000,
                RunOptions(select_by="road_relative", progress=False), io.StringIO())


def test_goal_score_of_a_dual_ascent_run_is_the_goal_in_its_own_terms(tmp_path):
    """select_by='goal' (the default with a dual ascent): minus the mean over (class,
    speed) of the Wk RMS over the yardstick's, minus 10 x the mean excess of the tyre-load
    ratio over the target; re-measured with plain environments and the table."""
    import io

    from training.envs import make_vec_env
    from training.hyperparams import load_hyperparams
    from training.road_references import RoadReferences
    from training.run import RunOptions
    from training.run.loop import GOAL_PENALTY, RunLoop

    rr = {"classes": ["C", "D"], "speeds_m_s": [15, 20],
          "reward": {"tyre_price": 1.0, "price_rate": 2.0, "target_tyre_ratio": 0.9}}
    hp = load_hyperparams("ppo", COMFORT, road_randomization=rr,
                          overrides=["env_wrapper=null", "normalize=false", "n_envs=2",
                                     "env_kwargs.episode_duration_s=1.0"])
    run = RunLoop(hp, tmp_path, 0, 1000, RunOptions(n_eval_episodes=1, progress=False,
                                                    tensorboard=False), io.StringIO())
    assert run.select_by == "goal" and GOAL_PENALTY == 10.0
    run.venv, run.vn = make_vec_env(hp.env_id, hp.env_kwargs, 2, 0, None, 1, 0.99,
                                    road_randomization=hp.road_randomization)
    run.model = _ConstantPolicy(-1.0)  # the softest current: a soft, tyre-heavy setting
    got = run.goal_score(run.road_relative_validation())
    refs = RoadReferences()
    env = gym.make(COMFORT, episode_duration_s=1.0)
    comfort, excess = [], []
    for cls in ("C", "D"):
        for speed in (15.0, 20.0):
            env.reset(seed=run.val_seeds[0], options={"road_class": cls, "speed_m_s": speed})
            a2, f2, done = [], [], False
            while not done:
                *_, term, trunc, info = env.step(np.array([-1.0], np.float32))
                a2.append(info["weighted_body_acceleration_m_s2"] ** 2)
                f2.append(info["tyre_force_dynamic_n"] ** 2)
                done = term or trunc
            ref = refs.lookup(cls, speed)
            comfort.append(math.sqrt(np.mean(a2) / ref.awk_sq_mean_m2_s4))
            excess.append(max(0.0, math.sqrt(np.mean(f2) / ref.tyre_force_sq_mean_n2)
                              - 0.9))
    want = -np.mean(comfort) - 10.0 * np.mean(excess)
    assert got == pytest.approx(want, rel=1e-6)
    assert np.mean(excess) > 0  # the softest setting is over a 0.9 target on class D


def test_road_relative_reward_refuses_draws_without_a_yardstick():
    from training.envs import RoadRandomization

    with pytest.raises(ValueError, match=r"speed_m_s = 25 is outside"):
        RoadRandomization(gym.make(COMFORT), classes=["C"], speeds_m_s=[15, 25],
                          references=_table(), reward={})
    with pytest.raises(ValueError, match="road_class = 'B'"):
        RoadRandomization(gym.make(COMFORT), classes=["B", "C"], speeds_m_s=[15, 20],
                          references=_table(), reward={})
    with pytest.raises(ValueError, match="control_period_s"):
        RoadRandomization(gym.make(COMFORT, control_period_s=0.01), classes=["C"],
                          speeds_m_s=[15, 20], references=_table(), reward={})


def test_shipped_yardstick_reproduces_in_the_training_env():
    """The shipped table's training-env costs of its best current, re-measured on its own
    seeds for one road (re-run ``python -m training.road_references --write`` after a
    physics change), and the best currents are a physical ordering: a rougher road's
    comfort-best constant is no softer."""
    from ces_env.env.presets import task_preset
    from ces_env.env.single import SemiActiveQuarterCarEnv
    from training.road_references import RoadReferences

    refs = RoadReferences()
    rows = refs.table["classes"]["C"]
    k = rows["speeds_m_s"].index(20.0)
    env = SemiActiveQuarterCarEnv(task_preset("Comfort").config(action_mode="amperes"))
    refs.check_env(env.config)
    act = np.array([rows["best_current_a"][k]], np.float32)
    a, f = [], []
    for s in refs.table["seeds"]:
        env.reset(seed=s, options={"road_class": "C", "speed_m_s": 20.0})
        done = False
        while not done:
            _, _, term, trunc, info = env.step(act)
            a.append(info["weighted_body_acceleration_m_s2"] ** 2)
            f.append(info["tyre_force_dynamic_n"] ** 2)
            done = term or trunc
    assert np.mean(a) == pytest.approx(rows["awk_sq_mean_m2_s4"][k], rel=1e-9)
    assert np.mean(f) == pytest.approx(rows["tyre_force_sq_mean_n2"][k], rel=1e-9)
    c, d = refs.table["classes"]["C"], refs.table["classes"]["D"]
    assert all(x <= y for x, y in zip(c["best_current_a"], d["best_current_a"], strict=True))


@pytest.mark.slow
def test_shipped_best_current_is_the_goal_scenarios_comfort_best():
    """The best constant of one tabled road is still the best of its grid neighbours when
    searched again in the goal's scenario on the table's seeds (the harness's search, as
    ``ces-train evaluate`` runs it, over the tabled current and the currents 0.1 A either
    side: 60 episodes instead of the whole grid's 280, which took 5 minutes; the whole
    table is re-measured by ``python -m training.road_references --check``)."""
    from controllers import best_constant_current
    from training.road_references import RoadReferences, _goal_scenario

    refs = RoadReferences()
    rows = refs.table["classes"]["D"]
    k = rows["speeds_m_s"].index(15.0)
    tabled = rows["best_current_a"][k]
    near = [round(tabled + d, 6) for d in (-0.1, 0.0, 0.1)]
    best, _ = best_constant_current(_goal_scenario("D", 15.0), refs.table["seeds"],
                                    currents_a=near, processes=2)
    assert best == pytest.approx(tabled)


def test_roughness_observation_is_the_bias_corrected_running_rms():
    """The appended entry against the weighted mean written out: sqrt(sum_i w_i a_i^2 /
    sum_i w_i), w_i = (1 - b)^(k - i), over the wheel accelerometer's readings since the
    reset; the estimates before it are EstimatorObservation's."""
    from controllers.observers import EstimatorObservation, RoughnessObservation

    env = RoughnessObservation(gym.make(COMFORT, episode_duration_s=2.5))
    ref = EstimatorObservation(gym.make(COMFORT, episode_duration_s=2.5))
    assert env.observation_names[-1] == "wheel_acceleration_rms"
    assert env.observation_space.shape == (ref.observation_space.shape[0] + 1,)
    names = env.unwrapped.observation_names
    j = names.index("wheel_acceleration")
    b = env.unwrapped.dt / RoughnessObservation.TIME_CONSTANT_S
    rng = np.random.default_rng(0)
    for seed in (3, 4):
        obs, _ = env.reset(seed=seed)
        r_obs, _ = ref.reset(seed=seed)
        readings = [float(obs[j])]
        for step in range(300):
            assert np.array_equal(obs[:-1], r_obs)
            w = (1.0 - b) ** np.arange(len(readings) - 1, -1, -1)
            want = math.sqrt(np.sum(w * np.square(readings)) / np.sum(w))
            assert obs[-1] == pytest.approx(want, rel=1e-5), step
            act = rng.uniform(-1, 1, 1).astype(np.float32)
            obs, *_ = env.step(act)
            r_obs, *_ = ref.step(act)
            readings.append(float(obs[j]))
    assert env.observation_space.contains(obs)


def test_road_relative_hyperparameter_file_trains_and_records_its_reward(tmp_path):
    """The shipped file (the shipped agent's) loads, trains a few steps, and the bundle
    records the road-relative reward and the prices on its learning curve."""
    import csv
    from pathlib import Path

    from training.evaluate import trained_roads
    from training.hyperparams import load_hyperparams
    from training.run import RunOptions, train_run

    path = Path(__file__).resolve().parents[1] / "training" / "hyperparams" / \
        "road_relative" / "ppo.yml"
    hp = load_hyperparams("ppo", COMFORT, path=path,
                          overrides=["n_steps=128", "batch_size=64", "n_epochs=1",
                                     "n_envs=2"])
    assert hp.road_randomization == {"classes": ["C", "D"], "speeds_m_s": [15.0, 20.0],
                                     "reward": {"tyre_price": 1.0, "price_rate": 0.0,
                                                "target_tyre_ratio": 1.0}}
    assert hp.env_wrapper == "controllers.observers.RoughnessObservation"
    dual = load_hyperparams("ppo", COMFORT, path=path.with_name("ppo_dual_ascent.yml"))
    assert dual.road_randomization["reward"] == {"tyre_price": 1.0, "price_rate": 2.0,
                                                 "target_tyre_ratio": 0.98}
    assert dual.raw["env_wrapper"][1] == hp.raw["env_wrapper"][1]
    opts = RunOptions(eval_freq=256, n_eval_episodes=1, n_test_episodes=1,
                      checkpoint_freq=0, progress=False, tensorboard=False)
    m = train_run(hp, tmp_path / "seed_0", 0, 512, opts)
    assert m["env"]["road_randomization"]["reward"]["tyre_price"] == 1.0
    assert "reward relative to each road's best constant (tyre price 1)" in trained_roads(m)
    with open(tmp_path / "seed_0" / "learning_curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and all(r["tyre_prices"] == "C:1 D:1" for r in rows)


def test_a_resumed_dual_ascent_goes_on_from_its_checkpointed_prices(tmp_path):
    """The tyre prices are in every checkpoint's state.json and a resume sets them in the
    new training envs (it used to start again from tyre_price)."""
    import json

    from stable_baselines3.common.callbacks import BaseCallback

    from training.hyperparams import load_hyperparams
    from training.run import RunOptions, resume_run, train_run

    rr = {"classes": ["C", "D"], "speeds_m_s": [15, 20],
          "reward": {"tyre_price": 1.0, "price_rate": 2.0, "target_tyre_ratio": 0.98}}
    hp = load_hyperparams("ppo", COMFORT, road_randomization=rr, overrides=[
        "env_wrapper=null", "n_envs=2", "n_steps=64", "batch_size=64", "n_epochs=1",
        "env_kwargs.episode_duration_s=1.0"])
    out = tmp_path / "run"
    opts = RunOptions(eval_freq=128, n_eval_episodes=1, n_test_episodes=1,
                      checkpoint_freq=128, progress=False, tensorboard=False)
    train_run(hp, out, 0, 256, opts)
    (ck,) = sorted((out / "checkpoints").glob("step_*"))[-1:]
    prices = json.loads((ck / "state.json").read_text())["tyre_prices"]
    assert set(prices) == {"C", "D"} and prices != {"C": 1.0, "D": 1.0}

    class Seen(BaseCallback):
        def _on_training_start(self) -> None:
            self.prices = self.training_env.get_attr("tyre_prices")

        def _on_step(self) -> bool:
            return True

    seen = Seen()
    resume_run(out, total_steps=384, callbacks=[seen])
    assert all(p == pytest.approx(prices) for p in seen.prices)
