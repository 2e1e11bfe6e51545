"""Frequency response (issue 5 §2): transfer functions, variance gain, band indices."""

import numpy as np
import pytest

from ces_env.physics.car import CAR_PRESETS, QuarterCarParams
from ces_env.physics.damper import DamperParams
from ces_env.tools.frequency import (
    COMFORT_BAND_HZ,
    ROAD_HOLDING_BAND_HZ,
    FrequencyResponse,
    band_indices,
    band_integral,
    constant_current,
    plot_frequency_responses,
    transmissibility,
    valve_damping,
    variance_gain,
)

#: Linear tyre (no lift-off) so that the simulated car is exactly the linear one.
LINEAR_CAR = QuarterCarParams(unilateral_tyre=False)
TEST_FREQS_HZ = (1.0, 3.0, 8.0, 12.0)


def analytic_2dof(car: QuarterCarParams, c: float, k_extra: float, f_hz) -> dict:
    """Closed-form quarter-car responses to road height (docs/model.md §4), per m of road.

    ``K = k_s + k_extra + c s``, ``T = k_t + c_t s``,
    ``Delta = (m_s s^2 + K)(m_u s^2 + K + T) - K^2``, ``Z_s = K T / Delta``,
    ``Z_u = (m_s s^2 + K) T / Delta``.
    """
    s = 2j * np.pi * np.asarray(f_hz, float)
    ms, mu = car.sprung_mass_kg, car.unsprung_mass_kg
    big_k = car.spring_rate_n_per_m + k_extra + c * s
    t = car.tyre_rate_n_per_m + car.tyre_damping_n_s_per_m * s
    delta = (ms * s**2 + big_k) * (mu * s**2 + big_k + t) - big_k**2
    zs = big_k * t / delta
    zu = (ms * s**2 + big_k) * t / delta
    return {"body_displacement_m": zs, "body_acceleration_m_s2": s**2 * zs,
            "deflection_m": zs - zu, "tyre_force_dynamic_n": t * (zu - 1.0)}


def test_body_transmissibility_tends_to_one():
    r = transmissibility([1e-3, 0.01, 0.02], damping_n_s_per_m=2000.0)
    np.testing.assert_allclose(r.gain["body_displacement_m"], 1.0, atol=1e-3)
    assert r.gain["body_displacement_m"][0] == pytest.approx(1.0, abs=1e-6)
    assert np.all(r.gain["deflection_m"] < 0.01)
    # and body acceleration ~ omega^2 |z_r|
    w = 2 * np.pi * r.freq_hz
    np.testing.assert_allclose(r.gain["body_acceleration_m_s2"], w**2, rtol=3e-3)


@pytest.mark.parametrize("car_name, c", [("benchmark", 1500.0), ("benchmark", 6000.0),
                                         ("light", 2500.0), ("renault_megane", 0.0)])
def test_transmissibility_matches_analytic(car_name, c):
    car = CAR_PRESETS[car_name]
    k_x = DamperParams().gas_stiffness_n_per_m
    f = np.array([0.7, 1.1, 2.5, 7.0, 11.7, 18.0])
    r = transmissibility(f, damping_n_s_per_m=c, car=car)
    ref = analytic_2dof(car, c, k_x, f)
    for name, h in ref.items():
        np.testing.assert_allclose(r.gain[name], np.abs(h), rtol=1e-8, err_msg=name)
    # the gas stiffness matters: without it the body mode moves
    r0 = transmissibility(f, damping_n_s_per_m=c, car=car, extra_stiffness_n_per_m=0.0)
    ref0 = analytic_2dof(car, c, 0.0, f)
    np.testing.assert_allclose(r0.gain["body_displacement_m"],
                               np.abs(ref0["body_displacement_m"]), rtol=1e-8)


@pytest.fixture(scope="module")
def passive_linear():
    """Constant 0.6 A on the linear fidelity at 1, 3, 8, 12 Hz (about 1 s of CPU)."""
    # 3 s to settle: at 0.6 A the calibrated soft end damps the body mode at about 0.2 of
    # critical, so the 1 Hz transient needs e^(-zeta w t) < 2 % (1.5 s left 2.7 % error)
    return variance_gain(constant_current(0.6), TEST_FREQS_HZ, fidelity="linear",
                         settle_s=3.0, measure_s=1.0, env_overrides={"car": LINEAR_CAR},
                         label="passive 0.6 A")


def test_variance_gain_of_passive_run_equals_transfer_function(passive_linear):
    """Linear fidelity, constant current: G(f) = |H(j w)| within 2 % (measured ~0.2 %)."""
    tf = transmissibility(TEST_FREQS_HZ, current_a=0.6, car=LINEAR_CAR)
    assert tf.meta["damping_n_s_per_m"] == pytest.approx(valve_damping(0.6))
    for name in ("body_acceleration_m_s2", "tyre_force_dynamic_n", "deflection_m"):
        np.testing.assert_allclose(passive_linear.gain[name], tf.gain[name], rtol=0.02,
                                   err_msg=name)
    runs = passive_linear.meta["runs"]
    assert [r["periods"] for r in runs] == [1, 3, 8, 12]
    assert not any(r["end_stop"] or r["tyre_liftoff"] for r in runs)
    # a linear damper does not pack the suspension down: the removed means are ~0
    assert np.all(np.abs(passive_linear.meta["mean"]["deflection_m"]) < 1e-4)


def test_variance_gain_removes_packing_offset():
    """Map fidelity, 1.6 A, 4 Hz: rebound force ~2x compression packs the car down.

    The steady deflection offset (measured about -42 mm) is kept in meta["mean"] and taken
    out of the variance gain; the raw sum of squares would be dominated by it.
    """
    kw = {"fidelity": "map", "settle_s": 1.5, "measure_s": 1.0}
    r = variance_gain(constant_current(1.6), [4.0], **kw)
    raw = variance_gain(constant_current(1.6), [4.0], remove_mean=False, **kw)
    mean = r.meta["mean"]["deflection_m"][0]
    assert mean < -0.02
    assert raw.meta["mean"]["deflection_m"][0] == pytest.approx(mean)
    road_rms = 0.005 / np.sqrt(2)
    assert raw.gain["deflection_m"][0] == pytest.approx(
        np.hypot(r.gain["deflection_m"][0], mean / road_rms), rel=0.02)
    assert raw.gain["deflection_m"][0] > 3 * r.gain["deflection_m"][0]
    np.testing.assert_allclose(raw.gain["body_acceleration_m_s2"],
                               r.gain["body_acceleration_m_s2"], rtol=0.01)


def test_band_indices_of_reference_are_exactly_one(passive_linear):
    f = np.geomspace(0.3, 25.0, 60)
    ref = transmissibility(f, current_a=0.6)
    assert band_indices(ref, ref) == {"comfort": 1.0, "road_holding": 1.0}
    bands = {"comfort_band_hz": (1.0, 3.0), "road_holding_band_hz": (8.0, 12.0)}
    assert band_indices(passive_linear, passive_linear, **bands) == {
        "comfort": 1.0, "road_holding": 1.0}
    # a harder passive damper: the tyre-force peak at wheel hop is damped (index < 1)
    hard = transmissibility(f, current_a=1.6)
    idx = band_indices(hard, ref)
    assert idx["road_holding"] < 1.0 and idx["comfort"] > 0


def test_band_integral_trapezoid_and_errors():
    f = np.array([0.1, 1.0, 2.0, 10.0, 30.0])
    r = FrequencyResponse("flat", f, {"body_acceleration_m_s2": np.full(5, 2.0),
                                      "tyre_force_dynamic_n": f.copy()}, "transfer_function")
    assert band_integral(r, "body_acceleration_m_s2", COMFORT_BAND_HZ) == pytest.approx(7.0)
    lo, hi = ROAD_HOLDING_BAND_HZ
    assert band_integral(r, "tyre_force_dynamic_n", (lo, hi)) == pytest.approx(
        0.5 * (hi**2 - lo**2))
    with pytest.raises(ValueError, match="does not cover the band"):
        band_integral(r, "tyre_force_dynamic_n", (0.05, 4.0))
    with pytest.raises(ValueError, match="'deflection_m' is not in response"):
        band_integral(r, "deflection_m", (1.0, 2.0))


def test_semi_active_policy_and_plot(tmp_path, passive_linear):
    """Any callable policy(obs, info) runs; the plot overlays controllers."""
    calls = []

    def on_off_skyhook(obs, info):
        calls.append((obs.shape, "body_velocity_m_s" in info))
        hard = info["body_velocity_m_s"] * info["deflection_rate_m_s"] > 0
        return np.array([1.6 if hard else 0.3], np.float32)

    sa = variance_gain(on_off_skyhook, (1.0, 8.0), fidelity="linear", settle_s=1.0,
                       measure_s=1.0, env_overrides={"car": LINEAR_CAR}, label="on-off sky")
    assert calls and calls[0][1]
    assert all(np.all(np.isfinite(g)) and np.all(g > 0) for g in sa.gain.values())
    # on-off skyhook calms the body near its resonance compared with 0.6 A passive
    assert sa.gain["body_acceleration_m_s2"][0] < passive_linear.gain["body_acceleration_m_s2"][0]
    tf = transmissibility(np.geomspace(0.5, 20, 40), current_a=0.6, car=LINEAR_CAR)
    path = plot_frequency_responses([tf, passive_linear, sa], tmp_path / "fig" / "vg.png",
                                    title="variance gain")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(path.parent.glob("*.part*"))


@pytest.mark.parametrize("call, match", [
    (lambda: transmissibility([1.0, -2.0], damping_n_s_per_m=1e3),
     r"freq_hz\[1\] = -2.0 Hz is outside the allowed range"),
    (lambda: transmissibility([1.0], current_a=2.5), r"current_a = 2.5 A .*\[0.3, 1.6\]"),
    (lambda: transmissibility([1.0]), "exactly one of damping_n_s_per_m"),
    (lambda: variance_gain(constant_current(0.6), [60.0]), r"freq_hz\[0\] = 60.0 Hz"),
    (lambda: variance_gain(constant_current(0.6), [1.0], amplitude_m=-1.0),
     r"amplitude_m = -1.0 is outside"),
    (lambda: variance_gain("skyhook", [1.0]), "policy must be callable"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
