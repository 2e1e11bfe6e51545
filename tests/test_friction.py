"""Seal and guide friction (docs/model.md §3.8, issue 24 item 3) against independent
calculations.

The friction law is ``F_f = F_c tanh(v / v_eps)`` added to the rod force.  The references:

* the energy one dyno cycle ``x = X sin(wt)`` dissipates in it, integrated here with
  scipy's adaptive quadrature in the phase ``theta = wt``:
  ``E_f = F_c X int_0^2pi tanh(a cos theta) cos theta dtheta`` with ``a = v_peak / v_eps``,
  which tends to the Coulomb value ``4 F_c X`` as ``a`` grows (a pure Coulomb friction of
  level ``F_c`` over a stroke ``2 X`` there and back);
* the force itself, ``F_c tanh(v / v_eps)`` at the imposed stroke velocity (numpy);
* passivity: the friction adds ``F_f v >= 0``, so the hydraulic bound of docs/model.md
  §3.2 (``F v >= -p_g A_r |v|``) holds with the friction's power on top of it.

With the stroke imposed on the dyno the friction does not feed back into the valve, so
with friction on and off the hydraulic force is the same and their difference is the
friction alone, sample by sample.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from ces_env.physics.damper import DamperParams
from ces_env.physics.system import OUTPUT_NAMES, QuarterCarSystem
from ces_env.roads import iso8608_road
from ces_env.tools.dyno import run_dyno

COL = {n: k for k, n in enumerate(OUTPUT_NAMES)}
AMPLITUDE_M = 0.05
F_C = 50.0


def _tanh_cycle_energy(f_c: float, x_amp: float, v_peak: float, v_eps: float) -> float:
    """Energy [J] one sine cycle dissipates in ``F_c tanh(v / v_eps)`` (module docstring)."""
    a = v_peak / v_eps
    val, _ = quad(lambda th: math.tanh(a * math.cos(th)) * math.cos(th), 0.0, 2 * math.pi,
                  limit=400, epsabs=1e-12, epsrel=1e-12)
    return f_c * x_amp * val


def _dyno(damper, fidelity, velocities, tmp_path):
    return run_dyno(velocities, (0.3, 1.2), fidelity=fidelity, amplitude_m=AMPLITUDE_M,
                    damper=damper, max_samples_per_cycle=None, control_period_s=2.5e-4,
                    map_cache_dir=tmp_path)


@pytest.mark.parametrize("fidelity", ["map", "linear"])
@pytest.mark.parametrize("v_eps", [5.0e-3, 0.05])
def test_cycle_energy_rises_by_the_friction_work(fidelity, v_eps, tmp_path):
    """Per dyno cycle the dissipated energy rises by ``F_c X int tanh(a cos) cos``; with the
    default 5 mm/s that is ``4 F_c X`` within 0.2 %, with 50 mm/s visibly less (the
    regularisation's own error, which the quadrature reproduces)."""
    velocities = (0.1, 0.5)
    off = _dyno(DamperParams(), fidelity, velocities, tmp_path)
    on = _dyno(DamperParams(seal_friction_n=F_C, seal_friction_velocity_m_s=v_eps),
               fidelity, velocities, tmp_path)
    for cur in (0.3, 1.2):
        for v in velocities:
            de = on.loop(cur, v).dissipated_energy_j - off.loop(cur, v).dissipated_energy_j
            want = _tanh_cycle_energy(F_C, AMPLITUDE_M, v, v_eps)
            assert de == pytest.approx(want, rel=2e-3, abs=1e-4), (cur, v, de, want)
            if v_eps == 5.0e-3:
                assert de == pytest.approx(4 * F_C * AMPLITUDE_M, rel=2e-3)
    # the smooth law's deficit against Coulomb is real at a = 2 and the test sees it
    if v_eps == 0.05:
        assert _tanh_cycle_energy(F_C, AMPLITUDE_M, 0.1, v_eps) < 0.9 * 4 * F_C * AMPLITUDE_M


@pytest.mark.parametrize("fidelity", ["map", "linear", "dynamic"])
def test_force_rises_by_the_friction_at_every_velocity(fidelity, tmp_path):
    """Sample by sample over a loop, the force with friction on less the force off is
    ``F_c tanh(v / v_eps)`` at the imposed stroke velocity; at the peaks of the stroke
    that is the full ``+-F_c`` (rebound and compression force both move away from 0)."""
    d_on = DamperParams(seal_friction_n=F_C)
    off = _dyno(DamperParams(), fidelity, (0.3,), tmp_path)
    on = _dyno(d_on, fidelity, (0.3,), tmp_path)
    for cur in (0.3, 1.2):
        lo, ln = off.loop(cur, 0.3), on.loop(cur, 0.3)
        want = F_C * np.tanh(ln.velocity_m_s / d_on.seal_friction_velocity_m_s)
        np.testing.assert_allclose(ln.force_n - lo.force_n, want, atol=1e-6 * F_C)
    np.testing.assert_allclose(on.rebound_force_n - off.rebound_force_n, F_C, rtol=1e-6)
    np.testing.assert_allclose(on.compression_force_n - off.compression_force_n, -F_C,
                               rtol=1e-6)


def _drive(damper, fidelity, n=2000):
    road = iso8608_road("C", length_m=120.0, dx_m=0.01, rng=np.random.default_rng(3),
                        fade_in_m=5.0)
    sysm = QuarterCarSystem(damper=damper, fidelity=fidelity)
    sysm.set_roads([road.heights_m], road.start_m, road.dx_m)
    sysm.reset(0, 0.8, 20.0)
    rec = np.zeros((n + 1, len(OUTPUT_NAMES)))
    rec[0] = sysm.out[0]
    for k in range(n):
        sysm.step(np.array([0.3 if (k // 150) % 2 else 1.2]))
        rec[k + 1] = sysm.out[0]
    return rec


@pytest.mark.parametrize("fidelity", ["map", "linear"])
def test_passive_with_friction(fidelity):
    """On a class C drive with 100 N of friction: ``F v >= -p_g A_r |v| + F_f v`` (the
    hydraulic bound of docs/model.md §3.2 with the friction's non-negative power on top),
    and the reported dissipated power includes the friction's."""
    d = DamperParams(seal_friction_n=100.0)
    rec = _drive(d, fidelity)
    v = rec[:, COL["deflection_rate_m_s"]]
    f = rec[:, COL["damper_force_n"]] - rec[:, COL["stop_force_n"]]
    f_fric = d.seal_friction_n * np.tanh(v / d.seal_friction_velocity_m_s)
    assert np.all(f_fric * v >= 0.0)
    p_gas = -rec[:, COL["gas_force_n"]] / d.rod_area_m2
    bound = -p_gas * d.rod_area_m2 * np.abs(v) + f_fric * v
    power = f * v
    assert np.all(power >= bound - 1e-6 * np.abs(bound) - 1e-3), np.min(power - bound)
    assert np.all(rec[:, COL["damper_power_w"]] >= f_fric * v - 1e-3)
    assert (np.abs(v) > 0.05).mean() > 0.2  # the drive exercised the damper


def test_off_is_bit_identical():
    """Friction at 0 N skips the term: a map-fidelity episode with the default damper and
    one with ``seal_friction_n = 0`` and another regularisation velocity are identical to
    the bit; 1 N of friction already changes the trace (the comparison can fail)."""
    base = _drive(DamperParams(), "map", n=600)
    off = _drive(DamperParams(seal_friction_n=0.0, seal_friction_velocity_m_s=0.1), "map",
                 n=600)
    np.testing.assert_array_equal(base, off)
    on = _drive(DamperParams(seal_friction_n=1.0), "map", n=600)
    assert not np.array_equal(base, on)


@pytest.mark.parametrize(("field", "value", "rng"), [
    ("seal_friction_n", -1.0, r"\[0.0, 1000.0\]"),
    ("seal_friction_n", 1500.0, r"\[0.0, 1000.0\]"),
    ("seal_friction_velocity_m_s", 0.0, r"\[0.0001, 0.1\]"),
    ("seal_friction_velocity_m_s", float("nan"), ""),
])
def test_out_of_range_is_refused(field, value, rng):
    """A bad friction setting is refused with the field, the value and the range."""
    with pytest.raises(ValueError, match=rf"DamperParams\.{field} = .*{rng}"):
        DamperParams(**{field: value})
