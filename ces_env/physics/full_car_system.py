"""The nonlinear full car with four CES corners: the Python front end (docs/model.md §14.1).

A batch of N full cars (:class:`FullCarSystem`), each a body of three degrees of freedom
(heave, pitch, roll) on four corners that are the quarter car's damper and CES valve at
one fidelity (``dynamic``, ``map`` or ``linear``), advanced one control period at a time
by the compiled kernels of :mod:`ces_env.physics.full_car_kernel`.  Every corner's
parameters, command, road row and outputs are a row of an inner
:class:`~ces_env.physics.system.QuarterCarSystem` of 4 N cars (its corner quarter car of
:meth:`ces_env.physics.full_car.FullCarParams.corner_quarter_car`): that system packs
them, picks the substep and tolerances, builds the reduced valve and sets each corner's
static damper force and valve at rest, exactly as for a quarter car, and the full car's
kernel reads its arrays.  Roads: a left and a right track (the front wheels at the
distance ``s``, the rear ones on the same tracks at ``s - L``, the wheelbase behind), or
four corner profiles with their own delays.  Manoeuvres: lateral and longitudinal
accelerations as body loads (:func:`ces_env.physics.full_car.manoeuvre_body_loads`).

May import numpy, :mod:`ces_env.common.validation` and the physics modules below it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ces_env.common.validation import (
    ValidationError,
    ValidationTypeError,
    boolean,
    check_range,
    choice,
    integer,
)
from ces_env.physics.damper import DamperParams
from ces_env.physics.full_car import (
    CORNERS,
    FullCarParams,
    full_car_matrices,
    manoeuvre_body_loads,
)
from ces_env.physics.full_car_kernel import (
    BODY_STATE_NAMES,
    CORNER_EVENT_SHIFT,
    N_FULL_CAR,
    WHEEL0,
    fc_rhs_dynamic,
    fc_rhs_linear,
    fc_rhs_map,
    fc_step_dynamic,
    fc_step_linear,
    fc_step_map,
    scratch_size,
)
from ces_env.physics.full_car_partitioned import (
    fcp_step_dynamic,
    fcp_step_dynamic_ros3,
    fcp_step_linear,
    fcp_step_linear_ros3,
    fcp_step_map,
    fcp_step_map_ros3,
)
from ces_env.physics.integrator import (
    WS_H_LU,
    WS_H_NEXT,
    WS_JAC_AGE,
    compiled_entry,
    raise_first_failure,
    ros2_workspace,
)
from ces_env.physics.layout import (
    F_CMD,
    FI_FZ,
    FI_MX,
    FI_MY,
    FI_T,
    FI_TFAIL,
    FULL_BODY,
    FULL_OUTPUT_NAMES,
    I_EVENTS,
    I_STATUS,
    N_FI,
    N_FO,
    N_I,
    OUTPUT_NAMES,
)
from ces_env.physics.system import QuarterCarSystem, SystemNumerics
from ces_env.physics.system_kernel import EVENT_NAMES, N_CAR, pack_static
from ces_env.physics.valve import ValveParams
from ces_env.roads import RoadProfile

#: Per-fidelity (step kernel, right-hand side) of the full car.
_KERNELS = {"dynamic": (fc_step_dynamic, fc_rhs_dynamic), "map": (fc_step_map, fc_rhs_map),
            "linear": (fc_step_linear, fc_rhs_linear)}
#: Per-fidelity step kernel of the partitioned full car (docs/model.md §14.2).
_PARTITIONED = {("dynamic", "ros2"): fcp_step_dynamic, ("map", "ros2"): fcp_step_map,
                ("linear", "ros2"): fcp_step_linear, ("dynamic", "ros3"): fcp_step_dynamic_ros3,
                ("map", "ros3"): fcp_step_map_ros3, ("linear", "ros3"): fcp_step_linear_ros3}
#: How the corners and the body are integrated (docs/model.md §14.1-14.2).
COUPLINGS = ("partitioned", "monolithic")
#: State scales of the body and the wheels (error norm, difference increments)
#: [numerical]: 1 cm and 0.1 m/s as the quarter car's, 0.01 rad and 0.1 rad/s.
_CAR_YSCALE = (0.01, 0.1, 0.01, 0.1, 0.01, 0.1) + (0.01, 0.1) * 4
_EVENT_MASK = (1 << CORNER_EVENT_SHIFT) - 1


class FullCarSystem:
    """A batch of N full cars, four CES corners each, advanced one control period at a time.

    Parameters
    ----------
    car : FullCarParams, optional
        Body, geometry, axles and tyres, shared by the batch (default: the mid-size sedan
        of docs/model.md §14).
    damper, valve : DamperParams, ValveParams, optional
        The damper and valve of every corner (defaults as the quarter car's).
    fidelity : {"dynamic", "map", "linear"}
        How each corner's valve is represented (docs/model.md §10).
    control_period_s : float
        Period over which the commands and body loads are held [s], in [1e-4, 0.1].
    n_envs : int
        Number of full cars, in [1, 25000].
    numerics : SystemNumerics, optional
        Substep, tolerances and method (as the quarter car's: their defaults per
        fidelity); ``method="ros3"`` (ROS34PW2) integrates the corners of the partitioned
        coupling, and the monolithic coupling refuses it (its kernels are ROS2's).
    map_cache_dir : path, optional
        Where the steady valve map is cached (``map`` and ``linear``).
    unilateral_tyre : bool
        True (default): a tyre cannot pull; its load is clipped at zero and a lift-off
        flagged, as the quarter car's (docs/model.md §4).  False: the linear tyre.
    coupling : {"partitioned", "monolithic"}
        ``"partitioned"`` (default): each control period integrates the four corners as
        quarter cars on their own substeps, coupled through the body once a period by
        exact impulses (docs/model.md §14.2; about 4 quarter cars' cost).
        ``"monolithic"``: one ROS2 integration of the whole state (§14.1; the reference
        the partitioned scheme is validated against, 2-2.5x its cost).

    Notes
    -----
    State per car (:attr:`state_names`): the body's heave, pitch (+ nose down) and roll
    (+ left side up) and their rates, the four wheels' positions and velocities (CORNERS
    order), then each corner's quarter-car states after its four car states (the 8
    valve states or ``i_eff``), all deviations from static equilibrium.  The inner
    quarter-car system :attr:`corners` holds the corners' rows: car ``j``'s corner ``k``
    is its row ``4 j + k``.
    """

    def __init__(self, car: FullCarParams | None = None, damper: DamperParams | None = None,
                 valve: ValveParams | None = None, fidelity: str = "dynamic",
                 control_period_s: float = 1.0e-3, n_envs: int = 1,
                 numerics: SystemNumerics | None = None, map_cache_dir=None,
                 unilateral_tyre: bool = True, coupling: str = "partitioned") -> None:
        self.car = FullCarParams() if car is None else car
        if not isinstance(self.car, FullCarParams):
            raise ValidationTypeError("car", car, "must be a FullCarParams or None")
        self.n_envs = integer("n_envs", n_envs, 1, 25000)
        self.unilateral_tyre = boolean("unilateral_tyre", unilateral_tyre)
        self.coupling = choice("coupling", coupling, COUPLINGS)
        n = self.n_envs
        self._corner_cars = [self.car.corner_quarter_car(c).replace(
            unilateral_tyre=self.unilateral_tyre) for c in CORNERS]
        qc = QuarterCarSystem(car=self._corner_cars[0], damper=damper, valve=valve,
                              fidelity=fidelity, control_period_s=control_period_s,
                              n_envs=4 * n, numerics=numerics, map_cache_dir=map_cache_dir,
                              parallel=False)
        for j in range(n):
            for k in range(1, 4):
                qc.set_car_params(4 * j + k, car=self._corner_cars[k])
        #: the corners' quarter-car rows (car j's corner k is row 4 j + k)
        self.corners = qc
        self.fidelity = qc.fidelity
        self.damper = qc.damper
        self.valve_params = qc.valve_params
        self.dt = qc.dt
        self.physics_substep_s = qc.physics_substep_s
        self.rtol, self.atol = qc.rtol, qc.atol
        self.current_range_a = qc.current_range_a
        self.reduced = qc.reduced
        self.n_block = qc.n_states - N_CAR
        self.n_states = N_FULL_CAR + 4 * self.n_block
        block_names = qc.state_names[N_CAR:]
        self.state_names: tuple[str, ...] = (
            BODY_STATE_NAMES
            + tuple(f"{q}_{c}" for c in CORNERS for q in ("z_u", "v_u"))
            + tuple(f"{q}_{c}" for c in CORNERS for q in block_names))
        self.yscale = np.concatenate((_CAR_YSCALE, np.tile(qc.yscale[N_CAR:], 4)))
        self._kernel, self._rhs = _KERNELS[self.fidelity]
        if self.coupling == "monolithic" and qc.method != "ros2":
            raise ValidationError("numerics.method", qc.method,
                                  "the monolithic full car integrates with ROS2 only: None "
                                  "or 'ros2' (the partitioned one takes 'ros3' too)")
        if self.coupling == "partitioned":
            # the corners' method: the inner quarter-car system's (its workspaces fit both)
            self._kernel = _PARTITIONED[self.fidelity, qc.method]
        #: body parameters (FB_* columns of ces_env.physics.layout.FULL_BODY)
        self.fb = np.tile(FULL_BODY.pack(car=self.car), (n, 1))
        #: full-car floats (FI_* columns): body loads, time
        self.fenv = np.zeros((n, N_FI))
        self.fout = np.zeros((n, N_FO))
        self.ints = np.zeros((n, N_I), dtype=np.int64)
        self.y = np.zeros((n, self.n_states))
        self.numerics = qc.numerics
        #: the monolithic integration's static buffer and per-car workspaces (None when
        #: partitioned: its corners use the inner system's own, ``corners.work``)
        self._static = self.work = self.iwork = None
        if self.coupling == "monolithic":
            # the quarter car's packed valve tables and maps with the full car's state
            # scales (the inner system's own buffers: one packing for both)
            self._static = pack_static(qc._num, self.yscale, qc._vbuf, qc._vidx, qc._mbuf,
                                       qc._midx)
            block = ((N_FULL_CAR, self.n_block)
                     if self.numerics.block_lu("full_car", self.fidelity) else None)
            work, iwork = ros2_workspace(self.n_states, block=block)
            self.work = np.tile(work, (n, 1))
            self.iwork = np.tile(iwork, (n, 1))
        self._delays = np.zeros((n, 4))
        #: the corners' commands, a (N, 4) view of their INPUTS rows
        self._commands = qc.envf.reshape(n, 4, -1)[:, :, F_CMD]
        self._entry = None
        self._kernel_args: tuple | None = None
        # the body-load gains of one m/s^2 (manoeuvre_body_loads is linear in both)
        self._roll_per_ay = float(manoeuvre_body_loads(self.car, 1.0, 0.0)[2])
        self._pitch_per_ax = float(manoeuvre_body_loads(self.car, 0.0, 1.0)[1])
        # static equilibrium on four road heights (reset): the linear springs, bars,
        # gas spring and tyres, K q = R_z z_r
        m = full_car_matrices(self.car, 0.0, self.damper.gas_stiffness_n_per_m)
        self._static_gain = np.linalg.solve(m.stiffness, m.road_height)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_entry"] = None
        state["_kernel_args"] = None
        del state["_commands"]  # a view: made again from the unpickled rows
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._commands = self.corners.envf.reshape(self.n_envs, 4, -1)[:, :, F_CMD]

    # -- the arrays the kernels read --------------------------------------------------
    def _views(self) -> tuple[np.ndarray, ...]:
        """The inner system's per-corner arrays as (N, 4, ...) views."""
        qc = self.corners
        n = self.n_envs
        return (qc.envf.reshape(n, 4, -1), qc.cp.reshape(n, 4, -1),
                qc.vpar.reshape(n, 4, -1), qc.roads.reshape(n, 4, -1),
                qc.out.reshape(n, 4, -1))

    def _kernel_arguments(self) -> tuple:
        cenv, cp, vpar, roads, out = self._views()
        if self.coupling == "partitioned":  # the corners' own scales and workspaces
            qc = self.corners
            n = self.n_envs
            return (self.y, self.fenv, cenv, cp, self.fb, vpar, qc._static, roads, out,
                    self.fout, self.ints, qc.work.reshape(n, 4, -1),
                    qc.iwork.reshape(n, 4, -1))
        return (self.y, self.fenv, cenv, cp, self.fb, vpar, self._static, roads, out,
                self.fout, self.ints, self.work, self.iwork)

    def _args(self, j: int) -> tuple:
        """The right-hand side's arguments for car j (Python calls)."""
        cenv, cp, vpar, roads, out = self._views()
        v = self.corners.valve_model.arrays
        maps = self.corners._maps
        return (cenv[j], self.fenv[j], cp[j], self.fb[j], vpar[j], *v[1:], *maps, roads[j],
                np.zeros(16), out[j], self.fout[j],
                np.zeros(scratch_size(N_CAR + self.n_block)))

    def _evaluate(self, j: int) -> None:
        """Fill car j's outputs from its state (no time advance)."""
        self._rhs(self.fenv[j, FI_T], self.y[j], self._args(j), np.zeros(self.n_states))

    def derivatives(self, j: int = 0) -> np.ndarray:
        """Right-hand side at car j's state, commands and loads (for analysis).

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).

        Returns
        -------
        ndarray
            Time derivatives of the states (:attr:`state_names`), shape (n_states,); the
            state is not changed (the outputs are refreshed).
        """
        dydt = np.zeros(self.n_states)
        self._rhs(self.fenv[j, FI_T], self.y[j].copy(), self._args(j), dydt)
        return dydt

    # -- roads ------------------------------------------------------------------------
    def set_road(self, j: int, left: Any, right: RoadProfile | None = None) -> None:
        """Give car j a two-track road: the left wheels on ``left``, the right on ``right``.

        The front axle is at the distance ``s`` (:meth:`reset`'s ``distance_m`` plus the
        distance driven), the rear axle the wheelbase ``L`` behind it on the same tracks
        (``s - L``): at speed ``v`` the rear wheels see the front ones' road ``L / v``
        later (docs/model.md §14.1).

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).
        left : RoadProfile or two-track road
            The left track; or a two-track road (an object with ``left`` and ``right``
            RoadProfiles, e.g. ``ces_env.roads`` two-track roads) with ``right`` None.
        right : RoadProfile, optional
            The right track.

        Raises
        ------
        ValidationTypeError
            Tracks that are not RoadProfiles.
        """
        if right is None and hasattr(left, "left") and hasattr(left, "right"):
            left, right = left.left, left.right
        wb = self.car.wheelbase_m
        self.set_corner_roads(j, (left, right, left, right), (0.0, 0.0, wb, wb))

    def set_corner_roads(self, j: int, profiles: Sequence[RoadProfile],
                         delays_m: Sequence[float] | None = None) -> None:
        """Give car j's four wheels their own road profiles and distance delays.

        Wheel ``k`` reads ``profiles[k]`` at ``s - delays_m[k]``, ``s`` the front axle's
        distance.

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).
        profiles : sequence of 4 RoadProfile
            One per corner, CORNERS order.
        delays_m : sequence of 4 float, optional
            How far behind the front axle each wheel reads its profile [m], each in
            [0, 100]; None: ``(0, 0, L, L)``, the rear axle a wheelbase behind.

        Raises
        ------
        ValidationError
            Not four profiles, or a delay out of range.
        ValidationTypeError
            A profile that is not a RoadProfile.
        """
        j = self._car_index(j)
        if len(profiles) != 4:
            raise ValidationError("profiles", profiles, "must be four RoadProfiles, "
                                  f"one per corner {CORNERS}")
        if delays_m is None:
            wb = self.car.wheelbase_m
            delays_m = (0.0, 0.0, wb, wb)
        if len(delays_m) != 4:
            raise ValidationError("delays_m", delays_m, f"must be four delays [m], {CORNERS}")
        for k, (prof, delay) in enumerate(zip(profiles, delays_m, strict=True)):
            if not isinstance(prof, RoadProfile):
                raise ValidationTypeError(f"profiles[{k}]", prof, "must be a RoadProfile")
            self._delays[j, k] = check_range(f"delays_m[{k}]", delay, 0.0, 100.0, unit="m")
            self.corners.set_road(4 * j + k, prof.heights_m, prof.start_m, prof.dx_m)

    # -- reset ------------------------------------------------------------------------
    def _car_index(self, j: int) -> int:
        return integer("j", j, 0, self.n_envs - 1)

    def reset(self, j: int, current_a: float | Sequence[float], speed_m_s: float,
              distance_m: float = 0.0) -> None:
        """Put car j at rest in static equilibrium at the start of its road.

        Each corner as the quarter car's reset: its valve at rest at the reservoir
        pressure, its current at ``current_a``, its static damper force evaluated.  The
        body and wheels in the static equilibrium of the linear springs, bars, gas
        springs and tyres on the four road heights at the start (zero on a flat start).
        The body loads are set to zero.

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).
        current_a : float or sequence of 4 float
            Initial current and command [A], one or per corner, inside the solenoid's
            range.
        speed_m_s : float
            Driving speed [m/s], in [0, 100].
        distance_m : float
            The front axle's road distance at t = 0 [m].

        Raises
        ------
        ValueError
            A current or speed out of range.
        """
        j = self._car_index(j)
        cur = np.broadcast_to(np.asarray(current_a, float), (4,))
        qc = self.corners
        z_r0 = np.zeros(4)
        self.y[j] = 0.0
        for k in range(4):
            row = 4 * j + k
            qc.reset(row, float(cur[k]), speed_m_s, distance_m - self._delays[j, k])
            z_r0[k] = qc.y[row, 0]  # the road height under the wheel at the start
            off = N_FULL_CAR + self.n_block * k
            self.y[j, off:off + self.n_block] = qc.y[row, N_CAR:]
        self.y[j, :N_FULL_CAR:2] = self._static_gain @ z_r0  # the positions; rates 0
        self.fenv[j] = 0.0
        self.ints[j, I_EVENTS] = 0
        self.ints[j, I_STATUS] = 0
        if self.work is not None:  # monolithic (the corners' were reset by qc.reset)
            self.work[j, WS_H_NEXT] = 0.0
            self.work[j, WS_H_LU] = 0.0
            self.work[j, WS_JAC_AGE] = 1.0e18
        self._evaluate(j)

    # -- stepping ---------------------------------------------------------------------
    def set_body_loads(self, heave_force_n: Any = 0.0, pitch_moment_n_m: Any = 0.0,
                       roll_moment_n_m: Any = 0.0) -> None:
        """Set the body loads every car holds from the next period on.

        Parameters
        ----------
        heave_force_n : float or array_like
            Heave force on the body, + up [N], one or per car.
        pitch_moment_n_m : float or array_like
            Pitch moment, + nose down [N m], one or per car.
        roll_moment_n_m : float or array_like
            Roll moment, + left side up [N m], one or per car.

        Raises
        ------
        ValidationError
            A non-finite load.
        """
        for col, name, value in ((FI_FZ, "heave_force_n", heave_force_n),
                                 (FI_MY, "pitch_moment_n_m", pitch_moment_n_m),
                                 (FI_MX, "roll_moment_n_m", roll_moment_n_m)):
            v = np.broadcast_to(np.asarray(value, float), (self.n_envs,))
            if not np.all(np.isfinite(v)):
                raise ValidationError(name, value, "must be finite")
            self.fenv[:, col] = v

    def step(self, current_cmd_a: Any = None, lateral_acceleration_m_s2: Any = None,
             longitudinal_acceleration_m_s2: Any = None,
             raise_on_failure: bool = True) -> int:
        """Advance every car by one control period with the commands and loads held.

        Parameters
        ----------
        current_cmd_a : array_like or None
            Commands [A]: shape (N, 4), (4,) (all cars) or a scalar; None keeps the last
            ones.  Not checked here (as the quarter car's :meth:`QuarterCarSystem.step`).
        lateral_acceleration_m_s2 : float or array_like, optional
            The car's lateral acceleration, + to the left [m/s^2], one or per car: held
            as the roll moment of :func:`ces_env.physics.full_car.manoeuvre_body_loads`.
            None keeps the last loads.
        longitudinal_acceleration_m_s2 : float or array_like, optional
            Longitudinal acceleration, + forward [m/s^2]: the pitch moment, likewise.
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
            self._commands[:] = current_cmd_a  # broadcast onto (N, 4)
        if lateral_acceleration_m_s2 is not None:
            self.fenv[:, FI_MX] = self._roll_per_ay * np.broadcast_to(
                _finite_accel("lateral_acceleration_m_s2", lateral_acceleration_m_s2),
                (self.n_envs,))
        if longitudinal_acceleration_m_s2 is not None:
            self.fenv[:, FI_MY] = self._pitch_per_ax * np.broadcast_to(
                _finite_accel("longitudinal_acceleration_m_s2",
                              longitudinal_acceleration_m_s2), (self.n_envs,))
        args = self._kernel_args
        if args is None or args[7].base is not self.corners.roads:  # set_road may grow the store
            args = self._kernel_args = self._kernel_arguments()
        if self._entry is None:
            self._entry = compiled_entry(self._kernel, args)
        n_failed = self._entry(*args)
        if n_failed and raise_on_failure:
            raise_first_failure(self.ints[:, I_STATUS], self.fenv[:, FI_TFAIL], self.y,
                                self.state_names,
                                {"duration_s": self.dt, "h_max_s": self.physics_substep_s,
                                 "rtol": self.rtol, "atol": self.atol})
        return int(n_failed)

    # -- outputs ----------------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        """Time of each car since its reset [s] (a view)."""
        return self.fenv[:, FI_T]

    @property
    def commands(self) -> np.ndarray:
        """Each corner's current command, held over the next period [A], (N, 4) (a view)."""
        return self._commands

    @property
    def status(self) -> np.ndarray:
        """Integration status of each car's last period (0: ok; a view)."""
        return self.ints[:, I_STATUS]

    @property
    def events(self) -> np.ndarray:
        """Event bits of the last period per car and corner, shape (N, 4) (a copy).

        Each entry is the quarter car's bits (:data:`ces_env.physics.system_kernel.
        EVENT_NAMES`) of that corner.
        """
        ev = self.ints[:, I_EVENTS]
        return np.stack([(ev >> (CORNER_EVENT_SHIFT * k)) & _EVENT_MASK for k in range(4)],
                        axis=1)

    def event_names(self, j: int = 0) -> dict[str, tuple[str, ...]]:
        """The events of car j's last period, by corner name.

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).

        Returns
        -------
        dict of str to tuple of str
            Corner (CORNERS) to its event names (``EVENT_NAMES`` values).
        """
        ev = self.events[self._car_index(j)]
        return {c: tuple(name for bit, name in EVENT_NAMES.items() if int(ev[k]) & bit)
                for k, c in enumerate(CORNERS)}

    @property
    def liftoff(self) -> np.ndarray:
        """Whether each wheel lost contact during the last period, shape (N, 4) (bool)."""
        from ces_env.physics.system_kernel import EV_LIFTOFF

        return (self.events & EV_LIFTOFF) != 0

    def corner_output(self, name: str) -> np.ndarray:
        """One corner output of every car and corner, shape (N, 4) (a view).

        The quarter car's outputs (:data:`ces_env.physics.layout.OUTPUT_NAMES`) per
        corner, with ``body_acceleration_m_s2``, ``body_position_m`` and
        ``body_velocity_m_s`` those of the body point above the wheel and
        ``wheel_acceleration_m_s2`` with the anti-roll bar's force.

        Parameters
        ----------
        name : str
            One of :data:`ces_env.physics.layout.OUTPUT_NAMES`.

        Returns
        -------
        ndarray
            Updated by each :meth:`step`.

        Raises
        ------
        ValueError
            An unknown name.
        """
        k = OUTPUT_NAMES.index(choice("name", name, OUTPUT_NAMES))
        return self.corners.out.reshape(self.n_envs, 4, -1)[:, :, k]

    def body_output(self, name: str) -> np.ndarray:
        """One body output of every car, shape (N,) (a view).

        Parameters
        ----------
        name : str
            One of :data:`ces_env.physics.layout.FULL_OUTPUT_NAMES` (heave, pitch and
            roll accelerations, positions and rates, the body loads, the bar forces).

        Returns
        -------
        ndarray
            Updated by each :meth:`step`.

        Raises
        ------
        ValueError
            An unknown name.
        """
        k = FULL_OUTPUT_NAMES.index(choice("name", name, FULL_OUTPUT_NAMES))
        return self.fout[:, k]

    def snapshot(self, j: int = 0) -> dict[str, Any]:
        """Car j's main outputs of the last period, as plain arrays and floats.

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).

        Returns
        -------
        dict
            ``deflection_m``, ``deflection_rate_m_s``, ``damper_force_n``,
            ``tyre_load_n`` (each (4,), CORNERS order), ``liftoff`` ((4,) bool), and the
            body's :data:`~ces_env.physics.layout.FULL_OUTPUT_NAMES` (floats).
        """
        j = self._car_index(j)
        snap: dict[str, Any] = {
            name: self.corner_output(name)[j].copy()
            for name in ("deflection_m", "deflection_rate_m_s", "damper_force_n",
                         "tyre_load_n")}
        snap["liftoff"] = self.liftoff[j].copy()
        snap.update({name: float(self.fout[j, k]) for k, name in enumerate(FULL_OUTPUT_NAMES)})
        return snap

    def wheel_states(self, j: int = 0) -> np.ndarray:
        """Car j's wheel positions and velocities, shape (4, 2) [m, m/s] (a copy).

        Parameters
        ----------
        j : int
            Car index, in [0, n_envs).

        Returns
        -------
        ndarray
            Rows in CORNERS order: ``z_u`` and ``z_u'``.
        """
        j = self._car_index(j)
        return self.y[j, WHEEL0:N_FULL_CAR].reshape(4, 2).copy()


def _finite_accel(name: str, value: Any) -> np.ndarray:
    """An acceleration (scalar or per car) as a finite float array [m/s^2]."""
    x = np.asarray(value, float)
    if not np.all(np.isfinite(x)):
        raise ValidationError(name, value, "must be finite [m/s^2]")
    return x

