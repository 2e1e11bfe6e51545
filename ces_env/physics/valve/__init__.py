"""The CES valve: a lumped-parameter two-stage, pilot-operated pressure-control valve.

The chain of cause and effect is that of docs/model.md §1: solenoid current -> solenoid force
on the pilot poppet -> pilot shim opening -> pilot-chamber pressure -> main-poppet force
balance -> main-stage metering -> valve inlet pressure.  Every state of docs/model.md §2.5 is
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

Flow paths (docs/model.md §2.1-2.2): inlet -> inner annular orifice -> toroid -> outer
annular orifice -> outlet (paper eqs. 1-2); inlet -> feed orifice in the main poppet ->
pilot chamber -> pilot shim gap -> outlet (paper eq. 3); an optional fixed bleed from the
inlet to the outlet.  Inputs: current command [A], inflow into the inlet volume [m^3/s]
and outlet (reservoir) pressure [Pa].

Three modules, in import order:

* :mod:`ces_env.physics.valve.parameters`: the parameter dataclasses, the default lift
  tables, the state and output names;
* :mod:`ces_env.physics.valve.kernel`: the compiled right-hand side, its hand-written
  analytic Jacobian and the flow-bench run;
* :mod:`ces_env.physics.valve.model`: :class:`ValveModel`, the Python front end.

This file re-exports the public API of the first and the last; the compiled kernels are
imported from :mod:`ces_env.physics.valve.kernel` itself.  May import its own modules only.
"""

from ces_env.physics.valve.model import (
    VALID_FLOW_M3_S,
    VALID_PILOT_FLOW_M3_S,
    ModelValidityWarning,
    ValveModel,
    ValveRun,
)
from ces_env.physics.valve.parameters import (
    AUX_NAMES,
    DATA_DIR,
    DEFAULT_MAIN_TABLE_CSV,
    DEFAULT_PILOT_TABLE_CSV,
    EVENT_CAVITATION,
    LPM,
    N_AUX,
    N_STATES,
    STATE_NAMES,
    MainStage,
    Numerics,
    Oil,
    PilotStage,
    Solenoid,
    ValveParams,
    Volumes,
    make_default_tables,
)

__all__ = [
    "AUX_NAMES", "DATA_DIR", "DEFAULT_MAIN_TABLE_CSV", "DEFAULT_PILOT_TABLE_CSV",
    "EVENT_CAVITATION", "LPM", "N_AUX", "N_STATES", "STATE_NAMES", "VALID_FLOW_M3_S",
    "VALID_PILOT_FLOW_M3_S", "MainStage", "ModelValidityWarning", "Numerics", "Oil",
    "PilotStage", "Solenoid", "ValveModel", "ValveParams", "ValveRun", "Volumes",
    "make_default_tables",
]
