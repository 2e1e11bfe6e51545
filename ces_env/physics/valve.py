"""Lumped-parameter model of a CES-class two-stage, pilot-operated pressure-control valve.

The chain of cause and effect is that of physics.md §1: solenoid current -> solenoid force
on the pilot poppet -> pilot shim opening -> pilot-chamber pressure -> main-poppet force
balance -> main-stage metering -> valve inlet pressure.  Every state of physics.md §2.5 is
integrated:

=====  ==========  =========================================================  =====
index  name        meaning                                                    unit
=====  ==========  =========================================================  =====
0      i           delivered solenoid current (current-controlled driver)      A
1      x_p         pilot poppet / shim stroke (0 = closed)                     m
2      v_p         pilot poppet velocity                                       m/s
3      x_m         main poppet lift (0 = on its seat)                          m
4      v_m         main poppet velocity                                        m/s
5      p_in        valve inlet volume pressure (absolute)                      Pa
6      p_tor       toroidal volume between the two main orifices (absolute)    Pa
7      p_pc        pilot chamber pressure behind the main poppet (absolute)    Pa
=====  ==========  =========================================================  =====

Flow paths (physics.md §2.1-2.2): inlet -> inner annular orifice -> toroid -> outer
annular orifice -> outlet (paper eqs. 1-2); inlet -> feed orifice in the main poppet ->
pilot chamber -> pilot shim gap -> outlet (paper eq. 3); an optional fixed bleed from the
inlet to the outlet.  Inputs: current command [A], inflow into the inlet volume [m^3/s]
and outlet (reservoir) pressure [Pa].

All parameters live in frozen dataclasses with units, validated on construction.  Defaults
land where physics.md §2.6 puts CES-class valves; each says where it comes from: [paper],
[std] (standard or textbook value) or [est] (engineering estimate, a default to tune).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

import numba
import numpy as np

from ces_env.common.validation import (
    Bool,
    Choice,
    Int,
    ValidationError,
    ValidationTypeError,
    boolean,
    check_fields,
    check_range,
    merge_dataclass,
    real_sequence,
)
from ces_env.physics import tables as _tables
from ces_env.physics.integrator import (
    WS_HEADER,
    WS_JAC_AGE,
    check_status,
    compiled_entry,
    ros2_advance_ws,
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
    P_DELTA_C,
    P_DI,
    P_DO,
    P_DPREF,
    P_DPT,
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
    P_RHO,
    P_SOL_GAIN,
    P_SOL_GRAD,
    P_TAU_I,
    P_VIN,
    P_VPC,
    P_VSTRIBECK,
    P_VTOR,
    P_XCRIT,
    P_XI0,
    VALVE,
)

# ------------------------------------------------------------------------------------
# State, input and packed-parameter layout (kept in this file: numba's cache is keyed on
# this file, so the compiled code never sees stale indices)
# ------------------------------------------------------------------------------------
STATE_NAMES: tuple[str, ...] = ("i", "x_p", "v_p", "x_m", "v_m", "p_in", "p_tor", "p_pc")
N_STATES = 8
S_I, S_XP, S_VP, S_XM, S_VM, S_PIN, S_PTOR, S_PPC = range(8)

#: Diagnostic outputs written by the right-hand side (``aux`` vector).
AUX_NAMES: tuple[str, ...] = (
    "q_inner_m3_s", "q_outer_m3_s", "q_feed_m3_s", "q_pilot_m3_s", "q_bleed_m3_s",
    "q_out_m3_s", "f_solenoid_n", "f_pilot_pressure_n", "f_main_flow_n", "n_pilot",
    "a_eff_pilot_m2",
)
N_AUX = len(AUX_NAMES)
(A_QIN, A_QOUT, A_QFEED, A_QPIL, A_QBLEED, A_QTOTAL, A_FSOL, A_FPP, A_FFLOW, A_NPIL,
 A_AEFF) = range(N_AUX)

#: The packed valve parameters (P_* indices, N_PARAMS) are declared in
#: :data:`ces_env.physics.layout.VALVE`, with their units and sources.

#: Event bit set by the projection when a pressure was clamped at saturation.
EVENT_CAVITATION = 1

#: Inflow range [m^3/s] over which the full valve model is validated: 0-50 L/min, the
#: steady map's grid (:data:`ces_env.tools.flow_bench.DEFAULT_MAP_Q_LPM`; physics.md §2.6 puts CES
#: valves at 0-40 L/min).  The valve is uniflow: a negative inflow drives the inlet to the
#: saturation pressure and the integration to millions of substeps.
VALID_FLOW_M3_S = (0.0, 50.0 / 60000.0)
#: Inflow range [m^3/s] of the pilot stage alone (``pilot_only``), 0-5 L/min [est: the
#: paper's pilot bench and ``ces-valve bench`` run 0-3 L/min; at 20 L/min the shim is at
#: its stroke end and the pilot pressure passes 170 bar, twice what physics.md §2.6
#: expects of a pilot].
VALID_PILOT_FLOW_M3_S = (0.0, 5.0 / 60000.0)


class ModelValidityWarning(UserWarning):
    """An input outside the range a model is validated for (the result is kept)."""


# ------------------------------------------------------------------------------------
# Parameters
# ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Oil:
    """Damper oil (physics.md §2.6).

    Attributes
    ----------
    density_kg_m3 : float
        870 kg/m^3 [std: mineral damper oil 850-880].
    bulk_modulus_pa : float
        Effective bulk modulus, 1.0e9 Pa [std: 1.5 GPa for the pure oil, 0.5-1.2 GPa
        effective with entrained air and wall compliance].
    kinematic_viscosity_m2_s : float
        15e-6 m^2/s (15 cSt at 40 C) [std].
    saturation_pressure_pa : float
        1.0e4 Pa absolute [paper: the CFD's Zwart-Gerber saturation pressure].  A volume
        pressure that would fall below it is clamped there after each substep and the
        run is flagged as cavitating (physics.md §2.5); the vapour volume is not
        tracked, so while a volume is clamped its liquid mass balance is not conserved.
        (A bulk modulus that falls towards zero near saturation was tried and rejected:
        it gives the Jacobian a large positive eigenvalue, on which a linearly implicit
        method steps the wrong way.)
    """

    density_kg_m3: float = 870.0
    bulk_modulus_pa: float = 1.0e9
    kinematic_viscosity_m2_s: float = 15.0e-6
    saturation_pressure_pa: float = 1.0e4

    def __post_init__(self) -> None:
        check_fields(self, {
            "density_kg_m3": (600.0, 1200.0, False),
            "bulk_modulus_pa": (1.0e7, 3.0e9, False),
            "kinematic_viscosity_m2_s": (1.0e-7, 1.0e-3, False),
            "saturation_pressure_pa": (0.0, 1.0e5, False),
        })

    @property
    def dynamic_viscosity_pa_s(self) -> float:
        """mu = rho * nu [Pa s]."""
        return self.density_kg_m3 * self.kinematic_viscosity_m2_s


#: Default solenoid force curve [est]: the magnetic force of a proportional solenoid grows
#: about as i^2 at low current (unsaturated magnetic circuit) and about linearly towards
#: full current; 22.6 N at 1.6 A sits in the 10-60 N of physics.md §2.6.  It works against
#: the armature return spring (``PilotStage.return_spring_force_n``, 3.5 N), so the pilot
#: is held open below about 0.55 A (the soft, bleed-like end) and pressure-controlling
#: above; the curve was scaled by 22.6 / 18.5 from the previous calibration so that the
#: hard end keeps its pressure (about 48 bar at 20 L/min, 3500 N of rebound force at
#: 0.5 m/s on the default damper: physics.md §2.6 gives 3000-4000 N hardest).
_SOL_CURRENT_A = (0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)
_SOL_FORCE_N = (0.0, 0.06, 0.18, 0.43, 1.47, 4.15, 7.33, 10.87, 14.66, 18.57, 22.6, 26.27, 28.71)


@dataclass(frozen=True)
class Solenoid:
    """Proportional solenoid with a current-controlled driver (physics.md §2.5).

    Attributes
    ----------
    current_min_a, current_max_a : float
        Control range, 0.3-1.6 A [est, physics.md §2.6; 0 A is a separate fail-safe
        state in real valves, not modelled].  Commands outside it raise ValueError.
    time_constant_s : float
        First-order lag of the delivered current behind the command, 2 ms [est: 1-5 ms].
    resistance_ohm : float
        Coil resistance, 3.5 ohm [est], for the electrical power i^2 R.
    current_grid_a, force_grid_n : tuple of float
        Force-current curve, linearly interpolated (strictly increasing) [est].
    stroke_gradient_n_per_m : float
        Change of solenoid force with pilot stroke (a nearly flat proportional
        solenoid), -2000 N/m [est]: -0.2 N over 0.1 mm.
    force_gain : float
        Multiplies the force curve, 1.0 (the nominal unit) [est: the unit-to-unit spread
        of proportional solenoids and coil temperature is a few per cent; a per-car
        domain-randomisation knob, in [0.5, 1.5]].
    """

    current_min_a: float = 0.3
    current_max_a: float = 1.6
    time_constant_s: float = 2.0e-3
    resistance_ohm: float = 3.5
    current_grid_a: tuple[float, ...] = _SOL_CURRENT_A
    force_grid_n: tuple[float, ...] = _SOL_FORCE_N
    stroke_gradient_n_per_m: float = -2000.0
    force_gain: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self, {
            "force_gain": (0.5, 1.5, False),
            "current_min_a": (0.0, 5.0, False),
            "current_max_a": (0.0, 5.0, True),
            "time_constant_s": (1.0e-5, 0.1, False),
            "resistance_ohm": (0.01, 100.0, False),
            "stroke_gradient_n_per_m": (-1.0e6, 1.0e6, False),
        })
        if self.current_max_a <= self.current_min_a:
            raise ValidationError(
                "Solenoid.current_max_a", self.current_max_a,
                f"must exceed current_min_a = {self.current_min_a!r} A")
        # strictly increasing: a monotone force curve keeps the p-Q family ordered by current
        ig = real_sequence("Solenoid.current_grid_a", self.current_grid_a, 0.0, 100.0,
                           min_len=2, increasing=True)
        fg = real_sequence("Solenoid.force_grid_n", self.force_grid_n, 0.0, 1.0e4,
                           min_len=2, increasing=True)
        if len(ig) != len(fg):
            raise ValidationError("Solenoid.force_grid_n", self.force_grid_n,
                                  f"must have as many points as current_grid_a ({len(ig)})")
        object.__setattr__(self, "current_grid_a", ig)
        object.__setattr__(self, "force_grid_n", fg)
        if ig[0] > self.current_min_a or ig[-1] < self.current_max_a:
            raise ValidationError(
                "Solenoid.current_grid_a", self.current_grid_a,
                f"must cover [{self.current_min_a!r}, {self.current_max_a!r}] A; it spans "
                f"[{ig[0]!r}, {ig[-1]!r}] A")

    def force(self, current_a: np.ndarray | float) -> np.ndarray:
        """Solenoid force at zero stroke [N] for a delivered current [A]."""
        return self.force_gain * np.interp(current_a, self.current_grid_a, self.force_grid_n)


@dataclass(frozen=True)
class PilotStage:
    """Pilot poppet, shim spring and pilot gap (physics.md §2.2, 2.3, 2.6).

    The solenoid and the shim preload push the poppet closed; the pilot-chamber pressure
    on the effective shim area A*(x) pushes it open.

    Attributes
    ----------
    seat_radius_m : float
        Inner radius R1 of the shim/seat overlap, 1.25 mm [est: seat 1.5-4 mm diameter].
    overlap_outer_radius_m : float
        Outer radius R2 of the overlap, 1.6 mm [est]; the long overlap makes the laminar
        gap of paper eq. 4.
    max_stroke_m : float
        Stroke end, 0.3 mm [est: 0.05-0.5 mm].
    moving_mass_kg : float
        Poppet + shim + armature, 3 g [est: physics.md §2.6 gives 2-20 g; a light
        plunger armature].  With the normally-open pilot the current step up ends with
        the pilot cracking open against a fast pressure rise, and its inertia sets part
        of the overshoot: 8 g (the previous default) with 100 N s/m gives 85-100 %, 3 g
        with 40 N s/m 19-42 % (0.3 -> 1.6 A at 5-20 L/min).
    shim_rate_n_per_m : float
        Shim spring rate, 16 N/mm [est: 5-50 N/mm].  At the softest current the solenoid
        force is small and the shim alone holds the pilot pressure (a shim relief valve
        at about 0.1 mm of stroke), so its rate sets the soft-end pilot pressure: 16 N/mm
        gives about 4 bar at the softest setting's pilot flow (20 N/mm: about 5 bar, and
        0.05 m/s rebound forces above 250 N).
    shim_preload_n : float
        Shim force at zero stroke, 0.1 N [est]: a nearly flat, just-seated shim.
    return_spring_force_n : float
        Armature return spring, 3.5 N [est], pushing the pilot poppet *open* against the
        solenoid (proportional pilot valves carry one; it is what makes the valve's
        softest setting a current-controlled bleed).  The net closing preload at zero
        stroke is ``shim_preload + F_sol(i) - return_spring``: negative below about
        0.55 A, where the shim rests off its seat by ``-net / shim_rate`` (0.18 mm at
        0.3 A) and the pilot path (feed orifice -> pilot chamber -> open pilot gap) keeps
        the pilot chamber near the outlet pressure, so the balanced main poppet opens at
        almost no pressure: the low-speed bleed of physics.md §3 *Low-speed bleed*,
        set by the current.  A larger value softens the soft end (4.5 N: about 0.5 bar at
        2 L/min instead of 0.6) but lengthens the pilot's closing stroke and so the
        current step up (t63 20 ms at 4.5 N with 1000 N s/m of pilot damping).
    viscous_damping_n_s_per_m : float
        Armature damping, 40 N s/m [est]: the armature (about 10 mm diameter) moves in
        an oil-filled chamber with a generous exchange path (a 0.6 mm x 1.5 mm capillary
        gives ``c = A^2 * 128 mu L / (pi d^4)`` of about 40 N s/m).  It sets how fast
        the normally-open pilot closes on a current step up (1000 N s/m: t63 about 20 ms)
        and how much the pressure overshoots when the pilot cracks (the damping resists
        its opening: 60 N s/m gives 40-50 %).  Too little destabilises the pilot-main
        loop at the hard settings: with 3 g, 25 N s/m begins a limit cycle at 1.6 A and
        2-8 L/min; at the default the least damped linear mode has a damping ratio of
        0.26 (450 Hz, 1.6 A, 2 L/min; 0.10 for the standard variant).  A test checks the
        linearised valve's eigenvalues over the current-flow envelope at the default.
    coulomb_friction_n : float
        Coulomb friction of the armature guide, 0.15 N [est]; the paper names friction
        hysteresis as its remaining error.  Used when ``ValveParams.friction`` is True.
    discharge_coefficient : float
        Turbulent Cq of the gap, 0.7 [std]; used by the standard variant and for the
        turbulent limit of the coupled tables.
    velocity_coefficient : float
        Cv of the jet, 0.98 [std], for the standard flow force.
    jet_angle_deg : float
        Constant jet angle of the standard variant, 69 deg [std: the classic sharp-edged
        poppet value].
    """

    seat_radius_m: float = 1.25e-3
    overlap_outer_radius_m: float = 1.6e-3
    max_stroke_m: float = 0.3e-3
    moving_mass_kg: float = 3.0e-3
    shim_rate_n_per_m: float = 1.6e4
    shim_preload_n: float = 0.1
    return_spring_force_n: float = 3.5
    viscous_damping_n_s_per_m: float = 40.0
    coulomb_friction_n: float = 0.15
    discharge_coefficient: float = 0.7
    velocity_coefficient: float = 0.98
    jet_angle_deg: float = 69.0

    def __post_init__(self) -> None:
        check_fields(self, {
            "seat_radius_m": (1.0e-4, 1.0e-2, True),
            "overlap_outer_radius_m": (1.0e-4, 2.0e-2, True),
            "max_stroke_m": (1.0e-6, 5.0e-3, True),
            "moving_mass_kg": (1.0e-4, 0.2, True),
            "shim_rate_n_per_m": (0.0, 1.0e6, False),
            "shim_preload_n": (0.0, 100.0, False),
            "return_spring_force_n": (0.0, 100.0, False),
            "viscous_damping_n_s_per_m": (0.0, 1.0e3, False),
            "coulomb_friction_n": (0.0, 20.0, False),
            "discharge_coefficient": (0.05, 1.0, False),
            "velocity_coefficient": (0.5, 1.0, False),
            "jet_angle_deg": (0.0, 90.0, False),
        })
        if self.overlap_outer_radius_m <= self.seat_radius_m:
            raise ValidationError(
                "PilotStage.overlap_outer_radius_m", self.overlap_outer_radius_m,
                f"must exceed seat_radius_m = {self.seat_radius_m!r} m")

    @property
    def seat_area_m2(self) -> float:
        """pi R1^2 [m^2]."""
        return math.pi * self.seat_radius_m**2


@dataclass(frozen=True)
class MainStage:
    """Main poppet with two annular orifices in series (physics.md §2.1, 2.6).

    Attributes
    ----------
    inner_seat_diameter_m, outer_seat_diameter_m : float
        Diameters of the inner and outer metering edges, 10 and 12 mm [est: main seat
        8-16 mm]; the toroid lies between them.
    back_diameter_m : float
        Diameter of the poppet's back face in the pilot chamber, 12 mm [est]; with the
        inner seat it sets the area ratio that amplifies the pilot pressure.
    max_lift_m : float
        1.0 mm [est: 0.5-2 mm]; the softest setting reaches it near 35 L/min (about
        0.8 m/s of rebound), above which the valve acts as a fixed orifice.
    moving_mass_kg : float
        5 g [est: 2-15 g].
    spring_rate_n_per_m, spring_preload_n : float
        Main spring, 20 N/mm with 0.2 N preload [est].  The rate is above the 0.5-10 N/mm
        of a coil spring (physics.md §2.6): it stands for a light clamped disc stack on
        the main poppet, as in damper valves.  With the pilot open (the soft end) the
        poppet is a spring-loaded blow-off whose lift grows with flow, about 0.5 mm at
        20 L/min, so the softest force rises with velocity (3 bar at 21 L/min, about
        290 N of rebound force at 0.5 m/s: physics.md §2.6 gives 200-400 N); 25 N/mm
        gives about 3.4 bar, 100 N/mm (the previous calibration) 10 bar.  A softer spring
        lengthens the closing stroke on a current step up (20 N/mm: t63 about 9 ms).
        The small preload keeps the soft cracking pressure under 0.02 bar on the
        balanced poppet (see ``inner_edge_offset_m``).
    viscous_damping_n_s_per_m : float
        400 N s/m [est]: squeeze film under the poppet's back face and in the close
        guide clearance; the squeeze film of a 12 mm disc, ``3 pi mu R^4 / (2 h^3)``, is
        about 400 N s/m at a 60 um film (it grows as h^-3 towards the seat), modelled as
        a constant.  Less damping speeds the current step up but raises its overshoot
        (with the heavier 8 g pilot: 300 N s/m t63 9.2 ms, overshoot 180 %; 400: 8.9 ms,
        100 %; 500: 11 ms, 80 %).
    coulomb_friction_n : float
        Guide friction, 0.3 N [est]; used when ``ValveParams.friction`` is True.
    x_crit_m : float
        Laminar/turbulent transition lift of eq. 2, 1.0e-6 m [paper].
    cq_inf : float
        Constant von Mises coefficient of the standard variant, 0.7 [std].
    velocity_coefficient, jet_angle_deg : float
        Cv = 0.98 and 69 deg for the standard flow force [std].
    feed_orifice_diameter_m : float
        Feed orifice from the inlet into the pilot chamber, 1.4 mm [est: physics.md §2.6
        gives 0.5-1.2 mm; this is above it].  The main poppet can close only as fast as
        the feed fills the pilot chamber behind it, and on a current step up from the
        soft end the inlet pressure is low, so the feed sets the closing time: 1.0 mm
        gives t63 about 14 ms, 1.4 mm 9 ms.  A larger feed passes more pilot flow at the
        soft end and so raises the softest pressure (1.6 mm: 4.0 bar at 21 L/min instead
        of 3.2).
    feed_discharge_coefficient : float
        0.7 [std].
    bleed_diameter_m : float
        Fixed bleed from the inlet to the outlet in parallel with the main stage, 0.6 mm
        [est]; 0 disables it.  It carries the flow of the hard settings below their
        cracking pressure, so the force goes to zero with velocity at every current
        (laminar, ``dp ~ Q``, below about 1 bar: see ``bleed_critical_flow_number``).  It
        cannot be much larger: at the hard currents it would carry the whole flow up to
        2-3 L/min, and the 1:20 hard/soft force ratio at low speed would be lost.  The
        low-speed softness of the softest setting comes from the open pilot (see
        ``PilotStage.return_spring_force_n``), not from this bleed.
    bleed_discharge_coefficient : float
        Turbulent Cq_max of the bleed, 0.7 [std].
    bleed_critical_flow_number : float
        lambda_crit of the bleed's laminar-turbulent blend, 1000 [std, physics.md §2.1]:
        ``Q = Cq_max tanh(2 lambda / lambda_crit) A sqrt(2 dp / rho)`` with the flow
        number ``lambda = (d / nu) sqrt(2 dp / rho)``, so the bleed is laminar
        (``Q ~ dp``) at small drops (below about 1 bar for 0.6 mm in 15 cSt oil) and a
        sharp-edged orifice at large ones.  A very small value gives the turbulent law at
        every drop.
    inner_edge_offset_m : float
        Stand-off of the inner metering edge from its land with the poppet seated,
        0.03 mm [est]: only the outer edge seals, as in a two-edge poppet machined so
        that one edge seats.  The toroid then stays at the inlet pressure while the
        poppet is closed, the poppet is pressure-balanced (inlet on the outer seat area
        against the pilot chamber on the back face of equal diameter) and it cracks at
        the pilot pressure instead of 1.44 times it.  This removes the cracking hump
        and the history-dependent steady states of the previous calibration (0 mm:
        1.0 A gives 20 bar at 2 L/min and 17 bar at 4 L/min), giving the smooth
        characteristic the paper credits to the toroid (Pelosi et al. 2013, §2).
    """

    inner_seat_diameter_m: float = 10.0e-3
    outer_seat_diameter_m: float = 12.0e-3
    back_diameter_m: float = 12.0e-3
    max_lift_m: float = 1.0e-3
    moving_mass_kg: float = 5.0e-3
    spring_rate_n_per_m: float = 2.0e4
    spring_preload_n: float = 0.2
    viscous_damping_n_s_per_m: float = 400.0
    coulomb_friction_n: float = 0.3
    x_crit_m: float = 1.0e-6
    cq_inf: float = 0.7
    velocity_coefficient: float = 0.98
    jet_angle_deg: float = 69.0
    feed_orifice_diameter_m: float = 1.4e-3
    feed_discharge_coefficient: float = 0.7
    bleed_diameter_m: float = 0.6e-3
    bleed_discharge_coefficient: float = 0.7
    bleed_critical_flow_number: float = 1000.0
    inner_edge_offset_m: float = 3.0e-5

    def __post_init__(self) -> None:
        check_fields(self, {
            "inner_seat_diameter_m": (1.0e-3, 0.05, True),
            "outer_seat_diameter_m": (1.0e-3, 0.05, True),
            "back_diameter_m": (1.0e-3, 0.06, True),
            "max_lift_m": (1.0e-5, 0.01, True),
            "moving_mass_kg": (1.0e-4, 0.5, True),
            "spring_rate_n_per_m": (0.0, 1.0e6, False),
            "spring_preload_n": (0.0, 500.0, False),
            "viscous_damping_n_s_per_m": (0.0, 1.0e4, False),
            "coulomb_friction_n": (0.0, 50.0, False),
            "x_crit_m": (1.0e-9, 1.0e-3, True),
            "cq_inf": (0.05, 1.0, False),
            "velocity_coefficient": (0.5, 1.0, False),
            "jet_angle_deg": (0.0, 90.0, False),
            "feed_orifice_diameter_m": (1.0e-5, 5.0e-3, True),
            "feed_discharge_coefficient": (0.05, 1.0, False),
            "bleed_diameter_m": (0.0, 5.0e-3, False),
            "bleed_discharge_coefficient": (0.05, 1.0, False),
            "bleed_critical_flow_number": (1.0, 1.0e5, False),
            "inner_edge_offset_m": (0.0, 1.0e-3, False),
        })
        if self.outer_seat_diameter_m <= self.inner_seat_diameter_m:
            raise ValidationError(
                "MainStage.outer_seat_diameter_m", self.outer_seat_diameter_m,
                f"must exceed inner_seat_diameter_m = {self.inner_seat_diameter_m!r} m")
        if self.back_diameter_m < self.outer_seat_diameter_m:
            raise ValidationError(
                "MainStage.back_diameter_m", self.back_diameter_m,
                f"must be at least outer_seat_diameter_m = {self.outer_seat_diameter_m!r} m "
                "(the back face covers the poppet)")


@dataclass(frozen=True)
class Volumes:
    """Control volumes at zero lift (physics.md §2.5-2.6) [m^3].

    Attributes
    ----------
    inlet_m3 : float
        Valve inlet gallery, 2 cm^3 [est: ~2 cm^3].
    toroid_m3 : float
        Toroid between the main orifices, 0.3 cm^3 [est].
    pilot_chamber_m3 : float
        Behind the main poppet, 0.2 cm^3 [est: ~0.2 cm^3].
    """

    inlet_m3: float = 2.0e-6
    toroid_m3: float = 0.3e-6
    pilot_chamber_m3: float = 0.2e-6

    def __post_init__(self) -> None:
        check_fields(self, {
            "inlet_m3": (1.0e-9, 1.0e-3, True),
            "toroid_m3": (1.0e-10, 1.0e-4, True),
            "pilot_chamber_m3": (1.0e-10, 1.0e-4, True),
        })


@dataclass(frozen=True)
class Numerics:
    """Model regularisations and solver settings (not physics; each is an estimate).

    Attributes
    ----------
    contact_stiffness_n_per_m : float
        Penalty stiffness of seats and stroke ends, 1e8 N/m [est]: under 1 um of
        penetration at the valve's largest seat forces.  The hard limits of physics.md
        §2.5 are modelled as stiff, damped one-sided contacts so that one smooth
        right-hand side serves both the compiled integrator and the Radau reference.
    contact_damping_ratio : float
        Damping of the contact, 0.7 of critical [est].
    contact_damping_depth_m : float
        Penetration over which the contact damping ramps in, 1e-7 m [est], so that the
        contact force is continuous.
    friction_velocity_m_s : float
        Velocity scale of the regularised Coulomb friction ``Fc tanh(v / v_s)``,
        1e-3 m/s [est].
    pressure_regularisation_pa : float
        Below this pressure drop the orifice laws turn linear (laminar), 1e3 Pa [est];
        keeps dQ/d(dp) finite at zero drop.
    max_substep_s : float
        Largest internal substep of the ROS2 integrator, 1e-3 s (one control period); the
        error control shortens it wherever the dynamics need.  At steady state one
        substep per period suffices (L-stable ROS2 with the exact Jacobian); 5e-4 s gave
        the same NRMSE against Radau and 13 % more substeps on a current step.
    rtol, atol : float
        Local error tolerance of the substep control (relative, and absolute in units of
        each state's typical magnitude), 3e-3: against a Radau reference at rtol 1e-10
        this gives about 0.3 % NRMSE of inlet pressure and main lift on a 0.3 -> 1.6 A
        current step (the tests require 1 %).  5e-3 (the default before issue 9) gives
        0.6 % on the calibrated valve (1.0 % with the heavier pilot of its first
        calibration), whose step up is harder to follow (the open pilot closes, the main
        poppet overshoots), for 25 % less cost; see ``benchmarks/valve_step_cost.py``.
    jacobian_max_age : int
        Accepted substeps between Jacobian refreshes, 10 (see
        :func:`ces_env.physics.integrator.ros2_advance_ws`, which carries the Jacobian from one
        control period to the next): a fresh one after each rejected substep and at
        least every 10 substeps.
    """

    contact_stiffness_n_per_m: float = 1.0e8
    contact_damping_ratio: float = 0.7
    contact_damping_depth_m: float = 1.0e-7
    friction_velocity_m_s: float = 1.0e-3
    pressure_regularisation_pa: float = 1.0e3
    max_substep_s: float = 1.0e-3
    rtol: float = 3.0e-3
    atol: float = 3.0e-3
    jacobian_max_age: int = 10

    def __post_init__(self) -> None:
        check_fields(self, {"jacobian_max_age": Int(1, 1000)})
        check_fields(self, {
            "contact_stiffness_n_per_m": (1.0e4, 1.0e12, False),
            "contact_damping_ratio": (0.0, 10.0, False),
            "contact_damping_depth_m": (1.0e-10, 1.0e-4, True),
            "friction_velocity_m_s": (1.0e-6, 1.0, True),
            "pressure_regularisation_pa": (1.0, 1.0e5, False),
            "max_substep_s": (1.0e-7, 1.0e-2, True),
            "rtol": (1.0e-10, 0.1, True),
            "atol": (1.0e-10, 0.1, True),
        })


def _default_pilot_x_grid(max_stroke_m: float) -> np.ndarray:
    """Stroke grid dense at small openings, where the laminar x^3 law lives."""
    return np.concatenate(([0.0], np.geomspace(2.0e-7, max_stroke_m, 60)))


DATA_DIR = Path(__file__).resolve().parents[1] / "data"
DEFAULT_PILOT_TABLE_CSV = DATA_DIR / "pilot_table_coupled.csv"
DEFAULT_MAIN_TABLE_CSV = DATA_DIR / "main_table_coupled.csv"


def make_default_tables(
    oil: Oil | None = None, pilot: PilotStage | None = None, main: MainStage | None = None
) -> tuple[_tables.LiftTable, _tables.LiftTable]:
    """Regenerate the shipped coupled-variant tables from geometry (illustrative)."""
    oil = oil or Oil()
    pilot = pilot or PilotStage()
    main = main or MainStage()
    pt = _tables.pilot_table_from_geometry(
        _default_pilot_x_grid(pilot.max_stroke_m),
        pilot.seat_radius_m,
        pilot.overlap_outer_radius_m,
        oil.dynamic_viscosity_pa_s,
        oil.density_kg_m3,
        pilot.discharge_coefficient,
        source="illustrative (laminar+turbulent gap model shaped like Pelosi et al. 2013 "
        "Fig. 15/18; not CFD data)",
    )
    mt = _tables.main_table_illustrative(main.max_lift_m)
    return pt, mt


@dataclass(frozen=True)
class ValveParams:
    """All parameters of the CES valve model.

    Attributes
    ----------
    oil, solenoid, pilot, main, volumes, numerics : dataclasses
        See each class.
    variant : {"coupled", "standard"}
        Flow model (physics.md §2.4): ``"coupled"`` uses lift-dependent tables (the
        paper's 1D-3D model); ``"standard"`` constant coefficients and jet angles (a 1D
        tool out of the box).
    friction : bool
        Switches the Coulomb friction of both poppets on (default) or off; only True or
        False (``"no"`` is refused, not read as on).
    pilot_table, main_table : LiftTable or None
        Tables of the coupled variant; None loads the shipped illustrative defaults
        (``ces_env/data/*_table_coupled.csv``).  Ignored by the standard variant, whose
        tables are derived from the constant coefficients.
    """

    oil: Oil = field(default_factory=Oil)
    solenoid: Solenoid = field(default_factory=Solenoid)
    pilot: PilotStage = field(default_factory=PilotStage)
    main: MainStage = field(default_factory=MainStage)
    volumes: Volumes = field(default_factory=Volumes)
    numerics: Numerics = field(default_factory=Numerics)
    variant: Literal["coupled", "standard"] = "coupled"
    friction: bool = True
    pilot_table: _tables.LiftTable | None = None
    main_table: _tables.LiftTable | None = None

    def __post_init__(self) -> None:
        check_fields(self, {"variant": Choice(("coupled", "standard")), "friction": Bool()})
        for name, cls in (("oil", Oil), ("solenoid", Solenoid), ("pilot", PilotStage),
                          ("main", MainStage), ("volumes", Volumes), ("numerics", Numerics)):
            if not isinstance(getattr(self, name), cls):
                raise ValidationTypeError(
                    f"ValveParams.{name}", getattr(self, name),
                    f"must be a {cls.__name__} (or a dict of its fields passed to "
                    "ValveParams().replace)")
        for name, kind in (("pilot_table", "pilot"), ("main_table", "main")):
            tab = getattr(self, name)
            if tab is not None and (not isinstance(tab, _tables.LiftTable) or tab.kind != kind):
                raise ValidationTypeError(f"ValveParams.{name}", tab,
                                          f"must be a LiftTable of kind '{kind}' or None")
        if self.variant == "coupled":  # the lift tables must cover the strokes
            self._check_table_strokes(
                self.pilot_table or _load_default(DEFAULT_PILOT_TABLE_CSV),
                self.main_table or _load_default(DEFAULT_MAIN_TABLE_CSV))

    def _check_table_strokes(self, pt: _tables.LiftTable, mt: _tables.LiftTable) -> None:
        """ValidationError unless the tables reach the pilot stroke and the main lift."""
        for tab, given, stroke, what in (
                (pt, self.pilot_table, self.pilot.max_stroke_m, "pilot max_stroke_m"),
                (mt, self.main_table, self.main.max_lift_m, "main max_lift_m")):
            if tab.x_m[-1] < stroke * (1.0 - 1e-9):
                path = (f"ValveParams.{tab.kind}_table" if given is not None else
                        "ValveParams." + what.replace(" ", "."))
                raise ValidationError(path, given if given is not None else stroke, (
                    f"does not fit: the {tab.kind} table ({tab.source}) ends at x = "
                    f"{tab.x_m[-1]:.6g} m, short of the {what} = {stroke:.6g} m; extend the "
                    "table or shorten the stroke"))

    def replace(self, **changes: object) -> ValveParams:
        """A copy with fields replaced; nested dataclasses by ``{"pilot": {...}}`` dicts.

        Unknown keys raise ValueError (no silently ignored settings).
        """
        return merge_dataclass(self, changes)

    def tables(self) -> tuple[_tables.LiftTable, _tables.LiftTable]:
        """The (pilot, main) tables the model uses for this variant."""
        if self.variant == "standard":
            p, m = self.pilot, self.main
            pt = _tables.pilot_table_standard(
                _default_pilot_x_grid(p.max_stroke_m), p.seat_radius_m,
                self.oil.density_kg_m3, p.discharge_coefficient, p.velocity_coefficient,
                p.jet_angle_deg,
            )
            mt = _tables.main_table_standard(
                np.linspace(0.0, m.max_lift_m, 3), m.cq_inf, m.velocity_coefficient,
                m.jet_angle_deg,
            )
            return pt, mt
        pt = self.pilot_table or _load_default(DEFAULT_PILOT_TABLE_CSV)
        mt = self.main_table or _load_default(DEFAULT_MAIN_TABLE_CSV)
        self._check_table_strokes(pt, mt)
        return pt, mt


_DEFAULT_CACHE: dict[Path, _tables.LiftTable] = {}


def _load_default(path: Path) -> _tables.LiftTable:
    if path not in _DEFAULT_CACHE:
        _DEFAULT_CACHE[path] = _tables.load_table(path)
    return _DEFAULT_CACHE[path]


# ------------------------------------------------------------------------------------
# Compiled physics
# ------------------------------------------------------------------------------------
@numba.njit(cache=True)
def interp1(x, grid, values):
    """Linear interpolation on an increasing grid, constant beyond its ends."""
    lo, w = interval(x, grid)
    return values[lo] + w * (values[lo + 1] - values[lo])


@numba.njit(cache=True)
def interval(x, grid):
    """Index ``lo`` and weight ``w`` of ``x`` on an increasing grid (constant beyond ends).

    ``values[lo] + w * (values[lo + 1] - values[lo])`` equals :func:`interp1`; one search
    serves every column of a table (the pilot and main tables have 3 and 4 columns over the
    same lift).  Bisection: 6 probes on the 61-point default pilot grid, a few ns.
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
    """sign(dp) sqrt(|dp|), turned linear below ``dp_t`` (smooth, odd) [Pa^0.5]."""
    return dp / math.sqrt(math.sqrt(dp * dp + dp_t * dp_t))


@numba.njit(cache=True)
def laminar_turbulent(dp, b):
    """``sign(dp) sqrt(|dp|) tanh(b sqrt(|dp|))`` [Pa^0.5]: the flow-number orifice law.

    Times ``Cq_max A sqrt(2 / rho)`` it is ``Q = Cq_max tanh(2 lambda / lambda_crit) A
    sqrt(2 |dp| / rho)`` with ``lambda = (d / nu) sqrt(2 |dp| / rho)`` (physics.md §2.1
    [std]) when ``b = 2 d sqrt(2 / rho) / (nu lambda_crit)``: laminar (``b dp``) at small
    drops, the turbulent ``sqrt(dp)`` at large ones; smooth and odd, no regularisation.
    """
    u = math.sqrt(abs(dp))
    return math.copysign(u * math.tanh(b * u), dp)


@numba.njit(cache=True)
def laminar_turbulent_slope(dp, b):
    """d/d(dp) of :func:`laminar_turbulent`: ``(tanh(b u) / u + b sech^2(b u)) / 2``."""
    u = math.sqrt(abs(dp))
    if b * u < 1.0e-6:
        return b
    th = math.tanh(b * u)
    return 0.5 * (th / u + b * (1.0 - th * th))


@numba.njit(cache=True)
def signed_power(r, n, r_t):
    """sign(r) |r|^n, turned linear below ``r_t`` (smooth, odd)."""
    return r * (r * r + r_t * r_t) ** (0.5 * (n - 1.0))


@numba.njit(cache=True)
def stop_force(x, v, x_max, k_c, c_c, delta):
    """Force of the seat (x < 0) and stroke end (x > x_max) contacts, + = opening [N]."""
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


# ``_nrt=False`` on the three hot functions below: they never allocate, and without numba's
# runtime they skip the reference counting of their array arguments (an atomic
# increment and decrement per array and call, which numba's pruning pass does not remove
# in a function with this many branches).  That alone cut the right-hand side from about
# 280 to 85 ns on the project's 2-core machine.  Adding an allocation here fails to
# compile rather than misbehave.
@numba.njit(cache=True, _nrt=False)
def valve_core(y, off, i_cmd, q_in, p_out, p, px, ptab, mx, mtab, si, sf, dydt, aux):
    """Valve derivatives for the 8 states at ``y[off:off+8]``, written to ``dydt``.

    Equations (physics.md §2; paper eqs. 1-6):

    * solenoid driver: ``di/dt = (i_cmd - i) / tau`` (§2.5);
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
    dydt[off + S_I] = (i_cmd - i) / p[P_TAU_I]
    xp_pos = min(max(xp, 0.0), p[P_PIL_XMAX])
    f_sol = p[P_SOL_GAIN] * interp1(i, si, sf) + p[P_SOL_GRAD] * xp_pos

    # --- pilot stage (tables over stroke)
    jp, wp = interval(xp_pos, px)
    q_ref = ptab[0, jp] + wp * (ptab[0, jp + 1] - ptab[0, jp])
    n_pil = ptab[1, jp] + wp * (ptab[1, jp + 1] - ptab[1, jp])
    a_eff = ptab[2, jp] + wp * (ptab[2, jp + 1] - ptab[2, jp])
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
    """d/d(dp) of :func:`signed_sqrt`: ``(dp^2/2 + dp_t^2) / (dp^2 + dp_t^2)^(5/4)``."""
    s = dp * dp + dp_t * dp_t
    return (0.5 * dp * dp + dp_t * dp_t) / (s * math.sqrt(math.sqrt(s)))


@numba.njit(cache=True)
def stop_force_slopes(x, v, x_max, k_c, c_c, delta):
    """Partial derivatives (d/dx, d/dv) of :func:`stop_force`."""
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
    jac[ri, ri] = -1.0 / p[P_TAU_I]
    x_max_p = p[P_PIL_XMAX]
    xp_pos = min(max(xp, 0.0), x_max_p)
    dpos_p = 1.0 if 0.0 < xp < x_max_p else 0.0
    js, ws, inv_s = interval_slope(i, si)
    dfsol_di = p[P_SOL_GAIN] * (sf[js + 1] - sf[js]) * inv_s
    dfsol_dxp = p[P_SOL_GRAD] * dpos_p

    # --- pilot stage
    jp, wp, inv_p = interval_slope(xp_pos, px)
    q_ref = ptab[0, jp] + wp * (ptab[0, jp + 1] - ptab[0, jp])
    n_pil = ptab[1, jp] + wp * (ptab[1, jp + 1] - ptab[1, jp])
    a_eff = ptab[2, jp] + wp * (ptab[2, jp + 1] - ptab[2, jp])
    dq_ref = (ptab[0, jp + 1] - ptab[0, jp]) * inv_p * dpos_p
    dn_pil = (ptab[1, jp + 1] - ptab[1, jp]) * inv_p * dpos_p
    da_eff = (ptab[2, jp + 1] - ptab[2, jp]) * inv_p * dpos_p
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
def valve_jacobian(t, y, args, jac):
    """Analytic Jacobian of :func:`valve_rhs`, for the integrator's ``ros2_advance_ws``."""
    u, p, px, ptab, mx, mtab, si, sf, aux = args
    valve_core_jacobian(y, 0, u[B_ICMD], u[B_QIN], u[B_POUT], p, px, ptab, mx, mtab, si, sf, jac)


@numba.njit(cache=True, _nrt=False)
def valve_rhs(t, y, args, dydt):
    """Right-hand side of the valve on a flow bench; ``args`` from :class:`ValveModel`.

    ``args = (u, p, px, ptab, mx, mtab, si, sf, aux)`` with ``u = [i_cmd, q_in, p_out]``.
    """
    u, p, px, ptab, mx, mtab, si, sf, aux = args
    valve_core(y, 0, u[B_ICMD], u[B_QIN], u[B_POUT], p, px, ptab, mx, mtab, si, sf, dydt, aux)


@numba.njit(cache=True, _nrt=False)
def valve_project(y, args):
    """Clamp the three pressures at saturation; returns EVENT_CAVITATION if any was."""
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
    """Flow-bench run of :func:`valve_rhs` with the analytic :func:`valve_jacobian` (see
    :func:`_valve_run`), on one fresh integrator workspace."""
    work = np.zeros(WS_HEADER + 2 * N_STATES * N_STATES + 8 * N_STATES)
    work[WS_JAC_AGE] = 1.0e18
    iwork = np.zeros(N_STATES, dtype=np.int64)
    return _valve_run(valve_rhs, valve_project, valve_jacobian, y, t0, dt, i_cmd, q_in,
                      p_out, p, px, ptab, mx, mtab, si, sf, yscale, h_max, atol, rtol,
                      jac_max_age, out_states, out_aux, stats, work, iwork)


@numba.njit(inline="always")
def _valve_run(rhs, project, jacobian, y, t0, dt, i_cmd, q_in, p_out, p, px, ptab, mx, mtab,
               si, sf, yscale, h_max, atol, rtol, jac_max_age, out_states, out_aux, stats,
               work, iwork):
    """Advance the valve over ``len(i_cmd)`` control periods of ``dt`` (inputs held).

    ``rhs``, ``project`` and ``jacobian`` are :func:`valve_rhs`, :func:`valve_project` and
    the Jacobian routine of :func:`ces_env.physics.integrator.ros2_advance_ws` (None: finite
    differences); this body is inlined into the cached :func:`valve_run` (a cached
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
        status, t_end = ros2_advance_ws(rhs, project, jacobian, t, y, dt, h_max, args,
                                        yscale, atol, rtol, jac_max_age, stats, work, iwork)
        if status != 0:
            return status, t_end, k
        t = t0 + (k + 1) * dt
        rhs(t, y, args, dydt)
        for j in range(N_STATES):
            out_states[k, j] = y[j]
        for j in range(N_AUX):
            out_aux[k, j] = aux[j]
    return 0, t, i_cmd.shape[0]


# ------------------------------------------------------------------------------------
# Python front end
# ------------------------------------------------------------------------------------
@dataclass
class ValveRun:
    """Result of :meth:`ValveModel.simulate`: arrays sampled at the end of each period.

    Attributes
    ----------
    t_s : ndarray
        Time [s], shape (N,).
    states : ndarray
        Shape (N, 8), columns :data:`STATE_NAMES` (SI units).
    aux : ndarray
        Shape (N, N_AUX), columns :data:`AUX_NAMES`.
    i_cmd_a, q_in_m3_s, p_out_pa : ndarray
        Inputs held over each period.
    cavitation : bool
        True if any pressure was clamped at saturation during the run.
    substeps : int
        Accepted ROS2 substeps.
    max_substeps_per_period : int
        Most substeps (accepted and rejected) one control period took (0: not counted).
    validity : tuple of str
        Why the run left the range the model is validated for, one sentence per reason
        (empty: it did not); also issued as a :class:`ModelValidityWarning`.
    """

    t_s: np.ndarray
    states: np.ndarray
    aux: np.ndarray
    i_cmd_a: np.ndarray
    q_in_m3_s: np.ndarray
    p_out_pa: np.ndarray
    cavitation: bool
    substeps: int
    max_substeps_per_period: int = 0
    validity: tuple[str, ...] = ()

    @property
    def valid(self) -> bool:
        """True when every input stayed inside the model's validated range."""
        return not self.validity

    def state(self, name: str) -> np.ndarray:
        """One state column by name (see :data:`STATE_NAMES`)."""
        return self.states[:, STATE_NAMES.index(name)]

    def output(self, name: str) -> np.ndarray:
        """One diagnostic column by name (see :data:`AUX_NAMES`)."""
        return self.aux[:, AUX_NAMES.index(name)]

    @property
    def pressure_drop_pa(self) -> np.ndarray:
        """Valve pressure drop p_in - p_out [Pa]."""
        return self.state("p_in") - self.p_out_pa


class ValveModel:
    """The CES valve: packs :class:`ValveParams` for compiled code and integrates it.

    Parameters
    ----------
    params : ValveParams, optional
        Defaults to ``ValveParams()``.
    pilot_only : bool
        Simulate the pilot stage alone, as on the paper's pilot flow bench (§5.1): the
        inflow enters the pilot chamber and the main poppet is blocked on its seat.

    Notes
    -----
    Current commands outside ``[current_min_a, current_max_a]`` raise ValueError (the one
    rule of this model; the Gymnasium environment clips its actions before they get here,
    and documents it).  NaN or inf inputs raise ValueError.  A diverging integration
    raises :class:`ces_env.physics.integrator.IntegrationError` carrying the time and the state,
    and so does one that needs more substeps in a period than the integrator's work
    budget (:func:`ces_env.physics.integrator.work_budget`).  An inflow outside the validated
    range (:data:`VALID_FLOW_M3_S`, :data:`VALID_PILOT_FLOW_M3_S` for the pilot stage)
    is simulated but reported in :attr:`ValveRun.validity` and as a
    :class:`ModelValidityWarning`.
    """

    def __init__(self, params: ValveParams | None = None, pilot_only: bool = False) -> None:
        if params is not None and not isinstance(params, ValveParams):
            raise ValidationTypeError("params", params, "must be a ValveParams or None")
        self.params = params or ValveParams()
        self.pilot_only = boolean("pilot_only", pilot_only)
        self._run_entry = None  # compiled entry of valve_run, bound on the first simulate
        pt, mt = self.params.tables()
        self.pilot_table = pt
        self.main_table = mt
        sol = self.params.solenoid
        self.arrays = (
            self.packed,
            np.ascontiguousarray(pt.x_m),
            pt.matrix(),
            np.ascontiguousarray(mt.x_m),
            mt.matrix(),
            np.asarray(sol.current_grid_a, float),
            np.asarray(sol.force_grid_n, float),
        )

    @cached_property
    def packed(self) -> np.ndarray:
        """The flat parameter vector read by the compiled right-hand side."""
        p = VALVE.pack(valve=self.params, pilot_only=self.pilot_only,
                       dp_ref=_tables.PILOT_DP_REF_PA)
        p.setflags(write=False)
        return p

    @cached_property
    def _yscale(self) -> np.ndarray:
        return self.yscale

    @property
    def yscale(self) -> np.ndarray:
        """Typical magnitude of each state, for error control and Jacobian increments."""
        return np.array([
            1.0, self.params.pilot.max_stroke_m, 0.1, self.params.main.max_lift_m, 0.1,
            1.0e6, 1.0e6, 1.0e6,
        ])

    def check_current(self, current_a: np.ndarray | float, name: str = "current") -> None:
        """Raise ValueError unless every current is finite and inside the control range."""
        s = self.params.solenoid
        arr = np.asarray(current_a, dtype=float)
        lo, hi = s.current_min_a, s.current_max_a
        if arr.size and lo - 1e-12 <= arr.min() and arr.max() <= hi + 1e-12:
            return  # the common case in two reductions (NaN fails both comparisons)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or inf")
        bad = (arr < lo - 1e-12) | (arr > hi + 1e-12)
        if np.any(bad):
            val = arr[bad].flat[0]
            raise ValueError(f"{name} = {val:.6g} A is outside the allowed range [{lo}, {hi}] A")

    def initial_state(self, current_a: float, p_out_pa: float = 1.0e5) -> np.ndarray:
        """Valve at rest: poppets on their seats, pressures at the outlet pressure."""
        self.check_current(current_a, "current_a")
        y = np.zeros(N_STATES)
        y[S_I] = current_a
        y[S_PIN] = y[S_PTOR] = y[S_PPC] = p_out_pa
        return y

    def derivatives(self, y: np.ndarray, i_cmd: float, q_in: float, p_out: float,
                    t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Right-hand side and diagnostics at one state (for analysis and the reference)."""
        dydt = np.zeros(N_STATES)
        aux = np.zeros(N_AUX)
        args = (np.array([i_cmd, q_in, p_out], float), *self.arrays, aux)
        valve_rhs(t, np.asarray(y, float), args, dydt)
        return dydt, aux

    def simulate(self, i_cmd_a, q_in_m3_s, p_out_pa=1.0e5, dt_s: float = 1.0e-3,
                 y0: np.ndarray | None = None) -> ValveRun:
        """Integrate with the compiled ROS2 path; inputs are held over each period ``dt_s``.

        Parameters
        ----------
        i_cmd_a : array_like
            Current command per period [A], shape (N,).
        q_in_m3_s : array_like
            Inflow into the valve inlet per period [m^3/s], shape (N,) or scalar.
        p_out_pa : array_like
            Outlet pressure per period [Pa abs], shape (N,) or scalar.
        dt_s : float
            Control period [s].
        y0 : ndarray, optional
            Initial state; defaults to :meth:`initial_state` at the first command.
        """
        i_cmd, q_in, p_out = _inputs(i_cmd_a, q_in_m3_s, p_out_pa)
        self.check_current(i_cmd, "i_cmd_a")
        check_range("dt_s", dt_s, 1.0e-6, 1.0, lo_open=True)
        y = self.initial_state(float(i_cmd[0]), float(p_out[0])) if y0 is None else np.array(
            y0, dtype=float)
        if y.shape != (N_STATES,) or not np.all(np.isfinite(y)):
            raise ValueError(f"y0 must be {N_STATES} finite values, got {y0!r}")
        n = i_cmd.shape[0]
        validity = self.flow_validity(q_in)
        for reason in validity:
            warnings.warn(reason, ModelValidityWarning, stacklevel=2)
        out_states = np.zeros((n, N_STATES))
        out_aux = np.zeros((n, N_AUX))
        stats = np.zeros(5, dtype=np.int64)  # stats[4]: most substeps of one period
        nu = self.params.numerics
        args = (y, 0.0, float(dt_s), i_cmd, q_in, p_out, *self.arrays, self._yscale,
                float(nu.max_substep_s), float(nu.atol), float(nu.rtol),
                int(nu.jacobian_max_age), out_states, out_aux, stats)
        if self._run_entry is None:
            self._run_entry = compiled_entry(valve_run, args)
        status, t_fail, k = self._run_entry(*args)
        check_status(status, t_fail, y, STATE_NAMES, duration_s=float(dt_s),
                     h_max_s=float(nu.max_substep_s), rtol=float(nu.rtol),
                     atol=float(nu.atol))
        return ValveRun(
            t_s=dt_s * np.arange(1, n + 1), states=out_states, aux=out_aux, i_cmd_a=i_cmd,
            q_in_m3_s=q_in, p_out_pa=p_out, cavitation=bool(stats[3] & EVENT_CAVITATION),
            substeps=int(stats[0]), max_substeps_per_period=int(stats[4]),
            validity=validity,
        )

    def flow_validity(self, q_in_m3_s) -> tuple[str, ...]:
        """Why inflows [m^3/s] leave the validated range, one sentence per reason.

        Parameters
        ----------
        q_in_m3_s : array_like
            Inflows into the valve inlet (into the pilot chamber with ``pilot_only``).

        Returns
        -------
        tuple of str
            Empty when every flow lies in :data:`VALID_FLOW_M3_S` (the full valve) or
            :data:`VALID_PILOT_FLOW_M3_S` (the pilot stage alone).
        """
        q = np.asarray(q_in_m3_s, float)
        lo, hi = VALID_PILOT_FLOW_M3_S if self.pilot_only else VALID_FLOW_M3_S
        what = "the pilot stage alone" if self.pilot_only else "the valve"
        out = []
        if q.size and q.min() < lo:
            out.append(f"q_in_m3_s reaches {q.min() * 60000.0:.4g} L/min, below the "
                       f"validated {lo * 60000.0:g} L/min of {what}: the valve is uniflow "
                       "(a negative inflow empties the inlet to the saturation pressure); "
                       "results are outside the model's validity")
        if q.size and q.max() > hi * (1.0 + 1e-9):
            out.append(f"q_in_m3_s reaches {q.max() * 60000.0:.4g} L/min, above the "
                       f"validated {hi * 60000.0:g} L/min of {what}: results are outside the "
                       "model's validity (its pressures grow far beyond a real valve's)")
        return tuple(out)

    def simulate_reference(self, i_cmd_a, q_in_m3_s, p_out_pa=1.0e5, dt_s: float = 1.0e-3,
                           y0: np.ndarray | None = None, rtol: float = 1e-9,
                           atol_scale: float = 1e-9) -> ValveRun:
        """The same problem solved by ``scipy.integrate.solve_ivp(method="Radau")``.

        Each control period is one ``solve_ivp`` call with the inputs held, tolerances
        ``rtol`` and ``atol = atol_scale * yscale``; slow, for tests and benchmarks.
        """
        from scipy.integrate import solve_ivp

        i_cmd, q_in, p_out = _inputs(i_cmd_a, q_in_m3_s, p_out_pa)
        self.check_current(i_cmd, "i_cmd_a")
        y = self.initial_state(float(i_cmd[0]), float(p_out[0])) if y0 is None else np.array(
            y0, dtype=float)
        n = i_cmd.shape[0]
        out_states = np.zeros((n, N_STATES))
        out_aux = np.zeros((n, N_AUX))
        atol = atol_scale * self.yscale
        psat = self.params.oil.saturation_pressure_pa
        for k in range(n):
            def fun(t, yy, k=k):
                return self.derivatives(yy, i_cmd[k], q_in[k], p_out[k], t)[0]
            sol = solve_ivp(fun, (k * dt_s, (k + 1) * dt_s), y, method="Radau", rtol=rtol,
                            atol=atol)
            if not sol.success:
                check_status(1, k * dt_s, y, STATE_NAMES)
            y = sol.y[:, -1].copy()
            out_states[k] = y
            out_aux[k] = self.derivatives(y, i_cmd[k], q_in[k], p_out[k])[1]
        return ValveRun(
            t_s=dt_s * np.arange(1, n + 1), states=out_states, aux=out_aux, i_cmd_a=i_cmd,
            q_in_m3_s=q_in, p_out_pa=p_out,
            cavitation=bool(np.any(out_states[:, S_PIN:] <= psat)),
            substeps=0,
        )


def _inputs(i_cmd_a, q_in_m3_s, p_out_pa) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    i_cmd = np.atleast_1d(np.asarray(i_cmd_a, dtype=float))
    if i_cmd.ndim != 1 or i_cmd.size == 0:
        raise ValueError(f"i_cmd_a must be a non-empty 1-D array, got shape {i_cmd.shape}")
    n = i_cmd.size
    out = [np.ascontiguousarray(i_cmd)]
    for name, val in (("q_in_m3_s", q_in_m3_s), ("p_out_pa", p_out_pa)):
        if isinstance(val, float | int) and not isinstance(val, bool):
            if not math.isfinite(val):
                raise ValueError(f"{name} contains NaN or inf")
            out.append(np.full(n, float(val)))
            continue
        arr = np.asarray(val, dtype=float)
        arr = np.full(n, float(arr)) if arr.ndim == 0 else np.ascontiguousarray(arr)
        if arr.shape != (n,):
            raise ValueError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
        if not np.isfinite(arr.sum()) and not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or inf")
        out.append(arr)
    if out[2].min() <= 0.0:
        raise ValueError("p_out_pa must be positive (absolute pressure) [Pa]")
    return out[0], out[1], out[2]
