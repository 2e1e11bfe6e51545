"""Ride-comfort, road-holding, working-space and energy metrics (physics.md §6 and §8).

Frequency weighting
-------------------
The ISO 2631-1 weightings Wk (vertical), Wd (horizontal) and Wf (motion sickness) are
defined in the Laplace domain (physics.md §6; ISO 2631-1:1997 Annex A; ISO 8041) as the
product of four second-order factors, with ``w_i = 2 pi f_i``::

    H(s)  = Hh(s) Hl(s) Ht(s) Hs(s)
    Hh(s) = s^2 / (s^2 + sqrt(2) w1 s + w1^2)                           band limit, high pass
    Hl(s) = w2^2 / (s^2 + sqrt(2) w2 s + w2^2)                          band limit, low pass
    Ht(s) = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)                     a-v transition
    Hs(s) = (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)   upward step

Wf has ``f3 = inf`` (``Ht = 1 / (1 + s/(Q4 w4) + s^2/w4^2)``) and Wd has no ``Hs``.
:func:`weighting_tf` and :func:`weighting_gain` evaluate this definition exactly.

Sampled signals go through a digital filter of second-order sections, designed once per
``(kind, fs_hz)`` by :func:`design_weighting` and used by :class:`WeightingFilter`
(streaming, one sample per call, for a reward) and :func:`weight_signal` (a whole array,
``scipy.signal.sosfilt``). Both start from rest and give the same numbers.

Digital design
~~~~~~~~~~~~~~
The bilinear transform alone falls short: even with each section pre-warped at its corner,
the Wk gain is -1.4 % off at 80 Hz for fs = 1 kHz, -5.7 % for 500 Hz, -88 % for 200 Hz
(the 100 Hz poles of ``Hl`` sit at the Nyquist frequency) and -69 % at 40 Hz for 100 Hz,
because it maps the response at infinity onto Nyquist. The design therefore splits ``H``
in two parts:

* ``Hh * Hs`` (corners at or below 3.35 Hz, far below Nyquist) goes through
  ``scipy.signal.bilinear_zpk``, each section pre-warped at its own corner frequency.
* ``Ht * Hl`` (12.5 Hz and 100 Hz for Wk) keeps its analog poles exactly by the matched-z
  map ``z = exp(p / fs)`` (a pole pair with ``|Im p| / 2 pi >= 0.45 fs``, which the map
  would alias, is left out and the numerator takes over its in-band effect: the ``Hl``
  poles for fs <= 157 Hz), and its numerator is fitted by linear least
  squares to the analog response divided by the first part, over 0.6 x the band's lower
  end up to min(1.25 x the upper end, 0.42 fs). Two fits are tried: the complex response
  (magnitude and phase), and the squared magnitude followed by the minimum-phase spectral
  factor (magnitude only).

Every candidate (pre-warped bilinear, complex fits with 4 or 6 numerator taps,
magnitude fits with 2 to 6) is then checked against the analog definition on 300
log-spaced frequencies over the verification band; the filter keeps the one with the
smallest phase error among those whose gain error is within 0.1 percentage point of the
best. The measured errors of the chosen design are stored in
:class:`WeightingDesign` (``max_gain_error``, ``max_phase_error_deg``).

Measured accuracy (upper bounds over the band 0.5 Hz to min(80 Hz, 0.4 fs) for Wk and Wd,
0.02 Hz to min(4 Hz, 0.4 fs) for Wf). Gain error is ``max | |H_digital| / |H_analog| - 1 |``,
phase error ``max |angle(H_digital / H_analog)|``:

====  ============  ==========  ==========  ==========  ==========  ==========
kind                fs=1000 Hz  500 Hz      200 Hz      100 Hz      50 Hz
====  ============  ==========  ==========  ==========  ==========  ==========
Wk    gain error    0.002 %     0.006 %     0.08 %      0.13 %      0.4 %
Wk    phase error   0.01 deg    0.01 deg    124 deg     89 deg      62 deg
Wd    gain error    0.001 %     0.003 %     0.08 %      0.08 %      0.07 %
Wd    phase error   0.01 deg    0.01 deg    127 deg     95 deg      77 deg
Wf    gain error    0.001 %     0.001 %     0.001 %     0.001 %     0.002 %
Wf    phase error   0.01 deg    0.01 deg    0.01 deg    0.01 deg    0.01 deg
====  ============  ==========  ==========  ==========  ==========  ==========

At 1000 and 500 Hz (all kinds) and for Wf at every rate the chosen design is a complex
fit: the digital filter follows the analog one in magnitude and phase. At 200 Hz and
below, Wk and Wd use the magnitude fit: its gain is right, but as the minimum-phase filter
of that gain it runs ahead of the analog filter by a near-constant time, 0.80, 0.58 and
0.41 samples for Wk at 200, 100 and 50 Hz (0.82, 0.62, 0.50 for Wd); after removing that
lead the phase error is below 8 deg. A constant lead changes neither r.m.s., VDV nor
MTVV. Over 50 Hz to 100 kHz (134 rates tried) the gain error stays below 0.4 % for Wk,
0.1 % for Wd and 0.05 % for Wf. ``tests/test_metrics.py`` checks the gain errors of this
table at 1000, 500, 200 and 100 Hz on its own frequency grid.

:data:`FS_MIN_HZ` = 50 Hz is the lowest rate accepted: below it 0.4 fs < 20 Hz and the
top of the Wk band (beyond the 12.5 Hz a-v transition) is lost. physics.md §6 notes
that a sampling rate of 1 kHz or more is the safe choice for signals with content up
to 80 Hz: the filter is accurate at lower rates, the signal may not be (aliasing).

Scalars and conventions
-----------------------
Units are SI: acceleration m/s^2, VDV m/s^1.75, force N, deflection m, current A,
power W, energy J, time s, frequency Hz. Suspension deflection is measured from the
static ride height, extension positive (compression, towards the bump stop, negative).
Arrays are 1-D and uniformly sampled. Bad input (wrong shape, NaN or inf, values out of
range) raises ``ValueError`` naming the argument, its value and the allowed range.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps

from ces_env.common.validation import finite as _finite
from ces_env.common.validation import non_negative as _non_negative
from ces_env.common.validation import positive as _positive

__all__ = [
    "COMFORT_BANDS_M_S2",
    "FS_MAX_HZ",
    "FS_MIN_HZ",
    "KNOWN_WEIGHTINGS",
    "VERIFICATION_BAND_HZ",
    "WEIGHTING_PARAMETERS",
    "WeightingDesign",
    "WeightingFilter",
    "WeightingParameters",
    "comfort_label",
    "crest_factor",
    "current_rms_and_rate",
    "deflection_rms_max",
    "design_weighting",
    "dissipated_energy",
    "dynamic_tyre_load_ratio_rms",
    "end_stop_hits",
    "liftoff_events",
    "mtvv",
    "ride_height_change",
    "ride_metrics",
    "rms",
    "running_rms",
    "solenoid_power",
    "time_share_below",
    "travel_dynamic_rms",
    "travel_peaks",
    "travel_usage",
    "vdv",
    "weight_signal",
    "weighted_rms",
    "weighting_gain",
    "weighting_tf",
]

FloatArray = NDArray[np.float64]

# ---------------------------------------------------------------------------------------
# Constants
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WeightingParameters:
    """Corner frequencies and quality factors of one ISO 2631-1 weighting.

    Attributes
    ----------
    f1_hz, f2_hz : float
        High-pass and low-pass band-limiting corners, Hz (Q1 = Q2 = 1/sqrt(2)).
    f3_hz, f4_hz : float
        a-v transition zero and pole frequencies, Hz; ``f3_hz = inf`` means no zero.
    q4 : float
        Quality factor of the a-v transition pole pair.
    f5_hz, q5, f6_hz, q6 : float or None
        Upward-step zero and pole pairs (Hz and quality factors); ``None`` when the
        weighting has no upward step (Wd).
    """

    f1_hz: float
    f2_hz: float
    f3_hz: float
    f4_hz: float
    q4: float
    f5_hz: float | None = None
    q5: float | None = None
    f6_hz: float | None = None
    q6: float | None = None


#: Parameters of the weightings. Source: physics.md §6 table, which reproduces
#: ISO 2631-1:1997 Annex A and ISO 8041 (same values).
WEIGHTING_PARAMETERS: dict[str, WeightingParameters] = {
    "Wk": WeightingParameters(0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "Wd": WeightingParameters(0.4, 100.0, 2.0, 2.0, 0.63),
    "Wf": WeightingParameters(0.08, 0.63, math.inf, 0.25, 0.86, 0.0625, 0.80, 0.10, 0.80),
}

#: Names accepted as ``kind``.
KNOWN_WEIGHTINGS: tuple[str, ...] = tuple(WEIGHTING_PARAMETERS)

#: Frequency band (Hz) over which each digital design is verified against the analog
#: definition, before the 0.4 fs cap. Source: the range of ISO 2631-1:1997 Table 3 for
#: each weighting (0.5 Hz to 80 Hz for Wk and Wd, the health and comfort range of
#: ISO 2631-1 clause 1; 0.02 Hz to 4 Hz for Wf).
VERIFICATION_BAND_HZ: dict[str, tuple[float, float]] = {
    "Wk": (0.5, 80.0),
    "Wd": (0.5, 80.0),
    "Wf": (0.02, 4.0),
}

#: Lowest sampling rate (Hz) accepted by the digital weighting. [est] Below it 0.4 fs is
#: under 20 Hz, and the part of the Wk band above its 12.5 Hz a-v transition is lost; it
#: is also the lowest rate at which the design has been verified (module docstring).
FS_MIN_HZ: float = 50.0

#: Highest sampling rate (Hz) accepted by the digital weighting. [est] The highest rate at
#: which the design has been verified (module docstring); higher rates are untested.
FS_MAX_HZ: float = 100_000.0

#: ISO 2631-1:1997 Annex C (C.2.3) comfort reactions, overall weighted r.m.s. in m/s^2:
#: (label, lower, upper). The bands overlap; see :func:`comfort_label`.
COMFORT_BANDS_M_S2: tuple[tuple[str, float, float], ...] = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, math.inf),
)

# Design settings of the digital weighting (module docstring, "Digital design"). [est]
#: Poles of Ht*Hl whose frequency |Im p| / 2 pi is at or above this fraction of fs are
#: not mapped (the matched-z map would alias them).
_MATCHED_POLE_MAX_FS_FRACTION: float = 0.45
#: Upper end of the least-squares fit grid, as a fraction of fs: a little beyond the
#: 0.4 fs top of the verification band, short of Nyquist.
_FIT_MAX_FS_FRACTION: float = 0.42
#: Upper end of the verification band, as a fraction of fs.
_VERIFY_MAX_FS_FRACTION: float = 0.4
#: Numerator orders tried by the complex and the magnitude fits.
_COMPLEX_FIT_ORDERS: tuple[int, ...] = (4, 6)
_MAGNITUDE_FIT_ORDERS: tuple[int, ...] = (2, 3, 4, 5, 6)
#: Candidates within this gain error (absolute, as a fraction) of the best one compete on
#: phase error.
_GAIN_ERROR_SLACK: float = 1e-3
#: Frequencies on the fit and the verification grids.
_N_GRID: int = 300


# ---------------------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------------------




def _sample_rate(fs_hz: Any) -> float:
    fs = _finite("fs_hz", fs_hz)
    if not FS_MIN_HZ <= fs <= FS_MAX_HZ:
        raise ValueError(
            f"fs_hz must be in [{FS_MIN_HZ:g}, {FS_MAX_HZ:g}] Hz for the digital weighting, "
            f"got {fs!r}"
        )
    return fs


def _kind(kind: Any) -> str:
    if not isinstance(kind, str) or kind not in WEIGHTING_PARAMETERS:
        raise ValueError(f"kind must be one of {list(KNOWN_WEIGHTINGS)}, got {kind!r}")
    return kind


def _array(name: str, x: Any, min_size: int = 1) -> FloatArray:
    """Return ``x`` as a 1-D finite float64 array with at least ``min_size`` samples."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 1-D array of real numbers, got {x!r}") from None
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    if a.size < min_size:
        raise ValueError(f"{name} must have >= {min_size} samples, got {a.size}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} must be finite, got {a[i]!r} at index {i} ({int(bad.sum())} non-finite)"
        )
    return a


def _same_length(**arrays: FloatArray) -> None:
    sizes = {name: a.size for name, a in arrays.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"arrays must have the same length, got {sizes}")


# ---------------------------------------------------------------------------------------
# Analog weighting
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Section:
    """One analog second-order factor ``num(s) / den(s)``, ``den`` monic."""

    name: str
    num: FloatArray
    den: FloatArray
    corner_rad_s: float  # frequency at which the bilinear transform is pre-warped


def _analog_sections(kind: str) -> tuple[_Section, ...]:
    """The factors Hh, Hl, Ht (and Hs) of physics.md §6, each with a monic denominator.

    Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2) = (w4^2/w3 s + w4^2) / (s^2 + w4/Q4 s + w4^2)
    Hs = (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)
       = (s^2 + w5/Q5 s + w5^2) / (s^2 + w6/Q6 s + w6^2)
    """
    p = WEIGHTING_PARAMETERS[kind]
    w1, w2, w4 = (2.0 * math.pi * f for f in (p.f1_hz, p.f2_hz, p.f4_hz))
    root2 = math.sqrt(2.0)
    if math.isinf(p.f3_hz):
        ht_num = np.array([w4**2])
    else:
        w3 = 2.0 * math.pi * p.f3_hz
        ht_num = np.array([w4**2 / w3, w4**2])
    sections = [
        _Section("Hh", np.array([1.0, 0.0, 0.0]), np.array([1.0, root2 * w1, w1**2]), w1),
        _Section("Hl", np.array([w2**2]), np.array([1.0, root2 * w2, w2**2]), w2),
        _Section("Ht", ht_num, np.array([1.0, w4 / p.q4, w4**2]), w4),
    ]
    if p.f5_hz is not None:
        assert p.q5 is not None and p.f6_hz is not None and p.q6 is not None
        w5, w6 = 2.0 * math.pi * p.f5_hz, 2.0 * math.pi * p.f6_hz
        sections.append(
            _Section(
                "Hs",
                np.array([1.0, w5 / p.q5, w5**2]),
                np.array([1.0, w6 / p.q6, w6**2]),
                math.sqrt(w5 * w6),
            )
        )
    return tuple(sections)


def _analog_response(sections: tuple[_Section, ...], freq_hz: FloatArray) -> NDArray:
    """Complex frequency response ``prod num(j w) / den(j w)`` of ``sections``."""
    s = 2j * math.pi * freq_hz
    h = np.ones_like(s)
    for sec in sections:
        h = h * np.polyval(sec.num, s) / np.polyval(sec.den, s)
    return h


def weighting_tf(kind: str = "Wk") -> tuple[FloatArray, FloatArray]:
    """Analog transfer function of an ISO 2631-1 frequency weighting.

    Parameters
    ----------
    kind : {"Wk", "Wd", "Wf"}
        Weighting: Wk vertical, Wd horizontal, Wf motion sickness (ISO 2631-1:1997).

    Returns
    -------
    num, den : ndarray
        Polynomial coefficients in s (s in rad/s), highest power first, ``den[0] = 1``.
        ``H(s) = polyval(num, s) / polyval(den, s)`` is dimensionless.

    Notes
    -----
    ``H = Hh Hl Ht Hs`` (physics.md §6; ISO 2631-1:1997 Annex A; ISO 8041), the
    factors as in the module docstring, parameters :data:`WEIGHTING_PARAMETERS`.
    """
    num = np.array([1.0])
    den = np.array([1.0])
    for sec in _analog_sections(_kind(kind)):
        num = np.polymul(num, sec.num)
        den = np.polymul(den, sec.den)
    return num, den


def weighting_gain(freq_hz: ArrayLike, kind: str = "Wk") -> Any:
    """Exact analog magnitude ``|H(j 2 pi f)|`` of an ISO 2631-1 weighting.

    Parameters
    ----------
    freq_hz : float or array_like
        Frequencies, Hz, >= 0.
    kind : {"Wk", "Wd", "Wf"}
        Weighting (see :func:`weighting_tf`).

    Returns
    -------
    float or ndarray
        Dimensionless gain, same shape as ``freq_hz`` (a float for a scalar input).

    Notes
    -----
    Evaluates the product of the factors of physics.md §6 (ISO 2631-1:1997 Annex A)
    directly at ``s = j 2 pi f``. At the nominal one-third-octave frequencies it
    reproduces ISO 2631-1:1997 Table 3 within the table's rounding.
    """
    sections = _analog_sections(_kind(kind))
    try:
        f = np.asarray(freq_hz, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"freq_hz must be real numbers, got {freq_hz!r}") from None
    if not np.all(np.isfinite(f)):
        raise ValueError(f"freq_hz must be finite, got {freq_hz!r}")
    if np.any(f < 0.0):
        raise ValueError(f"freq_hz must be >= 0 (allowed range [0, inf)), got {freq_hz!r}")
    g = np.abs(_analog_response(sections, np.atleast_1d(f))).reshape(f.shape)
    return float(g) if g.ndim == 0 else g


# ---------------------------------------------------------------------------------------
# Digital weighting
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WeightingDesign:
    """A digital weighting filter and its measured accuracy.

    Attributes
    ----------
    kind : str
        Weighting name.
    fs_hz : float
        Sampling rate, Hz.
    sos : ndarray, shape (n_sections, 6)
        Second-order sections in the ``scipy.signal.sosfilt`` layout (read-only).
    method : str
        The design chosen: ``"bilinear"``, ``"complex-fit-N"`` or ``"magnitude-fit-N"``
        (N numerator taps of the fitted part; module docstring).
    band_hz : tuple of float
        Verification band, Hz: the band of :data:`VERIFICATION_BAND_HZ` capped at 0.4 fs.
    max_gain_error : float
        Largest ``| |H_digital| / |H_analog| - 1 |`` over ``band_hz`` (a fraction).
    max_phase_error_deg : float
        Largest ``|angle(H_digital / H_analog)|`` over ``band_hz``, degrees.
    """

    kind: str
    fs_hz: float
    sos: FloatArray
    method: str
    band_hz: tuple[float, float]
    max_gain_error: float
    max_phase_error_deg: float


def _bilinear_sos(sections: tuple[_Section, ...], fs: float) -> FloatArray:
    """Bilinear transform of each section, pre-warped at its corner if below 0.45 fs."""
    out = []
    for sec in sections:
        z, p, k = sps.tf2zpk(sec.num, sec.den)
        w0 = sec.corner_rad_s
        if w0 < 2.0 * math.pi * _MATCHED_POLE_MAX_FS_FRACTION * fs:
            # s = w0 / tan(w0 / (2 fs)) (z - 1) / (z + 1): exact at w0.
            fs_warped = w0 / (2.0 * math.tan(w0 / (2.0 * fs)))
        else:
            fs_warped = fs
        out.append(sps.zpk2sos(*sps.bilinear_zpk(z, p, k, fs_warped)))
    return np.vstack(out)


def _matched_poles(sections: tuple[_Section, ...], fs: float) -> NDArray:
    """Matched-z poles ``exp(p / fs)`` of the sections whose ``|Im p| / 2 pi < 0.45 fs``."""
    poles = []
    for sec in sections:
        p = np.roots(sec.den)
        if np.all(np.abs(p.imag) < 2.0 * math.pi * _MATCHED_POLE_MAX_FS_FRACTION * fs):
            poles.extend(np.exp(p / fs))
    return np.array(poles, dtype=complex)


def _fit_numerator_complex(
    target: NDArray, a_z: NDArray, theta: FloatArray, order: int
) -> FloatArray:
    """Numerator b (in powers of z^-1) minimising sum |B / (A target) - 1|^2."""
    basis = np.exp(-1j * np.outer(theta, np.arange(order + 1)))
    w = 1.0 / np.abs(target * a_z)
    lhs = basis * w[:, None]
    rhs = target * a_z * w
    b, *_ = np.linalg.lstsq(
        np.vstack([lhs.real, lhs.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None
    )
    return b


def _fit_numerator_magnitude(
    target: NDArray, a_z: NDArray, theta: FloatArray, order: int
) -> FloatArray | None:
    """Minimum-phase numerator whose |B|^2 fits |target A|^2 in relative least squares.

    |B(e^{j theta})|^2 = r0 + 2 sum_k r_k cos(k theta) is linear in r; its minimum-phase
    spectral factor keeps the ``order`` roots of smallest modulus of the palindromic
    polynomial ``z^order R(z)``.
    """
    mag2 = np.abs(target * a_z) ** 2
    k = np.arange(order + 1)
    basis = np.where(k == 0, 1.0, 2.0) * np.cos(np.outer(theta, k))
    r, *_ = np.linalg.lstsq(basis / mag2[:, None], np.ones_like(mag2), rcond=None)
    roots = np.roots(np.concatenate([r[::-1], r[1:]]))
    b = np.real(np.poly(roots[np.argsort(np.abs(roots))][:order]))
    q = np.abs(np.polynomial.polynomial.polyval(np.exp(-1j * theta), b)) ** 2 / mag2
    gain2 = np.sum(q) / np.sum(q * q)  # relative least squares for the gain
    if not (np.isfinite(gain2) and gain2 > 0.0):
        return None
    return math.sqrt(gain2) * b


def _candidates(kind: str, fs: float) -> Iterator[tuple[str, FloatArray]]:
    """Every digital design tried for ``(kind, fs)`` (module docstring)."""
    sections = _analog_sections(kind)
    yield "bilinear", _bilinear_sos(sections, fs)

    low = tuple(s for s in sections if s.name in ("Hh", "Hs"))
    high = tuple(s for s in sections if s.name in ("Ht", "Hl"))
    sos_low = _bilinear_sos(low, fs)
    poles = _matched_poles(high, fs)
    a = np.real(np.poly(poles))

    lo_hz, hi_hz = VERIFICATION_BAND_HZ[kind]
    f = np.geomspace(0.6 * lo_hz, min(1.25 * hi_hz, _FIT_MAX_FS_FRACTION * fs), _N_GRID)
    theta = 2.0 * math.pi * f / fs
    _, h_low = sps.sosfreqz(sos_low, f, fs=fs)
    target = _analog_response(high, f) * _analog_response(low, f) / h_low
    a_z = np.polynomial.polynomial.polyval(np.exp(-1j * theta), a)

    fits = [("complex-fit", _fit_numerator_complex, n) for n in _COMPLEX_FIT_ORDERS]
    fits += [("magnitude-fit", _fit_numerator_magnitude, n) for n in _MAGNITUDE_FIT_ORDERS]
    for name, fit, order in fits:
        b = fit(target, a_z, theta, order)
        if b is None or not np.all(np.isfinite(b)) or abs(b[0]) <= 1e-12 * np.max(np.abs(b)):
            continue
        try:
            sos_high = sps.zpk2sos(np.roots(b), poles, b[0])
        except ValueError:  # roots not in exact conjugate pairs
            continue
        yield f"{name}-{order}", np.vstack([sos_low, sos_high])


@functools.lru_cache(maxsize=64)
def _design(kind: str, fs: float) -> WeightingDesign:
    lo_hz, hi_hz = VERIFICATION_BAND_HZ[kind]
    band = (lo_hz, min(hi_hz, _VERIFY_MAX_FS_FRACTION * fs))
    f = np.geomspace(band[0], band[1], _N_GRID)
    h_analog = _analog_response(_analog_sections(kind), f)
    scored = []
    for method, sos in _candidates(kind, fs):
        _, h = sps.sosfreqz(sos, f, fs=fs)
        ratio = h / h_analog
        gain_err = float(np.max(np.abs(np.abs(ratio) - 1.0)))
        phase_err = float(np.max(np.abs(np.degrees(np.angle(ratio)))))
        if math.isfinite(gain_err) and math.isfinite(phase_err):
            scored.append((gain_err, phase_err, method, sos))
    best_gain = min(s[0] for s in scored)
    gain_err, phase_err, method, sos = min(
        (s for s in scored if s[0] <= best_gain + _GAIN_ERROR_SLACK), key=lambda s: s[1]
    )
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    sos.flags.writeable = False
    return WeightingDesign(kind, fs, sos, method, band, gain_err, phase_err)


def design_weighting(kind: str, fs_hz: float) -> WeightingDesign:
    """Design (or fetch from cache) the digital ISO 2631-1 weighting for a sample rate.

    Parameters
    ----------
    kind : {"Wk", "Wd", "Wf"}
        Weighting.
    fs_hz : float
        Sampling rate, Hz, in [:data:`FS_MIN_HZ`, :data:`FS_MAX_HZ`].

    Returns
    -------
    WeightingDesign
        Second-order sections and their measured accuracy against the analog definition.

    Notes
    -----
    Method and measured accuracy: module docstring ("Digital design").
    """
    return _design(_kind(kind), _sample_rate(fs_hz))


class WeightingFilter:
    """Streaming ISO 2631-1 weighting filter, one sample per call (e.g. in a reward).

    Parameters
    ----------
    kind : {"Wk", "Wd", "Wf"}
        Weighting.
    fs_hz : float
        Sampling rate of the input, Hz, in [:data:`FS_MIN_HZ`, :data:`FS_MAX_HZ`].

    Notes
    -----
    Runs the second-order sections of :func:`design_weighting` in transposed direct
    form II, the form of ``scipy.signal.sosfilt``: a sequence of :meth:`step` calls from
    :meth:`reset` equals :func:`weight_signal` of the same samples. The filter starts
    from rest; its transient decays to 1 % within about 3 s for Wk and Wd (the 0.4 Hz
    band limit) and 13 s for Wf (0.08 Hz).

    Examples
    --------
    >>> flt = WeightingFilter("Wk", 1000.0)
    >>> a_w = flt.step(0.3)  # weighted acceleration, m/s^2
    """

    __slots__ = ("_coef", "_n", "_state", "design")

    def __init__(self, kind: str, fs_hz: float) -> None:
        self.design: WeightingDesign = design_weighting(kind, fs_hz)
        # (b0, b1, b2, a1, a2) per section as Python floats (a0 = 1 in scipy's layout).
        self._coef: tuple[tuple[float, ...], ...] = tuple(
            tuple(float(c) / float(row[3]) for c in (*row[:3], *row[4:])) for row in self.design.sos
        )
        self._n = len(self._coef)
        self._state: list[float] = [0.0] * (2 * self._n)

    @property
    def kind(self) -> str:
        """Weighting name."""
        return self.design.kind

    @property
    def fs_hz(self) -> float:
        """Sampling rate, Hz."""
        return self.design.fs_hz

    def reset(self) -> None:
        """Return the filter to rest (zero state)."""
        self._state = [0.0] * (2 * self._n)

    def step(self, x: float) -> float:
        """Filter one sample.

        Parameters
        ----------
        x : float
            Input sample (e.g. acceleration, m/s^2); must be finite.

        Returns
        -------
        float
            Weighted sample, same unit as ``x``.
        """
        v = float(x)
        if not math.isfinite(v):
            raise ValueError(f"x must be finite, got {x!r}")
        s = self._state
        i = 0
        for b0, b1, b2, a1, a2 in self._coef:
            y = b0 * v + s[i]
            s[i] = b1 * v - a1 * y + s[i + 1]
            s[i + 1] = b2 * v - a2 * y
            v = y
            i += 2
        return v

    def __repr__(self) -> str:
        d = self.design
        return (
            f"WeightingFilter(kind={d.kind!r}, fs_hz={d.fs_hz!r}, method={d.method!r}, "
            f"max_gain_error={d.max_gain_error:.2g})"
        )


def weight_signal(signal: ArrayLike, fs_hz: float, kind: str = "Wk") -> FloatArray:
    """Frequency-weight a sampled signal with an ISO 2631-1 weighting.

    Parameters
    ----------
    signal : array_like, shape (n,)
        Uniformly sampled signal, e.g. acceleration in m/s^2.
    fs_hz : float
        Sampling rate, Hz, in [:data:`FS_MIN_HZ`, :data:`FS_MAX_HZ`].
    kind : {"Wk", "Wd", "Wf"}
        Weighting.

    Returns
    -------
    ndarray, shape (n,)
        Weighted signal, same unit, filtered from rest by ``scipy.signal.sosfilt``.

    Notes
    -----
    Filter design and measured accuracy: module docstring; equals a sequence of
    :meth:`WeightingFilter.step` calls.
    """
    design = design_weighting(kind, fs_hz)
    x = _array("signal", signal)
    return sps.sosfilt(np.array(design.sos), x)  # a writable copy: sosfilt needs one


# ---------------------------------------------------------------------------------------
# Comfort scalars
# ---------------------------------------------------------------------------------------


def rms(x: ArrayLike) -> float:
    """Root mean square ``sqrt(mean(x^2))``.

    Parameters
    ----------
    x : array_like, shape (n,)
        Samples, any unit; n >= 1.

    Returns
    -------
    float
        R.m.s., unit of ``x``.

    Notes
    -----
    ISO 2631-1:1997 clause 6.1, ``a_w = (1/T integral a_w^2 dt)^(1/2)``, for uniform
    samples.
    """
    a = _array("x", x)
    return float(np.sqrt(np.mean(a * a)))


def weighted_rms(acc: ArrayLike, fs_hz: float, kind: str = "Wk", discard_s: float = 0.0) -> float:
    """Frequency-weighted r.m.s. acceleration ``a_w`` (ISO 2631-1:1997 clause 6.1).

    Parameters
    ----------
    acc : array_like, shape (n,)
        Unweighted acceleration, m/s^2, sampled at ``fs_hz``.
    fs_hz : float
        Sampling rate, Hz, in [:data:`FS_MIN_HZ`, :data:`FS_MAX_HZ`].
    kind : {"Wk", "Wd", "Wf"}
        Weighting.
    discard_s : float, default 0.0
        Length of the start of the weighted signal left out of the r.m.s., s (e.g. the
        filter's settling, see :class:`WeightingFilter`). Default 0: ISO 2631-1
        integrates over the whole measurement.

    Returns
    -------
    float
        ``a_w``, m/s^2.
    """
    a_w = weight_signal(acc, fs_hz, kind)
    return rms(a_w[_discard_index(discard_s, fs_hz, a_w.size) :])


def _discard_index(discard_s: Any, fs_hz: float, n: int) -> int:
    d = _non_negative("discard_s", discard_s)
    i0 = math.ceil(d * fs_hz - 1e-9)
    if i0 >= n:
        raise ValueError(f"discard_s must be shorter than the record ({n / fs_hz:g} s), got {d!r}")
    return i0


def vdv(a_w: ArrayLike, fs_hz: float) -> float:
    """Fourth-power vibration dose value.

    Parameters
    ----------
    a_w : array_like, shape (n,)
        Frequency-weighted acceleration, m/s^2.
    fs_hz : float
        Sampling rate, Hz, > 0.

    Returns
    -------
    float
        VDV, m/s^1.75.

    Notes
    -----
    ``VDV = (integral_0^T a_w^4 dt)^(1/4)`` (physics.md §6; ISO 2631-1:1997 clause
    6.3.2), integral by the rectangle rule ``sum(a_w^4) / fs`` (exact for periodic
    signals over whole periods).
    """
    a = _array("a_w", a_w)
    fs = _positive("fs_hz", fs_hz)
    return float(np.sum(a**4) / fs) ** 0.25


def running_rms(a_w: ArrayLike, fs_hz: float, window_s: float = 1.0) -> FloatArray:
    """Running r.m.s. with linear integration over a trailing window.

    Parameters
    ----------
    a_w : array_like, shape (n,)
        Frequency-weighted acceleration, m/s^2.
    fs_hz : float
        Sampling rate, Hz, > 0.
    window_s : float, default 1.0
        Integration time tau, s. Default 1 s: the value ISO 2631-1:1997 clause 6.3.1
        recommends (physics.md §6). Rounded to ``m = round(window_s fs)`` samples,
        1 <= m <= n.

    Returns
    -------
    ndarray, shape (n - m + 1,)
        ``a_w(t0) = (1/tau integral_{t0-tau}^{t0} a_w^2 dt)^(1/2)``, m/s^2, for every
        full window; element ``k`` is the window that ends at sample ``k + m - 1``.

    Notes
    -----
    ISO 2631-1:1997 clause 6.3.1, running r.m.s. method, linear integration.
    """
    a = _array("a_w", a_w)
    fs = _positive("fs_hz", fs_hz)
    tau = _positive("window_s", window_s)
    m = round(tau * fs)
    if not 1 <= m <= a.size:
        raise ValueError(
            f"window_s must span 1 to {a.size} samples ({1 / fs:g} s to {a.size / fs:g} s), "
            f"got {tau!r} s = {m} samples"
        )
    c = np.concatenate([[0.0], np.cumsum(a * a)])
    mean_sq = (c[m:] - c[:-m]) / m
    # The running sum of squares can come out a few ulps below zero; it cannot be negative.
    return np.sqrt(np.maximum(mean_sq, 0.0))


def mtvv(a_w: ArrayLike, fs_hz: float, window_s: float = 1.0) -> float:
    """Maximum transient vibration value, the largest running r.m.s.

    Parameters
    ----------
    a_w : array_like, shape (n,)
        Frequency-weighted acceleration, m/s^2.
    fs_hz : float
        Sampling rate, Hz, > 0.
    window_s : float, default 1.0
        Integration time, s (see :func:`running_rms`; 1 s per ISO 2631-1 clause 6.3.1).

    Returns
    -------
    float
        MTVV = max over t0 of ``a_w(t0)``, m/s^2 (ISO 2631-1:1997 clause 6.3.1).
    """
    return float(np.max(running_rms(a_w, fs_hz, window_s)))


def crest_factor(a_w: ArrayLike) -> float:
    """Crest factor: peak over r.m.s. of the weighted acceleration.

    Parameters
    ----------
    a_w : array_like, shape (n,)
        Frequency-weighted acceleration, m/s^2; not all zero.

    Returns
    -------
    float
        ``max|a_w| / rms(a_w)``, dimensionless (ISO 2631-1:1997 clause 6.2.1; physics.md
        §6). sqrt(2) for a sine sampled at its peaks.
    """
    a = _array("a_w", a_w)
    r = float(np.sqrt(np.mean(a * a)))
    if r == 0.0:
        raise ValueError("a_w must not be all zero: the crest factor of a zero signal is 0/0")
    return float(np.max(np.abs(a))) / r


def comfort_label(a_w_rms: float) -> tuple[str, ...]:
    """ISO 2631-1 Annex C comfort reaction(s) for an overall weighted r.m.s.

    Parameters
    ----------
    a_w_rms : float
        Frequency-weighted r.m.s. acceleration, m/s^2, >= 0.

    Returns
    -------
    tuple of str
        Every band of :data:`COMFORT_BANDS_M_S2` that contains ``a_w_rms``, from the
        least to the most severe; one or two labels, because the bands overlap.

    Notes
    -----
    ISO 2631-1:1997 Annex C.2.3 (physics.md §6): < 0.315 not uncomfortable; 0.315-0.63 a
    little; 0.5-1 fairly; 0.8-1.6 uncomfortable; 1.25-2.5 very; > 2 extremely
    uncomfortable. The middle bands are closed intervals, so a value on a band edge
    belongs to both bands that meet there (0.63 -> a little and fairly uncomfortable);
    0.315 is "a little uncomfortable" only and 2.0 is "very uncomfortable" only, as the
    first and last bands are open at 0.315 and 2.

    Examples
    --------
    >>> comfort_label(0.7)
    ('fairly uncomfortable',)
    >>> comfort_label(0.9)
    ('fairly uncomfortable', 'uncomfortable')
    """
    a = _non_negative("a_w_rms", a_w_rms)
    labels = []
    last = len(COMFORT_BANDS_M_S2) - 1
    for i, (label, lo, hi) in enumerate(COMFORT_BANDS_M_S2):
        if i == 0:
            inside = a < hi
        elif i == last:
            inside = a > lo
        else:
            inside = lo <= a <= hi
        if inside:
            labels.append(label)
    return tuple(labels)


# ---------------------------------------------------------------------------------------
# Road holding, working space, energy (physics.md §8)
# ---------------------------------------------------------------------------------------


def dynamic_tyre_load_ratio_rms(f_tyre_dynamic: ArrayLike, static_load_n: float) -> float:
    """R.m.s. of the dynamic tyre force over the static wheel load.

    Parameters
    ----------
    f_tyre_dynamic : array_like, shape (n,)
        Tyre force minus its static value, N.
    static_load_n : float
        Static wheel load, N, > 0.

    Returns
    -------
    float
        ``rms(F_dyn) / F_static``, dimensionless (physics.md §8, road holding).
    """
    f = _array("f_tyre_dynamic", f_tyre_dynamic)
    return float(np.sqrt(np.mean(f * f))) / _positive("static_load_n", static_load_n)


def time_share_below(f_tyre_total: ArrayLike, static_load_n: float, fraction: float = 0.1) -> float:
    """Share of the time during which the tyre force is below a fraction of static load.

    Parameters
    ----------
    f_tyre_total : array_like, shape (n,)
        Total tyre contact force, N (compression positive), uniformly sampled.
    static_load_n : float
        Static wheel load, N, > 0.
    fraction : float, default 0.1
        Threshold as a fraction of the static load, in (0, 1]. Default 0.1: physics.md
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
        Total tyre contact force, N (compression positive).

    Returns
    -------
    int
        Number of contiguous intervals with ``F <= 0`` (physics.md §8). An interval
        running at the first sample counts.
    """
    f = _array("f_tyre_total", f_tyre_total)
    return _count_runs(f <= 0.0)


def deflection_rms_max(deflection: ArrayLike) -> tuple[float, float]:
    """R.m.s. and largest magnitude of the suspension deflection.

    Parameters
    ----------
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height, m (extension positive).

    Returns
    -------
    rms_m, max_m : float
        ``rms(x)`` and ``max|x|``, m (physics.md §8, working space). Both are measured
        from the static ride height, so they mix the dynamic travel with any mean
        ride-height change: ``rms(x)^2 = travel_dynamic_rms(x)^2 + ride_height_change(x)^2``.
        Use :func:`travel_dynamic_rms` and :func:`ride_height_change` to separate them.
    """
    x = _array("deflection", deflection)
    return float(np.sqrt(np.mean(x * x))), float(np.max(np.abs(x)))


def ride_height_change(deflection: ArrayLike) -> float:
    """Mean ride-height change over the record (the pack-down when negative).

    Parameters
    ----------
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height, m (extension positive).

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
        Suspension deflection, m; any constant offset (static height, pack-down) drops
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
    d = x - np.mean(x)
    return float(np.sqrt(np.mean(d * d)))


def travel_peaks(deflection: ArrayLike) -> tuple[float, float]:
    """Largest compression and largest extension from the static ride height.

    Parameters
    ----------
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height, m (extension positive, so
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
        Peak travel towards the stop from the static ride height, m, >= 0 (one of
        :func:`travel_peaks`).
    clearance_m : float
        Free travel from the static ride height to that stop, m, > 0 and finite (e.g.
        ``DamperParams.bump_clearance_m``).
    name : str, default "clearance_m"
        Name of ``clearance_m`` in the error message.

    Returns
    -------
    float
        ``peak_m / clearance_m``, dimensionless: 1 at the stop, > 1 into the rubber.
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
        contact that runs at the first sample counts (physics.md §8).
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
        Damper force, N, signed so that ``force * velocity > 0`` while it dissipates
        (e.g. ``F = c v`` for a linear damper).
    velocity : array_like, shape (n,)
        Deflection rate ``z_s' - z_u'``, m/s (physics.md §7); n >= 2.
    dt : float
        Sample interval, s, > 0.

    Returns
    -------
    float
        ``integral F v dt``, J, trapezoidal rule. A passive or semi-active damper gives
        a value >= 0 (physics.md §8: dissipated power is never negative); a negative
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
        Coil current, A.
    resistance_ohm : float
        Coil resistance, ohm, > 0.

    Returns
    -------
    ndarray, shape (n,)
        Instantaneous resistive power ``i^2 R``, W (physics.md §8).
    """
    i = _array("current", current)
    return i * i * _positive("resistance_ohm", resistance_ohm)


def current_rms_and_rate(current: ArrayLike, dt: float) -> tuple[float, float]:
    """R.m.s. coil current and r.m.s. rate of change of the current.

    Parameters
    ----------
    current : array_like, shape (n,)
        Coil current, A; n >= 2.
    dt : float
        Sample interval, s, > 0.

    Returns
    -------
    rms_a, rate_rms_a_s : float
        ``rms(i)``, A, and ``rms(diff(i) / dt)``, A/s (first differences): a measure of
        how hard a control law drives the valve.
    """
    i = _array("current", current, min_size=2)
    step = _positive("dt", dt)
    di = np.diff(i) / step
    return float(np.sqrt(np.mean(i * i))), float(np.sqrt(np.mean(di * di)))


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
        Uniformly spaced sample times, s (relative spacing error < 1e-6), with
        ``1 / dt`` in [:data:`FS_MIN_HZ`, :data:`FS_MAX_HZ`].
    body_acc : array_like, shape (n,)
        Vertical body (sprung-mass) acceleration, m/s^2, unweighted.
    tyre_force : array_like, shape (n,)
        Total tyre contact force, N (compression positive; 0 when the wheel is off the
        ground).
    deflection : array_like, shape (n,)
        Suspension deflection from the static ride height (static equilibrium), m,
        extension positive (compression towards the bump stop negative).
    static_load_n : float
        Static wheel load, N, > 0.
    damper_force, deflection_rate : array_like, shape (n,), optional
        Damper force, N, and deflection rate, m/s (see :func:`dissipated_energy`); both
        or neither.
    current : array_like, shape (n,), optional
        Solenoid current, A.
    resistance_ohm : float, optional
        Solenoid resistance, ohm; needs ``current``.
    end_stop : array_like of bool, shape (n,), optional
        True while an end stop is in contact.
    bump_clearance_m, rebound_clearance_m : float, optional
        Free travel from the static ride height to the bump (compression) and to the
        rebound stop, m, finite and > 0 (``DamperParams.bump_clearance_m`` and
        ``rebound_clearance_m``); each gives its travel-usage metric.
    discard_s : float, default 0.0
        Start of the record left out of every metric, s. The Wk filter runs from the
        first sample, so its state is settled at the cut. Default 0: the whole record.
    mtvv_window_s : float, default 1.0
        Running-r.m.s. window for MTVV, s (1 s per ISO 2631-1 clause 6.3.1).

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
        rebound_clearance_m``, dimensionless (1 at the stop, > 1 into the rubber).

        With the other optional inputs: ``end_stop_hits``; ``damper_energy_j`` and
        ``damper_power_mean_w`` (the energy over the ``(n - 1) dt`` it is integrated
        over); ``current_rms_a`` and ``current_rate_rms_a_s``; ``solenoid_power_mean_w``
        (mean ``i^2 R``).

    Notes
    -----
    physics.md §8 lists these metrics; equations and sources are in the functions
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
    if not 1 <= round(window * fs) <= n:
        raise ValueError(
            f"mtvv_window_s must be at most the evaluated record ({n * dt:g} s), got {window!r}"
        )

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
