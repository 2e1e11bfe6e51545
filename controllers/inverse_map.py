"""Inverse valve map: desired damper force and deflection rate to solenoid current.

The CES valve is a *pressure-control* valve (docs/model.md §2): above a few cm/s its force is
nearly flat in velocity (blow-off like) and set by the current.  A viscous coefficient
``c(i)`` therefore describes it badly, and the inverse map works on **force**: given a
desired force ``F`` and the deflection rate ``v = z_s' - z_u'`` (positive in extension),
it returns the current whose steady ``map``-fidelity force at ``v``
(:func:`ces_env.physics.reduction.map_damper_force`, gas force removed, positive resists
extension)
equals ``F``.

Construction (once per valve and damper):

1. the steady force ``F(v, i)`` on a grid of velocities (dense near zero, see
   :func:`velocity_grid`) times the map currents ``red.currents_a``;
2. made monotone in current at each velocity: a running maximum of ``F sign(v)`` over
   increasing current.  The raw map is not monotone everywhere: the main-stage cracking
   hump (about 5 cm/s, >= 0.9 A) and a weak dip at 1.6 A in compression make a few
   points non-monotone; after the running max, a force reachable at a lower current is
   given the lowest such current (least solenoid power).

Lookup: the two velocity rows around ``|v|`` are blended linearly, the force is clamped
into the reachable band ``[F(v, i_min), F(v, i_max)]`` (saturation), and the current is
found by linear interpolation over the monotone row.  A request that the damper cannot
give because it has the wrong sign (``F v <= 0``: it would need to push, not dissipate)
maps to the softest current (passivity limit, docs/model.md §7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ces_env.physics.damper import DamperParams
from ces_env.physics.reduction import map_damper_force, params_hash, reduced_valve
from ces_env.physics.valve import ValveParams


def velocity_grid(v_max_m_s: float = 2.0, n_half: int = 60) -> np.ndarray:
    """Symmetric velocity grid, quadratically dense near zero [m/s].

    Parameters
    ----------
    v_max_m_s : float
        Largest ``|v|`` on the grid [m/s] (beyond it the last row is used).
    n_half : int
        Points on each side of zero.
    """
    s = np.linspace(0.0, 1.0, n_half + 1) ** 2 * v_max_m_s
    return np.concatenate((-s[:0:-1], s))


@dataclass
class InverseValveMap:
    """Force-to-current inverse of the steady valve map (module docstring).

    Attributes
    ----------
    velocities_m_s : ndarray, shape (nv,)
        Velocity grid, increasing, symmetric about 0 [m/s].
    currents_a : ndarray, shape (ni,)
        Current grid (the steady map's) [A], increasing.
    force_n : ndarray, shape (nv, ni)
        Steady damper force, raw [N].
    monotone_force_n : ndarray, shape (nv, ni)
        ``force_n`` made monotone in current (running max of ``F sign(v)``) [N].
    lag_time_constant_s : float
        The valve's identified time constant [s] (for the estimator).
    damping_n_s_per_m : ndarray, shape (ni,)
        The least-squares viscous fit c(i) of :class:`ces_env.physics.reduction.ReducedValve` over
        +-0.5 m/s [N s/m]; its ends are the laws' ``c_min`` and ``c_max``.
    """

    velocities_m_s: np.ndarray
    currents_a: np.ndarray
    force_n: np.ndarray
    monotone_force_n: np.ndarray
    lag_time_constant_s: float
    damping_n_s_per_m: np.ndarray

    # -- construction ---------------------------------------------------------------
    @classmethod
    def build(cls, damper: DamperParams | None = None, valve: ValveParams | None = None,
              *, velocities_m_s: np.ndarray | None = None,
              cache_dir: str | None = None) -> InverseValveMap:
        """Tabulate and invert the steady map of a valve in a damper.

        Parameters
        ----------
        damper, valve : DamperParams, ValveParams, optional
            Defaults: the package defaults.
        velocities_m_s : ndarray, optional
            Velocity grid [m/s]; default :func:`velocity_grid`.
        cache_dir : str, optional
            Steady-map cache (:func:`ces_env.physics.reduction.reduced_valve`).
        """
        damper = damper or DamperParams()
        valve = valve or ValveParams()
        red = reduced_valve(valve, damper, cache_dir)
        v = velocity_grid() if velocities_m_s is None else np.asarray(velocities_m_s, float)
        if v.ndim != 1 or v.size < 3 or np.any(np.diff(v) <= 0):
            raise ValueError("velocities_m_s must be 1-D, strictly increasing, >= 3 points")
        cur = np.asarray(red.currents_a, float)
        f = np.column_stack([map_damper_force(damper, red, v, float(i)) for i in cur])
        return cls.from_table(v, cur, f, red.lag_time_constant_s,
                              np.asarray(red.damping_n_s_per_m, float))

    @classmethod
    def from_table(cls, velocities_m_s, currents_a, force_n, lag_time_constant_s: float,
                   damping_n_s_per_m) -> InverseValveMap:
        """An inverse map from a tabulated force ``F(v, i)`` [N] (rows v, columns i).

        Parameters
        ----------
        velocities_m_s : array_like, shape (nv,)
            Velocity grid, increasing [m/s].
        currents_a : array_like, shape (ni,)
            Current grid, increasing [A].
        force_n : array_like, shape (nv, ni)
            Steady damper force [N].
        lag_time_constant_s : float
            The valve's time constant [s].
        damping_n_s_per_m : array_like, shape (ni,)
            Viscous equivalent c(i) [N s/m].

        Returns
        -------
        InverseValveMap

        Raises
        ------
        ValueError
            ``force_n`` is not of shape (nv, ni).
        """
        v = np.asarray(velocities_m_s, float)
        cur = np.asarray(currents_a, float)
        f = np.asarray(force_n, float)
        if f.shape != (v.size, cur.size):
            raise ValueError(f"force_n has shape {f.shape}, expected {(v.size, cur.size)}")
        sgn = np.sign(v)[:, None]
        mono = sgn * np.maximum.accumulate(sgn * f, axis=1)
        mono[sgn[:, 0] == 0] = f[sgn[:, 0] == 0]
        return cls(v, cur, f, mono, float(lag_time_constant_s),
                   np.asarray(damping_n_s_per_m, float))

    @classmethod
    def from_env(cls, env) -> InverseValveMap:
        """The inverse map of an environment's damper and valve (memoised per process).

        Parameters
        ----------
        env : gymnasium.Env
            A ``ces_env`` environment, wrapped or not (its config's damper, valve and
            map cache directory are read).

        Returns
        -------
        InverseValveMap
        """
        cfg = env.unwrapped.config
        key = (params_hash(cfg.valve), cfg.damper, str(cfg.map_cache_dir))
        hit = _CACHE.get(key)
        if hit is None:
            hit = _CACHE[key] = cls.build(cfg.damper, cfg.valve, cache_dir=cfg.map_cache_dir)
        return hit

    # -- derived parameters ---------------------------------------------------------
    @property
    def current_range_a(self) -> tuple[float, float]:
        """(i_min, i_max) of the map [A]."""
        return float(self.currents_a[0]), float(self.currents_a[-1])

    @property
    def c_min_n_s_per_m(self) -> float:
        """Softest viscous equivalent c(i_min) [N s/m] (LS fit over +-0.5 m/s)."""
        return float(self.damping_n_s_per_m[0])

    @property
    def c_max_n_s_per_m(self) -> float:
        """Hardest viscous equivalent c(i_max) [N s/m] (LS fit over +-0.5 m/s)."""
        return float(self.damping_n_s_per_m[-1])

    @property
    def force_span_n(self) -> float:
        """Reachable force span at +0.5 m/s, F(0.5, i_max) - F(0.5, i_min) [N]."""
        lo, hi = self.force_band(0.5)
        return hi - lo

    # -- lookups --------------------------------------------------------------------
    def _row(self, v: float, table: np.ndarray) -> np.ndarray:
        vv = self.velocities_m_s
        x = min(max(v, vv[0]), vv[-1])
        k = int(np.searchsorted(vv, x, side="right")) - 1
        k = min(max(k, 0), vv.size - 2)
        w = (x - vv[k]) / (vv[k + 1] - vv[k])
        return (1.0 - w) * table[k] + w * table[k + 1]

    def force(self, velocity_m_s: float, current_a: float) -> float:
        """Steady damper force at (v, i) from the raw table [N] (bilinear).

        Parameters
        ----------
        velocity_m_s : float
            Deflection rate, positive in extension [m/s]; clamped to the grid.
        current_a : float
            Solenoid current [A]; clamped to the grid.

        Returns
        -------
        float
            The force [N].
        """
        row = self._row(float(velocity_m_s), self.force_n)
        return float(np.interp(current_a, self.currents_a, row))

    def force_band(self, velocity_m_s: float) -> tuple[float, float]:
        """Reachable force at v: (softest, hardest) of the monotone map [N].

        For ``v < 0`` both are negative and the hardest is the most negative.

        Parameters
        ----------
        velocity_m_s : float
            Deflection rate, positive in extension [m/s]; clamped to the grid.

        Returns
        -------
        (float, float)
            The forces at ``i_min`` and ``i_max`` of :attr:`monotone_force_n` [N].
        """
        row = self._row(float(velocity_m_s), self.monotone_force_n)
        return float(row[0]), float(row[-1])

    def current(self, force_n: float, velocity_m_s: float) -> float:
        """Current [A] that gives ``force_n`` [N] at deflection rate ``velocity_m_s``.

        Parameters
        ----------
        force_n : float
            Desired damper force, positive resists extension [N].
        velocity_m_s : float
            Deflection rate ``z_s' - z_u'``, positive in extension [m/s].

        Returns
        -------
        float
            A current in ``current_range_a``: the softest for non-dissipative requests
            (``F v <= 0``), the saturated end for unreachable ones, otherwise the linear
            interpolation over the monotone map row at ``v``.
        """
        f = float(force_n)
        v = float(velocity_m_s)
        i_lo = float(self.currents_a[0])
        if not (np.isfinite(f) and np.isfinite(v)):
            raise ValueError(f"force_n = {force_n!r} and velocity_m_s = {velocity_m_s!r} "
                             "must be finite")
        if f * v <= 0.0:
            return i_lo
        row = np.abs(self._row(v, self.monotone_force_n))  # nondecreasing in current
        a = abs(f)
        if a <= row[0]:
            return i_lo
        if a >= row[-1]:
            return float(self.currents_a[-1])
        k = int(np.searchsorted(row, a, side="left"))  # row[k-1] < a <= row[k]
        f0, f1 = row[k - 1], row[k]
        c0, c1 = self.currents_a[k - 1], self.currents_a[k]
        return float(c0 + (a - f0) / (f1 - f0) * (c1 - c0))


_CACHE: dict[tuple, InverseValveMap] = {}
