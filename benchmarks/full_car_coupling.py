"""Accuracy and cost of the partitioned full car against the monolithic one, per fidelity.

Run:  PYTHONPATH=. nice -n 10 .venv/bin/python benchmarks/full_car_coupling.py
          [--seconds S] [--fidelities dynamic,map,linear] [--reference-rtol R]

Three integrations of the same full car (docs/model.md §14.1-14.2) on the same inputs:
the monolithic ROS2 at a tight tolerance (the reference: ``--reference-rtol``, default
1e-6, and a substep of at most 0.1 ms), the monolithic at the default tolerance, and the
partitioned scheme (``FullCarSystem(coupling="partitioned")``) at the default tolerance.
Inputs: ISO 8608 class C on two independent tracks at 20 m/s, each corner's current
switched between 0.3 and 1.2 A on its own schedule (every 0.2, 0.15, 0.25, 0.1 s: the
corners are out of phase, so the coupling carries load), and the ISO 7401-style step
steer (4 m/s^2 at 80 km/h) on a flat road, 1 ms control period.  For each signal the
error is the r.m.s. of the difference to the reference over the r.m.s. of the reference
(NRMSE, the first 0.2 s left out), for the body's heave, pitch and roll accelerations,
the four damper forces, tyre loads and deflections (the worst corner).  The partitioned
scheme holds a part of the coupling explicit over each period; the claim to test is that
its error is of the order of the monolithic integration's own at the default tolerance.
The yardstick beside them: the FL corner's quarter car alone
(``FullCarParams.corner_quarter_car``) on the left track with the FL commands, at the
default tolerance against itself at the tight one (its body acceleration in the heave
column): the accuracy a quarter car has at the tolerance every corner keeps.  The cost
is measured by ``benchmarks/full_car_step_cost.py --couplings partitioned,monolithic``.
"""

from __future__ import annotations

import argparse

import numpy as np

from ces_env.physics.full_car import FullCarParams
from ces_env.physics.full_car_system import FullCarSystem
from ces_env.physics.system import QuarterCarSystem, SystemNumerics
from ces_env.roads import RoadProfile, iso8608_road
from ces_env.roads.manoeuvres import step_steer

BODY = ("heave_acceleration_m_s2", "pitch_acceleration_rad_s2", "roll_acceleration_rad_s2")
CORNER = ("damper_force_n", "tyre_load_n", "deflection_m")
PERIODS_S = (0.2, 0.15, 0.25, 0.1)


def _commands(steps: int, dt: float) -> np.ndarray:
    t = np.arange(steps) * dt
    return np.stack([np.where((t // p) % 2 == 0, 1.2, 0.3) for p in PERIODS_S], axis=1)


def _record(sys_f: FullCarSystem, cmds: np.ndarray, lateral: np.ndarray | None) -> dict:
    sys_f.reset(0, cmds[0], 20.0 if lateral is None else 80.0 / 3.6,
                distance_m=sys_f.car.wheelbase_m)
    rec = {name: [] for name in BODY + CORNER}
    for i, c in enumerate(cmds):
        sys_f.step(c, lateral_acceleration_m_s2=None if lateral is None else lateral[i])
        for name in BODY:
            rec[name].append(float(sys_f.body_output(name)[0]))
        for name in CORNER:
            rec[name].append(sys_f.corner_output(name)[0].copy())
    return {k: np.asarray(v) for k, v in rec.items()}


def _quarter_yardstick(fid: str, road, cmds: np.ndarray, rtol: float, skip: int) -> list:
    """NRMSE of the FL corner's quarter car alone at the default tolerance against the
    tight one: body acceleration, damper force, tyre load, deflection."""
    names = ("body_acceleration_m_s2",) + CORNER
    runs = []
    for num in (SystemNumerics(rtol=rtol, atol=rtol, physics_substep_s=1e-4), None):
        q = QuarterCarSystem(car=FullCarParams().corner_quarter_car("FL"), fidelity=fid,
                             numerics=num)
        q.set_roads([road.heights_m], road.start_m, road.dx_m)
        q.reset(0, float(cmds[0]), 20.0, distance_m=FullCarParams().wheelbase_m)
        rec = []
        for c in cmds:
            q.step(np.array([c]))
            rec.append([q.output(n)[0] for n in names])
        runs.append(np.asarray(rec))
    return [_nrmse(runs[1][:, k], runs[0][:, k], skip) for k in range(len(names))]


def _nrmse(x: np.ndarray, ref: np.ndarray, skip: int) -> float:
    d = (x - ref)[skip:]
    r = ref[skip:]
    if d.ndim == 1:
        return float(np.sqrt(np.mean(d ** 2)) / max(np.sqrt(np.mean(r ** 2)), 1e-300))
    return max(float(np.sqrt(np.mean(d[:, k] ** 2)) / max(np.sqrt(np.mean(r[:, k] ** 2)),
                                                          1e-300))
               for k in range(d.shape[1]))


def main(argv: list[str] | None = None) -> int:
    """Print the table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments.

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="length of each run [s]")
    ap.add_argument("--fidelities", default="dynamic,map,linear")
    ap.add_argument("--reference-rtol", type=float, default=1e-6)
    args = ap.parse_args(argv)
    dt = 1e-3
    steps = int(round(args.seconds / dt))
    rng = np.random.default_rng(2514)
    length = max(20.0 * args.seconds + 20.0, 60.0)
    left = iso8608_road("C", length_m=length, rng=rng, fade_in_m=5.0)
    right = iso8608_road("C", length_m=length, rng=rng, fade_in_m=5.0)
    flat = RoadProfile("flat", 0.0, 0.05, np.zeros(int((80.0 / 3.6 * args.seconds + 20.0)
                                                       / 0.05)))
    steer = step_steer(4.0, lead_in_s=0.5, hold_s=max(args.seconds - 0.8, 0.1))
    t_steer = np.arange(len(steer.a_y_m_s2)) * steer.dt_s
    lateral = np.interp(np.arange(steps) * dt, t_steer, steer.a_y_m_s2)
    cmds = _commands(steps, dt)
    skip = int(round(0.2 / dt))
    print(f"NRMSE against the monolithic ROS2 at rtol {args.reference_rtol:g} (substep <= "
          f"0.1 ms); {args.seconds:g} s, 1 ms period; worst corner for corner signals")
    for case in ("class C, 20 m/s", "step steer 4 m/s^2, 80 km/h"):
        print(f"\n{case}")
        print(f"{'fidelity':<9}{'scheme':<20}" + "".join(f"{n.split('_')[0]:>11}"
                                                        for n in BODY + CORNER)
)
        for fid in args.fidelities.split(","):
            recs = {}
            for label, coupling, num in (
                    ("reference", "monolithic",
                     SystemNumerics(rtol=args.reference_rtol, atol=args.reference_rtol,
                                    physics_substep_s=1e-4)),
                    ("monolithic", "monolithic", None),
                    ("partitioned", "partitioned", None),
                    ("partitioned, tight", "partitioned",
                     SystemNumerics(rtol=args.reference_rtol, atol=args.reference_rtol,
                                    physics_substep_s=1e-4))):
                f = FullCarSystem(fidelity=fid, control_period_s=dt, numerics=num,
                                  coupling=coupling)
                f.set_road(0, flat, flat)
                _record(f, cmds[:20], None)  # compile / warm up
                if case.startswith("class"):
                    f.set_road(0, left, right)
                    recs[label] = _record(f, cmds, None)
                else:
                    f.set_road(0, flat, flat)
                    recs[label] = _record(f, np.full_like(cmds, 0.6), lateral)
            ref = recs["reference"]
            for label in ("monolithic", "partitioned", "partitioned, tight"):
                r = recs[label]
                errs = [_nrmse(r[name], ref[name], skip) for name in BODY + CORNER]
                print(f"{fid:<9}{label:<20}" + "".join(f"{e:>11.2e}" for e in errs))
            if case.startswith("class"):
                errs = _quarter_yardstick(fid, left, cmds[:, 0], args.reference_rtol, skip)
                print(f"{fid:<9}{'quarter car FL':<20}{errs[0]:>11.2e}{'-':>11}{'-':>11}"
                      + "".join(f"{e:>11.2e}" for e in errs[1:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
