"""Virtual damper dyno (issue 3 §1, §5): ordering, passivity, map vs dynamic, files, input."""

import json
import time
import warnings

import numpy as np
import pytest

from ces_env.physics.valve import ModelValidityWarning
from ces_env.tools.cli import damper_main
from ces_env.tools.dyno import (
    FV_COLUMNS,
    FV_CSV,
    LOOP_COLUMNS,
    LOOPS_CSV,
    MAX_DYNO_STEPS,
    read_dyno_csv,
    run_dyno,
    write_dyno,
)

#: Peak velocities above ~0.1 m/s, where a CES damper's force family is ordered by current.
VELOCITIES = (0.13, 0.26, 0.52, 1.0)
CURRENTS = (0.3, 0.6, 1.0, 1.6)


@pytest.fixture(scope="module")
def dyn():
    """Dynamic-fidelity dyno, every control period kept (about 2 s)."""
    return run_dyno(VELOCITIES, CURRENTS, fidelity="dynamic", max_samples_per_cycle=None)


@pytest.fixture(scope="module")
def mapped():
    """Map-fidelity dyno at the same grid (about 0.5 s)."""
    return run_dyno(VELOCITIES, CURRENTS, fidelity="map", max_samples_per_cycle=None)


@pytest.mark.parametrize("fixture", ["dyn", "mapped"])
def test_curves_ordered_by_current(fixture, request):
    """At each peak velocity > 0.1 m/s, more current -> more force, rebound and compression."""
    r = request.getfixturevalue(fixture)
    # gas-force compensated, as rigs report them: the soft end is softer than the gas force
    # (about -110 N) at low speed, so the raw rebound force may be negative there
    reb = r.rebound_force_n - r.gas_force_at_peak_n
    comp = r.compression_force_n - r.gas_force_at_peak_n
    assert np.all(reb > 0) and np.all(comp < 0)
    # a clear margin between neighbouring currents (>= 5 % of the softer force)
    assert np.all(np.diff(reb, axis=0) > 0.05 * np.abs(reb[:-1])), reb
    assert np.all(np.diff(-comp, axis=0) > 0.05 * np.abs(comp[:-1])), comp


@pytest.mark.parametrize("fixture", ["dyn", "mapped"])
def test_loops_passive(fixture, request):
    """The damper returns no more energy than its oil spring stores (docs/model.md §3).

    ``m = F v + p_gas A_r |v|`` (p_gas gauge, at the instantaneous stroke) is the power the
    damper absorbs beyond the gas spring.  The ``map`` damper is incompressible: ``m >= 0``
    at every sample (rounding only).  The ``dynamic`` valve's inlet volume is an oil spring
    that can give back what it stored, at most ``V_in p^2 / (2 beta)`` (about 1e-4 J at
    the peak pressures here): no interval of the loop may return more than that, i.e. the
    largest drawdown of ``integral m dt`` is bounded by it.
    """
    from ces_env.physics.valve import ValveParams

    vp = ValveParams()
    r = request.getfixturevalue(fixture)
    for lp in r.loops:
        p_gas_ar = -lp.gas_force_n  # p_g(x) A_r > 0
        assert np.all(p_gas_ar > 0)
        margin = lp.force_n * lp.velocity_m_s + p_gas_ar * np.abs(lp.velocity_m_s)
        tol = 1e-6 * np.max(np.abs(lp.force_n * lp.velocity_m_s))  # rounding only [W]
        if fixture == "mapped":
            assert margin.min() >= -tol, (lp.current_a, lp.peak_velocity_m_s, margin.min())
        else:
            p_peak = np.max(np.abs(lp.force_n)) / (np.pi / 4 * 0.020**2)  # >= inlet pressure
            e_max = vp.volumes.inlet_m3 * p_peak**2 / (2 * vp.oil.bulk_modulus_pa)
            w = np.concatenate(([0.0], np.cumsum(0.5 * (margin[1:] + margin[:-1])
                                                 * np.diff(lp.time_s))))
            drawdown = np.min(w - np.maximum.accumulate(w))
            assert drawdown >= -e_max, (lp.current_a, lp.peak_velocity_m_s, drawdown, e_max)
        assert lp.dissipated_energy_j > 0


def test_loop_kinematics_and_peak(dyn):
    """The record is the imposed stroke; the peak force is the loop's value at x = 0, v > 0."""
    lp = dyn.loop(1.0, 0.52)
    x, w = lp.amplitude_m, 2 * np.pi * lp.frequency_hz
    np.testing.assert_allclose(lp.displacement_m, x * np.sin(w * lp.time_s), atol=1e-9)
    np.testing.assert_allclose(lp.velocity_m_s, x * w * np.cos(w * lp.time_s), atol=1e-7)
    assert lp.peak_velocity_m_s == pytest.approx(x * w)
    assert lp.force_n[-1] == pytest.approx(lp.rebound_force_n, rel=1e-3)  # <= dt from kT
    # the gas force at mid-stroke is the static p_g0 A_r of the damper
    from ces_env.physics.damper import DamperParams

    assert dyn.gas_force_at_peak_n == pytest.approx(-DamperParams().static_gas_force_n, rel=1e-6)


def test_map_matches_dynamic_at_low_frequency(dyn, mapped):
    """Hydraulic peak forces of map and dynamic within 4 % at 0.26 and 0.52 m/s (1.7, 3.3 Hz).

    Measured after the soft-end calibration (issue 9): at most 3.2 % (0.3 A, 0.52 m/s
    rebound, the map lower), under 1 % at the other currents.  At the soft end the pilot
    is open and the main poppet a spring-loaded blow-off whose lift follows the flow
    through the feed-limited pilot chamber, a lag the steady map cannot have, and the
    map's bilinear interpolation of the concave soft curve between its 20 and 25 L/min
    nodes reads low.  (The bound was 3 % on the previous valve, measured 2.5 %.)
    """
    cols = [VELOCITIES.index(v) for v in (0.26, 0.52)]
    for name in ("rebound_force_n", "compression_force_n"):
        # the hydraulic force (gas force removed: it is the same in both fidelities and,
        # at the soft end, as large as the hydraulic force itself)
        d = getattr(dyn, name)[:, cols] - dyn.gas_force_at_peak_n
        m = getattr(mapped, name)[:, cols] - mapped.gas_force_at_peak_n
        np.testing.assert_allclose(m, d, rtol=0.04, err_msg=name)


def test_csv_roundtrip_and_files(tmp_path):
    r = run_dyno((0.26, 0.52), (0.3, 1.6), fidelity="linear", settle_cycles=0)
    out = tmp_path / "dyno"
    paths = write_dyno(r, out)
    assert {p.name for p in out.iterdir()} == {p.name for p in paths.values()}
    assert not list(out.glob("*.part*"))
    loops = read_dyno_csv(out / LOOPS_CSV)
    assert tuple(loops) == LOOP_COLUMNS
    assert loops["force_n"].size == sum(lp.force_n.size for lp in r.loops)
    lp = r.loop(1.6, 0.52)
    sel = (loops["current_a"] == 1.6) & (loops["peak_velocity_m_s"] == 0.52)
    np.testing.assert_allclose(loops["force_n"][sel], lp.force_n, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(loops["displacement_m"][sel], lp.displacement_m, rtol=1e-5,
                               atol=1e-9)
    fv = read_dyno_csv(out / FV_CSV)
    assert tuple(fv) == FV_COLUMNS
    k = np.flatnonzero((fv["current_a"] == 0.3) & (fv["peak_velocity_m_s"] == 0.26))[0]
    assert fv["rebound_force_n"][k] == pytest.approx(r.rebound_force_n[0, 0], rel=1e-5)
    assert fv["compression_force_n"][k] == pytest.approx(r.compression_force_n[0, 0], rel=1e-5)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fidelity"] == "linear" and summary["currents_a"] == [0.3, 1.6]
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(FileExistsError, match="overwrite"):
        write_dyno(r, out)
    write_dyno(r, out, overwrite=True)


@pytest.mark.parametrize("kwargs, match", [
    ({"velocities_m_s": (0.1, -0.2)}, r"velocities_m_s\[1\] = -0.2 m/s .*\(0, "),
    ({"velocities_m_s": (0.0,)}, r"velocities_m_s\[0\] = 0.0 m/s"),
    ({"velocities_m_s": (float("nan"),)}, r"velocities_m_s\[0\] = nan"),
    ({"velocities_m_s": (9.0,)}, r"velocities_m_s\[0\] = 9.0 m/s .*range"),
    ({"velocities_m_s": ()}, r"velocities_m_s is empty"),
    ({"velocities_m_s": (0.2, 0.2)}, r"velocities_m_s .* duplicate"),
    ({"currents_a": (0.3, 2.0)}, r"currents_a\[1\] = 2.0 A .*\[0.3, 1.6\] A"),
    ({"currents_a": (0.1,)}, r"currents_a\[0\] = 0.1 A .*\[0.3, 1.6\]"),
    ({"amplitude_m": -0.01}, r"amplitude_m = -0.01 m .*\(0, 0.06\]"),
    # issue 22.10: beyond the free travel to the end stops (60 mm bump clearance)
    ({"amplitude_m": 0.2}, r"amplitude_m = 0.2 m .*\(0, 0.06\] m .*end stops"),
    ({"amplitude_m": 0.065}, r"amplitude_m = 0.065 m .*\(0, 0.06\] m"),
    # a cycle too slow for MAX_DYNO_STEPS control periods (it would allocate 18 TiB)
    ({"velocities_m_s": (1e-9, 0.5)},
     r"velocities_m_s\[0\] = 1e-09 m/s is outside the allowed range \[0.000628, 5\] m/s"
     r".* control periods"),
    ({"velocities_m_s": (0.1, 1e-4), "settle_cycles": 0},
     r"velocities_m_s\[1\] = 0.0001 m/s is outside the allowed range \[0.000314, "),
    ({"settle_cycles": 1.5}, r"settle_cycles = 1.5"),
    ({"fidelity": "exact"}, r"fidelity = 'exact'"),
])
def test_bad_input_names_field_value_range(kwargs, match):
    with pytest.raises(ValueError, match=match):
        run_dyno(**kwargs)


def test_cli(tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["dyno", "--out", str(out), "--fidelity", "map", "--currents", "0.3", "1.6",
            "--velocities", "0.52", "1.0", "--settle-cycles", "0"]
    assert damper_main(args) == 0
    text = capsys.readouterr().out
    assert "rebound force [N]" in text and "1.60 A" in text and "0.52" in text
    assert (out / LOOPS_CSV).exists() and (out / FV_CSV).exists()
    assert damper_main(args) == 2  # exists, no --overwrite
    assert "overwrite" in capsys.readouterr().err
    assert damper_main(args + ["--overwrite"]) == 0
    assert damper_main(["dyno", "--out", str(tmp_path / "x"), "--currents", "5"]) == 2
    assert "ces-damper: --currents[0] = 5.0 A" in capsys.readouterr().err  # issue 23


def test_cli_refuses_strokes_into_the_end_stops_and_endless_cycles(tmp_path, capsys):
    """Issue 22.10: ``--amplitude-mm 200`` and ``--velocities 1e-9`` are refused at once."""
    start = time.perf_counter()
    assert damper_main(["dyno", "--out", str(tmp_path / "a"), "--amplitude-mm", "200"]) == 2
    assert "--amplitude-mm = 200.0 is outside the allowed range (0.0, 60.0] mm" in \
        capsys.readouterr().err  # issue 23: the option's name and unit
    assert damper_main(["dyno", "--out", str(tmp_path / "v"), "--velocities", "1e-9"]) == 2
    err = capsys.readouterr().err
    assert "--velocities[0] = 1e-09 m/s" in err and str(MAX_DYNO_STEPS) in err
    assert time.perf_counter() - start < 5.0
    assert not (tmp_path / "a").exists() and not (tmp_path / "v").exists()


def test_flows_above_the_validated_valve_range_are_flagged(tmp_path, capsys):
    """Issue 22.10: 2 m/s of rebound is about 84 L/min through the valve, above its
    validated 50 L/min: run, kept, and flagged (warning, result, summary, CLI)."""
    with pytest.warns(ModelValidityWarning, match=r"\[2.0\] m/s .*above the validated 50"):
        r = run_dyno((0.5, 2.0), (0.3,), fidelity="linear", settle_cycles=0)
    assert not r.valid and "velocities_m_s [2.0] m/s" in r.validity[0]
    assert r.summary()["validity"] == list(r.validity)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # inside the range: no flag
        ok = run_dyno((0.5, 1.0), (0.3,), fidelity="linear", settle_cycles=0)
    assert ok.valid and ok.summary()["validity"] == []
    out = tmp_path / "fast"
    assert damper_main(["dyno", "--out", str(out), "--fidelity", "linear", "--currents",
                        "0.3", "--velocities", "2.0", "--settle-cycles", "0"]) == 0
    assert "ces-damper: warning: --velocities [2.0] m/s" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["validity"]


def test_equivalent_damping_of_the_linear_fidelity_is_its_c_of_i():
    """A viscous damper's LS fit is its own c: the linear fidelity's c(i), independently."""
    from ces_env.physics.damper import DamperParams
    from ces_env.physics.reduction import reduced_valve
    from ces_env.physics.valve import ValveParams

    vels = (0.05, 0.1, 0.25, 0.5)
    r = run_dyno(vels, (0.3, 1.6), fidelity="linear")
    red = reduced_valve(ValveParams(), DamperParams())
    for cur in (0.3, 1.6):
        c = float(np.interp(cur, red.currents_a, red.damping_n_s_per_m))
        e = r.equivalent_damping(cur)
        assert e["ls"] == pytest.approx(c, rel=0.02)
        assert e["secant_0.05"] == pytest.approx(c, rel=0.02)
        assert e["ratio_0.1"] == pytest.approx(1.0, abs=0.02)  # a linear damper is symmetric
    with pytest.raises(KeyError, match="current_a"):
        r.equivalent_damping(0.7)


@pytest.mark.slow
def test_soft_and_hard_ends_meet_the_ces_targets():
    """Issue 9 §1 on the dynamic dyno (gas force removed), default car and damper.

    Soft: LS fit over +-0.5 m/s <= 450 N s/m (zeta <= 0.08 on the 5657 N s/m critical
    damping of the benchmark car), secant at 0.05 m/s <= 800; hard: LS >= 5000; hard/soft
    force ratio at 0.05 m/s >= 15 (Tenneco CES literature: about 1:20 at low speed); no
    friction floor (force -> 0 with v: at 2 mm/s under 10 % of the 0.05 m/s force, and
    roughly viscous below the knee); rebound/compression 2-3 at 0.1 m/s at the soft end
    (docs/model.md §3; Dixon, The Shock Absorber Handbook: compression about 1/3-1/2 of
    rebound).  Measured: soft LS 430, secant 720; hard LS 6495; ratio 27; 2 N at 2 mm/s.
    """
    vels = (0.002, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
    r = run_dyno(vels, (0.3, 1.6), fidelity="dynamic")
    soft, hard = r.equivalent_damping(0.3), r.equivalent_damping(1.6)
    assert soft["ls"] <= 450.0
    assert soft["secant_0.05"] <= 800.0
    assert hard["ls"] >= 5000.0
    assert hard["secant_0.05"] / soft["secant_0.05"] >= 15.0
    assert 2.0 <= soft["ratio_0.1"] <= 3.0
    for k, cur in enumerate(r.currents_a):
        f = r.rebound_force_n[k] - r.gas_force_at_peak_n
        assert 0.0 < f[0] < 0.1 * f[3], (cur, f)  # 2 mm/s against 0.05 m/s
        # viscous below the knee at the soft end: the secant at 2, 10, 20 mm/s within 2x
    s = [soft[f"secant_{v:g}"] for v in (0.002, 0.01, 0.02)]
    assert max(s) < 2.0 * min(s), s
