"""The solenoid's current driver (docs/model.md §2.5): first-order lag and voltage-limited.

Each figure is checked against an independent closed form: the R-L coil under a saturated
(constant) voltage, the P loop's first-order response in the linear regime, the first-order
lag's exponential; the smooth clip against the hard clip; the analytic Jacobian of the
voltage-limited driver against central differences.  The default driver must not depend
on the new fields.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ces_env.common.validation import ValidationError, ValidationTypeError
from ces_env.physics.valve import LPM, Solenoid, ValveModel, ValveParams
from ces_env.physics.valve.kernel import soft_clip, valve_core_jacobian
from ces_env.physics.valve.parameters import Numerics

DT_S = 2.0e-5  # sample period: 0.04 of the coil's L/R, to resolve the step
TIGHT = Numerics(rtol=1.0e-7, atol=1.0e-7)  # the current state then follows to ~1e-6 A


def _current_step(sol: Solenoid, i0: float, i1: float, n_after: int,
                  q_lpm: float = 10.0, dt_s: float = DT_S) -> tuple[np.ndarray, np.ndarray]:
    """(time from the step [s], delivered current [A]) of a step i0 -> i1 on the bench."""
    model = ValveModel(ValveParams(solenoid=sol, numerics=TIGHT))
    n0 = 50
    i_cmd = np.r_[np.full(n0, i0), np.full(n_after, i1)]
    run = model.simulate(i_cmd, q_lpm * LPM, 1.0e5, dt_s)
    i = run.state("i")[n0 - 1:]
    return np.arange(i.size) * dt_s, i


@pytest.mark.parametrize("i0, i1", [(0.3, 1.6), (1.6, 0.3)])
def test_saturated_step_follows_the_rl_closed_form(i0, i1):
    sol = Solenoid(driver="voltage_limited")
    r, ell, vs = sol.resistance_ohm, sol.inductance_h, sol.supply_voltage_v
    v = math.copysign(vs, i1 - i0)  # the full bridge drives +V_s up, -V_s down
    t, i = _current_step(sol, i0, i1, 600, dt_s=5.0e-6)
    closed = v / r + (i0 - v / r) * np.exp(-r * t / ell)
    # saturated while the asked voltage R i1 + K_p (i1 - i) stays beyond V_s by 10 clip
    # widths (the smooth clip is then within 1e-4 V of V_s): the first such stretch
    asked = r * i1 + sol.current_loop_gain_ohm * (i1 - closed)
    n_sat = int(np.argmin(np.abs(asked) > vs + 10 * 0.01 * vs))
    assert n_sat > 20  # the loop does take over before the end (argmin finds a False)
    sat = slice(0, n_sat)
    assert np.max(np.abs(i[sat] - closed[sat])) < 2e-5
    # and the slope there is the slew limit (V - R i)/L, far above a 2 ms lag's
    assert abs(np.gradient(i, t)[5] - (v - r * i[5]) / ell) < 0.02 * abs(v / ell)


@pytest.mark.parametrize("bandwidth_hz", [150.0, 300.0, 1000.0])
def test_linear_step_is_first_order_with_l_over_r_plus_kp(bandwidth_hz):
    sol = Solenoid(driver="voltage_limited", current_loop_bandwidth_hz=bandwidth_hz)
    r, ell, kp = sol.resistance_ohm, sol.inductance_h, sol.current_loop_gain_ohm
    assert kp == pytest.approx(2 * math.pi * bandwidth_hz * ell - r)
    i0, i1 = 1.0, 1.04  # asks at most 3.64 + 0.04 K_p V: far inside +-13.5 V
    assert r * i1 + kp * (i1 - i0) < 0.7 * sol.supply_voltage_v
    tau = ell / (r + kp)
    t, i = _current_step(sol, i0, i1, int(15 * tau / DT_S))  # 15 tau: settled to 3e-7
    closed = i1 + (i0 - i1) * np.exp(-t / tau)
    assert np.max(np.abs(i - closed)) < 1e-3 * (i1 - i0)
    assert i[-1] == pytest.approx(i1, abs=1e-6)  # the feedforward leaves no offset


def test_first_order_default_is_the_lag_and_ignores_the_driver_fields():
    assert Solenoid().driver == "first_order"
    t, i = _current_step(Solenoid(), 0.3, 1.6, 400)
    closed = 1.6 + (0.3 - 1.6) * np.exp(-t / Solenoid().time_constant_s)
    assert np.max(np.abs(i - closed)) < 1e-5
    # the first-order driver reads none of the new fields: bit for bit the same run
    other = Solenoid(supply_voltage_v=24.0, inductance_h=0.05, current_loop_bandwidth_hz=40.0)
    q = np.linspace(0.0, 30.0, 40) * LPM
    cmd = np.r_[np.full(20, 0.3), np.full(20, 1.6)]
    a = ValveModel(ValveParams()).simulate(cmd, q)
    b = ValveModel(ValveParams(solenoid=other)).simulate(cmd, q)
    assert np.array_equal(a.states, b.states)


def test_soft_clip_is_within_its_width_of_the_hard_clip_with_a_matching_slope():
    a, w = 13.5, 0.135
    for x in np.linspace(-30.0, 30.0, 601):
        v, dv = soft_clip(x, a, w)
        assert abs(v - min(max(x, -a), a)) <= w * math.log(2.0) + 1e-12
        h = 1e-5
        num = (soft_clip(x + h, a, w)[0] - soft_clip(x - h, a, w)[0]) / (2 * h)
        assert dv == pytest.approx(num, abs=1e-6)
    assert soft_clip(5.0, a, w)[0] == pytest.approx(5.0, abs=1e-12)  # exact inside


def test_voltage_limited_jacobian_matches_central_differences():
    model = ValveModel(ValveParams(solenoid=Solenoid(driver="voltage_limited")))
    i_cmd = np.r_[np.full(30, 0.35), np.full(30, 1.55), np.full(30, 0.85)]
    q = np.r_[np.linspace(0.0, 30.0, 60), np.full(30, 5.0)] * LPM
    run = model.simulate(i_cmd, q)
    sc = model.yscale
    # delivered currents across the saturated, corner and linear regimes of each command
    for k in range(2, 90, 8):
        for di in (-0.9, -0.55, -0.5, -0.2, 0.0, 0.2, 0.5, 0.55, 0.9):
            y = run.states[k].copy()
            y[0] = max(0.0, y[0] + di)
            u = (i_cmd[k], q[k], 1e5)
            jac = np.zeros((8, 8))
            valve_core_jacobian(y, 0, *u, *model.arrays, jac)
            d = 1e-6 * max(abs(y[0]), sc[0])
            a, b = y.copy(), y.copy()
            a[0] += d
            b[0] -= d
            num = (model.derivatives(a, *u)[0][0] - model.derivatives(b, *u)[0][0]) / (2 * d)
            assert jac[0, 0] == pytest.approx(num, rel=1e-5), (k, di)
            assert np.all(jac[0, 1:] == 0.0)


@pytest.mark.parametrize("kwargs, field, allowed", [
    ({"driver": "pwm"}, "driver", "'first_order', 'voltage_limited'"),
    ({"supply_voltage_v": 0.0}, "supply_voltage_v", "(0.0, 100.0]"),
    ({"supply_voltage_v": 150.0}, "supply_voltage_v", "(0.0, 100.0]"),
    ({"inductance_h": 0.0}, "inductance_h", "[1e-05, 10.0]"),
    ({"current_loop_bandwidth_hz": -5.0}, "current_loop_bandwidth_hz", "(0.0, 100000.0]"),
    # only the voltage-limited driver needs headroom (R i_max / 0.9 = 6.222 V) and a
    # non-negative P gain (R / (2 pi L) = 55.7 Hz)
    ({"driver": "voltage_limited", "supply_voltage_v": 6.0}, "supply_voltage_v", "6.222 V"),
    ({"driver": "voltage_limited", "current_loop_bandwidth_hz": 40.0},
     "current_loop_bandwidth_hz", "55.7 Hz"),
])
def test_bad_driver_values_are_refused_naming_field_value_and_range(kwargs, field, allowed):
    with pytest.raises((ValidationError, ValidationTypeError)) as exc:
        Solenoid(**kwargs)
    msg = str(exc.value)
    assert f"Solenoid.{field} = {kwargs[field]!r}" in msg
    assert allowed in msg


def test_first_order_driver_accepts_what_only_the_voltage_driver_refuses():
    # resistance is used for i^2 R only with the default driver: no new refusal
    Solenoid(resistance_ohm=50.0)
    Solenoid(current_loop_bandwidth_hz=1.0)
    with pytest.raises(ValidationError, match="current_loop_bandwidth_hz"):
        Solenoid(driver="voltage_limited", current_loop_bandwidth_hz=1.0)
