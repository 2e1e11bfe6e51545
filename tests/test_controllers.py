"""Controller laws: switching rules on crafted inputs (physics.md §7), the command range,
the inverse valve map, the LQR gain, and the two closed-loop claims of issue 4 §6."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from ces_env.car import quarter_car_matrices
from ces_env.env import SemiActiveQuarterCarEnv
from controllers import (
    ADD,
    ClippedLQR,
    ForceTracking,
    GroundhookContinuous,
    GroundhookOnOff,
    HybridSkyGround,
    InverseValveMap,
    MixedSHADD,
    PassiveConstant,
    PolicyController,
    Scenario,
    SkyhookContinuous,
    SkyhookOnOff,
    evaluate,
)
from controllers.laws import body_critical_damping, sh_add_crossover, wheel_critical_damping
from controllers.lqr import lqr_weights

LO, HI = 0.3, 1.6


@pytest.fixture(scope="module")
def env():
    e = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=3.0, action_mode="amperes")
    e.reset(seed=0)
    return e


@pytest.fixture(scope="module")
def imap(env):
    return InverseValveMap.from_env(env)


def _m(**kw):
    return kw


# -- switching rules on crafted inputs ---------------------------------------------------
@pytest.mark.parametrize("vs, v, expect", [(0.1, 0.2, HI), (-0.1, -0.2, HI), (0.1, -0.2, LO),
                                           (-0.1, 0.2, LO), (0.0, 0.2, LO)])
def test_skyhook_onoff_rule(env, vs, v, expect):
    c = SkyhookOnOff().bind(env)
    assert c.command(_m(body_velocity=vs, deflection_rate=v)) == expect


@pytest.mark.parametrize("vu, v, expect", [(-0.1, 0.2, HI), (0.1, -0.2, HI), (0.1, 0.2, LO),
                                           (-0.1, -0.2, LO)])
def test_groundhook_onoff_rule(env, vu, v, expect):
    c = GroundhookOnOff().bind(env)
    assert c.command(_m(wheel_velocity=vu, deflection_rate=v)) == expect


@pytest.mark.parametrize("acc, v, expect", [(2.0, 0.1, HI), (-2.0, -0.1, HI), (2.0, -0.1, LO),
                                            (-2.0, 0.1, LO)])
def test_add_rule(env, acc, v, expect):
    c = ADD().bind(env)
    assert c.command(_m(body_acceleration=acc, deflection_rate=v)) == expect


def test_sh_add_uses_add_above_crossover_and_sky_below(env):
    c = MixedSHADD().bind(env)
    a = c.crossover_rad_s
    assert a == pytest.approx(sh_add_crossover(env.config.car_params))
    # |acc| > a |vs|: the ADD rule decides (acc * v > 0 -> hard) even though vs * v < 0.
    m = _m(body_acceleration=2.0 * a * 0.1, body_velocity=-0.1, deflection_rate=0.2)
    assert c.command(m) == HI
    # |acc| < a |vs|: skyhook decides (vs * v < 0 -> soft) though acc * v > 0.
    m = _m(body_acceleration=0.5 * a * 0.1, body_velocity=-0.1, deflection_rate=0.2)
    assert c.command(m) == LO


def test_continuous_laws_request_the_clipped_forces(env, imap):
    sky = SkyhookContinuous().bind(env)
    assert sky.c_sky_n_s_per_m == pytest.approx(body_critical_damping(env.config.car_params))
    assert sky.desired_force(_m(body_velocity=0.1, deflection_rate=-0.3)) == 0.0
    assert sky.desired_force(_m(body_velocity=-0.1, deflection_rate=-0.3)) == pytest.approx(
        -0.1 * sky.c_sky_n_s_per_m)
    gnd = GroundhookContinuous().bind(env)
    assert gnd.c_gnd_n_s_per_m == pytest.approx(wheel_critical_damping(env.config.car_params))
    assert gnd.desired_force(_m(wheel_velocity=0.1, deflection_rate=0.3)) == 0.0
    assert gnd.desired_force(_m(wheel_velocity=0.1, deflection_rate=-0.3)) == pytest.approx(
        -0.1 * gnd.c_gnd_n_s_per_m)
    # A request inside the reachable band is tracked: the map force at the command is it.
    v = 0.3
    lo, hi = imap.force_band(v)
    vs = 0.5 * (lo + hi) / sky.c_sky_n_s_per_m
    i = sky.command(_m(body_velocity=vs, deflection_rate=v))
    assert LO < i < HI
    assert imap.force(v, i) == pytest.approx(0.5 * (lo + hi), rel=0.02)


@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
def test_hybrid_blends_sky_and_ground(env, alpha):
    h = HybridSkyGround(alpha=alpha).bind(env)
    s = SkyhookContinuous().bind(env)
    g = GroundhookContinuous().bind(env)
    for vs, vu, v in [(0.2, -0.1, 0.3), (0.2, 0.1, 0.1), (-0.2, 0.3, -0.5), (0.1, 0.4, -0.3)]:
        m = _m(body_velocity=vs, wheel_velocity=vu, deflection_rate=v)
        expect = alpha * s.desired_force(m) + (1 - alpha) * g.desired_force(m)
        assert h.desired_force(m) == pytest.approx(expect)
        assert h.desired_force(m) * v >= 0.0  # dissipative by construction


def test_passive_and_force_tracking(env, imap):
    assert PassiveConstant("softest").bind(env).command({}) == LO
    assert PassiveConstant("hardest").bind(env).command({}) == HI
    assert PassiveConstant(0.9).bind(env).command({}) == 0.9
    ft = ForceTracking(lambda m: 2000.0, needs=(), name="f2000").bind(env)
    assert ft.needs == ("deflection_rate",)
    i = ft.command(_m(deflection_rate=0.2))
    assert imap.force(0.2, i) == pytest.approx(2000.0, rel=0.02)
    assert ft.command(_m(deflection_rate=-0.2)) == LO  # wrong sign: softest


# -- the command is always in range -------------------------------------------------------
def test_command_always_in_range(env):
    rng = np.random.default_rng(1)
    laws = [SkyhookOnOff(), SkyhookContinuous(), GroundhookOnOff(), GroundhookContinuous(),
            HybridSkyGround(), ADD(), MixedSHADD(), ClippedLQR(),
            ForceTracking(lambda m: 1e6 * m["deflection_rate"], needs=())]
    for c in laws:
        c.bind(env)
        c.reset(seed=0)
        for _ in range(300):
            info = {"body_velocity_m_s": rng.normal(0, 1), "wheel_velocity_m_s": rng.normal(0, 3),
                    "deflection_rate_m_s": rng.normal(0, 2) * 10 ** rng.uniform(-4, 0.5),
                    "deflection_m": rng.normal(0, 0.05),
                    "body_acceleration_m_s2": rng.normal(0, 20),
                    "wheel_acceleration_m_s2": rng.normal(0, 200),
                    "wheel_position_m": rng.normal(0, 0.05), "road_height_m": rng.normal(0, .05)}
            i = c(None, info)
            assert LO <= i <= HI, (c.name, i)
            a = c.action(None, info)
            assert env.action_space.contains(a)


# -- inverse valve map ----------------------------------------------------------------------
def test_inverse_map_round_trip(imap):
    """current -> force -> current, wherever the map is strictly monotone in current."""
    for v in (0.08, 0.15, 0.4, 1.0, -0.06, -0.15, -0.5):
        for i in np.linspace(LO, HI, 27):
            f = imap.force(v, i)
            i2 = imap.current(f, v)
            assert imap.force(v, i2) == pytest.approx(f, rel=0.01, abs=5.0)
            mono = imap.monotone_force_n
            if np.all(np.diff(np.abs(imap._row(v, mono))) > 1.0):
                assert i2 == pytest.approx(i, abs=0.01)


def test_inverse_map_saturation_and_passivity(imap):
    lo, hi = imap.force_band(0.3)
    assert 0 < lo < hi
    assert imap.current(10 * hi, 0.3) == HI
    assert imap.current(0.5 * lo, 0.3) == LO
    assert imap.current(-500.0, 0.3) == LO  # wrong sign
    assert imap.current(500.0, -0.3) == LO
    assert imap.current(1000.0, 0.0) == LO
    lo_c, hi_c = imap.force_band(-0.3)
    assert hi_c < lo_c < 0
    assert imap.current(2 * hi_c, -0.3) == HI
    # the monotone table is monotone in current at every velocity
    m = imap.monotone_force_n * np.sign(imap.velocities_m_s)[:, None]
    assert np.all(np.diff(m, axis=1) >= 0)
    # c_min, c_max come from the valve's least-squares c(i)
    assert imap.c_min_n_s_per_m < imap.c_max_n_s_per_m


# -- LQR ------------------------------------------------------------------------------------
def test_lqr_gain_equals_control_lqr_and_riccati(env):
    c = ClippedLQR().bind(env)
    cfg = env.config
    car = cfg.car_params
    kg = cfg.damper.gas_stiffness_n_per_m
    plant = control.ss(*quarter_car_matrices(car, 0.0, kg))
    rw = cfg.reward
    q, r, n = lqr_weights(car, comfort_weight=rw.comfort_weight,
                          comfort_ref_m_s2=rw.comfort_ref_m_s2,
                          road_holding_weight=rw.road_holding_weight,
                          travel_weight=rw.travel_weight,
                          travel_ref_m=cfg.damper.bump_clearance_m,
                          gas_stiffness_n_per_m=kg)
    k_ref, _, _ = control.lqr(plant.A, plant.B[:, 1:2], q, r, n)
    np.testing.assert_allclose(c.gain, k_ref, rtol=1e-10)
    # independent check: scipy's continuous Riccati solution, K = R^-1 (B^T P + N^T)
    b = plant.B[:, 1:2]
    p = scipy.linalg.solve_continuous_are(plant.A, b, q, r, s=n)
    np.testing.assert_allclose(c.gain, np.linalg.solve(r, b.T @ p + n.T), rtol=1e-6)
    # closed loop of the ideal actuator is stable
    assert np.all(np.linalg.eigvals(plant.A - b @ c.gain).real < 0)


def test_lqr_clips_non_dissipative_requests(env):
    c = ClippedLQR().bind(env)
    m = _m(deflection=0.0, body_velocity=0.2, tyre_deflection=0.0, wheel_velocity=0.0,
           deflection_rate=0.2)
    f = c.desired_force(m)
    m2 = dict(m, deflection_rate=-np.sign(f) * 0.2)
    assert c.command(m2) == LO


def test_policy_adapter_and_no_torch_import(env):
    import subprocess
    import sys

    class Const:
        def predict(self, obs, deterministic=True):
            return np.array([1.2], np.float32), None

    p = PolicyController(Const(), name="const", action_mode="amperes").bind(env)
    obs, info = env.reset(seed=0)
    p.reset(seed=0)
    assert p(obs, info) == pytest.approx(1.2)
    # in a fresh interpreter: other tests of this session may import SB3 themselves
    code = ("import sys, ces_env, controllers, controllers.harness; "
            "sys.exit(int('torch' in sys.modules or 'stable_baselines3' in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


# -- closed-loop claims on the dynamic valve (issue 4 §6) ----------------------------------
@pytest.fixture(scope="module")
def dynamic_run():
    sc = Scenario(name="C-dyn", fidelity="dynamic", duration_s=3.0, discard_s=0.5)
    ctrls = [PassiveConstant("softest"), PassiveConstant("hardest"), SkyhookOnOff(),
             GroundhookOnOff(), GroundhookContinuous()]
    res = evaluate(ctrls, sc, seeds=[0])
    assert not res.failures, res.failures
    return res.table


@pytest.mark.slow
def test_skyhook_beats_hardest_passive_on_comfort(dynamic_run):
    t = dynamic_run
    sky = t.value("awk_rms_m_s2", controller="skyhook_onoff")
    hard = t.value("awk_rms_m_s2", controller="passive_hardest")
    assert sky < 0.9 * hard


@pytest.mark.slow
def test_groundhook_vs_softest_on_tyre_load(dynamic_run):
    """Issue 4 §6: on-off groundhook lowers the dynamic tyre load against the softest.

    A strict xfail on the previous valve, whose softest setting was already stiff (0.328 vs
    0.269).  With the calibrated soft end (issue 9) the softest setting lies below the
    road-holding optimum: measured 0.307 (on-off groundhook) vs 0.415 (softest), class C,
    20 m/s, dynamic, seed 0, 3 s.
    """
    t = dynamic_run
    gnd = t.value("tyre_load_rms_ratio", controller="groundhook_onoff")
    soft = t.value("tyre_load_rms_ratio", controller="passive_softest")
    assert gnd < soft


@pytest.mark.slow
def test_continuous_groundhook_beats_softest_on_tyre_load(dynamic_run):
    """Issue 4 §6 with the continuous law (the on-off law does not meet it, see above)."""
    t = dynamic_run
    gnd = t.value("tyre_load_rms_ratio", controller="groundhook")
    soft = t.value("tyre_load_rms_ratio", controller="passive_softest")
    assert gnd < soft, (gnd, soft)


@pytest.mark.slow
def test_map_agrees_with_dynamic_in_closed_loop_skyhook():
    """Issue 9 §5: RL trains on ``map``; with the default skyhook in closed loop on class C
    (20 m/s, 10 s, first second dropped, seeds 0-2) ``map`` and ``dynamic`` agree within
    5 % on Wk comfort and RMS tyre load.  Measured: 0.5 % and 3.4 % (map higher)."""
    means = {}
    for fid in ("map", "dynamic"):
        sc = Scenario(name=f"C20-{fid}", fidelity=fid, duration_s=10.0, discard_s=1.0)
        res = evaluate([SkyhookContinuous()], sc, seeds=[0, 1, 2])
        assert not res.failures, res.failures
        t = res.table
        means[fid] = [float(np.mean(t.column(m))) for m in ("awk_rms_m_s2",
                                                              "tyre_load_rms_ratio")]
    np.testing.assert_allclose(means["map"], means["dynamic"], rtol=0.05)


@pytest.mark.slow
def test_passive_sweep_is_monotone_in_dynamic_travel_and_comfort():
    """Issue 9 §4: harder gives less dynamic travel and more Wk-weighted acceleration.

    Class C at 20 m/s, map, 10 s, seeds 0-1.  Before the travel metric was split from the
    ride height, the RMS deflection rose again at the hard end (pack-down counted as
    travel); the comfort optimum sits at the soft end (0.3-0.45 A).
    """
    currents = (0.45, 0.6, 0.8, 1.0, 1.3, 1.6)
    sc = Scenario(name="C20-map", fidelity="map", duration_s=10.0, discard_s=1.0)
    res = evaluate([PassiveConstant(c) for c in currents], sc, seeds=[0, 1])
    assert not res.failures, res.failures
    t = res.table
    names = [PassiveConstant(c).name for c in currents]
    travel = [float(np.mean(t.where(controller=n).column("travel_dynamic_rms_m")))
              for n in names]
    awk = [float(np.mean(t.where(controller=n).column("awk_rms_m_s2"))) for n in names]
    assert np.all(np.diff(travel) < 0), travel
    assert np.all(np.diff(awk) > 0), awk
