"""Tests for ces_env.roads: ISO 8608 random roads, discrete events, CSV, numba lookup.

Reference values are computed here from the formulas of docs/model.md §5 / ISO 8608:2016,
independently of the module under test.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from ces_env import roads

# ISO 8608 class geometric means written out by hand (docs/model.md §5), in m^3.
GD_N0 = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
    "F": 16384e-6,
    "G": 65536e-6,
    "H": 262144e-6,
}
N0 = 0.1  # cycles/m
BAND = (0.011, 2.83)  # cycles/m

# A long road for spectral checks: 20 km at 0.05 m (Nyquist 10 cycles/m), generated over
# a band wider than the classification band so that Welch leakage at the band edges stays
# outside the band we check.
LONG_M = 20_000.0
DX_LONG = 0.05
WIDE_BAND = (0.005, 5.0)


def gd_theory(n: np.ndarray, gd_n0: float, w: float = 2.0) -> np.ndarray:
    """ISO 8608: Gd(n) = Gd(n0) (n / n0)^-w (docs/model.md §5)."""
    return gd_n0 * (n / N0) ** (-w)


def band_integral(gd_n0: float, w: float, lo: float, hi: float) -> float:
    """Analytic integral of Gd(n) dn from lo to hi."""
    if w == 1.0:
        return gd_n0 * N0 * math.log(hi / lo)
    return gd_n0 * N0**w * (hi ** (1 - w) - lo ** (1 - w)) / (1 - w)


def log_weighted_mean_ratio(n: np.ndarray, est: np.ndarray, ref: np.ndarray) -> float:
    """exp of the 1/n-weighted mean of log(est/ref): a band-averaged ratio."""
    wt = 1.0 / n
    return float(np.exp(np.sum(wt * np.log(est / ref)) / np.sum(wt)))


@pytest.fixture(scope="module")
def long_roads() -> dict[str, roads.RoadProfile]:
    return {
        c: roads.iso8608_road(
            c, length_m=LONG_M, dx_m=DX_LONG, band=WIDE_BAND, rng=np.random.default_rng(2024)
        )
        for c in "BCDF"
    }


# --------------------------------------------------------------------------- constants


def test_class_table_is_geometric_mean() -> None:
    assert set(roads.ISO8608_GD_N0_M3) == set(GD_N0)
    for letter, value in GD_N0.items():
        assert roads.ISO8608_GD_N0_M3[letter] == pytest.approx(value, rel=1e-12)
    assert roads.N0_CYCLES_PER_M == 0.1
    assert tuple(roads.ISO8608_BAND_CYCLES_PER_M) == BAND


# ------------------------------------------------------------------ ISO 8608 spectrum


@pytest.mark.parametrize("letter", ["C", "F"])
def test_welch_psd_follows_iso8608(long_roads: dict, letter: str) -> None:
    prof = long_roads[letter]
    n, gd = roads.spatial_psd(prof)
    # spatial_psd must agree with scipy's Welch run here on the raw samples.
    seg = 32768
    n_ref, gd_ref = signal.welch(prof.heights_m, fs=1 / DX_LONG, nperseg=seg)
    n2, gd2 = roads.spatial_psd(prof, nperseg=seg)
    np.testing.assert_allclose(n2, n_ref)
    np.testing.assert_allclose(gd2, gd_ref, rtol=1e-10)

    sel = (n >= BAND[0]) & (n <= BAND[1])
    theory = gd_theory(n[sel], GD_N0[letter])
    ratio = log_weighted_mean_ratio(n[sel], gd[sel], theory)
    assert abs(ratio - 1.0) < 0.10, f"band-averaged PSD ratio {ratio}"
    # Octave by octave the PSD stays on the line too (each octave within +/-20 %).
    edges = BAND[0] * 2.0 ** np.arange(0, 9)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        s = (n >= a) & (n < b)
        r = float(np.mean(gd[s]) / np.mean(gd_theory(n[s], GD_N0[letter])))
        assert 0.8 < r < 1.2, f"octave {a:.4g}-{b:.4g} cycles/m: ratio {r}"

    g0, w = roads.iso8608_fit(prof)
    assert w == 2.0
    assert g0 == pytest.approx(GD_N0[letter], rel=0.05)
    g0_free, w_free = roads.iso8608_fit(prof, waviness=None)
    assert g0_free == pytest.approx(GD_N0[letter], rel=0.05)
    assert w_free == pytest.approx(2.0, abs=0.05)
    assert roads.iso8608_classify(prof) == letter


def test_psd_with_other_waviness() -> None:
    prof = roads.iso8608_road(
        None,
        gd_n0_m3=1e-4,
        waviness=2.5,
        length_m=LONG_M,
        dx_m=DX_LONG,
        band=WIDE_BAND,
        rng=np.random.default_rng(7),
    )
    g0, w = roads.iso8608_fit(prof, waviness=None)
    assert w == pytest.approx(2.5, abs=0.1)
    assert g0 == pytest.approx(1e-4, rel=0.10)


def test_adjacent_classes_differ_by_four(long_roads: dict) -> None:
    fits = {c: roads.iso8608_fit(long_roads[c])[0] for c in "BCD"}
    assert fits["C"] / fits["B"] == pytest.approx(4.0, rel=0.02)
    assert fits["D"] / fits["C"] == pytest.approx(4.0, rel=0.02)


def test_classify_default_band_road_and_limits() -> None:
    # A road generated over the ISO band only (the default) still classifies correctly.
    prof = roads.iso8608_road("D", length_m=LONG_M, dx_m=0.1, rng=np.random.default_rng(3))
    assert roads.iso8608_classify(prof) == "D"
    # Gd(n0) at 1.5x the class-C geometric mean is still C (limit is 2x); at 2.5x it is D.
    for factor, expected in [(1.5, "C"), (0.6, "C"), (2.5, "D"), (0.4, "B")]:
        p = roads.iso8608_road(
            None,
            gd_n0_m3=factor * GD_N0["C"],
            length_m=LONG_M,
            dx_m=0.1,
            rng=np.random.default_rng(3),
        )
        assert roads.iso8608_classify(p) == expected, factor
    # Open-ended extremes.
    smooth = roads.iso8608_road(
        None, gd_n0_m3=1e-7, length_m=LONG_M, dx_m=0.1, rng=np.random.default_rng(3)
    )
    assert roads.iso8608_classify(smooth) == "A"
    rough = roads.iso8608_road(
        None, gd_n0_m3=1.0, length_m=LONG_M, dx_m=0.1, rng=np.random.default_rng(3)
    )
    assert roads.iso8608_classify(rough) == "H"


def test_classify_rejects_short_road() -> None:
    prof = roads.iso8608_road("C", length_m=200.0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="too short"):
        roads.iso8608_fit(prof)


def test_temporal_psd_and_speed_doubling(long_roads: dict) -> None:
    prof = long_roads["C"]
    dt = 0.005  # s; v dt is a whole number of grid steps at both speeds
    v1, v2 = 10.0, 20.0
    seg_m = 1638.4  # same spatial segment length at both speeds
    out = {}
    for v in (v1, v2):
        duration = prof.length_m / v
        t, z, zdot = prof.time_series(v, dt, duration)
        nper = round(seg_m / (v * dt))
        f, gz = signal.welch(z, fs=1 / dt, nperseg=nper)
        out[v] = (f, gz)
        # Gz(f) = Gd(f / v) / v over the classification band mapped to time (docs/model.md §5).
        sel = (f >= BAND[0] * v) & (f <= BAND[1] * v)
        theory = gd_theory(f[sel] / v, GD_N0["C"]) / v
        ratio = log_weighted_mean_ratio(f[sel], gz[sel], theory)
        assert abs(ratio - 1.0) < 0.10, f"v={v}: band-averaged Gz ratio {ratio}"
    f1, g1 = out[v1]
    f2, g2 = out[v2]
    # Frequency grid at 2v is exactly twice that at v: compare Gz(2v, 2f) with Gz(v, f)/2.
    k = np.arange(1, f2.size)
    k = k[(f1[k] >= BAND[0] * v1) & (f1[k] <= BAND[1] * v1)]
    np.testing.assert_allclose(f2[k], 2.0 * f1[k], rtol=1e-12)
    r = g2[k] / g1[k]
    assert np.median(r) == pytest.approx(0.5, rel=0.02)
    assert np.all(np.abs(r / 0.5 - 1.0) < 0.10)


@pytest.mark.parametrize(
    ("letter", "gd_n0", "w", "band"),
    [
        ("C", None, 2.0, BAND),
        (None, 3e-4, 2.5, (0.05, 4.0)),
        (None, 5e-5, 1.0, (0.02, 2.0)),
    ],
)
def test_height_variance_equals_band_integral(
    letter: str | None, gd_n0: float | None, w: float, band: tuple[float, float]
) -> None:
    prof = roads.iso8608_road(
        letter,
        gd_n0_m3=gd_n0,
        waviness=w,
        length_m=2000.0,
        dx_m=0.05,
        band=band,
        rng=np.random.default_rng(11),
    )
    g = GD_N0["C"] if letter else gd_n0
    expected = band_integral(g, w, *band)
    var = float(np.var(prof.heights_m))
    assert var == pytest.approx(expected, rel=0.03)
    assert roads.iso8608_band_variance(g, w, band) == pytest.approx(expected, rel=1e-12)


def test_class_c_rms_height_value() -> None:
    # Worked by hand: 256e-6 * 0.01 * (1/0.011 - 1/2.83) = 2.3182e-4 m^2 -> 15.2 mm RMS.
    prof = roads.iso8608_road("C", length_m=1000.0, rng=np.random.default_rng(5))
    assert float(np.std(prof.heights_m)) == pytest.approx(0.01523, rel=0.03)


def test_seed_reproducibility_and_start_at_zero() -> None:
    kw = {"length_m": 500.0, "dx_m": 0.05}
    a = roads.iso8608_road("C", rng=np.random.default_rng(42), **kw)
    b = roads.iso8608_road("C", rng=np.random.default_rng(42), **kw)
    c = roads.iso8608_road("C", rng=np.random.default_rng(43), **kw)
    assert a == b
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    assert a != c
    assert np.max(np.abs(a.heights_m - c.heights_m)) > 1e-3
    assert a.heights_m[0] == 0.0
    assert a.start_m == 0.0
    assert a.length_m == pytest.approx(500.0)


def test_fade_in_zero_height_and_slope() -> None:
    prof = roads.iso8608_road("D", length_m=300.0, fade_in_m=5.0, rng=np.random.default_rng(1))
    assert prof.heights_m[0] == 0.0
    assert abs(prof.slope(0.0)) < 1e-4
    plain = roads.iso8608_road("D", length_m=300.0, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(prof.heights_m[600:], plain.heights_m[600:])


def test_length_rounded_up_to_grid() -> None:
    prof = roads.iso8608_road("C", length_m=100.013, dx_m=0.01, rng=np.random.default_rng(0))
    assert prof.length_m >= 100.013
    assert prof.length_m < 100.013 + 0.01


# ------------------------------------------------------------------ discrete events


def test_cosine_bump_shape() -> None:
    p = roads.cosine_bump(0.08, 0.6, lead_in_m=12.0, total_length_m=40.0, dx_m=0.005)
    s = p.distances_m
    h = p.heights_m
    assert p.length_m == pytest.approx(40.0)
    assert np.max(h) == pytest.approx(0.08, abs=1e-12)
    assert s[np.argmax(h)] == pytest.approx(12.3, abs=1e-9)
    assert np.all(h[s <= 12.0 + 1e-9] == pytest.approx(0.0, abs=1e-15))
    assert np.all(h[s >= 12.6 - 1e-9] == pytest.approx(0.0, abs=1e-15))
    assert np.all(h[(s > 12.0 + 1e-6) & (s < 12.6 - 1e-6)] > 0.0)
    # Raised cosine: half height at a quarter of the length.
    assert p.height(12.15) == pytest.approx(0.04, abs=1e-9)
    assert np.min(h) >= 0.0
    # Defaults: 0.05 m over 0.5 m after 10 m.
    d = roads.cosine_bump()
    assert np.max(d.heights_m) == pytest.approx(0.05)
    assert d.distances_m[np.argmax(d.heights_m)] == pytest.approx(10.25)


def test_pothole_shape() -> None:
    p = roads.pothole(0.04, 1.0, lead_in_m=5.0, total_length_m=20.0, dx_m=0.01)
    s, h = p.distances_m, p.heights_m
    assert np.min(h) == pytest.approx(-0.04, abs=1e-12)
    assert s[np.argmin(h)] == pytest.approx(5.5, abs=1e-9)
    assert np.max(h) == pytest.approx(0.0, abs=1e-15)
    width = s[h < -1e-12]
    assert width[0] > 5.0 - 1e-9 and width[-1] < 6.0 + 1e-9
    assert width[-1] - width[0] == pytest.approx(1.0, abs=0.03)


def test_step_shape() -> None:
    p = roads.step(0.03, 0.2, lead_in_m=10.0, total_length_m=30.0, dx_m=0.01)
    assert p.height(5.0) == 0.0
    assert p.height(10.0) == pytest.approx(0.0, abs=1e-15)
    assert p.height(10.1) == pytest.approx(0.015, abs=1e-9)
    assert p.height(10.2) == pytest.approx(0.03, abs=1e-12)
    assert p.height(29.0) == pytest.approx(0.03, abs=1e-12)
    assert np.all(np.diff(p.heights_m) >= -1e-15)  # monotone rise
    # Max slope of the half-cosine rise: pi H / (2 L_r); the grid chords around the peak
    # fall short of it by (1 - cos(pi dx / (2 L_r))) + sinc loss, about 0.4 % here.
    assert np.max(p.slope(p.distances_m[:-1])) == pytest.approx(math.pi * 0.03 / 0.4, rel=5e-3)
    down = roads.step(-0.02, 0.1)
    assert down.height(down.end_m) == pytest.approx(-0.02)


def test_sine_road_shape() -> None:
    p = roads.sine_road(0.02, 4.0, lead_in_m=8.0, total_length_m=48.0, dx_m=0.01)
    s, h = p.distances_m, p.heights_m
    assert np.all(h[s <= 8.0] == 0.0)
    on = s >= 8.0
    assert np.max(h[on]) == pytest.approx(0.02, abs=1e-9)
    assert np.min(h[on]) == pytest.approx(-0.02, abs=1e-9)
    assert p.height(9.0) == pytest.approx(0.02, abs=1e-9)  # quarter wavelength in
    # Upward zero crossings every wavelength.
    up = s[1:][(h[:-1] < 0) & (h[1:] >= 0)]
    np.testing.assert_allclose(np.diff(up), 4.0, atol=0.011)


def zero_crossings(s: np.ndarray, h: np.ndarray) -> np.ndarray:
    idx = np.flatnonzero(np.sign(h[:-1]) * np.sign(h[1:]) < 0)
    return s[idx] - h[idx] * (s[idx + 1] - s[idx]) / (h[idx + 1] - h[idx])


def test_log_chirp_local_wavelength() -> None:
    lam_a, lam_b, ls, lead = 20.0, 0.5, 500.0, 10.0
    p = roads.log_chirp(0.01, lam_a, lam_b, sweep_length_m=ls, lead_in_m=lead, dx_m=0.01)
    s, h = p.distances_m, p.heights_m
    assert p.length_m == pytest.approx(lead + ls)
    assert np.all(h[s <= lead] == 0.0)
    assert np.max(np.abs(h)) == pytest.approx(0.01, rel=1e-3)
    zc = zero_crossings(s, h)
    zc = zc[zc > lead + 1e-6]
    half = np.diff(zc)  # half wavelengths
    mid = 0.5 * (zc[:-1] + zc[1:]) - lead
    # Log sweep: lambda(x) = lam_a * (lam_b / lam_a)^(x / ls), computed here.
    lam_theory = lam_a * (lam_b / lam_a) ** (mid / ls)
    np.testing.assert_allclose(2.0 * half, lam_theory, rtol=0.01)
    # First half-cycle measured from the sweep start (a crossing at s = lead).
    first = 2.0 * (zc[0] - lead)
    assert first == pytest.approx(lam_a * (lam_b / lam_a) ** ((zc[0] - lead) / 2 / ls), rel=0.01)
    assert first == pytest.approx(lam_a, rel=0.05)
    assert 2.0 * half[-1] == pytest.approx(lam_b, rel=0.02)


def test_event_defaults_are_documented_values() -> None:
    assert roads.pothole().heights_m.min() == pytest.approx(-0.05)
    assert roads.step().height(roads.step().end_m) == pytest.approx(0.03)
    assert roads.cosine_bump().length_m == pytest.approx(60.0)


# -------------------------------------------------------------------------- profile


def test_profile_validation_and_readonly() -> None:
    src = np.array([0.0, 1.0, 2.0])
    p = roads.RoadProfile("x", 0.0, 0.5, src)
    assert not p.heights_m.flags.writeable
    with pytest.raises(ValueError):
        p.heights_m[0] = 5.0
    src[0] = 9.0  # the profile holds a copy
    assert p.heights_m[0] == 0.0
    assert p.heights_m.dtype == np.float64
    assert p.length_m == 1.0
    with pytest.raises(ValueError, match="dx_m"):
        roads.RoadProfile("x", 0.0, 0.0, src)
    with pytest.raises(ValueError, match="dx_m"):
        roads.RoadProfile("x", 0.0, -0.1, src)
    with pytest.raises(ValueError, match="heights_m"):
        roads.RoadProfile("x", 0.0, 0.1, np.array([0.0, np.nan, 1.0]))
    with pytest.raises(ValueError, match="heights_m"):
        roads.RoadProfile("x", 0.0, 0.1, np.array([1.0]))
    with pytest.raises(ValueError, match="heights_m"):
        roads.RoadProfile("x", 0.0, 0.1, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="start_m"):
        roads.RoadProfile("x", math.inf, 0.1, src)


def test_pickle_round_trip_keeps_readonly() -> None:
    p = roads.sine_road(total_length_m=20.0)
    q = pickle.loads(pickle.dumps(p))
    assert q == p
    assert not q.heights_m.flags.writeable


def test_height_slope_interpolation_and_range() -> None:
    p = roads.RoadProfile("tri", 2.0, 0.5, np.array([0.0, 1.0, 0.0, 0.5]))
    np.testing.assert_allclose(p.height([2.0, 2.25, 2.5, 3.25, 3.5]), [0, 0.5, 1, 0.25, 0.5])
    np.testing.assert_allclose(p.slope([2.1, 2.6, 3.1, 3.5]), [2.0, -2.0, 1.0, 1.0])
    assert p.slope(2.5) == -2.0  # right-sided at an interior node
    assert isinstance(p.height(2.1), float)
    with pytest.raises(ValueError, match=r"distance_m=1\.9.*\[2\.0, 3\.5\]"):
        p.height(1.9)
    with pytest.raises(ValueError, match="distance_m"):
        p.slope(np.array([2.0, 3.6]))
    with pytest.raises(ValueError, match="distance_m"):
        p.height(np.nan)


def test_height_ahead() -> None:
    p = roads.RoadProfile("ramp", 0.0, 1.0, np.arange(11.0))
    np.testing.assert_allclose(p.height_ahead(2.0, [0.0, 0.5, 3.0]), [2.0, 2.5, 5.0])
    out = p.height_ahead(np.array([1.0, 2.0]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(out, [[1.0, 2.0], [2.0, 3.0]])
    with pytest.raises(ValueError, match="preview"):
        p.height_ahead(9.0, [0.0, 2.0])


def test_time_series_consistency() -> None:
    p = roads.cosine_bump(total_length_m=30.0)
    v, dt = 15.0, 1e-4
    t, z, zdot = p.time_series(v, dt, 2.0)
    assert t.size == 20001 and t[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(z, p.height(v * t))
    np.testing.assert_allclose(zdot, v * p.slope(v * t))
    # Peak velocity of a raised-cosine bump: v pi H / L_b.
    assert np.max(zdot) == pytest.approx(v * math.pi * 0.05 / 0.5, rel=2e-3)
    # zdot is the exact derivative of z: between samples in one grid segment,
    # z_{k+1} - z_k = zdot_k dt.
    seg = np.floor(v * t / p.dx_m)
    same = seg[1:] == seg[:-1]
    assert np.count_nonzero(same) > 0.5 * same.size
    np.testing.assert_allclose(np.diff(z)[same], zdot[:-1][same] * dt, rtol=1e-6, atol=1e-15)
    # Exactly to the end of the road is allowed; beyond is not.
    p.time_series(10.0, 0.01, 3.0)
    with pytest.raises(ValueError, match="outside the road"):
        p.time_series(10.0, 0.01, 3.1)
    with pytest.raises(ValueError, match="speed_m_s"):
        p.time_series(-1.0, 0.01, 1.0)
    with pytest.raises(ValueError, match="dt_s"):
        p.time_series(1.0, 0.0, 1.0)


# ---------------------------------------------------------------------------- numba


def test_numba_matches_python() -> None:
    p = roads.iso8608_road("D", length_m=50.0, dx_m=0.05, rng=np.random.default_rng(9))
    rng = np.random.default_rng(0)
    s = np.concatenate([rng.uniform(0.0, p.end_m, 500), p.distances_m[::97], [p.end_m]])
    h_py = p.height(s)
    k_py = p.slope(s)
    for si, hp, kp in zip(s, h_py, k_py, strict=True):
        hn, kn = roads.road_height_and_slope(float(si), p.start_m, p.dx_m, p.heights_m)
        assert hn == pytest.approx(hp, abs=1e-14)
        assert kn == pytest.approx(kp, abs=1e-12)


def test_numba_outside_holds_end_values() -> None:
    h = np.array([0.1, 0.3, -0.2])
    assert roads.road_height_and_slope(-5.0, 0.0, 1.0, h) == (0.1, 0.0)
    assert roads.road_height_and_slope(2.5, 0.0, 1.0, h) == (-0.2, 0.0)
    assert roads.road_height_and_slope(1e30, 0.0, 1.0, h) == (-0.2, 0.0)
    hn, kn = roads.road_height_and_slope(math.nan, 0.0, 1.0, h)
    assert math.isfinite(hn) and kn == 0.0
    assert roads.road_height_and_slope(2.0, 0.0, 1.0, h) == pytest.approx((-0.2, -0.5))


@settings(max_examples=200, deadline=None)
@given(
    start=st.floats(-100.0, 100.0),
    dx=st.floats(1e-3, 2.0),
    frac=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_numba_matches_python_property(start: float, dx: float, frac: float, seed: int) -> None:
    h = np.random.default_rng(seed).normal(size=7)
    p = roads.RoadProfile("r", start, dx, h)
    s = min(start + frac * p.length_m, p.end_m)
    hn, kn = roads.road_height_and_slope(s, start, dx, p.heights_m)
    assert hn == pytest.approx(float(p.height(s)), abs=1e-12)
    assert kn == pytest.approx(float(p.slope(s)), rel=1e-9, abs=1e-9)


# ------------------------------------------------------------------------------ CSV


def test_csv_round_trip(tmp_path) -> None:
    p = roads.iso8608_road("C", length_m=60.0, dx_m=0.02, rng=np.random.default_rng(4))
    path = tmp_path / "road.csv"
    roads.road_to_csv(p, path)
    assert path.read_text().splitlines()[0] == "distance_m,height_m"
    q = roads.road_from_csv(path)
    assert q.name == "road"
    assert q.n_samples == p.n_samples
    assert q.dx_m == pytest.approx(p.dx_m, rel=1e-12)
    assert q.start_m == p.start_m
    np.testing.assert_allclose(q.heights_m, p.heights_m, atol=1e-12)


def test_csv_resamples_nonuniform(tmp_path) -> None:
    path = tmp_path / "m.csv"
    path.write_text("distance_m,height_m\n1.0,0.0\n1.2,0.2\n1.5,0.5\n1.7,0.3\n2.0,0.0\n")
    q = roads.road_from_csv(path)
    assert q.start_m == 1.0
    assert q.dx_m == pytest.approx(0.25)  # median of 0.2, 0.3, 0.2, 0.3
    np.testing.assert_allclose(q.distances_m, [1.0, 1.25, 1.5, 1.75, 2.0])
    np.testing.assert_allclose(q.heights_m, [0.0, 0.25, 0.5, 0.25, 0.0], atol=1e-12)
    r = roads.road_from_csv(path, dx_m=0.1)
    assert r.n_samples == 11
    assert r.height(1.6) == pytest.approx(0.4)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("distance_m,height_m\n0,0\n1,0\n1,0.1\n", r"line 4.*strictly increasing"),
        ("distance_m,height_m\n0,0\n2,0\n1,0.1\n", r"line 4.*strictly increasing"),
        ("distance_m,height_m\n0,0\n1,nan\n2,0\n", r"line 3.*height_m.*finite"),
        ("distance_m,height_m\n0,0\n1,abc\n", r"line 3.*height_m.*not a number"),
        ("0,0\n1,0\n2,0\n", r"line 1.*header"),
        ("x,y\n0,0\n1,0\n", r"line 1.*header"),
        ("distance_m,height_m\n0,0\n", r">= 2 data rows"),
        ("distance_m,height_m\n0,0\n1,0,5\n", r"line 3.*2 columns"),
        ("", r"header"),
    ],
)
def test_csv_errors(tmp_path, text: str, pattern: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=pattern):
        roads.road_from_csv(path)


# ----------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"road_class": "Z"}, "road_class"),
        ({"road_class": "Z"}, "A, B, C, D, E, F, G, H"),
        ({"length_m": -1.0}, "length_m"),
        ({"length_m": math.nan}, "length_m"),
        ({"dx_m": 0.0}, "dx_m"),
        ({"dx_m": -0.01}, "dx_m"),
        ({"waviness": 0.0}, "waviness"),
        ({"waviness": math.nan}, "waviness"),
        ({"road_class": None, "gd_n0_m3": -1e-4}, "gd_n0_m3"),
        ({"road_class": None, "gd_n0_m3": math.nan}, "gd_n0_m3"),
        ({"gd_n0_m3": 1e-4}, "road_class"),
        ({"band": (2.0, 1.0)}, "band"),
        ({"band": (0.011, 60.0)}, "Nyquist"),
        ({"length_m": 20.0}, "band\\[0\\]"),
        ({"fade_in_m": -1.0}, "fade_in_m"),
        ({"rng": 42}, "rng"),
    ],
)
def test_iso8608_bad_inputs(kwargs: dict, field: str) -> None:
    base = {"road_class": "C", "length_m": 100.0, "dx_m": 0.01, "rng": np.random.default_rng(0)}
    base.update(kwargs)
    with pytest.raises(ValueError, match=field):
        roads.iso8608_road(**base)


def test_event_bad_inputs() -> None:
    with pytest.raises(ValueError, match="height_m"):
        roads.cosine_bump(-0.05)
    with pytest.raises(ValueError, match="length_m"):
        roads.cosine_bump(0.05, 0.0)
    with pytest.raises(ValueError, match="total_length_m"):
        roads.cosine_bump(0.05, 0.5, lead_in_m=10.0, total_length_m=10.2)
    with pytest.raises(ValueError, match="lead_in_m"):
        roads.pothole(lead_in_m=-1.0)
    with pytest.raises(ValueError, match="depth_m"):
        roads.pothole(math.nan)
    with pytest.raises(ValueError, match="height_m"):
        roads.step(0.0)
    with pytest.raises(ValueError, match="rise_length_m"):
        roads.step(0.03, -0.1)
    with pytest.raises(ValueError, match="wavelength_m"):
        roads.sine_road(0.01, 0.0)
    with pytest.raises(ValueError, match="dx_m"):
        roads.sine_road(dx_m=0.0)
    with pytest.raises(ValueError, match="total_length_m"):
        roads.sine_road(lead_in_m=10.0, total_length_m=10.0)
    with pytest.raises(ValueError, match="wavelength_end_m"):
        roads.log_chirp(0.01, 5.0, 5.0)
    with pytest.raises(ValueError, match="dx_m"):
        roads.log_chirp(0.01, 5.0, 0.02, dx_m=0.01)
    with pytest.raises(ValueError, match="sweep_length_m"):
        roads.log_chirp(sweep_length_m=-5.0)
