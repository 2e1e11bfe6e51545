"""Parameters of the CES valve: the oil, the solenoid, the two stages, the volumes, numerics.

Frozen dataclasses with units, validated on construction (:mod:`ces_env.common.validation`):
:class:`Oil`, :class:`Solenoid`, :class:`PilotStage`, :class:`MainStage`, :class:`Volumes`,
:class:`Numerics` and :class:`ValveParams` that holds them with the lift tables
(:func:`make_default_tables` regenerates the shipped ones, ``ces_env/data/*_table_coupled.csv``
are loaded once per process).  Also the names and indices of the valve's states and
diagnostic outputs, which the compiled kernel (:mod:`ces_env.physics.valve.kernel`) reads as
globals: numba freezes them into the compiled code, and :mod:`ces_env.common.numba_cache`
drops the on-disk cache whenever any source file changes, so a renumbering is never served
stale.  Defaults land where docs/model.md §2.6 puts CES-class valves; each says where it comes
from: [paper], [std] (standard or textbook value) or [est] (engineering estimate, a default
to tune).  May import numpy, :mod:`ces_env.common.validation`,
:mod:`ces_env.physics.tables` and :mod:`ces_env.physics.viscosity`; no compiled code.

Why it is over 700 lines: the valve's parameter dataclasses are one idea; about 370
lines are code and the rest the documented fields, each with its unit, range and source.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from ces_env.common.validation import (
    Bool,
    Choice,
    Int,
    Real,
    ValidationError,
    ValidationTypeError,
    check_fields,
    merge_dataclass,
    real_sequence,
)
from ces_env.physics import tables as _tables
from ces_env.physics import viscosity as _visc

LPM = 1.0 / 60000.0  #: one litre per minute in m^3/s (flows are quoted in L/min)

# ------------------------------------------------------------------------------------
# State and diagnostic layout of the valve (the packed parameters, P_* indices, are
# declared in ces_env.physics.layout.VALVE, with their units and sources)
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

#: Event bit set by the projection when a pressure was clamped at saturation.
EVENT_CAVITATION = 1


# ------------------------------------------------------------------------------------
# Parameters
# ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Oil:
    """Damper oil (docs/model.md §2.6).

    Attributes
    ----------
    density_kg_m3 : float
        Density [kg/m^3], 870 kg/m^3 [std: mineral damper oil 850-880]; in [600, 1200].
    bulk_modulus_pa : float
        Effective bulk modulus [Pa], 1.0e9 Pa [std: 1.5 GPa for the pure oil, 0.5-1.2 GPa
        effective with entrained air and wall compliance]; in [1e7, 3e9].
    kinematic_viscosity_m2_s : float
        Kinematic viscosity [m^2/s], 15e-6 m^2/s (15 cSt at 40 C) [std]; in [1e-7, 1e-2]
        (the upper end reaches a cold oil: 15 cSt at 40 C is about 700 cSt at -30 C).
        Every laminar path is defined at this viscosity (docs/model.md §15).
    kinematic_viscosity_100c_m2_s : float
        Kinematic viscosity at 100 C [m^2/s], 3.8e-6 m^2/s (3.8 cSt) [est: an ISO VG 15
        mineral damper oil of viscosity index about 130; shock-absorber oils of 13-16 cSt
        at 40 C quote 3.5-6 cSt at 100 C]; in [2e-6, 1e-3].  With
        ``kinematic_viscosity_m2_s`` it defines the oil's Walther / ASTM D341 line
        (:meth:`kinematic_viscosity_at`, docs/model.md §15.1); read only when a damper
        temperature is modelled, and it must then lie below the 40 C value.
    thermal_expansion_per_k : float
        Volumetric thermal expansion coefficient alpha [1/K], 7.0e-4 1/K [std: mineral
        oils 6.5-7.5e-4 1/K]; in [0, 2e-3].  ``rho(T) = rho_40 / (1 + alpha (T - 40 C))``
        (:meth:`density_at`); read only when a damper temperature is modelled.
    saturation_pressure_pa : float
        Saturation pressure [Pa abs], 1.0e4 Pa [paper: the CFD's Zwart-Gerber saturation
        pressure]; in [0, 1e5].  A volume pressure that would fall below it is clamped there
        after each substep and the run is flagged as cavitating (docs/model.md §2.5); the
        vapour volume is not tracked, so while a volume is clamped its liquid mass balance
        is not conserved. (A bulk modulus that falls towards zero near saturation was tried
        and rejected: it gives the Jacobian a large positive eigenvalue, on which a linearly
        implicit method steps the wrong way.)
    """

    density_kg_m3: float = 870.0
    bulk_modulus_pa: float = 1.0e9
    kinematic_viscosity_m2_s: float = 15.0e-6
    saturation_pressure_pa: float = 1.0e4
    kinematic_viscosity_100c_m2_s: float = 3.8e-6
    thermal_expansion_per_k: float = 7.0e-4

    def __post_init__(self) -> None:
        check_fields(self, {
            "density_kg_m3": (600.0, 1200.0, False),
            "bulk_modulus_pa": (1.0e7, 3.0e9, False),
            "kinematic_viscosity_m2_s": (1.0e-7, 1.0e-2, False),
            "saturation_pressure_pa": (0.0, 1.0e5, False),
            "kinematic_viscosity_100c_m2_s": (2.0e-6, 1.0e-3, False),
            "thermal_expansion_per_k": (0.0, 2.0e-3, False),
        })

    @property
    def dynamic_viscosity_pa_s(self) -> float:
        """mu = rho * nu [Pa s]."""
        return self.density_kg_m3 * self.kinematic_viscosity_m2_s

    def walther_line(self) -> tuple[float, float]:
        """``(A, B)`` of the oil's ASTM D341 line through its 40 C and 100 C viscosities.

        Returns
        -------
        tuple of float
            :func:`ces_env.physics.viscosity.walther_coefficients` of
            ``(40 C, kinematic_viscosity_m2_s)`` and ``(100 C,
            kinematic_viscosity_100c_m2_s)`` [-].

        Raises
        ------
        ValidationError
            A 40 C viscosity below 2 cSt or not above the 100 C one.
        """
        try:
            return _visc.walther_coefficients(
                _visc.REFERENCE_TEMPERATURE_C, self.kinematic_viscosity_m2_s,
                _visc.UPPER_REFERENCE_TEMPERATURE_C, self.kinematic_viscosity_100c_m2_s)
        except ValidationError as exc:
            raise ValidationError(
                "Oil.kinematic_viscosity_100c_m2_s", self.kinematic_viscosity_100c_m2_s,
                f"cannot make a viscosity-temperature line with kinematic_viscosity_m2_s = "
                f"{self.kinematic_viscosity_m2_s!r} m^2/s at 40 C: {exc}") from None

    def kinematic_viscosity_at(self, temperature_c: float) -> float:
        """Kinematic viscosity at an oil temperature, Walther / ASTM D341 [m^2/s].

        Parameters
        ----------
        temperature_c : float
            Oil temperature [degC], in
            :data:`ces_env.physics.viscosity.TEMPERATURE_RANGE_C`.

        Returns
        -------
        float
            nu(T) on :meth:`walther_line` [m^2/s]; exactly ``kinematic_viscosity_m2_s``
            at 40 C.
        """
        t = _visc.check_temperature("temperature_c", temperature_c)
        if t == _visc.REFERENCE_TEMPERATURE_C:
            return self.kinematic_viscosity_m2_s
        return _visc.walther_viscosity_m2_s(t, *self.walther_line())

    def density_at(self, temperature_c: float) -> float:
        """Density at an oil temperature, constant volumetric expansion [kg/m^3].

        Parameters
        ----------
        temperature_c : float
            Oil temperature [degC], in
            :data:`ces_env.physics.viscosity.TEMPERATURE_RANGE_C`.

        Returns
        -------
        float
            ``density_kg_m3 / (1 + thermal_expansion_per_k (T - 40 C))`` [kg/m^3].
        """
        t = _visc.check_temperature("temperature_c", temperature_c)
        return _visc.expanded_density(self.density_kg_m3, self.thermal_expansion_per_k, t)

    def at_temperature(self, temperature_c: float) -> Oil:
        """The oil's values at a temperature, in the fields the model reads.

        Parameters
        ----------
        temperature_c : float
            Oil temperature [degC], in
            :data:`ces_env.physics.viscosity.TEMPERATURE_RANGE_C`.

        Returns
        -------
        Oil
            A copy whose ``kinematic_viscosity_m2_s`` and ``density_kg_m3`` hold
            :meth:`kinematic_viscosity_at` and :meth:`density_at` (the bulk modulus and
            saturation pressure are kept: their temperature dependence is not modelled,
            docs/model.md §15).  The copy is for packing: its own reference fields no
            longer describe 40 C.  At 40 C the oil itself.
        """
        t = _visc.check_temperature("temperature_c", temperature_c)
        if t == _visc.REFERENCE_TEMPERATURE_C:
            return self
        return dataclasses.replace(self, kinematic_viscosity_m2_s=self.kinematic_viscosity_at(t),
                                   density_kg_m3=self.density_at(t))


#: Default solenoid force curve [est]: the magnetic force of a proportional solenoid grows
#: about as i^2 at low current (unsaturated magnetic circuit) and about linearly towards
#: full current; 22.6 N at 1.6 A sits in the 10-60 N of docs/model.md §2.6.  It works against
#: the armature return spring (``PilotStage.return_spring_force_n``, 3.5 N), so the pilot
#: is held open below about 0.55 A (the soft, bleed-like end) and pressure-controlling
#: above; the curve was scaled by 22.6 / 18.5 from the previous calibration so that the
#: hard end keeps its pressure (about 48 bar at 20 L/min, 3500 N of rebound force at
#: 0.5 m/s on the default damper: docs/model.md §2.6 gives 3000-4000 N hardest).
_SOL_CURRENT_A = (0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)
_SOL_FORCE_N = (0.0, 0.06, 0.18, 0.43, 1.47, 4.15, 7.33, 10.87, 14.66, 18.57, 22.6, 26.27, 28.71)


@dataclass(frozen=True)
class Solenoid:
    """Proportional solenoid with a current-controlled driver (docs/model.md §2.5).

    Attributes
    ----------
    current_min_a, current_max_a : float
        Control range [A], 0.3-1.6 A [est, docs/model.md §2.6; 0 A is a separate fail-safe
        state in real valves, not modelled]; each in [0, 5], ``current_max_a`` above
        ``current_min_a``.  Commands outside it raise ValueError.
    driver : {"first_order", "voltage_limited"}
        Model of the current driver (docs/model.md §2.5), ``"first_order"`` by default:
        the delivered current follows the command through the lag ``time_constant_s``.
        ``"voltage_limited"``: a full-bridge driver whose current loop (a P loop with
        resistive feedforward, bandwidth ``current_loop_bandwidth_hz``) asks a voltage
        clipped to +-``supply_voltage_v``, and the coil obeys ``L di/dt = V - R i``; not
        the default because no driver data of the modelled valve validate it (issue 24).
    time_constant_s : float
        First-order lag of the delivered current behind the command [s], 2 ms [est: 1-5 ms];
        in [1e-5, 0.1].  Used by the ``first_order`` driver only.
    resistance_ohm : float
        Coil resistance [ohm], 3.5 ohm [est], for the electrical power i^2 R and, with the
        ``voltage_limited`` driver, the coil's R; in [0.01, 100].
    supply_voltage_v : float
        Driver supply voltage V_s [V], 13.5 V [est: a 12-14 V automotive supply]; in
        (0, 100].  The ``voltage_limited`` driver applies at most +-V_s (a full bridge, so
        a step down is driven by -V_s); it must hold the full current with headroom for
        the smooth clip: ``resistance_ohm * current_max_a <= 0.9 * supply_voltage_v``.
    inductance_h : float
        Coil inductance L [H], 10 mH [est: L/R = 2.9 ms with the 3.5 ohm coil; the
        armature position and iron saturation change it, not modelled]; in [1e-5, 10].
        ``voltage_limited`` driver only.
    current_loop_bandwidth_hz : float
        Closed-loop bandwidth f_c of the driver's current loop [Hz], 300 Hz [est: PWM
        current drivers at 1-20 kHz switching]; in (0, 1e5].  The P gain is
        ``K_p = 2 pi f_c L - R``, so the unsaturated loop has the time constant
        ``L / (R + K_p) = 1 / (2 pi f_c)``; ``K_p >= 0`` needs ``f_c >= R / (2 pi L)``
        (checked with the ``voltage_limited`` driver).
    current_grid_a, force_grid_n : tuple of float
        Force-current curve, currents [A] and forces [N], linearly interpolated [est]: the
        same number of points (two or more) in each, both strictly increasing, currents in
        [0, 100] covering the control range, forces in [0, 1e4].
    stroke_gradient_n_per_m : float
        Change of solenoid force with pilot stroke (a nearly flat proportional solenoid)
        [N/m], -2000 N/m [est]: -0.2 N over 0.1 mm; in [-1e6, 1e6].
    force_gain : float
        Multiplies the force curve [-], 1.0 (the nominal unit) [est: the unit-to-unit spread
        of proportional solenoids and coil temperature is a few per cent; a per-car
        domain-randomisation knob, in [0.5, 1.5]].
    """

    current_min_a: float = 0.3
    current_max_a: float = 1.6
    time_constant_s: float = 2.0e-3
    resistance_ohm: float = 3.5
    driver: Literal["first_order", "voltage_limited"] = "first_order"
    supply_voltage_v: float = 13.5
    inductance_h: float = 10.0e-3
    current_loop_bandwidth_hz: float = 300.0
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
            "driver": Choice(("first_order", "voltage_limited")),
            "supply_voltage_v": (0.0, 100.0, True),
            "inductance_h": (1.0e-5, 10.0, False),
            "current_loop_bandwidth_hz": (0.0, 1.0e5, True),
        })
        if self.current_max_a <= self.current_min_a:
            raise ValidationError(
                "Solenoid.current_max_a", self.current_max_a,
                f"must exceed current_min_a = {self.current_min_a!r} A")
        if self.driver == "voltage_limited":
            v_hold = self.resistance_ohm * self.current_max_a
            if v_hold > 0.9 * self.supply_voltage_v:
                raise ValidationError(
                    "Solenoid.supply_voltage_v", self.supply_voltage_v,
                    f"must be at least resistance_ohm * current_max_a / 0.9 = "
                    f"{v_hold / 0.9:.4g} V with the voltage_limited driver (it must hold "
                    f"the full current with 10 % headroom)")
            f_min = self.resistance_ohm / (2.0 * math.pi * self.inductance_h)
            if self.current_loop_bandwidth_hz < f_min:
                raise ValidationError(
                    "Solenoid.current_loop_bandwidth_hz", self.current_loop_bandwidth_hz,
                    f"must be at least R / (2 pi L) = {f_min:.4g} Hz with the "
                    f"voltage_limited driver (below it the P gain would be negative)")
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

    @property
    def current_loop_gain_ohm(self) -> float:
        """P gain of the ``voltage_limited`` driver's current loop, 2 pi f_c L - R [V/A]."""
        return 2.0 * math.pi * self.current_loop_bandwidth_hz * self.inductance_h \
            - self.resistance_ohm

    def force(self, current_a: np.ndarray | float) -> np.ndarray:
        """Solenoid force at zero stroke [N] for a delivered current [A].

        Parameters
        ----------
        current_a : float or ndarray
            Delivered current [A]; beyond the grid the curve is held at its end values.

        Returns
        -------
        ndarray
            ``force_gain`` times the interpolated :attr:`force_grid_n` [N].
        """
        return self.force_gain * np.interp(current_a, self.current_grid_a, self.force_grid_n)


@dataclass(frozen=True)
class PilotStage:
    """Pilot poppet, shim spring and pilot gap (docs/model.md §2.2, 2.3, 2.6).

    The solenoid and the shim preload push the poppet closed; the pilot-chamber pressure
    on the effective shim area A*(x) pushes it open.

    Attributes
    ----------
    seat_radius_m : float
        Inner radius R1 of the shim/seat overlap [m], 1.25 mm [est: seat 1.5-4 mm diameter];
        in (1e-4, 1e-2].
    overlap_outer_radius_m : float
        Outer radius R2 of the overlap [m], 1.6 mm [est]; the long overlap makes the laminar
        gap of paper eq. 4.  In (1e-4, 2e-2], above ``seat_radius_m``.
    max_stroke_m : float
        Stroke end [m], 0.3 mm [est: 0.05-0.5 mm]; in (1e-6, 5e-3].
    moving_mass_kg : float
        Poppet + shim + armature [kg], 3 g [est: docs/model.md §2.6 gives 2-20 g; a light
        plunger armature]; in (1e-4, 0.2].  With the normally-open pilot the current step up
        ends with the pilot cracking open against a fast pressure rise, and its inertia sets
        part of the overshoot: 8 g (the previous default) with 100 N s/m gives 85-100 %, 3 g
        with 40 N s/m 19-42 % (0.3 -> 1.6 A at 5-20 L/min).
    shim_rate_n_per_m : float
        Shim spring rate [N/m], 16 N/mm [est: 5-50 N/mm]; in [0, 1e6].  At the softest
        current the solenoid force is small and the shim alone holds the pilot pressure (a
        shim relief valve at about 0.1 mm of stroke), so its rate sets the soft-end pilot
        pressure: 16 N/mm gives about 4 bar at the softest setting's pilot flow (20 N/mm:
        about 5 bar, and 0.05 m/s rebound forces above 250 N).
    shim_preload_n : float
        Shim force at zero stroke [N], 0.1 N [est]: a nearly flat, just-seated shim; in
        [0, 100].
    return_spring_force_n : float
        Armature return spring [N], 3.5 N [est], in [0, 100], pushing the pilot poppet
        *open* against the solenoid (proportional pilot valves carry one; it is what makes
        the valve's softest setting a current-controlled bleed).  The net closing preload at
        zero stroke is ``shim_preload + F_sol(i) - return_spring``: negative below about
        0.55 A, where the shim rests off its seat by ``-net / shim_rate`` (0.18 mm at 0.3 A)
        and the pilot path (feed orifice -> pilot chamber -> open pilot gap) keeps the pilot
        chamber near the outlet pressure, so the balanced main poppet opens at almost no
        pressure: the low-speed bleed of docs/model.md §3 *Low-speed bleed*, set by the
        current.  A larger value softens the soft end (4.5 N: about 0.5 bar at 2 L/min
        instead of 0.6) but lengthens the pilot's closing stroke and so the current step up
        (t63 20 ms at 4.5 N with 1000 N s/m of pilot damping).
    viscous_damping_n_s_per_m : float
        Armature damping [N s/m], 40 N s/m [est], in [0, 1000]: the armature (about 10 mm
        diameter) moves in an oil-filled chamber with a generous exchange path (a 0.6 mm x
        1.5 mm capillary gives ``c = A^2 * 128 mu L / (pi d^4)`` of about 40 N s/m).  It
        sets how fast the normally-open pilot closes on a current step up (1000 N s/m: t63
        about 20 ms) and how much the pressure overshoots when the pilot cracks (the damping
        resists its opening: 60 N s/m gives 40-50 %).  Too little destabilises the
        pilot-main loop at the hard settings: with 3 g, 25 N s/m begins a limit cycle at
        1.6 A and 2-8 L/min; at the default the least damped linear mode has a damping ratio
        of 0.26 (450 Hz, 1.6 A, 2 L/min; 0.10 for the standard variant).  A test checks the
        linearised valve's eigenvalues over the current-flow envelope at the default.
    coulomb_friction_n : float
        Coulomb friction of the armature guide [N], 0.15 N [est], in [0, 20]; the paper
        names friction hysteresis as its remaining error.  Used when
        ``ValveParams.friction`` is True.
    discharge_coefficient : float
        Turbulent Cq of the gap [-], 0.7 [std], in [0.05, 1]; used by the standard variant
        and for the turbulent limit of the coupled tables.
    velocity_coefficient : float
        Cv of the jet [-], 0.98 [std], in [0.5, 1], for the standard flow force.
    jet_angle_deg : float
        Constant jet angle of the standard variant [deg], 69 deg [std: the classic
        sharp-edged poppet value]; in [0, 90].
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
    """Main poppet with two annular orifices in series (docs/model.md §2.1, 2.6).

    Attributes
    ----------
    inner_seat_diameter_m, outer_seat_diameter_m : float
        Diameters of the inner and outer metering edges [m], 10 and 12 mm [est: main seat
        8-16 mm]; the toroid lies between them.  Each in (1e-3, 0.05], the outer larger than
        the inner.
    back_diameter_m : float
        Diameter of the poppet's back face in the pilot chamber [m], 12 mm [est]; with the
        inner seat it sets the area ratio that amplifies the pilot pressure.  In
        (1e-3, 0.06], at least ``outer_seat_diameter_m``.
    max_lift_m : float
        Full lift [m], 1.0 mm [est: 0.5-2 mm], in (1e-5, 0.01]; the softest setting reaches
        it near 35 L/min (about 0.8 m/s of rebound), above which the valve acts as a fixed
        orifice.
    moving_mass_kg : float
        Moving mass of the main poppet [kg], 5 g [est: 2-15 g]; in (1e-4, 0.5].
    spring_rate_n_per_m, spring_preload_n : float
        Main spring rate [N/m] and preload [N], 20 N/mm with 0.2 N preload [est]; in
        [0, 1e6] and [0, 500].  The rate is above the 0.5-10 N/mm of a coil spring
        (docs/model.md §2.6): it stands for a light clamped disc stack on the main poppet, as
        in damper valves.  With the pilot open (the soft end) the poppet is a spring-loaded
        blow-off whose lift grows with flow, about 0.5 mm at 20 L/min, so the softest force
        rises with velocity (3 bar at 21 L/min, about 290 N of rebound force at 0.5 m/s:
        docs/model.md §2.6 gives 200-400 N); 25 N/mm gives about 3.4 bar, 100 N/mm (the
        previous calibration) 10 bar.  A softer spring lengthens the closing stroke on a
        current step up (20 N/mm: t63 about 9 ms). The small preload keeps the soft cracking
        pressure under 0.02 bar on the balanced poppet (see ``inner_edge_offset_m``).
    viscous_damping_n_s_per_m : float
        Viscous damping [N s/m], 400 N s/m [est], in [0, 1e4]: squeeze film under the
        poppet's back face and in the close guide clearance; the squeeze film of a 12 mm
        disc, ``3 pi mu R^4 / (2 h^3)``, is about 400 N s/m at a 60 um film (it grows as
        h^-3 towards the seat), modelled as a constant.  Less damping speeds the current
        step up but raises its overshoot (with the heavier 8 g pilot: 300 N s/m t63 9.2 ms,
        overshoot 180 %; 400: 8.9 ms, 100 %; 500: 11 ms, 80 %).
    coulomb_friction_n : float
        Guide friction [N], 0.3 N [est], in [0, 50]; used when ``ValveParams.friction`` is
        True.
    x_crit_m : float
        Laminar/turbulent transition lift of eq. 2 [m], 1.0e-6 m [paper]; in (1e-9, 1e-3].
    cq_inf : float
        Constant von Mises coefficient of the standard variant [-], 0.7 [std]; in [0.05, 1].
    velocity_coefficient, jet_angle_deg : float
        Cv [-] and jet angle [deg] of the standard flow force, 0.98 and 69 deg [std]; in
        [0.5, 1] and [0, 90].
    feed_orifice_diameter_m : float
        Diameter of the feed orifice from the inlet into the pilot chamber [m], 1.4 mm [est:
        docs/model.md §2.6 gives 0.5-1.2 mm; this is above it]; in (1e-5, 5e-3].  The main
        poppet can close only as fast as the feed fills the pilot chamber behind it, and on
        a current step up from the soft end the inlet pressure is low, so the feed sets the
        closing time: 1.0 mm gives t63 about 14 ms, 1.4 mm 9 ms.  A larger feed passes more
        pilot flow at the soft end and so raises the softest pressure (1.6 mm: 4.0 bar at
        21 L/min instead of 3.2).
    feed_discharge_coefficient : float
        Discharge coefficient of the feed orifice [-], 0.7 [std]; in [0.05, 1].
    bleed_diameter_m : float
        Diameter of the fixed bleed from the inlet to the outlet in parallel with the main
        stage [m], 0.6 mm [est], in [0, 5e-3]; 0 disables it.  It carries the flow of the
        hard settings below their cracking pressure, so the force goes to zero with velocity
        at every current (laminar, ``dp ~ Q``, below about 1 bar: see
        ``bleed_critical_flow_number``).  It cannot be much larger: at the hard currents it
        would carry the whole flow up to 2-3 L/min, and the 1:20 hard/soft force ratio at
        low speed would be lost.  The low-speed softness of the softest setting comes from
        the open pilot (see ``PilotStage.return_spring_force_n``), not from this bleed.
    bleed_discharge_coefficient : float
        Turbulent Cq_max of the bleed [-], 0.7 [std]; in [0.05, 1].
    bleed_critical_flow_number : float
        lambda_crit of the bleed's laminar-turbulent blend [-], 1000 [std, docs/model.md §2.1],
        in [1, 1e5]:
        ``Q = Cq_max tanh(2 lambda / lambda_crit) A sqrt(2 dp / rho)`` with the flow
        number ``lambda = (d / nu) sqrt(2 dp / rho)``, so the bleed is laminar
        (``Q ~ dp``) at small drops (below about 1 bar for 0.6 mm in 15 cSt oil) and a
        sharp-edged orifice at large ones.  A very small value gives the turbulent law at
        every drop.
    inner_edge_offset_m : float
        Stand-off of the inner metering edge from its land with the poppet seated [m],
        0.03 mm [est], in [0, 1e-3]: only the outer edge seals, as in a two-edge poppet
        machined so that one edge seats.  The toroid then stays at the inlet pressure while
        the poppet is closed, the poppet is pressure-balanced (inlet on the outer seat area
        against the pilot chamber on the back face of equal diameter) and it cracks at the
        pilot pressure instead of 1.44 times it.  This removes the cracking hump and the
        history-dependent steady states of the previous calibration (0 mm: 1.0 A gives
        20 bar at 2 L/min and 17 bar at 4 L/min), giving the smooth characteristic the paper
        credits to the toroid (Pelosi et al. 2013, §2).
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
    """Control volumes at zero lift (docs/model.md §2.5-2.6) [m^3].

    Attributes
    ----------
    inlet_m3 : float
        Valve inlet gallery [m^3], 2 cm^3 [est: ~2 cm^3]; in (1e-9, 1e-3].
    toroid_m3 : float
        Toroid between the main orifices [m^3], 0.3 cm^3 [est]; in (1e-10, 1e-4].
    pilot_chamber_m3 : float
        Pilot chamber behind the main poppet [m^3], 0.2 cm^3 [est: ~0.2 cm^3]; in
        (1e-10, 1e-4].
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
        Penalty stiffness of seats and stroke ends [N/m], 1e8 N/m [est], in [1e4, 1e12]:
        under 1 um of penetration at the valve's largest seat forces.  The hard limits of
        docs/model.md §2.5 are modelled as stiff, damped one-sided contacts so that one smooth
        right-hand side serves both the compiled integrator and the Radau reference.
    contact_damping_ratio : float
        Damping of the contact [-], 0.7 of critical [est]; in [0, 10].
    contact_damping_depth_m : float
        Penetration over which the contact damping ramps in [m], 1e-7 m [est], so that the
        contact force is continuous; in (1e-10, 1e-4].
    friction_velocity_m_s : float
        Velocity scale of the regularised Coulomb friction ``Fc tanh(v / v_s)`` [m/s],
        1e-3 m/s [est]; in (1e-6, 1].
    pressure_regularisation_pa : float
        Below this pressure drop the orifice laws turn linear (laminar) [Pa], 1e3 Pa [est],
        in [1, 1e5]; keeps dQ/d(dp) finite at zero drop.
    max_substep_s : float
        Largest internal substep of the ROS2 integrator [s], 1e-3 s (one control period), in
        (1e-7, 1e-2]; the error control shortens it wherever the dynamics need.  At steady
        state one substep per period suffices (L-stable ROS2 with the exact Jacobian);
        5e-4 s gave the same NRMSE against Radau and 13 % more substeps on a current step.
    rtol, atol : float
        Local error tolerance of the substep control (relative, and absolute in units of
        each state's typical magnitude) [-], 3e-3, each in (1e-10, 0.1]: against a Radau
        reference at rtol 1e-10 this gives about 0.3 % NRMSE of inlet pressure and main lift
        on a 0.3 -> 1.6 A current step (the tests require 1 %).  5e-3 (the default before
        issue 9) gives 0.6 % on the calibrated valve (1.0 % with the heavier pilot of its
        first calibration), whose step up is harder to follow (the open pilot closes, the
        main poppet overshoots), for 25 % less cost; see ``benchmarks/valve_step_cost.py``.
    jacobian_max_age : int
        Accepted substeps between Jacobian refreshes, 10, in [1, 1000] (see
        :func:`ces_env.physics.integrator.ros2_advance_ws`, which carries the Jacobian from
        one control period to the next): a fresh one after each rejected substep and at
        least every 10 substeps.
    poppet_velocity_scale_m_s : float or None
        Scale of the pilot's and the main poppet's velocities in the error norm and the
        Jacobian increments [m/s] (their ``yscale``, docs/model.md §12), 0.1 m/s [est], in
        [1e-4, 100]; None: each poppet's own, its stroke times its undamped natural
        angular frequency ``x_max sqrt(k / m)`` (0.69 m/s pilot, 2.0 m/s main with the
        defaults), the velocity of a full-stroke oscillation, consistent with the
        position scale ``x_max``.  The poppet velocities set most substeps
        (``benchmarks/step_limiters.py``); their natural scale with ``rtol`` 2e-3 takes
        25-30 % fewer substeps than the default at equal or better closed-loop accuracy
        (docs/speed.md).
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
    poppet_velocity_scale_m_s: float | None = 0.1

    def __post_init__(self) -> None:
        check_fields(self, {"jacobian_max_age": Int(1, 1000),
                            "poppet_velocity_scale_m_s": Real(1.0e-4, 100.0, optional=True)})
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


DATA_DIR = Path(__file__).resolve().parents[2] / "data"
DEFAULT_PILOT_TABLE_CSV = DATA_DIR / "pilot_table_coupled.csv"
DEFAULT_MAIN_TABLE_CSV = DATA_DIR / "main_table_coupled.csv"


def make_default_tables(
    oil: Oil | None = None, pilot: PilotStage | None = None, main: MainStage | None = None
) -> tuple[_tables.LiftTable, _tables.LiftTable]:
    """Regenerate the shipped coupled-variant tables from geometry (illustrative).

    The pilot table comes from :func:`ces_env.physics.tables.pilot_table_from_geometry`
    on a stroke grid dense at small openings, the main-stage table from
    :func:`ces_env.physics.tables.main_table_illustrative`.

    Parameters
    ----------
    oil : Oil, optional
        Viscosity and density of the pilot gap flow; default ``Oil()``.
    pilot : PilotStage, optional
        Seat and overlap radii, stroke and discharge coefficient; default
        ``PilotStage()``.
    main : MainStage, optional
        Its ``max_lift_m`` ends the main grid; default ``MainStage()``.

    Returns
    -------
    tuple of LiftTable
        ``(pilot_table, main_table)``.
    """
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
        Flow model (docs/model.md §2.4): ``"coupled"`` uses lift-dependent tables (the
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

        Parameters
        ----------
        **changes
            New field values by name; a nested dataclass (``oil``, ``solenoid``,
            ``pilot``, ``main``, ``volumes``, ``numerics``) takes a dict of its own fields
            and keeps the others.

        Returns
        -------
        ValveParams
            The validated copy.

        Raises
        ------
        ValueError
            An unknown key, at any depth (no silently ignored settings), or a value that
            fails validation (the message names its dotted path).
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

