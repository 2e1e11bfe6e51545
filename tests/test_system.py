"""Validation of the coupled car, damper and valve (issue 3 §5).

References are independent of the code under test: python-control transfer functions,
the kinematics of the uniflow routing, passivity, and an energy balance.
"""

import numpy as np
import pytest

from ces_env.physics.car import QuarterCarParams, road_transmissibility
from ces_env.physics.damper import P_ATM_PA, DamperParams
from ces_env.physics.system import OUTPUT_NAMES, QuarterCarSystem, SystemNumerics
from ces_env.physics.valve import ValveParams
from ces_env.roads import iso8608_road

COL = {n: k for k, n in enumerate(OUTPUT_NAMES)}


def drive(system, road, n, current=0.8, speed=20.0, switch_every=0):
    system.set_roads([road.heights_m], road.start_m, road.dx_m)
    system.reset(0, current, speed)
    rec = np.zeros((n + 1, len(OUTPUT_NAMES)))
    rec[0] = system.out[0]
    for k in range(n):
        cur = current
        if switch_every:
            cur = 0.3 if (k // switch_every) % 2 else 1.2
        system.step(np.array([cur]))
        rec[k + 1] = system.out[0]
    return rec


@pytest.fixture(scope="module")
def class_c_road():
    return iso8608_road("C", length_m=150.0, dx_m=0.01, rng=np.random.default_rng(3),
                        fade_in_m=5.0)


def _phasor(y, t, f):
    """Complex amplitude of the f-Hz component of y by least squares."""
    a = np.column_stack((np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t),
                         np.ones_like(t)))
    s, c, _ = np.linalg.lstsq(a, y, rcond=None)[0]
    return c - 1j * s  # y = Re(X e^{j w t}) with X = c - j s


@pytest.mark.parametrize("freq_hz", [1.0, 3.0, 8.0, 12.0])
def test_linear_fidelity_matches_python_control(freq_hz):
    """Steady sine response of the `linear` fidelity equals the transfer function."""
    car = QuarterCarParams(unilateral_tyre=False, tyre_damping_n_s_per_m=200.0)
    sysm = QuarterCarSystem(car=car, fidelity="linear",
                            numerics=SystemNumerics(rtol=1e-7, atol=1e-7))
    speed = 20.0
    wavelength = speed / freq_hz
    amp = 0.002
    dx = wavelength / 400
    s = np.arange(0.0, speed * 8.0, dx)
    road = amp * np.sin(2 * np.pi * s / wavelength)
    sysm.set_roads([road], 0.0, dx)
    current = 0.8
    sysm.reset(0, current, speed)
    n = 8000
    rec = np.zeros((n, len(OUTPUT_NAMES)))
    for k in range(n):
        sysm.step(np.array([current]))
        rec[k] = sysm.out[0]
    t = (np.arange(n) + 1) * sysm.dt
    # an integer number of periods after 4 s of settling
    periods = int((t[-1] - 4.0) * freq_hz)
    sel = t > t[-1] - periods / freq_hz
    c = float(np.interp(current, sysm.reduced.currents_a, sysm.reduced.damping_n_s_per_m))
    h = road_transmissibility(car, freq_hz, c, DamperParams().gas_stiffness_n_per_m)
    zr = _phasor(rec[sel, COL["road_height_m"]], t[sel], freq_hz)
    for name in ("body_acceleration_m_s2", "tyre_force_dynamic_n", "deflection_m"):
        got = _phasor(rec[sel, COL[name]], t[sel], freq_hz) / zr
        want = h[name][0]
        assert abs(got - want) / abs(want) < 0.01, (name, got, want)


@pytest.mark.parametrize("fidelity", ["map", "dynamic"])
def test_uniflow_routing_and_passivity(fidelity, class_c_road):
    """Valve flow = annulus x v in rebound, rod x |v| in compression; F v >= -p_g A_r |v|."""
    sysm = QuarterCarSystem(fidelity=fidelity)
    rec = drive(sysm, class_c_road, 3000, switch_every=150)
    d = sysm.damper
    v = rec[:, COL["deflection_rate_m_s"]]
    q = rec[:, COL["valve_flow_m3_s"]]
    fast = np.abs(v) > 0.01
    want = np.where(v > 0, d.annulus_area_m2 * v, d.rod_area_m2 * np.abs(v))
    np.testing.assert_allclose(q[fast], want[fast], rtol=1e-6)
    assert np.all(q >= -1e-12)  # one direction only
    f = rec[:, COL["damper_force_n"]] - rec[:, COL["stop_force_n"]]
    p_gas = -rec[:, COL["gas_force_n"]] / d.rod_area_m2  # gauge [Pa]
    power = f * v
    bound = -p_gas * d.rod_area_m2 * np.abs(v)
    assert np.all(power >= bound - 1e-6 * np.abs(bound) - 1e-3), np.min(power - bound)
    assert (np.abs(v) > 0.05).mean() > 0.2  # the drive actually exercised the damper


@pytest.mark.slow
def test_map_agrees_with_dynamic_on_class_c(class_c_road):
    """`map` reproduces the RMS ride figures of `dynamic` within 8 % (measured 0-5.5 %).

    Class C at 20 m/s, current switched 0.3 <-> 1.2 A every 0.2 s; the first second is
    discarded.  Measured after the issue 9 calibration: body acceleration -1.3 %, tyre
    load 0.0 %, deflection +5.5 %, damper force -2.5 % (map against dynamic; 0.5-7 %
    before, when a closed main seat had to be reopened at a higher pressure).
    """
    recs = {}
    for fid in ("dynamic", "map"):
        recs[fid] = drive(QuarterCarSystem(fidelity=fid), class_c_road, 5000,
                          switch_every=200)[1000:]
    for name in ("body_acceleration_m_s2", "tyre_force_dynamic_n", "deflection_m",
                 "damper_force_n"):
        a = recs["dynamic"][:, COL[name]].std()
        b = recs["map"][:, COL[name]].std()
        assert abs(b / a - 1) < 0.08, (name, a, b)


def _energy_residual(fidelity, road):
    car = QuarterCarParams(unilateral_tyre=False, tyre_damping_n_s_per_m=300.0)
    sysm = QuarterCarSystem(car=car, fidelity=fidelity, control_period_s=2.5e-4,
                            numerics=SystemNumerics(physics_substep_s=2.5e-4, rtol=1e-5,
                                                    atol=1e-5))
    rec = drive(sysm, road, 12000)
    dt = sysm.dt

    def g(name):
        return rec[:, COL[name]]

    work = np.trapezoid(g("road_power_w"), dx=dt)
    dissipated = (np.trapezoid(g("damper_power_w"), dx=dt)
                  + np.trapezoid(g("tyre_damping_power_w"), dx=dt))
    d = sysm.damper
    p0 = d.gas_pressure_pa + P_ATM_PA
    f_gas0 = -(p0 - P_ATM_PA) * d.rod_area_m2

    def u_gas(x):  # potential of the gas spring about static height (polytropic law)
        xs = np.linspace(0.0, x, 401)
        pres = p0 * (d.gas_volume_m3 / (d.gas_volume_m3 + d.rod_area_m2 * xs)) ** (
            d.gas_polytropic_index)
        return np.trapezoid(-(pres - P_ATM_PA) * d.rod_area_m2 - f_gas0, xs)

    offset = sysm.static_damper_force() - f_gas0  # static check-valve offset at rest

    def energy(k):
        defl = g("deflection_m")[k]
        return (0.5 * car.sprung_mass_kg * g("body_velocity_m_s")[k] ** 2
                + 0.5 * car.unsprung_mass_kg * g("wheel_velocity_m_s")[k] ** 2
                + 0.5 * car.spring_rate_n_per_m * defl**2
                + 0.5 * car.tyre_rate_n_per_m * (g("wheel_position_m")[k]
                                                  - g("road_height_m")[k]) ** 2
                + u_gas(defl) - offset * defl)

    stored = energy(len(rec) - 1) - energy(0)
    return work, dissipated, stored


@pytest.mark.slow
@pytest.mark.parametrize("fidelity", ["linear", "dynamic"])
def test_energy_balance(fidelity, class_c_road):
    """Work done by the road = dissipated + stored, within 1 % (measured 0.5 %)."""
    work, dissipated, stored = _energy_residual(fidelity, class_c_road)
    assert work > 100.0
    assert abs(work - dissipated - stored) < 0.01 * work, (work, dissipated, stored)


def test_static_equilibrium_is_at_rest():
    for fid in ("dynamic", "map", "linear"):
        sysm = QuarterCarSystem(fidelity=fid)
        sysm.set_roads([np.zeros(100)], 0.0, 1.0)
        sysm.reset(0, 0.8, 0.0)
        dydt = sysm.derivatives(0)
        assert np.all(np.abs(dydt[:4]) < 1e-9), (fid, dydt[:4])
        for _ in range(50):
            sysm.step(np.array([0.8]))
        assert abs(sysm.output("deflection_m")[0]) < 1e-9


def test_bad_settings_raise_with_field_and_range():
    with pytest.raises(ValueError, match="physics_substep_s"):
        QuarterCarSystem(fidelity="map", control_period_s=1e-3,
                         numerics=SystemNumerics(physics_substep_s=3e-4))
    with pytest.raises(ValueError, match="control_period_s"):
        QuarterCarSystem(fidelity="map", control_period_s=0.5)
    with pytest.raises(ValueError, match="fidelity"):
        QuarterCarSystem(fidelity="exact")
    with pytest.raises(ValueError, match=r"piston_diameter_m = 0.5 .*\[0.005, 0.1\]"):
        DamperParams(piston_diameter_m=0.5)
    with pytest.raises(ValueError, match="unknown DamperParams field"):
        DamperParams().replace(piston_diam=0.03)
    sysm = QuarterCarSystem(fidelity="map")
    sysm.set_roads([np.zeros(10)], 0.0, 1.0)
    with pytest.raises(ValueError, match=r"current_a = 2.0 .*\[0.3, 1.6\]"):
        sysm.reset(0, 2.0, 10.0)
    with pytest.raises(ValueError, match="speed_m_s"):
        sysm.reset(0, 0.8, -1.0)


@pytest.mark.slow
def test_reduced_fidelities_honour_the_configured_current_range():
    """Issue 9 §5: with current_min_a = 0.1 A the map and linear fidelities act at 0.1 A.

    They used to clip to a hard-coded 0.3-1.6 A grid, so 0.1 A acted like 0.3 A.  Checked
    against the dynamic valve, which has always taken the configured range.
    """
    from ces_env.tools.dyno import run_dyno

    valve = ValveParams().replace(solenoid={"current_min_a": 0.1})
    runs = {fid: run_dyno((0.26,), (0.1, 0.3), fidelity=fid, valve=valve)
            for fid in ("dynamic", "map", "linear")}
    for fid, r in runs.items():
        f = r.rebound_force_n[:, 0] - r.gas_force_at_peak_n
        assert f[0] < 0.98 * f[1], (fid, f)  # 0.1 A is softer than 0.3 A
    f_dyn = runs["dynamic"].rebound_force_n[0, 0] - runs["dynamic"].gas_force_at_peak_n
    f_map = runs["map"].rebound_force_n[0, 0] - runs["map"].gas_force_at_peak_n
    assert f_map == pytest.approx(f_dyn, rel=0.04)


def _ride_height_change(current_a: float, fidelity: str = "map") -> float:
    """Mean deflection after the first second, class C at 20 m/s, 10 s, seed 0 [m]."""
    import gymnasium as gym

    env = gym.make("ces_env/SemiActiveQuarterCar-v1", fidelity=fidelity,
                   road={"road_class": "C", "speed_m_s": 20.0}, episode_duration_s=10.0,
                   action_mode="amperes")
    env.reset(seed=0)
    d = [env.step(np.array([current_a], np.float32))[4]["deflection_m"]
         for _ in range(10000)]
    return float(np.mean(d[1000:]))


@pytest.mark.slow
def test_soft_end_does_not_pack_down():
    """Issue 9 §1: at the softest setting the ride height stays within 5 mm (measured
    -3 mm; -10 mm before the calibration); more current packs down more (rebound/compression
    asymmetry rectified, docs/model.md §3)."""
    soft, mid = _ride_height_change(0.3), _ride_height_change(1.0)
    assert abs(soft) < 5e-3
    assert mid < soft < 0.0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured, not met (issue 24 item 5): at 1.6 A the ride height drops by 24 mm on class "
    "C at 20 m/s (map and dynamic, seeds 0-2; -40 mm before the piston leak). It is the "
    "mean damper force over the spring rate (490 N, 3/4 of it below 0.1 m/s); an ideal "
    "linear damper with the same rebound and compression slopes (ratio 2.35) already packs "
    "down 15 mm, so no low-speed path meets 5 mm with a hard end (LS >= 5000 N s/m) and "
    "rebound/compression 2-3 (Dixon); a 1.1 mm piston bleed gives -8 mm at 1.6 A only by "
    "making the hard end compression-dominated at low speed (0.39 at 0.05 m/s) and leaves "
    "-11 mm at 1.0-1.3 A (benchmarks/pack_down_sweep.py, docs/low-speed-and-soft-end.md §5)"))
def test_hard_end_does_not_pack_down():
    assert abs(_ride_height_change(1.6)) < 5e-3


def _mean_force_and_deflection(current_a: float, fidelity: str, duration_s: float):
    """Class C at 20 m/s, seed 0: the mean deflection after the first second [m], the mean
    dissipative damper force (gas and stops removed) [N] and the relative velocities."""
    import gymnasium as gym

    env = gym.make("ces_env/SemiActiveQuarterCar-v1", fidelity=fidelity,
                   road={"road_class": "C", "speed_m_s": 20.0}, episode_duration_s=duration_s,
                   action_mode="amperes", control_period_s=1e-3)
    env.reset(seed=0)
    a = np.array([current_a], np.float32)
    rows = []
    for _ in range(int(round(duration_s / 1e-3))):
        info = env.step(a)[4]
        rows.append((info["deflection_m"], info["deflection_rate_m_s"],
                     info["damper_force_n"] - info["gas_force_n"] - info["stop_force_n"]))
    r = np.asarray(rows)[1000:]
    return float(r[:, 0].mean()), float(r[:, 2].mean()), r[:, 1]


def _check_pack_down_mechanism(current_a: float, fidelity: str, duration_s: float,
                               tol_mm: float) -> None:
    from ces_env.physics.car import QuarterCarParams
    from ces_env.physics.reduction import map_damper_force, reduced_valve
    from ces_env.physics.valve import ValveParams

    x, f_h, v = _mean_force_and_deflection(current_a, fidelity, duration_s)
    k = QuarterCarParams().spring_rate_n_per_m + DamperParams().gas_stiffness_n_per_m
    # the body's mean acceleration vanishes: k <x> = -<F_h> (the gas spring elastic)
    assert x == pytest.approx(-f_h / k, abs=tol_mm * 1e-3), (x, -f_h / k)
    # the steady dyno curve rectified over the simulated velocities gives the same force
    red = reduced_valve(ValveParams(), DamperParams())
    f_curve = float(map_damper_force(DamperParams(), red, v, current_a).mean())
    assert f_curve == pytest.approx(f_h, rel=0.03, abs=5.0), (f_curve, f_h)
    assert x < -5e-3  # the mechanism is exercised: a pack-down well above the tolerance


@pytest.mark.parametrize("current_a", [1.0, 1.6])
def test_pack_down_is_the_mean_damper_force_over_the_spring_rate(current_a):
    """Issue 24 item 5, the mechanism: on class C at 20 m/s (map, 6 s, seed 0) the mean
    deflection after the first second is ``-<F_h> / (k_s + k_gas)`` within 1 mm (the body's
    mean acceleration over 5 s is not exactly 0), and ``<F_h>`` is the steady F-v curve
    (``map_damper_force``) averaged over the simulated velocities within 3 %.  About 0.5 s."""
    _check_pack_down_mechanism(current_a, "map", 6.0, 1.0)


def test_pack_down_mechanism_on_the_dynamic_valve():
    """The same on the ``dynamic`` valve at 1.6 A: its ODE, not the steady map, makes the
    force (measured 24.1 mm against 24.3 and 24.2 mm predicted over 10 s, seeds 0-2,
    ``benchmarks/pack_down_budget.py --fidelity dynamic``).  About 1 s."""
    _check_pack_down_mechanism(1.6, "dynamic", 6.0, 1.0)


def test_parallel_split_drop_solves_the_flow_balance():
    """The map-side solve of valve + parallel orifice + piston leak against scipy's brentq."""
    from scipy.optimize import brentq

    from ces_env.physics.damper import map_pressure_drop, parallel_split_drop

    mi = np.array([0.3, 1.0, 1.6])
    mq = np.array([0.0, 2e-5, 1e-4, 5e-4, 1e-3])
    mdp = np.array([[0.0, 0.4e5, 1.2e5, 3e5, 6e5], [0.0, 8e5, 12e5, 16e5, 20e5],
                    [0.0, 25e5, 32e5, 40e5, 50e5]])
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, cur = 10 ** rng.uniform(-7, -3), rng.uniform(0.3, 1.6)
        k_par, g, extra = rng.choice([0.0, 1e-9]), rng.choice([0.0, 1.5e-11, 1e-10]), 2e4
        dp = parallel_split_drop(q, cur, mi, mq, mdp, k_par, g, extra)

        def f(x, q=q, cur=cur, k_par=k_par, g=g, extra=extra):
            q_valve = max(q - k_par * np.sqrt(x) - g * (x + extra), 0.0)
            return x - map_pressure_drop(q_valve, cur, mi, mq, mdp)

        hi = map_pressure_drop(q, cur, mi, mq, mdp)
        ref = 0.0 if f(0.0) >= 0 else brentq(f, 0.0, hi, xtol=1e-6)
        assert dp == pytest.approx(ref, abs=2.0), (q, cur, k_par, g)


@pytest.mark.parametrize("damper", [
    DamperParams(),
    DamperParams(chamber_compressibility=True, parallel_valve_diameter_m=0.8e-3),
    DamperParams(seal_friction_n=50.0)],
    ids=["default", "compressible-parallel-orifice", "seal-friction"])
def test_dynamic_jacobian_matches_central_differences(class_c_road, damper):
    """`jacobian_dynamic` (analytic valve slopes, forward differences in the car states and
    the inlet pressure) against central differences of the right-hand side in every
    column, at 40 states of a class C drive with the current switched between 0.37 and
    1.53 A (off the nodes of the solenoid's force curve, where its slope jumps).

    A table node, a seat or a stop inside the difference increment makes the two differ
    legitimately there (the analytic slope is one side's), hence percentiles; a wrong
    coupling term (the inflow, the outlet pressure, the compressibility factor) misses
    at every state."""
    from ces_env.physics.layout import F_T
    from ces_env.physics.system_kernel import jacobian_dynamic, rhs_dynamic

    sysm = QuarterCarSystem(damper=damper, fidelity="dynamic")
    sysm.set_roads([class_c_road.heights_m], class_c_road.start_m, class_c_road.dx_m)
    sysm.reset(0, 0.8, 20.0)
    n = sysm.n_states
    worst = []
    for k in range(800):
        sysm.step(np.array([0.37 if (k // 50) % 2 else 1.53]))
        if k % 20 != 19:
            continue
        args, t, y = sysm._args(0), float(sysm.envf[0, F_T]), sysm.y[0].copy()
        f0, ja = np.zeros(n), np.zeros((n, n))
        rhs_dynamic(t, y, args, f0)
        jacobian_dynamic(t, y, args, f0, sysm.yscale, ja, np.zeros(n), np.zeros(n))
        ref = np.zeros((n, n))
        for c in range(n):
            dy = 1e-6 * max(abs(y[c]), sysm.yscale[c])
            fp, fm, yp, ym = np.zeros(n), np.zeros(n), y.copy(), y.copy()
            yp[c] += dy
            ym[c] -= dy
            rhs_dynamic(t, yp, args, fp)
            rhs_dynamic(t, ym, args, fm)
            ref[:, c] = (fp - fm) / (2 * dy)
        scale = np.abs(ref).max(axis=0) + 1e-300
        worst.append((np.abs(ja - ref) / scale).max())
    assert np.median(worst) < 1e-5, worst
    assert np.percentile(worst, 90) < 1e-3, worst


# ------------------------------------------------------------------------------------
# The block LU of W on the coupled system's own matrices (docs/model.md §12)
# ------------------------------------------------------------------------------------
def _w_matrices(system, periods, every):
    """Step car 0 over a class C road, 0.3/1.2 A, and collect W = I - gamma h J."""
    from ces_env.physics.integrator import GAMMA, WS_H_LU, WS_HEADER
    n = system.n_states
    ws, ys = [], []
    buf = np.zeros(system.n_envs)
    for k in range(periods):
        buf[:] = 1.2 if (k // 50) % 2 == 0 else 0.3
        system.step(buf)
        ys.append(system.y[0].copy())
        if k % every == 0 and system.work[0, WS_H_LU] > 0.0:
            jac = system.work[0, WS_HEADER:WS_HEADER + n * n].reshape(n, n)
            ws.append(np.eye(n) - GAMMA * system.work[0, WS_H_LU] * jac)
    return ws, np.array(ys)


def check_block_lu_on(ws, yscale, na, nb):
    """The block solve against numpy on the scaled W (diag(yscale)^-1 W diag(yscale),
    well conditioned), right-hand sides of the states' scales: 1e-12 relative; the zeros
    between the valve blocks are exact."""
    from ces_env.physics.integrator import _block_lu_factor, _block_lu_solve
    rng = np.random.default_rng(9)
    n = yscale.size
    d = np.diag(yscale)
    assert ws
    for w in ws:
        for k in range(na, n, nb):
            for q in range(na, n, nb):
                if k != q:
                    assert not w[k:k + nb, q:q + nb].any()
        lu, piv = w.copy(), np.zeros(n, dtype=np.int64)
        assert _block_lu_factor(lu, piv, na, nb)
        bs = rng.normal(size=n)
        x = d @ bs
        _block_lu_solve(lu, piv, na, nb, x)
        ref = np.linalg.solve(np.linalg.solve(d, w @ d), bs)
        assert np.abs(x / yscale - ref).max() <= 1e-12 * np.abs(ref).max()


def test_block_lu_on_the_dynamic_quarter_cars_w_and_its_trajectory():
    """Real W matrices of ``dynamic`` (car block 4, one valve block 8) solved by blocks as
    numpy solves them, and 0.2 s with the block LU against the dense LU: the same
    trajectory to a fraction of the tolerance (the error control's accept/reject
    decisions may differ at rounding level; the Radau reference test is
    ``test_batched_dynamic_physics_matches_a_tight_radau_solution``)."""
    road = iso8608_road("C", length_m=50.0, rng=np.random.default_rng(3), fade_in_m=2.0)
    runs = {}
    for la in ("dense", "block"):
        s = QuarterCarSystem(fidelity="dynamic", numerics=SystemNumerics(linear_algebra=la))
        s.set_roads([road.heights_m], road.start_m, road.dx_m)
        s.reset(0, 0.8, 20.0, distance_m=0.0)
        runs[la] = _w_matrices(s, 200, 20)
        if la == "block":
            check_block_lu_on(runs[la][0], s.yscale, 4, 8)
    yd, yb = runs["dense"][1], runs["block"][1]
    nrmse = np.sqrt(np.mean((yd - yb) ** 2, axis=0)) / np.ptp(yd, axis=0)
    assert nrmse[:4].max() < 1e-3 and nrmse.max() < 1e-2, nrmse


def test_linear_algebra_setting_is_checked():
    with pytest.raises(ValueError, match="linear_algebra"):
        SystemNumerics(linear_algebra="sparse")
    assert not SystemNumerics().block_lu("quarter_car", "dynamic")
    assert SystemNumerics(linear_algebra="block").block_lu("quarter_car", "map")


# ------------------------------------------------------------------------------------
# The integrators (SystemNumerics.method, docs/model.md §12) in closed loop against Radau
# ------------------------------------------------------------------------------------
def _closed_loop(system, road, periods, radau):
    """Car 0 under i = clip(0.95 + 8 v_s, 0.3, 1.6) [A] from 10 m on ``road``: the
    period-end body acceleration, deflection and damper force, stepped by the system's
    kernel or (``radau``) by solve_ivp Radau (rtol 1e-8) restarted every period on the
    system's own right-hand side, the command computed from each run's own state."""
    from scipy.integrate import solve_ivp

    from ces_env.physics.layout import F_CMD, F_T
    system.set_roads([road.heights_m], road.start_m, road.dx_m)
    system.reset(0, 0.95, 20.0, distance_m=10.0)
    cols = [COL["body_acceleration_m_s2"], COL["deflection_m"], COL["damper_force_n"]]
    rec = np.zeros((periods, 3))
    y = system.y[0].copy()

    def f(t, yy):
        system.y[0] = yy
        system.envf[0, F_T] = t
        return system.derivatives(0)

    for k in range(periods):
        cmd = float(np.clip(0.95 + 8.0 * system.y[0, 1], 0.3, 1.6))
        if radau:
            system.envf[0, F_CMD] = cmd
            sol = solve_ivp(f, (k * system.dt, (k + 1) * system.dt), y, method="Radau",
                            rtol=1e-8, atol=1e-11 * system.yscale, max_step=1e-3)
            assert sol.success
            y = sol.y[:, -1].copy()
            system.y[0] = y
            system.envf[0, F_T] = (k + 1) * system.dt
            system.derivatives(0)  # the outputs at the period end
        else:
            system.step(np.array([cmd]))
        rec[k] = system.out[0, cols]
    return rec


@pytest.mark.slow
@pytest.mark.parametrize("fidelity, bound", [("dynamic", 0.01), ("map", 0.003)])
def test_both_integrators_match_radau_in_closed_loop(fidelity, bound, class_c_road):
    """ROS2 and ROS34PW2 at the default tolerances, each in closed loop (a body-velocity
    law) on class C at 20 m/s over 0.2 s, against Radau of the same loop: the NRMSE of
    body acceleration, deflection and damper force (relative to the reference's range)
    within 1 % (``dynamic``) and 0.3 % (``map``).  Measured (largest of the three):
    ``dynamic`` 0.14 % (ROS2) and 0.53 % (ROS34PW2, which steps over a pilot opening at
    this tolerance: benchmarks/method_cost.py), ``map`` 0.09 % (ROS2) and 0.03 %
    (ROS34PW2)."""
    periods = 200
    ref = _closed_loop(QuarterCarSystem(fidelity=fidelity), class_c_road, periods, True)
    for method in ("ros2", "ros3"):
        system = QuarterCarSystem(fidelity=fidelity, numerics=SystemNumerics(method=method))
        assert system.method == method
        rec = _closed_loop(system, class_c_road, periods, False)
        nrmse = np.sqrt(np.mean((rec - ref) ** 2, axis=0)) / np.ptp(ref, axis=0)
        assert np.all(nrmse < bound), (method, nrmse)
