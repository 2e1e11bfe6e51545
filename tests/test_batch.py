"""The batch behind every environment: single = batched = SB3 adapter, per-car parameters.

The compiled shell (sensors, Wk filter, reward, episode end) is checked against a Python
reference written here from the env docstring's formulas, the batched physics against a
tight ``scipy.integrate.solve_ivp`` Radau solution of the same right-hand side.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ces_env import ENV_ID
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv
from ces_env.metrics import weight_signal
from ces_env.physics.integrator import set_block_lu
from ces_env.physics.layout import F_CMD, F_T, I_SKIP
from ces_env.physics.system_kernel import N_CAR


def make(**kw):
    kw.setdefault("fidelity", "map")
    kw.setdefault("episode_duration_s", 0.2)
    return gym.make(ENV_ID, **kw).unwrapped


# the two parallel (prange) variants compile the threaded kernels, 25-50 s from a cold
# cache on two cores: they run in `make test-slow`
@pytest.mark.parametrize("fidelity,parallel", [
    ("map", False), pytest.param("map", True, marks=pytest.mark.slow),
    pytest.param("dynamic", True, marks=pytest.mark.slow)])
def test_vector_env_equals_single_envs(fidelity, parallel):
    """N single envs seeded s + j and the batch seeded s: identical, autoreset included."""
    n = 3
    kw = dict(fidelity=fidelity, episode_duration_s=0.03,
              randomize={"car.sprung_mass_kg": ("uniform", 350.0, 450.0)})
    vec = SemiActiveQuarterCarVectorEnv(n, parallel=parallel, **kw)
    singles = [make(**kw) for _ in range(n)]
    obs, _ = vec.reset(seed=11)
    ref = [s.reset(seed=11 + j)[0] for j, s in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    rng = np.random.default_rng(0)
    for k in range(65):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        obs, rew, term, trunc, info = vec.step(a)
        for j, s in enumerate(singles):
            if k in (30, 61):  # the step after truncation autoresets (NEXT_STEP mode)
                o, _ = s.reset()
                r = 0.0
            else:
                o, r, te, tr, i = s.step(a[j])
                assert (te, tr) == (term[j], trunc[j])
                assert i["tyre_load_n"] == info["tyre_load_n"][j]
                assert i["rewards"]["comfort"] == info["reward_comfort"][j]
            np.testing.assert_array_equal(obs[j], o)
            assert rew[j] == r
    masses = [vec.batch.car_params[j][0].sprung_mass_kg for j in range(n)]
    assert len(set(masses)) == n and all(350 <= m <= 450 for m in masses)
    assert masses == [s.batch.car_params[0][0].sprung_mass_kg for s in singles]


@pytest.mark.parametrize("kw", [
    dict(fidelity="map", episode_duration_s=0.3,  # 300 steps: a noise refill (256 rows)
         sensors={"noise_std": {"body_acceleration": 0.3}, "preview_distances_m": (1.0,),
                  "preview_noise_std_m": 0.002}),
    dict(fidelity="linear", action_mode="amperes", integrator="ros3",
         episode_duration_s=0.05, info_mode="minimal"),
    dict(fidelity="map", damper_temperature_c=60.0, episode_duration_s=0.05),
])
def test_fused_single_step_is_the_unfused_step(kw):
    """``env.step`` (action, physics and shell in one compiled call, ces_env.env.fused)
    gives, bit for bit, what the action mapping, the physics and the shell called one
    after the other give, across episode ends, noise refills and out-of-box actions."""
    fused, ref = make(**kw), make(**kw)
    assert fused.batch._bind_fused() is not None  # these configurations do fuse
    fused.reset(seed=5)
    ref.reset(seed=5)
    rng = np.random.default_rng(2)
    lo, hi = fused.current_range_a
    box = (-1.3, 1.3) if fused.config.action_mode == "normalised" else (lo - 0.2, hi + 0.2)
    ends = 0
    for k in range(330):
        a = np.array([rng.uniform(*box)], np.float32)
        o1, r1, te1, tr1, i1 = fused.step(a)
        ref.batch.set_commands(ref.action_to_current(a))
        ref.batch.step(ref._rngs)
        done = int(ref.batch.shell.done[0])
        np.testing.assert_array_equal(o1, ref.batch.shell.obs[0], err_msg=f"step {k}")
        assert (r1, te1, tr1) == (float(ref.batch.shell.reward[0]), done == 1, done == 2)
        assert i1 == ref._info_row(0), f"step {k}"
        if done:
            ends += 1
            fused.reset()
            ref.reset()
            ref._done = False
    assert ends >= 1


def test_switching_the_method_rebinds_the_single_and_the_batched_step():
    """``QuarterCarSystem.set_method`` after steps: the next step runs the new method's
    kernel (single env: the fused one; batch: the unfused one), as a fresh env with that
    integrator does, not the kernel bound before."""
    from ces_env.env.fused import FUSED_KERNELS
    from ces_env.physics.system_kernel import step_linear_ros3
    kw = dict(fidelity="linear", episode_duration_s=0.05)
    single = make(**kw)
    vec = SemiActiveQuarterCarVectorEnv(2, **kw)
    for env in (single, vec):
        env.reset(seed=4)
        env.step(np.full((2, 1) if env is vec else (1,), 0.3, np.float32))
        env.system.set_method("ros3")
        env.step(np.full((2, 1) if env is vec else (1,), 0.3, np.float32))
    entries = [c.entry_point for c in FUSED_KERNELS[step_linear_ros3].overloads.values()]
    assert single.batch._fused[2] is step_linear_ros3
    assert any(single.batch._fused[0].func is e for e in entries)
    assert vec.batch._bound[3] is step_linear_ros3


def test_a_thermal_single_env_takes_the_unfused_step():
    """An evolving damper temperature is advanced between compiled calls: no fused kernel
    (and still the documented step)."""
    env = make(fidelity="dynamic", thermal_model=True, episode_duration_s=0.01)
    assert env.batch._bind_fused() is None
    env.reset(seed=1)
    for _ in range(5):
        _, r, *_ , info = env.step(np.array([0.5], np.float32))
        assert np.isfinite(r) and info["current_command_a"] == env.action_to_current(0.5)


def test_parallel_and_serial_kernels_are_bit_identical():
    """prange over cars changes nothing: each car is integrated alone."""
    runs = []
    for parallel in (False, True):
        vec = SemiActiveQuarterCarVectorEnv(8, fidelity="map", episode_duration_s=0.5,
                                            parallel=parallel)
        vec.reset(seed=3)
        acts = np.random.default_rng(1).uniform(-1, 1, (150, 8, 1))
        runs.append(np.stack([vec.step(a)[0] for a in acts]))
        assert vec.system.parallel is parallel
    np.testing.assert_array_equal(runs[0], runs[1])


def _reference_observation(env, info, hist, cfg):
    """The sensor pipeline of the env docstring, from truth, in Python."""
    s = cfg.sensors
    names = s.names
    truth = {"body_acceleration": info["body_acceleration_m_s2"],
             "deflection": info["deflection_m"], "current": info["current_a"],
             "deflection_rate_estimate": info["deflection_m"]}
    vals = []
    for n in names:
        x = truth[n] + s.bias.get(n, 0.0)
        q = s.quantisation.get(n, 0.0)
        if q > 0:
            x = np.round(x / q) * q
        vals.append(x)
    defl = vals[names.index("deflection")]
    alpha = np.exp(-2 * np.pi * s.rate_cutoff_hz * cfg.control_period_s)
    if hist["prev"] is None:
        hist["rate"] = 0.0
    else:
        hist["rate"] = alpha * hist["rate"] + (1 - alpha) * (defl - hist["prev"]) / (
            cfg.control_period_s)
    hist["prev"] = defl
    vals[names.index("deflection_rate_estimate")] = hist["rate"]
    road = env._road
    xs = road.start_m + road.dx_m * np.arange(road.heights_m.size)
    s_now = info["distance_m"]
    for d in s.preview_distances_m:
        vals.append(np.interp(s_now + d, xs, road.heights_m) - np.interp(s_now, xs,
                                                                        road.heights_m))
    low, high = env.observation_space.low, env.observation_space.high
    obs = np.clip(np.array(vals), low.astype(float), high.astype(float)).astype(np.float32)
    hist["buf"].append(obs)
    k = len(hist["buf"]) - 1
    return hist["buf"][max(k - s.delay_steps, 0)]


def test_compiled_shell_matches_python_reference():
    """Observation (bias, quantisation, rate estimate, preview, saturation, delay), the Wk
    filter and each reward term equal a Python reference built from the docstring."""
    sensors = {"names": ("body_acceleration", "deflection", "deflection_rate_estimate",
                         "current"),
               "bias": {"body_acceleration": 0.2}, "quantisation": {"deflection": 1e-4},
               "preview_distances_m": (0.5, 2.0), "delay_steps": 2}
    reward = {"comfort_weight": 0.7, "comfort_ref_m_s2": 0.9, "road_holding_weight": 0.3,
              "travel_weight": 0.2, "effort_weight": 0.05}
    env = make(episode_duration_s=0.3, sensors=sensors, reward=reward)
    cfg = env.config
    hist = {"prev": None, "rate": 0.0, "buf": []}
    obs, info = env.reset(seed=2)
    np.testing.assert_allclose(obs, _reference_observation(env, info, hist, cfg), rtol=1e-6,
                               atol=1e-7)
    rng = np.random.default_rng(1)
    acc, a_w = [], []
    r = cfg.reward
    load0 = cfg.car_params.static_tyre_load_n
    clearance = cfg.damper.bump_clearance_m
    for _ in range(300):
        o, rew, term, trunc, i = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        np.testing.assert_allclose(o, _reference_observation(env, i, hist, cfg), rtol=1e-6,
                                   atol=1e-7)
        acc.append(i["body_acceleration_m_s2"])
        a_w.append(i["weighted_body_acceleration_m_s2"])
        terms = i["rewards"]
        assert terms["comfort"] == pytest.approx(
            -r.comfort_weight * (a_w[-1] / r.comfort_ref_m_s2) ** 2, rel=1e-12)
        assert terms["road_holding"] == pytest.approx(
            -r.road_holding_weight * (i["tyre_force_dynamic_n"] / load0) ** 2, rel=1e-12)
        assert terms["travel"] == pytest.approx(
            -r.travel_weight * (i["deflection_m"] / clearance) ** 2, rel=1e-12)
        assert terms["effort"] == pytest.approx(
            -r.effort_weight * (i["current_a"] / 1.6) ** 2, rel=1e-12)
        assert rew == pytest.approx(sum(terms.values()), rel=1e-12)
    assert trunc and not term
    np.testing.assert_allclose(a_w, weight_signal(np.array(acc), 1000.0, "Wk"), rtol=1e-9,
                               atol=1e-12)


def test_stepping_an_ended_episode_raises_and_failure_terminates():
    env = make(episode_duration_s=0.005)
    env.reset(seed=0)
    for _ in range(4):
        env.step(np.zeros(1, np.float32))
    *_, trunc, _ = env.step(np.zeros(1, np.float32))
    assert trunc
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(1, np.float32))
    # a state made non-finite terminates with the reason, finite reward, the last obs
    env.reset(seed=0)
    o_prev, *_ = env.step(np.zeros(1, np.float32))
    env.system.y[0, 1] = np.nan
    o, rew, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert term and not trunc and info["failure"].startswith("integration")
    assert np.isfinite(rew)
    np.testing.assert_array_equal(o, o_prev)


def test_per_car_parameters_and_their_limits():
    vec = SemiActiveQuarterCarVectorEnv(
        3, fidelity="dynamic", episode_duration_s=0.02,
        per_car={"car.sprung_mass_kg": [300.0, 400.0, 500.0],
                 "valve.solenoid.force_gain": [0.9, 1.0, 1.1]})
    vec.reset(seed=0)
    assert [p[0].sprung_mass_kg for p in vec.batch.car_params] == [300.0, 400.0, 500.0]
    assert [p[2].solenoid.force_gain for p in vec.batch.car_params] == [0.9, 1.0, 1.1]
    for _ in range(15):
        _, _, _, _, info = vec.step(np.zeros((3, 1), np.float32))
    assert np.all(np.isfinite(info["valve_pressure_drop_pa"]))
    with pytest.raises(ValueError, match="valve.oil.kinematic_viscosity_m2_s.*fidelity"):
        SemiActiveQuarterCarVectorEnv(
            2, fidelity="map", randomize={"valve.oil.kinematic_viscosity_m2_s":
                                          ("scale", 0.8, 1.2)})
    with pytest.raises(ValueError, match="damper.piston_diameter_m"):
        SemiActiveQuarterCarVectorEnv(2, fidelity="map", per_car={
            "damper.piston_diameter_m": [0.03, 0.032]})
    with pytest.raises(ValueError, match="car.no_such_field"):
        SemiActiveQuarterCarVectorEnv(2, randomize={"car.no_such_field": ("uniform", 1, 2)})
    with pytest.raises(ValueError, match="kind"):
        SemiActiveQuarterCarVectorEnv(2, randomize={"car.sprung_mass_kg": ("beta", 1, 2)})
    with pytest.raises(ValueError, match="per_car"):
        SemiActiveQuarterCarVectorEnv(2, per_car={"car.sprung_mass_kg": [1.0]})


def test_randomized_valve_gain_changes_the_force_as_physics_says():
    """Same road, same current: a solenoid gain > 1 raises the pilot pressure and so the
    damping force at the pressure-controlled (hard) end."""
    vec = SemiActiveQuarterCarVectorEnv(
        2, fidelity="dynamic", episode_duration_s=0.5, action_mode="amperes",
        per_car={"valve.solenoid.force_gain": [0.9, 1.1]}, road={"kind": "sine",
                                                               "sine_amplitude_m": 0.02,
                                                               "sine_wavelength_m": 4.0})
    vec.reset(seed=0)
    work = np.zeros(2)
    for _ in range(400):
        _, _, _, _, info = vec.step(np.full((2, 1), 1.4, np.float32))
        work += np.abs(info["damper_power_w"])
    assert work[1] > 1.05 * work[0]


def test_sb3_adapter_equals_dummy_vec_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ces_env.env.sb3 import make_sb3_vec_env

    n = 3
    kw = dict(fidelity="map", episode_duration_s=0.02)
    ours = make_sb3_vec_env(ENV_ID, num_envs=n, seed=5, **kw)
    ref = DummyVecEnv([lambda: make(**kw) for _ in range(n)])
    ref.seed(5)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(0)
    for _ in range(45):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_allclose(r1, r2, rtol=1e-6)
        np.testing.assert_array_equal(d1, d2)
        for a1, a2 in zip(i1, i2, strict=True):
            if "terminal_observation" in a2:
                np.testing.assert_array_equal(a1["terminal_observation"],
                                              a2["terminal_observation"])
                assert a1["TimeLimit.truncated"] == a2["TimeLimit.truncated"]


def test_sb3_trains_on_the_batched_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from ces_env.env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("ces_env/SemiActiveQuarterCar-Comfort-v1", num_envs=4, seed=0,
                            episode_duration_s=0.1)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 1)


def _batch_and_reference_rhs(fidelity: str, j: int):
    """A 4-car batch (prange) reset on road seed 4 and, from a twin reset alike, car j's
    right-hand side ``f(t, y)`` through the system's own front end (its command set by
    the caller in ``probe.envf[j, F_CMD]``)."""
    vec = SemiActiveQuarterCarVectorEnv(4, fidelity=fidelity, episode_duration_s=1.0,
                                        action_mode="amperes", parallel=True)
    vec.reset(seed=4)
    probe = SemiActiveQuarterCarVectorEnv(4, fidelity=fidelity, episode_duration_s=1.0,
                                          action_mode="amperes", parallel=False)
    probe.reset(seed=4)
    ps = probe.system
    ps.ints[:, I_SKIP] = 0

    def f(t, y):
        ps.y[j] = y
        ps.envf[j, F_T] = t
        return ps.derivatives(j)

    return vec, ps, f


def test_batched_physics_matches_a_tight_radau_solution():
    """The batch kernel (prange) on a class C road against solve_ivp Radau (rtol 1e-9) of
    the same right-hand side with the command held: a speed change cannot silently change
    the physics."""
    j = 2
    vec, ps, f = _batch_and_reference_rhs("map", j)
    sysm = vec.system
    y0 = sysm.y[j].copy()
    t_end = 0.3
    n = int(round(t_end / sysm.dt))
    traj = []
    for _ in range(n):
        vec.step(np.full((4, 1), 0.8, np.float32))
        traj.append(sysm.y[j, :4].copy())
    traj = np.array(traj)
    ps.envf[:, F_CMD] = 0.8
    t_eval = sysm.dt * np.arange(1, n + 1)
    sol = solve_ivp(f, (0.0, t_end), y0, method="Radau", rtol=1e-9, atol=1e-12,
                    t_eval=t_eval, max_step=1e-3)
    assert sol.success
    ref = sol.y[:4].T
    for k, scale in ((0, 0.01), (1, 0.1), (2, 0.01), (3, 0.1)):
        err = np.sqrt(np.mean((traj[:, k] - ref[:, k]) ** 2))
        assert err < 3e-3 * max(np.sqrt(np.mean(ref[:, k] ** 2)), scale), (k, err)


@pytest.mark.slow
@pytest.mark.parametrize("linear_algebra", ["dense", "block"])
def test_batched_dynamic_physics_matches_a_tight_radau_solution(linear_algebra):
    """The ``dynamic`` batch kernel (prange, the analytic valve Jacobian) on a class C road
    against solve_ivp Radau (rtol 1e-8) of the same right-hand side, restarted every
    control period with that period's command (0.5 and 1.3 A in turns, every 50 ms): the
    NRMSE of each state over 0.2 s, relative to its range, within 1 % (5 % for the pilot
    poppet's lift and velocity, whose openings are short spikes).  Measured: 0.01-0.15 %
    for the car, the current, the main poppet and the pressures, 1.0-1.4 % for the pilot;
    the same before the Jacobian was analytic.  Both factorisations of W (the dense LU
    and the block LU, docs/model.md §12) meet the same bounds."""
    j = 2
    vec, ps, f = _batch_and_reference_rhs("dynamic", j)
    sysm = vec.system
    set_block_lu(sysm.work, sysm.n_states,
                 (N_CAR, sysm.n_states - N_CAR) if linear_algebra == "block" else None)
    y = sysm.y[j].copy()
    commands = [0.5 if (k // 50) % 2 == 0 else 1.3 for k in range(200)]
    traj = []
    for cmd in commands:
        vec.step(np.full((4, 1), cmd, np.float32))
        traj.append(sysm.y[j].copy())
    ref = []
    for k, cmd in enumerate(commands):
        ps.envf[j, F_CMD] = cmd
        sol = solve_ivp(f, (k * sysm.dt, (k + 1) * sysm.dt), y, method="Radau", rtol=1e-8,
                        atol=1e-11, max_step=1e-3)
        assert sol.success
        y = sol.y[:, -1].copy()
        ref.append(y)
    traj, ref = np.array(traj), np.array(ref)
    for k, name in enumerate(sysm.state_names):
        nrmse = np.sqrt(np.mean((traj[:, k] - ref[:, k]) ** 2)) / np.ptp(ref[:, k])
        assert nrmse < (0.05 if name in ("x_p", "v_p") else 0.01), (name, nrmse)


def test_randomisation_is_seeded_and_covers_its_range():
    spec = {"car.sprung_mass_kg": ("uniform", 350.0, 450.0),
            "damper.gas_pressure_pa": ("scale", 0.9, 1.1)}

    def draws(seed):
        vec = SemiActiveQuarterCarVectorEnv(16, fidelity="map", episode_duration_s=0.01,
                                            randomize=spec)
        vec.reset(seed=seed)
        return np.array([(c.sprung_mass_kg, d.gas_pressure_pa)
                         for c, d, _ in vec.batch.car_params])

    a, b, c = draws(5), draws(5), draws(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    nominal = SemiActiveQuarterCarVectorEnv(1, fidelity="map").config.damper.gas_pressure_pa
    assert np.all((a[:, 0] >= 350) & (a[:, 0] <= 450)) and a[:, 0].std() > 15
    assert np.all(np.abs(a[:, 1] / nominal - 1.0) <= 0.1 + 1e-12)


def test_preview_beyond_the_road_terminates_with_the_reason():
    """The preview reads the road store and never clamps silently at its end."""
    from ces_env.roads import cosine_bump

    env = make(episode_duration_s=5.0, sensors={"preview_distances_m": (2.0,)})
    env.reset(seed=0, options={"road": cosine_bump(0.02, 0.5, total_length_m=20.0)})
    steps = 0
    term = trunc = False
    while not (term or trunc):
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        steps += 1
    assert term and "preview" in info["failure"]
    assert info["distance_m"] + 2.0 > 20.0 - 0.05  # it ran to the end, not earlier
    assert 0.85 < steps * env.dt < 0.95  # (20 - 2) m at 20 m/s


def test_vector_env_refuses_a_config_that_is_not_one():
    with pytest.raises(TypeError, match="config"):
        SemiActiveQuarterCarVectorEnv(2, config="dynamic")


# ------------------------------------------------ issue 22.9: checked before any car
def _car_state(vec):
    """Everything a reset may change: states, generators, observations, roads."""
    return (vec.system.y.copy(), [r.bit_generator.state for r in vec.rngs],
            vec.batch.shell.obs.copy(), vec.system.roads.copy())


def _assert_same_state(a, b):
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]
    np.testing.assert_array_equal(a[2], b[2])
    np.testing.assert_array_equal(a[3], b[3])


@pytest.mark.parametrize("seed", [
    [0.5, 1.7, 2.0], ["0", "1", "2"], [True, False, True], b"\x00\x01\x02", True, 0.5, "7",
    -1, [5, 6, -1], [1, 2], np.array([0.5, 1.0, 2.0]), np.array([[1, 2, 3]]), {0, 1, 2},
])
def test_batched_seeds_follow_the_single_env_rule_and_touch_no_car(seed):
    """Issue 22.9: seeds are None or ints >= 0 (not bools, floats, strings, bytes), checked
    for every car before the first is reset."""
    vec = SemiActiveQuarterCarVectorEnv(3, fidelity="map", episode_duration_s=0.02)
    vec.reset(seed=[1, 2, 3])
    before = _car_state(vec)
    with pytest.raises((TypeError, ValueError), match=r"^seed(\[\d\])? = ") as err:
        vec.reset(seed=seed)
    assert "allowed" in str(err.value)
    _assert_same_state(_car_state(vec), before)


def test_batched_seeds_that_are_accepted():
    vec = SemiActiveQuarterCarVectorEnv(3, fidelity="map", episode_duration_s=0.02)
    ref = vec.reset(seed=5)[0]
    for seed in ([5, 6, 7], (5, 6, 7), np.array([5, 6, 7]), np.int64(5)):
        np.testing.assert_array_equal(vec.reset(seed=seed)[0], ref)
    runs = []
    for _ in range(2):  # None continues that car's generator, an int reseeds it
        vec.reset(seed=[None, 60, None])
        runs.append([r.bit_generator.state for r in vec.rngs])
    assert runs[0][1] == runs[1][1] and runs[0][0] != runs[1][0] and runs[0][2] != runs[1][2]


def test_batched_reset_mask_and_options_are_checked_before_any_car():
    vec = SemiActiveQuarterCarVectorEnv(3, fidelity="map", episode_duration_s=0.02)
    # the first reset resets every car: a mask would leave cars never reset
    with pytest.raises(ValueError, match=r"reset_mask .* \[1\] never reset.*first reset"):
        vec.reset(seed=0, options={"reset_mask": [True, False, True]})
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((3, 1), np.float32))
    vec.reset(seed=0)
    before = _car_state(vec)
    for mask in ([1, 0, 1], np.array([1, 0, 1]), "TFT", [True, False], [[True, False]],
                 np.ones((3, 1), bool)):
        with pytest.raises((TypeError, ValueError), match="reset_mask"):
            vec.reset(seed=4, options={"reset_mask": mask})
        _assert_same_state(_car_state(vec), before)
    with pytest.raises(TypeError, match="options"):
        vec.reset(seed=4, options=[("current_a", 1.0)])
    with pytest.raises(ValueError, match="current_a"):  # car 0 was reseeded before
        vec.reset(seed=[7, 8, 9], options={"current_a": 5.0})
    _assert_same_state(_car_state(vec), before)
    # a later masked reset changes only the masked cars
    vec.reset(seed=[None, 9, None], options={"reset_mask": np.array([False, True, False])})
    after = _car_state(vec)
    np.testing.assert_array_equal(after[0][[0, 2]], before[0][[0, 2]])
    assert after[1][0] == before[1][0] and after[1][1] != before[1][1]


@pytest.mark.parametrize("values, match", [
    (["300", "400"], r"per_car\['car.sprung_mass_kg'\]\[0\] = '300' is not a real number"),
    ([True, False], r"per_car\['car.sprung_mass_kg'\]\[0\] = True is not a real number"),
    ("34", r"per_car\['car.sprung_mass_kg'\] = '34' must be a sequence"),
    ([300.0, float("nan")], r"per_car\['car.sprung_mass_kg'\]\[1\] = nan must be finite"),
    ([300.0], r"per_car\['car.sprung_mass_kg'\] = \[300.0\] must have 2 items"),
    ([400.0, -5.0], r"per_car: car 1's .*sprung_mass_kg"),
])
def test_per_car_values_are_real_numbers_checked_at_construction(values, match):
    with pytest.raises((TypeError, ValueError), match=match):
        SemiActiveQuarterCarVectorEnv(2, fidelity="map", episode_duration_s=0.02,
                                      per_car={"car.sprung_mass_kg": values})


def test_per_car_values_accept_ints_and_arrays():
    vec = SemiActiveQuarterCarVectorEnv(2, fidelity="map", episode_duration_s=0.02,
                                        per_car={"car.sprung_mass_kg": np.array([300, 450])})
    vec.reset(seed=0)
    assert [p[0].sprung_mass_kg for p in vec.batch.car_params] == [300.0, 450.0]


def test_sb3_adapter_checks_seeds_options_and_refuses_a_step_before_reset():
    pytest.importorskip("stable_baselines3")
    from ces_env.env.sb3 import make_sb3_vec_env

    kw = dict(fidelity="map", episode_duration_s=0.02)
    venv = make_sb3_vec_env(ENV_ID, num_envs=2, **kw)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 1), np.float32))
    for bad in (True, 0.5, "3", -1, [1, 2], b"\x01", np.float64(2.0)):
        with pytest.raises((TypeError, ValueError), match=r"^seed = "):
            venv.seed(bad)
    with pytest.raises((TypeError, ValueError), match=r"^seed = "):
        make_sb3_vec_env(ENV_ID, num_envs=2, seed=True, **kw)
    venv.seed(np.int64(3))
    venv.set_options([{}, {"current_a": 9.0}])
    states = [r.bit_generator.state for r in venv.venv.rngs]
    with pytest.raises(ValueError, match="current_a"):
        venv.reset()
    assert [r.bit_generator.state for r in venv.venv.rngs] == states  # car 0 not reset
    venv.set_options({})
    ref = make_sb3_vec_env(ENV_ID, num_envs=2, seed=3, **kw)
    np.testing.assert_array_equal(venv.reset(), ref.reset())  # the pending seeds held


def test_howto_fastest_settings_run_as_written(capsys):
    """The block of docs/howto/batched-and-ray.md, *The fastest settings*, executed as it
    stands, prints what the page says it prints."""
    import re
    from pathlib import Path

    from ces_env.env.config import MINIMAL_INFO_KEYS
    text = (Path(__file__).resolve().parents[1] / "docs" / "howto"
            / "batched-and-ray.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, re.S)
                 if 'integrator="ros3"' in b)
    exec(compile(block, "batched-and-ray.md", "exec"), {})
    keys, venv = capsys.readouterr().out.strip().splitlines()
    assert keys == str(sorted(MINIMAL_INFO_KEYS)) and len(MINIMAL_INFO_KEYS) == 8
    assert venv == "CesVecEnv 16 (16, 5)" and f"`{venv}`" in text
