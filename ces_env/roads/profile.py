"""The road container and the one road interpolant: height and slope at a distance.

A road is a function of **distance** ``s`` (m), never of time: the car samples it at its
own speed (docs/model.md §5). Every road of :mod:`ces_env.roads` is rendered onto a uniform
distance grid (:class:`RoadProfile`), and the road is the piecewise-linear interpolant of
the grid samples. That interpolant is written once, compiled:
:func:`road_height_and_slope`. The physics core and the environment's road preview call it
from their compiled loops; :meth:`RoadProfile.height`, :meth:`RoadProfile.slope`,
:meth:`RoadProfile.height_ahead` and :meth:`RoadProfile.time_series` check the distances in
Python and then call it through one vectorised compiled loop, so every side evaluates the
same arithmetic.

Out of range, explicitly: outside its grid a :class:`RoadProfile` raises ``ValueError``
(no silent extrapolation). The compiled :func:`road_height_and_slope` cannot raise
cheaply, so it holds the end value with zero slope; its callers check the range first
(the Python methods here; the environment's preview fails the episode instead).

Also here: the grid settings every generator shares (:data:`DEFAULT_DX_M`,
:data:`MAX_SAMPLES`). Imports numpy, numba and :mod:`ces_env.common.validation` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ces_env.common.validation import finite as _finite
from ces_env.common.validation import non_negative as _non_negative
from ces_env.common.validation import positive as _positive

__all__ = [
    "DEFAULT_DX_M",
    "MAX_SAMPLES",
    "FloatArray",
    "RoadProfile",
    "road_height_and_slope",
]

FloatArray = NDArray[np.float64]

#: Default grid spacing (m) of rendered roads. [est] 0.01 m puts 10 samples on a 0.1 m
#: feature and keeps the linear-interpolation attenuation below 1 % in power up to
#: 2.83 cycles/m (sinc^4(n dx) >= 0.99); 3000 samples/s at 30 m/s.
DEFAULT_DX_M: float = 0.01

#: Largest number of grid samples a generator will allocate (400 MB of float64).
MAX_SAMPLES: int = 50_000_000

#: Tolerance, as a fraction of dx, within which a distance just outside the grid (from
#: floating-point round-off such as ``v * duration``) is treated as the end point.
_RANGE_TOL_DX: float = 1e-9


def _n_intervals(length_m: float, dx_m: float, name: str = "length_m") -> int:
    """Whole number of dx intervals covering ``length_m``, rounded up."""
    ratio = length_m / dx_m
    m = max(math.ceil(ratio - 1e-9), 1) if ratio < MAX_SAMPLES else MAX_SAMPLES  # inf too
    if m + 1 > MAX_SAMPLES:
        raise ValueError(
            f"{name}={length_m!r} m at dx_m={dx_m!r} m needs {ratio + 1:.4g} samples; the allowed "
            f"maximum is {MAX_SAMPLES} (raise dx_m or shorten the road)"
        )
    return m


# ---------------------------------------------------------------------------------------
# Road profile container
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RoadProfile:
    """A road height profile on a uniform distance grid.

    The road is the piecewise-linear interpolant of ``heights_m`` at the distances
    ``start_m + i * dx_m``, ``i = 0 .. N-1``.

    Parameters
    ----------
    name : str
        Human-readable label (e.g. ``"iso8608-C"``).
    start_m : float
        Distance of the first sample [m].
    dx_m : float
        Grid spacing [m]; > 0.
    heights_m : numpy.ndarray
        Road heights [m], 1-D, finite, at least 2 samples. Copied to float64 and made
        read-only.

    Notes
    -----
    Linear interpolation between samples has the frequency response
    ``sinc^2(n dx)`` in amplitude at points half-way between samples, so keep
    ``dx_m`` well below the shortest wavelength of interest (``n dx <= 0.03`` keeps the
    power loss below 1 %).

    Equality compares name, grid and heights exactly; profiles are not hashable.
    """

    name: str
    start_m: float
    dx_m: float
    heights_m: FloatArray

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a str, got {type(self.name).__name__}")
        start = _finite("start_m", self.start_m)
        dx = _positive("dx_m", self.dx_m)
        try:
            h = np.array(self.heights_m, dtype=np.float64, copy=True)
        except (TypeError, ValueError):
            raise ValueError(
                f"heights_m must be a 1-D array of finite floats, got {self.heights_m!r}"
            ) from None
        if h.ndim != 1:
            raise ValueError(f"heights_m must be 1-D, got shape {h.shape}")
        if h.size < 2:
            raise ValueError(f"heights_m must have >= 2 samples, got {h.size}")
        bad = np.flatnonzero(~np.isfinite(h))
        if bad.size:
            raise ValueError(
                f"heights_m must be finite; sample {bad[0]} is {h[bad[0]]!r} "
                f"({bad.size} non-finite samples)"
            )
        h.setflags(write=False)
        object.__setattr__(self, "start_m", start)
        object.__setattr__(self, "dx_m", dx)
        object.__setattr__(self, "heights_m", h)

    # Pickle through the constructor so that __post_init__ (read-only array) runs again.
    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return (type(self), (self.name, self.start_m, self.dx_m, np.array(self.heights_m)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RoadProfile):
            return NotImplemented
        return (
            self.name == other.name
            and self.start_m == other.start_m
            and self.dx_m == other.dx_m
            and np.array_equal(self.heights_m, other.heights_m)
        )

    __hash__ = None  # type: ignore[assignment]

    # -- geometry --------------------------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Number of grid samples ``N``."""
        return int(self.heights_m.size)

    @property
    def length_m(self) -> float:
        """Length covered by the grid, ``(N - 1) * dx_m``, m."""
        return (self.heights_m.size - 1) * self.dx_m

    @property
    def end_m(self) -> float:
        """Distance of the last sample, ``start_m + length_m``, m."""
        return self.start_m + self.length_m

    @property
    def distances_m(self) -> FloatArray:
        """Grid distances ``start_m + i * dx_m``, m (a new array)."""
        return self.start_m + self.dx_m * np.arange(self.heights_m.size, dtype=np.float64)

    def _checked(self, distance_m: ArrayLike, field: str) -> FloatArray:
        """``distance_m`` as float64, checked finite and on the grid (``field`` names it)."""
        s = np.asarray(distance_m, dtype=np.float64)
        if not np.all(np.isfinite(s)):
            bad = float(s.flat[int(np.argmin(np.isfinite(s)))])
            raise ValueError(f"{field} must be finite, got {bad!r}")
        n = self.heights_m.size
        u = (s - self.start_m) / self.dx_m
        tol = _RANGE_TOL_DX
        if s.size and (np.min(u) < -tol or np.max(u) > (n - 1) + tol):
            k = int(np.argmin(u)) if np.min(u) < -tol else int(np.argmax(u))
            worst = float(s.flat[k])
            raise ValueError(
                f"{field}={worst!r} m is outside the road '{self.name}': valid range is "
                f"[{self.start_m!r}, {self.end_m!r}] m (no extrapolation; build a longer road)"
            )
        return s

    def _evaluate(self, distance_m: ArrayLike, field: str) -> tuple[FloatArray, FloatArray]:
        """Heights and slopes at range-checked distances, by :func:`road_height_and_slope`."""
        s = self._checked(distance_m, field)
        flat = np.ascontiguousarray(s).reshape(-1)
        h = np.empty_like(flat)
        k = np.empty_like(flat)
        _heights_and_slopes(flat, self.start_m, self.dx_m, self.heights_m, h, k)
        return h.reshape(s.shape), k.reshape(s.shape)

    def height(self, distance_m: ArrayLike) -> FloatArray | np.float64:
        """Road height at distance(s) ``s``, by linear interpolation of the grid.

        Parameters
        ----------
        distance_m : array_like
            Distance(s) along the road [m], within ``[start_m, end_m]``.

        Returns
        -------
        numpy.ndarray or numpy.float64
            Height(s) [m], same shape as ``distance_m``.

        Raises
        ------
        ValueError
            If any distance is non-finite or outside the grid.

        Notes
        -----
        ``h(s) = h_i + (u - i) (h_{i+1} - h_i)`` with ``u = (s - start) / dx``,
        ``i = min(floor(u), N - 2)``, evaluated by :func:`road_height_and_slope`.
        """
        return self._evaluate(distance_m, "distance_m")[0][()]

    def slope(self, distance_m: ArrayLike) -> FloatArray | np.float64:
        """Road slope ``dh/ds`` (dimensionless) at distance(s) ``s``.

        The exact derivative of the linear interpolant used by :meth:`height`: piecewise
        constant, ``(h_{i+1} - h_i) / dx`` on ``[s_i, s_{i+1})``. At a grid node the slope
        of the segment to the right is returned; at the last node, that of the last
        segment.

        Parameters
        ----------
        distance_m : array_like
            Distance(s) along the road [m], within ``[start_m, end_m]``.

        Returns
        -------
        numpy.ndarray or numpy.float64
            Slope(s), m/m, same shape as ``distance_m``.

        Raises
        ------
        ValueError
            If any distance is non-finite or outside the grid.
        """
        return self._evaluate(distance_m, "distance_m")[1][()]

    def height_ahead(self, distance_m: ArrayLike, preview_m: ArrayLike) -> FloatArray:
        """Road heights at preview distances ahead of the car (road preview).

        Parameters
        ----------
        distance_m : array_like
            Current distance(s) of the wheel [m]; shape ``S`` (scalar for one car).
        preview_m : array_like
            Preview offsets ahead of the wheel [m], 1-D of length ``P`` (>= 0 looks
            ahead).

        Returns
        -------
        numpy.ndarray
            Heights ``h(distance_m + preview_m)`` [m], shape ``S + (P,)``.

        Raises
        ------
        ValueError
            If a preview point is non-finite or falls outside the grid (build the road at
            least ``max(preview_m)`` longer than the distance driven).
        """
        p = np.asarray(preview_m, dtype=np.float64)
        if p.ndim != 1:
            raise ValueError(f"preview_m must be 1-D, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"preview_m must be finite, got {p!r}")
        s = np.asarray(distance_m, dtype=np.float64)[..., None] + p
        return self._evaluate(s, "distance_m + preview_m")[0]

    def time_series(
        self,
        speed_m_s: float,
        dt_s: float,
        duration_s: float,
        *,
        start_distance_m: float | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Sample the road at constant speed: road displacement and velocity versus time.

        Parameters
        ----------
        speed_m_s : float
            Vehicle speed v [m/s], >= 0.
        dt_s : float
            Sample period [s], > 0.
        duration_s : float
            Duration [s], >= 0. Samples are ``t_k = k dt`` for
            ``k = 0 .. floor(duration / dt)``.
        start_distance_m : float, optional
            Distance at ``t = 0`` [m]. Default: ``start_m``.

        Returns
        -------
        t : numpy.ndarray
            Times [s].
        z_r : numpy.ndarray
            Road displacement ``h(s0 + v t)`` [m].
        zdot_r : numpy.ndarray
            Road velocity ``v dh/ds`` [m/s] (docs/model.md §5: time follows from distance
            at speed v). Piecewise constant, exactly the derivative of ``z_r`` between
            grid crossings.

        Raises
        ------
        ValueError
            If an argument is out of range or the drive leaves the grid.

        Notes
        -----
        At constant speed the temporal PSD is ``Gz(f) = Gd(f / v) / v`` with
        ``f = n v`` (docs/model.md §5).
        """
        v = _non_negative("speed_m_s", speed_m_s)
        dt = _positive("dt_s", dt_s)
        dur = _non_negative("duration_s", duration_s)
        s0 = (
            self.start_m
            if start_distance_m is None
            else _finite("start_distance_m", start_distance_m)
        )
        ratio = dur / dt
        if ratio + 1e-9 >= MAX_SAMPLES:  # n > MAX_SAMPLES, or an infinite ratio
            raise ValueError(
                f"duration_s / dt_s = {ratio:.6g} gives {ratio + 1:.6g} samples; allowed "
                f"maximum is {MAX_SAMPLES}"
            )
        n = int(math.floor(ratio + 1e-9)) + 1
        t = dt * np.arange(n, dtype=np.float64)
        s = s0 + v * t
        end = s0 + v * t[-1]
        if s0 < self.start_m - _RANGE_TOL_DX * self.dx_m or end > self.end_m + (
            _RANGE_TOL_DX * self.dx_m
        ):
            raise ValueError(
                f"driving at speed_m_s={v!r} for duration_s={dur!r} from {s0!r} m reaches "
                f"{end!r} m, outside the road '{self.name}' range "
                f"[{self.start_m!r}, {self.end_m!r}] m"
            )
        z, slope = self._evaluate(s, "distance_m")
        return t, z, v * slope


# ---------------------------------------------------------------------------------------
# The compiled road interpolant (physics core, environment preview, RoadProfile methods)
# ---------------------------------------------------------------------------------------


@numba.njit(cache=True)
def road_height_and_slope(
    s: float, start_m: float, dx_m: float, heights: FloatArray
) -> tuple[float, float]:
    """Road height and slope at distance ``s`` for numba-compiled integrators.

    The one road interpolant (module docstring): :meth:`RoadProfile.height` and
    :meth:`RoadProfile.slope` call it too. Pass ``profile.start_m, profile.dx_m,
    profile.heights_m``.

    Parameters
    ----------
    s : float
        Distance [m].
    start_m : float
        Distance of the first sample [m].
    dx_m : float
        Grid spacing [m] (> 0; not checked here).
    heights : numpy.ndarray
        Heights [m], 1-D float64 with at least 2 samples (not checked here).

    Returns
    -------
    h : float
        Height [m].
    dhds : float
        Slope dh/ds [-].

    Notes
    -----
    Outside ``[start_m, start_m + (N-1) dx_m]`` (and for non-finite ``s``) this never
    reads out of bounds: it holds the nearest end value with zero slope. Distances within
    ``1e-9 dx_m`` of an end (floating-point round-off) are clamped onto the end and use
    the end segment's slope, as the Python methods accept them. It does not raise, so
    callers must check the distance range before entering the compiled loop (the
    :class:`RoadProfile` methods raise ``ValueError``; the environment's preview ends the
    episode).
    """
    n = heights.shape[0]
    u = (s - start_m) / dx_m
    if not (u >= -_RANGE_TOL_DX):  # before the grid; also catches NaN
        if u < 0.0:
            return heights[0], 0.0
        return heights[n - 1], 0.0
    if u > (n - 1.0) + _RANGE_TOL_DX:
        return heights[n - 1], 0.0
    # Within the round-off tolerance of an end: clamp onto it.
    if u < 0.0:
        u = 0.0
    elif u > n - 1.0:
        u = n - 1.0
    i = int(math.floor(u))
    if i > n - 2:
        i = n - 2
    frac = u - i
    h0 = heights[i]
    dh = heights[i + 1] - h0
    return h0 + frac * dh, dh / dx_m


@numba.njit(cache=True)
def _heights_and_slopes(
    s: FloatArray, start_m: float, dx_m: float, heights: FloatArray, h_out: FloatArray,
    k_out: FloatArray
) -> None:
    """:func:`road_height_and_slope` at every distance of ``s`` (1-D), into ``h_out, k_out``."""
    for q in range(s.shape[0]):
        h_out[q], k_out[q] = road_height_and_slope(s[q], start_m, dx_m, heights)
