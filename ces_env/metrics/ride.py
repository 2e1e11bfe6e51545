"""Run metrics: road holding, working space and energy, and the summary of one run.

What it holds: the road-holding, travel (working-space) and energy metrics of docs/model.md
§8, and :func:`ride_metrics`, which validates one run's time series and returns every
metric of it, the ISO 2631-1 comfort scalars of :mod:`ces_env.metrics.comfort` included.
Imports :mod:`ces_env.metrics.comfort`, :mod:`ces_env.metrics.weighting` and
:mod:`ces_env.metrics._arrays`; nothing in the package's metrics imports it back.

Scalars and conventions
-----------------------
Units are SI: acceleration m/s^2, VDV m/s^1.75, force N, deflection m, current A,
power W, energy J, time s, frequency Hz. Suspension deflection is measured from the
static ride height, extension positive (compression, towards the bump stop, negative).
Arrays are 1-D and uniformly sampled. Bad input (wrong shape, NaN or inf, values out of
range) raises ``ValueError`` naming the argument, its value and the allowed range.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ces_env.common.validation import finite as _finite
from ces_env.common.validation import non_negative as _non_negative
from ces_env.common.validation import positive as _positive
from ces_env.metrics._arrays import FloatArray, _array, _same_length
from ces_env.metrics.comfort import (
    _discard_index,
    _rms,
    _window_samples,
    crest_factor,
    mtvv,
    rms,
    vdv,
)
from ces_env.metrics.weighting import FS_MAX_HZ, FS_MIN_HZ, weight_signal

__all__ = [
    "current_rms_and_rate",
    "deflection_rms_max",
    "dissipated_energy",
    "dynamic_tyre_load_ratio_rms",
    "end_stop_hits",
    "liftoff_events",
    "ride_height_change",
    "ride_metrics",
    "solenoid_power",
    "time_share_below",
    "travel_dynamic_rms",
    "travel_peaks",
    "travel_usage",
]

# ---------------------------------------------------------------------------------------
# Road holding, working space, energy (docs/model.md §8)
# ---------------------------------------------------------------------------------------


def dynamic_tyre_load_ratio_rms(f_tyre_dynamic: ArrayLike, static_load_n: float) -> float:
    """R.m.s. of the dynamic tyre force over the static wheel load.

    Parameters
    ----------
    f_tyre_dynamic : array_like, shape (n,)
        Tyre force minus its static value [N].
    static_load_n : float
        Static wheel load [N], > 0.

    Returns
    -------
    float
        ``rms(F_dyn) / F_static`` [-] (docs/model.md §8, road holding).
    """
    f = _array("f_tyre_dynamic", f_tyre_dynamic)
    return _rms(f) / _positive("static_load_n", static_load_n)


def time_share_below(f_tyre_total: ArrayLike, static_load_n: float, fraction: float = 0.1) -> float:
    """Share of the time during which the tyre force is below a fraction of static load.

    Parameters
    ----------
    f_tyre_total : array_like, shape (n,)
        Total tyre contact force [N] (compression positive), uniformly sampled.
    static_load_n : float
        Static wheel load [N], > 0.
    fraction : float, default 0.1
        Threshold as a fraction of the static load, in (0, 1]. Default 0.1: docs/model.md
        §8 ("time share with tyre force below 10 % of static").

    Returns
    -------
    float
        Share of samples with ``F < fraction * static_load_n``, in [0, 1].
    """
    f = _array("f_tyre_total", f_tyre_total)
    load = _positive("static_load_n", static_load_n)
    frac = _finite("fraction", fraction)
    if not 0.0 < frac <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {frac!r}")
    return float(np.mean(f < frac * load))


def _count_runs(mask: NDArray[np.bool_]) -> int:
    """Number of contiguous runs of True (rising edges, the state before sample 0 False)."""
    m = mask.astype(np.int8)
    return int(m[0]) + int(np.count_nonzero(np.diff(m) == 1))


def liftoff_events(f_tyre_total: ArrayLike) -> int:
    """Number of wheel lift-off events.

    Parameters
    ----------
    f_tyre_total : array_like, shape (n,)
        Total tyre contact force [N] (compression positive).

    Returns
    -------
    int
        Number of contiguous intervals with ``F <= 0`` (docs/model.md §8). An interval
        running at the first sample counts.
    """
    f = _array("f_tyre_total", f_tyre_total)
    return _count_runs(f <= 0.0)


def deflection_rms_max(deflection: ArrayLike) -> tuple[float, float]:
    """R.m.s. and largest magnitude of the suspension deflection.

    Parameters
    ----------
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height [m] (extension positive).

    Returns
    -------
    rms_m, max_m : float
        ``rms(x)`` and ``max|x|``, m (docs/model.md §8, working space). Both are measured
        from the static ride height, so they mix the dynamic travel with any mean
        ride-height change: ``rms(x)^2 = travel_dynamic_rms(x)^2 + ride_height_change(x)^2``.
        Use :func:`travel_dynamic_rms` and :func:`ride_height_change` to separate them.
    """
    x = _array("deflection", deflection)
    return _rms(x), float(np.max(np.abs(x)))


def ride_height_change(deflection: ArrayLike) -> float:
    """Mean ride-height change over the record (the pack-down when negative).

    Parameters
    ----------
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height [m] (extension positive).

    Returns
    -------
    float
        ``mean(x)``, m: positive when the car rides above its static height on average,
        negative when it is packed down (a damper that is harder in rebound than in
        compression lets the wheel in faster than it lets it out).
    """
    x = _array("deflection", deflection)
    return float(np.mean(x))


def travel_dynamic_rms(deflection: ArrayLike) -> float:
    """R.m.s. of the deflection about its own mean: the dynamic suspension travel.

    Parameters
    ----------
    deflection : array_like, shape (n,)
        Suspension deflection [m]; any constant offset (static height, pack-down) drops
        out.

    Returns
    -------
    float
        ``sqrt(mean((x - mean(x))^2))``, m: the population standard deviation of ``x``
        (``numpy.std`` with ``ddof=0``), ``A / sqrt(2)`` for a sine of amplitude ``A``
        over whole periods whatever its offset. With :func:`ride_height_change` it
        splits the r.m.s. deflection: ``rms(x)^2 = std(x)^2 + mean(x)^2``.
    """
    x = _array("deflection", deflection)
    return _rms(x - np.mean(x))


def travel_peaks(deflection: ArrayLike) -> tuple[float, float]:
    """Largest compression and largest extension from the static ride height.

    Parameters
    ----------
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height [m] (extension positive, so
        compression towards the bump stop is negative).

    Returns
    -------
    bump_m, rebound_m : float
        ``max(0, -min(x))`` and ``max(0, max(x))``, m, both >= 0: the peak travel
        towards the bump stop and towards the rebound stop. A record that never goes
        below (above) the static height has a peak bump (rebound) travel of 0.
        ``max(bump_m, rebound_m)`` is ``max|x|`` of :func:`deflection_rms_max`.
    """
    x = _array("deflection", deflection)
    return max(0.0, -float(np.min(x))), max(0.0, float(np.max(x)))


def _clearance(name: str, value: Any) -> float:
    """A free travel (clearance) as a finite float > 0 m, or ValueError naming it."""
    try:
        if isinstance(value, bool):
            raise ValueError  # a flag is no length
        return _positive(name, value)
    except ValueError:
        raise ValueError(f"{name} must be a finite real number of metres > 0 (allowed "
                         f"range (0, inf) m), got {value!r}") from None


def travel_usage(peak_m: float, clearance_m: float, name: str = "clearance_m") -> float:
    """Share of a free travel (clearance to an end stop) used by the peak travel.

    Parameters
    ----------
    peak_m : float
        Peak travel towards the stop from the static ride height [m], >= 0 (one of
        :func:`travel_peaks`).
    clearance_m : float
        Free travel from the static ride height to that stop [m], > 0 and finite (e.g.
        ``DamperParams.bump_clearance_m``).
    name : str, default "clearance_m"
        Name of ``clearance_m`` in the error message.

    Returns
    -------
    float
        ``peak_m / clearance_m`` [-]: 1 at the stop, > 1 into the rubber.
    """
    c = _clearance(name, clearance_m)
    return _non_negative("peak_m", peak_m) / c


def end_stop_hits(flag_array: ArrayLike) -> int:
    """Number of end-stop (bump or rebound stop) contacts.

    Parameters
    ----------
    flag_array : array_like of bool or {0, 1}, shape (n,)
        True (or 1) while a stop is in contact.

    Returns
    -------
    int
        Rising edges, with the state before the first sample taken as False, so a
        contact that runs at the first sample counts (docs/model.md §8).
    """
    a = np.asarray(flag_array)
    if a.dtype != np.bool_:
        f = _array("flag_array", a)
        if not np.all((f == 0.0) | (f == 1.0)):
            raise ValueError(f"flag_array must hold only booleans or 0/1, got {flag_array!r}")
        a = f == 1.0
    elif a.ndim != 1 or a.size < 1:
        raise ValueError(f"flag_array must be 1-D with >= 1 sample, got shape {a.shape}")
    return _count_runs(a)


def dissipated_energy(force: ArrayLike, velocity: ArrayLike, dt: float) -> float:
    """Energy dissipated by the damper.

    Parameters
    ----------
    force : array_like, shape (n,)
        Damper force [N], signed so that ``force * velocity > 0`` while it dissipates
        (e.g. ``F = c v`` for a linear damper).
    velocity : array_like, shape (n,)
        Deflection rate ``z_s' - z_u'`` [m/s] (docs/model.md §7); n >= 2.
    dt : float
        Sample interval [s], > 0.

    Returns
    -------
    float
        ``integral F v dt``, J, trapezoidal rule. A passive or semi-active damper gives
        a value >= 0 (docs/model.md §8: dissipated power is never negative); a negative
        value means an active force or a sign-convention mismatch.
    """
    f = _array("force", force, min_size=2)
    v = _array("velocity", velocity, min_size=2)
    _same_length(force=f, velocity=v)
    step = _positive("dt", dt)
    p = f * v
    return float(step * (np.sum(p) - 0.5 * (p[0] + p[-1])))


def solenoid_power(current: ArrayLike, resistance_ohm: float) -> FloatArray:
    """Electrical power of the valve solenoid.

    Parameters
    ----------
    current : array_like, shape (n,)
        Coil current [A].
    resistance_ohm : float
        Coil resistance [ohm], > 0.

    Returns
    -------
    ndarray, shape (n,)
        Instantaneous resistive power ``i^2 R`` [W] (docs/model.md §8).
    """
    i = _array("current", current)
    return i * i * _positive("resistance_ohm", resistance_ohm)


def current_rms_and_rate(current: ArrayLike, dt: float) -> tuple[float, float]:
    """R.m.s. coil current and r.m.s. rate of change of the current.

    Parameters
    ----------
    current : array_like, shape (n,)
        Coil current [A]; n >= 2.
    dt : float
        Sample interval [s], > 0.

    Returns
    -------
    rms_a, rate_rms_a_s : float
        ``rms(i)``, A, and ``rms(diff(i) / dt)``, A/s (first differences): a measure of
        how hard a control law drives the valve.
    """
    i = _array("current", current, min_size=2)
    step = _positive("dt", dt)
    di = np.diff(i) / step
    return _rms(i), _rms(di)


def ride_metrics(
    t: ArrayLike,
    body_acc: ArrayLike,
    tyre_force: ArrayLike,
    deflection: ArrayLike,
    static_load_n: float,
    *,
    damper_force: ArrayLike | None = None,
    deflection_rate: ArrayLike | None = None,
    current: ArrayLike | None = None,
    resistance_ohm: float | None = None,
    end_stop: ArrayLike | None = None,
    bump_clearance_m: float | None = None,
    rebound_clearance_m: float | None = None,
    discard_s: float = 0.0,
    mtvv_window_s: float = 1.0,
) -> dict[str, float]:
    """The main comfort, road-holding, working-space and energy metrics of one run.

    Parameters
    ----------
    t : array_like, shape (n,)
        Uniformly spaced sample times [s] (relative spacing error < 1e-6), with
        ``1 / dt`` in [:data:`FS_MIN_HZ`, :data:`FS_MAX_HZ`].
    body_acc : array_like, shape (n,)
        Vertical body (sprung-mass) acceleration [m/s^2], unweighted.
    tyre_force : array_like, shape (n,)
        Total tyre contact force [N] (compression positive; 0 when the wheel is off the
        ground).
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height (static equilibrium) [m],
        extension positive (compression towards the bump stop negative).
    static_load_n : float
        Static wheel load [N], > 0.
    damper_force, deflection_rate : array_like, shape (n,), optional
        Damper force [N] and deflection rate [m/s] (see :func:`dissipated_energy`); both
        or neither.
    current : array_like, shape (n,), optional
        Solenoid current [A].
    resistance_ohm : float, optional
        Solenoid resistance [ohm]; needs ``current``.
    end_stop : array_like of bool, shape (n,), optional
        True while an end stop is in contact.
    bump_clearance_m, rebound_clearance_m : float, optional
        Free travel from the static ride height to the bump (compression) and to the
        rebound stop [m], finite and > 0 (``DamperParams.bump_clearance_m`` and
        ``rebound_clearance_m``); each gives its travel-usage metric.
    discard_s : float, default 0.0
        Start of the record left out of every metric [s]. The Wk filter runs from the
        first sample, so its state is settled at the cut. Default 0: the whole record.
    mtvv_window_s : float, default 1.0
        Running-r.m.s. window for MTVV [s] (1 s per ISO 2631-1 clause 6.3.1).

    Returns
    -------
    dict of str to float
        Always present:

        ========================== ===================================================
        ``duration_s``             length of the evaluated record, n / fs, s
        ``acc_rms_m_s2``           unweighted r.m.s. body acceleration
        ``acc_peak_m_s2``          unweighted peak ``max|a|``
        ``awk_rms_m_s2``           Wk-weighted r.m.s. ``a_w`` (ISO 2631-1 clause 6.1)
        ``vdv_m_s175``             VDV of the Wk-weighted acceleration, m/s^1.75
        ``mtvv_m_s2``              MTVV of the Wk-weighted acceleration
        ``awk_crest_factor``       crest factor of the Wk-weighted acceleration; NaN
                                   when that signal is all zero (0/0)
        ``tyre_load_rms_ratio``    rms(F - F_static) / F_static
        ``tyre_share_below_10pct`` time share with F < 0.1 F_static
        ``liftoff_events``         number of intervals with F <= 0
        ``deflection_rms_m``       ``sqrt(mean(x^2))`` of the deflection ``x`` from the
                                   static ride height, m: dynamic travel and ride-height
                                   change together
        ``deflection_max_m``       ``max|x|``, m
        ``travel_dynamic_rms_m``   dynamic travel, ``sqrt(mean((x - mean(x))^2))``
                                   (the standard deviation of ``x``), m
        ``ride_height_change_m``   ``mean(x)``, m; negative: packed down below the
                                   static ride height
        ``travel_peak_bump_m``     largest compression, ``max(0, -min(x))``, m (>= 0)
        ``travel_peak_rebound_m``  largest extension, ``max(0, max(x))``, m (>= 0)
        ========================== ===================================================

        ``deflection_rms_m^2 = travel_dynamic_rms_m^2 + ride_height_change_m^2``, and
        ``deflection_max_m = max(travel_peak_bump_m, travel_peak_rebound_m)``.

        With the clearances: ``travel_bump_usage = travel_peak_bump_m /
        bump_clearance_m`` and ``travel_rebound_usage = travel_peak_rebound_m /
        rebound_clearance_m`` [-] (1 at the stop, > 1 into the rubber).

        With the other optional inputs: ``end_stop_hits``; ``damper_energy_j`` and
        ``damper_power_mean_w`` (the energy over the ``(n - 1) dt`` it is integrated
        over); ``current_rms_a`` and ``current_rate_rms_a_s``; ``solenoid_power_mean_w``
        (mean ``i^2 R``).

    Notes
    -----
    docs/model.md §8 lists these metrics; equations and sources are in the functions
    called here. Every metric is over the evaluated record ``x[i0:]``, after
    ``discard_s``; so is the mean that :func:`travel_dynamic_rms` removes.
    """
    # Validate everything first, then compute.
    tt = _array("t", t, min_size=2)
    steps = np.diff(tt)
    dt = (tt[-1] - tt[0]) / (tt.size - 1)
    if not dt > 0.0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise ValueError(
            f"t must be strictly increasing and uniformly spaced, got steps from "
            f"{steps.min()!r} to {steps.max()!r} s"
        )
    fs = 1.0 / dt
    if not FS_MIN_HZ <= fs <= FS_MAX_HZ:
        raise ValueError(
            f"t must be sampled at 1/dt in [{FS_MIN_HZ:g}, {FS_MAX_HZ:g}] Hz for the Wk "
            f"weighting, got {fs:g} Hz"
        )
    arrays = {
        "body_acc": _array("body_acc", body_acc),
        "tyre_force": _array("tyre_force", tyre_force),
        "deflection": _array("deflection", deflection),
    }
    if (damper_force is None) != (deflection_rate is None):
        raise ValueError(
            "damper_force and deflection_rate must be given together, got "
            f"damper_force {'None' if damper_force is None else 'set'}, "
            f"deflection_rate {'None' if deflection_rate is None else 'set'}"
        )
    if damper_force is not None:
        arrays["damper_force"] = _array("damper_force", damper_force)
        arrays["deflection_rate"] = _array("deflection_rate", deflection_rate)
    if resistance_ohm is not None and current is None:
        raise ValueError("resistance_ohm needs current, got current=None")
    if current is not None:
        arrays["current"] = _array("current", current)
    _same_length(t=tt, **arrays)
    load = _positive("static_load_n", static_load_n)
    if resistance_ohm is not None:
        _positive("resistance_ohm", resistance_ohm)
    clearances = {name: _clearance(name, value) for name, value in
                  (("bump_clearance_m", bump_clearance_m),
                   ("rebound_clearance_m", rebound_clearance_m)) if value is not None}
    i0 = _discard_index(discard_s, fs, tt.size)
    hits = None
    if end_stop is not None:
        flags = np.asarray(end_stop)
        if flags.shape != tt.shape:
            raise ValueError(f"end_stop must have shape {tt.shape}, got {flags.shape}")
        hits = end_stop_hits(flags[i0:])
    n = tt.size - i0
    window = _positive("mtvv_window_s", mtvv_window_s)
    _window_samples("mtvv_window_s", window, fs, n)  # checked before any metric is computed

    a_w = weight_signal(arrays["body_acc"], fs, "Wk")[i0:]
    a = arrays["body_acc"][i0:]
    f_tyre = arrays["tyre_force"][i0:]
    awk_rms = rms(a_w)
    out: dict[str, float] = {
        "duration_s": n * dt,
        "acc_rms_m_s2": rms(a),
        "acc_peak_m_s2": float(np.max(np.abs(a))),
        "awk_rms_m_s2": awk_rms,
        "vdv_m_s175": vdv(a_w, fs),
        "mtvv_m_s2": mtvv(a_w, fs, window),
        "awk_crest_factor": crest_factor(a_w) if awk_rms > 0.0 else math.nan,
        "tyre_load_rms_ratio": dynamic_tyre_load_ratio_rms(f_tyre - load, load),
        "tyre_share_below_10pct": time_share_below(f_tyre, load, 0.1),
        "liftoff_events": float(liftoff_events(f_tyre)),
    }
    x = arrays["deflection"][i0:]
    out["deflection_rms_m"], out["deflection_max_m"] = deflection_rms_max(x)
    out["travel_dynamic_rms_m"] = travel_dynamic_rms(x)
    out["ride_height_change_m"] = ride_height_change(x)
    bump, rebound = travel_peaks(x)
    out["travel_peak_bump_m"], out["travel_peak_rebound_m"] = bump, rebound
    if "bump_clearance_m" in clearances:
        out["travel_bump_usage"] = travel_usage(bump, clearances["bump_clearance_m"],
                                                "bump_clearance_m")
    if "rebound_clearance_m" in clearances:
        out["travel_rebound_usage"] = travel_usage(rebound, clearances["rebound_clearance_m"],
                                                   "rebound_clearance_m")
    if hits is not None:
        out["end_stop_hits"] = float(hits)
    if damper_force is not None:
        energy = dissipated_energy(arrays["damper_force"][i0:], arrays["deflection_rate"][i0:], dt)
        out["damper_energy_j"] = energy
        out["damper_power_mean_w"] = energy / ((n - 1) * dt)
    if current is not None:
        i = arrays["current"][i0:]
        out["current_rms_a"], out["current_rate_rms_a_s"] = current_rms_and_rate(i, dt)
        if resistance_ohm is not None:
            out["solenoid_power_mean_w"] = float(np.mean(solenoid_power(i, resistance_ohm)))
    return out
