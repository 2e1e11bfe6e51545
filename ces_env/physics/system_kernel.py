"""The compiled quarter car + damper + valve: right-hand sides and batch kernels.

One right-hand side per fidelity (:func:`rhs_dynamic`: car, damper and the full valve ODE of
:func:`ces_env.physics.valve.kernel.valve_core`; :func:`rhs_map`: the steady valve map at a
lagged current; :func:`rhs_linear`: a viscous damper), their projections
(:func:`project_dynamic`, :func:`project_reduced`), the Jacobian of the ``dynamic`` one
(:func:`jacobian_dynamic`; the reduced fidelities take forward differences) and the
batch kernels that advance N cars by one control period with the ROS2 or the ROS34PW2
integrator (:func:`_advance_cars`, inlined into the cached :func:`step_dynamic`,
:func:`step_map`, :func:`step_linear`, their ``prange`` twins and the ``_ros3``
kernels).  Also the state layout and the event bits, and the ``pack_*`` helpers that lay
out the read-only data the kernels unpack.  The Python front end is
:mod:`ces_env.physics.system`.  Every compiled function is ``@numba.njit(cache=True)``; a
cached function must not take functions as arguments (see
:mod:`ces_env.physics.integrator`), hence one small kernel per fidelity.  May import numba,
numpy, :mod:`ces_env.physics.damper` (its compiled pieces), :mod:`ces_env.physics.integrator`,
:mod:`ces_env.physics.layout`, :mod:`ces_env.physics.valve` (kernel and state layout) and
:mod:`ces_env.roads`; no validation, no Gymnasium.

Why it is over 700 lines: the compiled right-hand sides of the three fidelities, the
Jacobian of the coupled one and the batch kernels that step them (with either integrator)
belong together (one integration loop, one packed layout); about 620 lines are code and
the rest the documentation of every packed argument.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ces_env.physics import damper as _d
from ces_env.physics.car import QuarterCarParams
from ces_env.physics.damper import DamperParams
from ces_env.physics.integrator import fd_columns, ros2_advance_ws, ros3_advance_ws
from ces_env.physics.layout import (  # the packed vectors: names, units and sources there
    C_AANN,
    C_AEXT_S,
    C_AEXT_U,
    C_AP,
    C_AR,
    C_B_PBLEED,
    C_BUMP,
    C_COMPRESS,
    C_CRACK_BC,
    C_CRACK_PC,
    C_CSTOP,
    C_CT,
    C_DYNO_AMP,
    C_DYNO_OMEGA,
    C_FD0,
    C_FRIC,
    C_FRIC_V,
    C_G_LEAK,
    C_JEXT_S,
    C_JEXT_U,
    C_K_BC,
    C_K_PAR,
    C_K_PBLEED,
    C_K_PC,
    C_KS,
    C_KSTOP,
    C_KT,
    C_LOAD0,
    C_MS,
    C_MU,
    C_NPOLY,
    C_PRES0,
    C_PROG,
    C_PSAT,
    C_QKNEE,
    C_REB,
    C_TAU_LAG,
    C_UNI,
    C_VBLEND,
    C_VCOMP,
    C_VG0,
    C_VREB,
    CAR,
    F_CMD,
    F_RDX,
    F_RSTART,
    F_S0,
    F_SPEED,
    F_T,
    F_TFAIL,
    I_ACCEPTED,
    I_EVENTS,
    I_FACTORIZATIONS,
    I_JACOBIANS,
    I_REJECTED,
    I_SKIP,
    I_STATUS,
    N_NUM,
    NUM_ATOL,
    NUM_DT,
    NUM_HMAX,
    NUM_JAC_AGE,
    NUM_RTOL,
    O_AS,
    O_AU,
    O_CUR,
    O_DEFL,
    O_DP,
    O_FD,
    O_FGAS,
    O_FSTOP,
    O_FTDYN,
    O_LOAD,
    O_PCOMP,
    O_PDAMP,
    O_PPC,
    O_PREB,
    O_PROAD,
    O_PTOR,
    O_PTYRE,
    O_Q,
    O_RATE,
    O_S,
    O_VS,
    O_VU,
    O_XM,
    O_XP,
    O_ZR,
    O_ZRD,
    O_ZS,
    O_ZU,
    P_AI,
    P_PSAT,
    P_VIN,
)
from ces_env.physics.valve.kernel import (
    interp1,
    laminar_turbulent,
    signed_sqrt,
    valve_core,
    valve_core_jacobian,
)
from ces_env.physics.valve.model import VALID_FLOW_M3_S
from ces_env.physics.valve.parameters import (
    EVENT_CAVITATION,
    S_I,
    S_PIN,
    S_PPC,
    S_PTOR,
    S_XM,
)
from ces_env.physics.valve.parameters import N_STATES as N_VALVE
from ces_env.roads import road_height_and_slope

# ------------------------------------------------------------------------------------
# State layout and event bits (the packed vectors are declared in ces_env.physics.layout)
# ------------------------------------------------------------------------------------
CAR_STATE_NAMES = ("z_s", "v_s", "z_u", "v_u")
N_CAR = 4
N_DYNAMIC = N_CAR + N_VALVE
N_REDUCED = N_CAR + 1

#: Event bits reported per step (bitwise OR over the substeps).
EV_CAVITATION = EVENT_CAVITATION  # 1: a valve volume or the compression chamber at p_sat
EV_BUMP_STOP = 2
EV_REBOUND_STOP = 4
EV_LIFTOFF = 8
#: 16: the reservoir gas volume reached its floor (ces_env.physics.damper.gas_pressure_abs holds it
#: at GAS_MIN_VOLUME_FRACTION of V0): the stroke left the gas law's validity
EV_GAS_BOTTOMED = 16
#: 32: the valve flow passed the top of the range the valve model is validated for
#: (:data:`ces_env.physics.valve.VALID_FLOW_M3_S`, 50 L/min; about 1.2 m/s of rebound on
#: the default damper): the step is simulated, its valve forces are outside that validity
EV_FLOW_ABOVE_VALIDATED = 32
#: The validated flow's upper end [m^3/s] that :data:`EV_FLOW_ABOVE_VALIDATED` tests.
Q_VALIDATED_MAX_M3_S = VALID_FLOW_M3_S[1]
EVENT_NAMES = {EV_CAVITATION: "cavitation", EV_BUMP_STOP: "bump_stop",
               EV_REBOUND_STOP: "rebound_stop", EV_LIFTOFF: "tyre_liftoff",
               EV_GAS_BOTTOMED: "gas_bottomed", EV_FLOW_ABOVE_VALIDATED: "flow_above_validated"}


# ------------------------------------------------------------------------------------
# Compiled physics.  The right-hand sides and their helpers never allocate and are
# compiled with ``_nrt=False`` (no reference counting of their many array arguments: see
# the note in ces_env/physics/valve/kernel.py); an allocation added to them fails at
# compile time.
# ------------------------------------------------------------------------------------
@numba.njit(cache=True, _nrt=False)
def _road(t, u, road):
    """Road height [m], its time derivative [m/s] and the distance [m] at time t."""
    s = u[F_S0] + u[F_SPEED] * t
    h, slope = road_height_and_slope(s, u[F_RSTART], u[F_RDX], road)
    return h, slope * u[F_SPEED], s


@numba.njit(cache=True, _nrt=False)
def damper_forces(defl, rate, p_reb, w, f_lin, linear, cp, p_res):
    """Uniflow routing of docs/model.md §3 at a deflection, rate and rebound pressure.

    Parameters
    ----------
    defl : float
        Suspension deflection [m], positive in extension.
    rate : float
        Deflection rate [m/s], positive in extension.
    p_reb : float
        Rebound-chamber pressure (the valve inlet) [Pa abs].
    w : float
        Rebound weight [-] in [0, 1] (:func:`ces_env.physics.damper.rebound_weight`).
    f_lin : float
        Viscous force of the ``linear`` fidelity [N].
    linear : bool
        True: the viscous ``f_lin`` replaces the chambers.
    cp : ndarray
        Car and damper parameters, packed by :data:`ces_env.physics.layout.CAR`.
    p_res : float
        Reservoir gas pressure at ``defl`` [Pa abs]
        (:func:`ces_env.physics.damper.gas_pressure_abs`, computed once by the caller).

    Returns
    -------
    tuple of float
        ``(f_hyd, f_gas, f_stop, p_res, p_reb, p_comp)``: the hydraulic rod force (gas
        and the seal friction of docs/model.md §3.8 included; + resists extension), the
        gas part of it, the end-stop force [N], the
        reservoir, rebound- and compression-chamber pressures [Pa abs] (the compression
        chamber clamped at saturation).
    """
    f_gas = -(p_res - _d.P_ATM_PA) * cp[C_AR]
    ap = cp[C_AP]
    if linear:
        f_hyd = f_lin + f_gas
        p_comp = p_res
        p_r = p_res
    else:
        q_bc = w * ap * max(rate, 0.0)
        q_pc = (1.0 - w) * ap * max(-rate, 0.0)
        # a check valve without flow has no drop (check_drop(0) is exactly 0: skipped)
        dp_bc = (_d.check_drop(q_bc, cp[C_CRACK_BC], cp[C_K_BC], cp[C_QKNEE], w)
                 if q_bc > 0.0 else 0.0)
        dp_pc = (_d.check_drop(q_pc, cp[C_CRACK_PC], cp[C_K_PC], cp[C_QKNEE], 1.0 - w)
                 if q_pc > 0.0 else 0.0)
        p_comp = w * (p_res - dp_bc) + (1.0 - w) * (p_reb + dp_pc)
        if p_comp < cp[C_PSAT]:
            p_comp = cp[C_PSAT]
        p_r = p_reb
        f_hyd = (p_r - _d.P_ATM_PA) * cp[C_AANN] - (p_comp - _d.P_ATM_PA) * ap
    # the seal and guide friction of docs/model.md §3.8, all fidelities (0 N: off, skipped)
    if cp[C_FRIC] != 0.0:
        f_hyd += _d.seal_friction_force(rate, cp[C_FRIC], cp[C_FRIC_V])
    f_stop = _d.end_stop_force(defl, rate, cp[C_BUMP], cp[C_REB], cp[C_KSTOP], cp[C_PROG],
                               cp[C_CSTOP])
    return f_hyd, f_gas, f_stop, p_res, p_r, p_comp


@numba.njit(cache=True, _nrt=False)
def _car(t, y, u, cp, road, p_reb, rate_w, f_lin, linear, dydt, aux, p_res):
    """Car, tyre and damper routing shared by all fidelities (docs/model.md §3-4).

    ``p_reb`` is the rebound-chamber pressure (valve inlet) for the hydraulic fidelities;
    for ``linear`` the viscous force ``f_lin`` replaces the hydraulic routing.  Writes the
    four car derivatives and the outputs.  ``p_res``: the reservoir gas pressure at the
    deflection [Pa abs].
    """
    zr, zrd, s = _road(t, u, road)
    zs = y[0]
    vs = y[1]
    zu = y[2]
    vu = y[3]
    defl = zs - zu
    rate = vs - vu
    w = rate_w
    dyno = cp[C_DYNO_OMEGA] > 0.0
    if dyno:  # damper dyno: the stroke is imposed, x = X sin(omega t), the car is held
        om = cp[C_DYNO_OMEGA]
        defl = cp[C_DYNO_AMP] * math.sin(om * t)
        rate = cp[C_DYNO_AMP] * om * math.cos(om * t)
    f_hyd, f_gas, f_stop, p_res, p_r, p_comp = damper_forces(defl, rate, p_reb, w, f_lin,
                                                             linear, cp, p_res)
    f_d = f_hyd + f_stop
    f_susp = cp[C_KS] * defl + (f_d - cp[C_FD0])
    f_t = cp[C_KT] * (zu - zr) + cp[C_CT] * (vu - zrd)
    load0 = cp[C_LOAD0]
    tyre_damp_power = cp[C_CT] * (vu - zrd) ** 2
    if cp[C_UNI] != 0.0 and f_t > load0:
        f_t = load0
        tyre_damp_power = 0.0
    # an external acceleration A + J t (the partitioned full car's coupling, docs/model.md
    # §14.2; all four slots 0 for a quarter car, so exactly 0.0 is added)
    a_s = -f_susp / cp[C_MS] + (cp[C_AEXT_S] + cp[C_JEXT_S] * t)
    a_u = (f_susp - f_t) / cp[C_MU] + (cp[C_AEXT_U] + cp[C_JEXT_U] * t)
    if dyno:
        a_s = 0.0
        a_u = 0.0
        vs = 0.0
        vu = 0.0
    dydt[0] = vs
    dydt[1] = a_s
    dydt[2] = vu
    dydt[3] = a_u
    aux[O_AS] = a_s
    aux[O_AU] = a_u
    aux[O_ZR] = zr
    aux[O_ZRD] = zrd
    aux[O_DEFL] = defl
    aux[O_RATE] = rate
    aux[O_FD] = f_d
    aux[O_FGAS] = f_gas
    aux[O_FSTOP] = f_stop
    aux[O_LOAD] = load0 - f_t
    aux[O_FTDYN] = -f_t
    aux[O_PREB] = p_r
    aux[O_PCOMP] = p_comp
    aux[O_DP] = p_r - p_res
    aux[O_PDAMP] = (f_hyd - f_gas) * rate
    aux[O_PTYRE] = tyre_damp_power
    aux[O_PROAD] = -f_t * zrd
    aux[O_ZS] = zs
    aux[O_VS] = vs
    aux[O_ZU] = zu
    aux[O_VU] = vu
    aux[O_S] = s


@numba.njit(cache=True, _nrt=False)
def _kinematics(t, y, cp):
    """Deflection and its rate: from the car states, or imposed on the dyno."""
    om = cp[C_DYNO_OMEGA]
    if om > 0.0:
        return cp[C_DYNO_AMP] * math.sin(om * t), cp[C_DYNO_AMP] * om * math.cos(om * t)
    return y[0] - y[2], y[1] - y[3]


@numba.njit(cache=True, _nrt=False)
def _parallel_flow(p_reb, p_res, p_comp, w, cp):
    """Flow past the CES valve [m^3/s]: the parallel orifice to the reservoir, and the
    laminar piston leak and the piston bleed hole (flow-number law), rebound only
    (docs/model.md §3.6; ``DamperParams.piston_leak_conductance_m3_s_pa``,
    ``piston_bleed_diameter_m``)."""
    q_par = cp[C_K_PAR] * signed_sqrt(p_reb - p_res, 1.0e3)
    dp_piston = max(p_reb - p_comp, 0.0)
    q_piston = cp[C_G_LEAK] * dp_piston
    if cp[C_K_PBLEED] != 0.0:  # the piston bleed hole (none: skipped, bit for bit as before)
        q_piston += cp[C_K_PBLEED] * laminar_turbulent(dp_piston, cp[C_B_PBLEED])
    return q_par + w * q_piston


@numba.njit(cache=True, _nrt=False)
def _compress_factor(y, w, cp, vp):
    """Share of the inlet-pressure rate left when the damper chamber's oil is compressed
    with the valve's inlet volume, ``V_valve / (V_valve + V_chamber)`` [-], and its slope
    in the main lift [1/m] (docs/model.md §3, ``DamperParams.chamber_compressibility``)."""
    v_valve = vp[P_VIN] + vp[P_AI] * y[N_CAR + S_XM]
    v_ch = cp[C_VREB] + (1.0 - w) * cp[C_VCOMP]
    v_tot = v_valve + v_ch
    return v_valve / v_tot, vp[P_AI] * v_ch / (v_tot * v_tot)


@numba.njit(cache=True, _nrt=False)
def rhs_dynamic(t, y, args, dydt):
    """Car + damper + the full valve ODE (docs/model.md §2-4).

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (N_DYNAMIC,): the car (:data:`CAR_STATE_NAMES`) then the valve's 8 states
        (:data:`ces_env.physics.valve.parameters.STATE_NAMES`).
    args : tuple
        ``(u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux)``:
        ``u`` the car's floats packed by :data:`ces_env.physics.layout.INPUTS` (``F_*``),
        ``cp`` its car and damper parameters (:data:`ces_env.physics.layout.CAR`), ``vp``
        its valve parameters (:data:`ces_env.physics.layout.VALVE`), ``px`` to ``sf`` the
        valve tables and solenoid curve (as for
        :func:`ces_env.physics.valve.kernel.valve_core`), ``mi``, ``mq``, ``mdp`` the
        damper-side maps (:attr:`ces_env.physics.reduction.ReducedValve.damper_dp_pa`
        on its current [A] and flow [m^3/s] grids), ``lc`` the damping c(i) [N s/m],
        ``road`` the road heights [m], ``vaux`` a scratch of the valve diagnostics (16)
        and ``aux`` the outputs written (:data:`ces_env.physics.layout.OUTPUTS`).
    dydt : ndarray
        Shape (N_DYNAMIC,), overwritten with the derivatives.
    """
    u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux = args
    defl, rate = _kinematics(t, y, cp)
    w = _d.rebound_weight(rate, cp[C_VBLEND])
    p_reb = y[N_CAR + S_PIN]
    p_res = _d.gas_pressure_abs(defl, cp[C_PRES0], cp[C_VG0], cp[C_NPOLY], cp[C_AR])
    _car(t, y, u, cp, road, p_reb, w, 0.0, False, dydt, aux, p_res)
    q_kin = _d.valve_flow(rate, cp[C_AANN], cp[C_AR], w)
    q_in = q_kin - _parallel_flow(p_reb, p_res, aux[O_PCOMP], w, cp)
    valve_core(y, N_CAR, u[F_CMD], q_in, p_res, vp, px, ptab, mx, mtab, si, sf, dydt, vaux)
    if cp[C_COMPRESS] != 0.0:
        dydt[N_CAR + S_PIN] *= _compress_factor(y, w, cp, vp)[0]
    aux[O_Q] = q_kin
    aux[O_CUR] = y[N_CAR + S_I]
    aux[O_XP] = y[N_CAR + 1]
    aux[O_XM] = y[N_CAR + S_XM]
    aux[O_PTOR] = y[N_CAR + S_PTOR]
    aux[O_PPC] = y[N_CAR + S_PPC]


#: Right-hand sides one :func:`jacobian_dynamic` spends on forward differences: the car's
#: four states and the valve inlet pressure.
N_FD_COLUMNS_DYNAMIC = N_CAR + 1


@numba.njit(cache=True, _nrt=False)
def jacobian_dynamic(t, y, args, f0, yscale, jac, ytmp, ftmp):
    """Jacobian of :func:`rhs_dynamic` at ``(t, y)``: analytic where the valve has it.

    The car's four states and the valve inlet pressure (the valve's coupling to the car:
    the rebound-chamber pressure, the parallel flows, the chamber compressibility) take
    forward differences (:func:`ces_env.physics.integrator.fd_columns`, as the generic
    Jacobian does); the other seven valve states move only the valve's own derivatives,
    whose slopes are :func:`ces_env.physics.valve.kernel.valve_core_jacobian` at the
    inflow and outlet pressure that :func:`rhs_dynamic` feeds the valve, the inlet row
    scaled by :func:`_compress_factor` (and its slope in the main lift added).  Five
    right-hand sides and one valve Jacobian instead of twelve right-hand sides; tested
    against central differences of every column (``tests/test_system.py``).

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (N_DYNAMIC,).
    args : tuple
        As for :func:`rhs_dynamic`.
    f0 : ndarray
        ``rhs_dynamic(t, y)``, shape (N_DYNAMIC,).
    yscale : ndarray
        Typical magnitude of each state (the finite-difference increments).
    jac : ndarray
        Shape (N_DYNAMIC, N_DYNAMIC), overwritten with ``d f_r / d y_c``.
    ytmp, ftmp : ndarray
        Scratch, shape (N_DYNAMIC,).
    """
    u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux = args
    n = y.shape[0]
    defl, rate = _kinematics(t, y, cp)
    w = _d.rebound_weight(rate, cp[C_VBLEND])
    p_reb = y[N_CAR + S_PIN]
    p_res = _d.gas_pressure_abs(defl, cp[C_PRES0], cp[C_VG0], cp[C_NPOLY], cp[C_AR])
    p_comp = damper_forces(defl, rate, p_reb, w, 0.0, False, cp, p_res)[5]
    q_in = (_d.valve_flow(rate, cp[C_AANN], cp[C_AR], w)
            - _parallel_flow(p_reb, p_res, p_comp, w, cp))
    valve_core_jacobian(y, N_CAR, u[F_CMD], q_in, p_res, vp, px, ptab, mx, mtab, si, sf, jac)
    r_in = N_CAR + S_PIN
    if cp[C_COMPRESS] != 0.0:
        factor, dfactor_dxm = _compress_factor(y, w, cp, vp)
        for c in range(N_CAR, n):
            jac[r_in, c] *= factor
        # the factor's slope times the unscaled inlet-pressure rate f0 / factor
        jac[r_in, N_CAR + S_XM] += f0[r_in] / factor * dfactor_dxm
    for r in range(N_CAR):  # the car feels the valve through p_in alone
        for c in range(N_CAR, n):
            jac[r, c] = 0.0
    # the N_FD_COLUMNS_DYNAMIC columns of forward differences: the car, then p_in
    fd_columns(rhs_dynamic, t, y, args, f0, yscale, jac, ytmp, ftmp, 0, N_CAR)
    fd_columns(rhs_dynamic, t, y, args, f0, yscale, jac, ytmp, ftmp, r_in, r_in + 1)


@numba.njit(cache=True, _nrt=False)
def rhs_map(t, y, args, dydt):
    """Car + damper with the steady valve map at a lagged current.

    The effective current follows the command with the first-order lag ``C_TAU_LAG``; the
    rebound-chamber pressure is read from the damper-side maps.

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (N_REDUCED,): the car (:data:`CAR_STATE_NAMES`) then the effective current
        ``i_eff`` [A].
    args : tuple
        ``(u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux)``:
        ``u`` the car's floats packed by :data:`ces_env.physics.layout.INPUTS` (``F_*``),
        ``cp`` its car and damper parameters (:data:`ces_env.physics.layout.CAR`), ``vp``
        its valve parameters (:data:`ces_env.physics.layout.VALVE`), ``px`` to ``sf`` the
        valve tables and solenoid curve (as for
        :func:`ces_env.physics.valve.kernel.valve_core`), ``mi``, ``mq``, ``mdp`` the
        damper-side maps (:attr:`ces_env.physics.reduction.ReducedValve.damper_dp_pa`
        on its current [A] and flow [m^3/s] grids), ``lc`` the damping c(i) [N s/m],
        ``road`` the road heights [m], ``vaux`` a scratch of the valve diagnostics (16)
        and ``aux`` the outputs written (:data:`ces_env.physics.layout.OUTPUTS`).
    dydt : ndarray
        Shape (N_REDUCED,), overwritten with the derivatives.
    """
    u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux = args
    defl, rate = _kinematics(t, y, cp)
    w = _d.rebound_weight(rate, cp[C_VBLEND])
    q_kin = _d.valve_flow(rate, cp[C_AANN], cp[C_AR], w)
    i_eff = y[N_CAR]
    # the damper-side maps of ReducedValve.damper_dp_pa: compression rows first, then
    # rebound rows (valve, parallel orifice and piston leak solved once, at construction)
    n_i = mi.shape[0]
    # outside the blend band w is exactly 1 or 0 and the other stroke's read is weighted
    # by an exact 0: skipped, with the identical result
    if w == 1.0:
        dp = _d.map_pressure_drop(q_kin, i_eff, mi, mq, mdp, n_i)
    elif w == 0.0:
        dp = _d.map_pressure_drop(q_kin, i_eff, mi, mq, mdp, 0)
    else:
        dp = (w * _d.map_pressure_drop(q_kin, i_eff, mi, mq, mdp, n_i)
              + (1.0 - w) * _d.map_pressure_drop(q_kin, i_eff, mi, mq, mdp, 0))
    p_res = _d.gas_pressure_abs(defl, cp[C_PRES0], cp[C_VG0], cp[C_NPOLY], cp[C_AR])
    _car(t, y, u, cp, road, p_res + dp, w, 0.0, False, dydt, aux, p_res)
    dydt[N_CAR] = (u[F_CMD] - i_eff) / cp[C_TAU_LAG]
    aux[O_Q] = q_kin
    aux[O_CUR] = i_eff


@numba.njit(cache=True, _nrt=False)
def rhs_linear(t, y, args, dydt):
    """Car with a viscous damper c(i_eff) v plus the gas spring (no hydraulics).

    Parameters
    ----------
    t : float
        Time since the car's reset [s].
    y : ndarray
        State, shape (N_REDUCED,): the car (:data:`CAR_STATE_NAMES`) then the effective current
        ``i_eff`` [A].
    args : tuple
        ``(u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux)``:
        ``u`` the car's floats packed by :data:`ces_env.physics.layout.INPUTS` (``F_*``),
        ``cp`` its car and damper parameters (:data:`ces_env.physics.layout.CAR`), ``vp``
        its valve parameters (:data:`ces_env.physics.layout.VALVE`), ``px`` to ``sf`` the
        valve tables and solenoid curve (as for
        :func:`ces_env.physics.valve.kernel.valve_core`), ``mi``, ``mq``, ``mdp`` the
        damper-side maps (:attr:`ces_env.physics.reduction.ReducedValve.damper_dp_pa`
        on its current [A] and flow [m^3/s] grids), ``lc`` the damping c(i) [N s/m],
        ``road`` the road heights [m], ``vaux`` a scratch of the valve diagnostics (16)
        and ``aux`` the outputs written (:data:`ces_env.physics.layout.OUTPUTS`).
    dydt : ndarray
        Shape (N_REDUCED,), overwritten with the derivatives.
    """
    u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux = args
    defl, rate = _kinematics(t, y, cp)
    i_eff = y[N_CAR]
    c = interp1(i_eff, mi, lc)
    p_res = _d.gas_pressure_abs(defl, cp[C_PRES0], cp[C_VG0], cp[C_NPOLY], cp[C_AR])
    _car(t, y, u, cp, road, 0.0, 0.5, c * rate, True, dydt, aux, p_res)
    dydt[N_CAR] = (u[F_CMD] - i_eff) / cp[C_TAU_LAG]
    aux[O_Q] = _d.valve_flow(rate, cp[C_AANN], cp[C_AR], _d.rebound_weight(rate, cp[C_VBLEND]))
    aux[O_CUR] = i_eff


@numba.njit(cache=True, _nrt=False)
def _flags(y, cp, aux):
    ev = 0
    defl = aux[O_DEFL]
    if defl < -cp[C_BUMP]:
        ev |= EV_BUMP_STOP
    elif defl > cp[C_REB]:
        ev |= EV_REBOUND_STOP
    if cp[C_UNI] != 0.0 and aux[O_LOAD] <= 0.0:
        ev |= EV_LIFTOFF
    if aux[O_PCOMP] <= cp[C_PSAT]:
        ev |= EV_CAVITATION
    if _d.gas_bottomed(defl, cp[C_VG0], cp[C_AR]):
        ev |= EV_GAS_BOTTOMED
    if aux[O_Q] > Q_VALIDATED_MAX_M3_S:
        ev |= EV_FLOW_ABOVE_VALIDATED
    return ev


@numba.njit(cache=True, _nrt=False)
def project_dynamic(y, args):
    """Clamp the valve pressures at saturation and flag events (see EVENT_NAMES).

    Parameters
    ----------
    y : ndarray
        State of :func:`rhs_dynamic`, changed in place.
    args : tuple
        As for :func:`rhs_dynamic`; ``aux`` must hold the outputs at ``y``.

    Returns
    -------
    int
        Event bits (:data:`EVENT_NAMES`).
    """
    cp = args[1]
    vp = args[2]
    aux = args[15]
    ev = _flags(y, cp, aux)
    for k in (S_PIN, S_PTOR, S_PPC):
        if y[N_CAR + k] < vp[P_PSAT]:
            y[N_CAR + k] = vp[P_PSAT]
            ev |= EV_CAVITATION
    return ev


@numba.njit(cache=True, _nrt=False)
def project_reduced(y, args):
    """Flag events for the map and linear fidelities (nothing to clamp).

    Parameters
    ----------
    y : ndarray
        State of :func:`rhs_map` or :func:`rhs_linear` (not changed).
    args : tuple
        As for :func:`rhs_map`; ``aux`` must hold the outputs at ``y``.

    Returns
    -------
    int
        Event bits (:data:`EVENT_NAMES`).
    """
    return _flags(y, args[1], args[15])


# ------------------------------------------------------------------------------------
# Packing: the read-only data of the kernels in few buffers (layouts read by _advance_cars)
# ------------------------------------------------------------------------------------
def pack_valve(arrays: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Pack the valve arrays ``(p, px, ptab, mx, mtab, si, sf)`` into one buffer.

    Returns ``(vbuf, vidx)``: the concatenated values and, per array, its start offset
    followed by the row counts of the two tables (so the kernel call has few arguments:
    numba's dispatch costs about 0.15 us per argument).

    Parameters
    ----------
    arrays : tuple of ndarray
        ``(p, px, ptab, mx, mtab, si, sf)`` as in
        :attr:`ces_env.physics.valve.ValveModel.arrays`.

    Returns
    -------
    vbuf : ndarray
        The values, float64.
    vidx : ndarray of int64
        Shape (10,): 8 offsets (the last is the total size), then the row counts of
        ``ptab`` and ``mtab``.
    """
    p, px, ptab, mx, mtab, si, sf = (np.ascontiguousarray(a, float) for a in arrays)
    parts = (p, px, ptab.ravel(), mx, mtab.ravel(), si, sf)
    offs = np.cumsum([0] + [a.size for a in parts])
    vidx = np.concatenate((offs, [ptab.shape[0], mtab.shape[0]])).astype(np.int64)
    return np.concatenate(parts), vidx


def pack_maps(mi, mq, mdp, lc) -> tuple[np.ndarray, np.ndarray]:
    """Pack the reduced-valve arrays (map currents, flows, drops, c(i)) like :func:`pack_valve`.

    Parameters
    ----------
    mi : array_like
        Map currents [A], shape (I,).
    mq : array_like
        Map flows [m^3/s], shape (Q,).
    mdp : array_like
        Damper-side maps [Pa], shape (2 I, Q) (raveled).
    lc : array_like
        Damping c(i) [N s/m], shape (I,).

    Returns
    -------
    mbuf : ndarray
        The values, float64.
    midx : ndarray of int64
        Shape (5,): the start offsets, the last the total size.
    """
    parts = tuple(np.ascontiguousarray(a, float).ravel() for a in (mi, mq, mdp, lc))
    offs = np.cumsum([0] + [a.size for a in parts])
    return np.concatenate(parts), np.asarray(offs, np.int64)


def pack_static(num, yscale, vbuf, vidx, mbuf, midx) -> np.ndarray:
    """The read-only kernel data in one float buffer (layout read by ``_advance_cars``).

    Parameters
    ----------
    num : ndarray
        Integration settings, packed by :data:`ces_env.physics.layout.NUMERICS`.
    yscale : ndarray
        Typical magnitude of each state, shape (n,).
    vbuf, vidx : ndarray
        From :func:`pack_valve`.
    mbuf, midx : ndarray
        From :func:`pack_maps`.

    Returns
    -------
    ndarray
        ``num``, ``yscale``, both index vectors (as floats), ``vbuf``, ``mbuf``.

    Raises
    ------
    ValueError
        Index vectors or settings of the wrong length.
    """
    if vidx.size != 10 or midx.size != 5 or num.size != N_NUM:
        raise ValueError("pack_static: unexpected index layout")
    return np.ascontiguousarray(np.concatenate(
        (num, yscale, vidx.astype(float), midx.astype(float), vbuf, mbuf)))


def pack_car_damper(car: QuarterCarParams, damper: DamperParams, lag_s: float,
                    density_kg_m3: float, psat_pa: float = 1.0e4,
                    unilateral: bool | None = None,
                    kinematic_viscosity_m2_s: float = 15.0e-6) -> np.ndarray:
    """The flat parameter vector of the car and damper read by the compiled code.

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    damper : DamperParams
        The damper.
    lag_s : float
        Lag time constant of the effective current [s] (``map`` and ``linear``).
    density_kg_m3 : float
        Oil density [kg/m^3].
    psat_pa : float
        Saturation pressure [Pa abs].
    unilateral : bool, optional
        Overrides ``car.unilateral_tyre``; None keeps it.
    kinematic_viscosity_m2_s : float
        Oil kinematic viscosity [m^2/s] (the piston bleed's laminar range,
        ``DamperParams.piston_bleed_diameter_m``); 15e-6 m^2/s, the default oil
        (``ces_env.physics.valve.parameters.OilProperties``).

    Returns
    -------
    ndarray
        Shape (N_CP,), packed by :data:`ces_env.physics.layout.CAR`.
    """
    return CAR.pack(car=car, damper=damper, lag_s=lag_s, density=density_kg_m3,
                    psat=psat_pa, unilateral=unilateral, viscosity=kinematic_viscosity_m2_s)


# ------------------------------------------------------------------------------------
# Batch kernels: one control period for N cars, serial and parallel
# ------------------------------------------------------------------------------------
@numba.njit(inline="always")
def unpack_static(static, n):
    """The read-only buffer of :func:`pack_static` for a state of size ``n``, unpacked.

    The result is ``(num, yscale, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc)``: the
    integration settings (``NUM_*`` slots), the state scales, the valve's pilot and main
    tables with their abscissae, the solenoid tables, and the steady map (currents,
    flows, pressure drops, linear damping).  Shared by every batch kernel (the quarter
    car's :func:`_advance_cars` and the full car's), so the layout is read in one place.

    Parameters
    ----------
    static : ndarray
        The buffer of :func:`pack_static`.
    n : int
        The number of states of one car (the length of its state scales).

    Returns
    -------
    tuple
        ``(num, yscale, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc)`` as above.
    """
    num = static[0:N_NUM]
    yscale = static[N_NUM:N_NUM + n]
    o = N_NUM + n
    v1 = int(static[o + 1])
    v2 = int(static[o + 2])
    v3 = int(static[o + 3])
    v4 = int(static[o + 4])
    v5 = int(static[o + 5])
    v6 = int(static[o + 6])
    v7 = int(static[o + 7])
    n_ptab = int(static[o + 8])
    n_mtab = int(static[o + 9])
    m0 = int(static[o + 10])
    m1 = int(static[o + 11])
    m2 = int(static[o + 12])
    m3 = int(static[o + 13])
    m4 = int(static[o + 14])
    vbuf = static[o + 15:o + 15 + v7]
    mbuf = static[o + 15 + v7:]
    px = vbuf[v1:v2]
    ptab = vbuf[v2:v3].reshape((n_ptab, px.shape[0]))
    mx = vbuf[v3:v4]
    mtab = vbuf[v4:v5].reshape((n_mtab, mx.shape[0]))
    si = vbuf[v5:v6]
    sf = vbuf[v6:v7]
    mi = mbuf[m0:m1]
    mq = mbuf[m1:m2]
    mdp = mbuf[m2:m3].reshape(((m3 - m2) // mq.shape[0], mq.shape[0]))
    lc = mbuf[m3:m4]
    return num, yscale, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc


@numba.njit(inline="always")
def integration_settings(num):
    """The batch's integration settings from the ``NUM_*`` slots of :func:`unpack_static`.

    Parameters
    ----------
    num : ndarray
        The ``NUM_*`` slots (:data:`ces_env.physics.layout.NUMERICS`).

    Returns
    -------
    tuple
        ``(dt, h_max, atol, rtol, jac_age)``: the control period [s], the largest substep
        [s], the tolerances [-] and the Jacobian reuse [substeps, int].
    """
    return num[NUM_DT], num[NUM_HMAX], num[NUM_ATOL], num[NUM_RTOL], int(num[NUM_JAC_AGE])


@numba.njit(inline="always")
def _advance_cars(advance, rhs, project, jacobian, lo, hi, y, envf, cp, vpar, static, roads,
                  out, ints, work, iwork):
    """Advance cars ``lo..hi-1`` by one control period ``dt`` (inputs held).

    ``advance`` is the integrator (:func:`ces_env.physics.integrator.ros2_advance_ws` or
    :func:`ces_env.physics.integrator.ros3_advance_ws`, docs/model.md §12);
    ``rhs``/``project`` are one fidelity's pair (:func:`rhs_dynamic` and
    :func:`project_dynamic`, ...).  This generic body is inlined into the cached kernels
    (:func:`step_dynamic`, :func:`step_map`, :func:`step_linear`, their ``_parallel``
    twins and the ``_ros3`` kernels of each, one method per kernel so that a method not
    used is never compiled): a cached numba function must not take functions as
    arguments (its on-disk index would hold references to dispatchers of a past process,
    and saving a new signature then fails).  ``y`` (N, n) and ``envf`` (N, N_F: command,
    road position, speed, time) are updated in place; ``out`` (N, N_OUT) receives the outputs at the
    end of the period, ``ints`` (N, N_I) the event bits during it, the status (non-zero:
    car j failed, its state is the last finite one and ``out`` the outputs there; the
    other cars are still advanced) and running substep counts.  A car with
    ``ints[j, I_SKIP]`` set is left alone (an environment resetting it).  ``cp`` (N,
    N_CP) and ``vpar`` (N, N_PARAMS) are each car's car, damper and valve parameters;
    ``static`` the read-only data of :func:`pack_static` (integration settings, state
    scales, valve tables, maps) in one buffer: every array argument costs numba about
    50 ns to unbox per call.  Returns the number of cars that failed.
    """
    n = y.shape[1]
    num, yscale, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc = unpack_static(static, n)
    dt, h_max, atol, rtol, jac_age = integration_settings(num)
    dydt = np.zeros(n)
    vaux = np.zeros(16)
    stats = np.zeros(6, dtype=np.int64)
    n_failed = 0
    for j in range(lo, hi):
        if ints[j, I_SKIP] != 0:
            continue
        u = envf[j]
        aux = out[j]
        args = (u, cp[j], vpar[j], px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, roads[j],
                vaux, aux)
        for k in range(6):
            stats[k] = 0
        yj = y[j]
        st, tf = advance(rhs, project, jacobian, u[F_T], yj, dt, h_max, args, yscale, atol,
                         rtol, jac_age, stats, work[j], iwork[j])
        ints[j, I_STATUS] = st
        u[F_TFAIL] = tf
        if st == 0:
            u[F_T] = u[F_T] + dt
            rhs(u[F_T], yj, args, dydt)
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
def _range_dynamic(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``dynamic`` fidelity with ROS2 (see :func:`_advance_cars`)."""
    return _advance_cars(ros2_advance_ws, rhs_dynamic, project_dynamic, jacobian_dynamic,
                         lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def _range_dynamic_ros3(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``dynamic`` fidelity with ROS34PW2 (see :func:`_advance_cars`)."""
    return _advance_cars(ros3_advance_ws, rhs_dynamic, project_dynamic, jacobian_dynamic,
                         lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def _range_map(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``map`` fidelity with ROS2 (see :func:`_advance_cars`)."""
    return _advance_cars(ros2_advance_ws, rhs_map, project_reduced, None,
                         lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def _range_map_ros3(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``map`` fidelity with ROS34PW2 (see :func:`_advance_cars`)."""
    return _advance_cars(ros3_advance_ws, rhs_map, project_reduced, None,
                         lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def _range_linear(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``linear`` fidelity with ROS2 (see :func:`_advance_cars`)."""
    return _advance_cars(ros2_advance_ws, rhs_linear, project_reduced, None,
                         lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def _range_linear_ros3(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``linear`` fidelity with ROS34PW2 (see :func:`_advance_cars`)."""
    return _advance_cars(ros3_advance_ws, rhs_linear, project_reduced, None,
                         lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def step_dynamic(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """One control period of the ``dynamic`` fidelity for a batch, inputs held.

    The body is ``_advance_cars`` (inlined): each car is integrated alone with ROS2 and
    its workspace carried over; a failed car keeps its last finite state and the outputs
    there.

    Parameters
    ----------
    y : ndarray
        States, shape (N, n), one row per car; advanced in place.
    envf : ndarray
        Per-car floats, shape (N, N_F), packed by :data:`ces_env.physics.layout.INPUTS`
        (command, road position, speed, road grid, time); the time is advanced.
    cp : ndarray
        Car and damper parameters, shape (N, N_CP), rows packed by
        :data:`ces_env.physics.layout.CAR`.
    vpar : ndarray
        Valve parameters, shape (N, N_PARAMS), rows packed by
        :data:`ces_env.physics.layout.VALVE`.
    static : ndarray
        The batch's read-only data, from :func:`pack_static`.
    roads : ndarray
        Road heights [m], shape (N, L), one row per car.
    out : ndarray
        Outputs, shape (N, N_OUT) (:data:`ces_env.physics.layout.OUTPUTS`), written at the
        end of the period.
    ints : ndarray of int64
        Per-car integers, shape (N, N_I) (:data:`ces_env.physics.layout.INTS`): events and
        status written, substep counts incremented; a car with ``I_SKIP`` set is left
        alone.
    work, iwork : ndarray
        Per-car integrator workspaces, shape (N, ...), rows from
        :func:`ces_env.physics.integrator.ros2_workspace`.

    Returns
    -------
    int
        Number of cars whose integration failed (status non-zero; the other cars are still
        advanced).
    """
    return _range_dynamic(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints, work,
                          iwork)


@numba.njit(cache=True)
def step_map(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """One control period of the ``map`` fidelity (see :func:`step_dynamic`).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _range_map(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def step_linear(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """One control period of the ``linear`` fidelity (see :func:`step_dynamic`).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _range_linear(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints, work,
                         iwork)


# The parallel twins spread the cars over numba's threads in PARALLEL_CHUNKS chunks.
# Each chunk calls the cached serial range kernel (a global, so the parallel kernel can
# be cached too: a function passed as an argument into a prange body cannot, nor one that
# calls numba.get_num_threads()).
#: Chunks of a parallel batch step (numba shares them among its threads; 64 keeps up to
#: 64 threads busy and costs one scratch allocation per chunk).
PARALLEL_CHUNKS = 64


@numba.njit(cache=True, parallel=True)
def step_dynamic_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_dynamic` with the cars spread over numba's threads (large batches).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_dynamic(c * n_env // n_chunks, (c + 1) * n_env // n_chunks, y,
                                   envf, cp, vpar, static, roads, out, ints, work, iwork)
    return n_failed


@numba.njit(cache=True, parallel=True)
def step_map_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_map` with the cars spread over numba's threads (large batches).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_map(c * n_env // n_chunks, (c + 1) * n_env // n_chunks, y, envf,
                               cp, vpar, static, roads, out, ints, work, iwork)
    return n_failed


@numba.njit(cache=True, parallel=True)
def step_linear_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_linear` with the cars spread over numba's threads (large batches).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_linear(c * n_env // n_chunks, (c + 1) * n_env // n_chunks, y, envf,
                                  cp, vpar, static, roads, out, ints, work, iwork)
    return n_failed



# The ROS34PW2 twins of the six kernels above (SystemNumerics.method, docs/model.md §12):
# separate cached kernels, so that each method is compiled only when a system uses it.
@numba.njit(cache=True)
def step_dynamic_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_dynamic` with the third-order ROS34PW2 integrator.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _range_dynamic_ros3(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints,
                               work, iwork)


@numba.njit(cache=True)
def step_map_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_map` with the third-order ROS34PW2 integrator.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _range_map_ros3(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints, work,
                           iwork)


@numba.njit(cache=True)
def step_linear_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_linear` with the third-order ROS34PW2 integrator.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    return _range_linear_ros3(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints,
                              work, iwork)


@numba.njit(cache=True, parallel=True)
def step_dynamic_ros3_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_dynamic_ros3` with the cars spread over numba's threads.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic`.

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_dynamic_ros3(c * n_env // n_chunks, (c + 1) * n_env // n_chunks,
                                        y, envf, cp, vpar, static, roads, out, ints, work,
                                        iwork)
    return n_failed


@numba.njit(cache=True, parallel=True)
def step_map_ros3_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_map_ros3` with the cars spread over numba's threads.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_map_ros3(c * n_env // n_chunks, (c + 1) * n_env // n_chunks, y,
                                    envf, cp, vpar, static, roads, out, ints, work, iwork)
    return n_failed


@numba.njit(cache=True, parallel=True)
def step_linear_ros3_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_linear_ros3` with the cars spread over numba's threads.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        As for :func:`step_dynamic` (with this fidelity's states).

    Returns
    -------
    int
        Number of cars whose integration failed.
    """
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_linear_ros3(c * n_env // n_chunks, (c + 1) * n_env // n_chunks,
                                       y, envf, cp, vpar, static, roads, out, ints, work,
                                       iwork)
    return n_failed
