"""The compiled CES valve: its right-hand side, analytic Jacobian and flow-bench run.

:func:`valve_core` is the valve ODE of docs/model.md §2 (8 states, written at an offset so
that the damper and the quarter car embed it); :func:`valve_core_jacobian` is its analytic
Jacobian, with the slope helpers (:func:`interval_slope`, :func:`signed_sqrt_slope`,
:func:`stop_force_slopes`, :func:`laminar_turbulent_slope`).  **The Jacobian is kept in
step with** :func:`valve_core` **by hand**: every change to a term of the right-hand side
needs the same change to its derivative here; ``tests/test_valve.py``
(``test_analytic_jacobian_matches_central_differences``) checks it against central
finite differences over the valve's regimes.  :func:`valve_rhs`, :func:`valve_jacobian`,
:func:`valve_project` and :func:`valve_run` are the flow-bench kernels of
:class:`ces_env.physics.valve.ValveModel`; :func:`interp1`, :func:`interval`,
:func:`signed_sqrt`, :func:`laminar_turbulent`, :func:`signed_power` and
:func:`stop_force` are the small compiled helpers the damper and the system use too.
Everything here is ``@numba.njit(cache=True)``.  May import numba, numpy,
:mod:`ces_env.physics.integrator`, :mod:`ces_env.physics.layout` (the packed parameter
indices) and the state layout of :mod:`ces_env.physics.valve.parameters`; no dataclass,
no validation.

Why it is over 700 lines: the valve's compiled right-hand side and its hand-written
analytic Jacobian are kept in one file on purpose, so that an edit of one sits beside
the other; about 510 lines are code and the rest the documentation of every packed
argument.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ces_env.physics.integrator import (
    WS_HEADER,
    WS_JAC_AGE,
    ros2_advance_ws,
    ros3_advance_ws,
)
from ces_env.physics.layout import (
    B_ICMD,
    B_POUT,
    B_QIN,
    P_AI,
    P_AO,
    P_APC,
    P_BETA,
    P_BLEED_B,
    P_BLEED_K,
    P_CC_MAIN,
    P_CC_PIL,
    P_COIL_KP,
    P_COIL_L,
    P_COIL_R,
    P_DELTA_C,
    P_DI,
    P_DO,
    P_DPREF,
    P_DPT,
    P_DRIVER,
    P_FEED_K,
    P_FRICTION,
    P_KC,
    P_MAIN_C,
    P_MAIN_FC,
    P_MAIN_K,
    P_MAIN_M,
    P_MAIN_PRE,
    P_MAIN_XMAX,
    P_PIL_ADISP,
    P_PIL_C,
    P_PIL_FC,
    P_PIL_K,
    P_PIL_M,
    P_PIL_PRE,
    P_PIL_XMAX,
    P_PILOT_ONLY,
    P_PSAT,
    P_PTAB_POS,
    P_RHO,
    P_SOL_GAIN,
    P_SOL_GRAD,
    P_TAU_I,
    P_VIN,
    P_VPC,
    P_VSMOOTH,
    P_VSTRIBECK,
    P_VSUP,
    P_VTOR,
    P_XCRIT,
    P_XI0,
)
from ces_env.physics.valve.parameters import (
    A_AEFF,
    A_FFLOW,
    A_FPP,
    A_FSOL,
    A_NPIL,
    A_QBLEED,
    A_QFEED,
    A_QIN,
    A_QOUT,
    A_QPIL,
    A_QTOTAL,
    EVENT_CAVITATION,
    N_AUX,
    N_STATES,
    S_I,
    S_PIN,
    S_PPC,
    S_PTOR,
    S_VM,
    S_VP,
    S_XM,
    S_XP,
)


@numba.njit(cache=True)
def interp1(x, grid, values):
    """Linear interpolation on an increasing grid, constant beyond its ends.

    Parameters
    ----------
    x : float
        Where to interpolate.
    grid : ndarray
        Strictly increasing abscissae, shape (n,), n >= 2.
    values : ndarray
        Ordinates at ``grid``, shape (n,).

    Returns
    -------
    float
        The interpolated value (``values[0]`` or ``values[-1]`` beyond the ends).
    """
    lo, w = interval(x, grid)
    return values[lo] + w * (values[lo + 1] - values[lo])


@numba.njit(cache=True)
def interval(x, grid):
    """Index ``lo`` and weight ``w`` of ``x`` on an increasing grid (constant beyond ends).

    ``values[lo] + w * (values[lo + 1] - values[lo])`` equals :func:`interp1`; one search
    serves every column of a table (the pilot and main tables have 3 and 4 columns over the
    same lift).  Bisection: 6 probes on the 61-point default pilot grid, a few ns.

    Parameters
    ----------
    x : float
        Where to look up.
    grid : ndarray
        Strictly increasing abscissae, shape (n,), n >= 2.

    Returns
    -------
    lo : int
        Left node of the interval, in ``[0, n - 2]``.
    w : float
        Weight in [0, 1] (0 below the grid, 1 above it).
    """
    n = grid.shape[0]
    if x <= grid[0]:
        return 0, 0.0
    if x >= grid[n - 1]:
        return n - 2, 1.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if grid[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo, (x - grid[lo]) / (grid[hi] - grid[lo])


@numba.njit(cache=True)
def signed_sqrt(dp, dp_t):
    """``sign(dp) sqrt(|dp|)``, turned linear below ``dp_t`` (smooth, odd) [Pa^0.5].

    Computed as ``dp / (dp^2 + dp_t^2)^(1/4)``: the orifice law of docs/model.md §2.1 with
    the laminar regularisation ``Numerics.pressure_regularisation_pa``.

    Parameters
    ----------
    dp : float
        Pressure drop [Pa].
    dp_t : float
        Transition pressure drop [Pa], positive.

    Returns
    -------
    float
        [Pa^0.5].
    """
    return dp / math.sqrt(math.sqrt(dp * dp + dp_t * dp_t))


@numba.njit(cache=True)
def laminar_turbulent(dp, b):
    """``sign(dp) sqrt(|dp|) tanh(b sqrt(|dp|))`` [Pa^0.5]: the flow-number orifice law.

    Times ``Cq_max A sqrt(2 / rho)`` it is ``Q = Cq_max tanh(2 lambda / lambda_crit) A
    sqrt(2 |dp| / rho)`` with ``lambda = (d / nu) sqrt(2 |dp| / rho)`` (docs/model.md §2.1
    [std]) when ``b = 2 d sqrt(2 / rho) / (nu lambda_crit)``: laminar (``b dp``) at small
    drops, the turbulent ``sqrt(dp)`` at large ones; smooth and odd, no regularisation.

    Parameters
    ----------
    dp : float
        Pressure drop [Pa].
    b : float
        Laminar coefficient ``2 d sqrt(2 / rho) / (nu lambda_crit)`` [Pa^-0.5], >= 0.

    Returns
    -------
    float
        [Pa^0.5].
    """
    u = math.sqrt(abs(dp))
    return math.copysign(u * math.tanh(b * u), dp)


@numba.njit(cache=True)
def laminar_turbulent_slope(dp, b):
    """d/d(dp) of :func:`laminar_turbulent`: ``(tanh(b u) / u + b sech^2(b u)) / 2``.

    With ``u = sqrt(|dp|)``; its limit ``b`` where ``b u < 1e-6``.

    Parameters
    ----------
    dp : float
        Pressure drop [Pa].
    b : float
        Laminar coefficient of :func:`laminar_turbulent` [Pa^-0.5].

    Returns
    -------
    float
        [Pa^-0.5].
    """
    u = math.sqrt(abs(dp))
    if b * u < 1.0e-6:
        return b
    th = math.tanh(b * u)
    return 0.5 * (th / u + b * (1.0 - th * th))


@numba.njit(cache=True)
def signed_power(r, n, r_t):
    """``sign(r) |r|^n``, turned linear below ``r_t`` (smooth, odd).

    Computed as ``r (r^2 + r_t^2)^((n - 1) / 2)``: the pilot flow law ``(dp / dp_ref)^n``
    of paper eq. 3 with the laminar regularisation.

    Parameters
    ----------
    r : float
        Argument (the pilot pressure drop over ``dp_ref``) [-].
    n : float
        Exponent [-], in [0.5, 1] for the pilot tables.
    r_t : float
        Transition value [-], positive.

    Returns
    -------
    float
        [-].
    """
    return r * (r * r + r_t * r_t) ** (0.5 * (n - 1.0))


@numba.njit(cache=True)
def soft_clip(x, a, w):
    """Smooth clip of ``x`` to ``[-a, a]`` and its slope (docs/model.md §2.5 [numerical]).

    ``x - w sp((x - a)/w) + w sp((-a - x)/w)`` with the softplus
    ``sp(z) = log(1 + e^z)``: infinitely differentiable, within ``w log 2`` of the hard
    clip everywhere (exactly at ``x = +-a``) and within ``w e^{-(a - |x|)/w}`` of ``x``
    inside, so a stiff integrator's Jacobian stays continuous.

    Parameters
    ----------
    x : float
        Value to clip.
    a : float
        Clip level, > 0.
    w : float
        Width of the rounded corners, > 0 (same unit as ``x``).

    Returns
    -------
    tuple of float
        The clipped value and its derivative with respect to ``x`` (in [0, 1]).
    """
    zu = (x - a) / w
    zl = (-a - x) / w
    sp_u = max(zu, 0.0) + math.log1p(math.exp(-abs(zu)))
    sp_l = max(zl, 0.0) + math.log1p(math.exp(-abs(zl)))
    # logistic sigmoids, evaluated without overflow
    sg_u = 1.0 / (1.0 + math.exp(-zu)) if zu >= 0.0 else math.exp(zu) / (1.0 + math.exp(zu))
    sg_l = 1.0 / (1.0 + math.exp(-zl)) if zl >= 0.0 else math.exp(zl) / (1.0 + math.exp(zl))
    return x - w * sp_u + w * sp_l, 1.0 - sg_u - sg_l


@numba.njit(cache=True)
def coil_current_rate(i, i_cmd, p):
    """Current rate of the solenoid driver and its slope ``d(di/dt)/di`` (§2.5).

    ``first_order`` (``p[P_DRIVER] == 0``): ``(i_cmd - i) / tau``.  ``voltage_limited``:
    the loop asks ``V* = R i_cmd + K_p (i_cmd - i)`` (P with resistive feedforward), the
    full bridge applies ``V = soft_clip(V*, V_s)`` and the coil obeys
    ``L di/dt = V - R i``.

    Parameters
    ----------
    i, i_cmd : float
        Delivered and commanded current [A].
    p : ndarray
        Valve parameters (``P_*``).

    Returns
    -------
    tuple of float
        ``di/dt`` [A/s] and its derivative with respect to ``i`` [1/s].
    """
    if p[P_DRIVER] == 0.0:
        return (i_cmd - i) / p[P_TAU_I], -1.0 / p[P_TAU_I]
    r = p[P_COIL_R]
    v, dv = soft_clip(r * i_cmd + p[P_COIL_KP] * (i_cmd - i), p[P_VSUP], p[P_VSMOOTH])
    inv_l = 1.0 / p[P_COIL_L]
    return (v - r * i) * inv_l, -(p[P_COIL_KP] * dv + r) * inv_l


@numba.njit(cache=True)
def stop_force(x, v, x_max, k_c, c_c, delta):
    """Force of the seat (x < 0) and stroke end (x > x_max) contacts, + = opening [N].

    A one-sided penalty contact (docs/model.md §2.5): ``k_c pen`` plus damping ``c_c v``
    ramped in over the first ``delta`` of penetration, never pulling.

    Parameters
    ----------
    x : float
        Poppet lift [m].
    v : float
        Poppet velocity [m/s].
    x_max : float
        Stroke end [m].
    k_c : float
        Contact stiffness [N/m].
    c_c : float
        Contact damping [N s/m].
    delta : float
        Penetration over which the damping ramps in [m], positive.

    Returns
    -------
    float
        Contact force [N], 0 between the seat and the stroke end.
    """
    f = 0.0
    if x < 0.0:
        pen = -x
        fc = k_c * pen - c_c * v * min(pen / delta, 1.0)
        f += max(fc, 0.0)
    elif x > x_max:
        pen = x - x_max
        fc = k_c * pen + c_c * v * min(pen / delta, 1.0)
        f -= max(fc, 0.0)
    return f


@numba.njit(cache=True, _nrt=False)
def pilot_table_rows(pos):
    """First row and weight of a position in the stacked pilot tables (docs/model.md §15.3).

    Parameters
    ----------
    pos : float
        ``P_PTAB_POS``: ``k + w`` between table k and k + 1 of the stack (three rows per
        table), >= 0 and at most the last table (written by
        :mod:`ces_env.physics.thermal`); 0 reads the first table.

    Returns
    -------
    r0 : int
        Row of table k's ``q_ref`` (``3 k``).
    w : float
        Weight of table k + 1 [-], in [0, 1); 0: table k alone (no k + 1 is read).
    """
    if pos <= 0.0:
        return 0, 0.0
    k = int(pos)
    return 3 * k, pos - k


@numba.njit(cache=True, _nrt=False)
def pilot_table_value(ptab, r, jp, wp, wt):
    """Row ``r`` of the pilot table at stroke cell ``jp``, ``wp``, blended towards the
    next stacked table (row ``r + 3``) by ``wt`` [the row's unit].

    Parameters
    ----------
    ptab : ndarray
        Stacked pilot tables, shape (3 K, n).
    r : int
        Row of the first table (``3 k + 0, 1, 2`` for ``q_ref``, ``n``, ``A*``).
    jp : int
        Stroke cell.
    wp : float
        Position inside the cell [-].
    wt : float
        Weight of the next table [-]; exactly 0 gives table k's value bit for bit.

    Returns
    -------
    float
        The interpolated value.
    """
    v = ptab[r, jp] + wp * (ptab[r, jp + 1] - ptab[r, jp])
    if wt != 0.0:
        v1 = ptab[r + 3, jp] + wp * (ptab[r + 3, jp + 1] - ptab[r + 3, jp])
        v = v + wt * (v1 - v)
    return v


@numba.njit(cache=True, _nrt=False)
def pilot_table_step(ptab, r, jp, wt):
    """Change of row ``r`` across stroke cell ``jp``, blended like
    :func:`pilot_table_value` (the slope's numerator) [the row's unit].

    Parameters
    ----------
    ptab : ndarray
        Stacked pilot tables, shape (3 K, n).
    r : int
        Row of the first table.
    jp : int
        Stroke cell.
    wt : float
        Weight of the next table [-].

    Returns
    -------
    float
        ``ptab[r, jp + 1] - ptab[r, jp]`` blended towards row ``r + 3``.
    """
    d = ptab[r, jp + 1] - ptab[r, jp]
    if wt != 0.0:
        d = d + wt * ((ptab[r + 3, jp + 1] - ptab[r + 3, jp]) - d)
    return d


# ``_nrt=False`` on the hot functions below (valve_core, valve_core_jacobian and the
# valve_rhs / valve_jacobian / valve_project wrappers): they never allocate, and without
# numba's runtime they skip the reference counting of their array arguments (an atomic
# increment and decrement per array and call, which numba's pruning pass does not remove
# in a function with this many branches).  That alone cut the right-hand side from about
# 280 to 85 ns on the project's 2-core machine.  Adding an allocation here fails to
# compile rather than misbehave.
@numba.njit(cache=True, _nrt=False)
def valve_core(y, off, i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf, dydt, aux):
    """Valve derivatives for the 8 states at ``y[off:off+8]``, written to ``dydt``.

    Equations (docs/model.md §2; paper eqs. 1-6):

    * solenoid driver: ``di/dt = (i_cmd - i) / tau``, or with the voltage-limited
      driver ``L di/dt = clip(R i_cmd + K_p (i_cmd - i), +-V_s) - R i`` (§2.5,
      :func:`coil_current_rate`);
    * pilot poppet: ``m_p x_p'' = (p_pc - p_out) A*(x_p) - F_sol(i, x_p)
      - (F_pre + k_sh x_p) - c_p v_p - F_c tanh(v_p/v_s) + F_stops`` (§2.2-2.3, eq. 6);
    * main poppet: ``m_m x_m'' = (p_in - p_out) A_i + (p_tor - p_out)(A_o - A_i)
      - (p_pc - p_out) A_pc - sum kf_k A_k dp_k - (F_pre + k_m x_m) - c_m v_m
      - F_c tanh(v_m/v_s) + F_stops`` (§2.1, 2.3);
    * orifices: ``Q_k = Cq_inf,k(x) tanh(2x_k/x_crit) pi d_k x_k sqrt(2 dp_k / rho)``
      (eqs. 1-2) with ``x_o = x`` and ``x_i = x + x_i0`` (the inner edge's stand-off,
      ``MainStage.inner_edge_offset_m``), ``Q_pilot = q_ref(x) (dp/dp_ref)^n(x)`` (eq. 3
      with ``Kq = q_ref / dp_ref^n``), the feed as a sharp-edged orifice and the bleed
      with the flow-number blend ``Cq_max tanh(2 lambda / lambda_crit)`` (§2.1 [std]);
    * the pilot preload is net of the armature return spring (``F_pre = F_shim,0 -
      F_return``, negative at the soft end: a normally-open pilot);
    * volumes: ``dp/dt = beta/V (sum Q_in - sum Q_out - dV/dt)`` with V following the
      poppets (§2.5); pressures are clamped at saturation by :func:`valve_project`.

    Parameters
    ----------
    y : ndarray
        State vector of the embedding model; the valve's 8 states
        (:data:`~ces_env.physics.valve.parameters.STATE_NAMES`) start at ``off``.
    off : int
        Index of the valve's first state in ``y`` and ``dydt`` (0 on the flow bench).
    i_cmd : float
        Current command [A].
    q_in : float
        Inflow into the inlet volume [m^3/s] (into the pilot chamber with
        ``pilot_only``).
    p_out : float
        Outlet pressure [Pa abs].
    p : ndarray
        Valve parameters, packed by :data:`ces_env.physics.layout.VALVE` (``P_*``).
    px, ptab : ndarray
        Pilot table: stroke grid [m], shape (n,), and the rows ``q_ref``, ``n``, ``A*``,
        shape (3, n) (:meth:`ces_env.physics.tables.LiftTable.matrix`).
    mx, mtab : ndarray
        Main-stage table: lift grid [m], shape (m,), and the rows ``Cq_inf`` inner and
        outer, ``kf`` inner and outer, shape (4, m).
    si, sf : ndarray
        Solenoid force curve: current grid [A] and force [N], same shape.
    dydt : ndarray
        Written at ``dydt[off:off+8]``; its other entries are untouched.
    aux : ndarray
        Diagnostics, shape (N_AUX,), written in the order of
        :data:`~ces_env.physics.valve.parameters.AUX_NAMES`.
    """
    i = y[off + S_I]
    xp = y[off + S_XP]
    vp = y[off + S_VP]
    xm = y[off + S_XM]
    vm = y[off + S_VM]
    p_in = y[off + S_PIN]
    p_tor = y[off + S_PTOR]
    p_pc = y[off + S_PPC]
    rho = p[P_RHO]
    dpt = p[P_DPT]
    k2r = math.sqrt(2.0 / rho)

    # --- solenoid
    if p[P_DRIVER] == 0.0:
        dydt[off + S_I] = (i_cmd - i) / p[P_TAU_I]
    else:
        dydt[off + S_I] = coil_current_rate(i, i_cmd, p)[0]
    xp_pos = min(max(xp, 0.0), p[P_PIL_XMAX])
    f_sol = p[P_SOL_GAIN] * interp1(i, si, sf) + p[P_SOL_GRAD] * xp_pos

    # --- pilot stage (tables over stroke; stacked over temperature: docs/model.md §15.3)
    jp, wp = interval(xp_pos, px)
    r0, wt = pilot_table_rows(p[P_PTAB_POS])
    q_ref = pilot_table_value(ptab, r0, jp, wp, wt)
    n_pil = pilot_table_value(ptab, r0 + 1, jp, wp, wt)
    a_eff = pilot_table_value(ptab, r0 + 2, jp, wp, wt)
    dp_pil = p_pc - p_out
    q_pilot = q_ref * signed_power(dp_pil / p[P_DPREF], n_pil, dpt / p[P_DPREF])
    f_press_pilot = dp_pil * a_eff
    f_shim = p[P_PIL_PRE] + p[P_PIL_K] * xp
    f_fric_p = p[P_FRICTION] * p[P_PIL_FC] * math.tanh(vp / p[P_VSTRIBECK])
    f_stop_p = stop_force(xp, vp, p[P_PIL_XMAX], p[P_KC], p[P_CC_PIL], p[P_DELTA_C])
    acc_p = (f_press_pilot - f_sol - f_shim - p[P_PIL_C] * vp - f_fric_p + f_stop_p) / p[P_PIL_M]
    dydt[off + S_XP] = vp
    dydt[off + S_VP] = acc_p

    if p[P_PILOT_ONLY] != 0.0:
        # pilot-stage bench (paper §5.1): the inflow enters the pilot chamber directly,
        # the main poppet is blocked on its seat and p_in, p_tor just follow p_pc.
        q_inner = 0.0
        q_outer = 0.0
        q_bleed = 0.0
        q_feed = q_in
        f_flow = 0.0
        dp_pc = p[P_BETA] / p[P_VPC] * (q_in - q_pilot - p[P_PIL_ADISP] * vp)
        dydt[off + S_XM] = 0.0
        dydt[off + S_VM] = 0.0
        dydt[off + S_PIN] = dp_pc + (p_pc - p_in) * 1.0e4
        dydt[off + S_PTOR] = dp_pc + (p_pc - p_tor) * 1.0e4
        dydt[off + S_PPC] = dp_pc
    else:
        # --- main stage
        xm_pos = min(max(xm, 0.0), p[P_MAIN_XMAX])
        xi = xm_pos + p[P_XI0]  # the inner edge stands off its land by x_i0
        blend_i = math.tanh(2.0 * xi / p[P_XCRIT])
        blend_o = math.tanh(2.0 * xm_pos / p[P_XCRIT])
        jm, wm = interval(xm_pos, mx)
        cq_i = (mtab[0, jm] + wm * (mtab[0, jm + 1] - mtab[0, jm])) * blend_i
        cq_o = (mtab[1, jm] + wm * (mtab[1, jm + 1] - mtab[1, jm])) * blend_o
        kf_i = mtab[2, jm] + wm * (mtab[2, jm + 1] - mtab[2, jm])
        kf_o = mtab[3, jm] + wm * (mtab[3, jm + 1] - mtab[3, jm])
        area_i = math.pi * p[P_DI] * xi
        area_o = math.pi * p[P_DO] * xm_pos
        dp_i = p_in - p_tor
        dp_o = p_tor - p_out
        q_inner = cq_i * area_i * k2r * signed_sqrt(dp_i, dpt)
        q_outer = cq_o * area_o * k2r * signed_sqrt(dp_o, dpt)
        q_feed = p[P_FEED_K] * signed_sqrt(p_in - p_pc, dpt)
        q_bleed = p[P_BLEED_K] * laminar_turbulent(p_in - p_out, p[P_BLEED_B])
        f_flow = kf_i * area_i * dp_i + kf_o * area_o * dp_o
        a_i = p[P_AI]
        a_o = p[P_AO]
        a_pc = p[P_APC]
        f_press_main = ((p_in - p_out) * a_i + (p_tor - p_out) * (a_o - a_i)
                        - (p_pc - p_out) * a_pc)
        f_spring_m = p[P_MAIN_PRE] + p[P_MAIN_K] * xm
        f_fric_m = p[P_FRICTION] * p[P_MAIN_FC] * math.tanh(vm / p[P_VSTRIBECK])
        f_stop_m = stop_force(xm, vm, p[P_MAIN_XMAX], p[P_KC], p[P_CC_MAIN], p[P_DELTA_C])
        f_net_m = f_press_main - f_flow - f_spring_m - p[P_MAIN_C] * vm - f_fric_m + f_stop_m
        acc_m = f_net_m / p[P_MAIN_M]
        dydt[off + S_XM] = vm
        dydt[off + S_VM] = acc_m

        # --- pressure build-up in the three control volumes
        v_in = p[P_VIN] + a_i * xm
        v_tor = p[P_VTOR] + (a_o - a_i) * xm
        v_pc = p[P_VPC] - a_pc * xm + p[P_PIL_ADISP] * xp
        dydt[off + S_PIN] = p[P_BETA] / v_in * (q_in - q_inner - q_feed - q_bleed - a_i * vm)
        dydt[off + S_PTOR] = p[P_BETA] / v_tor * (q_inner - q_outer - (a_o - a_i) * vm)
        dydt[off + S_PPC] = p[P_BETA] / v_pc * (q_feed - q_pilot + a_pc * vm
                                                - p[P_PIL_ADISP] * vp)

    aux[A_QIN] = q_inner
    aux[A_QOUT] = q_outer
    aux[A_QFEED] = q_feed
    aux[A_QPIL] = q_pilot
    aux[A_QBLEED] = q_bleed
    aux[A_QTOTAL] = q_outer + q_pilot + q_bleed
    aux[A_FSOL] = f_sol
    aux[A_FPP] = f_press_pilot
    aux[A_FFLOW] = f_flow
    aux[A_NPIL] = n_pil
    aux[A_AEFF] = a_eff


@numba.njit(cache=True)
def interval_slope(x, grid):
    """:func:`interval` plus ``1 / (grid[lo + 1] - grid[lo])`` inside the grid, 0 beyond.

    The derivative of the interpolated column is ``(values[lo + 1] - values[lo]) * inv``
    (zero beyond the ends, where the interpolation is constant).

    Parameters
    ----------
    x : float
        Where to look up.
    grid : ndarray
        Strictly increasing abscissae, shape (n,), n >= 2.

    Returns
    -------
    lo : int
        Left node of the interval.
    w : float
        Weight in [0, 1].
    inv : float
        Inverse width of the interval, 0 at and beyond the ends.
    """
    n = grid.shape[0]
    if x <= grid[0]:
        return 0, 0.0, 0.0
    if x >= grid[n - 1]:
        return n - 2, 1.0, 0.0
    lo, w = interval(x, grid)
    return lo, w, 1.0 / (grid[lo + 1] - grid[lo])


@numba.njit(cache=True)
def signed_sqrt_slope(dp, dp_t):
    """d/d(dp) of :func:`signed_sqrt`: ``(dp^2/2 + dp_t^2) / (dp^2 + dp_t^2)^(5/4)``.

    Parameters
    ----------
    dp : float
        Pressure drop [Pa].
    dp_t : float
        Transition pressure drop [Pa], positive.

    Returns
    -------
    float
        [Pa^-0.5].
    """
    s = dp * dp + dp_t * dp_t
    return (0.5 * dp * dp + dp_t * dp_t) / (s * math.sqrt(math.sqrt(s)))


@numba.njit(cache=True)
def stop_force_slopes(x, v, x_max, k_c, c_c, delta):
    """Partial derivatives (d/dx, d/dv) of :func:`stop_force`.

    Parameters
    ----------
    x, v, x_max, k_c, c_c, delta : float
        As for :func:`stop_force`: lift [m], velocity [m/s], stroke end [m], contact
        stiffness [N/m], damping [N s/m] and damping ramp depth [m].

    Returns
    -------
    dfdx : float
        [N/m], 0 out of contact (and where the contact force is clipped at zero).
    dfdv : float
        [N s/m], likewise.
    """
    if x < 0.0:
        pen = -x
        m = min(pen / delta, 1.0)
        if k_c * pen - c_c * v * m > 0.0:
            dm = 1.0 / delta if pen < delta else 0.0
            return -k_c + c_c * v * dm, -c_c * m
    elif x > x_max:
        pen = x - x_max
        m = min(pen / delta, 1.0)
        if k_c * pen + c_c * v * m > 0.0:
            dm = 1.0 / delta if pen < delta else 0.0
            return -(k_c + c_c * v * dm), -c_c * m
    return 0.0, 0.0


@numba.njit(cache=True, _nrt=False)
def valve_core_jacobian(y, off, i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf, jac):
    """Analytic Jacobian of :func:`valve_core`: ``jac[off + r, off + c] = d f_r / d y_c``.

    Same arguments as :func:`valve_core` (without ``dydt`` and ``aux``); writes the 8 x 8
    block of the valve's states (zeroing it first) and touches nothing else, so that a
    model with more states (damper, car) fills its other entries itself.  Derived term by
    term from the equations of :func:`valve_core`; clamped lifts, tables beyond their
    ends and contacts out of touch contribute zero slope, and at a kink (a table node, a
    seat) the slope of the side the state is on is used.  Tested against central finite
    differences.  Costs about 1.5 right-hand sides instead of the 8 of forward
    differences.

    Parameters
    ----------
    y, off, i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf
        As for :func:`valve_core`.
    jac : ndarray
        Square Jacobian of the embedding model; ``jac[off:off+8, off:off+8]`` is written.
    """
    for r in range(N_STATES):
        for c in range(N_STATES):
            jac[off + r, off + c] = 0.0
    i = y[off + S_I]
    xp = y[off + S_XP]
    vp = y[off + S_VP]
    xm = y[off + S_XM]
    vm = y[off + S_VM]
    p_in = y[off + S_PIN]
    p_tor = y[off + S_PTOR]
    p_pc = y[off + S_PPC]
    rho = p[P_RHO]
    dpt = p[P_DPT]
    beta = p[P_BETA]
    k2r = math.sqrt(2.0 / rho)
    ri = off + S_I
    rxp = off + S_XP
    rvp = off + S_VP
    rxm = off + S_XM
    rvm = off + S_VM
    rpin = off + S_PIN
    rptor = off + S_PTOR
    rppc = off + S_PPC

    # --- solenoid
    if p[P_DRIVER] == 0.0:
        jac[ri, ri] = -1.0 / p[P_TAU_I]
    else:
        jac[ri, ri] = coil_current_rate(i, i_cmd, p)[1]
    x_max_p = p[P_PIL_XMAX]
    xp_pos = min(max(xp, 0.0), x_max_p)
    dpos_p = 1.0 if 0.0 < xp < x_max_p else 0.0
    js, ws, inv_s = interval_slope(i, si)
    dfsol_di = p[P_SOL_GAIN] * (sf[js + 1] - sf[js]) * inv_s
    dfsol_dxp = p[P_SOL_GRAD] * dpos_p

    # --- pilot stage
    jp, wp, inv_p = interval_slope(xp_pos, px)
    r0, wt = pilot_table_rows(p[P_PTAB_POS])
    q_ref = pilot_table_value(ptab, r0, jp, wp, wt)
    n_pil = pilot_table_value(ptab, r0 + 1, jp, wp, wt)
    a_eff = pilot_table_value(ptab, r0 + 2, jp, wp, wt)
    dq_ref = pilot_table_step(ptab, r0, jp, wt) * inv_p * dpos_p
    dn_pil = pilot_table_step(ptab, r0 + 1, jp, wt) * inv_p * dpos_p
    da_eff = pilot_table_step(ptab, r0 + 2, jp, wt) * inv_p * dpos_p
    dp_pil = p_pc - p_out
    dpref = p[P_DPREF]
    r = dp_pil / dpref
    rt = dpt / dpref
    s2 = r * r + rt * rt
    e = 0.5 * (n_pil - 1.0)
    s2e = s2 ** e
    sp = r * s2e
    dsp_dr = s2e / s2 * (s2 + 2.0 * e * r * r)
    dsp_dn = sp * 0.5 * math.log(s2)
    dqpil_dppc = q_ref * dsp_dr / dpref
    dqpil_dxp = dq_ref * sp + q_ref * dsp_dn * dn_pil
    q_pilot = q_ref * sp
    th = math.tanh(vp / p[P_VSTRIBECK])
    dfric_p = p[P_FRICTION] * p[P_PIL_FC] * (1.0 - th * th) / p[P_VSTRIBECK]
    dstop_px, dstop_pv = stop_force_slopes(xp, vp, x_max_p, p[P_KC], p[P_CC_PIL], p[P_DELTA_C])
    inv_mp = 1.0 / p[P_PIL_M]
    jac[rxp, rvp] = 1.0
    jac[rvp, ri] = -dfsol_di * inv_mp
    jac[rvp, rxp] = (dp_pil * da_eff - dfsol_dxp - p[P_PIL_K] + dstop_px) * inv_mp
    jac[rvp, rvp] = (-p[P_PIL_C] - dfric_p + dstop_pv) * inv_mp
    jac[rvp, rppc] = a_eff * inv_mp
    a_disp = p[P_PIL_ADISP]

    if p[P_PILOT_ONLY] != 0.0:
        g = beta / p[P_VPC]
        for (row, extra_col) in ((rppc, -1), (rpin, rpin), (rptor, rptor)):
            jac[row, rxp] = -g * dqpil_dxp
            jac[row, rvp] = -g * a_disp
            jac[row, rppc] = -g * dqpil_dppc
            if extra_col >= 0:
                jac[row, rppc] += 1.0e4
                jac[row, extra_col] -= 1.0e4
        return

    # --- main stage
    x_max_m = p[P_MAIN_XMAX]
    xm_pos = min(max(xm, 0.0), x_max_m)
    dpos_m = 1.0 if 0.0 < xm < x_max_m else 0.0
    x_crit = p[P_XCRIT]
    xi = xm_pos + p[P_XI0]
    blend_i = math.tanh(2.0 * xi / x_crit)
    dblend_i = (1.0 - blend_i * blend_i) * 2.0 / x_crit * dpos_m
    blend_o = math.tanh(2.0 * xm_pos / x_crit)
    dblend_o = (1.0 - blend_o * blend_o) * 2.0 / x_crit * dpos_m
    jm, wm, inv_m = interval_slope(xm_pos, mx)
    c_i = mtab[0, jm] + wm * (mtab[0, jm + 1] - mtab[0, jm])
    c_o = mtab[1, jm] + wm * (mtab[1, jm + 1] - mtab[1, jm])
    kf_i = mtab[2, jm] + wm * (mtab[2, jm + 1] - mtab[2, jm])
    kf_o = mtab[3, jm] + wm * (mtab[3, jm + 1] - mtab[3, jm])
    dc_i = (mtab[0, jm + 1] - mtab[0, jm]) * inv_m * dpos_m
    dc_o = (mtab[1, jm + 1] - mtab[1, jm]) * inv_m * dpos_m
    dkf_i = (mtab[2, jm + 1] - mtab[2, jm]) * inv_m * dpos_m
    dkf_o = (mtab[3, jm + 1] - mtab[3, jm]) * inv_m * dpos_m
    cq_i = c_i * blend_i
    cq_o = c_o * blend_o
    dcq_i = dc_i * blend_i + c_i * dblend_i
    dcq_o = dc_o * blend_o + c_o * dblend_o
    area_i = math.pi * p[P_DI] * xi
    area_o = math.pi * p[P_DO] * xm_pos
    darea_i = math.pi * p[P_DI] * dpos_m
    darea_o = math.pi * p[P_DO] * dpos_m
    dp_i = p_in - p_tor
    dp_o = p_tor - p_out
    ss_i = signed_sqrt(dp_i, dpt)
    ss_o = signed_sqrt(dp_o, dpt)
    q_inner = cq_i * area_i * k2r * ss_i
    q_outer = cq_o * area_o * k2r * ss_o
    dqi_dxm = k2r * ss_i * (dcq_i * area_i + cq_i * darea_i)
    dqo_dxm = k2r * ss_o * (dcq_o * area_o + cq_o * darea_o)
    dqi_ddp = cq_i * area_i * k2r * signed_sqrt_slope(dp_i, dpt)
    dqo_ddp = cq_o * area_o * k2r * signed_sqrt_slope(dp_o, dpt)
    q_feed = p[P_FEED_K] * signed_sqrt(p_in - p_pc, dpt)
    dqf = p[P_FEED_K] * signed_sqrt_slope(p_in - p_pc, dpt)
    q_bleed = p[P_BLEED_K] * laminar_turbulent(p_in - p_out, p[P_BLEED_B])
    dqb = p[P_BLEED_K] * laminar_turbulent_slope(p_in - p_out, p[P_BLEED_B])
    dflow_dxm = (dkf_i * area_i + kf_i * darea_i) * dp_i + (dkf_o * area_o + kf_o * darea_o) * dp_o
    a_i = p[P_AI]
    a_o = p[P_AO]
    a_pc = p[P_APC]
    th = math.tanh(vm / p[P_VSTRIBECK])
    dfric_m = p[P_FRICTION] * p[P_MAIN_FC] * (1.0 - th * th) / p[P_VSTRIBECK]
    dstop_mx, dstop_mv = stop_force_slopes(xm, vm, x_max_m, p[P_KC], p[P_CC_MAIN],
                                           p[P_DELTA_C])
    inv_mm = 1.0 / p[P_MAIN_M]
    jac[rxm, rvm] = 1.0
    jac[rvm, rxm] = (-dflow_dxm - p[P_MAIN_K] + dstop_mx) * inv_mm
    jac[rvm, rvm] = (-p[P_MAIN_C] - dfric_m + dstop_mv) * inv_mm
    jac[rvm, rpin] = (a_i - kf_i * area_i) * inv_mm
    jac[rvm, rptor] = (a_o - a_i + kf_i * area_i - kf_o * area_o) * inv_mm
    jac[rvm, rppc] = -a_pc * inv_mm

    # --- volumes
    v_in = p[P_VIN] + a_i * xm
    v_tor = p[P_VTOR] + (a_o - a_i) * xm
    v_pc = p[P_VPC] - a_pc * xm + a_disp * xp
    g_in = q_in - q_inner - q_feed - q_bleed - a_i * vm
    g_tor = q_inner - q_outer - (a_o - a_i) * vm
    g_pc = q_feed - q_pilot + a_pc * vm - a_disp * vp
    b_in = beta / v_in
    b_tor = beta / v_tor
    b_pc = beta / v_pc
    jac[rpin, rxm] = -b_in * a_i / v_in * g_in - b_in * dqi_dxm
    jac[rpin, rvm] = -b_in * a_i
    jac[rpin, rpin] = -b_in * (dqi_ddp + dqf + dqb)
    jac[rpin, rptor] = b_in * dqi_ddp
    jac[rpin, rppc] = b_in * dqf
    jac[rptor, rxm] = -b_tor * (a_o - a_i) / v_tor * g_tor + b_tor * (dqi_dxm - dqo_dxm)
    jac[rptor, rvm] = -b_tor * (a_o - a_i)
    jac[rptor, rpin] = b_tor * dqi_ddp
    jac[rptor, rptor] = -b_tor * (dqi_ddp + dqo_ddp)
    jac[rppc, rxp] = -b_pc * a_disp / v_pc * g_pc - b_pc * dqpil_dxp
    jac[rppc, rvp] = -b_pc * a_disp
    jac[rppc, rxm] = b_pc * a_pc / v_pc * g_pc
    jac[rppc, rvm] = b_pc * a_pc
    jac[rppc, rpin] = b_pc * dqf
    jac[rppc, rppc] = -b_pc * (dqf + dqpil_dppc)


@numba.njit(cache=True, _nrt=False)
def valve_jacobian(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Analytic Jacobian of :func:`valve_rhs`, for the integrator's ``ros2_advance_ws``.

    Parameters
    ----------
    t : float
        Time [s] (unused: the valve is autonomous).
    y : ndarray
        The 8 valve states.
    args : tuple
        As for :func:`valve_rhs`.
    f0, yscale, ytmp, ftmp : ndarray
        The integrator's ``rhs(t, y)``, state scales and scratch (unused: every column
        is analytic).
    jac : ndarray
        Shape (8, 8), overwritten with ``d f_r / d y_c``.
    """
    u, p, px, ptab, mx, mtab, si, sf, aux = args
    valve_core_jacobian(y, 0, u[B_ICMD], u[B_QIN], u[B_POUT], p, px, ptab, mx, mtab, si, sf, jac)


@numba.njit(cache=True, _nrt=False)
def valve_rhs(t, y, args, dydt):
    """Right-hand side of the valve on a flow bench; ``args`` from :class:`ValveModel`.

    ``args = (u, p, px, ptab, mx, mtab, si, sf, aux)`` with ``u = [i_cmd, q_in, p_out]``.

    Parameters
    ----------
    t : float
        Time [s] (unused: the valve is autonomous).
    y : ndarray
        The 8 valve states (:data:`~ces_env.physics.valve.parameters.STATE_NAMES`).
    args : tuple
        ``(u, p, px, ptab, mx, mtab, si, sf, aux)``: ``u`` the bench inputs packed by
        :data:`ces_env.physics.layout.VALVE_IN` (``[i_cmd, q_in, p_out]``: [A], [m^3/s],
        [Pa abs]), ``aux`` the diagnostics written, the others as for
        :func:`valve_core`.
    dydt : ndarray
        Shape (8,), overwritten with the derivatives.
    """
    u, p, px, ptab, mx, mtab, si, sf, aux = args
    valve_core(y, 0, u[B_ICMD], u[B_QIN], u[B_POUT], p, px, ptab, mx, mtab, si, sf, dydt, aux)


@numba.njit(cache=True, _nrt=False)
def valve_project(y, args):
    """Clamp the three pressures at saturation; returns EVENT_CAVITATION if any was.

    Parameters
    ----------
    y : ndarray
        The 8 valve states, changed in place.
    args : tuple
        As for :func:`valve_rhs`; ``args[1]`` is the packed parameter vector (``P_PSAT``).

    Returns
    -------
    int
        ``EVENT_CAVITATION`` when a pressure was clamped, else 0.
    """
    p = args[1]
    ev = 0
    for k in (S_PIN, S_PTOR, S_PPC):
        if y[k] < p[P_PSAT]:
            y[k] = p[P_PSAT]
            ev = EVENT_CAVITATION
    return ev


@numba.njit(cache=True)
def valve_run(y, t0, dt, i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf, yscale, h_max,
              atol, rtol, jac_max_age, out_states, out_aux, stats):
    """Flow-bench run of :func:`valve_rhs` with the analytic :func:`valve_jacobian`.

    Advances the valve over ``len(i_cmd)`` control periods of ``dt`` with the inputs held
    in each, on one fresh integrator workspace (the body is ``_valve_run``, inlined).

    Parameters
    ----------
    y : ndarray
        The 8 initial valve states; overwritten with the last state reached.
    t0 : float
        Start time [s].
    dt : float
        Control period [s].
    i_cmd, q_in, p_out : ndarray
        Per-period current command [A], inflow [m^3/s] and outlet pressure [Pa abs],
        shape (N,) each.
    p, px, ptab, mx, mtab, si, sf : ndarray
        Packed parameters and tables, as for :func:`valve_core`.
    yscale : ndarray
        Typical magnitude of each state, shape (8,).
    h_max : float
        Largest substep [s].
    atol, rtol : float
        Error tolerances (see :func:`ces_env.physics.integrator.ros2_advance`).
    jac_max_age : int
        Accepted substeps between Jacobian refreshes.
    out_states : ndarray
        Shape (N, 8), the state at the end of each period.
    out_aux : ndarray
        Shape (N, N_AUX), the diagnostics there.
    stats : ndarray of int64
        Shape (5,), incremented as by :func:`ces_env.physics.integrator.ros2_advance`.

    Returns
    -------
    status : int
        ``STATUS_OK`` (0) or the integrator's failure code.
    t_fail : float
        Time reached [s].
    k : int
        Number of periods completed.
    """
    work = np.zeros(WS_HEADER + 2 * N_STATES * N_STATES + 8 * N_STATES)
    work[WS_JAC_AGE] = 1.0e18
    iwork = np.zeros(N_STATES, dtype=np.int64)
    return _valve_run(ros2_advance_ws, valve_rhs, valve_project, valve_jacobian, y, t0, dt,
                      i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf, yscale, h_max, atol,
                      rtol, jac_max_age, out_states, out_aux, stats, work, iwork)


@numba.njit(cache=True)
def valve_run_ros3(y, t0, dt, i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf, yscale,
                   h_max, atol, rtol, jac_max_age, out_states, out_aux, stats):
    """:func:`valve_run` with the third-order ROS34PW2 integrator (docs/model.md §12).

    Parameters
    ----------
    y : ndarray
        The 8 initial valve states; overwritten with the last state reached.
    t0, dt : float
        Start time and control period [s].
    i_cmd, q_in, p_out : ndarray
        Per-period current command [A], inflow [m^3/s] and outlet pressure [Pa abs].
    p, px, ptab, mx, mtab, si, sf : ndarray
        Packed parameters and tables, as for :func:`valve_core`.
    yscale : ndarray
        Typical magnitude of each state, shape (8,).
    h_max : float
        Largest substep [s].
    atol, rtol : float
        Error tolerances (see :func:`ces_env.physics.integrator.ros3_advance_ws`).
    jac_max_age : int
        Accepted substeps between Jacobian refreshes.
    out_states, out_aux, stats : ndarray
        As for :func:`valve_run`.

    Returns
    -------
    status : int
        ``STATUS_OK`` (0) or the integrator's failure code.
    t_fail : float
        Time reached [s].
    k : int
        Number of periods completed.
    """
    work = np.zeros(WS_HEADER + 2 * N_STATES * N_STATES + 8 * N_STATES)
    work[WS_JAC_AGE] = 1.0e18
    iwork = np.zeros(N_STATES, dtype=np.int64)
    return _valve_run(ros3_advance_ws, valve_rhs, valve_project, valve_jacobian, y, t0, dt,
                      i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf, yscale, h_max, atol,
                      rtol, jac_max_age, out_states, out_aux, stats, work, iwork)


@numba.njit(inline="always")
def _valve_run(advance, rhs, project, jacobian, y, t0, dt, i_cmd, q_in, p_out, p, px, ptab,
               mx, mtab, si, sf, yscale, h_max, atol, rtol, jac_max_age, out_states, out_aux,
               stats, work, iwork):
    """Advance the valve over ``len(i_cmd)`` control periods of ``dt`` (inputs held).

    ``advance`` is the integrator (:func:`ces_env.physics.integrator.ros2_advance_ws` or
    :func:`ces_env.physics.integrator.ros3_advance_ws`); ``rhs``, ``project`` and
    ``jacobian`` are :func:`valve_rhs`, :func:`valve_project` and
    the Jacobian routine of :func:`ces_env.physics.integrator.ros2_advance_ws` (None: finite
    differences); this body is inlined into the cached :func:`valve_run` and
    :func:`valve_run_ros3` (a cached
    function must not take functions as arguments, see :mod:`ces_env.physics.integrator`).
    ``work, iwork`` (:func:`ces_env.physics.integrator.ros2_workspace`) carry the substep size
    and the Jacobian from one period to the next.  Writes the state and the diagnostics
    at the end of each period to ``out_states`` and ``out_aux``.  Returns
    ``(status, t_fail, k)``: k is the number of periods completed.
    """
    aux = np.zeros(N_AUX)
    u = np.zeros(3)
    dydt = np.zeros(N_STATES)
    args = (u, p, px, ptab, mx, mtab, si, sf, aux)
    t = t0
    for k in range(i_cmd.shape[0]):
        u[0] = i_cmd[k]
        u[1] = q_in[k]
        u[2] = p_out[k]
        status, t_end = advance(rhs, project, jacobian, t, y, dt, h_max, args, yscale, atol,
                                rtol, jac_max_age, stats, work, iwork)
        if status != 0:
            return status, t_end, k
        t = t0 + (k + 1) * dt
        rhs(t, y, args, dydt)
        for j in range(N_STATES):
            out_states[k, j] = y[j]
        for j in range(N_AUX):
            out_aux[k, j] = aux[j]
    return 0, t, i_cmd.shape[0]

