"""The nonlinear full car with four CES corners (docs/model.md §14.1) against references.

* ``linear`` against python-control: :func:`ces_env.physics.full_car.full_car_ss` (the
  7-DOF state space, with the fitted c(i) and the gas spring's linear rate) driven by
  ``forced_response`` with the same two-track road, the rear wheels a wheelbase behind;
* the decoupled limit (bars off, ``a = b``, ``I_y = m a b``, ``I_x = m (t/2)^2``) on the
  same road under every wheel is four :class:`QuarterCarSystem` cars of ``m_s / 4``, at
  the same fidelity, to integration tolerance;
* a road the same left and right moves no roll, at every fidelity (to rounding);
* a lateral-acceleration step settles at the static roll angle of the hand formula
  ``M_x / K_phi``, ``K_phi`` the springs (with the gas springs) and bars in series with
  the tyres, written here;
* the Jacobian assembled from the corners' equals central differences of the full
  right-hand side;
* bad input raises naming the field.

The ``map`` checks run in a few seconds once the kernel is compiled (a cold numba
cache compiles each fidelity's kernel once, tens of seconds; the full-car environment's
tests compile the same ``map`` kernel); the ``linear`` (with its check against
python-control's state space) and ``dynamic`` variants are marked ``slow``: each compiles
its own full-car kernel, which the fast suite's five-minute budget cannot hold.
"""

from __future__ import annotations

import numpy as np
import pytest

from ces_env.common.validation import ValidationError, ValidationTypeError
from ces_env.physics.full_car import FullCarParams, full_car_ss, manoeuvre_body_loads
from ces_env.physics.full_car_kernel import (
    fc_jacobian_dynamic,
    fc_jacobian_linear,
    fc_jacobian_map,
    fc_rhs_dynamic,
    fc_rhs_linear,
    fc_rhs_map,
)
from ces_env.physics.full_car_system import FullCarSystem
from ces_env.physics.layout import OUTPUT_NAMES
from ces_env.physics.system import QuarterCarSystem, SystemNumerics
from ces_env.roads import RoadProfile, iso8608_road

# Every test here steps the compiled full car, whose kernel compiles for tens of seconds
# from a cold numba cache (more than the fast suite's five-minute budget can hold on two
# cores): the module runs in `make test-slow`.
pytestmark = pytest.mark.slow

control = pytest.importorskip("control")

COL = {n: k for k, n in enumerate(OUTPUT_NAMES)}
JAC = {"dynamic": (fc_rhs_dynamic, fc_jacobian_dynamic),
       "map": (fc_rhs_map, fc_jacobian_map), "linear": (fc_rhs_linear, fc_jacobian_linear)}
SPEED = 20.0


def _decoupled_car() -> FullCarParams:
    """The decoupled limit of tests/test_full_car.py: every body mode loads each corner
    with m_s / 4."""
    m, half, t = 1600.0, 1.35, 1.5
    return FullCarParams(
        sprung_mass_kg=m, cg_to_front_axle_m=half, cg_to_rear_axle_m=half,
        track_front_m=t, track_rear_m=t, pitch_inertia_kg_m2=m * half * half,
        roll_inertia_kg_m2=m * (t / 2) ** 2, unsprung_mass_front_kg=50.0,
        unsprung_mass_rear_kg=50.0, spring_rate_front_n_per_m=20e3,
        spring_rate_rear_n_per_m=20e3, tyre_rate_n_per_m=250e3, tyre_damping_n_s_per_m=300.0,
        anti_roll_bar_front_n_m_per_rad=0.0, anti_roll_bar_rear_n_m_per_rad=0.0)


@pytest.fixture(scope="module")
def roads() -> tuple[RoadProfile, RoadProfile]:
    rng = np.random.default_rng(25)
    return tuple(iso8608_road("C", length_m=60.0, dx_m=0.01, rng=rng, fade_in_m=5.0)
                 for _ in range(2))


def _smooth_track(seed: int, length_m: float = 100.0, dx: float = 0.01) -> RoadProfile:
    """A smooth random track: eight sines of 2-12 m wavelength, 1.5 mm each."""
    rng = np.random.default_rng(seed)
    s = np.arange(0.0, length_m, dx)
    h = sum(1.5e-3 * np.sin(2 * np.pi * s / lam + ph)
            for lam, ph in zip(rng.uniform(2.0, 12.0, 8), rng.uniform(0, 2 * np.pi, 8),
                               strict=True))
    # flat over the first 3 m (both axles start on it, at rest on the datum), then faded in
    h *= np.clip((s - 3.0) / 5.0, 0.0, 1.0)
    return RoadProfile("smooth", 0.0, dx, h)


# ---------------------------------------------------------------------------------------
# the linear fidelity is the 7-DOF state space
# ---------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("coupling", ["partitioned", "monolithic"])
def test_linear_fidelity_matches_the_full_car_state_space(coupling):
    car = FullCarParams()
    fc = FullCarSystem(car=car, fidelity="linear", unilateral_tyre=False,
                       numerics=SystemNumerics(rtol=1e-7, atol=1e-7), coupling=coupling)
    left, right = _smooth_track(1), _smooth_track(2)
    fc.set_road(0, left, right)
    wb = car.wheelbase_m
    current = 0.8
    fc.reset(0, current, SPEED, distance_m=wb)  # the rear axle on the first sample
    n = 1500
    body = ("heave_m", "pitch_rad", "roll_rad")
    corner = ("deflection", "tyre_force_dynamic")
    rec_body = np.zeros((n, 3))
    rec_corner = np.zeros((n, 2, 4))
    for k in range(n):
        fc.step(np.full(4, current))
        rec_body[k] = [fc.body_output(q)[0] for q in body]
        rec_corner[k] = [fc.corner_output(f"{q}_{'m' if q == 'deflection' else 'n'}")[0]
                         for q in corner]
    t = np.arange(n + 1) * fc.dt
    s_front = wb + SPEED * t
    wheels = ((left, s_front), (right, s_front), (left, s_front - wb), (right, s_front - wb))
    u_ss = np.zeros((15, t.size))
    u_ss[0:4] = [p.height(s) for p, s in wheels]
    u_ss[4:8] = [SPEED * p.slope(s) for p, s in wheels]
    c = float(np.interp(current, fc.reduced.currents_a, fc.reduced.damping_n_s_per_m))
    sys_ss = full_car_ss(car, c, fc.damper.gas_stiffness_n_per_m)
    y = control.forced_response(sys_ss, t, u_ss).outputs[:, 1:]  # at the periods' ends
    names = list(sys_ss.output_labels)
    checks = [(rec_body[:, i], y[names.index(q)]) for i, q in enumerate(body)]
    for k, c_name in enumerate(("FL", "FR", "RL", "RR")):
        checks.append((rec_corner[:, 0, k], y[names.index(f"deflection_{c_name}_m")]))
        checks.append((rec_corner[:, 1, k],
                       y[names.index(f"tyre_force_dynamic_{c_name}_n")]))
    for got, want in checks:
        nrmse = np.sqrt(np.mean((got - want) ** 2)) / np.sqrt(np.mean(want ** 2))
        assert nrmse < 0.01, nrmse
    assert np.sqrt(np.mean(rec_body[:, 2] ** 2)) > 1e-4  # the two tracks did roll it


# ---------------------------------------------------------------------------------------
# the partitioned scheme against the monolithic integration (docs/model.md §14.2)
# ---------------------------------------------------------------------------------------
def _drive_out_of_phase(coupling: str, numerics: SystemNumerics | None, roads, n: int):
    """Body accelerations and corner damper forces and deflections over n periods of
    class C at 20 m/s, each corner's current switched 0.3 <-> 1.2 A on its own schedule
    (the corners out of phase, so the coupling between them carries load)."""
    fc = FullCarSystem(fidelity="map", numerics=numerics, coupling=coupling)
    fc.set_road(0, *roads)
    fc.reset(0, 0.8, SPEED, distance_m=fc.car.wheelbase_m)
    periods = np.array([70, 50, 90, 30])
    rec = np.zeros((n, 3 + 8))
    for k in range(n):
        fc.step(np.where((k // periods) % 2 == 0, 1.2, 0.3))
        rec[k, :3] = [fc.body_output(q)[0] for q in
                      ("heave_acceleration_m_s2", "pitch_acceleration_rad_s2",
                       "roll_acceleration_rad_s2")]
        rec[k, 3:7] = fc.corner_output("damper_force_n")[0]
        rec[k, 7:] = fc.corner_output("deflection_m")[0]
    return rec


def test_partitioned_coupling_error_is_below_the_integration_tolerance(roads):
    """The coupling the partitioned scheme holds explicit over a period costs less than
    the integration tolerance: at a tight tolerance (corners' own error negligible) it
    stays within 1e-3 NRMSE of the tight monolithic integration on every signal, and at
    the default tolerance within 1 % (the monolithic integration's own error there is
    about 0.2 %, benchmarks/full_car_coupling.py), with ROS2 and with ROS34PW2 corners."""
    tight = SystemNumerics(rtol=1e-6, atol=1e-6, physics_substep_s=1e-4)
    n = 1200
    ref = _drive_out_of_phase("monolithic", tight, roads, n)
    scale = np.sqrt(np.mean(ref[100:] ** 2, axis=0))
    ros3 = SystemNumerics(method="ros3")  # the corners by ROS34PW2 (more accurate)
    for numerics, bound in ((tight, 1e-3), (None, 1e-2), (ros3, 1e-2)):
        got = _drive_out_of_phase("partitioned", numerics, roads, n)
        nrmse = np.sqrt(np.mean((got[100:] - ref[100:]) ** 2, axis=0)) / scale
        assert nrmse.max() < bound, (bound, nrmse)
    assert scale[2] > 0.05  # the out-of-phase corners did roll the body [rad/s^2]


# ---------------------------------------------------------------------------------------
# the decoupled limit is four quarter cars
# ---------------------------------------------------------------------------------------
def _drive_decoupled(fidelity: str, road: RoadProfile, n: int, numerics: SystemNumerics,
                     coupling: str = "partitioned"):
    car = _decoupled_car()
    fc = FullCarSystem(car=car, fidelity=fidelity, numerics=numerics, coupling=coupling)
    fc.set_corner_roads(0, [road] * 4, (0.0, 0.0, 0.0, 0.0))
    qc = QuarterCarSystem(car=car.corner_quarter_car("FL"), fidelity=fidelity,
                          numerics=numerics)
    qc.set_roads([road.heights_m], road.start_m, road.dx_m)
    fc.reset(0, 0.8, SPEED, distance_m=1.0)
    qc.reset(0, 0.8, SPEED, distance_m=1.0)
    got = np.zeros((n, 4, 3))
    want = np.zeros((n, 3))
    names = ("deflection_m", "damper_force_n", "body_acceleration_m_s2")
    for k in range(n):
        cur = 0.3 if (k // 100) % 2 else 1.2
        fc.step(np.full(4, cur))
        qc.step(np.array([cur]))
        got[k] = np.column_stack([fc.corner_output(q)[0] for q in names])
        want[k] = [qc.out[0, COL[q]] for q in names]
    return fc, got, want


#: Largest pitch or roll [rad, rad/s] a road common to all wheels (or the same left and
#: right) may move: monolithic, the corners compute alike to the last bit; partitioned,
#: each corner's own step-size control may choose differently once a rounding-level
#: difference (the static solve's) separates them, so they agree to the integration
#: tolerance only (about 1e-12 rad of roll measured against 1e-2 rad of body motion).
SYMMETRY_BOUND = {"monolithic": 1e-12, "partitioned": 1e-7}


@pytest.mark.parametrize("coupling", ["partitioned", "monolithic"])
@pytest.mark.parametrize("fidelity", ["map", pytest.param("linear", marks=pytest.mark.slow)])
def test_decoupled_limit_is_four_quarter_cars(fidelity, coupling, roads):
    fc, got, want = _drive_decoupled(fidelity, roads[0], 1000,
                                     SystemNumerics(rtol=1e-6, atol=1e-6), coupling)
    for k in range(4):
        for i in range(3):
            scale = np.sqrt(np.mean(want[:, i] ** 2))
            assert np.max(np.abs(got[:, k, i] - want[:, i])) < 1e-3 * scale, (k, i)
    # no pitch or roll on a common road
    assert np.max(np.abs(fc.y[0, 2:6])) < SYMMETRY_BOUND[coupling]


@pytest.mark.slow
def test_decoupled_limit_is_four_quarter_cars_dynamic(roads):
    fc, got, want = _drive_decoupled("dynamic", roads[0], 400,
                                     SystemNumerics(rtol=1e-5, atol=1e-5))
    for k in range(4):
        for i in range(3):
            scale = np.sqrt(np.mean(want[:, i] ** 2))
            assert np.max(np.abs(got[:, k, i] - want[:, i])) < 1e-2 * scale, (k, i)


# ---------------------------------------------------------------------------------------
# symmetry, statics, the Jacobian
# ---------------------------------------------------------------------------------------
def _symmetric_roll(fidelity: str, road: RoadProfile, n: int,
                    coupling: str = "partitioned") -> tuple[float, float, float]:
    """Largest |roll| [rad] and |roll rate| [rad/s] on a road the same left and right,
    and the largest |pitch rate| [rad/s] it caused."""
    fc = FullCarSystem(fidelity=fidelity, coupling=coupling)
    fc.set_road(0, road, road)
    fc.reset(0, 0.8, SPEED, distance_m=fc.car.wheelbase_m)
    roll = rate = pitch = 0.0
    for k in range(n):
        fc.step(np.full(4, 0.3 if (k // 100) % 2 else 1.2))
        roll = max(roll, abs(fc.body_output("roll_rad")[0]))
        rate = max(rate, abs(fc.body_output("roll_rate_rad_s")[0]))
        pitch = max(pitch, abs(fc.body_output("pitch_rate_rad_s")[0]))
    assert pitch > 1e-3  # the road did move the car
    return roll, rate, pitch


@pytest.mark.parametrize("coupling", ["partitioned", "monolithic"])
@pytest.mark.parametrize("fidelity", ["map", pytest.param("linear", marks=pytest.mark.slow)])
def test_a_symmetric_road_moves_no_roll(fidelity, coupling, roads):
    """The left and right corners compute alike: no roll, to rounding (monolithic) or to
    the integration tolerance (partitioned, :data:`SYMMETRY_BOUND`)."""
    roll, rate, _ = _symmetric_roll(fidelity, roads[0], 1000, coupling)
    assert roll < SYMMETRY_BOUND[coupling] and rate < SYMMETRY_BOUND[coupling]


@pytest.mark.slow
@pytest.mark.parametrize("coupling", ["partitioned", "monolithic"])
def test_a_symmetric_road_moves_no_roll_dynamic(coupling, roads):
    """With the stiff valves a rounding difference between the left and right valves
    grows.  Monolithic (one step size for all corners): about 1e-9 rad of roll at most
    against 0.1 rad/s of pitch rate over 0.6 s.  Partitioned, each valve's own step-size
    control then chooses its own substeps, and the left and right discretisation errors
    differ by up to the tolerance: about 7e-6 rad of roll, a roll rate 1e-3 of the pitch
    rate, below the integration tolerance (rtol 3e-3)."""
    roll, rate, pitch = _symmetric_roll("dynamic", roads[0], 600, coupling)
    if coupling == "monolithic":
        assert roll < 1e-6 and rate < 1e-4 * pitch
    else:
        assert roll < 1e-4 and rate < 3e-3 * pitch


@pytest.mark.parametrize("fidelity", ["map", pytest.param("linear", marks=pytest.mark.slow)])
def test_lateral_acceleration_step_settles_at_the_static_roll_angle(fidelity):
    car = FullCarParams()
    fc = FullCarSystem(car=car, fidelity=fidelity)
    flat = RoadProfile("flat", 0.0, 1.0, np.zeros(200))
    fc.set_road(0, flat, flat)
    fc.reset(0, 0.8, SPEED, distance_m=car.wheelbase_m)
    a_y = 3.0  # a left turn [m/s^2]
    fc.step(np.full(4, 0.8), lateral_acceleration_m_s2=a_y)
    for _ in range(3999):
        fc.step(None)
    # the hand formula (docs/model.md §14): per axle the springs with the gas springs and
    # the bar, in series with the tyres
    k_gas = fc.damper.gas_stiffness_n_per_m
    k_phi = 0.0
    for k, t, bar in ((car.spring_rate_front_n_per_m, car.track_front_m,
                       car.anti_roll_bar_front_n_m_per_rad),
                      (car.spring_rate_rear_n_per_m, car.track_rear_m,
                       car.anti_roll_bar_rear_n_m_per_rad)):
        susp = (k + k_gas) * t * t / 2 + bar
        tyre = car.tyre_rate_n_per_m * t * t / 2
        k_phi += susp * tyre / (susp + tyre)
    m_x = car.sprung_mass_kg * a_y * (car.cg_height_m - car.roll_axis_height_m)
    assert fc.body_output("roll_moment_n_m")[0] == pytest.approx(
        float(manoeuvre_body_loads(car, a_y)[2]), rel=1e-12)
    assert fc.body_output("roll_rad")[0] == pytest.approx(m_x / k_phi, rel=0.01)
    assert fc.body_output("roll_rad")[0] > 0  # right side down
    assert abs(fc.body_output("roll_rate_rad_s")[0]) < 1e-3 * m_x / k_phi


def _jacobian_error(fidelity: str, road: RoadProfile) -> float:
    fc = FullCarSystem(fidelity=fidelity)
    fc.set_road(0, road, road.__class__("r", road.start_m, road.dx_m, road.heights_m[::-1]))
    fc.reset(0, 0.85, SPEED, distance_m=10.0)
    for _ in range(40):  # currents between the map's nodes (its kinks)
        fc.step(np.array([1.25, 0.35, 0.85, 1.05]))
    rhs, jac_fn = JAC[fidelity]
    args = fc._args(0)
    y = fc.y[0].copy()
    t = float(fc.t[0])
    n = y.size
    f0 = np.zeros(n)
    rhs(t, y, args, f0)
    jac = np.zeros((n, n))
    jac_fn(t, y, args, f0, fc.yscale, jac, np.zeros(n), np.zeros(n))
    fd = np.zeros((n, n))
    fp, fm = np.zeros(n), np.zeros(n)
    for c in range(n):
        h = 1e-6 * max(abs(y[c]), fc.yscale[c])
        yp, ym = y.copy(), y.copy()
        yp[c] += h
        ym[c] -= h
        rhs(t, yp, args, fp)
        rhs(t, ym, args, fm)
        fd[:, c] = (fp - fm) / (2 * h)
    # each entry against its row's scale (forward against central differences)
    scale = np.maximum(np.max(np.abs(fd), axis=1, keepdims=True), 1e-300)
    return float(np.max(np.abs(jac - fd) / scale))


@pytest.mark.parametrize("fidelity", ["map", pytest.param("linear", marks=pytest.mark.slow)])
def test_jacobian_from_the_corners_matches_central_differences(fidelity, roads):
    assert _jacobian_error(fidelity, roads[0]) < 1e-4


@pytest.mark.slow
def test_jacobian_from_the_corners_matches_central_differences_dynamic(roads):
    assert _jacobian_error("dynamic", roads[0]) < 1e-3


def test_bad_input_names_the_field(roads):
    fc = FullCarSystem(fidelity="map")
    with pytest.raises(ValidationTypeError, match="car"):
        FullCarSystem(car="sedan", fidelity="map")
    with pytest.raises(ValidationError, match="coupling.*'partitioned', 'monolithic'"):
        FullCarSystem(fidelity="map", coupling="staggered")
    with pytest.raises(ValidationError, match="numerics.method"):
        FullCarSystem(fidelity="map", numerics=SystemNumerics(method="ros3"),
                      coupling="monolithic")
    with pytest.raises(ValidationError, match="profiles"):
        fc.set_corner_roads(0, roads)
    with pytest.raises(ValidationTypeError, match=r"profiles\[1\]"):
        fc.set_corner_roads(0, (roads[0], "x", roads[0], roads[0]))
    with pytest.raises(ValidationError, match=r"delays_m\[2\]"):
        fc.set_corner_roads(0, (roads[0],) * 4, (0.0, 0.0, -1.0, 0.0))
    with pytest.raises(ValidationError, match="lateral_acceleration_m_s2"):
        fc.step(None, lateral_acceleration_m_s2=np.nan)
    with pytest.raises(ValueError, match="name"):
        fc.body_output("yaw_rad")


def test_commands_broadcast_and_a_pickled_system_steps_alike(roads):
    import pickle

    fc = FullCarSystem(fidelity="map", n_envs=2)
    for j in range(2):
        fc.set_road(j, *roads)
        fc.reset(j, 0.8, SPEED, distance_m=fc.car.wheelbase_m)
    fc.step(np.array([0.3, 0.6, 0.9, 1.2]))
    assert np.array_equal(fc.commands, np.tile([0.3, 0.6, 0.9, 1.2], (2, 1)))
    twin = pickle.loads(pickle.dumps(fc))
    for _ in range(20):
        fc.step(1.0)
        twin.step(1.0)
    assert np.array_equal(twin.commands, np.ones((2, 4)))
    assert np.array_equal(fc.y, twin.y)
    assert np.array_equal(fc.y[0], fc.y[1])  # the batch's cars are integrated alone


@pytest.mark.slow
def test_block_lu_on_the_full_cars_w_and_its_trajectory():
    """``dynamic`` full car (46 states: car block 14, four valve blocks of 8; the block LU
    is its default, docs/model.md §12): its W matrices solved by blocks as numpy solves
    the scaled W (1e-12 relative), the zeros between the valve blocks exact, and 0.3 s
    with the block LU against the dense LU within a fraction of the tolerance."""
    from ces_env.physics.integrator import (
        GAMMA,
        WS_BLOCK_LEAD,
        WS_H_LU,
        WS_HEADER,
        _block_lu_factor,
        _block_lu_solve,
    )
    rng = np.random.default_rng(25)
    left = iso8608_road("C", length_m=50.0, rng=rng, fade_in_m=2.0)
    right = iso8608_road("C", length_m=50.0, rng=rng, fade_in_m=2.0)
    # the default linear algebra of the monolithic integration (the partitioned one's
    # corners use the quarter car's workspaces, dense)
    assert FullCarSystem(coupling="monolithic").work[0, WS_BLOCK_LEAD] == 14
    assert FullCarSystem().work is None
    runs = {}
    for la in ("dense", "block"):
        f = FullCarSystem(fidelity="dynamic", numerics=SystemNumerics(linear_algebra=la),
                          coupling="monolithic")
        f.set_road(0, left, right)
        f.reset(0, 0.8, 20.0, distance_m=f.car.wheelbase_m)
        n = f.n_states
        ys, ws = [], []
        for k in range(300):
            f.step(np.full(4, 1.2 if (k // 50) % 2 == 0 else 0.3))
            ys.append(f.y[0].copy())
            if k % 30 == 0 and f.work[0, WS_H_LU] > 0.0:
                jac = f.work[0, WS_HEADER:WS_HEADER + n * n].reshape(n, n)
                ws.append(np.eye(n) - GAMMA * f.work[0, WS_H_LU] * jac)
        runs[la] = np.array(ys)
    d = np.diag(f.yscale)
    assert ws
    for w in ws:
        for k in range(14, n, 8):
            for q in range(14, n, 8):
                if k != q:
                    assert not w[k:k + 8, q:q + 8].any()
        lu, piv = w.copy(), np.zeros(n, dtype=np.int64)
        assert _block_lu_factor(lu, piv, 14, 8)
        bs = rng.normal(size=n)
        x = d @ bs
        _block_lu_solve(lu, piv, 14, 8, x)
        ref = np.linalg.solve(np.linalg.solve(d, w @ d), bs)
        assert np.abs(x / f.yscale - ref).max() <= 1e-12 * np.abs(ref).max()
    yd, yb = runs["dense"], runs["block"]
    nrmse = np.sqrt(np.mean((yd - yb) ** 2, axis=0)) / np.ptp(yd, axis=0)
    assert nrmse[:14].max() < 2e-3 and nrmse.max() < 3e-2, nrmse
