"""The ``ces-bench`` agent evaluation section (issue 21) and the report's tables (issue 23).

The section plays the shipped bundle ``training/agents/ppo-residual-s0`` on reserved test
roads by the protocol of ``ces-train evaluate`` (:mod:`controllers.evaluation`); here on
2 short ``map`` roads, so that it runs in seconds (the 20-road figures are in
``docs/report.md``).  Its paired changes are recomputed from its own per-road rows.  The
tables' rules (best cells, counts, one precision per quantity, the spread over road
seeds) are checked on a hand-made result whose numbers are known.
"""

import json
import math
from html import unescape
from pathlib import Path

import numpy as np
import pytest

from controllers.report import ConfigError, parse_config
from controllers.report.cli import main as bench_main
from controllers.report.output import executor_text
from controllers.report.runner import BenchResult
from controllers.report.tables import (
    best_names,
    index_spread,
    index_table_rows,
    scenario_table,
)

ROOT = Path(__file__).resolve().parents[1]
BUNDLE = ROOT / "training" / "agents" / "ppo-residual-s0"

#: The tiny set of tests/test_report.py with the shipped agent and a 2-road evaluation.
EVAL_YAML = f"""
title: tiny bench with an agent
seeds: [0]
processes: 1
scenarios:
  - name: C-25mps
    fidelity: map
    duration_s: 2.0
    discard_s: 0.5
    road: {{kind: iso8608, road_class: C, speed_m_s: 25.0}}
controllers: [passive_softest]
agents: ["{BUNDLE}"]
agent_evaluation: {{test_roads: 2, calibration_roads: 1, fidelity: map, duration_s: 2.3,
                    discard_s: 0.5, control_period_s: 0.005, roads: [C@20],
                    compare: [best_constant, "skyhook[sensors]"]}}
passive_sweep: {{currents_a: [1.6], reference_current_a: 0.3}}
frequency: {{enabled: false}}
"""


def tiny_raw() -> dict:
    import yaml

    return yaml.safe_load(EVAL_YAML)


@pytest.fixture(scope="module")
def eval_report(tmp_path_factory, bench_from_yaml):
    """``ces-bench --config eval.yaml --out DIR`` once; (dir, exit code, stdout)."""
    return bench_from_yaml(tmp_path_factory.mktemp("bench_eval"), EVAL_YAML, "eval.yaml")


def _ok(rows, controller):
    return {r["seed"]: r for r in rows if r["controller"] == controller and r["status"] == "ok"}


def test_agent_is_evaluated_on_reserved_roads_paired(eval_report):
    out, rc, stdout = eval_report
    assert rc == 0, stdout
    data = json.loads((out / "metrics.json").read_text())
    sec = data["agent_evaluation"]
    # reserved test roads 40000 on, calibration roads 30000 on; never the report's seeds
    assert sec["seeds"] == [40000, 40001] and sec["calibration_seeds"] == [30000]
    assert sec["claim"] is False and sec["claim_test_roads"] == 20
    (label, ev), = sec["agents"].items()
    agent = ev["agent"]["name"]
    rows = ev["rows"]
    assert {r["seed"] for r in rows} == {40000, 40001}
    assert not {r["seed"] for r in rows} & set(data["meta"]["seeds"])
    names = {r["controller"] for r in rows}
    assert names == {agent, "best_constant", "best_constant[calibrated]", "skyhook[sensors]"}
    # the best constant is the grid's best on these roads: no worse than the one searched
    # on the calibration roads (also on the grid), and played at its current
    best = _ok(rows, "best_constant")
    cal = _ok(rows, "best_constant[calibrated]")
    assert np.mean([best[s]["awk_rms_m_s2"] for s in best]) <= np.mean(
        [cal[s]["awk_rms_m_s2"] for s in cal]) + 1e-12
    for r in best.values():
        assert r["current_rms_a"] == pytest.approx(ev["best_constant_a"]["C-20mps"], rel=1e-6)
    # paired changes recomputed from the per-road rows: mean(agent) / mean(yardstick) - 1
    a = _ok(rows, agent)
    for ref, block in (("best_constant", ev["goal"]["C-20mps"]),
                       ("best_constant[calibrated]", ev["goal"]["calibrated"]["C-20mps"]),
                       ("skyhook[sensors]", ev["goal"]["vs_skyhook"]["C-20mps"])):
        y = _ok(rows, ref)
        for key, part in (("awk_rms_m_s2", "comfort"), ("tyre_load_rms_ratio", "tyre_load")):
            want = np.mean([a[s][key] for s in a]) / np.mean([y[s][key] for s in a]) - 1.0
            got = block[part]
            assert got["change"] == pytest.approx(want, rel=1e-9), (ref, key)
            assert got["low"] <= got["change"] <= got["high"] and got["roads"] == 2


def test_evaluation_section_is_shown_and_says_it_is_no_claim(eval_report):
    out, _, stdout = eval_report
    html = unescape((out / "index.html").read_text())
    md = (out / "report.md").read_text()
    for text in (html, md):
        assert "Agent evaluation on reserved test roads" in text
        assert "fewer than the protocol's 20: these figures are a quick look, not a claim" \
            in text
        assert "as `ces-train evaluate` prints it" in text
        assert "best constant, calibration roads" in text and "skyhook[sensors]" in text
        # the agent's rows of the report's own roads say so
        assert "[sensors] (1 report road)" in text
    assert "agent evaluation of ppo-" in stdout and "no claim" in stdout
    assert "goal against the best constant on the calibration roads" in stdout


@pytest.mark.parametrize("key, value, expected", [
    ("test_roads", 0, ["agent_evaluation.test_roads", "0", "[1, 10000]"]),
    ("calibration_roads", -1, ["agent_evaluation.calibration_roads", "[1, 10000]"]),
    ("roads", ["Z@20"], ["agent_evaluation.roads[0]", "'Z@20'", "CLASS@SPEED"]),
    ("roads", ["C@20"], ["45.5 m"]),  # with duration_s 2: 40 m of road
    ("compare", ["best_constant"], ["agent_evaluation.compare", "skyhook[sensors]"]),
    ("compare", ["best_constant", "skyhook[sensors]", "skyhok"], ["'skyhok'", "lqr"]),
    ("compare", "skyhook[sensors]", ["agent_evaluation.compare"]),
    ("fidelity", "fast", ["agent_evaluation.fidelity", "dynamic"]),
])
def test_evaluation_config_errors_name_the_key(key, value, expected):
    raw = tiny_raw()
    raw["agent_evaluation"][key] = value
    if value == ["C@20"]:
        raw["agent_evaluation"]["duration_s"] = 2.0
    with pytest.raises(ConfigError) as info:
        parse_config(raw)
    for part in expected:
        assert part in str(info.value), (part, str(info.value))


def test_test_roads_option(tmp_path, capsys):
    cfg = tmp_path / "eval.yaml"
    cfg.write_text(EVAL_YAML)
    rc = bench_main(["--config", str(cfg), "--test-roads", "0", "--out", str(tmp_path / "o")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--test-roads 0" in err and ">= 1" in err and "no claim" in err
    no_agent = tmp_path / "plain.yaml"
    no_agent.write_text(EVAL_YAML.replace(f'agents: ["{BUNDLE}"]', "agents: []"))
    rc = bench_main(["--config", str(no_agent), "--test-roads", "3", "--out",
                     str(tmp_path / "o")])
    assert rc == 2 and "no agent to evaluate" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    # the option reaches the section; the calibration roads follow it unless set
    from controllers.report import apply_overrides

    raw = tiny_raw()
    del raw["agent_evaluation"]["calibration_roads"]
    c = apply_overrides(parse_config(raw), test_roads=7)
    assert (c.agent_evaluation.test_roads, c.agent_evaluation.calibration_roads) == (7, 7)
    assert parse_config(tiny_raw()).agent_evaluation.calibration_roads == 1
    assert apply_overrides(parse_config(tiny_raw()), no_agent_evaluation=True
                           ).agent_evaluation.enabled is False
    # the default: the protocol's 20 roads, calibration as many, the goal's roads
    d = parse_config({"scenarios": tiny_raw()["scenarios"]}).agent_evaluation
    assert (d.test_roads, d.calibration_roads, d.roads) == (20, 20, ("C@20", "D@15"))
    assert d.is_claim and "skyhook[sensors]" in d.compare


# ---------------------------------------------------------------------------------------
# The tables, on a hand-made result
# ---------------------------------------------------------------------------------------
def test_best_names_ignore_ties_at_zero_and_all_equal():
    assert best_names({"a": 0.5, "b": 0.7}) == {"a"}
    assert best_names({"a": 0.5, "b": 0.5, "c": 0.7}) == {"a", "b"}  # a real tie
    assert best_names({"a": 0.0, "b": 0.0, "c": 0.3}) == set()  # a tie at zero: no rank
    assert best_names({"a": 0.0, "b": 0.3}) == {"a"}  # one zero is the best
    assert best_names({"a": 0.7, "b": 0.7}) == set()  # all alike: nothing is best
    assert best_names({"a": 0.70001, "b": 0.70004}) == set()  # they print alike
    assert best_names({"a": 0.4, "b": math.nan}) == set()  # one finite value
    assert best_names({"a": 0.004, "b": 0.001}, ".1f", 100.0) == {"b"}  # as printed
    assert best_names({"a": 0.0004, "b": 0.0001}, ".1f", 100.0) == set()  # both 0.0 %


def _hand_result() -> BenchResult:
    """Two laws and the reference on one ISO scenario, roads 0 and 1, known metrics."""
    raw = tiny_raw()
    raw["seeds"] = [0, 1]
    raw["agents"] = []
    raw["controllers"] = ["passive_softest", "skyhook"]
    cfg = parse_config(raw)
    metrics = {  # controller -> seed -> (awk, tyre load, travel, lift-offs, share < 10 %)
        "passive_softest": {0: (1.0, 0.4, 0.020, 0, 0.0), 1: (2.0, 0.6, 0.030, 2, 0.0)},
        "skyhook": {0: (0.8, 0.4, 0.010, 1, 0.0), 1: (1.8, 0.6, 0.020, 3, 0.0)},
        "sweep_0.30A": {0: (1.0, 0.4, 0.020, 0, 0.0), 1: (2.0, 0.6, 0.030, 2, 0.0)},
        "sweep_1.60A": {0: (3.0, 0.3, 0.005, 0, 0.0), 1: (4.0, 0.5, 0.006, 0, 0.0)},
    }
    rows = []
    for c, by_seed in metrics.items():
        for seed, (a, t, d, lift, share) in by_seed.items():
            rows.append({"group": "passive_sweep" if c.startswith("sweep") else "controller",
                         "controller": c, "scenario": "C-25mps", "seed": seed,
                         "status": "ok", "awk_rms_m_s2": a, "tyre_load_rms_ratio": t,
                         "travel_dynamic_rms_m": d, "liftoff_events": lift,
                         "tyre_share_below_10pct": share, "current_rms_a": 0.3})
    meta = {"n_runs": len(rows), "wall_s": {"runs": 1.0, "frequency": 0.0, "total": 1.0,
                                            "agent_evaluation": 0.0},
            "executor": {"name": "local", "workers": 2, "in_process": False}}
    return BenchResult(cfg, rows, {}, {}, {}, [], {}, {}, None, meta)


def test_index_spread_is_the_index_on_each_road_alone():
    res = _hand_result()
    # comfort on road 0: 0.8 / 1.0; on road 1: 1.8 / 2.0 -> range 0.8-0.9
    lo, hi, n = index_spread(res)["skyhook"]["comfort"]
    assert (lo, hi, n) == (pytest.approx(0.8), pytest.approx(0.9), 2)
    head, body, flags = index_table_rows(res)
    row = body[[r[0] for r in body].index("skyhook")]
    # index: 2.6 / 3.0 (ratio of the means over roads), 3 decimals, then the range
    assert row[head.index("comfort")] == "0.867 (0.800\u20130.900)"
    # road holding: every controller prints the same 1.000: nothing is highlighted
    j = head.index("road hold.")
    assert not any(f[j] for f in flags)
    assert row[j] == "1.000"  # its two ends print alike: no range shown


def test_scenario_tables_counts_precision_and_highlights():
    res = _hand_result()
    head, body, flags = scenario_table(res, "C-25mps", ["awk_rms_m_s2", "liftoff_events",
                                                         "tyre_share_below_10pct",
                                                         "travel_dynamic_rms_m"])
    rows = {r[0]: (r, f) for r, f in zip(body, flags, strict=True)}
    sky, sky_f = rows["skyhook"]
    soft, soft_f = rows["passive_softest"]
    assert head[2] == "lift-offs per road" and sky[2] == "1 / 3" and soft[2] == "0 / 2"
    # a tie at 0 % below 10 % of the static load is no best
    assert sky[3] == soft[3] == "0.0" and not sky_f[3] and not soft_f[3]
    # one precision per quantity: travel in mm with one decimal
    assert head[4] == "dyn. travel RMS [mm]" and sky[4] == "15.0" and soft[4] == "25.0"
    assert sky_f[1] and not soft_f[1] and sky[1] == "1.300"
    assert "sweep_0.30A (reference)" in rows


def test_header_is_words_not_a_dict():
    assert executor_text({"name": "local", "workers": 2, "in_process": False}) == \
        "local, 2 worker processes"
    assert executor_text({"name": "local", "workers": 1, "in_process": True}) == \
        "local, in this process"
    assert executor_text({"name": "ray", "address": "auto", "workers": 8,
                          "max_retries": 2}) == "Ray at auto, 8 workers"
    from controllers.report.output import run_facts

    facts = dict(run_facts(_hand_result()))
    assert facts["Executor"] == "local, 2 worker processes"
    assert facts["Road seeds"] == "0, 1" and facts["Failures"] == "none"
    assert not any("{" in v for v in facts.values())
