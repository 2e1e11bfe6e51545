"""The compiled ROS2 integrator against analytic solutions and numpy."""

import numba
import numpy as np
import pytest
from scipy.linalg import expm

from ces_env.physics.integrator import (
    IntegrationError,
    _lu_factor,
    _lu_solve,
    check_status,
    ros2_advance,
    ros2_advance_ws,
    ros2_workspace,
)


@numba.njit
def linear_rhs(t, y, args, dydt):
    a = args[0]
    for i in range(y.shape[0]):
        s = 0.0
        for j in range(y.shape[0]):
            s += a[i, j] * y[j]
        dydt[i] = s


@numba.njit
def blowup_rhs(t, y, args, dydt):
    dydt[0] = y[0] * y[0]  # y = 1 / (1 - t) for y(0) = 1: infinite at t = 1


@numba.njit
def no_projection(y, args):
    return 0


def _advance(rhs, y, duration, args, rtol=1e-6, h_max=1e-2, jac_age=1):
    stats = np.zeros(4, dtype=np.int64)
    status, t = ros2_advance(rhs, no_projection, 0.0, y, duration, h_max, args,
                             np.ones(y.size), rtol, rtol, jac_age, stats)
    return status, t, stats


@pytest.mark.parametrize("jac_age", [1, 10])
def test_stiff_linear_system_matches_matrix_exponential(jac_age):
    # eigenvalues -1 and -1e5 (stiffness ratio 1e5), coupled
    a = np.array([[-1.0, 0.5], [0.0, -1.0e5]])
    y0 = np.array([1.0, 1.0])
    y = y0.copy()
    status, t, stats = _advance(linear_rhs, y, 1.0, (a,), rtol=1e-6, jac_age=jac_age)
    assert status == 0 and t == pytest.approx(1.0)
    exact = expm(a * 1.0) @ y0
    np.testing.assert_allclose(y, exact, rtol=1e-4, atol=1e-8)
    # stiff stability: an explicit method needs h < 2e-5 s here (50 000 steps); ROS2's
    # step is set by the accuracy of the slow mode alone
    assert stats[0] < 10000


def test_error_shrinks_with_tolerance():
    a = np.array([[0.0, 1.0], [-100.0, -2.0]])  # damped oscillator, 1.6 Hz
    y0 = np.array([1.0, 0.0])
    exact = expm(a * 0.5) @ y0
    errors = []
    for rtol in (1e-3, 1e-5, 1e-7):
        y = y0.copy()
        _advance(linear_rhs, y, 0.5, (a,), rtol=rtol)
        errors.append(np.abs(y - exact).max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-5


def test_divergence_is_reported_with_time_and_state():
    y = np.array([1.0])
    status, t, _ = _advance(blowup_rhs, y, 2.0, (np.zeros(1),), rtol=1e-4, h_max=1e-2)
    assert status != 0
    assert 0.9 < t < 1.01
    with pytest.raises(IntegrationError) as err:
        check_status(status, t, y, ("y",))
    assert err.value.time_s == pytest.approx(t)
    assert "y=" in str(err.value) and "t=" in str(err.value)


def test_small_lu_matches_numpy():
    rng = np.random.default_rng(1)
    for n in (1, 3, 8, 14):
        a = rng.normal(size=(n, n)) + n * np.eye(n)
        b = rng.normal(size=n)
        lu = a.copy()
        piv = np.zeros(n, dtype=np.int64)
        assert _lu_factor(lu, piv)
        x = b.copy()
        _lu_solve(lu, piv, x)
        np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-10)
    assert not _lu_factor(np.zeros((2, 2)), np.zeros(2, dtype=np.int64))


def test_workspace_path_equals_ros2_advance_on_a_fresh_workspace():
    a = np.array([[-1.0, 0.5], [0.0, -1.0e5]])
    y1 = np.array([1.0, 1.0])
    y2 = y1.copy()
    _advance(linear_rhs, y1, 0.3, (a,), rtol=1e-6, jac_age=10)
    work, iwork = ros2_workspace(2)
    stats = np.zeros(4, dtype=np.int64)
    status, t = ros2_advance_ws(linear_rhs, no_projection, None, 0.0, y2, 0.3, 1e-2,
                                (a,), np.ones(2), 1e-6, 1e-6, 10, stats, work, iwork)
    assert status == 0
    np.testing.assert_array_equal(y1, y2)


@numba.njit
def linear_jacobian(t, y, args, f0, yscale, jac, ytmp, ftmp):
    jac[:, :] = args[0]


@pytest.mark.parametrize("analytic", [False, True])
def test_workspace_carries_step_and_jacobian_across_intervals(analytic):
    # 200 control periods of 5 ms on a stiff damped oscillator: carrying the workspace
    # from period to period keeps the accuracy with fewer Jacobians and rejected substeps
    # than starting every period afresh (ros2_advance)
    a = np.array([[0.0, 1.0, 0.0], [-400.0, -4.0, 1.0], [0.0, 0.0, -1.0e5]])
    y0 = np.array([1.0, 0.0, 1.0])
    exact = expm(a * 1.0) @ y0
    y, y_fresh = y0.copy(), y0.copy()
    work, iwork = ros2_workspace(3)
    stats = np.zeros(4, dtype=np.int64)
    stats_fresh = np.zeros(4, dtype=np.int64)
    jac = linear_jacobian if analytic else None
    for k in range(200):
        opts = (1e-2, (a,), np.ones(3), 1e-5, 1e-5, 1000)
        status, _ = ros2_advance_ws(linear_rhs, no_projection, jac, k * 5e-3, y, 5e-3, *opts,
                                    stats, work, iwork)
        assert status == 0
        status, _ = ros2_advance(linear_rhs, no_projection, k * 5e-3, y_fresh, 5e-3, *opts,
                                 stats_fresh)
        assert status == 0
    err = np.abs(y - exact).max()
    assert err < 1e-3
    assert err < 3.0 * np.abs(y_fresh - exact).max()
    assert stats[2] < 0.5 * stats_fresh[2]
    assert stats[1] <= stats_fresh[1]
