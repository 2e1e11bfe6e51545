"""The compiled partitioned full car: four corners as quarter cars, one body (docs/model.md §14.2).

Each control period integrates every corner on its own ROS2 substeps and error control
(:func:`ces_env.physics.integrator.ros2_advance_ws` on the quarter car's own right-hand
side, projection and Jacobian of :mod:`ces_env.physics.system_kernel`), with its
body-point mass ``1 / G_ii`` and its own side of the anti-roll bar implicit and the rest
of the body's coupling as an external acceleration ``A + J t`` (the ``C_AEXT_*`` and
``C_JEXT_*`` slots of :data:`ces_env.physics.layout.CAR`, written into a scratch copy of
the corner's row); the body then takes the corners' exact force impulses and moments.
The outputs at the period's end are the monolithic full car's right-hand side
(:mod:`ces_env.physics.full_car_kernel`).  The memory of the extrapolation lives in the
``FI_CPREV_*``, ``FI_RPREV_*`` and ``FI_HAS_PREV`` slots of
:data:`ces_env.physics.layout.FULL_INPUTS`.

Every compiled function is ``@numba.njit(cache=True)``, the generic body
``inline="always"`` (see :mod:`ces_env.physics.full_car_kernel`).  May import numba,
numpy, :mod:`ces_env.physics.integrator`, :mod:`ces_env.physics.layout`,
:mod:`ces_env.physics.system_kernel` and :mod:`ces_env.physics.full_car_kernel`; no
validation.  The Python front end is :mod:`ces_env.physics.full_car_system`.
"""

from __future__ import annotations

import numba
import numpy as np

from ces_env.physics.full_car_kernel import (
    CORNER_EVENT_SHIFT,
    N_FULL_CAR,
    WHEEL0,
    _corner_view,
    fc_project_dynamic,
    fc_project_reduced,
    fc_rhs_dynamic,
    fc_rhs_linear,
    fc_rhs_map,
    scratch_size,
)
from ces_env.physics.integrator import ros2_advance_ws, ros3_advance_ws
from ces_env.physics.layout import (  # the packed vectors: names, units and sources there
    C_AEXT_S,
    C_AEXT_U,
    C_FD0,
    C_JEXT_S,
    C_JEXT_U,
    C_KS,
    C_MS,
    C_MU,
    FB_IX,
    FB_IY,
    FB_KBAR_F,
    FB_KBAR_R,
    FB_MS,
    FB_X_FL,
    FB_Y_FL,
    FI_CPREV_FL,
    FI_FZ,
    FI_HAS_PREV,
    FI_MX,
    FI_MY,
    FI_RPREV_FL,
    FI_T,
    FI_TFAIL,
    I_ACCEPTED,
    I_EVENTS,
    I_FACTORIZATIONS,
    I_JACOBIANS,
    I_REJECTED,
    I_SKIP,
    I_STATUS,
    O_DEFL,
    O_FD,
)
from ces_env.physics.system_kernel import (
    N_CAR,
    integration_settings,
    jacobian_dynamic,
    project_dynamic,
    project_reduced,
    rhs_dynamic,
    rhs_linear,
    rhs_map,
    unpack_static,
)


@numba.njit(inline="always")
def _mobility(fb, i, j):
    """Body-point acceleration at corner ``i`` per unit downward force at corner ``j``,
    ``G_ij = 1/m_s + x_i x_j / I_y + y_i y_j / I_x`` [1/kg] (§14 kinematics)."""
    return (1.0 / fb[FB_MS] + fb[FB_X_FL + i] * fb[FB_X_FL + j] / fb[FB_IY]
            + fb[FB_Y_FL + i] * fb[FB_Y_FL + j] / fb[FB_IX])


@numba.njit(inline="always")
def _bar_rate(fb, k):
    """The anti-roll bar of corner ``k``'s axle as a rate per metre of deflection [N/m]."""
    return fb[FB_KBAR_F] if k < 2 else fb[FB_KBAR_R]


@numba.njit(inline="always")
def _coupling_now(fb, cp4, aux4, cnow, rnow):
    """Each corner's explicit body-point acceleration ``c_i`` [m/s^2] and the other side's
    bar force ``R_i`` [N] at the outputs ``aux4`` (§14.2), written to ``cnow``, ``rnow``.

    The force corner ``j`` puts on the body, + pulling it down, is ``F_j = F'_j + R_j``:
    ``F'_j = (k_s + K_bar) d_j + F_d,j - F_d0,j`` (its own spring, its own side of the bar
    and its damper) and ``R_j = -K_bar d_opp(j)`` (the bar's other side).  The body point
    above corner ``i`` accelerates at ``-sum_j G_ij F_j`` (plus the body loads); the
    corner's own ``F'_i`` acts through ``G_ii`` inside its integration, and the rest,
    ``c_i = G_ii F'_i - (S / m_s + x_i S_x / I_y + y_i S_y / I_x)`` with the body's force
    sums ``S = sum F_j``, ``S_x = sum x_j F_j``, ``S_y = sum y_j F_j``, is what the period
    holds explicit (the sums make mirror-image corners compute alike, to the last bit)."""
    s0 = 0.0
    sx = 0.0
    sy = 0.0
    for k in range(4):
        kb = _bar_rate(fb, k)
        rnow[k] = -kb * aux4[k ^ 1, O_DEFL]
        cnow[k] = (cp4[k, C_KS] + kb) * aux4[k, O_DEFL] + aux4[k, O_FD] - cp4[k, C_FD0]
        f = cnow[k] + rnow[k]
        s0 += f
        sx += fb[FB_X_FL + k] * f
        sy += fb[FB_Y_FL + k] * f
    for i in range(4):
        a_i = s0 / fb[FB_MS] + fb[FB_X_FL + i] * sx / fb[FB_IY] + fb[FB_Y_FL + i] * sy / fb[FB_IX]
        cnow[i] = _mobility(fb, i, i) * cnow[i] - a_i


@numba.njit(inline="always")
def _advance_partitioned(advance, corner_rhs, corner_project, corner_jacobian, full_rhs,
                         full_project,
                         y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints,
                         work_q, iwork_q):
    """Advance every full car by one control period, its corners as four quarter cars.

    docs/model.md §14.2.  Each corner ``k`` is the quarter car's own right-hand side
    (``corner_rhs``, its projection and Jacobian) on its quarter-car view of the state,
    with its body-point mass ``1 / G_kk``, its spring stiffened by its own side of the bar,
    and the explicit rest of the coupling as an external acceleration ``A + J t`` on its
    body point and on its wheel (the values at the period's start, the slope from the last
    period's), integrated by ``advance`` (:func:`ces_env.physics.integrator.ros2_advance_ws`
    or :func:`~ces_env.physics.integrator.ros3_advance_ws`, the corners' ``method``) on
    its own substeps and error control (the workspaces
    ``work_q`` of the inner quarter-car system, one per corner).  The body then takes the
    corners' force impulses and their first moments, recovered exactly from each corner's
    body-point motion, so momentum is exchanged exactly.  The outputs at the period's end
    are the monolithic full car's right-hand side ``full_rhs`` at the new state.  A car
    whose corner fails is put back at the period's start (its outputs there) with that
    corner's status and time.  Returns the number of cars that failed.
    """
    n = y.shape[1]
    nb = (n - N_FULL_CAR) // 4
    nc = N_CAR + nb
    num, yscale_q, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc = unpack_static(static_q, nc)
    dt, h_max, atol, rtol, jac_age = integration_settings(num)
    dydt = np.zeros(n)
    vaux = np.zeros(16)
    scr = np.zeros(scratch_size(nc))
    ycor = np.zeros(nc)
    y0 = np.zeros(n)
    cpk = np.zeros(cp.shape[2])
    cnow = np.zeros(4)
    rnow = np.zeros(4)
    imp = np.zeros(4)  # the corners' force impulses [N s]
    mom = np.zeros(4)  # their first moments about the period's end [N s^2]
    stats = np.zeros(6, dtype=np.int64)
    n_failed = 0
    h2 = 0.5 * dt * dt
    h3 = dt * dt * dt / 6.0
    for j in range(y.shape[0]):
        if ints[j, I_SKIP] != 0:
            continue
        fi = fenv[j]
        fbj = fb[j]
        cp4 = cp[j]
        aux4 = out[j]
        yj = y[j]
        for r in range(n):
            y0[r] = yj[r]
        t0 = fi[FI_T]
        # the coupling at the period's start (the outputs there) and its slope
        _coupling_now(fbj, cp4, aux4, cnow, rnow)
        has_prev = fi[FI_HAS_PREV] != 0.0
        st = 0
        tf = t0 + dt
        events = 0
        for k in range(6):
            stats[k] = 0
        for k in range(4):
            xk = fbj[FB_X_FL + k]
            yk = fbj[FB_Y_FL + k]
            g_kk = _mobility(fbj, k, k)
            m_eff = 1.0 / g_kk
            c_slope = (cnow[k] - fi[FI_CPREV_FL + k]) / dt if has_prev else 0.0
            r_slope = (rnow[k] - fi[FI_RPREV_FL + k]) / dt if has_prev else 0.0
            ext = fi[FI_FZ] / fbj[FB_MS] - xk * fi[FI_MY] / fbj[FB_IY] + yk * fi[FI_MX] / fbj[FB_IX]
            e0 = ext + cnow[k]
            for c in range(cpk.shape[0]):
                cpk[c] = cp4[k, c]
            cpk[C_MS] = m_eff
            cpk[C_KS] = cp4[k, C_KS] + _bar_rate(fbj, k)
            # A + J t in the corner's (absolute) time: e0 + slope (t - t0)
            cpk[C_AEXT_S] = e0 - c_slope * t0
            cpk[C_JEXT_S] = c_slope
            mu = cp4[k, C_MU]
            cpk[C_AEXT_U] = (rnow[k] - r_slope * t0) / mu
            cpk[C_JEXT_U] = r_slope / mu
            _corner_view(y0, k, nb, fbj, ycor)
            z_0 = ycor[0]
            v_0 = ycor[1]
            cargs = (cenv[j, k], cpk, vpar[j, k], px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc,
                     roads[j, k], vaux, aux4[k])
            stats[3] = 0  # this corner's event bits only
            st_k, tf_k = advance(corner_rhs, corner_project, corner_jacobian, t0, ycor, dt,
                                 h_max, cargs, yscale_q, atol, rtol, jac_age, stats,
                                 work_q[j, k], iwork_q[j, k])
            events |= stats[3] << (CORNER_EVENT_SHIFT * k)
            if st_k != 0:
                if st == 0:
                    st = st_k
                    tf = tf_k
                continue
            # the corner's own force F' from its body point's motion (v' = -F'/m_eff + e):
            # its impulse and its first moment about the period's end, exactly
            imp[k] = m_eff * (e0 * dt + c_slope * h2 - (ycor[1] - v_0))
            mom[k] = m_eff * (e0 * h2 + c_slope * h3 - (ycor[0] - z_0 - v_0 * dt))
            # plus the bar's other side, as the corner's wheel took it
            imp[k] += rnow[k] * dt + r_slope * h2
            mom[k] += rnow[k] * h2 + r_slope * h3
            yj[WHEEL0 + 2 * k] = ycor[2]
            yj[WHEEL0 + 2 * k + 1] = ycor[3]
            off = N_FULL_CAR + nb * k
            for r in range(nb):
                yj[off + r] = ycor[N_CAR + r]
        ints[j, I_ACCEPTED] += stats[0]
        ints[j, I_REJECTED] += stats[1]
        ints[j, I_JACOBIANS] += stats[2]
        ints[j, I_FACTORIZATIONS] += stats[5]
        args = (cenv[j], fi, cp4, fbj, vpar[j], px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc,
                roads[j], vaux, aux4, fout[j], scr)
        if st != 0:
            for r in range(n):
                yj[r] = y0[r]
            ints[j, I_STATUS] = st
            fi[FI_TFAIL] = tf
            n_failed += 1
            full_rhs(t0, yj, args, dydt)  # the outputs at the last finite (the start) state
            ints[j, I_EVENTS] = events
            continue
        # the body (§14): its generalised impulses and their moments
        p_z = -(imp[0] + imp[1] + imp[2] + imp[3])
        p_th = 0.0
        p_ph = 0.0
        q_z = -(mom[0] + mom[1] + mom[2] + mom[3])
        q_th = 0.0
        q_ph = 0.0
        for k in range(4):
            p_th += fbj[FB_X_FL + k] * imp[k]
            p_ph -= fbj[FB_Y_FL + k] * imp[k]
            q_th += fbj[FB_X_FL + k] * mom[k]
            q_ph -= fbj[FB_Y_FL + k] * mom[k]
        inv = (1.0 / fbj[FB_MS], 1.0 / fbj[FB_IY], 1.0 / fbj[FB_IX])
        loads = (fi[FI_FZ], fi[FI_MY], fi[FI_MX])
        pp = (p_z, p_th, p_ph)
        qq = (q_z, q_th, q_ph)
        for a in range(3):
            v_a = y0[2 * a + 1]
            yj[2 * a] = y0[2 * a] + v_a * dt + inv[a] * (qq[a] + loads[a] * h2)
            yj[2 * a + 1] = v_a + inv[a] * (pp[a] + loads[a] * dt)
        for k in range(4):
            fi[FI_CPREV_FL + k] = cnow[k]
            fi[FI_RPREV_FL + k] = rnow[k]
        fi[FI_HAS_PREV] = 1.0
        ints[j, I_STATUS] = 0
        fi[FI_TFAIL] = t0 + dt
        fi[FI_T] = t0 + dt
        full_rhs(fi[FI_T], yj, args, dydt)
        events |= full_project(yj, args)
        ints[j, I_EVENTS] = events
    return n_failed


@numba.njit(cache=True)
def fcp_step_dynamic(y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints, work_q,
                     iwork_q):
    """One control period of N partitioned full cars with ``dynamic`` corners.

    docs/model.md §14.2 (:func:`_advance_partitioned`).

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, roads, out, fout, ints : ndarray
        As for :func:`fc_step_dynamic`.
    static_q : ndarray
        :func:`ces_env.physics.system_kernel.pack_static` of the quarter car's state
        scales (the corners' own error norm).
    work_q, iwork_q : ndarray
        The corners' integrator workspaces, shape (N, 4, ...) (the inner quarter-car
        system's rows).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_partitioned(ros2_advance_ws, rhs_dynamic, project_dynamic, jacobian_dynamic,
                                fc_rhs_dynamic, fc_project_dynamic, y, fenv, cenv, cp, fb,
                                vpar, static_q, roads, out, fout, ints, work_q, iwork_q)


@numba.njit(cache=True)
def fcp_step_map(y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints,
                 work_q, iwork_q):
    """One control period of N partitioned full cars with ``map`` corners.

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints, work_q, iwork_q
        As for :func:`fcp_step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_partitioned(ros2_advance_ws, rhs_map, project_reduced, None, fc_rhs_map,
                                fc_project_reduced, y, fenv, cenv, cp, fb, vpar, static_q,
                                roads, out, fout, ints, work_q, iwork_q)


@numba.njit(cache=True)
def fcp_step_linear(y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints,
                    work_q, iwork_q):
    """One control period of N partitioned full cars with ``linear`` corners.

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints, work_q, iwork_q
        As for :func:`fcp_step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_partitioned(ros2_advance_ws, rhs_linear, project_reduced, None, fc_rhs_linear,
                                fc_project_reduced, y, fenv, cenv, cp, fb, vpar, static_q,
                                roads, out, fout, ints, work_q, iwork_q)


@numba.njit(cache=True)
def fcp_step_dynamic_ros3(y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints,
                          work_q, iwork_q):
    """:func:`fcp_step_dynamic` with the corners integrated by ROS34PW2 (docs/model.md §12).

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints, work_q, iwork_q
        As for :func:`fcp_step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_partitioned(ros3_advance_ws, rhs_dynamic, project_dynamic, jacobian_dynamic,
                                fc_rhs_dynamic, fc_project_dynamic, y, fenv, cenv, cp, fb,
                                vpar, static_q, roads, out, fout, ints, work_q, iwork_q)


@numba.njit(cache=True)
def fcp_step_map_ros3(y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints,
                      work_q, iwork_q):
    """:func:`fcp_step_map` with the corners integrated by ROS34PW2 (docs/model.md §12).

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints, work_q, iwork_q
        As for :func:`fcp_step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_partitioned(ros3_advance_ws, rhs_map, project_reduced, None, fc_rhs_map,
                                fc_project_reduced, y, fenv, cenv, cp, fb, vpar, static_q,
                                roads, out, fout, ints, work_q, iwork_q)


@numba.njit(cache=True)
def fcp_step_linear_ros3(y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints,
                         work_q, iwork_q):
    """:func:`fcp_step_linear` with the corners integrated by ROS34PW2 (docs/model.md §12).

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, static_q, roads, out, fout, ints, work_q, iwork_q
        As for :func:`fcp_step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_partitioned(ros3_advance_ws, rhs_linear, project_reduced, None,
                                fc_rhs_linear, fc_project_reduced, y, fenv, cenv, cp, fb,
                                vpar, static_q, roads, out, fout, ints, work_q, iwork_q)
