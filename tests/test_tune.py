"""controllers.tune: the optimiser, the objectives, the result file and the command line.

Cheap: the ``linear`` (and one ``map``) fidelity, 2 s episodes at 30 m/s (ISO 8608 needs
45.5 m of road), one seed, a few evaluations.
"""

import dataclasses
import json
import math
import shlex

import numpy as np
import pytest

from controllers import (
    ADD,
    MixedSHADD,
    PassiveConstant,
    SkyhookContinuous,
    default_laws,
    evaluate,
)
from controllers.tune import (
    LAWS,
    OBJECTIVES,
    TUNED_LAWS,
    Baseline,
    TuneResult,
    Variable,
    build_parser,
    default_scenario,
    find_baseline,
    load_tuned_gains,
    main,
    minimise,
    save_tuned_gains,
    tune,
    tuned_default_laws,
)

SEEDS = (0,)


@pytest.fixture(scope="module")
def scenario():
    return dataclasses.replace(default_scenario(speed_m_s=30.0, duration_s=2.0, discard_s=0.5),
                               fidelity="linear")


@pytest.fixture(scope="module")
def baselines(scenario):
    return {"linear": find_baseline(scenario, SEEDS)}


@pytest.fixture(scope="module")
def passive_result(scenario, baselines):
    return tune("passive", scenario=scenario, seeds=SEEDS, objective="road_holding",
                fidelity="linear", check_fidelity=None, grid_points=5, max_refine_evals=8,
                baselines=baselines)


# -- the optimiser on analytic functions ---------------------------------------------------
def _batched(f, calls):
    def fun(points):
        calls.append(len(points))
        return [f(**p) for p in points]
    return fun


def test_minimise_1d_finds_an_interior_minimum():
    calls = []
    v = Variable("x", -2.0, 3.0)
    res = minimise(_batched(lambda x: (x - 0.7) ** 2 + 1.0, calls), [v], grid_points=5,
                   max_refine_evals=20, xatol=1e-4)
    assert res.best["x"] == pytest.approx(0.7, abs=5 * 1e-4 * 5.0)
    assert res.value == pytest.approx(1.0, abs=1e-5)
    assert calls[0] == 5  # the grid is one batch
    assert res.n_evaluations == len(res.history) <= 5 + 20
    assert all(v.lower <= p["x"] <= v.upper for p, _ in res.history)


def test_minimise_2d_log_variable_finds_the_minimum():
    calls = []
    vs = [Variable("a", 0.0, 1.0), Variable("c", 10.0, 1e4, log=True)]

    def f(a, c):
        return (a - 0.3) ** 2 + (math.log10(c) - 2.5) ** 2

    res = minimise(_batched(f, calls), vs, grid_points=5, max_refine_evals=80, xatol=1e-4)
    assert calls[0] == 25
    assert res.best["a"] == pytest.approx(0.3, abs=0.01)
    assert math.log10(res.best["c"]) == pytest.approx(2.5, abs=0.01)
    assert res.value < 1e-3


def test_minimise_keeps_to_the_box_and_reports_a_bound_optimum():
    v = Variable("x", 1.0, 2.0)
    res = minimise(_batched(lambda x: x, []), [v], grid_points=3, max_refine_evals=10)
    assert res.best["x"] == 1.0
    assert all(1.0 <= p["x"] <= 2.0 for p, _ in res.history)


def test_minimise_treats_non_finite_values_as_failures():
    v = Variable("x", 0.0, 1.0)
    res = minimise(_batched(lambda x: math.nan if x > 0.6 else (x - 0.4) ** 2, []), [v],
                   grid_points=6, max_refine_evals=10)
    assert res.best["x"] == pytest.approx(0.4, abs=0.01)
    assert max(val for _, val in res.history) == 1.0e6


@pytest.mark.parametrize("kw", [dict(lower=1.0, upper=1.0), dict(lower=0.0, upper=1.0, log=True),
                                dict(lower=0.0, upper=math.inf)])
def test_variable_rejects_a_bad_box(kw):
    with pytest.raises(ValueError, match="'x'"):
        Variable("x", **kw)


def test_variable_unit_map_round_trips():
    v = Variable("c", 100.0, 1e4, log=True)
    assert v.from_unit(0.5) == pytest.approx(1e3)
    assert v.to_unit(v.from_unit(0.3)) == pytest.approx(0.3)


# -- names -----------------------------------------------------------------------------------
def test_unknown_law_raises_naming_it_and_the_allowed_ones():
    with pytest.raises(ValueError, match="'skyhookk'.*skyhook"):
        tune("skyhookk")


def test_unknown_objective_raises_naming_it_and_the_allowed_ones():
    with pytest.raises(ValueError, match="'comfy'.*comfort.*road_holding.*balanced"):
        tune("skyhook", objective="comfy")


def test_cli_rejects_an_unknown_law_listing_the_allowed(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--laws", "skyhook", "nosuchlaw"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "nosuchlaw" in err and all(name in err for name in TUNED_LAWS)


def test_law_specs_make_their_class_and_reject_unknown_gains():
    assert set(TUNED_LAWS) <= set(LAWS)
    with pytest.raises(ValueError, match="c_sky_typo"):
        LAWS["skyhook"].make(c_sky_typo=1.0)
    assert isinstance(LAWS["skyhook"].make(c_sky_n_s_per_m=1000.0), SkyhookContinuous)


# -- objectives --------------------------------------------------------------------------------
def _baseline():
    m = [{"awk_rms_m_s2": 1.0, "tyre_load_rms_ratio": 0.30, "travel_m": 0.010},
         {"awk_rms_m_s2": 1.5, "tyre_load_rms_ratio": 0.25, "travel_m": 0.008},
         None]
    return Baseline("map", "travel_dynamic_rms_m", [0.3, 0.8, 1.6], m, 0.3, 0.8, 1.0, 0.25,
                    0.010)


def test_comfort_objective_penalises_travel_beyond_ten_percent():
    b = _baseline()
    ok = {"awk_rms_m_s2": 0.9, "tyre_load_rms_ratio": 0.3, "travel_m": 0.0109}
    assert b.objective("comfort", ok) == pytest.approx(0.9)
    over = dict(ok, travel_m=0.0120)  # 20 % over the reference: 10 % over the allowance
    assert b.objective("comfort", over) == pytest.approx(0.9 * (1 + 10 * 0.1))
    assert b.objective("comfort", over, penalty_weight=0.0) == pytest.approx(0.9)
    assert b.objective("comfort", None) == 1.0e6


def test_road_holding_and_balanced_objectives():
    b = _baseline()
    m = {"awk_rms_m_s2": 1.2, "tyre_load_rms_ratio": 0.275, "travel_m": 0.009}
    assert b.objective("road_holding", m) == pytest.approx(0.275)
    assert b.objective("balanced", m) == pytest.approx(0.5 * 1.2 + 0.5 * 0.275 / 0.25)
    assert b.objective("balanced", m, comfort_share=1.0) == pytest.approx(1.2)
    assert b.best_value("road_holding") == (0.8, 0.25)
    assert b.best_value("comfort") == (0.3, 1.0)
    with pytest.raises(ValueError, match="'x'"):
        b.objective("x", m)
    assert set(OBJECTIVES) == {"comfort", "road_holding", "balanced"}


def test_baseline_is_the_best_constant_current(scenario, baselines):
    b = baselines["linear"]
    awk = [m["awk_rms_m_s2"] for m in b.metrics]
    rh = [m["tyre_load_rms_ratio"] for m in b.metrics]
    assert b.comfort_current_a == b.currents_a[int(np.argmin(awk))]
    assert b.road_holding_current_a == b.currents_a[int(np.argmin(rh))]
    assert b.awk_ref_m_s2 == min(awk) and b.tyre_ref == min(rh)
    assert b.travel_metric in ("travel_dynamic_rms_m", "deflection_rms_m")


# -- tuning on the simulator -------------------------------------------------------------------
def test_tuned_passive_current_matches_a_brute_force_grid(scenario, passive_result):
    step = 0.05
    currents = np.round(np.arange(0.3, 1.6 + 1e-9, step), 3)
    res = evaluate([PassiveConstant(float(c)) for c in currents], scenario, SEEDS,
                   keep_series=False)
    rh = [res.table.value("tyre_load_rms_ratio", controller=f"passive_{c:.2f}A")
          for c in currents]
    k = int(np.argmin(rh))
    assert 0 < k < len(currents) - 1, "the toy optimum must be interior to test the search"
    r = passive_result
    assert abs(r.gains["current_a"] - currents[k]) <= step
    assert r.value <= rh[k] + 1e-9  # never worse than the brute-force grid's best
    assert r.n_evaluations <= 5 + 8 and len(r.history) == r.n_evaluations
    assert r.at_bounds == []


def test_search_stays_inside_its_bounds(passive_result):
    (v,) = passive_result.variables
    assert all(v["lower"] <= g["current_a"] <= v["upper"] for g, _ in passive_result.history)
    assert v["lower"] <= passive_result.gains["current_a"] <= v["upper"]


def test_two_variable_law_on_map_with_a_check_fidelity(scenario):
    sc = dataclasses.replace(scenario, fidelity="map")
    r = tune("sh_add", scenario=sc, seeds=SEEDS, fidelity="map", check_fidelity="linear",
             grid_points=3, max_refine_evals=3)
    box = {v["name"]: v for v in r.variables}
    assert set(box) == {"crossover_rad_s", "high_current_a"}
    for gains, _ in r.history:
        for name, v in box.items():
            assert v["lower"] - 1e-9 <= gains[name] <= v["upper"] + 1e-9
    assert set(r.values) == set(r.default_values) == set(r.baseline) == {"map", "linear"}
    assert r.value == pytest.approx(min(val for _, val in r.history), rel=1e-12)
    assert r.check_fidelity == "linear" and math.isfinite(r.check_value)


# -- the result and the gains file -----------------------------------------------------------
def test_tune_result_json_round_trip(tmp_path, passive_result):
    path = passive_result.save(tmp_path / "r.json")
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temp file left
    back = TuneResult.load(path)
    assert back == passive_result
    assert back.history[0][0] == passive_result.history[0][0]
    assert isinstance(back.history[0], tuple)
    d = json.loads(path.read_text())
    assert d["version"] and d["law"] == "passive" and d["objective"] == "road_holding"


def test_recorded_command_rebuilds_the_same_call(passive_result):
    tokens = shlex.split(passive_result.command)
    assert tokens[:3] == ["python", "-m", "controllers.tune"]
    a = build_parser().parse_args(tokens[3:])
    cfg = passive_result.config
    assert a.laws == ["passive"] and a.objective == "road_holding"
    assert a.seeds == list(SEEDS) and a.fidelity == "linear" and a.check_fidelity == "none"
    assert a.duration_s == cfg["scenario"]["duration_s"] == 2.0
    assert a.speed_m_s == 30.0 and a.discard_s == 0.5
    assert a.grid_points == cfg["grid_points"] and a.max_refine_evals == cfg["max_refine_evals"]


def test_cli_writes_the_gains_file_with_its_exact_command(tmp_path, capsys):
    out = tmp_path / "data" / "tuned.json"
    argv = ["--laws", "passive", "--objective", "road_holding", "--seeds", "0",
            "--duration-s", "2", "--discard-s", "0.5", "--speed-m-s", "30",
            "--fidelity", "linear", "--check-fidelity", "none", "--grid-points", "3",
            "--max-refine-evals", "2", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "[passive] grid of 3" in text and text.splitlines()[-2].startswith("passive")
    doc = json.loads(out.read_text())
    assert doc["command"] == shlex.join(["python", "-m", "controllers.tune", *argv])
    assert build_parser().parse_args(shlex.split(doc["command"])[3:]) == \
        build_parser().parse_args(argv)
    gains = load_tuned_gains(out)
    assert set(gains) == {"passive"} and 0.3 <= gains["passive"]["current_a"] <= 1.6
    assert doc["results"]["passive"]["gains"] == gains["passive"]


def test_load_tuned_gains_rejects_unknown_laws_and_keywords(tmp_path, passive_result):
    p = tmp_path / "g.json"
    save_tuned_gains([passive_result], p)
    doc = json.loads(p.read_text())
    doc["gains"]["sky_hook"] = {"c_sky_n_s_per_m": 1.0}
    p.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="'sky_hook'"):
        load_tuned_gains(p)
    del doc["gains"]["sky_hook"]
    doc["gains"]["skyhook"] = {"c_sky": 1.0}
    p.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="c_sky"):
        load_tuned_gains(p)
    with pytest.raises(FileNotFoundError):
        load_tuned_gains(tmp_path / "missing.json")
    p.write_text(json.dumps({"gains": {}}))
    with pytest.raises(ValueError, match="not a tuned-gains file"):
        load_tuned_gains(p)


def test_tuned_default_laws_override_only_the_tuned_ones(tmp_path, passive_result, scenario):
    base = {"skyhook": {"c_sky_n_s_per_m": 1234.0},
            "sh_add": {"crossover_rad_s": 30.0, "high_current_a": 1.1}}
    results = [dataclasses.replace(passive_result, law=k, gains=g) for k, g in base.items()]
    p = save_tuned_gains(results, tmp_path / "g.json")
    laws = {c.name: c for c in tuned_default_laws("oracle", p)}
    assert list(laws) == [c.name for c in default_laws("oracle")]
    env = scenario.make_env()
    assert laws["skyhook"].bind(env).c_sky_n_s_per_m == 1234.0
    sh = laws["sh_add"].bind(env)
    assert sh.crossover_rad_s == 30.0 and sh.high_current_a == 1.1
    assert laws["groundhook"].bind(env).c_gnd_n_s_per_m != 1234.0
    assert laws["add"].high_current_a is None


# -- the on-off current levels the tuner needs --------------------------------------------
def test_onoff_levels_are_the_given_currents(scenario):
    env = scenario.make_env()
    lo, hi = env.current_range_a
    c = ADD(high_current_a=1.0, low_current_a=0.5).bind(env)
    assert c.command({"body_acceleration": 2.0, "deflection_rate": 0.1}) == 1.0
    assert c.command({"body_acceleration": -2.0, "deflection_rate": 0.1}) == 0.5
    assert c.command({"body_acceleration": 2.0, "deflection_rate": 1e-5}) == 0.5
    d = ADD().bind(env)
    assert d.command({"body_acceleration": 2.0, "deflection_rate": 0.1}) == hi
    assert d.command({"body_acceleration": -2.0, "deflection_rate": 0.1}) == lo


@pytest.mark.parametrize("kw", [dict(high_current_a=0.2), dict(low_current_a=1.0,
                                                              high_current_a=0.9),
                                dict(high_current_a=5.0)])
def test_onoff_levels_outside_the_range_raise_at_bind(scenario, kw):
    env = scenario.make_env()
    with pytest.raises(ValueError, match="high_current_a"):
        MixedSHADD(**kw).bind(env)


def test_default_laws_carry_the_shipped_tuned_gains(scenario):
    """Issue 9 §3: the default laws use the gains the tuner found on this valve.

    The shipped file records the command that produced it; ``tuned=False`` gives the
    gains derived from the car and valve alone.
    """
    from controllers.tune import DEFAULT_GAINS_PATH

    data = json.loads(DEFAULT_GAINS_PATH.read_text())
    cmd = shlex.split(data["command"])
    assert cmd[:3] == ["python", "-m", "controllers.tune"]
    build_parser().parse_args(cmd[3:])  # re-runnable as recorded
    gains = load_tuned_gains()
    assert set(gains) >= {"skyhook", "groundhook", "hybrid", "add", "sh_add", "lqr"}
    env = scenario.make_env()
    tuned = {c.name: c for c in default_laws("oracle")}
    derived = {c.name: c for c in default_laws("oracle", tuned=False)}
    assert list(tuned) == list(derived)
    sky_t = tuned["skyhook"].bind(env).c_sky_n_s_per_m
    sky_d = derived["skyhook"].bind(env).c_sky_n_s_per_m
    assert sky_t == pytest.approx(gains["skyhook"]["c_sky_n_s_per_m"])
    assert sky_d == pytest.approx(2.0 * np.sqrt(20e3 * 400.0))  # 2 sqrt(k_s m_s)
    assert sky_t != pytest.approx(sky_d)
