"""Sensor imperfections of the observation against their documented contract (issue 13).

:class:`ces_env.env.config.SensorConfig`: white Gaussian noise of a given standard deviation
per sensor, a constant bias, a transport delay of ``delay_steps`` control periods,
quantisation, and readings that saturate at the sensor's range; applied to the truth in
that order (``SemiActiveQuarterCarEnv._observe``).  The truth is what ``info`` reports
at the same step.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import ces_env
from ces_env.env.config import SENSORS

#: info key of each sensor's truth (the sensors used here).
TRUTH = {"body_acceleration": "body_acceleration_m_s2", "deflection": "deflection_m",
         "current": "current_a", "wheel_acceleration": "wheel_acceleration_m_s2"}


def _run(sensors: dict, n_steps: int, seed: int = 5, fidelity: str = "map"):
    """Observations and truth of one episode with random actions: arrays (n + 1, m), the
    reset first."""
    env = gym.make(ces_env.ENV_ID, fidelity=fidelity, episode_duration_s=n_steps * 1e-3,
                   sensors=sensors)
    obs, info = env.reset(seed=seed)
    names = env.unwrapped.observation_names
    rng = np.random.default_rng(1)
    o, t = [obs], [[info[TRUTH[n]] for n in names]]
    for _ in range(n_steps):
        obs, _, term, trunc, info = env.step(rng.uniform(-1.0, 1.0, 1).astype(np.float32))
        o.append(obs)
        t.append([info[TRUTH[n]] for n in names])
        if term or trunc:
            break
    return names, np.array(o, np.float64), np.array(t, np.float64)


def test_noise_has_the_documented_std_and_is_white():
    """The noise (observation minus truth) of each sensor: zero mean, the configured
    standard deviation, uncorrelated in time and across sensors.

    n = 3000 samples.  ``(n - 1) s^2 / sigma^2`` is chi-square with n - 1 degrees of
    freedom for Gaussian noise: the two-sided 1e-6 quantiles bound s/sigma to about
    [0.91, 1.09] (a std off by 10 %, or a variance given as the std, fails).  The mean and
    the correlation coefficients of white noise are normal with std ``sigma / sqrt(n)``
    and ``1 / sqrt(n)``: bounded at 5 of those (p ~ 6e-7).  The float32 rounding of the
    observation (< 1e-7 of the reading) is far below every noise level here.
    """
    std = {"body_acceleration": 0.3, "deflection": 2.0e-3, "current": 0.02}
    names, obs, truth = _run({"names": ("body_acceleration", "deflection", "current",
                                        "wheel_acceleration"), "noise_std": std}, 3000)
    err = obs - truth
    n = err.shape[0]
    lo, hi = stats.chi2.ppf([0.5e-6, 1.0 - 0.5e-6], n - 1) / (n - 1)
    for k, name in enumerate(names):
        e = err[:, k]
        if name not in std:  # no noise configured: the reading is the truth (float32)
            np.testing.assert_array_equal(obs[:, k], truth[:, k].astype(np.float32))
            continue
        sigma = std[name]
        ratio = np.var(e, ddof=1) / sigma**2
        assert lo < ratio < hi, (name, np.sqrt(ratio))
        assert abs(e.mean()) < 5.0 * sigma / np.sqrt(n), (name, e.mean())
        r1 = np.corrcoef(e[1:], e[:-1])[0, 1]
        assert abs(r1) < 5.0 / np.sqrt(n), (name, r1)
    e_acc, e_defl = err[:, names.index("body_acceleration")], err[:, names.index("deflection")]
    assert abs(np.corrcoef(e_acc, e_defl)[0, 1]) < 5.0 / np.sqrt(n)


def test_noise_is_reproducible_per_seed():
    cfg = {"names": ("deflection",), "noise_std": {"deflection": 1e-3}}
    a = _run(cfg, 50, seed=2)[1]
    b = _run(cfg, 50, seed=2)[1]
    c = _run(cfg, 50, seed=3)[1]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("k", [1, 3])
def test_delay_of_k_steps_shows_exactly_the_reading_k_steps_earlier(k):
    """With ``delay_steps = k`` the observation at step n is the (ideal) reading of step
    n - k, the reset's reading while n < k; not that of n - k + 1 or n - k - 1."""
    names, obs, truth = _run({"names": ("deflection", "current"), "delay_steps": k}, 200)
    ideal = truth.astype(np.float32).astype(np.float64)
    n = obs.shape[0]
    src = np.maximum(np.arange(n) - k, 0)
    np.testing.assert_array_equal(obs, ideal[src])
    # the deflection changes at every step, so k - 1 and k + 1 would not match
    d = names.index("deflection")
    assert np.count_nonzero(np.diff(ideal[:, d]) == 0.0) == 0
    for other in (k - 1, k + 1):
        src = np.maximum(np.arange(n) - other, 0)
        assert np.count_nonzero(obs[k + 2:, d] == ideal[src][k + 2:, d]) == 0, other


def test_no_delay_reads_the_present():
    _, obs, truth = _run({"names": ("deflection", "current")}, 50)
    np.testing.assert_array_equal(obs, truth.astype(np.float32))


def test_bias_quantisation_and_saturation():
    """Bias is added, quantisation rounds to the step, the range clips: in that order."""
    q = 2e-4
    names, obs, truth = _run({"names": ("deflection", "current", "body_acceleration"),
                              "bias": {"current": 0.1, "body_acceleration": 60.0},
                              "quantisation": {"deflection": q}}, 400)
    d, c, a = (names.index(s) for s in ("deflection", "current", "body_acceleration"))
    np.testing.assert_allclose(obs[:, c], truth[:, c] + 0.1, rtol=1e-6)
    np.testing.assert_array_equal(obs[:, d], (np.round(truth[:, d] / q) * q).astype(np.float32))
    assert len(np.unique(obs[:, d])) > 3  # the deflection moved across several steps
    hi = SENSORS["body_acceleration"][2]
    assert np.all(truth[:, a] + 60.0 > hi)
    np.testing.assert_array_equal(obs[:, a], hi)  # +60 m/s^2 bias saturates at +50


def test_delayed_observations_are_new_arrays():
    """With a delay the env once returned the delay buffer's own array (the reset's, for
    the first k steps): a caller normalising an observation in place changed the next."""
    env = gym.make(ces_env.ENV_ID, fidelity="map", episode_duration_s=0.01,
                   sensors={"names": ("deflection", "current"), "delay_steps": 3})
    obs0, _ = env.unwrapped.reset(seed=0)
    first = obs0.copy()
    obs0 += 1.0  # a caller normalising its observation in place
    obs1, *_ = env.unwrapped.step(np.array([0.0], np.float32))
    assert not np.shares_memory(obs0, obs1)
    np.testing.assert_array_equal(obs1, first)  # the delayed reading is still the reset's
