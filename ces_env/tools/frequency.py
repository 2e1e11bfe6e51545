"""Frequency response: transmissibility, variance gain and band indices (docs/model.md §8).

Two ways to see how a suspension passes road height ``z_r`` to an output ``y`` (body
acceleration, dynamic tyre force, deflection, ...), both per metre of road height:

* :func:`transmissibility` -- the linear passive quarter car (docs/model.md §4) with a
  viscous damper ``c`` (e.g. the ``c(i)`` the valve gives at a current) and the gas
  spring, from its python-control transfer functions: ``|H(j 2 pi f)|``;
* :func:`variance_gain` -- for any closed loop, semi-active or not, the gain measured on
  sine roads at steady state::

      G_y(f) = sqrt( sum y^2 / sum z_r^2 )

  over an integer number of road periods after the transients (window means removed
  by default, see :func:`variance_gain`), one run per frequency,
  with any controller given as a callable ``policy(obs, info) -> action``.  For a linear
  system this *is* ``|H(j 2 pi f)|``; for a semi-active one it is the usual nonlinear
  generalisation (Savaresi et al., *Semi-Active Suspension Control Design for Vehicles*,
  2010, ch. 3).

:func:`band_indices` integrates a gain over the comfort (body, 0.5-4 Hz) and
road-holding (wheel, 4-20 Hz) bands and normalises it by a passive reference, so the
reference scores exactly 1 and a lower number is better.  :func:`plot_frequency_responses`
overlays several controllers.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ces_env import roads as _roads
from ces_env.common.files import save_figure
from ces_env.env.config import whole_periods_s
from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.physics.car import QuarterCarParams, road_transmissibility
from ces_env.physics.damper import DamperParams
from ces_env.physics.reduction import reduced_valve
from ces_env.physics.valve import ValveParams

#: Outputs measured by default (keys of ``info`` / :data:`ces_env.physics.system.OUTPUT_NAMES`).
DEFAULT_OUTPUTS: tuple[str, ...] = ("body_acceleration_m_s2", "tyre_force_dynamic_n",
                                    "deflection_m")
#: Comfort (body) band [Hz] [std: docs/model.md §8, "about 0-4 Hz"; starts at 0.5 Hz, the
#: lower end of ISO 2631-1's Wk range, so that a sine road stays a few metres long].
COMFORT_BAND_HZ: tuple[float, float] = (0.5, 4.0)
#: Road-holding (wheel) band [Hz] [std: docs/model.md §8, "about 4-20 Hz"].
ROAD_HOLDING_BAND_HZ: tuple[float, float] = (4.0, 20.0)
#: A log-spaced grid covering both bands [Hz].
DEFAULT_FREQUENCIES_HZ: tuple[float, ...] = tuple(
    float(f) for f in np.round(np.geomspace(0.5, 20.0, 17), 4))

Policy = Callable[[np.ndarray, dict], Any]


@dataclass(frozen=True)
class FrequencyResponse:
    """Gain of outputs over road height at a set of frequencies.

    Attributes
    ----------
    label : str
        Name of the controller or damper setting (legend text).
    freq_hz : ndarray
        Frequencies, ascending [Hz].
    gain : dict of str to ndarray
        ``|y| / |z_r|`` per output name, each shaped like ``freq_hz``, in the output's
        unit per metre of road height (``body_acceleration_m_s2``: 1/s^2,
        ``tyre_force_dynamic_n``: N/m, ``deflection_m`` and ``body_displacement_m``: -).
    method : str
        ``"transfer_function"`` or ``"variance_gain"``.
    meta : dict
        Settings that produced it (damping, current, amplitude, speed, windows, ...).
    """

    label: str
    freq_hz: np.ndarray
    gain: dict[str, np.ndarray]
    method: str
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = np.asarray(self.freq_hz, float)
        if f.ndim != 1 or f.size == 0 or np.any(~np.isfinite(f)) or np.any(f <= 0) \
                or np.any(np.diff(f) <= 0):
            raise ValueError("FrequencyResponse.freq_hz must be a non-empty, strictly "
                             "increasing array of finite frequencies > 0 [Hz]")
        for k, g in self.gain.items():
            if np.shape(g) != f.shape:
                raise ValueError(f"FrequencyResponse.gain[{k!r}] has shape {np.shape(g)}, "
                                 f"freq_hz has {f.shape}")


# ------------------------------------------------------------------------------------
# Input checks
# ------------------------------------------------------------------------------------
def _frequencies(freq_hz, lo: float = 1e-3, hi: float = 200.0) -> np.ndarray:
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    if f.ndim != 1 or f.size == 0:
        raise ValueError(f"freq_hz must be a non-empty 1-D sequence [Hz], got {freq_hz!r}")
    for k, x in enumerate(f):
        if not (math.isfinite(x) and lo <= x <= hi):
            raise ValueError(f"freq_hz[{k}] = {float(x)!r} Hz is outside the allowed range "
                             f"[{lo:g}, {hi:g}] Hz")
    if np.any(np.diff(f) <= 0):
        raise ValueError(f"freq_hz must be strictly increasing, got {f.tolist()}")
    return f


def _band(name: str, band) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in band)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high) [Hz], got {band!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ValueError(f"{name} = {band!r} must satisfy 0 <= low < high [Hz]")
    return lo, hi


# ------------------------------------------------------------------------------------
# Linear passive car: transfer functions
# ------------------------------------------------------------------------------------
def valve_damping(current_a: float, damper: DamperParams | None = None,
                  valve: ValveParams | None = None,
                  map_cache_dir: str | os.PathLike | None = None) -> float:
    """The viscous ``c(i)`` of the ``linear`` fidelity at a current [N s/m].

    Linear interpolation of :attr:`ces_env.physics.reduction.ReducedValve.damping_n_s_per_m` (the
    least-squares fit to the ``map`` damper force over +-0.5 m/s) between map currents.

    Parameters
    ----------
    current_a : float
        Solenoid current [A], inside the valve's current range.
    damper : DamperParams, optional
        Default: the default damper.
    valve : ValveParams, optional
        Default: the default valve.
    map_cache_dir : path, optional
        Cache of the steady valve map.

    Returns
    -------
    float
        ``c(i)`` [N s/m].

    Raises
    ------
    ValueError
        If ``current_a`` is outside the valve's current range.
    """
    valve = valve or ValveParams()
    damper = damper or DamperParams()
    lo, hi = valve.solenoid.current_min_a, valve.solenoid.current_max_a
    try:
        i = float(current_a)
    except (TypeError, ValueError):
        raise ValueError(f"current_a must be a number [A], got {current_a!r}") from None
    if not (math.isfinite(i) and lo <= i <= hi):
        raise ValueError(f"current_a = {current_a!r} A is outside the allowed range "
                         f"[{lo}, {hi}] A")
    red = reduced_valve(valve, damper, map_cache_dir)
    return float(np.interp(i, red.currents_a, red.damping_n_s_per_m))


def transmissibility(freq_hz: Sequence[float] | np.ndarray, *,
                     damping_n_s_per_m: float | None = None, current_a: float | None = None,
                     car: QuarterCarParams | None = None, damper: DamperParams | None = None,
                     valve: ValveParams | None = None,
                     extra_stiffness_n_per_m: float | None = None, label: str | None = None,
                     map_cache_dir: str | os.PathLike | None = None) -> FrequencyResponse:
    """Road transmissibilities ``|H(j 2 pi f)|`` of the linear passive quarter car.

    Parameters
    ----------
    freq_hz : array_like
        Frequencies [Hz], strictly increasing, in [1e-3, 200].
    damping_n_s_per_m : float, optional
        Viscous damping ``c`` [N s/m]; give it or ``current_a``.
    current_a : float, optional
        Use the valve's ``c(i)`` at this current [A] (:func:`valve_damping`).
    car, damper, valve : parameter dataclasses, optional
        Defaults: the benchmark car, the default damper and valve.
    extra_stiffness_n_per_m : float, optional
        Stiffness in parallel with the spring [N/m]; None: the damper's gas spring
        (:attr:`ces_env.physics.damper.DamperParams.gas_stiffness_n_per_m`), as in the ``linear``
        fidelity.
    label : str, optional
        Legend text; default from the damping.
    map_cache_dir : path, optional
        Cache of the steady valve map (only with ``current_a``).

    Returns
    -------
    FrequencyResponse
        ``method="transfer_function"``; gains for every output of
        :data:`ces_env.physics.car.LINEAR_OUTPUTS` plus ``body_displacement_m`` (``z_s / z_r``,
        which tends to 1 at low frequency); ``meta["complex"]`` holds the complex
        responses.

    Notes
    -----
    From :func:`ces_env.physics.car.road_transmissibility` (python-control
    ``frequency_response`` of :func:`ces_env.physics.car.quarter_car_ss`, road velocity input,
    times ``j omega``); the body displacement is the body velocity response over
    ``j omega``.
    """
    f = _frequencies(freq_hz)
    car = car or QuarterCarParams()
    damper = damper or DamperParams()
    if (damping_n_s_per_m is None) == (current_a is None):
        raise ValueError("give exactly one of damping_n_s_per_m [N s/m] and current_a [A]")
    if current_a is not None:
        c = valve_damping(current_a, damper, valve, map_cache_dir)
    else:
        c = float(damping_n_s_per_m)
        if not (math.isfinite(c) and 0.0 <= c <= 1e6):
            raise ValueError(f"damping_n_s_per_m = {damping_n_s_per_m!r} N s/m is outside "
                             "the allowed range [0, 1e6] N s/m")
    k_x = damper.gas_stiffness_n_per_m if extra_stiffness_n_per_m is None else float(
        extra_stiffness_n_per_m)
    if not (math.isfinite(k_x) and k_x >= -0.5 * car.spring_rate_n_per_m):
        raise ValueError(f"extra_stiffness_n_per_m = {extra_stiffness_n_per_m!r} N/m must be "
                         f"finite and >= -k_s/2 = {-0.5 * car.spring_rate_n_per_m} N/m")
    h = road_transmissibility(car, f, c, k_x)
    h["body_displacement_m"] = h["body_velocity_m_s"] / (1j * 2 * np.pi * f)
    if label is None:
        label = (f"passive {current_a:g} A (c = {c:.0f} N s/m)" if current_a is not None
                 else f"passive c = {c:.0f} N s/m")
    return FrequencyResponse(label=label, freq_hz=f,
                             gain={k: np.abs(v) for k, v in h.items()},
                             method="transfer_function",
                             meta={"damping_n_s_per_m": c, "current_a": current_a,
                                   "extra_stiffness_n_per_m": k_x, "complex": h})


# ------------------------------------------------------------------------------------
# Closed loops: variance gain from sine roads
# ------------------------------------------------------------------------------------
class ConstantCurrent:
    """A passive policy: always the same current [A] (for ``action_mode="amperes"``).

    Its ``initial_current_a`` makes :func:`variance_gain` reset the car at that current,
    so no current step disturbs the start.

    Parameters
    ----------
    current_a : float
        The current [A], finite (the env clips it into the solenoid's range).

    Raises
    ------
    ValueError
        ``current_a`` is not finite.
    """

    def __init__(self, current_a: float) -> None:
        i = float(current_a)
        if not math.isfinite(i):
            raise ValueError(f"current_a = {current_a!r} A must be finite")
        self.current_a = i
        self.initial_current_a = i
        self._action = np.array([i], dtype=np.float32)

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self._action

    def __repr__(self) -> str:
        return f"ConstantCurrent({self.current_a:g} A)"


def constant_current(current_a: float) -> ConstantCurrent:
    """The passive policy ``policy(obs, info) -> [current_a]`` (amperes).

    Parameters
    ----------
    current_a : float
        The current [A], finite.

    Returns
    -------
    ConstantCurrent
    """
    return ConstantCurrent(current_a)


def steady_state_gain(y: np.ndarray, road: np.ndarray) -> float:
    """``sqrt(sum y^2 / sum z_r^2)`` over samples already cut to whole road periods.

    Parameters
    ----------
    y : ndarray
        The output's samples [its unit].
    road : ndarray
        Road height at the same instants [m].

    Returns
    -------
    float
        The gain [output unit per m].

    Raises
    ------
    ValueError
        The road height is zero over the window.
    """
    y = np.asarray(y, float)
    z = np.asarray(road, float)
    den = float(np.dot(z, z))
    if not den > 0:
        raise ValueError("the road height is zero over the measuring window")
    return math.sqrt(float(np.dot(y, y)) / den)


def variance_gain(policy: Policy, freq_hz: Sequence[float] | np.ndarray, *,
                  fidelity: str = "map", outputs: Sequence[str] = DEFAULT_OUTPUTS,
                  amplitude_m: float = 0.005, speed_m_s: float = 20.0,
                  settle_s: float = 2.0, measure_s: float = 2.0,
                  control_period_s: float = 1.0e-3, remove_mean: bool = True,
                  label: str | None = None, env_overrides: Mapping[str, Any] | None = None,
                  env: Any = None) -> FrequencyResponse:
    """Variance gain of a closed loop per frequency, from sine-road runs (docs/model.md §8).

    Parameters
    ----------
    policy : callable
        ``policy(obs, info) -> action`` in the env's action space (amperes unless
        ``env_overrides`` sets ``action_mode``); called every control period with the
        last observation and info (the reset's for the first).  If it has a ``reset()``
        method it is called before each run; an ``initial_current_a`` attribute sets the
        current at reset (otherwise mid-range).
    freq_hz : array_like
        Road frequencies, strictly increasing [Hz], within [0.1, 50] Hz and at most
        ``speed / 0.1 m``.
    fidelity : {"dynamic", "map", "linear"}
        Valve representation of the env.
    outputs : sequence of str
        Names in the env's ``info`` (:data:`ces_env.physics.system.OUTPUT_NAMES`).
    amplitude_m : float
        Sine road amplitude [m], in (0, 0.2].  The semi-active (and unilateral-tyre) gain
        depends on it; 5 mm keeps the default car on the ground up to 20 Hz.
    speed_m_s : float
        Driving speed [m/s]; the wavelength is ``speed / f``.
    settle_s : float
        Time after the sine starts (the 10 m flat lead-in of
        :func:`ces_env.roads.sine_road`) before measuring [s], >= 0.
    measure_s : float
        Measuring window, rounded to a whole number (>= 1) of road periods [s].
    control_period_s : float
        The env's control period [s].
    remove_mean : bool
        True (default): the window mean of each output is removed before the sum, so the
        gain is that of the *variance* (a semi-active damper with unequal rebound and
        compression forces packs the suspension down, a steady deflection offset that
        would otherwise dominate the deflection gain).  The means are kept in
        ``meta["mean"]``.  False: the raw ``sqrt(sum y^2 / sum z_r^2)``.  (Body
        acceleration and dynamic tyre force have zero mean at steady state; the road's
        mean over whole periods is zero.)
    label : str, optional
        Legend text; default ``repr(policy)``.
    env_overrides : mapping, optional
        More :class:`ces_env.env.config.EnvConfig` fields (``car``, ``sensors``, ...).
    env : SemiActiveQuarterCarEnv, optional
        Use this env (its settings) instead of building one; ``fidelity``,
        ``control_period_s`` and ``env_overrides`` are then ignored.

    Returns
    -------
    FrequencyResponse
        ``method="variance_gain"``; ``meta`` holds the settings, ``meta["mean"]`` (the
        window mean of each output per frequency, in its unit) and ``meta["runs"]``: per
        frequency, the number of periods measured and whether an end stop, lift-off or
        cavitation occurred in the window.

    Notes
    -----
    One episode per frequency on one env (``reset(options={"road": ...})``): the car
    starts in equilibrium at rest on the lead-in; measuring starts ``settle_s`` after the
    sine starts, and both sums run over ``n = round(measure_s f)`` periods, i.e.
    ``round(n / (f dt))`` control periods, with ``y`` and ``z_r`` read at the same
    instants (end of each control period).
    """
    f = _frequencies(freq_hz, 0.1, 50.0)
    outputs = tuple(outputs)
    if not outputs:
        raise ValueError("outputs is empty")
    for name, x, lo, hi in (("amplitude_m", amplitude_m, 0.0, 0.2),
                            ("speed_m_s", speed_m_s, 0.5, 60.0),
                            ("settle_s", settle_s, 0.0, 600.0),
                            ("measure_s", measure_s, 0.0, 600.0)):
        ok = isinstance(x, int | float | np.floating | np.integer) and math.isfinite(x) \
            and lo <= x <= hi and (x > 0 or name == "settle_s")
        if not ok:
            raise ValueError(f"{name} = {x!r} is outside the allowed range "
                             f"{'[' if name == 'settle_s' else '('}{lo}, {hi}]")
    wavelengths = speed_m_s / f
    if np.any(wavelengths < 0.1):
        raise ValueError(f"freq_hz up to {f.max():g} Hz at speed_m_s = {speed_m_s} m/s gives "
                         "wavelengths below 0.1 m; lower the frequency or raise the speed")
    if not callable(policy):
        raise ValueError(f"policy must be callable as policy(obs, info), got {policy!r}")
    lead = _roads.DEFAULT_LEAD_IN_M
    t_lead = lead / speed_m_s
    periods = np.maximum(1, np.round(measure_s * f)).astype(int)
    durations = t_lead + settle_s + periods / f
    if env is None:
        cfg = {"fidelity": fidelity, "control_period_s": control_period_s,
               "action_mode": "amperes"}
        cfg.update(dict(env_overrides or {}))
        cfg.setdefault("episode_duration_s", whole_periods_s(  # a whole number of periods
            float(durations.max() + 1.0), cfg["control_period_s"]))
        env = SemiActiveQuarterCarEnv(**cfg)
    dt = env.dt
    preview = max(env.config.sensors.preview_distances_m, default=0.0)
    gains = {name: np.empty(f.size) for name in outputs}
    means = {name: np.empty(f.size) for name in outputs}
    flags = []
    for q, fq in enumerate(f):
        n_meas = int(round(periods[q] / (fq * dt)))
        k0 = int(round((t_lead + settle_s) / dt))
        n_total = k0 + n_meas
        length = lead + speed_m_s * (n_total + 2) * dt + preview + 5.0
        road = _roads.sine_road(amplitude_m, float(wavelengths[q]), total_length_m=length,
                                dx_m=min(_roads.DEFAULT_DX_M, float(wavelengths[q]) / 50))
        if hasattr(policy, "reset") and callable(policy.reset):
            policy.reset()
        opts: dict[str, Any] = {"road": road, "speed_m_s": float(speed_m_s)}
        i0 = getattr(policy, "initial_current_a", None)
        if i0 is not None:
            opts["current_a"] = float(i0)
        obs, info = env.reset(options=opts)
        ys = np.empty((len(outputs), n_meas))
        zr = np.empty(n_meas)
        events = {"end_stop": False, "tyre_liftoff": False, "cavitation": False}
        for k in range(n_total):
            obs, _r, terminated, _tr, info = env.step(policy(obs, info))
            if terminated:
                raise RuntimeError(f"the run at {fq:g} Hz failed at t = {info['time_s']:.3f} "
                                   f"s: {info['failure']}")
            m = k - k0
            if m >= 0:
                for p, name in enumerate(outputs):
                    ys[p, m] = info[name]
                zr[m] = info["road_height_m"]
                events["end_stop"] |= info["bump_stop"] or info["rebound_stop"]
                events["tyre_liftoff"] |= info["tyre_liftoff"]
                events["cavitation"] |= info["cavitation"]
        for p, name in enumerate(outputs):
            means[name][q] = float(np.mean(ys[p]))
            y = ys[p] - means[name][q] if remove_mean else ys[p]
            gains[name][q] = steady_state_gain(y, zr - np.mean(zr) if remove_mean else zr)
        flags.append({"freq_hz": float(fq), "periods": int(periods[q]), **events})
    return FrequencyResponse(
        label=label if label is not None else repr(policy), freq_hz=f, gain=gains,
        method="variance_gain",
        meta={"fidelity": env.config.fidelity, "amplitude_m": float(amplitude_m),
              "speed_m_s": float(speed_m_s), "settle_s": float(settle_s),
              "measure_s": float(measure_s), "control_period_s": dt,
              "remove_mean": bool(remove_mean), "mean": means, "runs": flags})


# ------------------------------------------------------------------------------------
# Band indices
# ------------------------------------------------------------------------------------
def band_integral(response: FrequencyResponse, output: str,
                  band_hz: tuple[float, float]) -> float:
    """``integral of G(f) df`` over the band, trapezoidal on the response's grid [unit Hz].

    The gain is interpolated linearly at the band edges, which must lie inside the grid.

    Parameters
    ----------
    response : FrequencyResponse
        The gains.
    output : str
        A key of ``response.gain``.
    band_hz : (float, float)
        ``(low, high)`` [Hz], ``0 <= low < high``.

    Returns
    -------
    float
        The integral [gain unit times Hz].

    Raises
    ------
    ValueError
        If the output is missing or the grid does not cover the band.
    """
    lo, hi = _band("band_hz", band_hz)
    if output not in response.gain:
        raise ValueError(f"output {output!r} is not in response {response.label!r}; it has "
                         f"{sorted(response.gain)}")
    f = np.asarray(response.freq_hz, float)
    g = np.asarray(response.gain[output], float)
    tol = 1e-9 * hi
    if f[0] > lo + tol or f[-1] < hi - tol:
        raise ValueError(f"response {response.label!r} spans {f[0]:g}-{f[-1]:g} Hz and does "
                         f"not cover the band {lo:g}-{hi:g} Hz")
    inside = (f > lo) & (f < hi)
    ff = np.concatenate(([lo], f[inside], [hi]))
    gg = np.concatenate(([np.interp(lo, f, g)], g[inside], [np.interp(hi, f, g)]))
    return float(np.sum(0.5 * (gg[1:] + gg[:-1]) * np.diff(ff)))


def band_indices(response: FrequencyResponse, reference: FrequencyResponse, *,
                 comfort_band_hz: tuple[float, float] = COMFORT_BAND_HZ,
                 road_holding_band_hz: tuple[float, float] = ROAD_HOLDING_BAND_HZ,
                 comfort_output: str = "body_acceleration_m_s2",
                 road_holding_output: str = "tyre_force_dynamic_n") -> dict[str, float]:
    """Comfort and road-holding indices normalised by a passive reference (lower = better).

    ``J = integral_band G(f) df / integral_band G_ref(f) df`` (docs/model.md §8): comfort
    from the body acceleration gain over the body band, road holding from the dynamic
    tyre force gain over the wheel band.  The reference scores exactly 1.

    Parameters
    ----------
    response : FrequencyResponse
        The controller to score.
    reference : FrequencyResponse
        The passive reference (it must have a non-zero gain over both bands).
    comfort_band_hz, road_holding_band_hz : (float, float)
        The bands [Hz].
    comfort_output, road_holding_output : str
        The outputs integrated over each band.

    Returns
    -------
    dict
        ``{"comfort": J_c, "road_holding": J_rh}`` (dimensionless).

    Raises
    ------
    ValueError
        An output missing, a band the grid does not cover, or a reference with zero gain
        over a band (:func:`band_integral`).
    """
    out = {}
    for key, output, band in (("comfort", comfort_output, comfort_band_hz),
                              ("road_holding", road_holding_output, road_holding_band_hz)):
        ref = band_integral(reference, output, band)
        if not ref > 0:
            raise ValueError(f"reference {reference.label!r} has zero {output} gain over "
                             f"{band} Hz")
        out[key] = band_integral(response, output, band) / ref
    return out


# ------------------------------------------------------------------------------------
# Plot
# ------------------------------------------------------------------------------------
_YLABELS = {
    "body_acceleration_m_s2": "body acc. / road [1/s^2]",
    "tyre_force_dynamic_n": "dyn. tyre force / road [N/m]",
    "deflection_m": "deflection / road [-]",
    "body_displacement_m": "body disp. / road [-]",
}


def plot_frequency_responses(responses: Sequence[FrequencyResponse], path: str | os.PathLike,
                             *, outputs: Sequence[str] = DEFAULT_OUTPUTS,
                             bands: bool = True, title: str | None = None) -> Path:
    """Overlay the gains of several controllers, one log-log panel per output.

    Transfer-function responses are drawn as lines, variance gains as lines with
    markers; the comfort and road-holding bands are shaded (named in the legend, which
    sits right of the axes).  The PNG is written under a
    ``.part`` name and renamed when complete (matplotlib's Agg backend).

    Parameters
    ----------
    responses : sequence of FrequencyResponse
        The curves, one colour each; a response without an output is left out of that
        panel.
    path : path-like
        The PNG; its folder is created if missing.
    outputs : sequence of str
        One panel per output.
    bands : bool
        Shade the comfort and road-holding bands.
    title : str, optional
        Title of the top panel.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        ``responses`` is empty.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not responses:
        raise ValueError("responses is empty: nothing to plot")
    outputs = tuple(outputs)
    fig, axes = plt.subplots(len(outputs), 1, figsize=(9.2, 2.8 * len(outputs)),
                             sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], outputs, strict=True):
        for k, r in enumerate(responses):
            if name not in r.gain:
                continue
            style = "-" if r.method == "transfer_function" else "o-"
            ax.loglog(r.freq_hz, r.gain[name], style, color=f"C{k}", ms=3, label=r.label)
        if bands:
            top = ax is axes[0, 0]  # the band names once, in the legend
            ax.axvspan(*COMFORT_BAND_HZ, color="tab:green", alpha=0.07, label=(
                "comfort band {:g}-{:g} Hz".format(*COMFORT_BAND_HZ) if top else None))
            ax.axvspan(*ROAD_HOLDING_BAND_HZ, color="tab:orange", alpha=0.07, label=(
                "road-holding band {:g}-{:g} Hz".format(*ROAD_HOLDING_BAND_HZ) if top
                else None))
        ax.set_ylabel(_YLABELS.get(name, f"{name} / road"))
        ax.grid(True, which="both", alpha=0.3)
    # right of the axes, never over the curves
    axes[0, 0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1, 0].set_xlabel("road frequency [Hz]")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)
    return path
