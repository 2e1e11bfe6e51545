"""Virtual flow bench of the CES valve (paper §4-5, Fig. 21-25).

What a valve test bench does, on the model:

* :func:`sawtooth_bench` -- a saw-tooth inlet flow with a stepped solenoid current (paper
  Fig. 21) gives the p-Q curve family of the full valve (Fig. 24) or, with
  ``pilot_only=True``, of the pilot stage alone (Fig. 22);
* :func:`step_response` -- a current step at constant flow gives delay, rise and settling
  times (physics.md §2.6: 63 % within about 10 ms);
* :func:`steady_map` -- the steady pressure drop p(Q, i) on a grid, cached to disk and
  reused by the fast damper fidelity and the controllers (inverse valve map);
* :func:`run_default_bench` -- all of it with CSV and PNG files and a one-screen summary
  (the ``ces-valve bench`` command).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ces_env.common.files import atomic_write_csv, atomic_write_json, make_out_dir, save_figure
from ces_env.common.validation import check_range, real_sequence
from ces_env.physics.valve import Solenoid, ValveModel, ValveParams, ValveRun

LPM = 1.0 / 60000.0  #: one litre per minute in m^3/s

#: Default currents of the bench [A] (spanning the 0.3-1.6 A range of physics.md §2.6).
BENCH_CURRENTS_A = (0.3, 0.6, 0.9, 1.2, 1.6)


# ------------------------------------------------------------------------------------
# Saw-tooth bench
# ------------------------------------------------------------------------------------
@dataclass
class SawtoothResult:
    """p-Q family from a saw-tooth bench run.

    Attributes
    ----------
    run : ValveRun
        The whole time history.
    currents_a : tuple of float
        Current level of each saw tooth.
    q_lpm : ndarray
        Flow grid of the curves [L/min].
    dp_bar : ndarray
        Shape (len(currents_a), len(q_lpm)): pressure drop on the rising ramp [bar]
        (inlet minus outlet; for the pilot bench the pilot chamber minus outlet).
    """

    run: ValveRun
    currents_a: tuple[float, ...]
    q_lpm: np.ndarray
    dp_bar: np.ndarray


def sawtooth_inputs(currents_a, q_max_lpm: float, ramp_s: float, dt_s: float):
    """Input arrays of the paper's bench (Fig. 21): a flow ramp 0 -> q_max per current.

    Each current level holds for one tooth: the flow rises linearly from 0 to q_max over
    ``ramp_s`` and drops back to 0, then the next (higher) current starts.
    """
    ramp_s = check_range("ramp_s", ramp_s, 0.0, 3600.0, lo_open=True)
    dt_s = check_range("dt_s", dt_s, 1.0e-6, 1.0, lo_open=True)
    q_max_lpm = check_range("q_max_lpm", q_max_lpm, 0.0, 200.0, lo_open=True)
    n_ramp = int(round(ramp_s / dt_s))
    if n_ramp < 10:
        raise ValueError(f"ramp_s = {ramp_s} is too short for dt_s = {dt_s}; need >= 10 steps")
    ramp = np.linspace(0.0, q_max_lpm * LPM, n_ramp)
    i_cmd = np.repeat(np.asarray(currents_a, float), n_ramp)
    q_in = np.tile(ramp, len(currents_a))
    return i_cmd, q_in


def sawtooth_bench(
    params: ValveParams | None = None,
    currents_a=BENCH_CURRENTS_A,
    q_max_lpm: float = 40.0,
    ramp_s: float = 0.5,
    dt_s: float = 1.0e-3,
    pilot_only: bool = False,
    p_out_pa: float = 1.0e5,
    n_curve_points: int = 41,
) -> SawtoothResult:
    """Run the saw-tooth bench and extract the p-Q curve of each tooth.

    Parameters
    ----------
    params : ValveParams, optional
        Valve parameters (default valve if None).
    currents_a : sequence of float
        Current of each tooth [A], inside the solenoid range.
    q_max_lpm : float
        Peak flow of each tooth [L/min] (default 40, the range of physics.md §2.6; the
        pilot bench uses a few L/min).
    ramp_s : float
        Duration of each ramp [s]; 0.5 s keeps the ramp quasi-static for the valve.
    dt_s : float
        Control (sampling) period [s].
    pilot_only : bool
        Bench the pilot stage alone (paper §5.1).
    p_out_pa : float
        Outlet pressure [Pa abs].
    n_curve_points : int
        Points per extracted curve.

    A peak flow beyond the validated range of the valve (50 L/min) or of the pilot stage
    (5 L/min, :data:`ces_env.physics.valve.VALID_PILOT_FLOW_M3_S`) is run but reported in
    ``result.run.validity`` and as a :class:`ces_env.physics.valve.ModelValidityWarning`.
    """
    q_max_lpm = check_range("q_max_lpm", q_max_lpm, 0.0, 200.0, lo_open=True)
    model = ValveModel(params, pilot_only=pilot_only)
    i_cmd, q_in = sawtooth_inputs(currents_a, q_max_lpm, ramp_s, dt_s)
    run = model.simulate(i_cmd, q_in, p_out_pa, dt_s)
    n_ramp = len(q_in) // len(currents_a)
    q_grid = np.linspace(0.0, q_max_lpm, n_curve_points)
    press = run.state("p_pc") if pilot_only else run.state("p_in")
    dp = np.empty((len(currents_a), n_curve_points))
    for k in range(len(currents_a)):
        sl = slice(k * n_ramp, (k + 1) * n_ramp)
        dp[k] = np.interp(q_grid, q_in[sl] / LPM, (press[sl] - p_out_pa) / 1e5)
    return SawtoothResult(run=run, currents_a=tuple(float(c) for c in currents_a),
                          q_lpm=q_grid, dp_bar=dp)


# ------------------------------------------------------------------------------------
# Step response
# ------------------------------------------------------------------------------------
@dataclass
class StepResponse:
    """Timing of the valve pressure after a current step (all times from the step) [s].

    Attributes
    ----------
    t_s, dp_bar : ndarray
        Time from the step [s] and pressure drop [bar].
    t10_s, t63_s, t90_s : float
        Times to 10 %, 63 % and 90 % of the way from the initial to the final pressure.
    settling_s : float
        Time after which the pressure stays within 2 % of the change from its final value.
    overshoot : float
        Peak excursion beyond the final value, as a fraction of the change.
    """

    t_s: np.ndarray
    dp_bar: np.ndarray
    i_from_a: float
    i_to_a: float
    q_lpm: float
    t10_s: float
    t63_s: float
    t90_s: float
    settling_s: float
    overshoot: float


def step_response(
    params: ValveParams | None = None,
    i_from_a: float = 0.3,
    i_to_a: float = 1.6,
    q_lpm: float = 10.0,
    settle_s: float = 0.1,
    duration_s: float = 0.05,
    dt_s: float = 1.0e-4,
) -> StepResponse:
    """Current step at constant flow: how fast the valve pressure follows.

    The valve first settles for ``settle_s`` at ``i_from_a``; the step comes at t = 0.
    Sampled at ``dt_s`` (0.1 ms by default, finer than a control period, to resolve the
    rise).  Steps down (``i_to_a < i_from_a``) are measured the same way.
    """
    q_lpm = check_range("q_lpm", q_lpm, -200.0, 200.0)
    dt_s = check_range("dt_s", dt_s, 1.0e-6, 1.0, lo_open=True)
    settle_s = check_range("settle_s", settle_s, dt_s, 3600.0)
    duration_s = check_range("duration_s", duration_s, 10 * dt_s, 3600.0)
    model = ValveModel(params)
    n0 = int(round(settle_s / dt_s))
    n1 = int(round(duration_s / dt_s))
    i_cmd = np.concatenate((np.full(n0, i_from_a), np.full(n1, i_to_a)))
    run = model.simulate(i_cmd, q_lpm * LPM, 1.0e5, dt_s)
    dp = run.pressure_drop_pa / 1e5
    p0 = dp[n0 - 1]
    t = np.arange(n1 + 1) * dt_s
    trace = dp[n0 - 1:]
    p1 = trace[-max(5, n1 // 20):].mean()
    change = p1 - p0
    if abs(change) < 1e-6:
        raise ValueError("the step does not change the valve pressure; pick other currents")
    frac = (trace - p0) / change

    def first_cross(level: float) -> float:
        idx = np.flatnonzero(frac >= level)
        if idx.size == 0:
            return float("nan")
        k = int(idx[0])
        if k == 0:
            return 0.0
        # linear interpolation between samples
        return float(t[k - 1] + (level - frac[k - 1]) / (frac[k] - frac[k - 1]) * dt_s)

    outside = np.flatnonzero(np.abs(frac - 1.0) > 0.02)
    settling = float(t[outside[-1] + 1]) if outside.size and outside[-1] + 1 < t.size else 0.0
    return StepResponse(
        t_s=t, dp_bar=trace, i_from_a=i_from_a, i_to_a=i_to_a, q_lpm=q_lpm,
        t10_s=first_cross(0.1), t63_s=first_cross(0.63), t90_s=first_cross(0.9),
        settling_s=settling, overshoot=float(max(0.0, frac.max() - 1.0)),
    )


# ------------------------------------------------------------------------------------
# Steady map p(Q, i)
# ------------------------------------------------------------------------------------
@dataclass
class SteadyMap:
    """Steady pressure drop of the valve over flow and current.

    Attributes
    ----------
    currents_a : ndarray, shape (I,)
    q_m3_s : ndarray, shape (Q,)
        Flow grid, starting at 0 [m^3/s].
    dp_pa : ndarray, shape (I, Q)
        Steady inlet-minus-outlet pressure [Pa]; increasing in Q, and in i at every
        flow above the bleed-only region.
    params_hash : str
        Cache key: hash of the valve parameters the map was made from and of its grid.
    """

    currents_a: np.ndarray
    q_m3_s: np.ndarray
    dp_pa: np.ndarray
    params_hash: str

    @cached_property
    def _interpolator(self):
        from scipy.interpolate import RegularGridInterpolator

        return RegularGridInterpolator((self.currents_a, self.q_m3_s), self.dp_pa)

    def pressure_drop(self, q_m3_s, current_a):
        """Bilinear interpolation of the map [Pa] (flows and currents clipped to the grid)."""
        interp = self._interpolator
        c = np.clip(current_a, self.currents_a[0], self.currents_a[-1])
        q = np.clip(q_m3_s, self.q_m3_s[0], self.q_m3_s[-1])
        c, q = np.broadcast_arrays(c, q)
        return interp(np.stack([c.ravel(), q.ravel()], axis=-1)).reshape(c.shape)

    def save(self, path: str | Path) -> Path:
        """Write as ``.npz`` atomically."""
        path = Path(path)
        tmp = path.with_name(path.name + ".part.npz")
        np.savez(tmp, currents_a=self.currents_a, q_m3_s=self.q_m3_s, dp_pa=self.dp_pa,
                 params_hash=np.array(self.params_hash))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SteadyMap:
        with np.load(path) as z:
            return cls(currents_a=z["currents_a"], q_m3_s=z["q_m3_s"], dp_pa=z["dp_pa"],
                       params_hash=str(z["params_hash"]))


def params_hash(params: ValveParams) -> str:
    """A stable hash of every parameter and table value (keys the map cache)."""
    d = asdict(params)
    pt, mt = params.tables()
    d["pilot_table"] = {k: v.tolist() for k, v in pt.columns.items()}
    d["main_table"] = {k: v.tolist() for k, v in mt.columns.items()}
    blob = json.dumps(d, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def map_currents_a(solenoid: Solenoid) -> tuple[float, ...]:
    """The steady map's current grid: 14 currents across the solenoid's range [A]."""
    return tuple(np.round(np.linspace(solenoid.current_min_a, solenoid.current_max_a, 14), 4))


DEFAULT_MAP_CURRENTS_A = map_currents_a(Solenoid())
DEFAULT_MAP_Q_LPM = tuple([0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.5,
                           15.0, 17.5, 20.0, 25.0, 30.0, 35.0, 40.0, 50.0])


def default_cache_dir() -> Path:
    """``$CES_ENV_CACHE`` or ``~/.cache/ces_env``."""
    return Path(os.environ.get("CES_ENV_CACHE", Path.home() / ".cache" / "ces_env"))


def steady_map(
    params: ValveParams | None = None,
    currents_a=DEFAULT_MAP_CURRENTS_A,
    q_lpm=DEFAULT_MAP_Q_LPM,
    dt_s: float = 1.0e-3,
    hold_s: float = 0.06,
    tol_pa: float = 200.0,
    cache_dir: str | Path | None = None,
    use_cache: bool = True,
) -> SteadyMap:
    """Steady p(Q, i) on a grid, from the dynamic model, cached on disk.

    For each current the flow is stepped up the grid; at each point the valve is held for
    ``hold_s`` (repeated until the pressure changes by less than ``tol_pa`` over the
    last 10 ms, up to 10 times) and the final pressure recorded.  Friction hysteresis
    makes the up-ramp value the one recorded (what a bench does on a rising flow).

    The map is cached as ``<cache_dir>/valve_map_<hash>.npz`` keyed by every parameter,
    table value and grid point; a cached file is reused only on an exact hash match.
    """
    params = params or ValveParams()
    currents = np.asarray(real_sequence("currents_a", currents_a, 0.0, 5.0, unit="A",
                                        min_len=2, increasing=True))
    q = np.asarray(real_sequence("q_lpm", q_lpm, 0.0, 200.0, min_len=2,
                                 increasing=True)) * LPM
    if q[0] != 0.0:
        raise ValueError("currents_a and q_lpm must be strictly increasing; q_lpm starts at 0")
    dt_s = check_range("dt_s", dt_s, 1.0e-6, 1.0, lo_open=True)
    hold_s = check_range("hold_s", hold_s, dt_s, 10.0)
    tol_pa = check_range("tol_pa", tol_pa, 0.0, 1.0e6, lo_open=True)
    key = params_hash(params) + hashlib.sha256(
        np.concatenate((currents, q, [dt_s, hold_s, tol_pa])).tobytes()).hexdigest()[:8]
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"valve_map_{key}.npz"
    if use_cache and path.exists():
        m = SteadyMap.load(path)
        if m.params_hash == key:
            return m
    model = ValveModel(params)
    n_hold = max(20, int(round(hold_s / dt_s)))
    n_tail = max(2, int(round(0.01 / dt_s)))
    dp = np.zeros((currents.size, q.size))
    for a, cur in enumerate(currents):
        y = model.initial_state(float(cur))
        for b, qq in enumerate(q):
            for _ in range(10):
                run = model.simulate(np.full(n_hold, cur), qq, 1.0e5, dt_s, y0=y)
                y = run.states[-1].copy()
                trace = run.pressure_drop_pa
                if abs(trace[-1] - trace[-n_tail]) < tol_pa:
                    break
            dp[a, b] = trace[-1]
    result = SteadyMap(currents_a=currents, q_m3_s=q, dp_pa=dp, params_hash=key)
    if use_cache:
        cache.mkdir(parents=True, exist_ok=True)
        result.save(path)
    return result


# ------------------------------------------------------------------------------------
# The default bench: files and summary
# ------------------------------------------------------------------------------------
def _plot_family(ax, res: SawtoothResult, title: str, style: str = "-") -> None:
    for k, cur in enumerate(res.currents_a):
        ax.plot(res.q_lpm, res.dp_bar[k], style, color=f"C{k}", label=f"{cur:.1f} A")
    ax.set_xlabel("flow Q [L/min]")
    ax.set_ylabel("pressure drop [bar]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)


def run_default_bench(out_dir: str | Path, params: ValveParams | None = None,
                      overwrite: bool = False) -> dict[str, object]:
    """Run the whole virtual flow bench and write CSV, PNG and ``summary.json``.

    Files written to ``out_dir``: ``pq_full_valve.csv`` / ``.png`` (coupled and standard
    variants), ``pq_pilot_stage.csv`` / ``.png``, ``step_response.csv`` / ``.png``,
    ``steady_map.csv`` and ``summary.json``.  Each file is written to a ``.part`` name
    and renamed when complete, so an interrupted run leaves no complete-looking file.

    Raises
    ------
    FileExistsError
        ``out_dir`` is not a directory, or is a non-empty one and ``overwrite`` is False
        (the rule of :func:`ces_env.common.files.check_out_dir`).

    Returns
    -------
    dict
        The summary (also printed by ``ces-valve bench``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = make_out_dir(out_dir, overwrite)
    params = params or ValveParams()
    standard = params.replace(variant="standard")

    full = sawtooth_bench(params)
    full_std = sawtooth_bench(standard)
    pilot = sawtooth_bench(params, pilot_only=True, q_max_lpm=3.0)
    pilot_std = sawtooth_bench(standard, pilot_only=True, q_max_lpm=3.0)
    step_up = step_response(params, 0.3, 1.6, 10.0)
    step_down = step_response(params, 1.6, 0.3, 10.0)
    smap = steady_map(params)

    header = ["q_lpm"] + [f"dp_bar_{v}_{c:.2f}A" for v in ("coupled", "standard")
                          for c in full.currents_a]
    atomic_write_csv(out / "pq_full_valve.csv", header,
                     np.column_stack([full.q_lpm, full.dp_bar.T, full_std.dp_bar.T]))
    atomic_write_csv(out / "pq_pilot_stage.csv", header,
                     np.column_stack([pilot.q_lpm, pilot.dp_bar.T, pilot_std.dp_bar.T]))
    atomic_write_csv(out / "step_response.csv",
                     ["t_ms", "dp_bar_up_0.3_1.6A", "dp_bar_down_1.6_0.3A"],
                     np.column_stack([step_up.t_s * 1e3, step_up.dp_bar, step_down.dp_bar]))
    atomic_write_csv(out / "steady_map.csv",
                     ["current_a"] + [f"dp_bar_at_{q / LPM:g}_lpm" for q in smap.q_m3_s],
                     np.column_stack([smap.currents_a, smap.dp_pa / 1e5]))

    for name, (a, b), title in (
        ("pq_full_valve.png", (full, full_std), "CES valve p-Q (saw-tooth bench)"),
        ("pq_pilot_stage.png", (pilot, pilot_std), "pilot stage alone p-Q"),
    ):
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        _plot_family(ax, a, title)
        _plot_family(ax, b, title, style="--")
        ax.legend(title="solid: coupled, dashed: standard", fontsize=8)
        fig.tight_layout()
        save_figure(fig, out / name)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(step_up.t_s * 1e3, step_up.dp_bar, label="0.3 -> 1.6 A")
    ax.plot(step_down.t_s * 1e3, step_down.dp_bar, label="1.6 -> 0.3 A")
    ax.set_xlabel("time from current step [ms]")
    ax.set_ylabel("pressure drop [bar]")
    ax.set_title("current step at 10 L/min")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, out / "step_response.png")

    def col(res: SawtoothResult, q: float) -> list[float]:
        return [round(float(np.interp(q, res.q_lpm, row)), 2) for row in res.dp_bar]

    summary: dict[str, object] = {
        "variant": params.variant,
        "currents_a": list(full.currents_a),
        "dp_bar_at_10_lpm": col(full, 10.0),
        "dp_bar_at_40_lpm": col(full, 40.0),
        "standard_dp_bar_at_10_lpm": col(full_std, 10.0),
        "pilot_dp_bar_at_1.5_lpm": col(pilot, 1.5),
        "step_up_t63_ms": round(step_up.t63_s * 1e3, 2),
        "step_up_t90_ms": round(step_up.t90_s * 1e3, 2),
        "step_up_settling_ms": round(step_up.settling_s * 1e3, 2),
        "step_up_overshoot": round(step_up.overshoot, 3),
        "step_down_t63_ms": round(step_down.t63_s * 1e3, 2),
        "cavitation": bool(full.run.cavitation),
        "map_params_hash": smap.params_hash,
        "out_dir": str(out),
    }
    atomic_write_json(out / "summary.json", summary, indent=2)
    return summary
