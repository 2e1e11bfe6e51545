"""Full-car laws, their evaluation and the full-car report (controllers/full_car*.py).

* modal distribution against the hand calculation: a pure heave demand gives each front
  corner ``h b / (2L)`` and each rear one ``h a / (2L)`` (equal when ``a = b``), a pure
  roll demand ``M y_i / sum y^2`` (antisymmetric), and ``G G^+ = I``;
* the vectorised inverse valve map equals the scalar :meth:`InverseValveMap.current`;
  the semi-active clipping per corner (softest exactly where ``F v <= 0``);
* the relative-coordinate model reproduces ``full_car_abcd`` in time (scipy ``lsim`` of
  both on one road-velocity input); the LQR gain equals the one from scipy's Riccati
  solver on the same matrices; in the decoupled limit a pure heave state gets, at every
  corner, the quarter car's clipped-LQR force of :mod:`controllers.lqr`;
* the metrics against closed forms on synthetic signals (sinusoids through the
  weightings' analogue gains, rms of a sinusoid, the seat kinematics);
* ``ces-bench --full-car`` writes its files on a tiny configuration (the ``map``
  fidelity; ``slow``: like every test that steps the compiled full car, it is in
  ``make test-slow``, since the kernel's compilation from a cold cache takes tens of
  seconds).
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from ces_env.metrics.weighting import weighting_gain
from ces_env.physics.car import GRAVITY_M_S2
from ces_env.physics.damper import DamperParams
from ces_env.physics.full_car import FullCarParams, full_car_abcd
from ces_env.physics.valve import ValveParams
from controllers.full_car import (
    CornerGroundhook,
    HandlingSkyhook,
    ModalSkyhook,
    batch_current,
    modal_distribution,
    modal_force_matrix,
)
from controllers.full_car_eval import full_car_metrics
from controllers.full_car_lqr import (
    FullCarClippedLQR,
    full_car_lqr_weights,
    relative_full_car_model,
    warp_free_design,
)

SEDAN = FullCarParams()


def _plant(car=SEDAN):
    return SimpleNamespace(car=car, damper=DamperParams(), valve_params=ValveParams(),
                           current_range_a=(0.3, 1.6))


def _decoupled_car():
    m, half, t = 1600.0, 1.35, 1.5
    return FullCarParams(
        sprung_mass_kg=m, cg_to_front_axle_m=half, cg_to_rear_axle_m=half, track_front_m=t,
        track_rear_m=t, pitch_inertia_kg_m2=m * half * half,
        roll_inertia_kg_m2=m * (t / 2) ** 2, unsprung_mass_front_kg=50.0,
        unsprung_mass_rear_kg=50.0, spring_rate_front_n_per_m=20e3,
        spring_rate_rear_n_per_m=20e3, tyre_rate_n_per_m=250e3, tyre_damping_n_s_per_m=0.0,
        anti_roll_bar_front_n_m_per_rad=0.0, anti_roll_bar_rear_n_m_per_rad=0.0)


# ---------------------------------------------------------------------------------------
# modal distribution
# ---------------------------------------------------------------------------------------
def test_pure_heave_demand_meets_the_static_share_and_is_equal_when_a_equals_b():
    a, b = SEDAN.cg_to_front_axle_m, SEDAN.cg_to_rear_axle_m
    h = 1000.0
    f = modal_distribution(SEDAN) @ np.array([h, 0.0, 0.0])
    expect = np.array([h * b, h * b, h * a, h * a]) / (2 * (a + b))
    np.testing.assert_allclose(f, expect, rtol=1e-12)
    f_eq = modal_distribution(_decoupled_car()) @ np.array([h, 0.0, 0.0])
    np.testing.assert_allclose(f_eq, np.full(4, h / 4), rtol=1e-12)


def test_pure_roll_demand_is_antisymmetric_and_pitch_free():
    tf, tr = SEDAN.track_front_m, SEDAN.track_rear_m
    mx = 500.0
    f = modal_distribution(SEDAN) @ np.array([0.0, 0.0, mx])
    lam = mx / ((tf ** 2 + tr ** 2) / 2)
    np.testing.assert_allclose(f, lam * np.array([tf / 2, -tf / 2, tr / 2, -tr / 2]),
                               rtol=1e-12)
    assert f[0] == pytest.approx(-f[1]) and f[2] == pytest.approx(-f[3])
    np.testing.assert_allclose(modal_force_matrix(SEDAN) @ modal_distribution(SEDAN),
                               np.eye(3), atol=1e-12)


# ---------------------------------------------------------------------------------------
# inverse map and clipping
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def skyhook():
    return ModalSkyhook().bind(_plant())


def test_batch_current_equals_the_scalar_inverse_map(skyhook):
    imap = skyhook.inverse_maps[0]
    rng = np.random.default_rng(3)
    f = np.concatenate([rng.uniform(-4000, 4000, 300), [0.0, 1e5, -1e5, 10.0]])
    v = np.concatenate([rng.uniform(-2.5, 2.5, 150), rng.uniform(-0.02, 0.02, 150),
                        [0.1, 0.5, -0.5, 0.0]])
    expect = np.array([imap.current(a, b) for a, b in zip(f, v, strict=True)])
    np.testing.assert_allclose(batch_current(imap, f, v), expect, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="finite"):
        batch_current(imap, [np.nan], [0.1])


def test_semi_active_clipping_is_per_corner(skyhook):
    lo, _ = skyhook.current_range_a
    v = np.array([0.2, -0.2, 0.05, -0.05])  # two corners extend, two compress
    m = {"heave_rate_m_s": 0.1, "pitch_rate_rad_s": 0.0, "roll_rate_rad_s": 0.0,
         "deflection_rate_m_s": v}
    cur = skyhook.currents(m)
    force = skyhook.last_force_request_n
    assert np.all(force > 0)  # a heave-up demand: every corner asked to resist extension
    imap = skyhook.inverse_maps[0]
    for k in range(4):
        assert cur[k] == pytest.approx(imap.current(force[k], v[k]), abs=1e-12)
    assert cur[1] == lo and cur[3] == lo  # F v < 0: softest
    assert cur[0] > lo and cur[2] > lo
    # batched: two cars, the second one's demand reversed
    mm = {k: np.stack([np.asarray(x, float), -np.asarray(x, float)]) for k, x in m.items()}
    cur2 = skyhook.currents(mm)
    assert cur2.shape == (2, 4)
    np.testing.assert_allclose(cur2[0], cur)


def test_handling_floor_and_groundhook_sign():
    law = HandlingSkyhook(firm_from_m_s2=1.0, firm_full_m_s2=3.0).bind(_plant())
    m = {"heave_rate_m_s": np.zeros(3), "pitch_rate_rad_s": np.zeros(3),
         "roll_rate_rad_s": np.zeros(3), "deflection_rate_m_s": np.full((3, 4), 0.1),
         "lateral_acceleration_m_s2": np.array([0.0, 2.0, -5.0]),
         "longitudinal_acceleration_m_s2": np.zeros(3)}
    np.testing.assert_allclose(law.currents(m), np.array([[0.3] * 4, [0.95] * 4, [1.6] * 4]))
    gh = CornerGroundhook().bind(_plant())
    mu = SEDAN.unsprung_mass_front_kg
    assert gh.gains[0] == pytest.approx(2 * math.sqrt((20e3 + 250e3) * mu))
    f = gh.desired_forces({"wheel_velocity_m_s": np.array([-0.1, 0.1, 0.0, 0.0])})
    assert f[0] > 0 > f[1]
    with pytest.raises(ValueError, match="firm_from_m_s2"):
        HandlingSkyhook(firm_from_m_s2=2.0, firm_full_m_s2=1.0)


# ---------------------------------------------------------------------------------------
# LQR
# ---------------------------------------------------------------------------------------
def test_relative_model_reproduces_full_car_abcd_in_time():
    kg = 2000.0
    a, b, c, d = full_car_abcd(SEDAN, 0.0, kg)
    mod = relative_full_car_model(SEDAN, kg)
    t = np.linspace(0.0, 2.0, 4001)
    rng = np.random.default_rng(1)
    zr_dot = np.column_stack([np.interp(t, np.linspace(0, 2, 21), rng.normal(0, 0.1, 21))
                              for _ in range(4)])
    zr = np.column_stack([np.concatenate([[0], np.cumsum(0.5 * (u[1:] + u[:-1]))
                                          * (t[1] - t[0])]) for u in zr_dot.T])
    force = 200.0 * np.sin(2 * np.pi * 1.3 * t)[:, None] * np.array([1, -1, 0.5, 0.2])
    u_abs = np.hstack([zr, zr_dot, force, np.zeros((t.size, 3))])
    _, y_abs, _ = scipy.signal.lsim((a, b, c, d), u_abs, t)
    u_rel = np.hstack([zr_dot, force])
    b_rel = np.hstack([mod["b_road_velocity"], mod["b_force"]])
    c_rel = np.vstack([mod["acc_c"], mod["tyre_c"]])
    d_rel = np.hstack([np.zeros((7, 4)), np.vstack([mod["acc_d"], np.zeros((4, 4))])])
    _, y_rel, _ = scipy.signal.lsim((mod["a"], b_rel, c_rel, d_rel), u_rel, t)
    ref = np.hstack([y_abs[:, 0:3], y_abs[:, 14:18]])
    err = np.abs(y_rel - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert err.max() < 1e-4, err  # lsim's linear input interpolation: error ~ dt^2


def test_lqr_gain_matches_scipy_riccati_and_the_decoupled_quarter_car():
    import control  # noqa: F401  (the law uses it)

    from ces_env.env.config import RewardConfig
    from controllers.lqr import lqr_weights

    car = _decoupled_car()
    rw0 = RewardConfig()
    law = FullCarClippedLQR(rw0.comfort_weight, rw0.road_holding_weight, rw0.travel_weight,
                            force_weight=0.05).bind(_plant(car))
    dmp = DamperParams()
    q, r, n, mod = full_car_lqr_weights(
        car, comfort_weight=1.0, comfort_ref_m_s2=1.0, road_holding_weight=1.0,
        travel_weight=0.1, travel_ref_m=dmp.bump_clearance_m, force_weight=0.05,
        gas_stiffness_n_per_m=dmp.gas_stiffness_n_per_m)
    # the warp-free design: l^T r is the (uncontrollable) road warp; e its equilibrium
    des = warp_free_design(mod, q, n, car)
    ell, e = des["warp"], des["equilibrium"]
    assert np.abs(ell @ mod["a"]).max() < 1e-9 * np.abs(mod["a"]).max()
    np.testing.assert_allclose(mod["a"] @ e, 0.0, atol=1e-9 * np.abs(mod["a"]).max())
    bf = des["b_force"]
    p = scipy.linalg.solve_continuous_are(des["a"], bf, des["q"], r, s=des["n"])
    k_ref = np.linalg.solve(r, bf.T @ p + des["n"].T)
    np.testing.assert_allclose(law.reduced_gain, k_ref, rtol=1e-6,
                               atol=1e-6 * np.abs(k_ref).max())
    assert np.max(np.linalg.eigvals(des["a"] - bf @ k_ref).real) < 0  # stabilising
    np.testing.assert_allclose(law.gain @ e, 0.0, atol=1e-9 * np.abs(law.gain).max())
    # decoupled limit: the heave sub-problem is the corner's quarter-car LQR
    rw = RewardConfig()
    qc = car.corner_quarter_car("FL")
    assert qc.static_tyre_load_n == pytest.approx(car.static_wheel_loads_n[0])
    assert qc.static_tyre_load_n == pytest.approx((qc.sprung_mass_kg + 50.0) * GRAVITY_M_S2)
    import control as ct

    from ces_env.physics.car import quarter_car_ss

    qq, rq, nq = lqr_weights(qc, comfort_weight=rw.comfort_weight,
                             comfort_ref_m_s2=rw.comfort_ref_m_s2,
                             road_holding_weight=rw.road_holding_weight,
                             travel_weight=rw.travel_weight,
                             travel_ref_m=dmp.bump_clearance_m, force_weight=0.05,
                             gas_stiffness_n_per_m=dmp.gas_stiffness_n_per_m)
    plant = quarter_car_ss(qc, 0.0, dmp.gas_stiffness_n_per_m)
    kq, _, _ = ct.lqr(plant.A, plant.B[:, 1:2], qq, rq, nq)
    x_q = np.array([0.01, 0.2, -0.003, -0.4])  # [d, z_s', z_u - z_r, z_u']
    f_q = float(-(np.asarray(kq) @ x_q)[0])
    m = {"deflection_m": np.full(4, x_q[0]), "tyre_deflection_m": np.full(4, x_q[2]),
         "heave_rate_m_s": x_q[1], "pitch_rate_rad_s": 0.0, "roll_rate_rad_s": 0.0,
         "wheel_velocity_m_s": np.full(4, x_q[3])}
    np.testing.assert_allclose(law.desired_forces(m), np.full(4, f_q), rtol=1e-5)
    with pytest.raises(ValueError, match="force_weight"):
        full_car_lqr_weights(car, comfort_weight=1.0, comfort_ref_m_s2=1.0,
                             road_holding_weight=1.0, travel_weight=0.1, travel_ref_m=0.06,
                             force_weight=0.0)


def _tuned_record():
    from importlib.resources import files

    from controllers.full_car_lqr import TUNED_WEIGHTS_FILE

    return json.loads(files("controllers").joinpath(TUNED_WEIGHTS_FILE).read_text())


def test_tuned_weights_file_and_the_law_defaults_agree():
    from controllers.full_car_lqr import TUNED_WEIGHTS
    from controllers.protocol import RESERVED_TEST_SEED_BASE, SEED_RANGE_SIZE

    rec = _tuned_record()
    assert rec["weights"] == pytest.approx(TUNED_WEIGHTS, rel=1e-12)
    law = FullCarClippedLQR().bind(_plant())
    assert law.weights == pytest.approx(
        {"comfort": TUNED_WEIGHTS["comfort_weight"],
         "road_holding": TUNED_WEIGHTS["road_holding_weight"],
         "travel": TUNED_WEIGHTS["travel_weight"], "force": TUNED_WEIGHTS["force_weight"]})
    # ces-bench --full-car runs the law with these defaults
    from controllers.report.full_car import REPORT_LAWS, default_full_car_config

    assert "lqr" in default_full_car_config().laws
    rep = REPORT_LAWS["lqr"]()
    assert (*rep._w, rep.force_weight) == pytest.approx(
        tuple(TUNED_WEIGHTS[k] for k in ("comfort_weight", "road_holding_weight",
                                         "travel_weight", "force_weight")))
    # the record is its own search's outcome: the chosen point is the lowest J it holds
    best = min(rec["points"], key=lambda p: p["J"])
    assert rec["weights"]["road_holding_weight"] == pytest.approx(
        10.0 ** best["log10_road_holding"])
    assert rec["weights"]["force_weight"] == pytest.approx(10.0 ** best["log10_force"])
    assert rec["weights"]["travel_weight"] == pytest.approx(10.0 ** best["log10_travel"])
    # tuned on training roads only: none of them a reserved test road
    assert not [s for s in rec["roads"] if RESERVED_TEST_SEED_BASE <= s
                < RESERVED_TEST_SEED_BASE + SEED_RANGE_SIZE]
    with pytest.raises(ValueError, match="force_weight"):
        FullCarClippedLQR(force_weight=0.0)
    with pytest.raises(ValueError, match="road_holding_weight"):
        FullCarClippedLQR(road_holding_weight=-1.0)


def test_tuned_lqr_design_against_python_control():
    """The default (tuned) design: ``control.lqr`` on the same matrices, stable poles."""
    import control

    law = FullCarClippedLQR().bind(_plant())
    dmp = DamperParams()
    w = _tuned_record()["weights"]
    q, r, n, mod = full_car_lqr_weights(
        SEDAN, comfort_weight=w["comfort_weight"], comfort_ref_m_s2=1.0,
        road_holding_weight=w["road_holding_weight"], travel_weight=w["travel_weight"],
        travel_ref_m=dmp.bump_clearance_m, force_weight=w["force_weight"],
        gas_stiffness_n_per_m=dmp.gas_stiffness_n_per_m)
    des = warp_free_design(mod, q, n, SEDAN)
    k, _, poles = control.lqr(des["a"], des["b_force"], des["q"], r, des["n"])
    np.testing.assert_allclose(law.reduced_gain, k, rtol=1e-8, atol=1e-8 * np.abs(k).max())
    assert np.max(np.real(poles)) < 0  # the unclipped design is stable
    # the same on all 15 relative states: 14 stable poles and the road warp's integrator
    lam = np.linalg.eigvals(mod["a"] - mod["b_force"] @ law.gain)
    lam = lam[np.argsort(np.abs(lam))]
    assert abs(lam[0]) < 1e-6 * np.abs(lam).max()
    assert np.max(lam[1:].real) < 0
    np.testing.assert_allclose(np.sort_complex(lam[1:]), np.sort_complex(np.asarray(poles)),
                               rtol=1e-6)
    # independent solver: scipy's Riccati equation on the same matrices
    p = scipy.linalg.solve_continuous_are(des["a"], des["b_force"], des["q"], r,
                                          s=des["n"])
    np.testing.assert_allclose(k, np.linalg.solve(r, des["b_force"].T @ p + des["n"].T),
                               rtol=1e-6, atol=1e-6 * np.abs(k).max())


def test_force_weight_prices_the_warp_forces():
    """The warp pattern of the forces moves no body coordinate: ``w_f`` is its only price.

    A pure warp of the tyre deflections (the body and the rest at rest) asks for a force
    pattern that is mostly warp; a 100 times larger ``w_f`` shrinks that request at least
    tenfold (the cheap-control limit of an LQR gain is ``~ 1/sqrt(r)``, and away from it
    the gain falls faster), while a pure heave-rate request (priced by the comfort term)
    changes far less.
    """
    tf, tr = SEDAN.track_front_m, SEDAN.track_rear_m
    warp = np.array([tr, -tr, -tf, tf]) / np.hypot(np.hypot(tr, tr), np.hypot(tf, tf))
    zero4 = np.zeros(4)
    m_warp = {"deflection_m": zero4, "tyre_deflection_m": 1e-3 * warp,
              "heave_rate_m_s": 0.0, "pitch_rate_rad_s": 0.0, "roll_rate_rad_s": 0.0,
              "wheel_velocity_m_s": zero4}
    m_heave = {**m_warp, "tyre_deflection_m": zero4, "heave_rate_m_s": 0.1}
    f = {}
    for wf in (0.1, 10.0):
        law = FullCarClippedLQR(1.0, 1.0, 0.1, wf).bind(_plant())
        f[wf] = (law.desired_forces(m_warp), law.desired_forces(m_heave))
    ratio_warp = np.linalg.norm(f[0.1][0]) / np.linalg.norm(f[10.0][0])
    ratio_heave = np.linalg.norm(f[0.1][1]) / np.linalg.norm(f[10.0][1])
    assert abs(f[0.1][0] @ warp) > 0.9 * np.linalg.norm(f[0.1][0])
    assert ratio_warp > 10.0, ratio_warp
    assert ratio_heave < 2.0, ratio_heave


# ---------------------------------------------------------------------------------------
# metrics on synthetic signals
# ---------------------------------------------------------------------------------------
def test_metrics_against_closed_forms():
    dt, n = 1e-3, 12000
    t = np.arange(n) * dt
    a_h, f_h, a_r, f_r, a_p, f_p = 0.5, 4.0, 0.8, 1.0, 0.3, 2.0
    w_r, w_p = 2 * np.pi * f_r, 2 * np.pi * f_p
    zero = np.zeros(n)
    static = np.array(SEDAN.static_wheel_loads_n)
    tyre = static + 300.0 * np.sin(2 * np.pi * 3.0 * t)[:, None] * np.array([1, 2, 1, 0.5])
    defl = 0.01 * np.sin(2 * np.pi * 1.5 * t)[:, None] * np.array([1, 1, 2, 1])
    sig = {"heave_acceleration_m_s2": a_h * np.sin(2 * np.pi * f_h * t),
           "roll_acceleration_rad_s2": a_r * np.sin(w_r * t),
           "pitch_acceleration_rad_s2": a_p * np.sin(w_p * t),
           "roll_rad": -a_r / w_r ** 2 * np.sin(w_r * t),
           "roll_rate_rad_s": -a_r / w_r * np.cos(w_r * t),
           "pitch_rad": -a_p / w_p ** 2 * np.sin(w_p * t),
           "pitch_rate_rad_s": -a_p / w_p * np.cos(w_p * t),
           "tyre_load_n": tyre, "deflection_m": defl, "current_a": np.full((n, 4), 0.7),
           "lateral_acceleration_m_s2": zero}
    mt = full_car_metrics(sig, dt, static, discard_s=2.0, seat_m=(-0.2, 0.4, 0.0))
    g = float(weighting_gain(f_h, "Wk"))
    assert mt["wk_heave_cg_m_s2"] == pytest.approx(a_h / math.sqrt(2) * g, rel=0.02)
    assert mt["we_roll_rad_s2"] == pytest.approx(
        a_r / math.sqrt(2) * float(weighting_gain(f_r, "We")), rel=0.02)
    assert mt["we_pitch_rad_s2"] == pytest.approx(
        a_p / math.sqrt(2) * float(weighting_gain(f_p, "We")), rel=0.02)
    # seat a_z = z'' + 0.2 theta'' + 0.4 phi'': three sinusoids of distinct frequencies
    seat = math.sqrt((a_h * g) ** 2 + (0.2 * a_p * float(weighting_gain(f_p, "Wk"))) ** 2
                     + (0.4 * a_r * float(weighting_gain(f_r, "Wk"))) ** 2) / math.sqrt(2)
    assert mt["wk_heave_seat_m_s2"] == pytest.approx(seat, rel=0.02)
    vtv = math.sqrt(mt["wk_heave_seat_m_s2"] ** 2 + (0.63 * mt["we_roll_rad_s2"]) ** 2
                    + (0.4 * mt["we_pitch_rad_s2"]) ** 2)
    assert mt["vtv_seat_m_s2"] == pytest.approx(vtv, rel=1e-9)
    ratio = 300.0 * np.array([1, 2, 1, 0.5]) / math.sqrt(2) / static
    assert mt["tyre_load_rms_ratio_mean"] == pytest.approx(ratio.mean(), rel=1e-3)
    assert mt["tyre_load_rms_ratio_max"] == pytest.approx(ratio.max(), rel=1e-3)
    assert mt["travel_rms_m_max"] == pytest.approx(0.02 / math.sqrt(2), rel=1e-3)
    assert mt["roll_rate_rad_s_peak"] == pytest.approx(a_r / w_r, rel=1e-6)
    assert mt["pitch_rad_peak"] == pytest.approx(a_p / w_p ** 2, rel=1e-4)
    assert mt["current_mean_a"] == pytest.approx(0.7)
    assert mt["liftoff_share_max"] == 0.0


# ---------------------------------------------------------------------------------------
# the report command
# ---------------------------------------------------------------------------------------
@pytest.mark.slow  # steps the compiled full car (its kernel compiles for tens of seconds)
def test_full_car_report_command_writes_its_files(tmp_path, monkeypatch, capsys):
    from controllers.report import cli
    from controllers.report import full_car as fc_report

    tiny = fc_report._tiny_config(fidelity="map")
    monkeypatch.setattr(fc_report, "default_full_car_config", lambda fidelity="map": tiny)
    out = tmp_path / "fc"
    assert cli.main(["--full-car", "--out", str(out), "--no-progress"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "index.html", "metrics.csv", "metrics.json",
            "config.json", "fig_ride.png", "fig_step-steer.png"} <= names
    data = json.loads((out / "metrics.json").read_text())
    laws = {r["law"] for r in data["rows"]}
    assert laws == {"handling_skyhook", "passive_0.30A", "passive_1.60A"}
    md = (out / "report.md").read_text()
    assert "Handling: roll and pitch on manoeuvres" in md and "no claim" in md
    assert "index.html" in capsys.readouterr().out
    # a second run without --overwrite is refused
    assert cli.main(["--full-car", "--out", str(out), "--no-progress"]) == 2
