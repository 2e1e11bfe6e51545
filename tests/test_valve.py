"""The CES valve model: conservation, ordering, timing, ranges, reference, bad input."""

import numpy as np
import pytest
from scipy.optimize import root

from ces_env.physics.reduction import step_response
from ces_env.physics.valve import (
    AUX_NAMES,
    LPM,
    STATE_NAMES,
    MainStage,
    Oil,
    PilotStage,
    ValveModel,
    ValveParams,
)

Q_IDX = {n: AUX_NAMES.index(n) for n in AUX_NAMES}


def nrmse(a, ref):
    return float(np.sqrt(np.mean((a - ref) ** 2)) / (ref.max() - ref.min()))


@pytest.mark.parametrize("current, q_lpm", [(0.3, 5.0), (1.0, 20.0), (1.6, 40.0)])
def test_steady_state_conserves_mass(valve, current, q_lpm):
    run = valve.simulate(np.full(400, current), q_lpm * LPM)
    aux = run.aux[-1]
    q_in = q_lpm * LPM
    # each volume: inflow equals outflow at steady state (no volume change)
    assert aux[Q_IDX["q_inner_m3_s"]] == pytest.approx(aux[Q_IDX["q_outer_m3_s"]], rel=2e-3)
    assert aux[Q_IDX["q_feed_m3_s"]] == pytest.approx(aux[Q_IDX["q_pilot_m3_s"]], rel=2e-3)
    assert aux[Q_IDX["q_out_m3_s"]] == pytest.approx(q_in, rel=2e-3)
    assert abs(run.state("v_m")[-1]) < 1e-4 and abs(run.state("v_p")[-1]) < 1e-4


def test_pq_curves_ordered_by_current_and_rising_with_flow(default_map):
    m = default_map
    dp = m.dp_pa
    q_lpm = m.q_m3_s / LPM
    main_open = q_lpm >= 5.0
    # more current, more pressure, at every flow once the main stage has cracked
    assert np.all(np.diff(dp[:, main_open], axis=0) > 0.0)
    # each curve rises with flow from 0.5 to 40 L/min (issue 9 §1, the paper's smooth
    # characteristic): the balanced main poppet has no cracking hump (before the
    # calibration 1.6 A gave 49 bar at 3 L/min and 43 bar at 4 L/min)
    span = (q_lpm >= 0.5) & (q_lpm <= 40.0)
    assert np.all(np.diff(dp[:, span], axis=1) > 0.0), dp[:, span] / 1e5


def test_pq_ordered_in_the_low_flow_cracking_region(default_map):
    """Ordered by current from 1 L/min on, where the main stage cracks.

    This was a strict xfail before the first soft-end calibration: at 1.6 A and 3 L/min
    the valve fell into a pilot-main limit cycle (about 58 bar peak to peak) and the map
    recorded a low pressure (see the disturbance test below for the current defaults).
    """
    q_lpm = default_map.q_m3_s / LPM
    low = (q_lpm >= 1.0) & (q_lpm < 5.0)
    assert np.all(np.diff(default_map.dp_pa[:, low], axis=0) > 0.0)


@pytest.mark.parametrize("current", [1.3, 1.6])
def test_no_limit_cycle_after_flow_disturbances_in_the_cracking_region(valve, current):
    """At high current and 1.5-5 L/min the valve settles after a flow step and a pulse.

    Each point starts from rest, then the flow steps up by 1 L/min for 30 ms and back
    (3 -> 4 -> 3 L/min at 3 L/min), then a 5 L/min pulse of 3 ms; the pressure over the
    last 30 ms must be steady (under 0.2 bar peak to peak).  The former defaults cycled
    by 20-60 bar here (1.6 A, 2-3 L/min).
    """
    dt = 1e-4
    for q in np.arange(1.5, 5.01, 0.25):
        run = valve.simulate(np.full(1500, current), q * LPM, 1e5, dt)
        y = run.states[-1].copy()
        for dq, n in ((1.0, 300), (5.0, 30)):
            flow = np.concatenate((np.full(n, (q + dq) * LPM), np.full(1500, q * LPM)))
            run = valve.simulate(np.full(flow.size, current), flow, 1e5, dt, y0=y)
            y = run.states[-1].copy()
            tail = run.pressure_drop_pa[-300:] / 1e5
            assert np.ptp(tail) < 0.2, (current, q, dq, np.ptp(tail))


def test_default_valve_lands_in_ces_ranges(default_map):
    """docs/model.md §2.6 and §3: the soft end is soft, the hard end 40-100 bar.

    The softest setting must damp below the car's comfort optimum (docs/model.md §2.6: about
    200-400 N at 0.5 m/s, i.e. 3-6 bar at the 21 L/min of a 36/20 mm damper's annulus)
    and have a low-speed bleed (no cracking floor: well under 2 bar at 2 L/min); the
    hardest reaches 40-100 bar at full flow; the control range spans at least 10x at
    10 L/min (1:20 in force at low speed, Tenneco CES literature).
    """
    m = default_map
    dp_bar = m.pressure_drop
    assert dp_bar(2 * LPM, 0.3) / 1e5 < 2.0  # softest, low flow: the bleed region
    assert 2.0 <= dp_bar(21 * LPM, 0.3) / 1e5 <= 6.0  # softest at 0.5 m/s rebound
    assert 40.0 <= dp_bar(40 * LPM, 1.6) / 1e5 <= 100.0  # hardest, full flow
    assert dp_bar(10 * LPM, 1.6) / dp_bar(10 * LPM, 0.3) > 10.0  # a useful control range


@pytest.mark.parametrize("i_from, i_to", [(0.3, 1.6), (1.6, 0.3), (0.6, 1.2)])
def test_current_step_moves_pressure_63_percent_within_10_ms(i_from, i_to):
    s = step_response(i_from_a=i_from, i_to_a=i_to, q_lpm=10.0)
    assert 0.0 < s.t63_s <= 10e-3
    # the 2 ms coil lag alone makes it take at least a millisecond or so
    assert s.t63_s > 0.5e-3


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ros2", "ros3"])
def test_fast_path_matches_radau_reference_on_current_step(valve, method):
    """Either integrator (docs/model.md §12) at the default tolerance: measured 0.30 %
    (ROS2) and 0.08 % (ROS34PW2) against Radau rtol 1e-10 (benchmarks/valve_step_cost.py)."""
    n = 40
    i_cmd = np.where(np.arange(n) < 10, 0.3, 1.6)
    y0 = valve.simulate(np.full(200, 0.3), 10 * LPM).states[-1]
    fast = valve.simulate(i_cmd, 10 * LPM, y0=y0, method=method)
    ref = valve.simulate_reference(i_cmd, 10 * LPM, y0=y0)
    assert nrmse(fast.state("p_in"), ref.state("p_in")) < 0.01
    assert nrmse(fast.state("x_m"), ref.state("x_m")) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ros2", "ros3"])
def test_fast_path_matches_radau_reference_on_flow_bench_ramp(valve, method):
    n = 60
    q = np.linspace(0.0, 30.0, n) * LPM  # a saw-tooth ramp of the flow bench, 0-30 L/min
    i_cmd = np.full(n, 1.0)
    y0 = valve.initial_state(1.0)
    fast = valve.simulate(i_cmd, q, y0=y0, method=method)
    ref = valve.simulate_reference(i_cmd, q, y0=y0)
    assert not ref.cavitation
    assert nrmse(fast.state("p_in"), ref.state("p_in")) < 0.01
    assert nrmse(fast.state("x_m"), ref.state("x_m")) < 0.01


def _equilibrium_eigenvalues(model, current, q):
    sc = model.yscale
    y0 = model.simulate(np.full(150, current), q).states[-50:].mean(axis=0)
    w = 1.0 / np.array([1e3, sc[1] * 1e3, 1e3, sc[3] * 1e3, 1e3, 1e9, 1e9, 1e9])
    sol = root(lambda z: model.derivatives(z * sc, current, q, 1e5)[0] * w, y0 / sc,
               method="hybr", tol=1e-12)
    y = sol.x * sc
    f0 = model.derivatives(y, current, q, 1e5)[0]
    jac = np.zeros((8, 8))
    for j in range(8):
        d = 1e-6 * max(abs(y[j]), sc[j])
        yy = y.copy()
        yy[j] += d
        jac[:, j] = (model.derivatives(yy, current, q, 1e5)[0] - f0) / d
    ev = np.linalg.eigvals(jac)
    return ev[np.abs(ev) > 1.0]  # a closed main stage leaves the toroid an integrator


@pytest.mark.slow
@pytest.mark.parametrize("current", [0.3, 0.6, 1.0, 1.3, 1.6])
def test_valve_is_linearly_stable_over_the_envelope(valve, current):
    for q_lpm in (1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 40.0):
        ev = _equilibrium_eigenvalues(valve, current, q_lpm * LPM)
        assert ev.real.max() < 0.0, (current, q_lpm, ev[np.argmax(ev.real)])


def test_variants_differ_where_the_paper_says(valve):
    """Standard vs coupled: the pilot's laminar small-stroke region (paper §3.2, §5.1)."""
    coupled, _ = ValveParams().tables()
    standard, _ = ValveParams(variant="standard").tables()
    x_small, x_big, dp = 5e-6, 3e-4, 2e6

    def q(tab, x):
        q_ref = np.interp(x, tab.x_m, tab.columns["q_ref_m3_s"])
        return q_ref * (dp / 1e6) ** np.interp(x, tab.x_m, tab.columns["n"])

    # a constant turbulent Cq overstates the flow through a thin laminar gap many times
    assert q(standard, x_small) > 5.0 * q(coupled, x_small)
    # while at full stroke the two flow laws come within about 20 %
    assert q(standard, x_big) == pytest.approx(q(coupled, x_big), rel=0.2)
    # and the pilot bench pressures differ
    from ces_env.tools.flow_bench import sawtooth_bench

    a = sawtooth_bench(ValveParams(), pilot_only=True, q_max_lpm=3.0, ramp_s=0.2)
    b = sawtooth_bench(ValveParams(variant="standard"), pilot_only=True, q_max_lpm=3.0,
                       ramp_s=0.2)
    assert np.max(np.abs(a.dp_bar - b.dp_bar)) > 1.0


def test_cavitation_is_clamped_and_flagged(valve):
    # 40 L/min stopped dead with the main stage wide open: a stiff, lightly damped main
    # poppet slams shut and pulls the pilot chamber and toroid towards vacuum (the
    # default poppet, on its 25 N/mm spring and 400 N s/m, closes too gently for that)
    fast_closing = ValveModel(ValveParams().replace(
        main={"spring_rate_n_per_m": 2.0e5, "viscous_damping_n_s_per_m": 50.0}))
    q = np.r_[np.full(100, 40 * LPM), np.zeros(100)]
    run = fast_closing.simulate(np.full(200, 0.3), q)
    psat = Oil().saturation_pressure_pa
    assert run.cavitation
    assert run.states[:, 5:].min() >= psat


def test_friction_switch_widens_the_hysteresis_loop(valve):
    up = np.linspace(2, 30, 300) * LPM
    q = np.r_[up, up[::-1]]
    gaps = {}
    for friction in (True, False):
        m = valve if friction else ValveModel(ValveParams(friction=False))
        dp = m.simulate(np.full(q.size, 1.0), q).pressure_drop_pa
        gaps[friction] = dp[150] - dp[-151]  # same flow (about 16 L/min) up and down
    # Coulomb friction opposes the motion: higher pressure on the rising flow
    assert gaps[True] - gaps[False] > 1.0e3


# --------------------------------------------------------------------------- bad input
def test_current_outside_range_raises(valve):
    msg = r"i_cmd_a = 1.7 A is outside the allowed range \[0.3, 1.6\]"
    with pytest.raises(ValueError, match=msg):
        valve.simulate(np.full(3, 1.7), 1e-4)
    with pytest.raises(ValueError, match="NaN"):
        valve.simulate(np.array([1.0, np.nan]), 1e-4)
    with pytest.raises(ValueError, match="q_in_m3_s contains NaN"):
        valve.simulate(np.full(2, 1.0), np.array([1e-4, np.inf]))
    with pytest.raises(ValueError, match="p_out_pa must be positive"):
        valve.simulate(np.full(2, 1.0), 1e-4, p_out_pa=0.0)


@pytest.mark.parametrize(
    "factory, match",
    [
        (lambda: PilotStage(moving_mass_kg=-1.0), r"PilotStage.moving_mass_kg = -1.0 is outside"),
        (lambda: MainStage(outer_seat_diameter_m=9e-3), "must exceed inner_seat_diameter_m"),
        (lambda: Oil(density_kg_m3=float("nan")), "Oil.density_kg_m3 = nan"),
        (lambda: ValveParams(variant="cfd"), "variant = 'cfd' is not one of"),
        (lambda: ValveParams().replace(pilot={"seat_radius": 1e-3}), "no field 'seat_radius'"),
        (lambda: ValveParams().replace(numerics={"jacobian_max_age": 0}), "jacobian_max_age"),
    ],
)
def test_bad_parameters_raise_naming_the_field(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_state_layout_documented():
    assert len(STATE_NAMES) == 8 and STATE_NAMES[5] == "p_in"


@pytest.mark.parametrize("pilot_only, variant", [(False, "coupled"), (False, "standard"),
                                                 (True, "coupled")])
def test_analytic_jacobian_matches_central_differences(pilot_only, variant):
    from ces_env.physics.valve.kernel import valve_core_jacobian

    model = ValveModel(ValveParams(variant=variant), pilot_only=pilot_only)
    q_max = 3.0 if pilot_only else 30.0
    i_cmd = np.r_[np.full(30, 0.35), np.full(30, 1.55), np.full(30, 0.85)]
    q = np.r_[np.linspace(0.0, q_max, 60), np.full(30, q_max / 6)] * LPM
    run = model.simulate(i_cmd, q)
    sc = model.yscale
    for k in range(2, 90, 4):
        y, u = run.states[k], (i_cmd[k], q[k], 1e5)
        jac = np.zeros((8, 8))
        valve_core_jacobian(y, 0, *u, *model.arrays, jac)
        num = np.zeros((8, 8))
        for j in range(8):
            d = 1e-6 * max(abs(y[j]), sc[j])
            a, b = y.copy(), y.copy()
            a[j] += d
            b[j] -= d
            num[:, j] = (model.derivatives(a, *u)[0] - model.derivatives(b, *u)[0]) / (2 * d)
        scaled = np.outer(1 / sc, sc)  # compare in units of each state's typical size
        err = np.abs((jac - num) * scaled) / (np.abs(num * scaled).max(axis=1)[:, None] + 1e-30)
        assert err.max() < 1e-4, (k, np.unravel_index(np.argmax(err), err.shape))


@pytest.mark.slow
def test_natural_poppet_velocity_scale_keeps_the_radau_accuracy_in_fewer_substeps(valve):
    """``Numerics.poppet_velocity_scale_m_s=None`` (each poppet's stroke times its natural
    angular frequency) with rtol 2e-3: the current step within the 1 % NRMSE of the Radau
    reference that the default must meet, in fewer accepted substeps than the default."""
    from dataclasses import replace

    p = valve.params
    natural = ValveModel(replace(p, numerics=replace(p.numerics, poppet_velocity_scale_m_s=None,
                                                     rtol=2e-3, atol=2e-3)))
    ys = natural.yscale
    assert ys[2] > 5 * valve.yscale[2] and ys[4] > 5 * valve.yscale[4]  # 0.69 and 2.0 m/s
    n = 40
    i_cmd = np.where(np.arange(n) < 10, 0.3, 1.6)
    y0 = valve.simulate(np.full(200, 0.3), 10 * LPM).states[-1]
    ref = valve.simulate_reference(i_cmd, 10 * LPM, y0=y0)
    fast = natural.simulate(i_cmd, 10 * LPM, y0=y0)
    assert nrmse(fast.state("p_in"), ref.state("p_in")) < 0.01
    assert nrmse(fast.state("x_m"), ref.state("x_m")) < 0.01
    assert fast.substeps < valve.simulate(i_cmd, 10 * LPM, y0=y0).substeps
