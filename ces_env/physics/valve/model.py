"""The CES valve's Python front end: :class:`ValveModel` and its result :class:`ValveRun`.

:class:`ValveModel` packs a :class:`~ces_env.physics.valve.parameters.ValveParams` for the
compiled kernel (:mod:`ces_env.physics.valve.kernel`), checks the inputs (current range,
finite values, the validated flow range: :data:`VALID_FLOW_M3_S`,
:data:`VALID_PILOT_FLOW_M3_S`, reported as a :class:`ModelValidityWarning`), runs the
compiled flow bench and, for tests and benchmarks, the same problem with scipy's Radau
(:meth:`ValveModel.simulate_reference`).  May import numpy, scipy,
:mod:`ces_env.common.validation`, :mod:`ces_env.physics.integrator`,
:mod:`ces_env.physics.layout`, :mod:`ces_env.physics.tables` and the two other modules of
this package.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ces_env.common.validation import Choice, ValidationTypeError, boolean, check_range
from ces_env.physics import tables as _tables
from ces_env.physics.integrator import check_status, compiled_entry
from ces_env.physics.layout import VALVE
from ces_env.physics.valve.kernel import valve_rhs, valve_run, valve_run_ros3
from ces_env.physics.valve.parameters import (
    AUX_NAMES,
    EVENT_CAVITATION,
    N_AUX,
    N_STATES,
    S_I,
    S_PIN,
    S_PPC,
    S_PTOR,
    STATE_NAMES,
    ValveParams,
)

#: Inflow range [m^3/s] over which the full valve model is validated: 0-50 L/min, the
#: steady map's grid (:data:`ces_env.physics.reduction.DEFAULT_MAP_Q_LPM`; docs/model.md §2.6
#: puts CES valves at 0-40 L/min).  The valve is uniflow: a negative inflow drives the inlet to the
#: saturation pressure and the integration to millions of substeps.
VALID_FLOW_M3_S = (0.0, 50.0 / 60000.0)
#: Inflow range [m^3/s] of the pilot stage alone (``pilot_only``), 0-5 L/min [est: the
#: paper's pilot bench and ``ces-valve bench`` run 0-3 L/min; at 20 L/min the shim is at
#: its stroke end and the pilot pressure passes 170 bar, twice what docs/model.md §2.6
#: expects of a pilot].
VALID_PILOT_FLOW_M3_S = (0.0, 5.0 / 60000.0)


class ModelValidityWarning(UserWarning):
    """An input outside the range a model is validated for (the result is kept)."""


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
        Inputs held over each period, shape (N,): current command [A], inflow [m^3/s] and
        outlet pressure [Pa abs].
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
        """One state column by name (see :data:`STATE_NAMES`).

        Parameters
        ----------
        name : str
            One of :data:`STATE_NAMES` (``"i"``, ``"x_p"``, ..., ``"p_pc"``).

        Returns
        -------
        ndarray
            Shape (N,), in SI units.

        Raises
        ------
        ValueError
            An unknown name.
        """
        return self.states[:, STATE_NAMES.index(name)]

    def output(self, name: str) -> np.ndarray:
        """One diagnostic column by name (see :data:`AUX_NAMES`).

        Parameters
        ----------
        name : str
            One of :data:`AUX_NAMES` (``"q_inner_m3_s"``, ..., ``"a_eff_pilot_m2"``).

        Returns
        -------
        ndarray
            Shape (N,), in the unit its name ends with.

        Raises
        ------
        ValueError
            An unknown name.
        """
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
        self._run_entry = {}  # compiled entries of valve_run(_ros3), bound on first use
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
        """Typical magnitude of each state, for error control and Jacobian increments
        (docs/model.md §12): 1 A, the strokes, the poppet velocity scale
        (``Numerics.poppet_velocity_scale_m_s``), 1 MPa."""
        p = self.params
        vs = p.numerics.poppet_velocity_scale_m_s
        if vs is None:  # a full-stroke oscillation at each poppet's natural frequency
            v_pilot = p.pilot.max_stroke_m * math.sqrt(p.pilot.shim_rate_n_per_m
                                                       / p.pilot.moving_mass_kg)
            v_main = p.main.max_lift_m * math.sqrt(p.main.spring_rate_n_per_m
                                                   / p.main.moving_mass_kg)
        else:
            v_pilot = v_main = vs
        return np.array([
            1.0, p.pilot.max_stroke_m, v_pilot, p.main.max_lift_m, v_main,
            1.0e6, 1.0e6, 1.0e6,
        ])

    def check_current(self, current_a: np.ndarray | float, name: str = "current") -> None:
        """Raise ValueError unless every current is finite and inside the control range.

        Parameters
        ----------
        current_a : float or ndarray
            Current(s) [A], each in ``[current_min_a, current_max_a]`` of the solenoid
            (with 1e-12 A of slack).
        name : str
            What the error message calls the value.

        Raises
        ------
        ValueError
            A NaN or inf, or a current outside the range (the message gives the first).
        """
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
        """Valve at rest: poppets on their seats, pressures at the outlet pressure.

        Parameters
        ----------
        current_a : float
            Delivered current of the initial state [A], checked by :meth:`check_current`.
        p_out_pa : float
            Outlet pressure [Pa abs], the initial pressure of the three volumes.

        Returns
        -------
        ndarray
            The 8 states (:data:`STATE_NAMES`), SI units.
        """
        self.check_current(current_a, "current_a")
        y = np.zeros(N_STATES)
        y[S_I] = current_a
        y[S_PIN] = y[S_PTOR] = y[S_PPC] = p_out_pa
        return y

    def derivatives(self, y: np.ndarray, i_cmd: float, q_in: float, p_out: float,
                    t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Right-hand side and diagnostics at one state (for analysis and the reference).

        Calls the compiled :func:`ces_env.physics.valve.kernel.valve_rhs`; the inputs are
        not checked.

        Parameters
        ----------
        y : ndarray
            The 8 states (:data:`STATE_NAMES`), SI units.
        i_cmd : float
            Current command [A].
        q_in : float
            Inflow into the valve inlet [m^3/s].
        p_out : float
            Outlet pressure [Pa abs].
        t : float
            Time [s] (the valve is autonomous; unused).

        Returns
        -------
        dydt : ndarray
            Time derivatives of the 8 states.
        aux : ndarray
            The :data:`AUX_NAMES` diagnostics, shape (N_AUX,).
        """
        dydt = np.zeros(N_STATES)
        aux = np.zeros(N_AUX)
        args = (np.array([i_cmd, q_in, p_out], float), *self.arrays, aux)
        valve_rhs(t, np.asarray(y, float), args, dydt)
        return dydt, aux

    def _run_inputs(self, i_cmd_a, q_in_m3_s, p_out_pa
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The inputs of a run as arrays (:func:`_inputs`), the currents checked."""
        i_cmd, q_in, p_out = _inputs(i_cmd_a, q_in_m3_s, p_out_pa)
        self.check_current(i_cmd, "i_cmd_a")
        return i_cmd, q_in, p_out

    def _start_state(self, i_cmd: np.ndarray, p_out: np.ndarray, y0) -> np.ndarray:
        """``y0`` as a float array, or :meth:`initial_state` at the first inputs."""
        if y0 is None:
            return self.initial_state(float(i_cmd[0]), float(p_out[0]))
        return np.array(y0, dtype=float)

    def simulate(self, i_cmd_a, q_in_m3_s, p_out_pa=1.0e5, dt_s: float = 1.0e-3,
                 y0: np.ndarray | None = None, method: str = "ros2") -> ValveRun:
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
        method : {"ros2", "ros3"}
            The integrator (docs/model.md §12): ROS2 (the default) or the third-order
            ROS34PW2 (:func:`ces_env.physics.integrator.ros3_advance_ws`), at the same
            tolerances (``params.numerics``).
        """
        method = Choice(("ros2", "ros3")).check("method", method)
        i_cmd, q_in, p_out = self._run_inputs(i_cmd_a, q_in_m3_s, p_out_pa)
        check_range("dt_s", dt_s, 1.0e-6, 1.0, lo_open=True)
        y = self._start_state(i_cmd, p_out, y0)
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
        entry = self._run_entry.get(method)
        if entry is None:
            kernel = valve_run if method == "ros2" else valve_run_ros3
            entry = self._run_entry[method] = compiled_entry(kernel, args)
        status, t_fail, k = entry(*args)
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
            Inflows into the valve inlet (into the pilot chamber with ``pilot_only``)
            [m^3/s].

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
        Pressures are not clamped at saturation; ``cavitation`` reports a period-end
        pressure at or below it.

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
        rtol : float
            Relative tolerance of Radau [-].
        atol_scale : float
            Absolute tolerance in units of :attr:`yscale` [-].

        Returns
        -------
        ValveRun
            With ``substeps = 0`` (not counted) and no validity check.

        Raises
        ------
        ValueError
            A current outside the control range, a NaN or inf input, or inputs of
            mismatched shapes.
        ces_env.physics.integrator.IntegrationError
            When a ``solve_ivp`` call fails.
        """
        from scipy.integrate import solve_ivp

        i_cmd, q_in, p_out = self._run_inputs(i_cmd_a, q_in_m3_s, p_out_pa)
        y = self._start_state(i_cmd, p_out, y0)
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
