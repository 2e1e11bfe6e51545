"""The coupled quarter car, uniflow damper and CES valve: one physics for every env.

State vector (deviations from static equilibrium on a flat road, docs/model.md §4)::

    y[0:4] = z_s, z_s', z_u, z_u'                         [m, m/s, m, m/s]
    dynamic:       y[4:12] = the 8 valve states of ces_env.physics.valve (i, x_p, v_p, x_m, v_m,
                             p_in, p_tor, p_pc) -- p_in is the rebound-chamber pressure
    map / linear:  y[4]    = effective current i_eff [A], a first-order lag of the
                             command (time constant identified from the valve step)

The road height ``z_r(s)`` is read at the distance ``s = s0 + V t`` inside the
right-hand side, so it is resolved within each control period.  Each fidelity is
advanced by its own compiled kernel over a batch of N cars (N = 1 for the single
environment), with an adaptive Rosenbrock W-method of :mod:`ces_env.physics.integrator`
(ROS2, or the third-order ROS34PW2: ``SystemNumerics.method``).

This module is the Python front end (:class:`QuarterCarSystem`, :class:`SystemNumerics`,
the per-car field rules); the compiled right-hand sides, batch kernels, state layout and
event bits are in :mod:`ces_env.physics.system_kernel`, the reduced valve of ``map`` and
``linear`` in :mod:`ces_env.physics.reduction`.  May import numba (its thread count),
numpy, :mod:`ces_env.common.validation` and the physics modules below it; nothing here
knows about Gymnasium.

Why it is over 700 lines: one front end (QuarterCarSystem and its numerics); about 480
lines are code and the rest the documentation of each method's arguments, units and
ranges.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from ces_env.common.validation import (
    Choice,
    Real,
    ValidationError,
    ValidationTypeError,
    boolean,
    check_fields,
    check_range,
    integer,
)
from ces_env.physics.car import QuarterCarParams
from ces_env.physics.damper import DamperParams, check_fidelity
from ces_env.physics.integrator import (
    WS_H_LU,
    WS_H_NEXT,
    WS_JAC_AGE,
    compiled_entry,
    raise_first_failure,
    ros2_workspace,
)
from ces_env.physics.layout import (  # the packed vectors: names, units and sources there
    C_DYNO_AMP,
    C_DYNO_OMEGA,
    C_FD0,
    C_PRES0,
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
    I_SKIP,
    I_STATUS,
    N_F,
    N_I,
    N_OUT,
    O_FD,
    O_PDAMP,
    OUTPUT_NAMES,
    P_DPREF,
    VALVE,
)
from ces_env.physics.reduction import reduced_valve
from ces_env.physics.system_kernel import (
    CAR_STATE_NAMES,
    N_CAR,
    N_DYNAMIC,
    N_REDUCED,
    pack_car_damper,
    pack_maps,
    pack_static,
    pack_valve,
    rhs_dynamic,
    rhs_linear,
    rhs_map,
    step_dynamic,
    step_dynamic_parallel,
    step_dynamic_ros3,
    step_dynamic_ros3_parallel,
    step_linear,
    step_linear_parallel,
    step_linear_ros3,
    step_linear_ros3_parallel,
    step_map,
    step_map_parallel,
    step_map_ros3,
    step_map_ros3_parallel,
)
from ces_env.physics.thermal import (
    REFERENCE_TEMPERATURE_C,
    ThermalParams,
    ThermalState,
    damper_at_temperature,
    pilot_table_stack,
    table_temperatures,
    valve_at_temperature,
)
from ces_env.physics.valve import ValveModel, ValveParams
from ces_env.physics.valve.parameters import S_I, S_PIN, S_PPC, S_PTOR
from ces_env.physics.valve.parameters import STATE_NAMES as VALVE_STATE_NAMES
from ces_env.physics.viscosity import check_temperature
from ces_env.roads import road_height_and_slope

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

    See :meth:`QuarterCarSystem.set_car_params` for what each fidelity allows and why.

    Parameters
    ----------
    path : str
        A dotted field (``car.*``, ``damper.*``, ``valve.<group>.*``); ``car.*`` is always
        allowed.
    fidelity : {"dynamic", "map", "linear"}
        The batch's fidelity.

    Raises
    ------
    ValueError
        A valve field with ``map`` or ``linear``, a valve field outside
        :data:`PER_CAR_VALVE_FIELDS`, or a damper field outside
        :data:`REDUCED_FREE_DAMPER_FIELDS` with ``map`` or ``linear``.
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
    """Dotted paths of the leaf fields in which two (nested) dataclasses differ.

    Parameters
    ----------
    a, b : object
        Two values, usually dataclasses of the same type; nested dataclass fields are
        compared field by field, other values with ``==``.
    prefix : str
        Path of ``a`` and ``b`` themselves (``"damper"``), the start of every path.

    Returns
    -------
    list of str
        ``prefix.field.subfield`` of each differing leaf; ``[prefix]`` when the types
        differ or two leaves are unequal.
    """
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
        Error tolerances of the adaptive integrator (see
        :func:`ces_env.physics.integrator.ros2_advance_ws`), in [1e-12, 0.1]; None: the
        valve's (3e-3) for ``dynamic``, 1e-3 for ``map`` and ``linear``.
    method : {None, "ros2", "ros3"}
        The integrator (docs/model.md §12): ``"ros2"``, the second-order ROS2 W-method
        (:func:`ces_env.physics.integrator.ros2_advance_ws`); ``"ros3"``, the third-order
        ROS34PW2 W-method (:func:`ces_env.physics.integrator.ros3_advance_ws`), four
        stages a substep where ROS2 takes two.  None: :data:`METHOD_DEFAULT` (ROS2 for
        every fidelity; ROS34PW2 is measured cheaper and more accurate for ``map`` and
        ``linear``, docs/speed.md).  :class:`ces_env.physics.full_car_system.FullCarSystem`
        takes it for its partitioned corners and refuses ``"ros3"`` when monolithic.
    linear_algebra : {None, "dense", "block"}
        How ``W = I - gamma h J`` is factored (docs/model.md §12): ``"dense"``, one LU
        with partial pivoting of the whole W; ``"block"``, the car states' block and the
        valve blocks apart (a Schur complement,
        :func:`ces_env.physics.integrator.ros2_workspace`).  Both solve the same
        equations (the trajectories agree to rounding).  None: the faster one as measured
        (:data:`BLOCK_LU_DEFAULT`).
    """

    physics_substep_s: float | None = None
    rtol: float | None = None
    atol: float | None = None
    linear_algebra: str | None = None
    method: str | None = None

    def __post_init__(self) -> None:
        check_fields(self, {"physics_substep_s": Real(1e-6, 0.1, optional=True),
                            "rtol": Real(1e-12, 0.1, optional=True),
                            "atol": Real(1e-12, 0.1, optional=True),
                            "linear_algebra": Choice((None, "dense", "block")),
                            "method": Choice((None, "ros2", "ros3"))})

    def integrator(self, fidelity: str) -> str:
        """The quarter car's integrator for ``fidelity`` with these settings.

        Parameters
        ----------
        fidelity : {"dynamic", "map", "linear"}
            The fidelity.

        Returns
        -------
        str
            ``"ros2"`` or ``"ros3"`` (:data:`METHOD_DEFAULT` when :attr:`method` is None).
        """
        return METHOD_DEFAULT[fidelity] if self.method is None else self.method

    def block_lu(self, model: str, fidelity: str) -> bool:
        """Whether ``model``'s ``fidelity`` factors W by blocks with these settings.

        Parameters
        ----------
        model : {"quarter_car", "full_car"}
            Which system asks.
        fidelity : {"dynamic", "map", "linear"}
            Its fidelity.

        Returns
        -------
        bool
            True: the block LU; False: the dense LU.
        """
        if self.linear_algebra is None:
            return BLOCK_LU_DEFAULT[model, fidelity]
        return self.linear_algebra == "block"


#: ``SystemNumerics.method=None``: the quarter car's integrator per fidelity.  ROS2
#: everywhere, so that no environment id changes behaviour (docs/changelog.md's
#: versioning rule).  Measured (docs/speed.md, ``benchmarks/method_cost.py``,
#: ``benchmarks/valve_step_cost.py --method ros2,ros3``): ``map`` and ``linear`` take
#: about one ROS34PW2 substep a period where ROS2 takes four, at 0.5-0.6x the cost and
#: more accurately at the same tolerance, so ``"ros3"`` is the recommended choice there
#: (``EnvConfig(integrator="ros3")``) and the planned default of the next id version.
#: ``dynamic`` keeps ROS2: at its default tolerance ROS34PW2 is 4x less accurate (it
#: steps over a pilot opening); as accurate it needs rtol 1e-3, where it costs 0.89x,
#: next to an accuracy cliff (5e-3 at 2e-3).
METHOD_DEFAULT = {"dynamic": "ros2", "map": "ros2", "linear": "ros2"}

#: The serial step kernel of each fidelity and method (the parallel twins: ``_PARALLEL``).
_SERIAL = {("dynamic", "ros2"): step_dynamic, ("dynamic", "ros3"): step_dynamic_ros3,
           ("map", "ros2"): step_map, ("map", "ros3"): step_map_ros3,
           ("linear", "ros2"): step_linear, ("linear", "ros3"): step_linear_ros3}
_PARALLEL = {("dynamic", "ros2"): step_dynamic_parallel,
             ("dynamic", "ros3"): step_dynamic_ros3_parallel,
             ("map", "ros2"): step_map_parallel, ("map", "ros3"): step_map_ros3_parallel,
             ("linear", "ros2"): step_linear_parallel,
             ("linear", "ros3"): step_linear_ros3_parallel}


def default_step_kernel(fidelity: str):
    """The serial step kernel a default :class:`QuarterCarSystem` of ``fidelity`` runs.

    For the commands' cold-cache notices (:func:`ces_env.common.numba_cache.compile_notice`).

    Parameters
    ----------
    fidelity : {"dynamic", "map", "linear"}
        The fidelity.

    Returns
    -------
    numba dispatcher
        One of the ``step_*`` kernels of :mod:`ces_env.physics.system_kernel`.
    """
    fidelity = check_fidelity(fidelity)
    return _SERIAL[fidelity, SystemNumerics().integrator(fidelity)]

#: ``SystemNumerics.linear_algebra=None``: block LU (True) or dense (False) per model and
#: fidelity, the faster as measured by ``benchmarks/full_car_step_cost.py
#: --linear-algebra dense,block`` (docs/speed.md): only the full car's ``dynamic`` (46
#: states, four 8-state valve blocks: its LU 3.9x cheaper, a period about 0.7x).  The
#: quarter car's 12 x 12 W (one valve block) gains nothing over the dense LU, nor do
#: the reduced fidelities, whose trailing blocks are 1 x 1.
BLOCK_LU_DEFAULT = {("quarter_car", "dynamic"): False, ("quarter_car", "map"): False,
                    ("quarter_car", "linear"): False, ("full_car", "dynamic"): True,
                    ("full_car", "map"): False, ("full_car", "linear"): False}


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
    temperature_c : float, optional
        Damper (oil and gas) temperature at every reset [degC], in [-40, 150]
        (docs/model.md §15); None with ``thermal_model`` False: no temperature is
        modelled and every parameter holds at its 40 degC reference (bit for bit the
        model without this option); None with ``thermal_model``: start at 40 degC.
        ``map`` and ``linear`` build their steady maps at this temperature.
    thermal_model : bool
        Integrate the lumped damper temperature each control period (docs/model.md
        §15.4), ``dynamic`` only (the steady map of ``map`` and ``linear`` is made for one
        temperature: refused there).  Default False: no measured thermal data of this
        damper validate the lumped model.
    thermal : ThermalParams, optional
        The lumped model's heat capacity, heat transfer, ambient temperature, oil volume
        and refresh threshold (:class:`ces_env.physics.thermal.ThermalParams`); default
        ``ThermalParams()``.

    Notes
    -----
    Single and batched environments both hold one of these: one physics, one kernel.
    Each car may carry its own parameters (:meth:`set_car_params`).
    """

    def __init__(self, car: QuarterCarParams | None = None, damper: DamperParams | None = None,
                 valve: ValveParams | None = None, fidelity: str = "dynamic",
                 control_period_s: float = 1.0e-3, n_envs: int = 1,
                 numerics: SystemNumerics | None = None, map_cache_dir=None,
                 parallel: bool | None = None, temperature_c: float | None = None,
                 thermal_model: bool = False, thermal: ThermalParams | None = None) -> None:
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
        thermal_model = boolean("thermal_model", thermal_model)
        if thermal is not None and not isinstance(thermal, ThermalParams):
            raise ValidationTypeError("thermal", thermal, "must be a ThermalParams or None")
        if temperature_c is not None:
            temperature_c = check_temperature("temperature_c", temperature_c)
        if thermal_model and self.fidelity != "dynamic":
            raise ValidationError("thermal_model", thermal_model, (
                f"cannot be True with fidelity = {self.fidelity!r}: its steady valve map is "
                "made at one temperature (set temperature_c for a fixed temperature, or use "
                "fidelity='dynamic' for an evolving one)"))
        #: whether a damper temperature is modelled (docs/model.md §15)
        self.thermal_on = temperature_c is not None or thermal_model
        t_start = REFERENCE_TEMPERATURE_C if temperature_c is None else temperature_c
        self.thermal_params = thermal or ThermalParams()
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

        varrays = vmodel.arrays
        table_temps = None
        if dyn and self.thermal_on:  # the pilot tables at the temperature(s) reached
            if thermal_model and (self.valve_params.variant == "standard"
                                  or self.valve_params.pilot_table is None):
                table_temps = table_temperatures(self.thermal_params.table_step_k)
                stack = pilot_table_stack(self.valve_params, table_temps)
            else:
                stack = pilot_table_stack(self.valve_params, [t_start])
            varrays = (varrays[0], varrays[1], stack, *varrays[3:])
        self._valve_arrays = varrays
        if dyn:
            self.reduced = None
            lag = 1.0
            mi = np.array([0.0, 1.0])
            mq = np.array([0.0, 1.0])
            mdp = np.zeros((4, 2))  # two stacked 2 x 2 maps (unused)
            lc = np.zeros(2)
            self._rhs = rhs_dynamic
            self.n_states = N_DYNAMIC
            self.state_names = CAR_STATE_NAMES + VALVE_STATE_NAMES
            self.yscale = np.concatenate(([0.01, 0.1, 0.01, 0.1], vmodel.yscale))
        else:
            red = (reduced_valve(valve_at_temperature(self.valve_params, t_start),
                                 damper_at_temperature(self.damper, self.valve_params.oil,
                                                       t_start, self.thermal_params),
                                 map_cache_dir)
                   if self.thermal_on else
                   reduced_valve(self.valve_params, self.damper, map_cache_dir))
            self.reduced = red
            lag = red.lag_time_constant_s
            mi, mq, mdp, lc = (red.currents_a, red.q_m3_s, red.damper_dp_pa,
                               red.damping_n_s_per_m)
            if self.fidelity == "map":
                self._rhs = rhs_map
            else:
                self._rhs = rhs_linear
            self.n_states = N_REDUCED
            self.state_names = CAR_STATE_NAMES + ("i_eff",)
            self.yscale = np.array([0.01, 0.1, 0.01, 0.1, 1.0])
        self._maps = (np.ascontiguousarray(mi, float), np.ascontiguousarray(mq, float),
                      np.ascontiguousarray(mdp, float), np.ascontiguousarray(lc, float))
        self._vbuf, self._vidx = pack_valve(varrays)
        self._mbuf, self._midx = pack_maps(*self._maps)
        self._num = np.array([dt, self.physics_substep_s, self.atol, self.rtol,
                              float(self.jac_max_age)])
        self._static = pack_static(self._num, self.yscale, self._vbuf, self._vidx,
                                   self._mbuf, self._midx)
        self._lag_s = lag
        if parallel is None:
            parallel = self.n_envs >= PARALLEL_MIN_CARS and numba.get_num_threads() > 1
        self.parallel = bool(parallel)
        #: the integrator, ``"ros2"`` or ``"ros3"`` (:meth:`SystemNumerics.integrator`)
        self.method = self.numerics.integrator(self.fidelity)
        self._kernel = (_PARALLEL if self.parallel else _SERIAL)[self.fidelity, self.method]
        oil = self.valve_params.oil
        row = pack_car_damper(self.car, self.damper, lag, oil.density_kg_m3,
                              oil.saturation_pressure_pa,
                              kinematic_viscosity_m2_s=oil.kinematic_viscosity_m2_s)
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
        block = ((N_CAR, self.n_states - N_CAR)
                 if self.numerics.block_lu("quarter_car", self.fidelity) else None)
        work, iwork = ros2_workspace(self.n_states, block=block)
        #: per-car integrator workspaces (step size, Jacobian, LU carried across periods)
        self.work = np.tile(work, (self.n_envs, 1))
        self.iwork = np.tile(iwork, (self.n_envs, 1))
        self._entry = None
        self._kernel_args: tuple | None = None
        #: the damper temperatures and the packed rows that follow them (None: no
        #: temperature modelled), docs/model.md §15
        self.thermal_state: ThermalState | None = None
        if self.thermal_on:
            self.thermal_state = ThermalState(
                self.cp, self.vpar, self.valve_params, t_start, thermal_model,
                dt, self.thermal_params, table_temps)

    def set_method(self, method: str | None) -> None:
        """Switch the integrator of every car (``SystemNumerics.method``, docs/model.md §12).

        The stored LU factors are dropped (they belong to one method's W); the step size
        and the Jacobian carry over.  A :meth:`bound_step` made before holds the old kernel:
        bind it again.  For benchmarks that compare the methods on one environment.

        Parameters
        ----------
        method : {None, "ros2", "ros3"}
            As for :class:`SystemNumerics` (None: :data:`METHOD_DEFAULT`).
        """
        self.numerics = dataclasses.replace(self.numerics, method=method)
        self.method = self.numerics.integrator(self.fidelity)
        self._kernel = (_PARALLEL if self.parallel else _SERIAL)[self.fidelity, self.method]
        self._entry = None
        self.work[:, WS_H_LU] = 0.0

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
    def damper_temperature_c(self) -> np.ndarray | None:
        """Each car's damper temperature [degC] (a view); None: no temperature modelled."""
        return None if self.thermal_state is None else self.thermal_state.temperature_c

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
        args = self.kernel_arguments()
        if self._entry is None:
            self._entry = compiled_entry(self._kernel, args)
        bound = functools.partial(self._entry, *args)
        ts = self.thermal_state
        if ts is None or not ts.evolving:
            return bound
        power, skip = self.out[:, O_PDAMP], self.ints[:, I_SKIP]

        def step_and_heat() -> int:
            n_failed = bound()
            ts.advance(power, skip)
            return n_failed

        return step_and_heat

    @property
    def step_kernel(self):
        """The compiled step kernel this system runs (its fidelity, method, serial or
        parallel: one of the ``step_*`` kernels of :mod:`ces_env.physics.system_kernel`)."""
        return self._kernel

    def kernel_arguments(self) -> tuple:
        """The arrays the step kernels take, in their order.

        Returns
        -------
        tuple of ndarray
            ``(y, envf, cp, vpar, static, roads, out, ints, work, iwork)``.
        """
        return (self.y, self.envf, self.cp, self.vpar, self._static, self._roads, self.out,
                self.ints, self.work, self.iwork)

    def integration_settings(self) -> dict[str, float]:
        """The period and tolerances a failure message quotes
        (:func:`ces_env.physics.integrator.check_status` keywords)."""
        return {"duration_s": self.dt, "h_max_s": self.physics_substep_s, "rtol": self.rtol,
                "atol": self.atol}

    def command_and_events(self, j: int) -> tuple[float, int]:
        """Car j's command [A] of the last period and its event bits (two scalars).

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).

        Returns
        -------
        command : float
            Current command [A].
        events : int
            Event bits (:data:`ces_env.physics.system_kernel.EVENT_NAMES`).
        """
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
        """Event bits of the last period per car, a view.

        See :data:`ces_env.physics.system_kernel.EVENT_NAMES`.
        """
        return self.ints[:, I_EVENTS]

    @property
    def substeps(self) -> np.ndarray:
        """Accepted integrator substeps per car since construction (a view)."""
        return self.ints[:, I_ACCEPTED]

    # -- set-up ---------------------------------------------------------------------
    def set_roads(self, heights: list[np.ndarray], start_m, dx_m) -> None:
        """Give each car its road (heights on a uniform distance grid) [m].

        Parameters
        ----------
        heights : list of ndarray
            One 1-D array of road heights [m] per car (``n_envs`` of them), each finite
            with at least 2 samples.
        start_m : float or array_like
            Distance of each road's first sample [m], scalar or one per car.
        dx_m : float or array_like
            Sample spacing [m], positive, scalar or one per car.

        Raises
        ------
        ValueError
            The wrong number of roads or a road that :meth:`set_road` refuses.
        """
        if len(heights) != self.n_envs:
            raise ValueError(f"need {self.n_envs} road profiles, got {len(heights)}")
        starts = np.broadcast_to(np.asarray(start_m, float), self.n_envs)
        dxs = np.broadcast_to(np.asarray(dx_m, float), self.n_envs)
        for j, h in enumerate(heights):
            self.set_road(j, h, float(starts[j]), float(dxs[j]))

    def set_road(self, j: int, heights: np.ndarray, start_m: float, dx_m: float) -> None:
        """Replace car j's road, keeping the others (pads or re-sizes the store).

        Beyond its last sample a road holds its end height (the store is padded with it).

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).
        heights : ndarray
            Road heights [m], 1-D, finite, at least 2 samples.
        start_m : float
            Distance of the first sample [m].
        dx_m : float
            Sample spacing [m], finite and positive.

        Raises
        ------
        ValueError
            Heights that are not a finite 1-D array of two or more, or a bad ``dx_m``.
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

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).
        amplitude_m : float
            Stroke amplitude X [m], in [0, 0.2].
        frequency_hz : float
            Stroke frequency f [Hz], in [0, 100].

        Raises
        ------
        ValueError
            An amplitude or frequency out of range (or not finite).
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

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).
        current_a : float
            Initial current and command [A], inside the solenoid's control range.
        speed_m_s : float
            Driving speed [m/s], in [0, 100].
        distance_m : float
            Road position at t = 0 [m].

        Raises
        ------
        ValueError
            A current or speed out of range (or not finite).
        """
        lo, hi = self.current_range_a
        if not (math.isfinite(current_a) and lo <= current_a <= hi):
            raise ValueError(f"current_a = {current_a!r} is outside [{lo}, {hi}] A")
        if not (math.isfinite(speed_m_s) and 0.0 <= speed_m_s <= 100.0):
            raise ValueError(f"speed_m_s = {speed_m_s!r} is outside the allowed range [0, 100]")
        if self.thermal_state is not None:  # back at the start temperature
            self.thermal_state.reset_car(j)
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

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).
        car : QuarterCarParams, optional
            The car's own car parameters.
        damper : DamperParams, optional
            Its own damper parameters.
        valve : ValveParams, optional
            Its own valve parameters.

        Raises
        ------
        ValueError
            A field that this fidelity cannot give one car alone, named with its path.
        TypeError
            A parameter object of the wrong type.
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
                 unilateral=None, viscosity=valve.oil.kinematic_viscosity_m2_s)
        self.cp[j, C_FD0], self.cp[j, C_DYNO_AMP], self.cp[j, C_DYNO_OMEGA] = fd0, amp, om
        if not reduced:
            VALVE.pack(self.vpar[j], valve=valve, pilot_only=False,
                       dp_ref=float(self.valve_model.packed[P_DPREF]))
        if self.thermal_state is not None:  # the rows above hold at 40 degC: scale them
            self.thermal_state.capture(j, valve)
        self.car_params[j] = (car, damper, valve)

    def _args(self, j: int):
        v = self._valve_arrays
        return (self.envf[j], self.cp[j], self.vpar[j], *v[1:], *self._maps, self._roads[j],
                np.zeros(16), self.out[j])

    def _evaluate(self, j: int) -> None:
        """Fill out[j] from the current state (no time advance)."""
        dydt = np.zeros(self.n_states)
        self._rhs(self.envf[j, F_T], self.y[j], self._args(j), dydt)

    def derivatives(self, j: int = 0) -> np.ndarray:
        """Right-hand side at car j's current state and command (for analysis).

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).

        Returns
        -------
        ndarray
            Time derivatives of the car's states (``state_names``), shape
            (n_states,); the state is not changed.
        """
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

        Parameters
        ----------
        current_cmd_a : ndarray or None
            Command per car [A], shape (N,) (or a scalar for all), not checked here.
        raise_on_failure : bool
            Raise on the first failed car instead of returning the count.

        Returns
        -------
        int
            Number of cars whose integration failed in this period.

        Raises
        ------
        ces_env.physics.integrator.IntegrationError
            With ``raise_on_failure``, for the first failed car.
        """
        if current_cmd_a is not None:
            self.envf[:, F_CMD] = current_cmd_a
        args = self._kernel_args
        if args is None or args[5] is not self._roads:  # set_road may grow the store
            args = self._kernel_args = self.kernel_arguments()
        if self._entry is None:
            self._entry = compiled_entry(self._kernel, args)
        n_failed = self._entry(*args)
        ts = self.thermal_state
        if ts is not None and ts.evolving:  # operator splitting: docs/model.md §15.4
            ts.advance(self.out[:, O_PDAMP], self.ints[:, I_SKIP])
        if n_failed and raise_on_failure:
            raise_first_failure(self.ints[:, I_STATUS], self.envf[:, F_TFAIL], self.y,
                                self.state_names, self.integration_settings())
        return int(n_failed)

    def output(self, name: str) -> np.ndarray:
        """One output column by name (:data:`OUTPUT_NAMES`), shape (N,).

        Parameters
        ----------
        name : str
            One of :data:`OUTPUT_NAMES`.

        Returns
        -------
        ndarray
            A view of the column, updated by each :meth:`step`.

        Raises
        ------
        ValueError
            An unknown name.
        """
        return self.out[:, OUTPUT_NAMES.index(name)]

