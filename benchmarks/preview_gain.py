"""What road preview buys a classical law on the real valve (issue 21 §4); prints a table.

The RL goal's scenarios (:func:`training.evaluate.goal_scenarios` of the Comfort preset:
``dynamic`` valve, 1 ms, 10 s with the first second discarded, ISO 8608 class C at
20 m/s and class D at 15 m/s) with preview sensors added (``sensors:
{preview_distances_m: [0.25, 0.5, ..., 10]}``, every 0.25 m up to 10 m, no noise), on
``--n-seeds`` reserved test roads (:func:`training.protocol.reserved_test_seeds`).  Per
scenario, the Wk-weighted RMS body acceleration and the RMS dynamic tyre load (over the
static load) of: the best constant current (searched on the same roads), the tuned
skyhook, the tuned clipped LQR and the preview LQR (:class:`controllers.PreviewLQR`,
the tuned LQR's weights) at ``--preview-times``, all with true states (``oracle``), then
the LQR and the preview LQR at the default preview time on the production sensors
(Kalman estimates; the preview is read from its own sensor).  Each with the paired
change against the best constant and its 95 % bootstrap interval
(:func:`training.evaluate.paired_change`), and the Wk change against the clipped LQR of
the same mode.

    python benchmarks/preview_gain.py [--n-seeds 10] [--processes 1] \\
        [--preview-times 0.1 0.3 0.5]

About 8 minutes with 10 roads in one process on the project's 2-core machine (beside a
training run); the best-constant search, 14 currents per scenario, takes half of it.  The
table of a run is in docs/training.md, *Road preview*.
"""

from __future__ import annotations

import argparse
import math
import time

from controllers import PassiveConstant, PreviewLQR, best_constant_current, evaluate
from controllers.preview import DEFAULT_PREVIEW_TIME_S
from training.evaluate import compare_controllers, goal_scenarios, paired_change
from training.protocol import reserved_test_seeds

ENV_ID = "ces_env/SemiActiveQuarterCar-Comfort-v1"
#: Preview distances [m]: every 0.25 m up to 10 m (0.5 s at 20 m/s).
PREVIEW_M = [round(0.25 * i, 2) for i in range(1, 41)]
#: The metrics of the table: (harness column, heading).
METRICS = (("awk_rms_m_s2", "Wk RMS [m/s^2]"), ("tyre_load_rms_ratio", "tyre load RMS [-]"))


def _pct(c: dict) -> str:
    if not math.isfinite(c["change"]):
        return "nan"
    return (f"{100 * c['change']:+.1f} % [{100 * c['low']:+.1f}, "
            f"{100 * c['high']:+.1f}]")


def table_markdown(rows: list[dict], scenario: str, names: list[str], best_a: float) -> str:
    """One scenario's Markdown table (module docstring).

    Parameters
    ----------
    rows : list of dict
        Harness rows.
    scenario : str
        The scenario's name.
    names : list of str
        Controllers, in the table's order (``best_constant`` first).
    best_a : float
        The best constant current [A].

    Returns
    -------
    str
        The table.
    """
    out = [f"**{scenario}** (best constant {best_a:.2f} A)", "",
           "| controller | Wk RMS [m/s^2] | Wk vs best constant [95 % CI] | "
           "tyre load RMS [-] | tyre load vs best constant [95 % CI] | Wk vs clipped LQR |",
           "|---|---|---|---|---|---|"]
    for n in names:
        mine = [r for r in rows if r["scenario"] == scenario and r["controller"] == n
                and r["status"] == "ok"]
        means = [sum(r[k] for r in mine) / max(len(mine), 1) for k, _ in METRICS]
        ch = [paired_change(rows, scenario, n, "best_constant", k) for k, _ in METRICS]
        ref = "lqr[sensors]" if n.endswith("[sensors]") else "lqr"
        vs = ("" if not n.startswith("lqr_preview") else
              _pct(paired_change(rows, scenario, n, ref, "awk_rms_m_s2")))
        out.append(f"| {n} | {means[0]:.4f} | {'' if n == 'best_constant' else _pct(ch[0])} "
                   f"| {means[1]:.4f} | {'' if n == 'best_constant' else _pct(ch[1])} "
                   f"| {vs} |")
    return "\n".join(out)


def main() -> None:
    """Run the comparison and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-seeds", type=int, default=10)
    parser.add_argument("--processes", type=int, default=1)
    parser.add_argument("--preview-times", type=float, nargs="+", default=[0.1, 0.3, 0.5])
    args = parser.parse_args()
    seeds = reserved_test_seeds(args.n_seeds)
    scenarios = goal_scenarios(ENV_ID, {"sensors": {"preview_distances_m": PREVIEW_M}})
    laws = compare_controllers(["skyhook", "lqr", "lqr[sensors]"])
    for t in args.preview_times:
        laws[f"lqr_preview {t:g} s"] = PreviewLQR(preview_time_s=t,
                                                  name=f"lqr_preview {t:g} s")
    t_s = DEFAULT_PREVIEW_TIME_S
    laws[f"lqr_preview {t_s:g} s[sensors]"] = PreviewLQR(
        preview_time_s=t_s, mode="sensors", name=f"lqr_preview {t_s:g} s[sensors]")
    order = ["best_constant", "skyhook", "lqr", *[n for n in laws if n.startswith(
        "lqr_preview") and "[" not in n], "lqr[sensors]", f"lqr_preview {t_s:g} s[sensors]"]
    print(f"roads {seeds[0]}..{seeds[-1]} ({len(seeds)}), preview sensors every 0.25 m to "
          f"{PREVIEW_M[-1]:g} m, dynamic valve, 1 ms, 10 s (first second discarded)",
          flush=True)
    for sc in scenarios:
        t0 = time.time()
        best_a, _ = best_constant_current(sc, seeds, processes=args.processes)
        ctrls = {"best_constant": PassiveConstant(best_a, name="best_constant"), **laws}
        res = evaluate(ctrls, sc, seeds, processes=args.processes, keep_series=False)
        for f in res.failures:
            print(f"failed: {f}", flush=True)
        print()
        print(table_markdown(res.table.rows, sc.name, order, best_a))
        print(f"\n({time.time() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
