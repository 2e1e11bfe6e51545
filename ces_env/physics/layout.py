"""Every packed vector of the compiled core, declared once: name, unit and source.

The compiled kernels read flat float and integer arrays (numba's dispatch costs about
50 ns per array argument, so parameters travel packed).  Each such vector is declared
here once, as a :class:`Layout` of :class:`Slot` (index constant, unit, where the value
comes from and, for parameter vectors, how it is derived).  From the declaration this
module generates

* the index constants (``C_MS``, ``O_DEFL``, ``P_RHO``, ...), as module attributes that
  the kernels import (numba freezes them into the compiled code),
* the name tuples (:data:`OUTPUT_NAMES`, ...) and sizes (``N_CP``, ``N_OUT``, ...),
* the packers (:meth:`Layout.pack`) that fill a vector from the parameter dataclasses.

Layouts:

======================  ========  ==========================================================
layout                  prefix    what it is
======================  ========  ==========================================================
:data:`CAR`             ``C_``    car and damper parameters of one car (per-car row of ``cp``)
:data:`VALVE`           ``P_``    valve parameters read by
                                  :func:`ces_env.physics.valve.kernel.valve_core`
:data:`INPUTS`          ``F_``    per-car floats: command, road position, speed, road grid,
                                  time (the first five are the right-hand side's inputs)
:data:`OUTPUTS`         ``O_``    physical truth written by the right-hand side, per car
:data:`INTS`            ``I_``    per-car integers: events, status, substep counts, steps
:data:`NUMERICS`        ``NUM_``  integration settings shared by the batch
:data:`VALVE_IN`        ``B_``    inputs of the valve flow bench (command, inflow, outlet)
:data:`FULL_BODY`       ``FB_``   full-car body: masses, inertias, corner positions, bars
:data:`FULL_INPUTS`     ``FI_``   per-full-car floats: body loads, time (each corner keeps its
                                  own :data:`INPUTS`, :data:`CAR` and :data:`OUTPUTS` row)
:data:`FULL_OUTPUTS`    ``FO_``   the full car's body outputs
shell layouts           ``SC_``   the environment shell's per-car and shared buffers
                        ``SK_``   (:mod:`ces_env.env.shell`)
                        ``SG_``
                        ``SN_``
======================  ========  ==========================================================

This module imports nothing of the package and may be imported by every physics module.
numba's on-disk cache is keyed on the source file of each compiled function, not on the
modules whose constants it froze; :mod:`ces_env.common.numba_cache` drops the package's cached
kernels whenever any of its source files (this one included) changes, so compiled code
never reads stale indices.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Slot", "Layout", "CAR", "VALVE", "INPUTS", "OUTPUTS", "INTS", "NUMERICS",
           "VALVE_IN", "SHELL_CAR", "SHELL_CAR_INT", "SHELL_CFG", "SHELL_ICFG", "LAYOUTS",
           "OUTPUT_NAMES", "N_OUT_COMMON"]


@dataclass(frozen=True)
class Slot:
    """One entry of a packed vector.

    Attributes
    ----------
    const : str
        Name of the index constant (``C_MS``); the prefix names the layout.
    unit : str
        SI unit of the value (``"-"`` for a pure number or flag).
    source : str
        Where the value comes from (a dotted parameter field, or what writes it).
    derive : callable, optional
        ``derive(src) -> float`` for parameter layouts: computes the value from the
        namespace of sources given to :meth:`Layout.pack`; None: the slot is filled by
        the code named in ``source`` (a state or an output).
    """

    const: str
    unit: str
    source: str
    derive: Callable[[Any], float] | None = None

    @property
    def field(self) -> str:
        """The field name without the layout prefix, lower case (``C_MS`` -> ``ms``)."""
        return self.const.split("_", 1)[1].lower()


class Layout:
    """An ordered, named set of :class:`Slot`: the indices of one packed vector.

    Parameters
    ----------
    title : str
        What the vector is.
    prefix : str
        Prefix of the index constants, e.g. ``"C_"``.
    slots : sequence of Slot
        In packed order.
    names : sequence of str, optional
        Public names of the entries (default: the constants), e.g. output names.
    """

    def __init__(self, title: str, prefix: str, slots: list[Slot],
                 names: list[str] | None = None) -> None:
        self.title = title
        self.prefix = prefix
        self.slots = tuple(slots)
        for s in self.slots:
            if not s.const.startswith(prefix):
                raise ValueError(f"{title}: constant {s.const!r} lacks the prefix {prefix!r}")
        consts = [s.const for s in self.slots]
        if len(set(consts)) != len(consts):
            raise ValueError(f"{title}: duplicate constants")
        self.names: tuple[str, ...] = tuple(names) if names is not None else tuple(consts)
        if len(self.names) != len(self.slots):
            raise ValueError(f"{title}: {len(self.names)} names for {len(self.slots)} slots")
        self.index: dict[str, int] = {c: k for k, c in enumerate(consts)}
        self.size = len(self.slots)

    def constants(self) -> dict[str, int]:
        """The index constants, ``{const: index}``."""
        return dict(self.index)

    def pack(self, out: np.ndarray | None = None, **sources: Any) -> np.ndarray:
        """Fill the vector from parameter sources (slots without ``derive`` stay 0).

        Parameters
        ----------
        out : ndarray, optional
            Row to fill in place (length :attr:`size`); a new one when None.
        **sources
            The namespace every ``Slot.derive`` reads, e.g. ``car=..., damper=...``.

        Returns
        -------
        ndarray
            The packed vector.
        """
        vec = np.zeros(self.size) if out is None else out
        if vec.shape != (self.size,):
            raise ValueError(f"{self.title}: out must have shape ({self.size},), "
                             f"got {vec.shape}")
        ns = _Namespace(sources)
        for k, s in enumerate(self.slots):
            if s.derive is not None:
                vec[k] = float(s.derive(ns))
        return vec

    def table(self) -> str:
        """A plain-text table of the layout (index, constant, name, unit, source)."""
        rows = [f"{self.title} ({self.size} entries)"]
        for k, (s, n) in enumerate(zip(self.slots, self.names, strict=True)):
            name = "" if n == s.const else f"{n:<32} "
            rows.append(f"{k:>3}  {s.const:<14} {name}{s.unit:<16} {s.source}")
        return "\n".join(rows)


class _Namespace:
    """Attribute access to the keyword sources of :meth:`Layout.pack`."""

    def __init__(self, sources: Mapping[str, Any]) -> None:
        self.__dict__.update(sources)


def _orifice(d_m: float, cd: float, rho: float) -> float:
    """``Cd A sqrt(2 / rho)`` of a round orifice [m^3/(s Pa^0.5)] (docs/model.md §2.1)."""
    return cd * math.pi / 4.0 * d_m * d_m * math.sqrt(2.0 / rho)


def _circle(d_m: float) -> float:
    return math.pi / 4.0 * d_m * d_m


# ------------------------------------------------------------------------------------
# Car and damper (docs/model.md §3-4): ``pack(car=, damper=, lag_s=, density=, psat=,
# unilateral=, viscosity=)``.  C_FD0 and the dyno slots are written at reset / by set_dyno.
# ------------------------------------------------------------------------------------
CAR = Layout("car and damper parameters", "C_", [
    Slot("C_MS", "kg", "car.sprung_mass_kg", lambda s: s.car.sprung_mass_kg),
    Slot("C_MU", "kg", "car.unsprung_mass_kg", lambda s: s.car.unsprung_mass_kg),
    Slot("C_KS", "N/m", "car.spring_rate_n_per_m", lambda s: s.car.spring_rate_n_per_m),
    Slot("C_KT", "N/m", "car.tyre_rate_n_per_m", lambda s: s.car.tyre_rate_n_per_m),
    Slot("C_CT", "N s/m", "car.tyre_damping_n_s_per_m",
         lambda s: s.car.tyre_damping_n_s_per_m),
    Slot("C_UNI", "-", "car.unilateral_tyre (or the unilateral override)",
         lambda s: 1.0 if (s.car.unilateral_tyre if s.unilateral is None
                           else s.unilateral) else 0.0),
    Slot("C_LOAD0", "N", "car.static_tyre_load_n", lambda s: s.car.static_tyre_load_n),
    Slot("C_AP", "m^2", "damper.piston_area_m2", lambda s: s.damper.piston_area_m2),
    Slot("C_AR", "m^2", "damper.rod_area_m2", lambda s: s.damper.rod_area_m2),
    Slot("C_AANN", "m^2", "damper.annulus_area_m2", lambda s: s.damper.annulus_area_m2),
    Slot("C_PRES0", "Pa abs", "damper.gas_pressure_pa + 1 atm",
         lambda s: s.damper.gas_pressure_pa + 101325.0),
    Slot("C_VG0", "m^3", "damper.gas_volume_m3", lambda s: s.damper.gas_volume_m3),
    Slot("C_NPOLY", "-", "damper.gas_polytropic_index",
         lambda s: s.damper.gas_polytropic_index),
    Slot("C_CRACK_BC", "Pa", "damper.base_check_cracking_pa",
         lambda s: s.damper.base_check_cracking_pa),
    Slot("C_K_BC", "m^3/(s Pa^0.5)", "damper.base_check_diameter_m, "
         "check_discharge_coefficient, oil density",
         lambda s: _orifice(s.damper.base_check_diameter_m,
                            s.damper.check_discharge_coefficient, s.density)),
    Slot("C_CRACK_PC", "Pa", "damper.piston_check_cracking_pa",
         lambda s: s.damper.piston_check_cracking_pa),
    Slot("C_K_PC", "m^3/(s Pa^0.5)", "damper.piston_check_diameter_m, "
         "check_discharge_coefficient, oil density",
         lambda s: _orifice(s.damper.piston_check_diameter_m,
                            s.damper.check_discharge_coefficient, s.density)),
    Slot("C_K_PAR", "m^3/(s Pa^0.5)", "damper.parallel_valve_diameter_m, "
         "parallel_valve_discharge_coefficient, oil density",
         lambda s: _orifice(s.damper.parallel_valve_diameter_m,
                            s.damper.parallel_valve_discharge_coefficient, s.density)),
    Slot("C_VBLEND", "m/s", "damper.blend_velocity_m_s",
         lambda s: s.damper.blend_velocity_m_s),
    Slot("C_BUMP", "m", "damper.bump_clearance_m", lambda s: s.damper.bump_clearance_m),
    Slot("C_REB", "m", "damper.rebound_clearance_m",
         lambda s: s.damper.rebound_clearance_m),
    Slot("C_KSTOP", "N/m", "damper.stop_rate_n_per_m", lambda s: s.damper.stop_rate_n_per_m),
    Slot("C_PROG", "m", "damper.stop_progression_m", lambda s: s.damper.stop_progression_m),
    Slot("C_CSTOP", "N s/m", "damper.stop_damping_n_s_per_m",
         lambda s: s.damper.stop_damping_n_s_per_m),
    Slot("C_COMPRESS", "-", "damper.chamber_compressibility",
         lambda s: 1.0 if s.damper.chamber_compressibility else 0.0),
    Slot("C_VREB", "m^3", "damper.rebound_chamber_volume_m3",
         lambda s: s.damper.rebound_chamber_volume_m3),
    Slot("C_VCOMP", "m^3", "damper.compression_chamber_volume_m3",
         lambda s: s.damper.compression_chamber_volume_m3),
    Slot("C_TAU_LAG", "s", "ReducedValve.lag_time_constant_s (map, linear)",
         lambda s: s.lag_s),
    Slot("C_FD0", "N", "static damper force, QuarterCarSystem.reset"),
    Slot("C_PSAT", "Pa abs", "valve.oil.saturation_pressure_pa", lambda s: s.psat),
    Slot("C_DYNO_AMP", "m", "QuarterCarSystem.set_dyno"),
    Slot("C_DYNO_OMEGA", "rad/s", "QuarterCarSystem.set_dyno"),
    Slot("C_QKNEE", "m^3/s", "damper.piston_area_m2 * check_knee_velocity_m_s",
         lambda s: s.damper.piston_area_m2 * s.damper.check_knee_velocity_m_s),
    Slot("C_G_LEAK", "m^3/(s Pa)", "damper.piston_leak_conductance_m3_s_pa",
         lambda s: s.damper.piston_leak_conductance_m3_s_pa),
    Slot("C_FRIC", "N", "damper.seal_friction_n", lambda s: s.damper.seal_friction_n),
    Slot("C_FRIC_V", "m/s", "damper.seal_friction_velocity_m_s",
         lambda s: s.damper.seal_friction_velocity_m_s),
    Slot("C_K_PBLEED", "m^3/(s Pa^0.5)", "damper.piston_bleed_diameter_m, "
         "piston_bleed_discharge_coefficient, oil density",
         lambda s: _orifice(s.damper.piston_bleed_diameter_m,
                            s.damper.piston_bleed_discharge_coefficient, s.density)),
    Slot("C_B_PBLEED", "Pa^-0.5", "damper.piston_bleed_diameter_m, oil density and "
         "viscosity, piston_bleed_critical_flow_number",
         lambda s: (2.0 * s.damper.piston_bleed_diameter_m * math.sqrt(2.0 / s.density)
                    / (s.viscosity * s.damper.piston_bleed_critical_flow_number))),
    # an external acceleration a(t) = A + J t on the body and on the wheel (docs/model.md
    # §14.2): the partitioned full car's coupling, written by its kernel into a corner's
    # scratch row; 0 for a quarter car (its right-hand side then adds exactly 0.0)
    Slot("C_AEXT_S", "m/s^2", "partitioned full-car coupling (full_car_kernel), else 0"),
    Slot("C_JEXT_S", "m/s^3", "partitioned full-car coupling (full_car_kernel), else 0"),
    Slot("C_AEXT_U", "m/s^2", "partitioned full-car coupling (full_car_kernel), else 0"),
    Slot("C_JEXT_U", "m/s^3", "partitioned full-car coupling (full_car_kernel), else 0"),
])


# ------------------------------------------------------------------------------------
# Valve (docs/model.md §2): ``pack(valve=ValveParams, pilot_only=bool, dp_ref=float)``
# ------------------------------------------------------------------------------------
def _contact_damping(s: Any, mass_kg: float) -> float:
    nu = s.valve.numerics
    return 2.0 * nu.contact_damping_ratio * math.sqrt(nu.contact_stiffness_n_per_m * mass_kg)


def _k2r(s: Any) -> float:
    return math.sqrt(2.0 / s.valve.oil.density_kg_m3)


VALVE = Layout("valve parameters", "P_", [
    Slot("P_RHO", "kg/m^3", "oil.density_kg_m3", lambda s: s.valve.oil.density_kg_m3),
    Slot("P_BETA", "Pa", "oil.bulk_modulus_pa", lambda s: s.valve.oil.bulk_modulus_pa),
    Slot("P_PSAT", "Pa abs", "oil.saturation_pressure_pa",
         lambda s: s.valve.oil.saturation_pressure_pa),
    Slot("P_TAU_I", "s", "solenoid.time_constant_s",
         lambda s: s.valve.solenoid.time_constant_s),
    Slot("P_SOL_GRAD", "N/m", "solenoid.stroke_gradient_n_per_m",
         lambda s: s.valve.solenoid.stroke_gradient_n_per_m),
    Slot("P_PIL_M", "kg", "pilot.moving_mass_kg", lambda s: s.valve.pilot.moving_mass_kg),
    Slot("P_PIL_K", "N/m", "pilot.shim_rate_n_per_m", lambda s: s.valve.pilot.shim_rate_n_per_m),
    Slot("P_PIL_PRE", "N", "pilot.shim_preload_n - pilot.return_spring_force_n (net "
         "closing preload)",
         lambda s: s.valve.pilot.shim_preload_n - s.valve.pilot.return_spring_force_n),
    Slot("P_PIL_C", "N s/m", "pilot.viscous_damping_n_s_per_m",
         lambda s: s.valve.pilot.viscous_damping_n_s_per_m),
    Slot("P_PIL_FC", "N", "pilot.coulomb_friction_n", lambda s: s.valve.pilot.coulomb_friction_n),
    Slot("P_PIL_XMAX", "m", "pilot.max_stroke_m", lambda s: s.valve.pilot.max_stroke_m),
    Slot("P_PIL_ADISP", "m^2", "pilot.seat_area_m2", lambda s: s.valve.pilot.seat_area_m2),
    Slot("P_MAIN_M", "kg", "main.moving_mass_kg", lambda s: s.valve.main.moving_mass_kg),
    Slot("P_MAIN_K", "N/m", "main.spring_rate_n_per_m",
         lambda s: s.valve.main.spring_rate_n_per_m),
    Slot("P_MAIN_PRE", "N", "main.spring_preload_n", lambda s: s.valve.main.spring_preload_n),
    Slot("P_MAIN_C", "N s/m", "main.viscous_damping_n_s_per_m",
         lambda s: s.valve.main.viscous_damping_n_s_per_m),
    Slot("P_MAIN_FC", "N", "main.coulomb_friction_n", lambda s: s.valve.main.coulomb_friction_n),
    Slot("P_MAIN_XMAX", "m", "main.max_lift_m", lambda s: s.valve.main.max_lift_m),
    Slot("P_AI", "m^2", "main.inner_seat_diameter_m",
         lambda s: _circle(s.valve.main.inner_seat_diameter_m)),
    Slot("P_AO", "m^2", "main.outer_seat_diameter_m",
         lambda s: _circle(s.valve.main.outer_seat_diameter_m)),
    Slot("P_APC", "m^2", "main.back_diameter_m", lambda s: _circle(s.valve.main.back_diameter_m)),
    Slot("P_DI", "m", "main.inner_seat_diameter_m",
         lambda s: s.valve.main.inner_seat_diameter_m),
    Slot("P_DO", "m", "main.outer_seat_diameter_m",
         lambda s: s.valve.main.outer_seat_diameter_m),
    Slot("P_XCRIT", "m", "main.x_crit_m", lambda s: s.valve.main.x_crit_m),
    Slot("P_FEED_K", "m^3/(s Pa^0.5)", "main.feed_orifice_diameter_m, "
         "feed_discharge_coefficient, oil density",
         lambda s: (s.valve.main.feed_discharge_coefficient
                    * _circle(s.valve.main.feed_orifice_diameter_m) * _k2r(s))),
    Slot("P_BLEED_K", "m^3/(s Pa^0.5)", "main.bleed_diameter_m, "
         "bleed_discharge_coefficient, oil density",
         lambda s: (s.valve.main.bleed_discharge_coefficient
                    * _circle(s.valve.main.bleed_diameter_m) * _k2r(s))),
    Slot("P_VIN", "m^3", "volumes.inlet_m3", lambda s: s.valve.volumes.inlet_m3),
    Slot("P_VTOR", "m^3", "volumes.toroid_m3", lambda s: s.valve.volumes.toroid_m3),
    Slot("P_VPC", "m^3", "volumes.pilot_chamber_m3", lambda s: s.valve.volumes.pilot_chamber_m3),
    Slot("P_KC", "N/m", "numerics.contact_stiffness_n_per_m",
         lambda s: s.valve.numerics.contact_stiffness_n_per_m),
    Slot("P_CC_PIL", "N s/m", "numerics.contact_damping_ratio, pilot mass",
         lambda s: _contact_damping(s, s.valve.pilot.moving_mass_kg)),
    Slot("P_CC_MAIN", "N s/m", "numerics.contact_damping_ratio, main mass",
         lambda s: _contact_damping(s, s.valve.main.moving_mass_kg)),
    Slot("P_DELTA_C", "m", "numerics.contact_damping_depth_m",
         lambda s: s.valve.numerics.contact_damping_depth_m),
    Slot("P_VSTRIBECK", "m/s", "numerics.friction_velocity_m_s",
         lambda s: s.valve.numerics.friction_velocity_m_s),
    Slot("P_FRICTION", "-", "ValveParams.friction", lambda s: 1.0 if s.valve.friction else 0.0),
    Slot("P_DPT", "Pa", "numerics.pressure_regularisation_pa",
         lambda s: s.valve.numerics.pressure_regularisation_pa),
    Slot("P_DPREF", "Pa", "tables.PILOT_DP_REF_PA", lambda s: s.dp_ref),
    Slot("P_PILOT_ONLY", "-", "ValveModel(pilot_only=...)",
         lambda s: 1.0 if s.pilot_only else 0.0),
    Slot("P_XI0", "m", "main.inner_edge_offset_m", lambda s: s.valve.main.inner_edge_offset_m),
    # flow-number blend Cq = Cq_max tanh(2 lambda / lambda_crit) (docs/model.md §2.1): the
    # factor b of ces_env.physics.valve.kernel.laminar_turbulent
    Slot("P_BLEED_B", "Pa^-0.5", "main.bleed_diameter_m, oil viscosity, "
         "main.bleed_critical_flow_number",
         lambda s: (2.0 * s.valve.main.bleed_diameter_m * _k2r(s)
                    / (s.valve.oil.kinematic_viscosity_m2_s
                       * s.valve.main.bleed_critical_flow_number))),
    Slot("P_SOL_GAIN", "-", "solenoid.force_gain", lambda s: s.valve.solenoid.force_gain),
    # current driver (docs/model.md §2.5): 0 first-order lag, 1 voltage-limited R-L coil
    Slot("P_DRIVER", "-", "solenoid.driver (0 first_order, 1 voltage_limited)",
         lambda s: 1.0 if s.valve.solenoid.driver == "voltage_limited" else 0.0),
    Slot("P_COIL_R", "ohm", "solenoid.resistance_ohm", lambda s: s.valve.solenoid.resistance_ohm),
    Slot("P_COIL_L", "H", "solenoid.inductance_h", lambda s: s.valve.solenoid.inductance_h),
    Slot("P_COIL_KP", "V/A", "solenoid.current_loop_gain_ohm (2 pi f_c L - R)",
         lambda s: s.valve.solenoid.current_loop_gain_ohm),
    Slot("P_VSUP", "V", "solenoid.supply_voltage_v", lambda s: s.valve.solenoid.supply_voltage_v),
    # width of the smooth voltage clip [numerical]: 1 % of the supply
    Slot("P_VSMOOTH", "V", "0.01 * solenoid.supply_voltage_v",
         lambda s: 0.01 * s.valve.solenoid.supply_voltage_v),
    # pilot tables stacked over oil temperature (docs/model.md §15.3): the car's position
    # k + w between table k and k + 1; 0 reads the first (without a thermal model the only)
    # table.  Written by ces_env.physics.thermal, never packed from a parameter.
    Slot("P_PTAB_POS", "-", "position in the stacked pilot tables (ces_env.physics.thermal)",
         lambda s: 0.0),
])

# ------------------------------------------------------------------------------------
# Per-car floats: the first five are the right-hand side's inputs ``u``
# ------------------------------------------------------------------------------------
INPUTS = Layout("per-car floats", "F_", [
    Slot("F_CMD", "A", "current command, held over the period (env action)"),
    Slot("F_S0", "m", "road distance at t = 0 (QuarterCarSystem.reset)"),
    Slot("F_SPEED", "m/s", "forward speed (QuarterCarSystem.reset)"),
    Slot("F_RSTART", "m", "distance of the road's first sample (set_road)"),
    Slot("F_RDX", "m", "road sample spacing (set_road)"),
    Slot("F_T", "s", "time since reset (kernel)"),
    Slot("F_TFAIL", "s", "time of an integration failure (kernel)"),
])

# ------------------------------------------------------------------------------------
# Outputs: the physical truth per car (valve internals last: only ``dynamic`` has them)
# ------------------------------------------------------------------------------------
_OUT = [
    ("O_AS", "body_acceleration_m_s2", "m/s^2"),
    ("O_AU", "wheel_acceleration_m_s2", "m/s^2"),
    ("O_ZR", "road_height_m", "m"),
    ("O_ZRD", "road_velocity_m_s", "m/s"),
    ("O_DEFL", "deflection_m", "m"),
    ("O_RATE", "deflection_rate_m_s", "m/s"),
    ("O_FD", "damper_force_n", "N"),
    ("O_FGAS", "gas_force_n", "N"),
    ("O_FSTOP", "stop_force_n", "N"),
    ("O_LOAD", "tyre_load_n", "N"),
    ("O_FTDYN", "tyre_force_dynamic_n", "N"),
    ("O_Q", "valve_flow_m3_s", "m^3/s"),
    ("O_DP", "valve_pressure_drop_pa", "Pa"),
    ("O_PREB", "rebound_pressure_pa", "Pa abs"),
    ("O_PCOMP", "compression_pressure_pa", "Pa abs"),
    ("O_CUR", "current_a", "A"),
    ("O_PDAMP", "damper_power_w", "W"),
    ("O_PTYRE", "tyre_damping_power_w", "W"),
    ("O_PROAD", "road_power_w", "W"),
    ("O_ZS", "body_position_m", "m"),
    ("O_VS", "body_velocity_m_s", "m/s"),
    ("O_ZU", "wheel_position_m", "m"),
    ("O_VU", "wheel_velocity_m_s", "m/s"),
    ("O_S", "distance_m", "m"),
    ("O_XP", "pilot_lift_m", "m"),
    ("O_XM", "main_lift_m", "m"),
    ("O_PTOR", "toroid_pressure_pa", "Pa abs"),
    ("O_PPC", "pilot_chamber_pressure_pa", "Pa abs"),
]
OUTPUTS = Layout("outputs (physical truth per car)", "O_",
                 [Slot(c, u, "right-hand side (ces_env.physics.system_kernel)")
                  for c, _, u in _OUT],
                 names=[n for _, n, _ in _OUT])
#: Output names in column order (the env's ``info`` keys of the truth).
OUTPUT_NAMES: tuple[str, ...] = OUTPUTS.names
#: Number of outputs every fidelity has (the four valve internals follow them).
N_OUT_COMMON = OUTPUTS.size - 4

# ------------------------------------------------------------------------------------
# Per-car integers and the batch's integration settings
# ------------------------------------------------------------------------------------
INTS = Layout("per-car integers", "I_", [
    Slot("I_EVENTS", "-", "event bits of the period (ces_env.physics.system_kernel.EVENT_NAMES)"),
    Slot("I_STATUS", "-", "integration status (0 = ok; ces_env.physics.integrator)"),
    Slot("I_ACCEPTED", "-", "accepted substeps since construction"),
    Slot("I_REJECTED", "-", "rejected substeps since construction"),
    Slot("I_JACOBIANS", "-", "Jacobian evaluations since construction"),
    Slot("I_FACTORIZATIONS", "-", "LU factorisations of the ROS2 matrix W since construction"),
    Slot("I_SKIP", "-", "1: the kernel leaves this car alone this period (autoreset)"),
])

NUMERICS = Layout("integration settings", "NUM_", [
    Slot("NUM_DT", "s", "control period", lambda s: s.dt),
    Slot("NUM_HMAX", "s", "largest substep", lambda s: s.h_max),
    Slot("NUM_ATOL", "-", "absolute tolerance (scaled states)", lambda s: s.atol),
    Slot("NUM_RTOL", "-", "relative tolerance", lambda s: s.rtol),
    Slot("NUM_JAC_AGE", "-", "Jacobian reuse, substeps", lambda s: s.jac_age),
])

VALVE_IN = Layout("valve flow-bench inputs", "B_", [
    Slot("B_ICMD", "A", "current command"),
    Slot("B_QIN", "m^3/s", "inflow into the inlet volume"),
    Slot("B_POUT", "Pa abs", "outlet (reservoir) pressure"),
])

# ------------------------------------------------------------------------------------
# The environment shell (ces_env.env.shell): per-car rows and the batch's shared settings.
# Variable-length parts follow each fixed header, at offsets made by ces_env.env.shell.
# ------------------------------------------------------------------------------------
SHELL_CAR = Layout("shell floats per car (then the Wk filter state, 2 per section)", "SC_", [
    Slot("SC_W_COMFORT", "s^4/m^2", "RewardConfig.comfort_weight / comfort_ref_m_s2^2 "
         "(x dt with per_second)"),
    Slot("SC_W_ROAD", "1/N^2", "RewardConfig.road_holding_weight / static_tyre_load_n^2"),
    Slot("SC_W_TRAVEL", "1/m^2", "RewardConfig.travel_weight / bump_clearance_m^2"),
    Slot("SC_W_STOP", "-", "RewardConfig.end_stop_weight"),
    Slot("SC_W_EFFORT", "1/A^2", "RewardConfig.effort_weight / current_max_a^2"),
    Slot("SC_CRUSH_LO", "m", "-(bump_clearance_m + 40 mm): end stop crushed"),
    Slot("SC_CRUSH_HI", "m", "rebound_clearance_m + 40 mm"),
    Slot("SC_ROAD_END", "m", "distance of the road's last sample (preview bound)"),
    Slot("SC_PREV_DEFL", "m", "deflection-rate estimator: last deflection reading"),
    Slot("SC_RATE_EST", "m/s", "deflection-rate estimator: filtered rate"),
    Slot("SC_HAS_PREV", "-", "deflection-rate estimator: 1 once it has a reading"),
    Slot("SC_AW", "m/s^2", "Wk-weighted body acceleration of the last step"),
    Slot("SC_R_COMFORT", "-", "reward term"),
    Slot("SC_R_ROAD", "-", "reward term"),
    Slot("SC_R_TRAVEL", "-", "reward term"),
    Slot("SC_R_STOP", "-", "reward term"),
    Slot("SC_R_EFFORT", "-", "reward term"),
    Slot("SC_REWARD", "-", "their sum"),
])

SHELL_CAR_INT = Layout("shell integers per car", "SK_", [
    Slot("SK_STEP", "-", "steps since reset"),
    Slot("SK_DONE", "-", "0 running, 1 terminated, 2 truncated"),
    Slot("SK_FAIL", "-", "why it terminated (ces_env.env.shell.FAILURES), 0 = not"),
    Slot("SK_NOISE_POS", "-", "next unused row of the car's pre-drawn noise"),
])

SHELL_CFG = Layout("shell floats shared by the batch (then sos 5K, low, high, noise std, "
                   "bias, quantisation M each, preview distances P)", "SG_", [
    Slot("SG_ALPHA", "-", "exp(-2 pi f_c dt) of the deflection-rate estimator"),
    Slot("SG_DT", "s", "control period"),
])

SHELL_ICFG = Layout("shell integers shared by the batch (then the M source columns)", "SN_", [
    Slot("SN_NSOS", "-", "Wk second-order sections K"),
    Slot("SN_NOBS", "-", "observation entries M (sensors, then preview)"),
    Slot("SN_NPREV", "-", "preview distances P"),
    Slot("SN_NSTEPS", "-", "steps per episode (truncation)"),
    Slot("SN_RATE_POS", "-", "observation index of the rate estimate, -1 if none"),
    Slot("SN_DEFL_POS", "-", "observation index of the deflection reading, -1 if none"),
    Slot("SN_DELAY", "-", "sensor delay D [steps]"),
    Slot("SN_NOISE_ROWS", "-", "rows of pre-drawn noise per car"),
    Slot("SN_STOP_MASK", "-", "event bits that mean an end stop is in contact"),
    Slot("SN_IMPERFECT", "-", "1: bias, noise or quantisation configured"),
])

LAYOUTS: tuple[Layout, ...] = (CAR, VALVE, INPUTS, OUTPUTS, INTS, NUMERICS, VALVE_IN,
                               SHELL_CAR, SHELL_CAR_INT, SHELL_CFG, SHELL_ICFG)

# the generated index constants and sizes
_GENERATED: dict[str, int] = {}
for _lay in LAYOUTS:
    _GENERATED.update(_lay.constants())
globals().update(_GENERATED)
__all__ += sorted(_GENERATED)
# the sizes under the names the kernels have always used
N_CP = CAR.size
N_PARAMS = VALVE.size
N_F = INPUTS.size
N_U = 5  # the first five per-car floats are the right-hand side's inputs
N_I = INTS.size
N_OUT = OUTPUTS.size
N_NUM = NUMERICS.size
N_SC = SHELL_CAR.size
N_SK = SHELL_CAR_INT.size
N_SG = SHELL_CFG.size
N_SN = SHELL_ICFG.size
__all__ += ["N_CP", "N_PARAMS", "N_F", "N_U", "N_I", "N_OUT", "N_NUM", "N_SC", "N_SK", "N_SG",
            "N_SN"]

# ------------------------------------------------------------------------------------
# The full car (docs/model.md §14.1, ces_env.physics.full_car_kernel).  Each corner keeps
# the quarter car's CAR, INPUTS and OUTPUTS rows (its corner quarter car, its command and
# road, its outputs); these three vectors add the body: its parameters
# (``pack(car=FullCarParams)``), the full car's own floats and its body outputs.
# ------------------------------------------------------------------------------------
def _corner_xy(s: Any, k: int, axis: int) -> float:
    return s.car.corner_positions_m[k][axis]


FULL_BODY = Layout("full-car body parameters", "FB_", [
    Slot("FB_MS", "kg", "car.sprung_mass_kg", lambda s: s.car.sprung_mass_kg),
    Slot("FB_IY", "kg m^2", "car.pitch_inertia_kg_m2", lambda s: s.car.pitch_inertia_kg_m2),
    Slot("FB_IX", "kg m^2", "car.roll_inertia_kg_m2", lambda s: s.car.roll_inertia_kg_m2),
    # corner positions from the centre of gravity, CORNERS order (FL, FR, RL, RR)
    *(Slot(f"FB_X_{c}", "m", f"car.corner_positions_m[{k}][0] (+a front, -b rear)",
           lambda s, k=k: _corner_xy(s, k, 0))
      for k, c in enumerate(("FL", "FR", "RL", "RR"))),
    *(Slot(f"FB_Y_{c}", "m", f"car.corner_positions_m[{k}][1] (+t/2 left)",
           lambda s, k=k: _corner_xy(s, k, 1))
      for k, c in enumerate(("FL", "FR", "RL", "RR"))),
    # an anti-roll bar as the force per metre of left-right deflection difference
    Slot("FB_KBAR_F", "N/m", "car.anti_roll_bar_front_n_m_per_rad / car.track_front_m^2",
         lambda s: s.car.anti_roll_bar_front_n_m_per_rad / s.car.track_front_m ** 2),
    Slot("FB_KBAR_R", "N/m", "car.anti_roll_bar_rear_n_m_per_rad / car.track_rear_m^2",
         lambda s: s.car.anti_roll_bar_rear_n_m_per_rad / s.car.track_rear_m ** 2),
])

FULL_INPUTS = Layout("full-car floats (each corner's command and road: its INPUTS row)",
                     "FI_", [
    Slot("FI_FZ", "N", "heave force of a manoeuvre (FullCarSystem.step / set_body_loads)"),
    Slot("FI_MY", "N m", "pitch moment of a manoeuvre (full_car.manoeuvre_body_loads)"),
    Slot("FI_MX", "N m", "roll moment of a manoeuvre (full_car.manoeuvre_body_loads)"),
    Slot("FI_T", "s", "time since reset (kernel)"),
    Slot("FI_TFAIL", "s", "time of an integration failure (kernel)"),
    # the partitioned coupling's memory (docs/model.md §14.2): each corner's explicit
    # body-point acceleration and bar force at the last period's start, for the slope
    *(Slot(f"FI_CPREV_{c}", "m/s^2", "partitioned coupling: explicit body-point "
           "acceleration at the last period's start (kernel)")
      for c in ("FL", "FR", "RL", "RR")),
    *(Slot(f"FI_RPREV_{c}", "N", "partitioned coupling: the other side's bar force at "
           "the last period's start (kernel)")
      for c in ("FL", "FR", "RL", "RR")),
    Slot("FI_HAS_PREV", "-", "partitioned coupling: 1 once the memory holds a period "
         "(kernel; 0 at reset)"),
])

_FULL_OUT = [
    ("FO_AZ", "heave_acceleration_m_s2", "m/s^2"),
    ("FO_APITCH", "pitch_acceleration_rad_s2", "rad/s^2"),
    ("FO_AROLL", "roll_acceleration_rad_s2", "rad/s^2"),
    ("FO_Z", "heave_m", "m"),
    ("FO_PITCH", "pitch_rad", "rad"),
    ("FO_ROLL", "roll_rad", "rad"),
    ("FO_VZ", "heave_rate_m_s", "m/s"),
    ("FO_VPITCH", "pitch_rate_rad_s", "rad/s"),
    ("FO_VROLL", "roll_rate_rad_s", "rad/s"),
    ("FO_FZ", "heave_force_n", "N"),
    ("FO_MY", "pitch_moment_n_m", "N m"),
    ("FO_MX", "roll_moment_n_m", "N m"),
    ("FO_FBAR_F", "front_bar_force_n", "N"),
    ("FO_FBAR_R", "rear_bar_force_n", "N"),
]
FULL_OUTPUTS = Layout("full-car body outputs (each corner's are an OUTPUTS row)", "FO_",
                      [Slot(c, u, "right-hand side (ces_env.physics.full_car_kernel)")
                       for c, _, u in _FULL_OUT],
                      names=[n for _, n, _ in _FULL_OUT])
#: Body output names of the full car in column order.
FULL_OUTPUT_NAMES: tuple[str, ...] = FULL_OUTPUTS.names

LAYOUTS += (FULL_BODY, FULL_INPUTS, FULL_OUTPUTS)
for _lay in (FULL_BODY, FULL_INPUTS, FULL_OUTPUTS):
    _GENERATED.update(_lay.constants())
    globals().update(_lay.constants())
    __all__ += sorted(_lay.constants())
N_FB = FULL_BODY.size
N_FI = FULL_INPUTS.size
N_FO = FULL_OUTPUTS.size
__all__ += ["FULL_BODY", "FULL_INPUTS", "FULL_OUTPUTS", "FULL_OUTPUT_NAMES", "N_FB", "N_FI",
            "N_FO"]
