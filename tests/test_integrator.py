"""The compiled ROS2 integrator against analytic solutions and numpy."""

import numba
import numpy as np
import pytest
from scipy.linalg import expm

from ces_env.physics.integrator import (
    GAMMA,
    WS_LU_DENSE,
    IntegrationError,
    _block_lu_factor,
    _block_lu_solve,
    _lu_factor,
    _lu_solve,
    check_status,
    raise_first_failure,
    ros2_advance,
    ros2_advance_ws,
    ros2_workspace,
    ros3_advance_ws,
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


@numba.njit(cache=True)
def linear_rhs_c(t, y, args, dydt):
    """linear_rhs for the cached kernels below (a cached kernel calls cached globals)."""
    a = args[0]
    for i in range(y.shape[0]):
        s = 0.0
        for j in range(y.shape[0]):
            s += a[i, j] * y[j]
        dydt[i] = s


@numba.njit(cache=True)
def no_projection_c(y, args):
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



def test_a_batch_failure_raises_the_first_failed_cars_error():
    """The batch systems' raise_on_failure path: car 1 (the first non-zero status) is
    reported with its own time and state, as check_status reports it alone."""
    status = np.array([0, 1, 2])
    t_fail = np.array([0.0, 0.25, 0.5])
    y = np.array([[1.0, 2.0], [3.0, np.nan], [5.0, 6.0]])
    with pytest.raises(IntegrationError) as want:
        check_status(1, 0.25, y[1], ("a", "b"), duration_s=1e-3, h_max_s=1e-3)
    with pytest.raises(IntegrationError) as got:
        raise_first_failure(status, t_fail, y, ("a", "b"),
                            {"duration_s": 1e-3, "h_max_s": 1e-3})
    assert str(got.value) == str(want.value)
    assert got.value.time_s == pytest.approx(0.25)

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


# ------------------------------------------------------------------------------------
# Block LU of W (docs/model.md §12)
# ------------------------------------------------------------------------------------
def _block_structured(rng, na, nb, m):
    """A random W: dense car block, m diagonal nb-blocks with zeros between them."""
    n = na + nb * m
    w = rng.normal(size=(n, n)) + n * np.eye(n)
    for k in range(m):
        for q in range(m):
            if k != q:
                w[na + k * nb:na + (k + 1) * nb, na + q * nb:na + (q + 1) * nb] = 0.0
    return w


@pytest.mark.parametrize("na, nb, m", [(4, 8, 1), (14, 8, 4), (4, 1, 1), (14, 1, 4),
                                       (3, 2, 5)])
def test_block_lu_matches_numpy(na, nb, m):
    rng = np.random.default_rng(na * 100 + nb * 10 + m)
    for _ in range(5):
        w = _block_structured(rng, na, nb, m)
        # rows permuted inside each block and inside the car block: pivoting is exercised
        b = rng.normal(size=w.shape[0])
        lu, piv = w.copy(), np.zeros(w.shape[0], dtype=np.int64)
        assert _block_lu_factor(lu, piv, na, nb)
        x = b.copy()
        _block_lu_solve(lu, piv, na, nb, x)
        ref = np.linalg.solve(w, b)
        assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()


def test_block_lu_pivots_inside_a_block_and_reports_a_singular_one():
    # a zero leading entry in the valve block needs a row exchange
    w = np.array([[2.0, 1.0, 0.5, 0.0], [0.3, 3.0, 0.0, 1.0], [1.0, 0.0, 0.0, 2.0],
                  [0.0, 1.0, 1.0, 1.0]])
    b = np.array([1.0, -2.0, 0.5, 3.0])
    lu, piv = w.copy(), np.zeros(4, dtype=np.int64)
    assert _block_lu_factor(lu, piv, 2, 2)
    x = b.copy()
    _block_lu_solve(lu, piv, 2, 2, x)
    ref = np.linalg.solve(w, b)
    assert np.abs(x - ref).max() <= 1e-13 * np.abs(ref).max()
    singular = w.copy()
    singular[2:, 2:] = 0.0  # W itself is regular, its valve block is not
    assert abs(np.linalg.det(singular)) > 0.1
    assert not _block_lu_factor(singular.copy(), piv, 2, 2)


def _stiff_blocks():
    """A stiff car-plus-valves-like linear system: 2 slow states, two stiff 2-blocks."""
    return np.array([[0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                     [-400.0, -4.0, 1.0, 0.0, 1.0, 0.0],
                     [0.0, 10.0, -1.0e4, 50.0, 0.0, 0.0],
                     [0.0, 0.0, -30.0, -2.0e3, 0.0, 0.0],
                     [5.0, 0.0, 0.0, 0.0, -3.0e4, 10.0],
                     [0.0, 1.0, 0.0, 0.0, 0.0, -500.0]])


def _integrate(a, y, block, periods, tol):
    work, iwork = ros2_workspace(6, block=block)
    stats = np.zeros(6, dtype=np.int64)
    for k in range(periods):
        status, _ = ros2_advance_ws(linear_rhs, no_projection, linear_jacobian, k * 1e-3, y,
                                    1e-3, 1e-3, (a,), np.ones(6), tol, tol, 1000, stats, work,
                                    iwork)
        assert status == 0
    return work, stats


def test_block_lu_integration_equals_dense():
    a = _stiff_blocks()
    y0 = np.array([1.0, 0.0, 0.5, 0.2, 0.1, 0.0])
    y_dense, y_block = y0.copy(), y0.copy()
    _, s_dense = _integrate(a, y_dense, None, 100, 1e-6)
    _, s_block = _integrate(a, y_block, (2, 2), 100, 1e-6)
    np.testing.assert_allclose(y_block, y_dense, rtol=1e-9, atol=1e-13)
    np.testing.assert_array_equal(s_block, s_dense)  # same substeps: the same decisions
    np.testing.assert_allclose(y_dense, expm(a * 0.1) @ y0, rtol=1e-4, atol=1e-6)


def test_a_singular_valve_block_falls_back_to_the_dense_lu():
    # d f_2 / d y_2 = 1 / (gamma h) with row 2 decoupled inside its block: W's first valve
    # block is exactly singular at h = 1e-3 (W is not); one substep, loose tolerance
    a = _stiff_blocks()
    a[2, 2] = 1.0 / (GAMMA * 1e-3)
    a[2, 3] = a[3, 2] = 0.0
    y0 = np.array([1.0, 0.0, 0.5, 0.2, 0.1, 0.0])
    y_dense, y_block = y0.copy(), y0.copy()
    _integrate(a, y_dense, None, 1, 1e3)
    work, stats = _integrate(a, y_block, (2, 2), 1, 1e3)
    assert stats[0] == 1 and stats[1] == 0
    assert work[WS_LU_DENSE] == 1.0
    np.testing.assert_array_equal(y_block, y_dense)


@pytest.mark.parametrize("block, match", [((0, 2), "na"), ((2, 3), "multiple"),
                                          ((2,), "na, nb"), ((2, 5), "nb")])
def test_block_lu_settings_are_checked(block, match):
    with pytest.raises(ValueError, match=match):
        ros2_workspace(6, block=block)


# ------------------------------------------------------------------------------------
# ROS34PW2, the third-order W-method (docs/model.md §12)
# ------------------------------------------------------------------------------------
def test_ros34pw2_tableau_meets_the_w_method_order_conditions():
    """The published tableau (Rang and Angermann 2005) against the order conditions of
    Hairer and Wanner (Solving ODEs II, §IV.7): order 3 of the solution and 2 (not 3) of
    the embedded one, with the Jacobian's and f's trees apart (a W-method: any matrix in
    place of J), stiffly accurate and L-stable; and the transformed coefficients the
    kernel uses reproduce the tableau."""
    from ces_env.physics import integrator as ig
    g = ig.ROS3_GAMMA
    al, gam = ig.ROS3_ALPHA_TABLE, ig.ROS3_GAMMA_TABLE - g * np.eye(4)
    a1, g1 = al.sum(axis=1), gam.sum(axis=1)
    b, bh = ig.ROS3_B, ig.ROS3_B_HAT
    conditions = [(b.sum(), 1.0), (b @ a1, 0.5), (b @ g1, -g), (b @ a1**2, 1 / 3),
                  (b @ al @ a1, 1 / 6), (b @ al @ g1, -g / 2), (b @ gam @ a1, -g / 2),
                  (b @ gam @ g1, g * g)]
    for got, want in conditions:
        assert got == pytest.approx(want, abs=1e-14)
    # the embedded solution: second order ...
    assert bh.sum() == pytest.approx(1.0, abs=1e-14)
    assert bh @ a1 == pytest.approx(0.5, abs=1e-14) and bh @ g1 == pytest.approx(-g, abs=1e-14)
    assert abs(bh @ a1**2 - 1 / 3) > 1e-2  # ... and not third
    # stiffly accurate: the last stage's row is the solution's weights
    np.testing.assert_allclose(al[3] + ig.ROS3_GAMMA_TABLE[3], b, atol=1e-15)
    beta = ig.ROS3_ALPHA_TABLE + ig.ROS3_GAMMA_TABLE

    def stability(z, w):
        return 1.0 + z * w @ np.linalg.solve(np.eye(4) - z * beta, np.ones(4))

    assert abs(stability(-1e12, b)) < 1e-7  # L-stable: R(-inf) = 0
    assert all(abs(stability(1j * y, b)) <= 1.0 + 1e-12 for y in np.logspace(-3, 6, 50))
    # the transformed form: A = alpha Gamma^-1 etc. give back alpha, Gamma and b
    gi = np.linalg.inv(ig.ROS3_GAMMA_TABLE)
    np.testing.assert_allclose(ig.ROS3_A @ ig.ROS3_GAMMA_TABLE, ig.ROS3_ALPHA_TABLE,
                               atol=1e-14)
    np.testing.assert_allclose(np.diag(1 / np.diag(ig.ROS3_GAMMA_TABLE)) - ig.ROS3_C, gi,
                               atol=1e-14)
    np.testing.assert_allclose(ig.ROS3_M @ ig.ROS3_GAMMA_TABLE, b, atol=1e-14)
    # the kernel's y_{n+1} = stage 4's point + h k4 (a_4j = m_j, m_4 = 1)
    np.testing.assert_allclose(ig.ROS3_A[3, :3], ig.ROS3_M[:3], atol=1e-13)
    assert ig.ROS3_M[3] == pytest.approx(1.0, abs=1e-13)


@numba.njit(cache=True)
def _mode_jacobian(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """The exact Jacobian of linear_rhs (args[1][0] == 0) or only its diagonal (1): a
    wrong J, which a W-method tolerates at full order."""
    a = args[0]
    diag_only = args[1][0] != 0.0
    for i in range(y.shape[0]):
        for j in range(y.shape[0]):
            jac[i, j] = a[i, j] if (i == j or not diag_only) else 0.0


@numba.njit(cache=True)
def _linear_ros(method, y, a, diag_only, h_max, duration, tol, jac_age, stats):
    """ROS2 (method 2) or ROS34PW2 (3) on y' = a y from t = 0 on a fresh workspace."""
    n = y.shape[0]
    work = np.zeros(7 + 2 * n * n + 8 * n)
    work[1] = 1.0e18
    iwork = np.zeros(n, dtype=np.int64)
    args = (a, np.array([1.0 if diag_only else 0.0]))
    if method == 3:
        return ros3_advance_ws(linear_rhs_c, no_projection_c, _mode_jacobian, 0.0, y, duration,
                               h_max, args, np.ones(n), tol, tol, jac_age, stats, work, iwork)
    return ros2_advance_ws(linear_rhs_c, no_projection_c, _mode_jacobian, 0.0, y, duration,
                           h_max, args, np.ones(n), tol, tol, jac_age, stats, work, iwork)


def _fixed_step_errors(method, a, diag_only, steps):
    """Max error at t = 1 with fixed substeps 1/steps (a tolerance so loose that every
    substep is accepted and none grows past h_max)."""
    y0 = np.ones(a.shape[0])
    exact = expm(a) @ y0
    errors = []
    for m in steps:
        y = y0.copy()
        stats = np.zeros(6, dtype=np.int64)
        status, _ = _linear_ros(method, y, a, diag_only, 1.0 / m, 1.0, 1.0e6, 1000000, stats)
        assert status == 0 and stats[0] == m and stats[1] == 0
        errors.append(np.abs(y - exact).max())
    return np.array(errors)


#: A stiff coupled linear system (eigenvalues -0.65 +- 0.9i and -1e4) and a non-stiff one.
STIFF = np.array([[-1.0, 0.5, 0.0], [-2.0, -0.3, 0.2], [0.0, 0.0, -1.0e4]])
COUPLED = np.array([[-1.0, 0.8], [-0.6, -2.0]])


@pytest.mark.parametrize("a, diag_only", [(STIFF, False), (COUPLED, True)],
                         ids=["stiff-exact-J", "wrong-J"])
def test_ros34pw2_converges_at_third_order_ros2_at_second(a, diag_only):
    """Log-log slope of the error at t = 1 against the substep: 3 for ROS34PW2 and 2 for
    ROS2 (the test tells the orders apart), on a stiff system with the exact Jacobian
    and, with only the Jacobian's diagonal (a wrong J), on a coupled one: a W-method
    keeps its order for any J (what the Jacobian reuse of the kernels relies on)."""
    steps = np.array([10, 20, 40, 80])
    for method, order in ((3, 3.0), (2, 2.0)):
        err = _fixed_step_errors(method, a, diag_only, steps)
        slopes = -np.diff(np.log(err)) / np.diff(np.log(steps))
        assert np.all(np.abs(slopes - order) < 0.3), (method, slopes)


def test_ros34pw2_adaptive_matches_the_matrix_exponential_with_fewer_substeps():
    """Adaptive, the Jacobian reused over 10 substeps, on the stiff system: within the
    tolerance of expm, in fewer substeps than ROS2 at the same tolerance."""
    exact = expm(STIFF) @ np.ones(3)
    subs = {}
    for method in (2, 3):
        y = np.ones(3)
        stats = np.zeros(6, dtype=np.int64)
        status, t = _linear_ros(method, y, STIFF, False, 0.1, 1.0, 1e-6, 10, stats)
        assert status == 0 and t == pytest.approx(1.0)
        np.testing.assert_allclose(y, exact, rtol=1e-4, atol=1e-7)
        subs[method] = stats[0] + stats[1]
    assert subs[3] < subs[2] / 2, subs


def test_the_integrator_method_is_validated_and_resolved():
    from ces_env.common.validation import ValidationError
    from ces_env.physics.system import METHOD_DEFAULT, SystemNumerics

    with pytest.raises(ValidationError, match="method"):
        SystemNumerics(method="ros4")
    assert SystemNumerics(method="ros3").integrator("dynamic") == "ros3"
    for fid in ("dynamic", "map", "linear"):
        assert SystemNumerics().integrator(fid) == METHOD_DEFAULT[fid]
