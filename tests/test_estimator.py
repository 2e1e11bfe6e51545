"""The sensors-mode Kalman filter (issue 4 §4): design with control.dlqe, and its error
against the true states on a class C road."""

from __future__ import annotations

import control
import numpy as np
import pytest

from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.physics.car import QuarterCarParams
from controllers import QuarterCarKalmanFilter, SkyhookContinuous, SkyhookOnOff, run_episode
from controllers.estimator import augmented_model, road_velocity_intensity


def test_design_matches_control_dlqe_and_is_stable():
    kf = QuarterCarKalmanFilter(QuarterCarParams(), 1e-3)
    d = kf.design
    lp, _, _ = control.dlqe(d.ad, np.eye(5), d.c, d.qd, d.r)
    np.testing.assert_allclose(d.predictor_gain, lp, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(d.ad @ d.gain, lp, rtol=1e-6, atol=1e-9)
    # the filtered-form error dynamics (I - M C) A_d are stable
    eig = np.linalg.eigvals((np.eye(5) - d.gain @ d.c) @ d.ad)
    assert np.all(np.abs(eig) < 1.0)
    # the force-augmented model is observable from the three sensors
    a, _, c = augmented_model(QuarterCarParams())
    # (states scaled to ride magnitudes first: the raw entries span 1e-3 .. 1e7)
    t = np.diag([0.01, 0.1, 0.001, 0.3, 1000.0])
    ti = np.linalg.inv(t)
    o = control.obsv(ti @ a @ t, c @ t)
    o = o / np.linalg.norm(o, axis=1, keepdims=True)
    assert np.linalg.matrix_rank(o) == 5


def test_road_velocity_intensity_is_half_the_one_sided_psd():
    # class C (256e-6 m^3) at 20 m/s: one-sided 4 pi^2 Gd n0^2 V
    assert road_velocity_intensity(256e-6, 20.0) == pytest.approx(
        0.5 * 4 * np.pi**2 * 256e-6 * 0.01 * 20.0)


def test_filter_is_exact_on_a_still_car():
    kf = QuarterCarKalmanFilter(QuarterCarParams(), 1e-3)
    kf.reset()
    for _ in range(100):
        e = kf.update(0.0, 0.0, 0.0)
    assert all(abs(v) < 1e-12 for v in e.values())


@pytest.mark.parametrize("law", [SkyhookContinuous(mode="sensors"),
                                 SkyhookOnOff(mode="sensors")], ids=lambda c: c.name)
def test_velocity_error_on_class_c_road(law):
    """RMS estimation error below 10 % of the true RMS velocity (after 0.5 s).

    Measured (map fidelity, class C at 20 m/s, seed 3): about 5 % for the body velocity
    and 6-7 % for the wheel velocity.
    """
    env = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=3.0,
                                  action_mode="amperes")
    law.bind(env)
    assert isinstance(law.estimator, QuarterCarKalmanFilter)
    s, status = run_episode(env, law, seed=3, bind=False)
    assert status == "ok"
    i0 = 500
    for true, est in (("body_velocity_m_s", "estimated_body_velocity_m_s"),
                      ("wheel_velocity_m_s", "estimated_wheel_velocity_m_s")):
        x = s[true][i0:]
        err = s[est][i0:] - x
        ratio = np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(x**2))
        assert ratio < 0.10, (true, ratio)
