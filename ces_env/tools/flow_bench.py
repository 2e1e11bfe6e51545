"""Virtual flow bench of the CES valve (paper §4-5, Fig. 21-25).

What a valve test bench does, on the model:

* :func:`sawtooth_bench` -- a saw-tooth inlet flow with a stepped solenoid current (paper
  Fig. 21) gives the p-Q curve family of the full valve (Fig. 24) or, with
  ``pilot_only=True``, of the pilot stage alone (Fig. 22);
* :func:`run_default_bench` -- the saw-tooth families, the current-step timing
  (:func:`ces_env.physics.reduction.step_response`; docs/model.md §2.6: 63 % within about
  10 ms) and the steady map p(Q, i) (:func:`ces_env.physics.reduction.steady_map`, the one
  the fast damper fidelities and the controllers read) with CSV and PNG files and a
  one-screen summary (the ``ces-valve bench`` command).

The step response and the steady map are model reduction and live with the physics
(:mod:`ces_env.physics.reduction`); this module runs them as a bench and writes files.
May import numpy, matplotlib (lazily, for the figures), :mod:`ces_env.common` and
:mod:`ces_env.physics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ces_env.common.files import atomic_write_csv, atomic_write_json, make_out_dir, save_figure
from ces_env.common.validation import check_range
from ces_env.physics.reduction import steady_map, step_response
from ces_env.physics.valve import LPM, ValveModel, ValveParams, ValveRun

#: Default currents of the bench [A] (spanning the 0.3-1.6 A range of docs/model.md §2.6).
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
        Current level of each saw tooth [A].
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

    Parameters
    ----------
    currents_a : sequence of float
        Current of each tooth [A] (not checked here: the valve model checks the range).
    q_max_lpm : float
        Peak flow of each tooth [L/min], in ``(0, 200]``.
    ramp_s : float
        Duration of each ramp [s], in ``(0, 3600]``.
    dt_s : float
        Sampling period [s], in ``(1e-6, 1]``; at least 10 samples per ramp.

    Returns
    -------
    i_cmd : ndarray
        Current command per sample [A], one tooth per current.
    q_in : ndarray
        Inlet flow per sample [m^3/s].

    Raises
    ------
    ValidationError
        A value that is not a real number or is out of its range (a ``ValueError``).
    ValueError
        Fewer than 10 samples per ramp.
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
        Peak flow of each tooth [L/min] (default 40, the range of docs/model.md §2.6; the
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

    Returns
    -------
    SawtoothResult
        The run and the pressure drop of each tooth on the flow grid
        ``linspace(0, q_max_lpm, n_curve_points)``.

    Notes
    -----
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

    Parameters
    ----------
    out_dir : str or Path
        Output directory, created if missing.
    params : ValveParams, optional
        Valve parameters (default valve if None); the standard-variant curves use the
        same parameters with ``variant="standard"``.
    overwrite : bool
        Whether the files of an existing, non-empty directory may be replaced.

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
