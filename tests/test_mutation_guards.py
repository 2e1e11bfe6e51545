"""Tests that catch real bugs (issue 22, *Tests that catch real bugs*).

Each test checks behaviour against a reference written out here, never against the code
it tests: the numbers of the docstring and README tables against their formulas, every
measurement a controller reads (oracle and sensors) against the env's own truths (sign
included), each flow law of the damper and the valve against its documented equation,
and the closed-loop results of README *Controllers* with a tolerance.

Mutation check (small plausible bugs planted one at a time in a copy of the tree, this
file run on each; "caught by" is the first test that failed):

=====================================================  ===================================
mutation                                               caught by (test_...)
=====================================================  ===================================
M1 oracle tyre deflection z_r - z_u (sign)             oracle_measurement_...[tyre_deflection]
M2 c_sky = sqrt(k_s m_s) (factor 2 lost)               laws_docstring_table_is_its_formulas
M3 on-off skyhook switching condition inverted         readme_controllers_table_row[skyhook on-off]
M4 SH-ADD crossover w_body w_hop (sqrt lost)           laws_docstring_table_is_its_formulas
M5 Kalman deflection rate z_u' - z_s' (sign)           sensors_measurement_...[deflection_rate]
M6 bleed flow number b without its factor 2            valve_bleed_is_the_flow_number_law
M7 check knee flow on the annulus, not A_p             orifice_and_check_valve_coefficients_...
M8 body mode on k_s alone (series tyre lost)           laws_docstring_table_is_its_formulas
M9 groundhook dissipativity condition inverted         readme_controllers_table_row[groundhook ...]
M10 piston check drop with the base check's orifice    check_valves_in_the_damper_routing[-0.3],
                                                       laws_docstring_c_min_c_max_...
M11 piston leak flows backwards (abs, not max(., 0))   piston_leak_and_parallel_orifice
M12 info deflection rate z_u' - z_s' (sign)            oracle_measurement_...[deflection_rate]
M13 check valve cracked at once (knee tanh lost)       check_valve_law, check_valves_in_the_
                                                       damper_routing[+-0.005]
M14 main inner orifice without the edge stand-off      valve_main_orifices_law, c_min_c_max
M15 pilot law exponent 0.5 + n/2 instead of n          valve_pilot_law, c_min_c_max
=====================================================  ===================================

15 of 15 caught, each by a test of the behaviour it breaks (no snapshot-only catch; M3
and M9 by the README closed-loop rows, whose numbers are documented claims).  Numba
mutations were run with a fresh ``NUMBA_CACHE_DIR`` and every physics mutation with a
fresh ``CES_ENV_CACHE`` (a cached kernel or valve map would hide the bug).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ces_env
import controllers.laws as laws_module
from ces_env.physics import damper as damper_module
from ces_env.physics.car import CAR_PRESETS, QuarterCarParams
from ces_env.physics.damper import (
    P_ATM_PA,
    DamperParams,
    check_drop,
    end_stop_force,
    gas_pressure_abs,
    orifice_coefficient,
    rebound_weight,
    valve_flow,
)
from ces_env.physics.layout import (
    C_CRACK_BC,
    C_CRACK_PC,
    C_G_LEAK,
    C_K_BC,
    C_K_PAR,
    C_K_PC,
    C_QKNEE,
)
from ces_env.physics.reduction import map_damper_force, reduced_valve
from ces_env.physics.system_kernel import _parallel_flow, damper_forces, pack_car_damper
from ces_env.physics.tables import PILOT_DP_REF_PA
from ces_env.physics.valve import ValveModel, ValveParams
from ces_env.physics.valve.parameters import (
    A_QBLEED,
    A_QFEED,
    A_QIN,
    A_QOUT,
    A_QPIL,
    N_STATES,
    S_I,
    S_PIN,
    S_PPC,
    S_PTOR,
    S_XM,
    S_XP,
)
from controllers import (
    ClippedLQR,
    GroundhookContinuous,
    MixedSHADD,
    PassiveConstant,
    SkyhookContinuous,
    default_laws,
)
from controllers.base import MEASUREMENTS, Controller
from controllers.harness import Scenario, evaluate
from controllers.inverse_map import InverseValveMap
from controllers.laws import body_critical_damping, sh_add_crossover, wheel_critical_damping

#: The README and the documentation pages its tables moved to (issue 23: the environment,
#: the valve and damper, the control laws), read as one text.
README = "\n".join(
    (Path(__file__).resolve().parents[1] / p).read_text(encoding="utf-8")
    for p in ("README.md", "docs/environment.md", "docs/valve-and-damper.md",
              "docs/controllers.md"))


def _printed(value: float, text: str) -> bool:
    """``value`` rounds to the number printed as ``text`` at its printed precision."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(value - float(text)) <= 0.5 * 10.0 ** -decimals + 1e-12


# -- formulas written out here (docs/model.md §4, §7; controllers.laws docstring) ------------
def c_sky_formula(car: QuarterCarParams) -> float:
    """Critical damping of the body on the sky, ``2 sqrt(k_s m_s)`` [N s/m]."""
    return 2.0 * (car.spring_rate_n_per_m * car.sprung_mass_kg) ** 0.5


def c_gnd_formula(car: QuarterCarParams) -> float:
    """Critical damping of the wheel-hop mode, ``2 sqrt((k_s + k_t) m_u)`` [N s/m]."""
    return 2.0 * ((car.spring_rate_n_per_m + car.tyre_rate_n_per_m)
                  * car.unsprung_mass_kg) ** 0.5


def body_mode_rad_s(car: QuarterCarParams) -> float:
    """Undamped body mode: the series spring ``k_s k_t / (k_s + k_t)`` on ``m_s``."""
    ks, kt = car.spring_rate_n_per_m, car.tyre_rate_n_per_m
    return (ks * kt / (ks + kt) / car.sprung_mass_kg) ** 0.5


def hop_mode_rad_s(car: QuarterCarParams) -> float:
    """Undamped wheel-hop mode: ``k_s + k_t`` on ``m_u``."""
    return ((car.spring_rate_n_per_m + car.tyre_rate_n_per_m) / car.unsprung_mass_kg) ** 0.5


@pytest.fixture(scope="module")
def map_env():
    """The default env on the map fidelity (its valve map is built once per module)."""
    e = gym.make(ces_env.ENV_ID, fidelity="map", episode_duration_s=3.0,
                 road={"kind": "iso8608", "road_class": "C", "speed_m_s": 20.0})
    e.reset(seed=0)
    return e


# =========================================================================================
# 1. Docstring and README tables pinned to their formulas
# =========================================================================================
def test_laws_docstring_table_is_its_formulas(map_env):
    """The default-parameter table of :mod:`controllers.laws`: ``c_sky``, ``c_gnd`` and the
    SH-ADD crossover, computed here from the benchmark car, equal the printed numbers to
    their precision, the helpers and what a bound law uses."""
    doc = laws_module.__doc__
    car = QuarterCarParams()
    assert map_env.unwrapped.config.car_params == car  # the env runs the benchmark car
    printed = {
        "c_sky": re.search(r"2 sqrt\(k_s m_s\)``\s+\((\d+\.\d+) kN s/m benchmark\)", doc),
        "c_gnd": re.search(r"2 sqrt\(\(k_s \+ k_t\) m_u\)``\s+\((\d+\.\d+) kN s/m\)", doc),
        "crossover": re.search(r"sqrt\(w_body w_hop\)``\s+\((\d+\.\d+) rad/s\)", doc),
    }
    assert all(printed.values()), printed
    want = {"c_sky": c_sky_formula(car) / 1e3, "c_gnd": c_gnd_formula(car) / 1e3,
            "crossover": (body_mode_rad_s(car) * hop_mode_rad_s(car)) ** 0.5}
    for key, match in printed.items():
        assert _printed(want[key], match.group(1)), (key, want[key], match.group(1))
    # hand values of the benchmark car: 5657 N s/m, 7348 N s/m, 22.36 rad/s
    assert want["c_sky"] == pytest.approx(5.65685, rel=1e-5)
    assert want["c_gnd"] == pytest.approx(7.34847, rel=1e-5)
    assert want["crossover"] == pytest.approx(22.3607, rel=1e-5)
    # the code's helpers and the bound laws
    assert body_critical_damping(car) == pytest.approx(want["c_sky"] * 1e3, rel=1e-12)
    assert wheel_critical_damping(car) == pytest.approx(want["c_gnd"] * 1e3, rel=1e-12)
    assert sh_add_crossover(car) == pytest.approx(want["crossover"], rel=1e-12)
    assert SkyhookContinuous().bind(map_env).c_sky_n_s_per_m == pytest.approx(
        want["c_sky"] * 1e3, rel=1e-12)
    assert GroundhookContinuous().bind(map_env).c_gnd_n_s_per_m == pytest.approx(
        want["c_gnd"] * 1e3, rel=1e-12)
    assert MixedSHADD().bind(map_env).crossover_rad_s == pytest.approx(want["crossover"],
                                                                       rel=1e-12)


@pytest.mark.parametrize("preset", sorted(CAR_PRESETS))
def test_derived_gains_and_modes_of_every_preset(preset):
    """The gain helpers and the car's mode frequencies on every preset (not only the
    benchmark: a formula with the wrong stiffness can agree on one car by chance)."""
    car = CAR_PRESETS[preset]
    assert body_critical_damping(car) == pytest.approx(c_sky_formula(car), rel=1e-12)
    assert wheel_critical_damping(car) == pytest.approx(c_gnd_formula(car), rel=1e-12)
    assert sh_add_crossover(car) == pytest.approx(
        (body_mode_rad_s(car) * hop_mode_rad_s(car)) ** 0.5, rel=1e-12)
    assert car.body_frequency_hz == pytest.approx(body_mode_rad_s(car) / (2 * math.pi),
                                                  rel=1e-12)
    assert car.wheel_hop_frequency_hz == pytest.approx(hop_mode_rad_s(car) / (2 * math.pi),
                                                       rel=1e-12)
    assert car.static_tyre_load_n == pytest.approx(
        (car.sprung_mass_kg + car.unsprung_mass_kg) * 9.80665, rel=1e-12)


def test_laws_docstring_c_min_c_max_are_the_least_squares_fit(map_env):
    """``c_min, c_max`` of the :mod:`controllers.laws` table: the least-squares slope
    through the origin, ``c = sum(F v) / sum(v^2)``, of the map damper force (gas force
    removed) over 41 velocities in +-0.5 m/s at the softest and hardest currents, computed
    here; the printed numbers, the inverse map's ``c_min``/``c_max`` and the ``c(i)`` ends
    of the reduced valve equal it.  And the docstring's example of how far those viscous
    bounds are from the valve's real band at 2 cm/s (forces of the map, to 10 %)."""
    u = map_env.unwrapped
    imap = InverseValveMap.from_env(map_env)
    cfg = u.config
    red = reduced_valve(cfg.valve, cfg.damper, cache_dir=cfg.map_cache_dir)
    lo, hi = u.current_range_a
    v = np.linspace(-0.5, 0.5, 41)
    ls = {}
    for name, cur in (("c_min", lo), ("c_max", hi)):
        f = map_damper_force(cfg.damper, red, v, cur)
        ls[name] = float(np.sum(f * v) / np.sum(v * v))
    m = re.search(r"over \+-0\.5 m/s \((\d+\.\d+) and\s+(\d+\.\d+) kN s/m\)",
                  re.sub(r"\s+", " ", laws_module.__doc__))
    assert m, "the c_min/c_max numbers of the controllers.laws table"
    assert _printed(ls["c_min"] / 1e3, m.group(1)), (ls, m.groups())
    assert _printed(ls["c_max"] / 1e3, m.group(2)), (ls, m.groups())
    assert imap.c_min_n_s_per_m == pytest.approx(ls["c_min"], rel=1e-9)
    assert imap.c_max_n_s_per_m == pytest.approx(ls["c_max"], rel=1e-9)
    assert red.damping_n_s_per_m[0] == pytest.approx(ls["c_min"], rel=1e-9)
    assert red.damping_n_s_per_m[-1] == pytest.approx(ls["c_max"], rel=1e-9)
    ex = re.search(r"at 2 cm/s the softest setting gives ~(\d+) N, not ``c_min v`` ~ (\d+) N, "
                   r"and the hardest ~(\d+) N, not ``c_max v`` ~ (\d+) N",
                   re.sub(r"\s+", " ", laws_module.__doc__))
    assert ex, "the 2 cm/s example of the controllers.laws docstring"
    soft, cmin_v, hard, cmax_v = (float(g) for g in ex.groups())
    assert imap.force(0.02, lo) == pytest.approx(soft, rel=0.1)
    assert imap.force(0.02, hi) == pytest.approx(hard, rel=0.1)
    assert round(ls["c_min"] * 0.02) == cmin_v
    assert round(ls["c_max"] * 0.02) == cmax_v


def test_readme_car_and_critical_damping_numbers():
    """README: the benchmark preset ``400/50 kg 20/250 kN/m``; the critical damping of the
    default car (5657 N s/m) and the damping ratios of the soft/hard-end table (zeta =
    c / c_crit of the printed fits)."""
    text = re.sub(r"\s+", " ", README)
    m = re.search(r"`benchmark` (\d+)/(\d+) kg (\d+)/(\d+) kN/m", text)
    assert m
    car = CAR_PRESETS["benchmark"]
    assert (car.sprung_mass_kg, car.unsprung_mass_kg) == (float(m.group(1)), float(m.group(2)))
    assert (car.spring_rate_n_per_m, car.tyre_rate_n_per_m) == (
        float(m.group(3)) * 1e3, float(m.group(4)) * 1e3)
    c_crit = re.search(r"critical damping of the default car (\d+) N s/m", text)
    assert c_crit and int(c_crit.group(1)) == round(c_sky_formula(car))
    for c, zeta in re.findall(r"\| (\d+) (?:N s/m )?\(zeta (\d\.\d+)\)", text):
        assert _printed(float(c) / c_sky_formula(car), zeta), (c, zeta)
    assert len(re.findall(r"\(zeta \d\.\d+\)", text)) == 2


def test_damper_docstring_numbers_are_their_formulas():
    """Numbers the :class:`DamperParams` docstring derives: the rebound/compression area
    ratio 2.2, the end-stop rubber's 5 kN at 20 mm, the piston leak of a 60 um clearance
    on a 10 mm land (``G = pi D h^3 / (12 mu L)``, 1.5e-11 m^3/(s Pa), an [est] rounded
    down from the 1.56e-11 of the formula) and the bleed's laminar range (``2 lambda /
    lambda_crit = 1`` below about 1 bar for 0.6 mm in 15 cSt oil)."""
    d = DamperParams()
    oil = ValveParams().oil
    doc = re.sub(r"\s+", " ", DamperParams.__doc__)
    a_p, a_r = math.pi / 4 * d.piston_diameter_m**2, math.pi / 4 * d.rod_diameter_m**2
    ratio = re.search(r"rebound/compression area ratio (\d\.\d)", doc).group(1)
    assert _printed((a_p - a_r) / a_r, ratio)
    assert (d.piston_area_m2, d.rod_area_m2, d.annulus_area_m2) == pytest.approx(
        (a_p, a_r, a_p - a_r), rel=1e-12)
    kn, mm = re.search(r"(\d+) kN at (\d+) mm penetration", doc).groups()
    pen = float(mm) * 1e-3
    f_rubber = d.stop_rate_n_per_m * pen * (1.0 + (pen / d.stop_progression_m) ** 2)
    assert _printed(f_rubber / 1e3, kn)
    mu = oil.density_kg_m3 * oil.kinematic_viscosity_m2_s
    g = math.pi * d.piston_diameter_m * 60e-6**3 / (12.0 * mu * 10e-3)
    assert g == pytest.approx(d.piston_leak_conductance_m3_s_pa, rel=0.05)
    main = ValveParams().main
    # laminar-turbulent knee of the bleed: 2 lambda / lambda_crit = 1
    u_knee = 0.5 * main.bleed_critical_flow_number * oil.kinematic_viscosity_m2_s / (
        main.bleed_diameter_m)
    dp_knee = 0.5 * oil.density_kg_m3 * u_knee**2
    assert 0.5e5 < dp_knee < 1.5e5, dp_knee


# =========================================================================================
# 2. Every measurement a controller reads, against the env's own truths, sign included
# =========================================================================================
class _ReadAll(Controller):
    """Reads every entry of MEASUREMENTS; commands the softest current."""

    label = "read_all"
    needs = tuple(MEASUREMENTS)

    def command(self, m):
        return self.current_range_a[0]


_TRUTH_KEYS = ("body_position_m", "wheel_position_m", "damper_force_n",
               "tyre_force_dynamic_n", "tyre_liftoff")


@pytest.fixture(scope="module")
def measured(map_env):
    """One 3 s episode (map, class C at 20 m/s, seed 0, a current redrawn every 50 ms):
    the oracle's and the sensors-mode controller's measurements and the truths.

    The truths are built from other info fields than the oracle reads, with the car's
    equations (docs/model.md §4, ``ces_env.physics.car``)::

        z_s', z_u', v = z_s' - z_u'        central differences of the positions
        z_s - z_u                          the positions
        m_s z_s'' = -(k_s (z_s - z_u) + F_d - F_d0)
        m_u z_u'' =  k_s (z_s - z_u) + F_d - F_d0 + F_t,dyn
        z_u - z_r = -F_t,dyn / k_t          (linear tyre, no lift-off, no tyre damping)

    with ``F_d0`` the damper force at rest (reset) and ``F_t,dyn`` the dynamic tyre force.
    """
    u = map_env.unwrapped
    oracle = _ReadAll(mode="oracle").bind(map_env)
    sensors = _ReadAll(mode="sensors").bind(map_env)
    obs, info = map_env.reset(seed=0)
    fd0 = float(info["damper_force_n"])
    oracle.reset(0, obs, info)
    sensors.reset(0, obs, info)
    rng = np.random.default_rng(0)
    rows, om, sm = [], [], []
    act = np.zeros(1, np.float32)
    done, k = False, 0
    while not done:
        if k % 50 == 0:
            act = rng.uniform(-1.0, 1.0, 1).astype(np.float32)
        obs, _, term, trunc, info = map_env.step(act)
        done, k = term or trunc, k + 1
        om.append(oracle.measure(obs, info))
        sm.append(sensors.measure(obs, info))
        rows.append([float(info[key]) for key in _TRUTH_KEYS])
    col = dict(zip(_TRUTH_KEYS, np.array(rows).T, strict=True))
    assert not col["tyre_liftoff"].any()  # the linear tyre relation holds
    car, dt = u.config.car_params, u.dt
    assert car.tyre_damping_n_s_per_m == 0.0

    def central(x):
        out = np.full_like(x, np.nan)
        out[1:-1] = (x[2:] - x[:-2]) / (2.0 * dt)
        return out

    defl = col["body_position_m"] - col["wheel_position_m"]
    f_susp = car.spring_rate_n_per_m * defl + col["damper_force_n"] - fd0
    truth = {
        "body_velocity": central(col["body_position_m"]),
        "wheel_velocity": central(col["wheel_position_m"]),
        "deflection_rate": central(defl),
        "deflection": defl,
        "body_acceleration": -f_susp / car.sprung_mass_kg,
        "wheel_acceleration": (f_susp + col["tyre_force_dynamic_n"]) / car.unsprung_mass_kg,
        "tyre_deflection": -col["tyre_force_dynamic_n"] / car.tyre_rate_n_per_m,
    }
    assert set(truth) == set(MEASUREMENTS)  # a new measurement needs its truth here
    series = {mode: {n: np.array([m[n] for m in ms]) for n in MEASUREMENTS}
              for mode, ms in (("oracle", om), ("sensors", sm))}
    return truth, series


#: Measurements whose truth is a central difference (accurate to O(dt^2), about 0.3 % of
#: the peak on this road); the others are exact relations.
_DIFFERENCED = ("body_velocity", "wheel_velocity", "deflection_rate")


@pytest.mark.parametrize("name", list(MEASUREMENTS))
def test_oracle_measurement_is_the_truth_sign_included(measured, name):
    """Oracle mode: each measurement equals its truth (exact relations to 1e-9 of the
    peak, the differenced velocities to 1 %), with slope 1, not -1."""
    truth, series = measured
    x, y = truth[name][500:-1], series["oracle"][name][500:-1]
    peak = np.max(np.abs(x))
    assert peak > 0.0
    tol = 1e-2 if name in _DIFFERENCED else 1e-9
    assert np.max(np.abs(y - x)) <= tol * peak, (name, np.max(np.abs(y - x)) / peak)
    assert np.dot(x, y) / np.dot(x, x) == pytest.approx(1.0, abs=max(tol, 1e-9) / 2)


@pytest.mark.parametrize("name", list(MEASUREMENTS))
def test_sensors_measurement_follows_the_truth_sign_included(measured, name):
    """Sensors mode (observation and Kalman filter, ideal default sensors): after 0.5 s
    each measurement correlates > 0.95 with its truth and the regression slope through
    the origin is within 0.9-1.1 (a sign error gives -1).  Measured: correlation 0.9996 or
    more, slopes 0.993-1.0004."""
    truth, series = measured
    x, y = truth[name][500:-1], series["sensors"][name][500:-1]
    assert np.corrcoef(x, y)[0, 1] > 0.95, name
    assert 0.9 < np.dot(x, y) / np.dot(x, x) < 1.1, name


# =========================================================================================
# 3. Each flow law against its formula written out here
# =========================================================================================
RHO = ValveParams().oil.density_kg_m3


def orifice_q(cd: float, diameter_m: float, dp: float) -> float:
    """Sharp-edged orifice, ``Q = Cd (pi/4) d^2 sqrt(2 |dp| / rho)``, signed as dp."""
    return math.copysign(cd * math.pi / 4 * diameter_m**2 * math.sqrt(2 * abs(dp) / RHO), dp)


@pytest.fixture(scope="module")
def cp():
    """Packed car and damper parameters (default damper with a 0.8 mm parallel orifice)."""
    return pack_car_damper(QuarterCarParams(),
                           DamperParams(parallel_valve_diameter_m=0.8e-3), 0.008, RHO)


def test_orifice_and_check_valve_coefficients_are_packed_from_the_geometry(cp):
    """``K`` of each orifice, ``Cd (pi/4) d^2 sqrt(2 / rho)``, and the check knee flow
    ``A_p v_knee`` in the packed parameters the compiled code reads."""
    d = DamperParams(parallel_valve_diameter_m=0.8e-3)
    k = {key: orifice_q(cd, dia, 1.0) for key, cd, dia in (
        ("bc", d.check_discharge_coefficient, d.base_check_diameter_m),
        ("pc", d.check_discharge_coefficient, d.piston_check_diameter_m),
        ("par", d.parallel_valve_discharge_coefficient, d.parallel_valve_diameter_m))}
    assert cp[C_K_BC] == pytest.approx(k["bc"], rel=1e-12)
    assert cp[C_K_PC] == pytest.approx(k["pc"], rel=1e-12)
    assert cp[C_K_PAR] == pytest.approx(k["par"], rel=1e-12)
    assert orifice_coefficient(0.8e-3, 0.7, RHO) == pytest.approx(
        orifice_q(0.7, 0.8e-3, 1.0), rel=1e-12)
    assert cp[C_QKNEE] == pytest.approx(
        math.pi / 4 * d.piston_diameter_m**2 * d.check_knee_velocity_m_s, rel=1e-12)
    assert (cp[C_CRACK_BC], cp[C_CRACK_PC]) == (d.base_check_cracking_pa,
                                                d.piston_check_cracking_pa)
    assert cp[C_G_LEAK] == d.piston_leak_conductance_m3_s_pa


@pytest.mark.parametrize("w", [1.0, 0.5, 0.0])
def test_check_valve_law(cp, w):
    """``dp = w p_c tanh(q / q_knee) + (q / K)^2`` (docs/low-speed-and-soft-end.md §3) below
    the knee (laminar, ``p_c q / q_knee``: no friction floor), around it and far above it
    (held open at ``p_c`` plus the orifice of the open port)."""
    p_c, k, q_knee = 0.1e5, cp[C_K_BC], cp[C_QKNEE]
    for r in (1e-3, 0.1, 0.5, 1.0, 3.0, 30.0):
        q = r * q_knee
        want = w * p_c * math.tanh(r) + (q / k) ** 2
        assert check_drop(q, p_c, k, q_knee, w) == pytest.approx(want, rel=1e-12), r
    # the two limits spelt out: laminar far below the knee, cracked far above it
    q = 1e-3 * q_knee
    assert check_drop(q, p_c, k, q_knee, 1.0) == pytest.approx(p_c * 1e-3, rel=1e-5)
    q = 30.0 * q_knee
    assert check_drop(q, p_c, k, q_knee, 1.0) - (q / k) ** 2 == pytest.approx(p_c, rel=1e-9)
    assert check_drop(0.0, p_c, k, q_knee, 1.0) == 0.0


@pytest.mark.parametrize("rate", [0.3, 0.005, -0.005, -0.3])
def test_check_valves_in_the_damper_routing(cp, rate):
    """The uniflow routing with its check valves (docs/model.md §3, module docstring of
    :mod:`ces_env.physics.damper`): in rebound the base check refills ``A_p v`` and the
    compression chamber sits at ``p_res - dp_bc``; in compression the piston check passes
    ``A_p |v|`` and it sits at ``p_reb + dp_pc``; the rod force is
    ``(p_reb - p_atm)(A_p - A_r) - (p_comp - p_atm) A_p``, positive resisting extension.
    Checked at 0.3 m/s (cracked) and 5 mm/s (below the 20 mm/s knee), both strokes."""
    d = DamperParams(parallel_valve_diameter_m=0.8e-3)
    a_p = math.pi / 4 * d.piston_diameter_m**2
    a_ann = a_p - math.pi / 4 * d.rod_diameter_m**2
    q_knee = a_p * d.check_knee_velocity_m_s
    p_res, p_reb = 5.0e5, 5.0e5 + (12.0e5 if rate > 0 else 3.0e5)
    w = 0.5 * (1.0 + math.tanh(rate / d.blend_velocity_m_s))
    assert rebound_weight(rate, d.blend_velocity_m_s) == pytest.approx(w, rel=1e-12)
    q = a_p * abs(rate)
    if rate > 0:
        k = orifice_q(d.check_discharge_coefficient, d.base_check_diameter_m, 1.0)
        dp = w * d.base_check_cracking_pa * math.tanh(w * q / q_knee) + (w * q / k) ** 2
        p_comp = w * (p_res - dp) + (1.0 - w) * p_reb
    else:
        k = orifice_q(d.check_discharge_coefficient, d.piston_check_diameter_m, 1.0)
        wc = 1.0 - w
        dp = wc * d.piston_check_cracking_pa * math.tanh(wc * q / q_knee) + (wc * q / k) ** 2
        p_comp = w * p_res + (1.0 - w) * (p_reb + dp)
    f_hyd, f_gas, f_stop, _, p_r, p_c = damper_forces(0.0, rate, p_reb, w, 0.0, False, cp,
                                                      p_res)
    assert p_c == pytest.approx(p_comp, rel=1e-12)
    assert p_r == p_reb
    assert f_stop == 0.0
    assert f_gas == pytest.approx(-(p_res - P_ATM_PA) * math.pi / 4 * d.rod_diameter_m**2,
                                  rel=1e-12)
    assert f_hyd == pytest.approx((p_reb - P_ATM_PA) * a_ann - (p_comp - P_ATM_PA) * a_p,
                                  rel=1e-12)
    # the check drop raises the force in rebound and lowers it in compression
    f_no_check = (p_reb - P_ATM_PA) * a_ann - ((p_res if rate > 0 else p_reb) - P_ATM_PA) * a_p
    assert (f_hyd - f_no_check) * rate > 0.0


def test_piston_leak_and_parallel_orifice(cp):
    """Flow past the CES valve (dynamic fidelity): the parallel orifice to the reservoir,
    ``Cd (pi/4) d^2 sqrt(2 dp / rho)`` both ways, plus the laminar piston leak
    ``G (p_reb - p_comp)`` in rebound only, never backwards."""
    g = DamperParams().piston_leak_conductance_m3_s_pa
    p_res = 5.0e5
    for dp_par in (2.0e5, 20.0e5, -3.0e5):
        p_reb = p_res + dp_par
        q_par = orifice_q(0.7, 0.8e-3, dp_par)
        for w in (1.0, 0.0, 0.3):
            for p_comp in (p_res - 0.2e5, p_reb + 1.0e5):
                leak = w * g * max(p_reb - p_comp, 0.0)
                got = _parallel_flow(p_reb, p_res, p_comp, w, cp)
                assert got == pytest.approx(q_par + leak, rel=1e-5), (dp_par, w, p_comp)
    # without the orifice, in rebound, the leak is exactly laminar: Q = G dp
    cp0 = cp.copy()
    cp0[C_K_PAR] = 0.0
    for dp in (1e4, 1e5, 1e6):
        assert _parallel_flow(p_res + dp, p_res, p_res, 1.0, cp0) == pytest.approx(g * dp,
                                                                                   rel=1e-12)


def test_kinematic_valve_flow_gas_spring_and_end_stops():
    """The damper's other laws: valve flow ``(A_p - A_r) v`` in rebound and ``A_r |v|`` in
    compression; polytropic gas ``p0 (V0 / (V0 + A_r x))^n``; progressive rubbers
    ``k pen (1 + (pen / prog)^2)`` plus ramped damping, pushing back on each side."""
    d = DamperParams()
    a_p, a_r = math.pi / 4 * d.piston_diameter_m**2, math.pi / 4 * d.rod_diameter_m**2
    for v in (0.4, -0.4):
        w = 1.0 if v > 0 else 0.0
        want = (a_p - a_r) * v if v > 0 else a_r * -v
        assert valve_flow(v, a_p - a_r, a_r, w) == pytest.approx(want, rel=1e-12)
    np.testing.assert_allclose(damper_module.kinematic_valve_flow(d, [0.4, -0.4]),
                               [(a_p - a_r) * 0.4, a_r * 0.4], rtol=1e-12)
    p0 = d.gas_pressure_pa + 101325.0
    for x in (-0.05, 0.0, 0.05):
        want = p0 * (d.gas_volume_m3 / (d.gas_volume_m3 + a_r * x)) ** d.gas_polytropic_index
        got = gas_pressure_abs(x, p0, d.gas_volume_m3, d.gas_polytropic_index, a_r)
        assert got == pytest.approx(want, rel=1e-12), x
    assert gas_pressure_abs(-0.05, p0, d.gas_volume_m3, 1.1, a_r) > p0  # the rod compresses
    k, prog, c = d.stop_rate_n_per_m, d.stop_progression_m, d.stop_damping_n_s_per_m
    args = (d.bump_clearance_m, d.rebound_clearance_m, k, prog, c)
    pen = 0.015
    f_el = k * pen * (1.0 + (pen / prog) ** 2)
    # bump: deflection below -clearance, the rubber pushes towards extension (F < 0)
    assert end_stop_force(-d.bump_clearance_m - pen, 0.0, *args) == pytest.approx(-f_el)
    assert end_stop_force(-d.bump_clearance_m - pen, -0.2, *args) == pytest.approx(
        -(f_el + c * 0.2))
    assert end_stop_force(d.rebound_clearance_m + pen, 0.0, *args) == pytest.approx(f_el)
    assert end_stop_force(d.rebound_clearance_m + 0.5e-3, 0.2, *args) == pytest.approx(
        k * 0.5e-3 * (1 + (0.5e-3 / prog) ** 2) + c * 0.2 * 0.5)
    assert end_stop_force(0.0, 1.0, *args) == 0.0


@pytest.fixture(scope="module")
def std_valve():
    """The standard-variant valve (constant main-stage coefficient), compiled."""
    m = ValveModel(ValveParams(variant="standard"))
    m.derivatives(m.initial_state(1.0), 1.0, 1e-4, 1e5)
    return m


def _valve_state(i=1.0, xp=0.0, xm=0.0, p_in=1e5, p_tor=1e5, p_pc=1e5):
    y = np.zeros(N_STATES)
    y[S_I], y[S_XP], y[S_XM] = i, xp, xm
    y[S_PIN], y[S_PTOR], y[S_PPC] = p_in, p_tor, p_pc
    return y


@pytest.mark.parametrize("variant", ["coupled", "standard"])
def test_valve_bleed_is_the_flow_number_law(valve, std_valve, variant):
    """The fixed bleed (docs/model.md §2.1, ``MainStage.bleed_*``):
    ``Q = Cq_max tanh(2 lambda / lambda_crit) (pi/4) d^2 sqrt(2 dp / rho)`` with
    ``lambda = (d / nu) sqrt(2 dp / rho)``, odd in dp; laminar ``Q ~ dp`` at small drops,
    turbulent ``Q ~ sqrt(dp)`` at large ones."""
    model = valve if variant == "coupled" else std_valve
    par = model.params
    main, nu = par.main, par.oil.kinematic_viscosity_m2_s
    p_out = 1.0e5

    def bleed(dp):
        u = math.sqrt(2 * abs(dp) / RHO)
        lam = main.bleed_diameter_m / nu * u
        cq = main.bleed_discharge_coefficient * math.tanh(2 * lam / main.bleed_critical_flow_number)
        return math.copysign(cq * math.pi / 4 * main.bleed_diameter_m**2 * u, dp)

    got = {}
    for dp in (1e1, 1e2, 2e4, 1e5, 1e6, 4e6, -2e4, -1e6):
        y = _valve_state(xm=0.0, p_in=p_out + dp, p_tor=p_out + dp, p_pc=p_out + dp)
        _, aux = model.derivatives(y, 1.0, 0.0, p_out)
        got[dp] = aux[A_QBLEED]
        assert got[dp] == pytest.approx(bleed(dp), rel=1e-9), dp
    assert got[1e2] / got[1e1] == pytest.approx(10.0, rel=1e-3)  # laminar
    assert got[4e6] / got[1e6] == pytest.approx(2.0, rel=1e-3)  # turbulent


def test_valve_feed_orifice_law(valve):
    """The feed from the inlet into the pilot chamber: a sharp-edged orifice
    ``Cd (pi/4) d^2 sqrt(2 dp / rho)`` in both directions; below the regularisation drop
    ``dp_t`` it is ``dp / (dp^2 + dp_t^2)^(1/4)`` (Numerics.pressure_regularisation_pa)."""
    main, dpt = valve.params.main, valve.params.numerics.pressure_regularisation_pa
    k = main.feed_discharge_coefficient * math.pi / 4 * main.feed_orifice_diameter_m**2 * (
        math.sqrt(2 / RHO))
    p_in = 20e5
    for dp in (5e5, 1e5, -2e5, 50.0, -300.0):
        y = _valve_state(p_in=p_in, p_tor=p_in, p_pc=p_in - dp)
        _, aux = valve.derivatives(y, 1.0, 0.0, 1e5)
        assert aux[A_QFEED] == pytest.approx(k * dp / (dp * dp + dpt * dpt) ** 0.25,
                                             rel=1e-9), dp
        if abs(dp) >= 1e5:
            assert aux[A_QFEED] == pytest.approx(orifice_q(main.feed_discharge_coefficient,
                                                           main.feed_orifice_diameter_m, dp),
                                                 rel=1e-4), dp


@pytest.mark.parametrize("variant", ["coupled", "standard"])
def test_valve_main_orifices_law(valve, std_valve, variant):
    """Paper eqs. 1-2: ``Q_k = Cq_inf,k(x) tanh(2 x_k / x_crit) pi d_k x_k sqrt(2 dp_k /
    rho)``, inner edge at ``x_i = x + x_i0``, outer at ``x``; the coefficient read from
    the main-stage table here with numpy; both flow directions."""
    model = valve if variant == "coupled" else std_valve
    main = model.params.main
    mt = model.main_table
    for xm in (2e-7, 5e-6, 3e-4):
        xi = xm + main.inner_edge_offset_m
        cqi = np.interp(xm, mt.x_m, mt.columns["cq_inf_inner"]) * math.tanh(2 * xi / main.x_crit_m)
        cqo = np.interp(xm, mt.x_m, mt.columns["cq_inf_outer"]) * math.tanh(2 * xm / main.x_crit_m)
        for dpi, dpo in ((8e5, 4e5), (-3e5, -6e5)):
            p_out = 1e5
            y = _valve_state(xm=xm, p_in=p_out + dpo + dpi, p_tor=p_out + dpo, p_pc=p_out)
            _, aux = model.derivatives(y, 1.0, 0.0, p_out)
            qi = math.copysign(cqi * math.pi * main.inner_seat_diameter_m * xi
                               * math.sqrt(2 * abs(dpi) / RHO), dpi)
            qo = math.copysign(cqo * math.pi * main.outer_seat_diameter_m * xm
                               * math.sqrt(2 * abs(dpo) / RHO), dpo)
            assert aux[A_QIN] == pytest.approx(qi, rel=1e-5), (xm, dpi)
            assert aux[A_QOUT] == pytest.approx(qo, rel=1e-5), (xm, dpo)
    if variant == "standard":
        assert np.all(mt.columns["cq_inf_inner"] == main.cq_inf)


def test_valve_pilot_law(valve):
    """Paper eq. 3 with ``Kq = q_ref / dp_ref^n``: ``Q = q_ref(x) sign(dp) |dp / dp_ref|^n(x)``
    from the pilot table (read here with numpy), both directions, at drops far above the
    regularisation."""
    pt = valve.pilot_table
    xmax = valve.params.pilot.max_stroke_m
    for xp in (0.1 * xmax, 0.5 * xmax, 0.95 * xmax):
        q_ref = np.interp(xp, pt.x_m, pt.columns["q_ref_m3_s"])
        n = np.interp(xp, pt.x_m, pt.columns["n"])
        for dp in (2e6, 5e5, -1e6):
            y = _valve_state(i=1.0, xp=xp, p_in=30e5, p_tor=30e5, p_pc=1e5 + dp)
            _, aux = valve.derivatives(y, 1.0, 0.0, 1e5)
            want = math.copysign(q_ref * abs(dp / PILOT_DP_REF_PA) ** n, dp)
            assert aux[A_QPIL] == pytest.approx(want, rel=1e-5), (xp, dp)


# =========================================================================================
# 4. Closed-loop claims of README *Controllers*, guarded with a tolerance
# =========================================================================================
#: README row label -> the harness name of the law in ``default_laws()``.
_ROWS = {"passive softest (0.3 A)": "passive_softest",
         "passive best constant (0.4 A)": "passive_0.40A",
         "passive hardest (1.6 A)": "passive_hardest", "skyhook on-off": "skyhook_onoff",
         "skyhook continuous": "skyhook", "groundhook on-off": "groundhook_onoff",
         "groundhook continuous": "groundhook", "hybrid": "hybrid", "ADD": "add",
         "SH-ADD": "sh_add", "clipped LQR": "lqr"}
_SCENARIO = Scenario(name="C20-dynamic", fidelity="dynamic", duration_s=10.0, discard_s=1.0)


def _readme_controllers_table() -> dict[str, tuple[float, float, float]]:
    """``{label: (Wk RMS, tyre load ratio, dynamic travel RMS)}`` of README *Controllers*."""
    start = README.index("| law | Wk RMS [m/s^2]")
    out = {}
    for line in README[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        out[cells[0]] = (cells[1], cells[2], cells[3])
    return out


def _readme_tuning_table() -> dict[str, str]:
    """``{law label: the 'derived gains, dynamic' cell}`` of README's tuning table."""
    start = README.index("| law | tuned gains | map | dynamic | derived gains, dynamic |")
    out = {}
    for line in README[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        out[cells[0]] = cells[4]
    return out


def _run(law) -> tuple[float, float, float]:
    res = evaluate([law], _SCENARIO, seeds=[0, 1, 2], keep_series=False)
    assert not res.failures, res.failures
    t = res.table
    return tuple(float(np.mean(t.column(c))) for c in (
        "awk_rms_m_s2", "tyre_load_rms_ratio", "travel_dynamic_rms_m"))


def test_every_readme_controllers_row_is_guarded():
    """A row added to README *Controllers* needs its law in :data:`_ROWS`."""
    assert set(_readme_controllers_table()) == set(_ROWS)


@pytest.mark.slow
@pytest.mark.parametrize("row", list(_ROWS))
def test_readme_controllers_table_row(row):
    """Every row of README *Controllers* on its own setting (``python -m
    controllers.compare --seeds 0 1 2``: dynamic valve, class C at 20 m/s, 10 s, first
    second dropped, oracle, the tuned gains; 2-3 s a law here): Wk RMS and RMS tyre load
    within 2 %, dynamic travel within 3 %.  The expected numbers are the README's (a
    documented claim, read from the README itself), so this is a snapshot of documented
    numbers only; measured: within 0.1 % of them (e.g. groundhook tyre load 0.2238
    against 0.224, LQR Wk 0.7458 against 0.746, skyhook 0.7380 against 0.738)."""
    want = [float(x) for x in _readme_controllers_table()[row]]
    laws = {c.name: c for c in (*default_laws(), PassiveConstant(0.4))}
    law = laws[_ROWS[row]]
    got = _run(law)
    np.testing.assert_allclose(got[:2], want[:2], rtol=0.02, err_msg=row)
    np.testing.assert_allclose(got[2], want[2], rtol=0.03, err_msg=row)


@pytest.mark.slow
@pytest.mark.parametrize("label, name, column", [
    ("skyhook (Wk)", "skyhook", 0), ("groundhook (tyre load)", "groundhook", 1),
    ("clipped LQR (Wk)", "lqr", 0)])
def test_readme_derived_gains_column(label, name, column):
    """README's tuning table, column *derived gains, dynamic*: the laws with the gains of
    :mod:`controllers.laws` (``default_laws(tuned=False)``: ``c_sky = 2 sqrt(k_s m_s)``,
    ``c_gnd = 2 sqrt((k_s + k_t) m_u)``, the LQR's derived weights) on the README setting,
    within 2 %; measured 0.7640, 0.2355, 0.7739 against 0.764, 0.236, 0.774.  A wrong
    derived gain (a factor 2 in ``c_sky``) moves these by more."""
    want = float(_readme_tuning_table()[label])
    law = {c.name: c for c in default_laws(tuned=False)}[name]
    if name == "skyhook":
        assert isinstance(law, SkyhookContinuous) and law._c_arg is None
    if name == "lqr":
        assert isinstance(law, ClippedLQR)
    assert _run(law)[column] == pytest.approx(want, rel=0.02)
