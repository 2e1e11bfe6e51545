"""The preview LQR (:mod:`controllers.preview`): design checks on the linear model, the
law on the valve, and the refusal of a preview the sensors do not cover."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm, solve_discrete_lyapunov

from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.physics.car import quarter_car_ss
from controllers import ClippedLQR, PreviewLQR, Scenario, evaluate
from controllers.lqr import lqr_cost_output
from controllers.preview import preview_gains
from controllers.registry import LAWS
from controllers.tune import load_tuned_gains

DT = 1e-3
#: Explicit weights (the tuned LQR's, rounded), so the checks do not hang on the file.
WEIGHTS = {"comfort_weight": 1.0, "road_holding_weight": 3e-3, "travel_weight": 1.35}
#: Preview sensors every 0.25 m up to 8 m (0.4 s at 20 m/s).
PREVIEW_M = [round(0.25 * i, 2) for i in range(1, 33)]


def _env(**sensors):
    kw = {"sensors": sensors} if sensors else {}
    return SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=3.0,
                                   action_mode="amperes", control_period_s=DT, **kw)


@pytest.fixture(scope="module")
def bound():
    """A preview LQR of 0.3 s bound to an env with preview sensors."""
    return PreviewLQR(preview_time_s=0.3, **WEIGHTS).bind(_env(preview_distances_m=PREVIEW_M))


def _augmented(law, n_max: int):
    """The shift-register system of the module docstring with ``n_max`` samples: A, B,
    the stage cost Q, N, R (written here from the law's discrete plant and cost)."""
    phi, gam, md = law.phi, law.gamma, law.m_d
    n = 4
    dim = n + n_max
    a = np.zeros((dim, dim))
    a[:n, :n] = phi
    a[:n, n] = gam[:, 0]
    a[n:-1, n + 1:] = np.eye(n_max - 1)
    b = np.zeros(dim)
    b[:n] = gam[:, 1]
    q = np.zeros((dim, dim))
    q[:n, :n] = md[:n, :n]
    q[:n, n] = q[n, :n] = md[:n, n]
    q[n, n] = md[n, n]
    nn = np.zeros(dim)
    nn[:n] = md[:n, n + 1]
    nn[n] = md[n, n + 1]
    return a, b, q, nn, md[n + 1, n + 1]


def test_without_preview_the_gain_is_the_discrete_lqr_of_the_plant():
    env = _env()
    law = PreviewLQR(preview_time_s=0.0, **WEIGHTS).bind(env)
    assert law.n_preview == 0 and law.velocity_gains.size == 0
    cfg = env.config
    sys_c = quarter_car_ss(cfg.car_params, 0.0, cfg.damper.gas_stiffness_n_per_m)
    sys_d = control.c2d(sys_c, DT, method="zoh")
    # the continuous cost integrated over one period by quadrature (not Van Loan)
    cz, dz, w = lqr_cost_output(
        cfg.car_params, comfort_ref_m_s2=cfg.reward.comfort_ref_m_s2,
        travel_ref_m=cfg.damper.bump_clearance_m,
        gas_stiffness_n_per_m=cfg.damper.gas_stiffness_n_per_m, **WEIGHTS)
    cu = np.hstack([cz, dz[:, 1:2]])
    m = cu.T @ w @ cu
    f = np.zeros((5, 5))
    f[:4, :4] = sys_c.A
    f[:4, 4] = sys_c.B[:, 1]

    def integrand(t):
        e = expm(f * t)
        return e.T @ m @ e

    md, _ = quad_vec(integrand, 0.0, DT, epsabs=0.0, epsrel=1e-12)
    k, _, _ = control.dlqr(sys_d.A, sys_d.B[:, 1:2], md[:4, :4], md[4:, 4:], md[:4, 4:])
    k = np.asarray(k).ravel()
    np.testing.assert_allclose(law.gain_x, k, rtol=1e-7, atol=1e-9 * np.abs(k).max())
    # and close to the continuous ClippedLQR of the same cost at 1 ms
    assert np.linalg.norm(law.gain_x - law.gain.ravel()) < 0.05 * np.linalg.norm(k)


def test_closed_form_preview_gains_are_the_augmented_dlqr(bound):
    n_max = 40
    a, b, q, nn, r = _augmented(bound, n_max)
    k, _, _ = control.dlqr(a, b.reshape(-1, 1), q, np.array([[r]]), nn.reshape(-1, 1))
    k = np.asarray(k).ravel()
    kx, kw, _ = preview_gains(bound.phi, bound.gamma[:, 0], bound.gamma[:, 1], bound.m_d,
                              n_max)
    np.testing.assert_allclose(kx, k[:4], rtol=1e-7)
    np.testing.assert_allclose(kw, k[4:], rtol=1e-6, atol=1e-8 * np.abs(kw).max())
    np.testing.assert_allclose(bound.velocity_gains[:n_max], kw, rtol=1e-12)


def test_preview_gains_decay_with_distance(bound):
    n = 6000  # 6 s: the lightly damped wheel-hop mode of the closed loop sets the decay
    _, kw, _ = preview_gains(bound.phi, bound.gamma[:, 0], bound.gamma[:, 1], bound.m_d, n)
    peak = np.abs(kw).max()
    windows = np.abs(kw).reshape(12, 500).max(axis=1)  # envelope per 0.5 s
    assert np.all(np.diff(windows) < 0) and windows[-1] < 0.02 * peak
    assert windows[0] == peak


def test_expected_cost_never_worse_with_longer_preview(bound):
    """Stationary cost of the unconstrained linear closed loop, white road velocity."""
    n_max = 400
    a, b, q, nn, r = _augmented(bound, n_max)
    noise = np.zeros((a.shape[0], a.shape[0]))
    noise[-1, -1] = 1.0  # the sample entering the register: white, unit variance
    costs = []
    for t in (0.0, 0.01, 0.025, 0.05, 0.1, 0.2, 0.3, 0.4):
        n_p = int(round(t / DT))
        k = np.zeros(a.shape[0])
        k[:4] = bound.gain_x
        k[4:4 + n_p] = bound.velocity_gains[:n_p] if n_p <= bound.n_preview else \
            preview_gains(bound.phi, bound.gamma[:, 0], bound.gamma[:, 1], bound.m_d,
                          n_p)[1]
        a_cl = a - np.outer(b, k)
        sigma = solve_discrete_lyapunov(a_cl, noise)
        stage = q - np.outer(nn, k) - np.outer(k, nn) + r * np.outer(k, k)
        costs.append(float(np.trace(stage @ sigma)))
    assert np.all(np.diff(costs) <= 1e-9 * costs[0]), costs
    assert costs[-1] < 0.8 * costs[0], costs


def test_observation_gains_interpolate_and_compensate_the_delay():
    rng = np.random.default_rng(3)
    dist = rng.permutation(PREVIEW_M)  # unsorted on purpose
    for delay in (0, 7):
        env = _env(preview_distances_m=list(dist), delay_steps=delay)
        law = PreviewLQR(preview_time_s=0.1, **WEIGHTS).bind(env)
        p = rng.normal(0.0, 0.01, dist.size)
        step = law.preview_step_m
        xs = np.concatenate(([0.0], np.sort(dist)))
        ys = np.concatenate(([0.0], p[np.argsort(dist)]))
        at = step * np.arange(delay, delay + law.n_preview + 1)
        w = np.diff(np.interp(at, xs, ys)) / DT
        np.testing.assert_allclose(law.observation_gains @ p, law.velocity_gains @ w,
                                   rtol=1e-10)
        assert law.n_preview == 100 and step == pytest.approx(20.0 * DT)


def test_on_the_valve_preview_beats_the_clipped_lqr():
    """Map fidelity, class C at 20 m/s, 3 s, oracle, same roads: measured 0.776 against
    0.814 m/s^2 mean Wk RMS (-4.7 %) on these three roads; asserted per road."""
    sc = Scenario(name="C-20mps", fidelity="map", duration_s=3.0, discard_s=0.5,
                  env_kwargs={"control_period_s": DT,
                              "sensors": {"preview_distances_m": PREVIEW_M}})
    laws = {"lqr": ClippedLQR(**WEIGHTS),
            "lqr_preview": PreviewLQR(preview_time_s=0.3, **WEIGHTS)}
    res = evaluate(laws, sc, seeds=[0, 1, 2], keep_series=False)
    assert not res.failures
    by = {(r["controller"], r["seed"]): r for r in res.table.rows}
    for s in (0, 1, 2):
        assert by["lqr_preview", s]["awk_rms_m_s2"] < 0.98 * by["lqr", s]["awk_rms_m_s2"]
        assert by["lqr_preview", s]["tyre_load_rms_ratio"] < by["lqr", s][
            "tyre_load_rms_ratio"]


@pytest.mark.parametrize("sensors, needed", [
    ({}, "6 m"),
    ({"preview_distances_m": [0.0, 1.0, 2.0]}, "6 m"),
    ({"preview_distances_m": [1.0, 6.0], "delay_steps": 10}, "6.2 m"),
])
def test_a_preview_the_sensors_do_not_cover_is_refused(sensors, needed):
    with pytest.raises(ValueError, match="sensors.preview_distances_m") as exc:
        PreviewLQR(preview_time_s=0.3).bind(_env(**sensors))
    assert f"at least {needed}" in str(exc.value)


@pytest.mark.parametrize("t", [-0.1, 6.0, float("nan")])
def test_preview_time_out_of_range_is_refused(t):
    with pytest.raises(ValueError, match="preview_time_s"):
        PreviewLQR(preview_time_s=t)


def test_by_name_it_has_the_tuned_lqr_weights():
    law = LAWS["lqr_preview"].make()
    assert law.name == "lqr_preview" and law.preview_time_s == 0.3
    law.bind(_env(preview_distances_m=PREVIEW_M))
    tuned = load_tuned_gains()["lqr"]
    assert law.weights["road_holding"] == tuned["road_holding_weight"]
    assert law.weights["travel"] == tuned["travel_weight"]
    given = LAWS["lqr_preview"].make(travel_weight=2.0).bind(
        _env(preview_distances_m=PREVIEW_M))
    assert given.weights["travel"] == 2.0


def test_preview_noise_is_white_and_leaves_the_sensors_alone():
    """``SensorConfig.preview_noise_std_m``: the preview readings get independent white
    noise of that deviation; the other sensors (noise-free here) are unchanged."""
    dist = [1.0, 2.0, 4.0]
    clean, noisy = (_env(preview_distances_m=dist, preview_noise_std_m=s)
                    for s in (0.0, 0.005))
    n_s = len(clean.config.sensors.names)
    diffs, sens = [], []
    for env in (clean, noisy):
        obs, _ = env.reset(seed=5)
        rows = [obs]
        for _ in range(400):
            obs, *_ = env.step(np.array([0.8], np.float32))
            rows.append(obs)
        sens.append(np.array(rows))
    np.testing.assert_array_equal(sens[0][:, :n_s], sens[1][:, :n_s])
    diffs = (sens[1][:, n_s:] - sens[0][:, n_s:]).astype(float)
    assert np.std(diffs) == pytest.approx(0.005, rel=0.1)
    assert abs(np.corrcoef(diffs[:-1, 0], diffs[1:, 0])[0, 1]) < 0.15
    assert abs(np.corrcoef(diffs[:, 0], diffs[:, 1])[0, 1]) < 0.15
    law = PreviewLQR(preview_time_s=0.1, **WEIGHTS).bind(noisy)
    obs, info = noisy.reset(seed=1)
    law.reset(seed=1, obs=obs, info=info)
    for _ in range(50):
        obs, _, _, _, info = noisy.step(law.action(obs, info))
    assert np.isfinite(law.last_force_request_n)
