"""Controller laws: switching rules on crafted inputs (docs/model.md §7), the command range,
the inverse valve map, the LQR gain, and the two closed-loop claims of issue 4 §6."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.physics.car import quarter_car_matrices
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
from controllers.base import Controller, current_to_action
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
    # sqrt(w_body w_hop), written out (not the helper the default comes from)
    car = env.config.car_params
    ks, kt = car.spring_rate_n_per_m, car.tyre_rate_n_per_m
    w_body = np.sqrt(ks * kt / (ks + kt) / car.sprung_mass_kg)
    w_hop = np.sqrt((ks + kt) / car.unsprung_mass_kg)
    assert a == pytest.approx(np.sqrt(w_body * w_hop), rel=1e-12)
    assert a == pytest.approx(sh_add_crossover(car), rel=1e-12)
    # |acc| > a |vs|: the ADD rule decides (acc * v > 0 -> hard) even though vs * v < 0.
    m = _m(body_acceleration=2.0 * a * 0.1, body_velocity=-0.1, deflection_rate=0.2)
    assert c.command(m) == HI
    # |acc| < a |vs|: skyhook decides (vs * v < 0 -> soft) though acc * v > 0.
    m = _m(body_acceleration=0.5 * a * 0.1, body_velocity=-0.1, deflection_rate=0.2)
    assert c.command(m) == LO


def test_continuous_laws_request_the_clipped_forces(env, imap):
    car = env.config.car_params
    sky = SkyhookContinuous().bind(env)
    # 2 sqrt(k_s m_s) and 2 sqrt((k_s + k_t) m_u), written out (not the helpers)
    assert sky.c_sky_n_s_per_m == pytest.approx(
        2.0 * np.sqrt(car.spring_rate_n_per_m * car.sprung_mass_kg), rel=1e-12)
    assert sky.c_sky_n_s_per_m == pytest.approx(body_critical_damping(car), rel=1e-12)
    assert sky.desired_force(_m(body_velocity=0.1, deflection_rate=-0.3)) == 0.0
    assert sky.desired_force(_m(body_velocity=-0.1, deflection_rate=-0.3)) == pytest.approx(
        -0.1 * sky.c_sky_n_s_per_m)
    gnd = GroundhookContinuous().bind(env)
    assert gnd.c_gnd_n_s_per_m == pytest.approx(2.0 * np.sqrt(
        (car.spring_rate_n_per_m + car.tyre_rate_n_per_m) * car.unsprung_mass_kg), rel=1e-12)
    assert gnd.c_gnd_n_s_per_m == pytest.approx(wheel_critical_damping(car), rel=1e-12)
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
    """``alpha c_sky z_s' [z_s' v > 0] + (1 - alpha)(-c_gnd z_u') [-z_u' v > 0]``, written
    out here (the expected value once came from the skyhook and groundhook laws, which
    share their force helpers with the hybrid: a bug in one moved both sides)."""
    h = HybridSkyGround(alpha=alpha, c_sky_n_s_per_m=3000.0, c_gnd_n_s_per_m=5000.0).bind(env)
    cases = [(0.2, -0.1, 0.3, 600.0, 500.0), (0.2, 0.1, 0.1, 600.0, 0.0),
             (-0.2, 0.3, -0.5, -600.0, -1500.0), (0.1, 0.4, -0.3, 0.0, -2000.0)]
    for vs, vu, v, f_sky, f_gnd in cases:
        m = _m(body_velocity=vs, wheel_velocity=vu, deflection_rate=v)
        expect = alpha * f_sky + (1 - alpha) * f_gnd
        assert h.desired_force(m) == pytest.approx(expect, rel=1e-12, abs=1e-9)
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


# -- the command is in range by the law itself, and reaches the env unchanged -------------
def test_laws_command_in_range_without_the_clamp(env):
    """Every law's own command lies in [i_min, i_max] (the clamp of ``Controller.__call__``
    would hide one that does not); the clamp then leaves it unchanged, the action carries
    it to the env unchanged, and the command is not a constant: on-off laws use both
    levels, the force laws the whole range."""
    rng = np.random.default_rng(1)
    laws = [SkyhookOnOff(), SkyhookContinuous(), GroundhookOnOff(), GroundhookContinuous(),
            HybridSkyGround(), ADD(), MixedSHADD(), ClippedLQR(),
            ForceTracking(lambda m: 1e6 * m["deflection_rate"], needs=())]
    onoff = (SkyhookOnOff, GroundhookOnOff, ADD, MixedSHADD)
    for c in laws:
        c.bind(env)
        c.reset(seed=0)
        seen = []
        for _ in range(300):
            info = {"body_velocity_m_s": rng.normal(0, 1), "wheel_velocity_m_s": rng.normal(0, 3),
                    "deflection_rate_m_s": rng.normal(0, 2) * 10 ** rng.uniform(-4, 0.5),
                    "deflection_m": rng.normal(0, 0.05),
                    "body_acceleration_m_s2": rng.normal(0, 20),
                    "wheel_acceleration_m_s2": rng.normal(0, 200),
                    "wheel_position_m": rng.normal(0, 0.05), "road_height_m": rng.normal(0, .05)}
            raw = float(c.command(c.measure(None, info)))
            assert LO <= raw <= HI, (c.name, raw)
            assert c(None, info) == raw  # the clamp is the identity on a valid command
            a = c.action(None, info)
            assert env.action_to_current(a) == pytest.approx(raw, abs=1e-6)  # float32
            seen.append(raw)
        seen = np.array(seen)
        if isinstance(c, ForceTracking):  # 1e6 N s/m: dissipative, beyond every band
            np.testing.assert_array_equal(seen, HI)
            continue
        assert np.any(seen == LO) and np.any(seen >= 0.99 * HI), c.name
        if isinstance(c, onoff):
            assert set(np.unique(seen)) == {LO, HI}, c.name
        else:
            assert np.count_nonzero((seen > LO + 0.05) & (seen < HI - 0.05)) > 5, c.name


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


def test_inverse_map_saturation_and_passivity(env, imap):
    """The band ends are the valve's physical forces, requests are saturated to them and
    tracked inside them, non-dissipative requests get the softest current, and the
    monotone table only lifts the few non-monotone points of the raw one."""
    from ces_env.physics.reduction import map_damper_force, reduced_valve

    cfg = env.config
    red = reduced_valve(cfg.valve, cfg.damper, cfg.map_cache_dir)
    for v in (0.3, -0.3, 0.08, -1.0):
        k = int(np.argmin(np.abs(imap.velocities_m_s - v)))
        vg = float(imap.velocities_m_s[k])  # a grid velocity: no interpolation in v
        f = np.array([map_damper_force(cfg.damper, red, vg, float(i))[0]
                      for i in imap.currents_a])
        lo, hi = imap.force_band(vg)
        s = np.sign(vg)
        # softest end = the steady force at i_min; hardest = the largest |F| any current gives
        assert lo == pytest.approx(f[0], rel=1e-9) and s * lo > 0
        assert hi == pytest.approx(s * np.max(s * f), rel=1e-9) and abs(hi) > 3 * abs(lo)
        # saturation at both ends; just inside the band the request is tracked
        assert imap.current(2 * hi, vg) == HI and imap.current(0.5 * lo, vg) == LO
        for frac in (0.02, 0.5, 0.98):
            want = lo + frac * (hi - lo)
            i = imap.current(want, vg)
            assert LO < i < HI, (vg, frac, i)
            assert imap.force(vg, i) == pytest.approx(want, rel=0.02), (vg, frac)
        # passivity: the same magnitude with the wrong sign (F v <= 0) is softest
        assert imap.current(-0.5 * (lo + hi), vg) == LO
        assert imap.current(0.5 * (lo + hi), vg) > LO
    assert imap.current(1000.0, 0.0) == LO
    # the monotone table is the raw one wherever that is monotone in current
    sgn = np.sign(imap.velocities_m_s)[:, None]
    raw, mono = sgn * imap.force_n, sgn * imap.monotone_force_n
    assert np.all(mono >= raw - 1e-9)
    changed = mono > raw + 1e-6
    assert changed.mean() < 0.05  # a few points (the cracking hump, the dip at 1.6 A)
    monotone_rows = np.all(np.diff(raw, axis=1) >= 0, axis=1)
    np.testing.assert_array_equal(mono[monotone_rows], raw[monotone_rows])
    # c_min, c_max: the least-squares slope through the origin of the map force over
    # +-0.5 m/s at the range ends, computed here (not the c(i) they are read from)
    vfit = np.linspace(-0.5, 0.5, 41)
    for c, cur in ((imap.c_min_n_s_per_m, LO), (imap.c_max_n_s_per_m, HI)):
        ffit = map_damper_force(cfg.damper, red, vfit, cur)
        assert c == pytest.approx(np.dot(ffit, vfit) / np.dot(vfit, vfit), rel=1e-9)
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


def test_lqr_clips_non_dissipative_requests(env, imap):
    """F = -K x with the gain checked against control.lqr above; a request the damper can
    give (F v > 0) is tracked through the inverse map, the same request at a deflection
    rate of the other sign is clipped to the softest current (docs/model.md §7)."""
    c = ClippedLQR().bind(env)
    # a comfort LQR is skyhook-like: a rising body is pushed down (F > 0 resists extension)
    assert c.gain[0, 1] < 0.0
    m = _m(deflection=0.002, body_velocity=0.8, tyre_deflection=-0.001, wheel_velocity=-0.1,
           deflection_rate=0.3)
    x = np.array([m["deflection"], m["body_velocity"], m["tyre_deflection"],
                  m["wheel_velocity"]])
    f = float(-(c.gain @ x)[0])
    assert c.desired_force(m) == pytest.approx(f, rel=1e-12)
    assert f > 0.0
    tracked = c.command(m)  # v = +0.3 m/s: dissipative
    assert tracked == imap.current(f, 0.3) and tracked > LO
    assert c.command(dict(m, deflection_rate=-0.3)) == LO  # F v < 0: not realisable
    assert c.desired_force(dict(m, deflection_rate=-0.3)) == pytest.approx(f)  # same request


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


# -- the current-to-action map of a normalised env (issue 13) -----------------------------
@pytest.mark.parametrize("current_range", [(0.3, 1.6), (0.1, 1.6)])
def test_current_to_action_normalised_round_trip(current_range):
    """Box(-1, 1) action mode: i_min -> -1 and i_max -> +1 exactly, and back exactly; every
    current in between round-trips through the env's own mapping within float32."""
    lo, hi = current_range
    env = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=0.1,
                                  valve={"solenoid": {"current_min_a": lo, "current_max_a": hi}})
    assert env.config.action_mode == "normalised" and env.current_range_a == (lo, hi)
    a_lo, a_hi = current_to_action(env, lo), current_to_action(env, hi)
    assert a_lo.dtype == np.float32 and a_lo.shape == (1,)
    assert a_lo[0] == -1.0 and a_hi[0] == 1.0
    assert env.action_to_current(a_lo) == lo and env.action_to_current(a_hi) == hi
    assert current_to_action(env, 0.5 * (lo + hi))[0] == pytest.approx(0.0, abs=1e-7)
    eps = float(np.finfo(np.float32).eps) * (hi - lo)
    for i in np.linspace(lo, hi, 27):
        a = current_to_action(env, float(i))
        assert env.action_space.contains(a)
        assert env.action_to_current(a) == pytest.approx(i, abs=eps)
    assert current_to_action(env, hi + 1.0)[0] == 1.0  # outside the range: clipped
    assert current_to_action(env, lo - 1.0)[0] == -1.0


def test_laws_in_a_normalised_env_through_the_harness():
    """The harness runs its envs in amperes unless a scenario says otherwise: in a
    normalised one the laws' currents reach the valve exactly as in amperes."""
    ctrls = lambda: [PassiveConstant("softest"), PassiveConstant("hardest"),  # noqa: E731
                     PassiveConstant(0.7), SkyhookOnOff()]
    series = {}
    for mode in ("normalised", "amperes"):
        sc = Scenario(name=mode, fidelity="map", duration_s=0.3, discard_s=0.0,
                      env_kwargs={"action_mode": mode})
        assert sc.make_env().config.action_mode == mode
        res = evaluate(ctrls(), sc, seeds=[0])
        assert not res.failures, res.failures
        series[mode] = {k[0]: v for k, v in res.series.items()}
    norm = series["normalised"]
    np.testing.assert_array_equal(norm["passive_softest"]["current_command_a"], LO)
    np.testing.assert_array_equal(norm["passive_hardest"]["current_command_a"], HI)
    np.testing.assert_allclose(norm["passive_0.70A"]["current_command_a"], 0.7, rtol=1e-7)
    assert set(np.unique(norm["skyhook_onoff"]["current_command_a"])) == {LO, HI}
    # in amperes the float32 action rounds the current (0.3 A -> 0.30000001 A): the same
    # runs within that rounding
    for name in ("passive_softest", "passive_hardest", "passive_0.70A"):
        amp = series["amperes"][name]
        np.testing.assert_allclose(norm[name]["current_command_a"], amp["current_command_a"],
                                   rtol=1e-7)
        np.testing.assert_allclose(norm[name]["body_acceleration_m_s2"],
                                   amp["body_acceleration_m_s2"], rtol=1e-5, atol=1e-6)


# -- discard_s (issue 13) -----------------------------------------------------------------
class HardThenSoft(Controller):
    """Hardest for the first ``switch_s`` seconds of each episode, softest after."""

    label = "hard_then_soft"

    def __init__(self, switch_s: float, **kw) -> None:
        super().__init__(**kw)
        self.switch_s = switch_s

    def _reset_law(self) -> None:
        self.k = 0

    def command(self, m):
        self.k += 1
        lo, hi = self.current_range_a
        return hi if self.k * self.dt_s <= self.switch_s else lo


def test_harness_metrics_leave_out_the_discarded_start():
    """A run whose first 0.8 s is at the hardest current and the rest at the softest: with
    discard_s = 1 s the metrics see the softest setting only (the delivered current has
    settled within 0.2 s: the map's current lag is 8.2 ms), without it both."""
    dur, discard = 2.5, 1.0
    out = {}
    for d in (discard, 0.0):
        sc = Scenario(name=f"d{d:g}", fidelity="map", duration_s=dur, discard_s=d)
        res = evaluate([HardThenSoft(0.8)], sc, seeds=[0])
        assert not res.failures, res.failures
        out[d] = (res.table.rows[0], res.series[("hard_then_soft", sc.name, 0)])
    row, ser = out[discard]
    i0 = int(round(discard / 1e-3))
    assert row["duration_s"] == pytest.approx(dur - discard, rel=1e-9)
    assert row["current_rms_a"] == pytest.approx(LO, rel=1e-6)
    tail = ser["weighted_body_acceleration_m_s2"][i0:]
    assert row["awk_rms_m_s2"] == pytest.approx(np.sqrt(np.mean(tail**2)), rel=1e-9)
    assert row["deflection_rms_m"] == pytest.approx(
        np.sqrt(np.mean(ser["deflection_m"][i0:] ** 2)), rel=1e-9)
    full = out[0.0][0]
    i = np.concatenate([np.full(800, HI), np.full(int(dur * 1000) - 800, LO)])
    assert full["duration_s"] == pytest.approx(dur, rel=1e-9)
    assert full["current_rms_a"] == pytest.approx(np.sqrt(np.mean(i**2)), rel=0.01)
    assert full["current_rms_a"] > 2 * row["current_rms_a"]


# -- the skyhook switching rule itself (issue 13) -----------------------------------------
_VELOCITIES = [(vs, vu) for vs in (-0.4, -0.05, -0.0004, 0.0, 0.0004, 0.05, 0.4)
               for vu in (-0.6, -0.05, 0.0, 0.0003, 0.05, 0.6)]


def test_skyhook_onoff_rule_on_constructed_observations():
    """Karnopp's on-off skyhook (docs/model.md §7): the hardest current when
    ``v_s (v_s - v_u) > 0``, the softest otherwise (and inside the 1 mm/s dead band),
    from a true-state info dict (oracle) and from an observation (sensors mode with the
    body-velocity and deflection-rate sensors)."""
    oracle = SkyhookOnOff().bind(SemiActiveQuarterCarEnv(fidelity="map",
                                                         episode_duration_s=0.1))
    env_s = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=0.1,
                                    sensors={"names": ("body_velocity", "deflection_rate")})
    sensed = SkyhookOnOff(mode="sensors").bind(env_s)
    assert sensed.estimator is None  # both measurements are sensors: read directly
    oracle.reset(seed=0)
    sensed.reset(seed=0)
    n_hard = 0
    for vs, vu in _VELOCITIES:
        v = vs - vu
        want = HI if (vs * v > 0.0 and abs(v) >= 1e-3) else LO
        n_hard += want == HI
        info = {"body_velocity_m_s": vs, "wheel_velocity_m_s": vu, "deflection_rate_m_s": v}
        assert oracle(None, info) == want, (vs, vu)
        obs = np.array([vs, v], np.float32)
        assert sensed(obs, None) == want, (vs, vu)
    assert 10 < n_hard < len(_VELOCITIES) - 10  # both branches exercised


def test_continuous_skyhook_force_law_on_constructed_observations(env, imap):
    """Clipped skyhook: the requested force is ``c_sky v_s`` when ``v_s v > 0`` and 0
    otherwise, tracked through the inverse valve map (softest for 0, saturated at the
    band's ends); the current gives that force at the deflection rate."""
    c_sky = 3000.0
    sky = SkyhookContinuous(c_sky).bind(env)
    sky.reset(seed=0)
    tracked = 0
    for vs, vu in _VELOCITIES:
        v = vs - vu
        f_want = c_sky * vs if vs * v > 0.0 else 0.0
        info = {"body_velocity_m_s": vs, "wheel_velocity_m_s": vu, "deflection_rate_m_s": v}
        i = sky(None, info)
        assert sky.last_force_request_n == pytest.approx(f_want, rel=1e-12, abs=0.0)
        if f_want == 0.0:
            assert i == LO, (vs, vu)
            continue
        assert f_want * v > 0.0  # a request the damper can give
        lo, hi = imap.force_band(v)
        if abs(f_want) <= abs(lo):
            assert i == LO
        elif abs(f_want) >= abs(hi):
            assert i == HI
        else:
            tracked += 1
            assert imap.force(v, i) == pytest.approx(f_want, rel=0.02), (vs, vu)
    assert tracked >= 3


class AntiSkyhookOnOff(Controller):
    """Skyhook with its rule inverted: hardest when ``v_s v < 0`` (written here, not
    derived from the law under test)."""

    label = "anti_skyhook_onoff"
    needs = ("body_velocity", "deflection_rate")

    def __init__(self, high_current_a: float | None = None, **kw) -> None:
        super().__init__(**kw)
        self.high = high_current_a

    def command(self, m):
        lo, hi = self.current_range_a
        v = m["deflection_rate"]
        if abs(v) < 1e-3:
            return lo
        return (self.high or hi) if m["body_velocity"] * v < 0.0 else lo


class AntiSkyhookContinuous(ForceTracking):
    """Clipped skyhook with its condition inverted: ``c_sky v_s`` requested when
    ``v_s v < 0``; such requests are never dissipative, so it is the softest setting."""

    def __init__(self, c_sky: float) -> None:
        super().__init__(lambda m: c_sky * m["body_velocity"]
                         if m["body_velocity"] * m["deflection_rate"] < 0.0 else 0.0,
                         needs=("body_velocity",), name="anti_skyhook")


def test_skyhook_beats_its_inverted_rule_in_closed_loop():
    """Closed loop on the map valve (class C, 20 m/s, 4 s, first second dropped, seeds 0,
    1; about 1.5 s): a skyhook with its switching rule inverted must be worse on comfort.

    * continuous skyhook (the tuned gain, 3312 N s/m) against its inversion, which is the
      softest setting: measured Wk RMS 0.74-0.81 against 0.84-0.90 (10 % better), tested
      at 5 %;
    * on-off skyhook: with the default hard current (1.6 A) the switching harshness on this
      8 ms valve dominates the Wk comfort of both rules (measured 1.46-1.50 against
      1.57-1.70 m/s^2; on 3 s one seed favours the inverted rule), so the Wk check uses a
      0.6 A hard current (measured 0.80-0.83 against 0.92-0.99), tested at 5 %; with the
      default currents the body velocity, skyhook's own objective, is the check: measured
      RMS 0.03-0.04 against 0.30-0.35 m/s, tested at half.
    """
    sc = Scenario(name="C20-map", fidelity="map", duration_s=4.0, discard_s=1.0)
    ctrls = {"sky": SkyhookContinuous(3312.0), "anti": AntiSkyhookContinuous(3312.0),
             "onoff": SkyhookOnOff(), "anti_onoff": AntiSkyhookOnOff(),
             "onoff06": SkyhookOnOff(high_current_a=0.6),
             "anti_onoff06": AntiSkyhookOnOff(high_current_a=0.6)}
    res = evaluate(ctrls, sc, seeds=[0, 1])
    assert not res.failures, res.failures
    t = res.table
    awk = {n: t.value("awk_rms_m_s2", controller=n) for n in ctrls}
    assert awk["sky"] < 0.95 * awk["anti"], awk
    assert awk["onoff06"] < 0.95 * awk["anti_onoff06"], awk
    vs = {n: np.mean([np.sqrt(np.mean(res.series[(n, sc.name, s)]["body_velocity_m_s"][1000:]
                                      ** 2)) for s in (0, 1)]) for n in ("onoff", "anti_onoff")}
    assert vs["onoff"] < 0.5 * vs["anti_onoff"], vs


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
