"""The coupled quarter car, uniflow damper and CES valve: one physics for every env.

State vector (deviations from static equilibrium on a flat road, physics.md §4)::

    y[0:4] = z_s, z_s', z_u, z_u'                         [m, m/s, m, m/s]
    dynamic:       y[4:12] = the 8 valve states of ces_env.physics.valve (i, x_p, v_p, x_m, v_m,
                             p_in, p_tor, p_pc) -- p_in is the rebound-chamber pressure
    map / linear:  y[4]    = effective current i_eff [A], a first-order lag of the
                             command (time constant identified from the valve step)

The road height ``z_r(s)`` is read at the distance ``s = s0 + V t`` inside the
right-hand side, so it is resolved within each control period.  All fidelities are
advanced by the one compiled kernel :func:`step_batch` over a batch of N cars (N = 1 for
the single environment), with the adaptive ROS2 integrator of
:mod:`ces_env.physics.integrator`.  Nothing here knows about Gymnasium.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numba
import numpy as np

from ces_env.common.validation import (
    Real,
    ValidationTypeError,
    boolean,
    check_fields,
    check_range,
    integer,
)
from ces_env.physics import damper as _d
from ces_env.physics.car import QuarterCarParams
from ces_env.physics.damper import DamperParams, check_fidelity
from ces_env.physics.integrator import (
    WS_H_LU,
    WS_H_NEXT,
    WS_JAC_AGE,
    check_status,
    compiled_entry,
    ros2_advance_ws,
    ros2_workspace,
)
from ces_env.physics.layout import (  # the packed vectors: names, units and sources there
    C_AANN,
    C_AP,
    C_AR,
    C_BUMP,
    C_COMPRESS,
    C_CRACK_BC,
    C_CRACK_PC,
    C_CSTOP,
    C_CT,
    C_DYNO_AMP,
    C_DYNO_OMEGA,
    C_FD0,
    C_G_LEAK,
    C_K_BC,
    C_K_PAR,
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
    I_JACOBIANS,
    I_REJECTED,
    I_SKIP,
    I_STATUS,
    N_F,
    N_I,
    N_NUM,
    N_OUT,
    N_PARAMS,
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
    OUTPUT_NAMES,
    P_AI,
    P_DPREF,
    P_PSAT,
    P_VIN,
    VALVE,
)
from ces_env.physics.valve import (
    EVENT_CAVITATION,
    S_I,
    S_PIN,
    S_PPC,
    S_PTOR,
    S_XM,
    ValveModel,
    ValveParams,
    interp1,
    signed_sqrt,
    valve_core,
)
from ces_env.physics.valve import N_STATES as N_VALVE
from ces_env.physics.valve import STATE_NAMES as VALVE_STATE_NAMES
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
EVENT_NAMES = {EV_CAVITATION: "cavitation", EV_BUMP_STOP: "bump_stop",
               EV_REBOUND_STOP: "rebound_stop", EV_LIFTOFF: "tyre_liftoff",
               EV_GAS_BOTTOMED: "gas_bottomed"}


# ------------------------------------------------------------------------------------
# Compiled physics.  The right-hand sides and their helpers never allocate and are
# compiled with ``_nrt=False`` (no reference counting of their many array arguments: see
# the note in ces_env/valve.py); an allocation added to them fails at compile time.
# ------------------------------------------------------------------------------------
@numba.njit(cache=True, _nrt=False)
def _road(t, u, road):
    """Road height [m], its time derivative [m/s] and the distance [m] at time t."""
    s = u[F_S0] + u[F_SPEED] * t
    h, slope = road_height_and_slope(s, u[F_RSTART], u[F_RDX], road)
    return h, slope * u[F_SPEED], s


@numba.njit(cache=True, _nrt=False)
def damper_forces(defl, rate, p_reb, w, f_lin, linear, cp, p_res):
    """Uniflow routing of physics.md §3 at a deflection, rate and rebound pressure.

    ``p_res`` is the reservoir gas pressure at ``defl`` (:func:`ces_env.physics.damper.
    gas_pressure_abs`, computed once by the caller).
    Returns ``(f_hyd, f_gas, f_stop, p_res, p_reb, p_comp)``: the hydraulic rod force
    (gas included; + resists extension), the gas part of it, the end-stop force [N], the
    reservoir, rebound- and compression-chamber pressures [Pa abs].  ``linear``: the
    viscous ``f_lin`` replaces the chambers.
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
    f_stop = _d.end_stop_force(defl, rate, cp[C_BUMP], cp[C_REB], cp[C_KSTOP], cp[C_PROG],
                               cp[C_CSTOP])
    return f_hyd, f_gas, f_stop, p_res, p_r, p_comp


@numba.njit(cache=True, _nrt=False)
def _car(t, y, u, cp, road, p_reb, rate_w, f_lin, linear, dydt, aux, p_res):
    """Car, tyre and damper routing shared by all fidelities (physics.md §3-4).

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
    a_s = -f_susp / cp[C_MS]
    a_u = (f_susp - f_t) / cp[C_MU]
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
def rhs_dynamic(t, y, args, dydt):
    """Car + damper + the full valve ODE (physics.md §2-4)."""
    u, cp, vp, px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, road, vaux, aux = args
    defl, rate = _kinematics(t, y, cp)
    w = _d.rebound_weight(rate, cp[C_VBLEND])
    p_reb = y[N_CAR + S_PIN]
    p_res = _d.gas_pressure_abs(defl, cp[C_PRES0], cp[C_VG0], cp[C_NPOLY], cp[C_AR])
    _car(t, y, u, cp, road, p_reb, w, 0.0, False, dydt, aux, p_res)
    q_kin = _d.valve_flow(rate, cp[C_AANN], cp[C_AR], w)
    q_par = cp[C_K_PAR] * signed_sqrt(p_reb - p_res, 1.0e3)
    # laminar piston leak, rebound only (DamperParams.piston_leak_conductance_m3_s_pa)
    q_par += w * cp[C_G_LEAK] * max(p_reb - aux[O_PCOMP], 0.0)
    valve_core(y, N_CAR, u[F_CMD], q_kin - q_par, p_res, vp, px, ptab, mx, mtab, si, sf,
               dydt, vaux)
    if cp[C_COMPRESS] != 0.0:
        v_valve = vp[P_VIN] + vp[P_AI] * y[N_CAR + S_XM]
        v_ch = cp[C_VREB] + (1.0 - w) * cp[C_VCOMP]
        dydt[N_CAR + S_PIN] *= v_valve / (v_valve + v_ch)
    aux[O_Q] = q_kin
    aux[O_CUR] = y[N_CAR + S_I]
    aux[O_XP] = y[N_CAR + 1]
    aux[O_XM] = y[N_CAR + S_XM]
    aux[O_PTOR] = y[N_CAR + S_PTOR]
    aux[O_PPC] = y[N_CAR + S_PPC]


@numba.njit(cache=True, _nrt=False)
def rhs_map(t, y, args, dydt):
    """Car + damper with the steady valve map at a lagged current."""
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
    """Car with a viscous damper c(i_eff) v plus the gas spring (no hydraulics)."""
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
    return ev


@numba.njit(cache=True, _nrt=False)
def project_dynamic(y, args):
    """Clamp the valve pressures at saturation and flag events (see EVENT_NAMES)."""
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
    """Flag events for the map and linear fidelities (nothing to clamp)."""
    return _flags(y, args[1], args[15])




def pack_valve(arrays: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Pack the valve arrays ``(p, px, ptab, mx, mtab, si, sf)`` into one buffer.

    Returns ``(vbuf, vidx)``: the concatenated values and, per array, its start offset
    followed by the row counts of the two tables (so the kernel call has few arguments:
    numba's dispatch costs about 0.15 us per argument).
    """
    p, px, ptab, mx, mtab, si, sf = (np.ascontiguousarray(a, float) for a in arrays)
    parts = (p, px, ptab.ravel(), mx, mtab.ravel(), si, sf)
    offs = np.cumsum([0] + [a.size for a in parts])
    vidx = np.concatenate((offs, [ptab.shape[0], mtab.shape[0]])).astype(np.int64)
    return np.concatenate(parts), vidx


def pack_maps(mi, mq, mdp, lc) -> tuple[np.ndarray, np.ndarray]:
    """Pack the reduced-valve arrays (map currents, flows, drops, c(i)) like :func:`pack_valve`."""
    parts = tuple(np.ascontiguousarray(a, float).ravel() for a in (mi, mq, mdp, lc))
    offs = np.cumsum([0] + [a.size for a in parts])
    return np.concatenate(parts), np.asarray(offs, np.int64)


def pack_static(num, yscale, vbuf, vidx, mbuf, midx) -> np.ndarray:
    """The read-only kernel data in one float buffer (layout read by :func:`_step_batch`)."""
    if vidx.size != 10 or midx.size != 5 or num.size != N_NUM:
        raise ValueError("pack_static: unexpected index layout")
    return np.ascontiguousarray(np.concatenate(
        (num, yscale, vidx.astype(float), midx.astype(float), vbuf, mbuf)))


@numba.njit(inline="always")
def _advance_cars(rhs, project, lo, hi, y, envf, cp, vpar, static, roads, out, ints, work,
                  iwork):
    """Advance cars ``lo..hi-1`` by one control period ``dt`` (inputs held).

    ``rhs``/``project`` are one fidelity's pair (:func:`rhs_dynamic` and
    :func:`project_dynamic`, ...).  This generic body is inlined into the cached kernels
    (:func:`step_dynamic`, :func:`step_map`, :func:`step_linear` and their ``_parallel``
    twins): a cached numba function must not take functions as arguments (its on-disk
    index would hold references to dispatchers of a past process, and saving a new
    signature then fails).  ``y`` (N, n) and ``envf`` (N, N_F: command, road position,
    speed, time) are updated in place; ``out`` (N, N_OUT) receives the outputs at the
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
    dt = num[NUM_DT]
    h_max = num[NUM_HMAX]
    atol = num[NUM_ATOL]
    rtol = num[NUM_RTOL]
    jac_age = int(num[NUM_JAC_AGE])
    dydt = np.zeros(n)
    vaux = np.zeros(16)
    stats = np.zeros(4, dtype=np.int64)
    n_failed = 0
    for j in range(lo, hi):
        if ints[j, I_SKIP] != 0:
            continue
        u = envf[j]
        aux = out[j]
        args = (u, cp[j], vpar[j], px, ptab, mx, mtab, si, sf, mi, mq, mdp, lc, roads[j],
                vaux, aux)
        for k in range(4):
            stats[k] = 0
        yj = y[j]
        st, tf = ros2_advance_ws(rhs, project, None, u[F_T], yj, dt, h_max, args, yscale,
                                 atol, rtol, jac_age, stats, work[j], iwork[j])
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
    return n_failed


@numba.njit(cache=True)
def _range_dynamic(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``dynamic`` fidelity (see :func:`_advance_cars`)."""
    return _advance_cars(rhs_dynamic, project_dynamic, lo, hi, y, envf, cp, vpar, static,
                         roads, out, ints, work, iwork)


@numba.njit(cache=True)
def _range_map(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``map`` fidelity (see :func:`_advance_cars`)."""
    return _advance_cars(rhs_map, project_reduced, lo, hi, y, envf, cp, vpar, static,
                         roads, out, ints, work, iwork)


@numba.njit(cache=True)
def _range_linear(lo, hi, y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """Cars ``lo..hi-1`` of the ``linear`` fidelity (see :func:`_advance_cars`)."""
    return _advance_cars(rhs_linear, project_reduced, lo, hi, y, envf, cp, vpar, static,
                         roads, out, ints, work, iwork)


@numba.njit(cache=True)
def step_dynamic(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """One control period of the ``dynamic`` fidelity for a batch (see :func:`_advance_cars`)."""
    return _range_dynamic(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints, work,
                          iwork)


@numba.njit(cache=True)
def step_map(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """One control period of the ``map`` fidelity (see :func:`_advance_cars`)."""
    return _range_map(0, y.shape[0], y, envf, cp, vpar, static, roads, out, ints, work, iwork)


@numba.njit(cache=True)
def step_linear(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """One control period of the ``linear`` fidelity (see :func:`_advance_cars`)."""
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
    """:func:`step_dynamic` with the cars spread over numba's threads (large batches)."""
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_dynamic(c * n_env // n_chunks, (c + 1) * n_env // n_chunks, y,
                                   envf, cp, vpar, static, roads, out, ints, work, iwork)
    return n_failed


@numba.njit(cache=True, parallel=True)
def step_map_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_map` with the cars spread over numba's threads (large batches)."""
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_map(c * n_env // n_chunks, (c + 1) * n_env // n_chunks, y, envf,
                               cp, vpar, static, roads, out, ints, work, iwork)
    return n_failed


@numba.njit(cache=True, parallel=True)
def step_linear_parallel(y, envf, cp, vpar, static, roads, out, ints, work, iwork):
    """:func:`step_linear` with the cars spread over numba's threads (large batches)."""
    n_env = y.shape[0]
    n_chunks = min(n_env, PARALLEL_CHUNKS)
    n_failed = 0
    for c in numba.prange(n_chunks):
        n_failed += _range_linear(c * n_env // n_chunks, (c + 1) * n_env // n_chunks, y, envf,
                                  cp, vpar, static, roads, out, ints, work, iwork)
    return n_failed


# ------------------------------------------------------------------------------------
# Python front end
# ------------------------------------------------------------------------------------
#: Batches at least this large use the ``prange`` kernels by default (below it, starting
#: numba's thread pool costs more than it saves).
PARALLEL_MIN_CARS = 64
#: Damper fields a car may change alone with the ``map`` and ``linear`` fidelities (they
#: enter only the car's parameter row, not the batch's maps).
REDUCED_FREE_DAMPER_FIELDS = frozenset(f"damper.{n}" for n in (
    "gas_pressure_pa", "gas_volume_m3", "gas_polytropic_index", "bump_clearance_m",
    "rebound_clearance_m", "stop_rate_n_per_m", "stop_progression_m",
    "stop_damping_n_s_per_m"))
#: Valve fields a car may change alone with ``dynamic`` (scalars of the packed vector
#: that no lift table depends on; oil density is not one: the standard variant's pilot
#: table is computed with it).
PER_CAR_VALVE_FIELDS = frozenset(f"valve.{n}" for n in (
    "oil.bulk_modulus_pa", "oil.kinematic_viscosity_m2_s", "solenoid.time_constant_s",
    "solenoid.force_gain", "solenoid.stroke_gradient_n_per_m", "pilot.moving_mass_kg",
    "pilot.shim_rate_n_per_m", "pilot.shim_preload_n", "pilot.return_spring_force_n",
    "pilot.viscous_damping_n_s_per_m", "pilot.coulomb_friction_n", "main.moving_mass_kg",
    "main.spring_rate_n_per_m", "main.spring_preload_n", "main.viscous_damping_n_s_per_m",
    "main.coulomb_friction_n", "main.feed_orifice_diameter_m",
    "main.feed_discharge_coefficient", "main.bleed_diameter_m",
    "main.bleed_discharge_coefficient", "main.bleed_critical_flow_number",
    "volumes.inlet_m3", "volumes.toroid_m3", "volumes.pilot_chamber_m3"))


def check_per_car_field(path: str, fidelity: str) -> None:
    """ValueError when ``fidelity`` cannot give one car of a batch its own ``path``.

    ``path`` is a dotted field (``car.*``, ``damper.*``, ``valve.<group>.*``); see
    :meth:`QuarterCarSystem.set_car_params` for what each fidelity allows and why.
    """
    if path.startswith("valve."):
        if fidelity != "dynamic":
            raise ValueError(f"{path} cannot differ per car with fidelity = {fidelity!r}: the "
                             "steady valve map is made once for the batch (use 'dynamic')")
        if path not in PER_CAR_VALVE_FIELDS:
            raise ValueError(f"{path} cannot differ per car (the batch shares the valve's "
                             f"tables); allowed: {sorted(PER_CAR_VALVE_FIELDS)}")
    elif path.startswith("damper.") and fidelity != "dynamic" \
            and path not in REDUCED_FREE_DAMPER_FIELDS:
        raise ValueError(f"{path} cannot differ per car with fidelity = {fidelity!r} (baked "
                         f"into the damper maps); allowed: {sorted(REDUCED_FREE_DAMPER_FIELDS)}"
                         " or use fidelity='dynamic'")


def differing_fields(a: object, b: object, prefix: str) -> list[str]:
    """Dotted paths of the leaf fields in which two (nested) dataclasses differ."""
    from dataclasses import fields, is_dataclass

    if type(a) is not type(b):
        return [prefix]
    if not is_dataclass(a):
        return [] if a == b else [prefix]
    out: list[str] = []
    for f in fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if va is vb:
            continue
        out += differing_fields(va, vb, f"{prefix}.{f.name}")
    return out


@dataclass(frozen=True)
class SystemNumerics:
    """Integration settings of the coupled system.

    Attributes
    ----------
    physics_substep_s : float or None
        Largest integrator substep [s], in [1e-6, 0.1]; the control period must be an
        integer multiple.  None: the valve's ``Numerics.max_substep_s`` (1 ms) for
        ``dynamic`` and 1 ms for ``map`` and ``linear``, capped at the control period.
    rtol, atol : float or None
        Error tolerances of the adaptive ROS2 (see :func:`ces_env.physics.integrator.ros2_advance`),
        in [1e-12, 0.1]; None: the valve's (3e-3) for ``dynamic``, 1e-3 for ``map`` and
        ``linear``.
    """

    physics_substep_s: float | None = None
    rtol: float | None = None
    atol: float | None = None

    def __post_init__(self) -> None:
        check_fields(self, {"physics_substep_s": Real(1e-6, 0.1, optional=True),
                            "rtol": Real(1e-12, 0.1, optional=True),
                            "atol": Real(1e-12, 0.1, optional=True)})


@dataclass
class ReducedValve:
    """What the ``map`` and ``linear`` fidelities know of the valve.

    Attributes
    ----------
    currents_a, q_m3_s, dp_pa : ndarray
        The steady map p(Q, i) (:func:`ces_env.tools.flow_bench.steady_map`).
    lag_time_constant_s : float
        First-order lag of the effective current, the t63 of the valve's pressure step
        response 0.3 -> 1.6 A at 10 L/min (:func:`ces_env.tools.flow_bench.step_response`).
    damping_n_s_per_m : ndarray
        ``c(i)`` of the ``linear`` fidelity: least-squares slope through the origin of the
        ``map`` damper force (gas force removed) over piston velocities in
        ``[-fit_velocity, +fit_velocity]``, per map current.
    fit_velocity_m_s : float
        0.5 m/s [est: the velocity at which physics.md §2.6 quotes damper forces].
    damper_dp_pa : ndarray, shape (2 I, Q)
        What the ``map`` fidelity reads: the rebound-chamber pressure above the reservoir
        against the kinematic valve flow ``Q`` (physics.md §3), with the damper's passive
        paths solved in (:func:`ces_env.physics.damper.parallel_split_drop`).  Rows ``0..I-1``:
        compression (the valve and the optional parallel orifice); rows ``I..2I-1``:
        rebound (also the laminar piston leak, which sees the valve drop plus the base
        check's).  Solving the split once here instead of in every right-hand side keeps
        the map fidelity at one bilinear read per stroke.
    """

    currents_a: np.ndarray
    q_m3_s: np.ndarray
    dp_pa: np.ndarray
    lag_time_constant_s: float
    damping_n_s_per_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fit_velocity_m_s: float = 0.5
    damper_dp_pa: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


_REDUCED_CACHE: dict[tuple, ReducedValve] = {}


def reduced_valve(valve_params: ValveParams, damper: DamperParams,
                  cache_dir=None) -> ReducedValve:
    """Steady map, identified lag and c(i) for a valve in a damper (memoised per process)."""
    from ces_env.tools.flow_bench import map_currents_a, params_hash, steady_map, step_response

    key = (params_hash(valve_params), damper, str(cache_dir))
    if key in _REDUCED_CACHE:
        return _REDUCED_CACHE[key]
    # the map spans the valve's own current range (the default grid is 0.3-1.6 A in 0.1 A
    # steps): a reduced model must honour a configured range, not clip to the default
    smap = steady_map(valve_params, currents_a=map_currents_a(valve_params.solenoid),
                      cache_dir=cache_dir)
    step = step_response(valve_params, i_from_a=float(smap.currents_a[0]),
                         i_to_a=float(smap.currents_a[-1]), q_lpm=10.0)
    if not math.isfinite(step.t63_s) or step.t63_s <= 0:
        raise ValueError(f"valve step response has no finite t63 ({step.t63_s!r} s)")
    red = ReducedValve(currents_a=np.ascontiguousarray(smap.currents_a, float),
                       q_m3_s=np.ascontiguousarray(smap.q_m3_s, float),
                       dp_pa=np.ascontiguousarray(smap.dp_pa, float),
                       lag_time_constant_s=float(step.t63_s))
    red.damper_dp_pa = damper_side_maps(damper, red, valve_params.oil.density_kg_m3)
    v = np.linspace(-red.fit_velocity_m_s, red.fit_velocity_m_s, 41)
    c = np.empty(red.currents_a.size)
    for k, cur in enumerate(red.currents_a):
        f = map_damper_force(damper, red, v, float(cur))
        c[k] = float(np.dot(f, v) / np.dot(v, v))
    red.damping_n_s_per_m = c
    _REDUCED_CACHE[key] = red
    return red


def damper_side_maps(damper: DamperParams, reduced: ReducedValve,
                     density_kg_m3: float) -> np.ndarray:
    """The stacked compression and rebound maps of :attr:`ReducedValve.damper_dp_pa` [Pa].

    At each node ``(i, Q)`` of the valve map, with ``Q`` the kinematic valve flow:
    compression ``dp`` solves ``Q_valve(dp) + K_par sqrt(dp) = Q``; rebound ``dp``
    solves ``Q_valve(dp) + K_par sqrt(dp) + G (dp + dp_bc) = Q`` with the base-check drop
    ``dp_bc`` at its flow ``A_p Q / (A_p - A_r)`` (physics.md §3, docs/low-speed-and-
    soft-end.md).
    """
    cp = pack_car_damper(QuarterCarParams(), damper, reduced.lag_time_constant_s,
                         density_kg_m3)
    mi, mq, mdp = reduced.currents_a, reduced.q_m3_s, reduced.dp_pa
    out = np.empty((2 * mi.size, mq.size))
    ratio = cp[C_AP] / cp[C_AANN]
    for a, cur in enumerate(mi):
        for b, q in enumerate(mq):
            out[a, b] = _d.parallel_split_drop(q, cur, mi, mq, mdp, cp[C_K_PAR], 0.0, 0.0)
            dp_bc = _d.check_drop(ratio * q, cp[C_CRACK_BC], cp[C_K_BC], cp[C_QKNEE], 1.0)
            out[mi.size + a, b] = _d.parallel_split_drop(q, cur, mi, mq, mdp, cp[C_K_PAR],
                                                         cp[C_G_LEAK], dp_bc)
    return np.ascontiguousarray(out)


def map_damper_force(damper: DamperParams, reduced: ReducedValve, velocity_m_s,
                     current_a: float, density_kg_m3: float = 870.0) -> np.ndarray:
    """Steady (``map`` fidelity) damper force at static height, gas force removed [N].

    Positive resists extension.  Evaluated by the same compiled routing as the
    simulation (:func:`_car` through :func:`rhs_map` with the lag at rest).
    """
    v = np.atleast_1d(np.asarray(velocity_m_s, float))
    cp = pack_car_damper(QuarterCarParams(), damper, reduced.lag_time_constant_s,
                         density_kg_m3, unilateral=False)
    vp = np.zeros(N_PARAMS)
    u = np.zeros(N_F)
    u[F_RDX] = 1.0
    aux = np.zeros(N_OUT)
    dydt = np.zeros(N_REDUCED)
    road = np.zeros(2)
    f = np.empty(v.size)
    cp[C_FD0] = 0.0
    empty2 = np.zeros((1, 1))
    empty1 = np.zeros(1)
    args = (u, cp, vp, empty1, empty2, empty1, empty2, empty1, empty1, reduced.currents_a,
            reduced.q_m3_s, reduced.damper_dp_pa, reduced.currents_a.copy(), road,
            np.zeros(16), aux)
    for k, vk in enumerate(v):
        y = np.array([0.0, vk, 0.0, 0.0, current_a])
        rhs_map(0.0, y, args, dydt)
        f[k] = aux[O_FD] - aux[O_FGAS]
    return f


def pack_car_damper(car: QuarterCarParams, damper: DamperParams, lag_s: float,
                    density_kg_m3: float, psat_pa: float = 1.0e4,
                    unilateral: bool | None = None) -> np.ndarray:
    """The flat parameter vector of the car and damper read by the compiled code."""
    return CAR.pack(car=car, damper=damper, lag_s=lag_s, density=density_kg_m3,
                    psat=psat_pa, unilateral=unilateral)


class QuarterCarSystem:
    """A batch of N quarter cars on their own roads, advanced one control period at a time.

    Parameters
    ----------
    car, damper, valve : parameter dataclasses
        Shared by the batch (defaults: the benchmark car, :class:`DamperParams`,
        :class:`ValveParams`).
    fidelity : {"dynamic", "map", "linear"}
        How the valve is represented (module docstring).
    control_period_s : float
        Period over which the current command is held [s], in [1e-4, 0.1] (the
        environments allow up to 0.02 s: :data:`ces_env.env.config.MAX_CONTROL_PERIOD_S`).
    n_envs : int
        Batch size, in [1, 100000].
    numerics : SystemNumerics
        Substep and tolerances.
    map_cache_dir : path, optional
        Where the steady valve map is cached (``map`` and ``linear``).
    parallel : bool, optional
        Spread the cars over numba's threads (``prange``); None: when the batch has at
        least :data:`PARALLEL_MIN_CARS` cars and numba has more than one thread.  The
        results are identical either way (each car is integrated alone).

    Notes
    -----
    Single and batched environments both hold one of these: one physics, one kernel.
    Each car may carry its own parameters (:meth:`set_car_params`).
    """

    def __init__(self, car: QuarterCarParams | None = None, damper: DamperParams | None = None,
                 valve: ValveParams | None = None, fidelity: str = "dynamic",
                 control_period_s: float = 1.0e-3, n_envs: int = 1,
                 numerics: SystemNumerics | None = None, map_cache_dir=None,
                 parallel: bool | None = None) -> None:
        self.car = QuarterCarParams() if car is None else car
        self.damper = DamperParams() if damper is None else damper
        self.valve_params = ValveParams() if valve is None else valve
        self.numerics = SystemNumerics() if numerics is None else numerics
        for name, obj, cls in (("car", self.car, QuarterCarParams),
                               ("damper", self.damper, DamperParams),
                               ("valve", self.valve_params, ValveParams),
                               ("numerics", self.numerics, SystemNumerics)):
            if not isinstance(obj, cls):
                raise ValidationTypeError(name, obj, f"must be a {cls.__name__} or None")
        self.fidelity = check_fidelity(fidelity)
        n_envs = integer("n_envs", n_envs, 1, 100000)
        dt = check_range("control_period_s", control_period_s, 1.0e-4, 0.1)
        if parallel is not None:
            parallel = boolean("parallel", parallel)
        self.dt = dt
        self.n_envs = n_envs
        vmodel = ValveModel(self.valve_params)
        self.valve_model = vmodel
        vnum = self.valve_params.numerics
        dyn = self.fidelity == "dynamic"
        sub = self.numerics.physics_substep_s
        if sub is None:
            sub = min(vnum.max_substep_s if dyn else 1.0e-3, dt)
        ratio = dt / sub
        if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
            raise ValueError(
                f"control_period_s = {dt} must be an integer multiple (>= 1) of "
                f"physics_substep_s = {sub}")
        self.physics_substep_s = float(sub)
        self.substeps_per_period = int(round(ratio))
        self.rtol = self.numerics.rtol if self.numerics.rtol is not None else (
            vnum.rtol if dyn else 1e-3)
        self.atol = self.numerics.atol if self.numerics.atol is not None else (
            vnum.atol if dyn else 1e-3)
        self.jac_max_age = vnum.jacobian_max_age
        s = self.valve_params.solenoid
        self.current_range_a = (s.current_min_a, s.current_max_a)

        if dyn:
            self.reduced = None
            lag = 1.0
            mi = np.array([0.0, 1.0])
            mq = np.array([0.0, 1.0])
            mdp = np.zeros((4, 2))  # two stacked 2 x 2 maps (unused)
            lc = np.zeros(2)
            self._rhs = rhs_dynamic
            kernels = (step_dynamic, step_dynamic_parallel)
            self.n_states = N_DYNAMIC
            self.state_names = CAR_STATE_NAMES + VALVE_STATE_NAMES
            self.yscale = np.concatenate(([0.01, 0.1, 0.01, 0.1], vmodel.yscale))
        else:
            red = reduced_valve(self.valve_params, self.damper, map_cache_dir)
            self.reduced = red
            lag = red.lag_time_constant_s
            mi, mq, mdp, lc = (red.currents_a, red.q_m3_s, red.damper_dp_pa,
                               red.damping_n_s_per_m)
            if self.fidelity == "map":
                self._rhs = rhs_map
                kernels = (step_map, step_map_parallel)
            else:
                self._rhs = rhs_linear
                kernels = (step_linear, step_linear_parallel)
            self.n_states = N_REDUCED
            self.state_names = CAR_STATE_NAMES + ("i_eff",)
            self.yscale = np.array([0.01, 0.1, 0.01, 0.1, 1.0])
        self._maps = (np.ascontiguousarray(mi, float), np.ascontiguousarray(mq, float),
                      np.ascontiguousarray(mdp, float), np.ascontiguousarray(lc, float))
        self._vbuf, self._vidx = pack_valve(vmodel.arrays)
        self._mbuf, self._midx = pack_maps(*self._maps)
        self._num = np.array([dt, self.physics_substep_s, self.atol, self.rtol,
                              float(self.jac_max_age)])
        self._static = pack_static(self._num, self.yscale, self._vbuf, self._vidx,
                                   self._mbuf, self._midx)
        self._lag_s = lag
        if parallel is None:
            parallel = self.n_envs >= PARALLEL_MIN_CARS and numba.get_num_threads() > 1
        self.parallel = bool(parallel)
        self._kernel = kernels[1] if self.parallel else kernels[0]
        row = pack_car_damper(self.car, self.damper, lag, self.valve_params.oil.density_kg_m3,
                              self.valve_params.oil.saturation_pressure_pa)
        #: per-car car and damper parameters (C_* columns of ces_env.physics.layout.CAR)
        self.cp = np.tile(row, (self.n_envs, 1))
        #: per-car valve parameters (P_* columns of ces_env.physics.layout.VALVE)
        self.vpar = np.tile(vmodel.packed, (self.n_envs, 1))
        #: each car's parameter dataclasses (set_car_params changes them)
        self.car_params: list[tuple[QuarterCarParams, DamperParams, ValveParams]] = [
            (self.car, self.damper, self.valve_params)] * self.n_envs
        self.y = np.zeros((self.n_envs, self.n_states))
        #: per-car floats (F_* columns): command, road position, speed, time
        self.envf = np.zeros((self.n_envs, N_F))
        self.envf[:, F_SPEED] = 20.0
        self.envf[:, F_RDX] = 1.0
        #: per-car integers (I_* columns): events, status, substep counts
        self.ints = np.zeros((self.n_envs, N_I), dtype=np.int64)
        self.out = np.zeros((self.n_envs, N_OUT))
        self._roads = np.zeros((self.n_envs, 2))
        work, iwork = ros2_workspace(self.n_states)
        #: per-car integrator workspaces (step size, Jacobian, LU carried across periods)
        self.work = np.tile(work, (self.n_envs, 1))
        self.iwork = np.tile(iwork, (self.n_envs, 1))
        self._entry = None
        self._kernel_args: tuple | None = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_entry"] = None  # a compiled entry point does not pickle; found again
        state["_kernel_args"] = None  # arrays in a tuple would unpickle as copies
        return state

    @property
    def t(self) -> np.ndarray:
        """Time of each car since its reset [s] (a view)."""
        return self.envf[:, F_T]

    @property
    def commands(self) -> np.ndarray:
        """Each car's current command, held over the next period [A] (a view)."""
        return self.envf[:, F_CMD]

    def bound_step(self) -> functools.partial:
        """``step(None, raise_on_failure=False)`` as a ready call on this system's arrays.

        A zero-argument callable (the compiled entry with its arguments bound) returning
        the number of failed cars, for shells that step every few microseconds.  It is
        valid while :attr:`roads` is the array it was bound to (:meth:`set_road` may
        re-allocate the store for a longer road).
        """
        args = self._kernel_arguments()
        if self._entry is None:
            self._entry = compiled_entry(self._kernel, args)
        return functools.partial(self._entry, *args)

    def _kernel_arguments(self) -> tuple:
        """The arrays the step kernels take, in their order."""
        return (self.y, self.envf, self.cp, self.vpar, self._static, self._roads, self.out,
                self.ints, self.work, self.iwork)

    def integration_settings(self) -> dict[str, float]:
        """The period and tolerances a failure message quotes
        (:func:`ces_env.physics.integrator.check_status` keywords)."""
        return {"duration_s": self.dt, "h_max_s": self.physics_substep_s, "rtol": self.rtol,
                "atol": self.atol}

    def command_and_events(self, j: int) -> tuple[float, int]:
        """Car j's command [A] of the last period and its event bits (two scalars)."""
        return float(self.envf[j, F_CMD]), int(self.ints[j, I_EVENTS])

    @property
    def status(self) -> np.ndarray:
        """Integration status of each car's last period (0: ok; a view)."""
        return self.ints[:, I_STATUS]

    @property
    def failure_time_s(self) -> np.ndarray:
        """Time of each car's last integration failure [s] (a view)."""
        return self.envf[:, F_TFAIL]

    @property
    def skip(self) -> np.ndarray:
        """Cars the next :meth:`step` leaves alone (non-zero; a view, set by the env)."""
        return self.ints[:, I_SKIP]

    @property
    def events(self) -> np.ndarray:
        """Event bits of the last period per car (see :data:`EVENT_NAMES`), a view."""
        return self.ints[:, I_EVENTS]

    @property
    def substeps(self) -> np.ndarray:
        """Accepted integrator substeps per car since construction (a view)."""
        return self.ints[:, I_ACCEPTED]

    # -- set-up ---------------------------------------------------------------------
    def set_roads(self, heights: list[np.ndarray], start_m, dx_m) -> None:
        """Give each car its road (heights on a uniform distance grid) [m]."""
        if len(heights) != self.n_envs:
            raise ValueError(f"need {self.n_envs} road profiles, got {len(heights)}")
        starts = np.broadcast_to(np.asarray(start_m, float), self.n_envs)
        dxs = np.broadcast_to(np.asarray(dx_m, float), self.n_envs)
        for j, h in enumerate(heights):
            self.set_road(j, h, float(starts[j]), float(dxs[j]))

    def set_road(self, j: int, heights: np.ndarray, start_m: float, dx_m: float) -> None:
        """Replace car j's road, keeping the others (pads or re-sizes the store).

        Beyond its last sample a road holds its end height (the store is padded with it).
        """
        h = np.asarray(heights, float)
        if h.ndim != 1 or h.size < 2 or not np.all(np.isfinite(h)):
            raise ValueError(f"road {j} heights must be a 1-D finite array of >= 2 values [m]")
        if not (math.isfinite(dx_m) and dx_m > 0):
            raise ValueError(f"road dx_m = {dx_m!r} must be finite and > 0 [m]")
        n = self._roads.shape[1]
        if h.size > n:
            grown = np.empty((self.n_envs, h.size))
            grown[:, :n] = self._roads
            grown[:, n:] = self._roads[:, -1:]
            self._roads = grown
        self._roads[j, :h.size] = h
        self._roads[j, h.size:] = h[-1]
        self.envf[j, F_RSTART] = start_m
        self.envf[j, F_RDX] = dx_m

    def set_dyno(self, j: int, amplitude_m: float, frequency_hz: float) -> None:
        """Turn car j into a damper dyno: stroke ``X sin(2 pi f t)`` imposed, car held.

        ``frequency_hz = 0`` returns it to a car.  The stroke is about the static ride
        height; ``reset`` afterwards starts the valve at rest.
        """
        if not (math.isfinite(amplitude_m) and 0.0 <= amplitude_m <= 0.2):
            raise ValueError(f"amplitude_m = {amplitude_m!r} is outside [0, 0.2] m")
        if not (math.isfinite(frequency_hz) and 0.0 <= frequency_hz <= 100.0):
            raise ValueError(f"frequency_hz = {frequency_hz!r} is outside [0, 100] Hz")
        self.cp[j, C_DYNO_AMP] = amplitude_m
        self.cp[j, C_DYNO_OMEGA] = 2 * math.pi * frequency_hz

    def static_damper_force(self) -> float:
        """Damper force at rest at static height, F_d0 (static gas force) [N]."""
        return float(self.cp[0, C_FD0])

    def reset(self, j: int, current_a: float, speed_m_s: float, distance_m: float = 0.0) -> None:
        """Put car j at static equilibrium on a flat road at distance 0 of its road.

        The car starts at rest in its static equilibrium (gravity, spring preload and the
        static gas force in balance); the valve at rest at the reservoir pressure, its
        current at ``current_a``.  The road height at the start is taken as the datum.
        """
        lo, hi = self.current_range_a
        if not (math.isfinite(current_a) and lo <= current_a <= hi):
            raise ValueError(f"current_a = {current_a!r} is outside [{lo}, {hi}] A")
        if not (math.isfinite(speed_m_s) and 0.0 <= speed_m_s <= 100.0):
            raise ValueError(f"speed_m_s = {speed_m_s!r} is outside the allowed range [0, 100]")
        self.envf[j, F_SPEED] = speed_m_s
        self.envf[j, F_S0] = distance_m
        self.envf[j, F_T] = 0.0
        self.envf[j, F_CMD] = current_a
        self.ints[j, I_EVENTS] = 0
        self.ints[j, I_STATUS] = 0
        self.work[j, WS_H_NEXT] = 0.0  # a fresh workspace: the next period starts anew
        self.work[j, WS_H_LU] = 0.0
        self.work[j, WS_JAC_AGE] = 1.0e18
        y = np.zeros(self.n_states)
        p_res0 = self.cp[j, C_PRES0]
        if self.fidelity == "dynamic":
            y[N_CAR + S_I] = current_a
            y[N_CAR + S_PIN] = y[N_CAR + S_PTOR] = y[N_CAR + S_PPC] = p_res0
        else:
            y[N_CAR] = current_a
        # the static damper force: evaluate the routing at rest (flat road, zero speed)
        self.cp[j, C_FD0] = 0.0
        self.y[j] = y
        self._evaluate(j)
        self.cp[j, C_FD0] = self.out[j, O_FD]
        # the car starts in static equilibrium on the road height where it starts
        z0, _ = road_height_and_slope(distance_m, self.envf[j, F_RSTART],
                                      self.envf[j, F_RDX], self._roads[j])
        self.y[j, 0] = self.y[j, 2] = z0
        self._evaluate(j)

    @property
    def roads(self) -> np.ndarray:
        """The road store (N, L): car j's heights on its grid, padded with the end height."""
        return self._roads

    def set_car_params(self, j: int, car: QuarterCarParams | None = None,
                       damper: DamperParams | None = None,
                       valve: ValveParams | None = None) -> None:
        """Give car j its own car, damper and valve parameters (None: keep its current).

        Takes effect at the car's next :meth:`reset`.  The ``map`` and ``linear``
        fidelities read a steady valve map and damper maps made once for the batch's
        nominal valve and damper: there a car's damper may differ from the nominal only
        in :data:`REDUCED_FREE_DAMPER_FIELDS` (gas spring and end stops) and its valve
        not at all.  With ``dynamic`` a valve may differ in
        :data:`PER_CAR_VALVE_FIELDS` (the scalar parameters of the packed vector; the
        lift tables and the solenoid curve's shape are shared by the batch).

        Raises
        ------
        ValueError
            A field that this fidelity cannot give one car alone, named with its path.
        """
        old_car, old_damper, old_valve = self.car_params[j]
        car = car or old_car
        damper = damper or old_damper
        valve = valve or old_valve
        if not isinstance(car, QuarterCarParams) or not isinstance(damper, DamperParams) \
                or not isinstance(valve, ValveParams):
            raise TypeError("set_car_params: car, damper and valve must be QuarterCarParams, "
                            "DamperParams and ValveParams")
        reduced = self.fidelity != "dynamic"
        for name in (*differing_fields(self.damper, damper, "damper"),
                     *differing_fields(self.valve_params, valve, "valve")):
            check_per_car_field(name, self.fidelity)
        fd0, amp, om = (self.cp[j, C_FD0], self.cp[j, C_DYNO_AMP], self.cp[j, C_DYNO_OMEGA])
        CAR.pack(self.cp[j], car=car, damper=damper, lag_s=self._lag_s,
                 density=valve.oil.density_kg_m3, psat=valve.oil.saturation_pressure_pa,
                 unilateral=None)
        self.cp[j, C_FD0], self.cp[j, C_DYNO_AMP], self.cp[j, C_DYNO_OMEGA] = fd0, amp, om
        if not reduced:
            VALVE.pack(self.vpar[j], valve=valve, pilot_only=False,
                       dp_ref=float(self.valve_model.packed[P_DPREF]))
        self.car_params[j] = (car, damper, valve)

    def _args(self, j: int):
        v = self.valve_model.arrays
        return (self.envf[j], self.cp[j], self.vpar[j], *v[1:], *self._maps, self._roads[j],
                np.zeros(16), self.out[j])

    def _evaluate(self, j: int) -> None:
        """Fill out[j] from the current state (no time advance)."""
        dydt = np.zeros(self.n_states)
        self._rhs(self.envf[j, F_T], self.y[j], self._args(j), dydt)

    def derivatives(self, j: int = 0) -> np.ndarray:
        """Right-hand side at car j's current state and command (for analysis)."""
        dydt = np.zeros(self.n_states)
        self._rhs(self.envf[j, F_T], self.y[j].copy(), self._args(j), dydt)
        return dydt

    # -- stepping -------------------------------------------------------------------
    def step(self, current_cmd_a: np.ndarray | None, raise_on_failure: bool = True) -> int:
        """Advance every car by one control period with the commands held [A].

        ``None`` uses the commands already in ``envf[:, F_CMD]``.  Commands must
        already be finite and inside the current range (the env clips and validates).
        Returns the number of cars whose integration failed (their ``ints[:, I_STATUS]``
        is non-zero); with ``raise_on_failure`` the first failure raises
        :class:`ces_env.physics.integrator.IntegrationError` instead.
        """
        if current_cmd_a is not None:
            self.envf[:, F_CMD] = current_cmd_a
        args = self._kernel_args
        if args is None or args[5] is not self._roads:  # set_road may grow the store
            args = self._kernel_args = self._kernel_arguments()
        if self._entry is None:
            self._entry = compiled_entry(self._kernel, args)
        n_failed = self._entry(*args)
        if n_failed and raise_on_failure:
            status = self.ints[:, I_STATUS]
            j = int(np.flatnonzero(status)[0])
            check_status(int(status[j]), float(self.envf[j, F_TFAIL]), self.y[j],
                         self.state_names, **self.integration_settings())
        return int(n_failed)

    def output(self, name: str) -> np.ndarray:
        """One output column by name (:data:`OUTPUT_NAMES`), shape (N,)."""
        return self.out[:, OUTPUT_NAMES.index(name)]

