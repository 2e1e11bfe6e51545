"""The evaluation harness (issue 4 §5): common random numbers, tidy metrics, policies,
crash isolation, progress and process-parallel runs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env.env.single import action_to_current
from controllers import (
    PassiveConstant,
    PolicyController,
    Scenario,
    SkyhookOnOff,
    best_constant_current,
    evaluate,
)
from controllers.base import Controller

SC = Scenario(name="C-map", fidelity="map", duration_s=2.5, discard_s=0.5)


class Exploding(Controller):
    """Raises after a few steps (crash isolation)."""

    label = "exploding"
    needs = ("deflection_rate",)

    def _reset_law(self):
        self.k = 0

    def command(self, m):
        self.k += 1
        if self.k > 50:
            raise RuntimeError("boom")
        return 0.8


class ConstPolicy:
    """A stand-in for a trained SB3 policy on the registered env: Box(-1, 1) actions."""

    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def predict(self, obs, deterministic=True):
        return np.array([0.0], np.float32), None  # normalised 0: the middle of the range


#: The current a normalised 0 maps to, by the registered environment's own mapping.
MID_A = action_to_current([0.0], "normalised", (0.3, 1.6))


@pytest.fixture(scope="module")
def result():
    ctrls = {"soft": PassiveConstant("softest"), "sky": SkyhookOnOff(),
             "boom": Exploding(), "policy": ConstPolicy(),
             "fixed": PassiveConstant(MID_A)}
    seen = []
    res = evaluate(ctrls, SC, seeds=[0, 1], progress=lambda d, n, r: seen.append((d, n)))
    return res, seen


def test_table_is_tidy_and_complete(result):
    res, seen = result
    t = res.table
    assert len(t) == 5 * 2
    assert [(r["controller"], r["seed"]) for r in t][:5] == [
        ("soft", 0), ("sky", 0), ("boom", 0), ("policy", 0), ("fixed", 0)]
    for col in ("controller", "scenario", "seed", "status", "awk_rms_m_s2",
                "tyre_load_rms_ratio", "deflection_rms_m", "damper_energy_j", "return"):
        assert col in t.columns
    ok = t.where(controller="sky", seed=0).rows[0]
    assert ok["status"] == "ok" and ok["awk_rms_m_s2"] > 0
    assert ok["damper_energy_j"] > 0  # a semi-active damper only dissipates
    assert seen[-1] == (10, 10)
    assert res.table.format()  # plain-text summary renders


def test_rows_carry_dynamic_travel_ride_height_and_usage(result):
    """The travel metrics of every row, recomputed from its series and the env's damper."""
    res, _ = result
    damper = SC.make_env().unwrapped.config.damper
    for r in res.table:
        if r["status"] != "ok":
            continue
        ser = res.series[(r["controller"], r["scenario"], r["seed"])]
        i0 = int(round(SC.discard_s / (ser["t_s"][1] - ser["t_s"][0])))
        x = ser["deflection_m"][i0:]
        assert r["travel_dynamic_rms_m"] == pytest.approx(np.std(x), rel=1e-12)
        assert r["ride_height_change_m"] == pytest.approx(np.mean(x), rel=1e-12)
        assert r["travel_peak_bump_m"] == pytest.approx(max(0.0, -x.min()), rel=1e-12)
        assert r["travel_peak_rebound_m"] == pytest.approx(max(0.0, x.max()), rel=1e-12)
        assert r["travel_bump_usage"] == pytest.approx(
            r["travel_peak_bump_m"] / damper.bump_clearance_m, rel=1e-12)
        assert r["travel_rebound_usage"] == pytest.approx(
            r["travel_peak_rebound_m"] / damper.rebound_clearance_m, rel=1e-12)
        assert 0.0 < r["travel_bump_usage"] < 1.0  # class C at 2.5 s: well clear of the stop


def test_crash_is_reported_and_others_kept(result):
    res, _ = result
    assert {(f.controller, f.scenario, f.seed) for f in res.failures} == {
        ("boom", "C-map", 0), ("boom", "C-map", 1)}
    assert "boom" in res.failures[0].error and "RuntimeError" in res.failures[0].traceback
    assert all(r["status"] == "ok" for r in res.table if r["controller"] != "boom")


def test_common_random_numbers_and_policy_plugs_in(result):
    res, _ = result
    s = res.series
    for seed in (0, 1):
        road = s[("soft", "C-map", seed)]["road_height_m"]
        for name in ("sky", "policy", "fixed"):
            np.testing.assert_array_equal(s[(name, "C-map", seed)]["road_height_m"], road)
    assert not np.array_equal(s[("soft", "C-map", 0)]["road_height_m"],
                              s[("soft", "C-map", 1)]["road_height_m"])
    # the normalised policy's 0 is the middle of the range (0.95 A), as in the registered
    # env, and then exactly the passive law at that current (issue 10: it was 0.30 A)
    np.testing.assert_allclose(s[("policy", "C-map", 0)]["current_command_a"], 0.95,
                               rtol=1e-6)
    np.testing.assert_array_equal(s[("policy", "C-map", 0)]["body_acceleration_m_s2"],
                                  s[("fixed", "C-map", 0)]["body_acceleration_m_s2"])


@pytest.mark.slow
def test_parallel_equals_serial(result):
    res, _ = result
    par = evaluate({"soft": PassiveConstant("softest"), "sky": SkyhookOnOff()}, SC,
                   seeds=[0, 1], processes=2, keep_series=False)
    for r in par.table:
        ref = res.table.where(controller=r["controller"], seed=r["seed"]).rows[0]
        assert r["awk_rms_m_s2"] == ref["awk_rms_m_s2"]


def test_best_constant_current():
    best, table = best_constant_current(SC, seeds=[0], currents_a=[0.3, 0.9, 1.6])
    awk = {r["controller"]: r["awk_rms_m_s2"] for r in table}
    assert best == 0.3 and awk["passive_0.30A"] == min(awk.values())


class SweepPolicy:
    """A normalised Box(-1, 1) policy, open loop: a fixed action sequence (out-of-range
    actions included, which both paths must clip alike)."""

    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    ACTIONS = np.array([-1.0, -0.5, 0.0, 0.25, 1.0, 1.7, -3.0, 0.6], np.float32)

    def __init__(self):
        self.k = 0

    def predict(self, obs, deterministic=True):
        a = self.ACTIONS[self.k % self.ACTIONS.size]
        self.k += 1
        return np.array([a], np.float32), None


def test_normalised_policy_gets_the_same_currents_in_harness_and_env():
    """Issue 10: the harness maps a Box(-1, 1) policy as the registered env does (+1 ->
    1.60 A, 0 -> 0.95 A), driven the way a user drives each."""
    env = gym.make(ces_env.ENV_ID, fidelity="map", episode_duration_s=0.2,
                   road={"road_class": "C", "speed_m_s": 20.0})
    assert env.action_space == SweepPolicy.action_space
    pol = SweepPolicy()
    obs, _ = env.reset(seed=0)
    in_env = []
    for _ in range(40):
        act, _ = pol.predict(obs)
        obs, _, _, _, info = env.step(act)
        in_env.append(info["current_command_a"])
    sc = Scenario(name="short", fidelity="map", duration_s=0.04, discard_s=0.0)
    res = evaluate({"sweep": SweepPolicy()}, sc, seeds=[0])
    in_harness = res.series[("sweep", "short", 0)]["current_command_a"]
    np.testing.assert_allclose(in_harness, in_env, rtol=1e-6)  # float32 amperes
    np.testing.assert_allclose(in_env[:8], [0.3, 0.625, 0.95, 1.1125, 1.6, 1.6, 0.3, 1.34],
                               rtol=1e-6)


def test_policy_action_space_is_read_or_refused():
    class NoSpace:
        def predict(self, obs, deterministic=True):
            return np.array([0.0], np.float32), None

    class Odd(NoSpace):
        action_space = gym.spaces.Box(0.0, 5.0, (1,), np.float32)

    class Amperes(NoSpace):
        action_space = gym.spaces.Box(0.3, 1.6, (1,), np.float32)

        def predict(self, obs, deterministic=True):
            return np.array([1.2], np.float32), None

    env = SC.make_env()
    with pytest.raises(ValueError, match="not a Box"):
        PolicyController(NoSpace())
    with pytest.raises(ValueError, match=r"Box\(0, 5\) is neither"):
        PolicyController(Odd()).bind(env)
    p = PolicyController(Amperes()).bind(env)  # the env's current range: amperes
    p.reset()
    assert p.action_mode == "amperes" and p(None) == pytest.approx(1.2)
    q = PolicyController(NoSpace(), action_mode="normalised").bind(env)
    q.reset()
    assert q(None) == pytest.approx(0.95)
    # the harness reports the refusal as a failed run, naming the reason
    res = evaluate({"odd": Odd()}, SC, seeds=[0])
    assert res.failures and "neither" in res.failures[0].error


def test_policy_holds_its_action_between_decisions():
    """A policy trained at 10 ms decides every 10th step of a 1 ms scenario."""
    sc = Scenario(name="1ms", fidelity="map", duration_s=0.05, discard_s=0.0)
    pol = SweepPolicy()
    res = evaluate({"held": PolicyController(pol, control_period_s=0.01)}, sc, seeds=[0])
    cur = res.series[("held", "1ms", 0)]["current_command_a"]
    assert cur.size == 50 and pol.k == 5
    np.testing.assert_allclose(cur.reshape(5, 10), np.repeat(
        [[0.3], [0.625], [0.95], [1.1125], [1.6]], 10, axis=1), rtol=1e-6)
    with pytest.raises(ValueError, match="must divide"):
        PolicyController(SweepPolicy(), control_period_s=0.0025).bind(
            Scenario(fidelity="map", env_kwargs={"control_period_s": 0.002}).make_env())
