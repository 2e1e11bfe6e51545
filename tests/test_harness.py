"""The evaluation harness (issue 4 §5): common random numbers, tidy metrics, policies,
crash isolation, progress and process-parallel runs."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import (
    PassiveConstant,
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
    """A stand-in for a trained SB3 policy: predict(obs, deterministic) -> (action, state)."""

    def predict(self, obs, deterministic=True):
        return np.array([0.8], np.float32), None  # action in amperes (harness envs)


@pytest.fixture(scope="module")
def result():
    ctrls = {"soft": PassiveConstant("softest"), "sky": SkyhookOnOff(),
             "boom": Exploding(), "policy": ConstPolicy(),
             "fixed": PassiveConstant(0.8)}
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
    # the policy commanding 0.8 A is exactly the passive 0.8 A law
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
