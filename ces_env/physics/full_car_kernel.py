"""The compiled full car: four CES corners on one body (docs/model.md §14.1).

One state vector per full car, integrated monolithically by the ROS2 W-method of
:mod:`ces_env.physics.integrator`::

    y[0:6]   = z, z', theta, theta', phi, phi'         body heave, pitch, roll (§14)
    y[6:14]  = z_u,k, z_u,k'                            the wheels, CORNERS order
    y[14:]   = four corner blocks of nb states           the quarter car's states after
                                                        its four car states: the 8 valve
                                                        states (dynamic) or i_eff (map,
                                                        linear)

Each corner is the quarter car's right-hand side (:func:`ces_env.physics.system_kernel.
rhs_dynamic`, :func:`~ces_env.physics.system_kernel.rhs_map`,
:func:`~ces_env.physics.system_kernel.rhs_linear`) called unchanged on the corner's
"quarter-car view" of the full state: ``[z_i, z_i', z_u,i, z_u,i', block_i]`` with the
body point ``z_i = z - x_i theta + y_i phi`` (§14 kinematics), the corner's own
:data:`ces_env.physics.layout.CAR` row (its static sprung share, its rates, its ``F_d0``),
its :data:`~ces_env.physics.layout.INPUTS` row (its command, its road at its distance) and
its :data:`~ces_env.physics.layout.OUTPUTS` row.  So the damper routing, the valve, the
map, the gas spring, the end stops, the friction and the unilateral tyre of every corner
are the quarter car's, line for line, and whatever changes there changes here.  From the
corner's derivatives the body takes the suspension force ``F_s,i = -m_s,i a_s,i`` (the
quarter car's body acceleration times the corner's mass: the force its right-hand side
applied), the anti-roll bars are added, and the body's three equations of §14 close the
system:

    m_s z''      = -sum F_i + F_z
    I_y theta''  =  sum x_i F_i + M_y
    I_x phi''    = -sum y_i F_i + M_x
    m_u,i z_u,i'' = (quarter car's wheel equation) + F_bar,i,   F_i = F_s,i + F_bar,i

Jacobian (:func:`fc_jacobian_dynamic` and the reduced twins): assembled from the four
corners' own Jacobians (the quarter car's :func:`~ces_env.physics.system_kernel.
jacobian_dynamic`, analytic in the valve and by forward differences in the car, or the
forward differences of the reduced fidelities) by the chain rule through the linear
kinematics above, plus the bars' constant slopes: 4 x (1 + 5) corner right-hand sides
and 4 valve Jacobians instead of 18 full right-hand sides (72 corners).

Event bits (:func:`fc_project_dynamic`): corner ``k``'s bits of
:data:`ces_env.physics.system_kernel.EVENT_NAMES` shifted by ``CORNER_EVENT_SHIFT * k``.

Every compiled function is ``@numba.njit(cache=True)`` (a cached function must not take
functions as arguments: the generic bodies are ``inline="always"`` and one small kernel per
fidelity wraps each).  May import numba, numpy, :mod:`ces_env.physics.integrator`,
:mod:`ces_env.physics.layout` and :mod:`ces_env.physics.system_kernel`; no validation.
The Python front end is :mod:`ces_env.physics.full_car_system`.
"""

from __future__ import annotations

import numba
import numpy as np

from ces_env.physics.integrator import fd_columns, ros2_advance_ws
from ces_env.physics.layout import (  # the packed vectors: names, units and sources there
    C_MS,
    C_MU,
    FB_IX,
    FB_IY,
    FB_KBAR_F,
    FB_KBAR_R,
    FB_MS,
    FB_X_FL,
    FB_Y_FL,
    FI_FZ,
    FI_MX,
    FI_MY,
    FI_T,
    FI_TFAIL,
    FO_APITCH,
    FO_AROLL,
    FO_AZ,
    FO_FBAR_F,
    FO_FBAR_R,
    FO_FZ,
    FO_MX,
    FO_MY,
    FO_PITCH,
    FO_ROLL,
    FO_VPITCH,
    FO_VROLL,
    FO_VZ,
    FO_Z,
    I_ACCEPTED,
    I_EVENTS,
    I_FACTORIZATIONS,
    I_JACOBIANS,
    I_REJECTED,
    I_SKIP,
    I_STATUS,
    O_AS,
    O_AU,
    O_DEFL,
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

#: Body states of the full car, in order.
BODY_STATE_NAMES = ("z", "v_z", "theta", "v_theta", "phi", "v_phi")
#: Body states (6) plus the wheels' (8): the car part of the full state.
N_FULL_CAR = 14
#: Index of the first wheel state (``z_u,FL``).
WHEEL0 = 6
#: Corner ``k``'s event bits are shifted left by ``CORNER_EVENT_SHIFT * k``.
CORNER_EVENT_SHIFT = 8


@numba.njit(cache=True)
def scratch_size(n_corner):
    """Length of the float scratch ``scr`` that :func:`fc_rhs_dynamic` and its twins take.

    Parameters
    ----------
    n_corner : int
        States of one corner's quarter-car view (12 ``dynamic``, 5 reduced).

    Returns
    -------
    int
        ``n_corner * (n_corner + 6) + 4``: the corner state and its derivatives, four
        suspension forces, the corner's Jacobian and three vectors for it.
    """
    return n_corner * (n_corner + 6) + 4


# ------------------------------------------------------------------------------------
# The right-hand side
# ------------------------------------------------------------------------------------
@numba.njit(inline="always")
def _corner_view(y, k, nb, fb, ycor):
    """Fill ``ycor`` with corner ``k``'s quarter-car view of the full state ``y``."""
    xk = fb[FB_X_FL + k]
    yk = fb[FB_Y_FL + k]
    ycor[0] = y[0] - xk * y[2] + yk * y[4]
    ycor[1] = y[1] - xk * y[3] + yk * y[5]
    ycor[2] = y[WHEEL0 + 2 * k]
    ycor[3] = y[WHEEL0 + 2 * k + 1]
    off = N_FULL_CAR + nb * k
    for r in range(nb):
        ycor[N_CAR + r] = y[off + r]


@numba.njit(inline="always")
def _full_rhs(corner_rhs, t, y, args, dydt):
    """The full car's right-hand side with one fidelity's corner (module docstring)."""
    (u4, fi, cp4, fb, vp4, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road4, vaux, aux4,
     fo, scr) = args
    n = y.shape[0]
    nb = (n - N_FULL_CAR) // 4
    nc = N_CAR + nb
    ycor = scr[0:nc]
    dcor = scr[nc:2 * nc]
    fs = scr[2 * nc:2 * nc + 4]
    for k in range(4):
        _corner_view(y, k, nb, fb, ycor)
        cargs = (u4[k], cp4[k], vp4[k], px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc,
                 road4[k], vaux, aux4[k])
        corner_rhs(t, ycor, cargs, dcor)
        # the force the corner's right-hand side applied to its body: m_s,i times a_s,i
        fs[k] = -dcor[1] * cp4[k, C_MS]
        dydt[WHEEL0 + 2 * k] = dcor[2]
        dydt[WHEEL0 + 2 * k + 1] = dcor[3]
        off = N_FULL_CAR + nb * k
        for r in range(nb):
            dydt[off + r] = dcor[N_CAR + r]
    # anti-roll bars (docs/model.md §14): F_bar,L = -F_bar,R = K_bar / t^2 (d_L - d_R)
    fbar_f = fb[FB_KBAR_F] * (aux4[0, O_DEFL] - aux4[1, O_DEFL])
    fbar_r = fb[FB_KBAR_R] * (aux4[2, O_DEFL] - aux4[3, O_DEFL])
    sum_f = 0.0
    sum_xf = 0.0
    sum_yf = 0.0
    for k in range(4):
        fbar = fbar_f if k < 2 else fbar_r
        if k % 2 == 1:
            fbar = -fbar
        f = fs[k] + fbar
        sum_f += f
        sum_xf += fb[FB_X_FL + k] * f
        sum_yf += fb[FB_Y_FL + k] * f
        dydt[WHEEL0 + 2 * k + 1] += fbar / cp4[k, C_MU]
    a_z = (-sum_f + fi[FI_FZ]) / fb[FB_MS]
    a_th = (sum_xf + fi[FI_MY]) / fb[FB_IY]
    a_ph = (-sum_yf + fi[FI_MX]) / fb[FB_IX]
    dydt[0] = y[1]
    dydt[1] = a_z
    dydt[2] = y[3]
    dydt[3] = a_th
    dydt[4] = y[5]
    dydt[5] = a_ph
    for k in range(4):
        aux4[k, O_AS] = a_z - fb[FB_X_FL + k] * a_th + fb[FB_Y_FL + k] * a_ph
        aux4[k, O_AU] = dydt[WHEEL0 + 2 * k + 1]
    fo[FO_AZ] = a_z
    fo[FO_APITCH] = a_th
    fo[FO_AROLL] = a_ph
    fo[FO_Z] = y[0]
    fo[FO_PITCH] = y[2]
    fo[FO_ROLL] = y[4]
    fo[FO_VZ] = y[1]
    fo[FO_VPITCH] = y[3]
    fo[FO_VROLL] = y[5]
    fo[FO_FZ] = fi[FI_FZ]
    fo[FO_MY] = fi[FI_MY]
    fo[FO_MX] = fi[FI_MX]
    fo[FO_FBAR_F] = fbar_f
    fo[FO_FBAR_R] = fbar_r


@numba.njit(cache=True, _nrt=False)
def fc_rhs_dynamic(t, y, args, dydt):
    """The full car with four ``dynamic`` corners (the quarter car's :func:`rhs_dynamic`).

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (14 + 4 x 8,) (module docstring).
    args : tuple
        ``(u4, fi, cp4, fb, vp4, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road4,
        vaux, aux4, fo, scr)``: ``u4`` (4, N_F) the corners'
        :data:`~ces_env.physics.layout.INPUTS` rows (command, road distance at t = 0,
        speed, road grid), ``fi`` the full car's floats
        (:data:`~ces_env.physics.layout.FULL_INPUTS`: body loads [N, N m]), ``cp4`` (4,
        N_CP) the corners' :data:`~ces_env.physics.layout.CAR` rows, ``fb`` the body
        (:data:`~ces_env.physics.layout.FULL_BODY`), ``vp4`` (4, N_PARAMS) the corners'
        valve parameters, ``px`` to ``lc`` the shared valve tables and maps (as for
        :func:`ces_env.physics.system_kernel.rhs_dynamic`), ``road4`` (4, L) the corners'
        road heights [m], ``vaux`` a valve scratch (16), ``aux4`` (4, N_OUT) the corners'
        outputs and ``fo`` the body outputs (:data:`~ces_env.physics.layout.FULL_OUTPUTS`)
        written, ``scr`` a scratch of :func:`scratch_size`.
    dydt : ndarray
        Same shape as ``y``, overwritten with the derivatives.
    """
    _full_rhs(rhs_dynamic, t, y, args, dydt)


@numba.njit(cache=True, _nrt=False)
def fc_rhs_map(t, y, args, dydt):
    """The full car with four ``map`` corners (the quarter car's :func:`rhs_map`).

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (14 + 4,) (module docstring).
    args : tuple
        As for :func:`fc_rhs_dynamic`.
    dydt : ndarray
        Same shape as ``y``, overwritten with the derivatives.
    """
    _full_rhs(rhs_map, t, y, args, dydt)


@numba.njit(cache=True, _nrt=False)
def fc_rhs_linear(t, y, args, dydt):
    """The full car with four ``linear`` corners (the quarter car's :func:`rhs_linear`).

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (14 + 4,) (module docstring).
    args : tuple
        As for :func:`fc_rhs_dynamic`.
    dydt : ndarray
        Same shape as ``y``, overwritten with the derivatives.
    """
    _full_rhs(rhs_linear, t, y, args, dydt)


# ------------------------------------------------------------------------------------
# The Jacobian: the corners' own, through the kinematics, plus the bars
# ------------------------------------------------------------------------------------
@numba.njit(cache=True, _nrt=False)
def corner_jacobian_map(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Forward-difference Jacobian of one ``map`` corner (:func:`rhs_map`), all columns.

    Parameters
    ----------
    t, y, args, f0, yscale, jac, ytmp, ftmp
        As for :func:`ces_env.physics.system_kernel.jacobian_dynamic`, on the corner's
        quarter-car state (5,).
    """
    fd_columns(rhs_map, t, y, args, f0, yscale, jac, ytmp, ftmp, 0, y.shape[0])


@numba.njit(cache=True, _nrt=False)
def corner_jacobian_linear(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Forward-difference Jacobian of one ``linear`` corner (:func:`rhs_linear`).

    Parameters
    ----------
    t, y, args, f0, yscale, jac, ytmp, ftmp
        As for :func:`corner_jacobian_map`.
    """
    fd_columns(rhs_linear, t, y, args, f0, yscale, jac, ytmp, ftmp, 0, y.shape[0])


@numba.njit(inline="always")
def _add_column(jac, row, k, nb, c, value, fb):
    """Add ``value`` = d f_row / d (corner k's quarter-car state c) to the full columns."""
    if c == 0 or c == 1:  # the body point z_i or its rate: z - x_i theta + y_i phi
        jac[row, c] += value
        jac[row, c + 2] -= fb[FB_X_FL + k] * value
        jac[row, c + 4] += fb[FB_Y_FL + k] * value
    elif c < N_CAR:  # the wheel
        jac[row, WHEEL0 + 2 * k + c - 2] += value
    else:
        jac[row, N_FULL_CAR + nb * k + c - N_CAR] += value


@numba.njit(inline="always")
def _full_jacobian(corner_rhs, corner_jac, t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Jacobian of :func:`_full_rhs` from the corners' Jacobians (module docstring)."""
    (u4, fi, cp4, fb, vp4, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road4, vaux, aux4,
     fo, scr) = args
    n = y.shape[0]
    nb = (n - N_FULL_CAR) // 4
    nc = N_CAR + nb
    ycor = scr[0:nc]
    fcor = scr[nc:2 * nc]
    o = 2 * nc + 4
    jc = scr[o:o + nc * nc].reshape((nc, nc))
    o += nc * nc
    yt = scr[o:o + nc]
    ft = scr[o + nc:o + 2 * nc]
    ysc = scr[o + 2 * nc:o + 3 * nc]
    for i in range(n):
        for j in range(n):
            jac[i, j] = 0.0
    jac[0, 1] = 1.0
    jac[2, 3] = 1.0
    jac[4, 5] = 1.0
    ms = fb[FB_MS]
    iy = fb[FB_IY]
    ix = fb[FB_IX]
    for k in range(4):
        jac[WHEEL0 + 2 * k, WHEEL0 + 2 * k + 1] = 1.0
        _corner_view(y, k, nb, fb, ycor)
        ysc[0] = yscale[0]
        ysc[1] = yscale[1]
        ysc[2] = yscale[WHEEL0 + 2 * k]
        ysc[3] = yscale[WHEEL0 + 2 * k + 1]
        off = N_FULL_CAR + nb * k
        for r in range(nb):
            ysc[N_CAR + r] = yscale[off + r]
        cargs = (u4[k], cp4[k], vp4[k], px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc,
                 road4[k], vaux, aux4[k])
        corner_rhs(t, ycor, cargs, fcor)
        corner_jac(t, ycor, cargs, fcor, ysc, jc, yt, ft)
        xk = fb[FB_X_FL + k]
        yk = fb[FB_Y_FL + k]
        msk = cp4[k, C_MS]
        rw = WHEEL0 + 2 * k + 1
        for c in range(nc):
            # the corner's suspension force F_s = -m_s,i a_s,i into the body's rows
            dfs = -msk * jc[1, c]
            if dfs != 0.0:
                _add_column(jac, 1, k, nb, c, -dfs / ms, fb)
                _add_column(jac, 3, k, nb, c, xk * dfs / iy, fb)
                _add_column(jac, 5, k, nb, c, -yk * dfs / ix, fb)
            if jc[3, c] != 0.0:
                _add_column(jac, rw, k, nb, c, jc[3, c], fb)
            for r in range(nb):
                if jc[N_CAR + r, c] != 0.0:
                    _add_column(jac, off + r, k, nb, c, jc[N_CAR + r, c], fb)
    # the bars: F_bar,L = kb (d_L - d_R) = -F_bar,R, d_i = z - x_i theta + y_i phi - z_u,i
    for axle in range(2):
        kb = fb[FB_KBAR_F] if axle == 0 else fb[FB_KBAR_R]
        if kb == 0.0:
            continue
        left = 2 * axle
        right = left + 1
        for side in range(2):
            k = left + side
            sgn = 1.0 if side == 0 else -1.0
            xk = fb[FB_X_FL + k]
            yk = fb[FB_Y_FL + k]
            rw = WHEEL0 + 2 * k + 1
            for rows in range(4):
                # d F_bar,k / d y over the position columns (z, theta, phi, both wheels)
                if rows == 0:
                    row, scale = 1, -1.0 / ms
                elif rows == 1:
                    row, scale = 3, xk / iy
                elif rows == 2:
                    row, scale = 5, -yk / ix
                else:
                    row, scale = rw, 1.0 / cp4[k, C_MU]
                g = sgn * kb * scale
                jac[row, 2] -= g * (fb[FB_X_FL + left] - fb[FB_X_FL + right])
                jac[row, 4] += g * (fb[FB_Y_FL + left] - fb[FB_Y_FL + right])
                jac[row, WHEEL0 + 2 * left] -= g
                jac[row, WHEEL0 + 2 * right] += g


@numba.njit(cache=True, _nrt=False)
def fc_jacobian_dynamic(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Jacobian of :func:`fc_rhs_dynamic` from the corners' :func:`jacobian_dynamic`.

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (n,).
    args : tuple
        As for :func:`fc_rhs_dynamic`.
    f0 : ndarray
        ``fc_rhs_dynamic(t, y)`` (not read: each corner's own is evaluated).
    yscale : ndarray
        Typical magnitude of each state (the corners' finite-difference increments).
    jac : ndarray
        Shape (n, n), overwritten with ``d f_r / d y_c``.
    ytmp, ftmp : ndarray
        Scratch, shape (n,) (unused: the corners use ``scr``).
    """
    _full_jacobian(rhs_dynamic, jacobian_dynamic, t, y, args, f0, yscale, jac, ytmp, ftmp)


@numba.njit(cache=True, _nrt=False)
def fc_jacobian_map(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Jacobian of :func:`fc_rhs_map` from the corners' forward differences.

    Parameters
    ----------
    t, y, args, f0, yscale, jac, ytmp, ftmp
        As for :func:`fc_jacobian_dynamic`.
    """
    _full_jacobian(rhs_map, corner_jacobian_map, t, y, args, f0, yscale, jac, ytmp, ftmp)


@numba.njit(cache=True, _nrt=False)
def fc_jacobian_linear(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Jacobian of :func:`fc_rhs_linear` from the corners' forward differences.

    Parameters
    ----------
    t, y, args, f0, yscale, jac, ytmp, ftmp
        As for :func:`fc_jacobian_dynamic`.
    """
    _full_jacobian(rhs_linear, corner_jacobian_linear, t, y, args, f0, yscale, jac, ytmp,
                   ftmp)


# ------------------------------------------------------------------------------------
# Projection: each corner's own (clamps, event bits), shifted per corner
# ------------------------------------------------------------------------------------
@numba.njit(inline="always")
def _full_project(corner_project, y, args):
    (u4, fi, cp4, fb, vp4, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road4, vaux, aux4,
     fo, scr) = args
    n = y.shape[0]
    nb = (n - N_FULL_CAR) // 4
    nc = N_CAR + nb
    ycor = scr[0:nc]
    ev = 0
    for k in range(4):
        _corner_view(y, k, nb, fb, ycor)
        cargs = (u4[k], cp4[k], vp4[k], px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc,
                 road4[k], vaux, aux4[k])
        ev |= corner_project(ycor, cargs) << (CORNER_EVENT_SHIFT * k)
        off = N_FULL_CAR + nb * k
        for r in range(nb):
            y[off + r] = ycor[N_CAR + r]
    return ev


@numba.njit(cache=True, _nrt=False)
def fc_project_dynamic(y, args):
    """Each ``dynamic`` corner's :func:`project_dynamic` (valve pressures clamped).

    Parameters
    ----------
    y : ndarray
        State of :func:`fc_rhs_dynamic`, changed in place.
    args : tuple
        As for :func:`fc_rhs_dynamic`; the corners' outputs must be those at ``y``.

    Returns
    -------
    int
        Corner ``k``'s event bits shifted by ``CORNER_EVENT_SHIFT * k``.
    """
    return _full_project(project_dynamic, y, args)


@numba.njit(cache=True, _nrt=False)
def fc_project_reduced(y, args):
    """Each reduced corner's :func:`project_reduced` (event bits only).

    Parameters
    ----------
    y : ndarray
        State of :func:`fc_rhs_map` or :func:`fc_rhs_linear` (not changed).
    args : tuple
        As for :func:`fc_rhs_dynamic`.

    Returns
    -------
    int
        Corner ``k``'s event bits shifted by ``CORNER_EVENT_SHIFT * k``.
    """
    return _full_project(project_reduced, y, args)


# ------------------------------------------------------------------------------------
# Batch kernels: one control period for N full cars
# ------------------------------------------------------------------------------------
@numba.njit(inline="always")
def _advance_full_cars(rhs, project, jacobian, y, fenv, cenv, cp, fb, vpar, static, roads,
                       out, fout, ints, work, iwork):
    """Advance every full car by one control period (inputs held), as the quarter car's
    ``_advance_cars`` does (:mod:`ces_env.physics.system_kernel`); ``static`` is laid out
    by :func:`ces_env.physics.system_kernel.pack_static` with the full car's state
    scales.  Returns the number of cars that failed."""
    n = y.shape[1]
    nb = (n - N_FULL_CAR) // 4
    num, yscale, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc = unpack_static(static, n)
    dt, h_max, atol, rtol, jac_age = integration_settings(num)
    dydt = np.zeros(n)
    vaux = np.zeros(16)
    scr = np.zeros(scratch_size(N_CAR + nb))
    stats = np.zeros(6, dtype=np.int64)
    n_failed = 0
    for j in range(y.shape[0]):
        if ints[j, I_SKIP] != 0:
            continue
        fi = fenv[j]
        args = (cenv[j], fi, cp[j], fb[j], vpar[j], px, ptab, mx, mtab, si, sf, mi, mq, mdp,
                lc, roads[j], vaux, out[j], fout[j], scr)
        for k in range(6):
            stats[k] = 0
        yj = y[j]
        st, tf = ros2_advance_ws(rhs, project, jacobian, fi[FI_T], yj, dt, h_max, args, yscale,
                                 atol, rtol, jac_age, stats, work[j], iwork[j])
        ints[j, I_STATUS] = st
        fi[FI_TFAIL] = tf
        if st == 0:
            fi[FI_T] = fi[FI_T] + dt
            rhs(fi[FI_T], yj, args, dydt)
            stats[3] |= project(yj, args)
        else:
            n_failed += 1
            rhs(tf, yj, args, dydt)  # the outputs at the last finite state
        ints[j, I_EVENTS] = stats[3]
        ints[j, I_ACCEPTED] += stats[0]
        ints[j, I_REJECTED] += stats[1]
        ints[j, I_JACOBIANS] += stats[2]
        ints[j, I_FACTORIZATIONS] += stats[5]
    return n_failed


@numba.njit(cache=True)
def fc_step_dynamic(y, fenv, cenv, cp, fb, vpar, static, roads, out, fout, ints, work, iwork):
    """One control period of N full cars with ``dynamic`` corners, inputs held.

    Parameters
    ----------
    y : ndarray
        States, shape (N, 14 + 4 nb), advanced in place.
    fenv : ndarray
        Full-car floats, shape (N, N_FI) (:data:`~ces_env.physics.layout.FULL_INPUTS`:
        body loads, time); the time is advanced.
    cenv : ndarray
        The corners' :data:`~ces_env.physics.layout.INPUTS` rows, shape (N, 4, N_F).
    cp : ndarray
        The corners' :data:`~ces_env.physics.layout.CAR` rows, shape (N, 4, N_CP).
    fb : ndarray
        Body parameters, shape (N, N_FB) (:data:`~ces_env.physics.layout.FULL_BODY`).
    vpar : ndarray
        The corners' valve parameters, shape (N, 4, N_PARAMS).
    static : ndarray
        :func:`ces_env.physics.system_kernel.pack_static` of the full car's state scales.
    roads : ndarray
        The corners' road heights [m], shape (N, 4, L).
    out : ndarray
        The corners' outputs, shape (N, 4, N_OUT), written at the end of the period.
    fout : ndarray
        Body outputs, shape (N, N_FO), written at the end of the period.
    ints : ndarray of int64
        Per-car integers, shape (N, N_I) (:data:`~ces_env.physics.layout.INTS`; the
        event bits per corner as :data:`CORNER_EVENT_SHIFT` says).
    work, iwork : ndarray
        Per-car integrator workspaces (:func:`ces_env.physics.integrator.ros2_workspace`).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_full_cars(fc_rhs_dynamic, fc_project_dynamic, fc_jacobian_dynamic, y, fenv,
                              cenv, cp, fb, vpar, static, roads, out, fout, ints, work, iwork)


@numba.njit(cache=True)
def fc_step_map(y, fenv, cenv, cp, fb, vpar, static, roads, out, fout, ints, work, iwork):
    """One control period of N full cars with ``map`` corners (see :func:`fc_step_dynamic`).

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, static, roads, out, fout, ints, work, iwork : ndarray
        As for :func:`fc_step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_full_cars(fc_rhs_map, fc_project_reduced, fc_jacobian_map, y, fenv, cenv,
                              cp, fb, vpar, static, roads, out, fout, ints, work, iwork)


@numba.njit(cache=True)
def fc_step_linear(y, fenv, cenv, cp, fb, vpar, static, roads, out, fout, ints, work, iwork):
    """One control period of N full cars with ``linear`` corners (see :func:`fc_step_dynamic`).

    Parameters
    ----------
    y, fenv, cenv, cp, fb, vpar, static, roads, out, fout, ints, work, iwork : ndarray
        As for :func:`fc_step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _advance_full_cars(fc_rhs_linear, fc_project_reduced, fc_jacobian_linear, y, fenv,
                              cenv, cp, fb, vpar, static, roads, out, fout, ints, work, iwork)
