"""Each reward term of the environment against its documented formula (issue 13).

The class docstring of :class:`ces_env.env.single.SemiActiveQuarterCarEnv` (*Rewards*) and
:class:`ces_env.env.config.RewardConfig` document

    r = r_comfort + r_road_holding + r_travel + r_end_stop + r_effort   (all <= 0)
    r_comfort      = -w_c  (a_w / a_ref)^2            a_w: Wk-weighted body acceleration
    r_road_holding = -w_rh (F_dyn / F_static)^2       F_static = (m_s + m_u) g
    r_travel       = -w_t  (deflection / bump_clearance)^2
    r_end_stop     = -w_s  per period with a bump or rebound stop in contact
    r_effort       = -w_e  (i / i_max)^2              i: delivered current

and, with ``per_second``, every term multiplied by the control period.  Here the formula
is evaluated from the truth in ``info`` and the configuration's references, with weights
and references far from the defaults (a term scaled by the wrong power of its reference
-- the road-holding weight divided by F_static instead of F_static^2 went undetected --
is off by orders of magnitude).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env.metrics import weight_signal
from ces_env.physics.car import GRAVITY_M_S2

#: Weights and references unlike the defaults (1, 1, 1, 0.1, 1, 0.01).
REWARD = {"comfort_weight": 2.0, "comfort_ref_m_s2": 0.5, "road_holding_weight": 3.0,
          "travel_weight": 0.7, "end_stop_weight": 5.0, "effort_weight": 0.2}
#: Stops 12 mm from the static ride height, so that a class C road reaches them (the
#: end-stop term is exercised) without crushing a rubber (the crush limit is 40 mm more).
DAMPER = {"bump_clearance_m": 0.012, "rebound_clearance_m": 0.012}


def _episode(per_second: bool, control_period_s: float, seed: int = 3):
    env = gym.make(ces_env.ENV_ID, fidelity="map", episode_duration_s=1.5,
                   control_period_s=control_period_s, damper=DAMPER,
                   reward={**REWARD, "per_second": per_second})
    obs, info0 = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    steps = []
    while True:
        obs, r, term, trunc, info = env.step(rng.uniform(-1.0, 1.0, 1).astype(np.float32))
        steps.append((r, info))
        if term or trunc:
            break
    return env.unwrapped, info0, steps


@pytest.mark.parametrize("per_second, dt", [(False, 1e-3), (True, 1e-3), (True, 2e-3)])
def test_reward_terms_follow_the_documented_formula(per_second, dt):
    env, _, steps = _episode(per_second, dt)
    cfg = env.config
    car = cfg.car_params
    f_static = (car.sprung_mass_kg + car.unsprung_mass_kg) * GRAVITY_M_S2  # docs/model.md §4
    i_max = cfg.valve.solenoid.current_max_a
    x_bump = cfg.damper.bump_clearance_m
    assert (x_bump, cfg.reward.comfort_ref_m_s2) == (0.012, 0.5)  # the overrides arrived
    scale = dt if per_second else 1.0
    n_stop = 0
    for r, info in steps:
        terms = info["rewards"]
        assert set(terms) == {"comfort", "road_holding", "travel", "end_stop", "effort"}
        # the dynamic tyre force is the tyre load less the static load
        assert info["tyre_force_dynamic_n"] == pytest.approx(
            info["tyre_load_n"] - f_static, abs=1e-6 * f_static)
        in_stop = info["bump_stop"] or info["rebound_stop"]
        n_stop += in_stop
        want = {
            "comfort": -REWARD["comfort_weight"]
            * (info["weighted_body_acceleration_m_s2"] / REWARD["comfort_ref_m_s2"]) ** 2,
            "road_holding": -REWARD["road_holding_weight"]
            * (info["tyre_force_dynamic_n"] / f_static) ** 2,
            "travel": -REWARD["travel_weight"] * (info["deflection_m"] / x_bump) ** 2,
            "end_stop": -REWARD["end_stop_weight"] if in_stop else 0.0,
            "effort": -REWARD["effort_weight"] * (info["current_a"] / i_max) ** 2,
        }
        for k, w in want.items():
            # rounding only: the env folds the references into its weights once
            assert terms[k] == pytest.approx(scale * w, rel=1e-9, abs=1e-15), (k, info["time_s"])
        assert r == pytest.approx(sum(terms.values()), rel=1e-12, abs=1e-15)
    # every term was active somewhere (else its check above proves little)
    assert 0 < n_stop < len(steps)
    for k in ("comfort", "road_holding", "travel", "effort"):
        assert min(s[1]["rewards"][k] for s in steps) < 0.0, k


def test_comfort_term_uses_the_wk_weighted_acceleration():
    """a_w of the comfort term is the ISO 2631-1 Wk weighting of the body acceleration,
    filtered online from the first step: the offline filter of the series gives it."""
    dt = 2e-3
    _, _, steps = _episode(False, dt)
    acc = np.array([s[1]["body_acceleration_m_s2"] for s in steps])
    a_w = np.array([s[1]["weighted_body_acceleration_m_s2"] for s in steps])
    np.testing.assert_allclose(a_w, weight_signal(acc, 1.0 / dt, "Wk"), rtol=1e-9,
                               atol=1e-12 * np.abs(a_w).max())
    assert not np.allclose(a_w, acc, rtol=0.1)  # weighted, not the raw acceleration


def test_per_second_return_is_independent_of_the_control_period():
    """RewardConfig.per_second: the return is the time integral of the cost rate, the same
    at any control period; without it the return grows as 1 / control_period_s.  The same
    road (seed) and a constant action at 1 and 5 ms; what differs is the sampling of the
    Wk filter and of the integrand (measured 0.7 %, tested at 2 %)."""
    ret = {}
    for per_second in (False, True):
        for dt in (1e-3, 5e-3):
            env = gym.make(ces_env.ENV_ID, fidelity="map", episode_duration_s=3.0,
                           control_period_s=dt, reward={"per_second": per_second})
            env.reset(seed=3)
            total = 0.0
            while True:
                _, r, term, trunc, _ = env.step(np.array([-0.5], np.float32))
                total += r
                if term or trunc:
                    break
            ret[per_second, dt] = total
    assert ret[True, 1e-3] < 0.0
    assert ret[True, 5e-3] == pytest.approx(ret[True, 1e-3], rel=0.02)
    assert ret[False, 1e-3] / ret[False, 5e-3] == pytest.approx(5.0, rel=0.02)
    assert ret[False, 1e-3] * 1e-3 == pytest.approx(ret[True, 1e-3], rel=1e-9)
