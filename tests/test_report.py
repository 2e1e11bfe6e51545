"""The ``ces-bench`` report (issue 5 §3-5): end to end on a tiny set, bad input, safety.

The semi-active variance gain of a passive run against the transfer function is tested in
``tests/test_frequency.py``; here the report's files are parsed back and checked against
each other and against the runs.
"""

import base64
import csv
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from controllers.report import (
    DEFAULT_CONFIG_PATH,
    AgentSpec,
    ConfigError,
    ReportExistsError,
    known_controllers,
    load_config,
    make_agent_controller,
    parse_config,
    run_bench,
    write_report,
)
from controllers.report.cli import main as bench_main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

#: The tiny set: 2 laws, 1 short ISO scenario (map fidelity) with traces, 2 sweep currents.
TINY_YAML = """
title: tiny bench
seeds: [0]
processes: 1
scenarios:
  - name: C-25mps
    fidelity: map
    duration_s: 2.0
    discard_s: 0.5
    road: {kind: iso8608, road_class: C, speed_m_s: 25.0}
    traces: true
controllers:
  - passive_softest
  - {law: skyhook, name: sky4k, c_sky_n_s_per_m: 4000.0}
passive_sweep: {currents_a: [1.6], reference_current_a: 0.3}
frequency: {fidelity: map, freq_hz: [0.5, 4.0, 10.0, 20.0], settle_s: 0.3, measure_s: 0.3}
"""


def tiny_raw() -> dict:
    import yaml

    return yaml.safe_load(TINY_YAML)


@pytest.fixture(scope="module")
def cli_report(tmp_path_factory, bench_from_yaml):
    """``ces-bench --config tiny.yaml --out DIR`` run once; (dir, exit code, stdout)."""
    return bench_from_yaml(tmp_path_factory.mktemp("bench"), TINY_YAML, "tiny.yaml")


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_report_files_parse_back_and_agree(cli_report):
    out, rc, stdout = cli_report
    assert rc == 0, stdout
    for name in ("index.html", "report.md", "metrics.csv", "metrics.json", "config.json"):
        assert (out / name).is_file(), name
    pngs = sorted(out.glob("*.png"))
    names = {p.name for p in pngs}
    assert {"bars_indices.png", "bars_scenarios.png", "pareto.png",
            "pareto_travel.png", "traces_C-25mps.png", "variance_gain.png",
            "valve_pq_map.png"} <= names
    assert "indices_table.png" not in names  # the indices table is shown once, in HTML
    for p in pngs:
        assert p.read_bytes()[:8] == PNG_MAGIC, p
    # no temporary directory is left beside the report
    assert not [p for p in out.parent.iterdir() if ".partial-" in p.name or ".old-" in p.name]

    data = json.loads((out / "metrics.json").read_text())
    rows_csv = read_csv(out / "metrics.csv")
    rows_json = data["rows"]
    # 2 controllers + sweep {0.3 (reference), 1.6} A on 1 scenario x 1 seed
    assert len(rows_csv) == len(rows_json) == 4
    assert [r["controller"] for r in rows_json] == ["passive_softest", "sky4k", "sweep_0.30A",
                                                    "sweep_1.60A"]
    for rc_, rj in zip(rows_csv, rows_json, strict=True):
        assert (rc_["controller"], rc_["scenario"], int(rc_["seed"])) == (
            rj["controller"], rj["scenario"], rj["seed"])
        assert rj["status"] == "ok"
        for key in ("awk_rms_m_s2", "tyre_load_rms_ratio", "deflection_rms_m", "vdv_m_s175",
                    "current_rms_a"):
            assert float(rc_[key]) == pytest.approx(rj[key], rel=1e-12)
    by = {r["controller"]: r for r in rows_json}
    # the softest law and the 0.3 A sweep run are the same run: identical metrics
    assert by["passive_softest"]["awk_rms_m_s2"] == by["sweep_0.30A"]["awk_rms_m_s2"]
    assert by["sweep_1.60A"]["current_rms_a"] == pytest.approx(1.6, rel=1e-6)
    # indices recomputed from the rows (one scenario, one seed: a plain ratio)
    idx = data["indices"]
    ref = by["sweep_0.30A"]
    for name in ("passive_softest", "sky4k", "sweep_1.60A"):
        for key, metric in (("comfort", "awk_rms_m_s2"), ("road_holding", "tyre_load_rms_ratio"),
                            ("travel", "travel_dynamic_rms_m")):
            assert idx[name][key] == pytest.approx(by[name][metric] / ref[metric], rel=1e-12)
    assert idx["sweep_0.30A"]["J_comfort"] == pytest.approx(1.0)
    assert idx["passive_softest"]["J_road_holding"] == pytest.approx(1.0)
    assert idx["passive_softest"]["event_vdv"] is None  # no event scenario: NaN -> null
    assert idx["sweep_1.60A"]["comfort"] > 1.5  # the hardest setting is far less comfortable
    # best marks agree with the indices
    for key, best in data["best"].items():
        if key == "current_rms_a" or not best:
            continue
        vals = [idx[n][key] for n in ("passive_softest", "sky4k") if idx[n][key] is not None]
        assert min(vals) == pytest.approx(idx[best[0]][key])
    # reproducibility: versions, seeds, the full EnvConfig, controller parameters
    meta = data["meta"]
    assert meta["kind"] == "ces-bench report" and meta["seeds"] == [0]
    for pkg in ("ces-env", "numpy", "scipy", "gymnasium", "control", "numba"):
        assert meta["versions"][pkg] not in ("", None, "not installed"), pkg
    env = data["scenarios"][0]["env_config"]
    assert env["fidelity"] == "map" and env["episode_duration_s"] == 2.0
    assert env["road"]["road_class"] == "C" and env["road"]["speed_m_s"] == 25.0
    assert env["valve"]["solenoid"]["current_max_a"] == 1.6 and "damper" in env
    assert env["car_params"]["sprung_mass_kg"] > 0
    assert data["controllers"]["sky4k"]["c_sky_n_s_per_m"] == 4000.0
    assert data["controllers"]["sky4k"]["class"] == "SkyhookContinuous"
    # variance gains of both laws and the reference, one gain per frequency
    freq = data["frequency"]
    assert set(freq) == {"passive_softest", "sky4k", "sweep_0.30A"}
    for r in freq.values():
        assert r["freq_hz"] == [0.5, 4.0, 10.0, 20.0]
        assert all(g > 0 for g in r["gain"]["body_acceleration_m_s2"])
    # the resolved configuration reproduces the run's configuration
    again = load_config(out / "config.json")
    assert again.raw == json.loads((out / "config.json").read_text())
    assert [c.name for c in again.controllers] == ["passive_softest", "sky4k"]


def test_travel_index_is_the_dynamic_travel_ratio(cli_report, api_result):
    """``travel`` is the ratio of the dynamic travels (RMS of the deflection about its own
    mean), recomputed here from metrics.csv and from the kept time series."""
    out, _, _ = cli_report
    data = json.loads((out / "metrics.json").read_text())
    rows = {r["controller"]: r for r in read_csv(out / "metrics.csv")}
    ref = float(rows["sweep_0.30A"]["travel_dynamic_rms_m"])
    for name in ("passive_softest", "sky4k", "sweep_1.60A"):
        r = rows[name]
        assert data["indices"][name]["travel"] == pytest.approx(
            float(r["travel_dynamic_rms_m"]) / ref, rel=1e-12)
        # the ride height, the peaks and the usage of the damper's clearances are saved
        assert float(r["deflection_rms_m"]) ** 2 == pytest.approx(
            float(r["travel_dynamic_rms_m"]) ** 2 + float(r["ride_height_change_m"]) ** 2,
            rel=1e-9)
        damper = data["scenarios"][0]["env_config"]["damper"]
        assert float(r["travel_bump_usage"]) > 0.0
        for side in ("bump", "rebound"):
            assert float(r[f"travel_{side}_usage"]) == pytest.approx(
                float(r[f"travel_peak_{side}_m"]) / damper[f"{side}_clearance_m"], rel=1e-12)
        means = data["scenario_means"][name]["C-25mps"]
        assert means["ride_height_change_m"] == pytest.approx(float(r["ride_height_change_m"]))
        assert means["travel_bump_usage"] == pytest.approx(float(r["travel_bump_usage"]))
    # the tables and the legend say what travel is
    md = (out / "report.md").read_text()
    for text in ("ride-height change [mm]", "bump-travel usage [-]", "dyn. travel RMS [mm]",
                 "travel: dynamic travel, the RMS of the deflection about its own mean"):
        assert text in md, text
    assert "dynamic travel" in data["index_definitions"]["travel"]

    # from the time series: std of the deflection over the evaluated record
    res = api_result
    scen = res.config.scenarios[0]
    soft = res.series[("passive_softest", scen.name, 0)]
    sky = res.series[("sky4k", scen.name, 0)]
    i0 = int(round(scen.scenario.discard_s / (soft["t_s"][1] - soft["t_s"][0])))
    by = {r["controller"]: r for r in res.rows}
    # the softest law is the 0.3 A reference run (same road, same current)
    assert by["passive_softest"]["deflection_rms_m"] == by["sweep_0.30A"]["deflection_rms_m"]
    x_soft, x_sky = soft["deflection_m"][i0:], sky["deflection_m"][i0:]
    std_soft = math.sqrt(np.mean((x_soft - x_soft.mean()) ** 2))
    std_sky = math.sqrt(np.mean((x_sky - x_sky.mean()) ** 2))
    assert by["sky4k"]["travel_dynamic_rms_m"] == pytest.approx(std_sky, rel=1e-12)
    assert by["sky4k"]["ride_height_change_m"] == pytest.approx(x_sky.mean(), rel=1e-12)
    travel = res.indices()["sky4k"]["travel"]
    assert travel == pytest.approx(std_sky / std_soft, rel=1e-12)
    # ... which is not the ratio of the RMS deflections about the static ride height
    rms_ratio = math.sqrt(np.mean(x_sky**2) / np.mean(x_soft**2))
    assert travel != pytest.approx(rms_ratio, rel=1e-9)


def test_html_is_self_contained(cli_report):
    out, _, _ = cli_report
    text = (out / "index.html").read_text()
    imgs = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", text)
    assert len(imgs) == len(list(out.glob("*.png")))
    for b64 in imgs:
        assert base64.b64decode(b64)[:8] == PNG_MAGIC
    assert "http://" not in text and "https://" not in text and "<script" not in text
    assert "sky4k" in text and "C-25mps" in text
    md = (out / "report.md").read_text()
    for p in out.glob("*.png"):
        assert f"]({p.name})" in md, p.name


def test_terminal_summary(cli_report):
    _, _, stdout = cli_report
    lines = stdout.splitlines()
    table = [ln for ln in lines if ln.startswith(("passive_softest", "sky4k", "sweep_0.30A"))]
    assert len(table) == 3
    assert "*" in stdout and "wall time" in stdout
    ref = next(ln for ln in table if ln.startswith("sweep_0.30A"))
    assert ref.split()[2] == "1.000"  # the reference's comfort index


def test_existing_report_is_not_overwritten(cli_report, tmp_path, capsys):
    out, _, _ = cli_report
    before = (out / "metrics.json").read_bytes()
    rc = bench_main(["--config", str(out / "config.json"), "--out", str(out), "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "exists" in err and "--overwrite" in err
    assert (out / "metrics.json").read_bytes() == before
    # --overwrite never replaces a directory that is not a ces-bench report
    other = tmp_path / "not_a_report"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    rc = bench_main(["--config", str(out / "config.json"), "--out", str(other), "--overwrite",
                     "--no-progress"])
    assert rc == 2
    assert "not a ces-bench report" in capsys.readouterr().err
    assert (other / "thesis.tex").read_text() == "precious"


@pytest.fixture(scope="module")
def api_result(tmp_path_factory):
    """run_bench of the tiny set plus a fake trained agent (always the hardest action)."""

    class AlwaysHard:
        """An SB3-like policy in the normalised action space: always +1 (1.6 A)."""

        class action_space:  # noqa: N801 - mimics gymnasium.spaces.Box
            low = np.array([-1.0], np.float32)
            high = np.array([1.0], np.float32)

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.array([1.0], np.float32), state

    zip_path = tmp_path_factory.mktemp("agent") / "hard.zip"
    zip_path.write_bytes(b"")
    raw = tiny_raw()
    raw["frequency"]["enabled"] = False
    raw["agents"] = [{"path": str(zip_path), "name": "hard_agent"}]
    cfg = parse_config(raw)
    with pytest.warns(UserWarning, match="bare model, not a ces-train bundle"):
        return run_bench(cfg, agent_models={"hard_agent": (AlwaysHard(), "PPO")})


def test_agent_joins_the_report(api_result):
    rows = {r["controller"]: r for r in api_result.rows}
    assert rows["hard_agent"]["status"] == "ok"
    # normalised +1 is the hardest current; same road as the 1.6 A sweep run (CRN)
    assert rows["hard_agent"]["current_rms_a"] == pytest.approx(1.6, rel=1e-6)
    assert rows["hard_agent"]["awk_rms_m_s2"] == pytest.approx(
        rows["sweep_1.60A"]["awk_rms_m_s2"], rel=1e-6)
    assert api_result.controller_params["hard_agent"]["normalised_actions"] is True
    assert "hard_agent" in api_result.summary_text()
    # a model without an action space is refused, not read as amperes (issue 10)
    with pytest.raises(ConfigError, match="action space"):
        make_agent_controller(AgentSpec("x.zip", "a"), model=type(
            "P", (), {"predict": lambda self, o, deterministic=True: (np.zeros(1), None)})())


def test_interrupted_write_leaves_no_report(api_result, tmp_path, monkeypatch):
    import controllers.report.output as output

    out = tmp_path / "rep"

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(output, "write_html", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(api_result, out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # the temporary directory is gone too
    # an existing report survives a failed --overwrite intact
    monkeypatch.undo()
    write_report(api_result, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setattr(output, "write_html", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(api_result, out, overwrite=True)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]
    monkeypatch.undo()
    with pytest.raises(ReportExistsError, match="--overwrite"):
        write_report(api_result, out)
    write_report(api_result, out, overwrite=True)
    assert json.loads((out / "metrics.json").read_text())["meta"]["kind"] == "ces-bench report"


def test_report_marker_is_written_and_guards_overwrite(api_result, tmp_path):
    """Issue 13: the report writer marks its directory (a marker file listing the report's
    files), and --overwrite replaces only such a directory: a directory whose metrics.json
    merely contains the words "ces-bench report" used to be replaced, a user's files in it
    deleted."""
    from controllers.report.directory import REPORT_MARKER, REPORT_MARKER_SCHEMA

    out = write_report(api_result, tmp_path / "rep")
    marker = json.loads((out / REPORT_MARKER).read_text())
    assert marker["schema"] == REPORT_MARKER_SCHEMA and marker["kind"] == "ces-bench report"
    assert marker["files"] == sorted(p.name for p in out.iterdir() if p.name != REPORT_MARKER)
    assert {"metrics.json", "index.html", "config.json"} <= set(marker["files"])
    write_report(api_result, out, overwrite=True)  # a marked report is replaced
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ReportExistsError, match=r"notes\.txt"):
        write_report(api_result, out, overwrite=True)
    assert (out / "notes.txt").read_text() == "mine"
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "metrics.json").write_text(json.dumps({"meta": {"kind": "ces-bench report"}}))
    (fake / "thesis.tex").write_text("precious")
    with pytest.raises(ReportExistsError, match="not a ces-bench report"):
        write_report(api_result, fake, overwrite=True)
    assert (fake / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fake", "rep"]  # nothing left over


# ---------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------
def _with(path: list, value):
    raw = tiny_raw()
    d = raw
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    return raw


@pytest.mark.parametrize("path, value, expected", [
    (["scenarios", 0, "road", "road_class"], "Z",
     ["scenarios[0] (C-25mps)", "road_class", "'Z'", "'A'", "'H'"]),
    (["scenarios", 0, "fidelity"], "fast",
     ["scenarios[0] (C-25mps).fidelity", "'fast'", "dynamic", "map", "linear"]),
    (["scenarios", 0, "duraton_s"], 3.0, ["scenarios[0]", "'duraton_s'", "duration_s"]),
    (["scenarios", 0, "road", "speed"], 3.0, ["scenarios[0] (C-25mps).road", "'speed'",
                                              "speed_m_s"]),
    (["scenarios", 0, "road", "speed_m_s"], 99.0, ["EnvConfig.road.speed_m_s",
                                                     "[0.5, 60.0] m/s"]),
    (["scenarios", 0, "env"], {"car": "tank"}, ["scenarios[0]", "EnvConfig.car", "benchmark"]),
    (["scenarios", 0, "env"], {"fidelity": "map"}, ["scenarios[0] (C-25mps).env", "'fidelity'"]),
    (["scenarios", 0, "seeds"], [0, -1], ["scenarios[0] (C-25mps).seeds[1]", "-1"]),
    (["seedz"], [0], ["unknown key 'seedz'", "seeds"]),
    (["mode"], "psychic", ["mode", "'psychic'", "oracle", "sensors"]),
    (["passive_sweep", "currents_a"], [0.1], ["passive_sweep.currents_a[0]", "[0.3, 1.6]"]),
    (["frequency", "freq_hz"], [4.0, 1.0], ["frequency.freq_hz", "increasing"]),
    (["controllers", 1, "c_sky"], 1.0, ["controllers[1] (skyhook)", "'c_sky'",
                                         "c_sky_n_s_per_m"]),
    (["controllers", 1, "mode"], "x", ["controllers[1].mode", "oracle", "sensors"]),
])
def test_config_errors_name_the_key_and_allowed_values(path, value, expected):
    with pytest.raises(ConfigError) as info:
        parse_config(_with(path, value))
    msg = str(info.value)
    for part in expected:
        assert part in msg, (part, msg)


def test_unknown_controller_lists_the_known_ones(tmp_path, capsys):
    with pytest.raises(ConfigError) as info:
        parse_config(_with(["controllers", 0], "skyhok"))
    msg = str(info.value)
    assert "'skyhok'" in msg
    for name in ("skyhook", "skyhook_onoff", "groundhook", "hybrid", "add", "sh_add", "lqr",
                 "passive_softest", "default_laws"):
        assert name in msg
    cfg = tmp_path / "c.yaml"
    cfg.write_text(TINY_YAML)
    out = tmp_path / "never"
    rc = bench_main(["--config", str(cfg), "--controllers", "lqr", "skyhok", "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "'skyhok'" in err and all(n in err for n in known_controllers())
    assert not out.exists()


def test_file_errors(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenarios: [ {name: x, road: {kind: bump}\n")
    with pytest.raises(ConfigError, match="bad.yaml: not valid YAML"):
        load_config(bad)
    weird = tmp_path / "c.ini"
    weird.write_text("")
    with pytest.raises(ConfigError, match=r"\.yaml, \.yml, \.toml, \.json"):
        load_config(weird)
    typo = tmp_path / "typo.yaml"
    typo.write_text(TINY_YAML.replace("road_class: C", "road_class: Q"))
    rc = bench_main(["--config", str(typo), "--out", str(tmp_path / "o")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "typo.yaml" in err and "road_class" in err and "'Q'" in err
    rc = bench_main(["--config", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "cannot read" in capsys.readouterr().err
    good = tmp_path / "good.yaml"
    good.write_text(TINY_YAML)
    rc = bench_main(["--config", str(good), "--agent", str(tmp_path / "nope.zip"),
                     "--out", str(tmp_path / "o")])
    assert rc == 2 and "nope.zip" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_toml_equals_yaml(tmp_path):
    toml = tmp_path / "tiny.toml"
    toml.write_text("""
title = "tiny bench"
seeds = [0]
processes = 1
controllers = ["passive_softest", {law = "skyhook", name = "sky4k", c_sky_n_s_per_m = 4000.0}]
passive_sweep = {currents_a = [1.6], reference_current_a = 0.3}
frequency = {fidelity = "map", freq_hz = [0.5, 4.0, 10.0, 20.0], settle_s = 0.3, measure_s = 0.3}

[[scenarios]]
name = "C-25mps"
fidelity = "map"
duration_s = 2.0
discard_s = 0.5
traces = true
road = {kind = "iso8608", road_class = "C", speed_m_s = 25.0}
""")
    assert load_config(toml).raw == parse_config(tiny_raw()).raw


def test_default_set_is_the_issue_s():
    from controllers import default_laws

    cfg = load_config()
    assert cfg.source == str(DEFAULT_CONFIG_PATH)
    assert [c.name for c in cfg.controllers] == [c.name for c in default_laws()]
    # the default set carries the tuned gains of controllers.default_laws (issue 9 §3)
    from controllers.tune import load_tuned_gains

    params = {c.name: c.params for c in cfg.controllers}
    for law, gains in load_tuned_gains().items():
        assert params[law] == pytest.approx(gains), law
    iso = {(s.scenario.road["road_class"], s.scenario.road["speed_m_s"])
           for s in cfg.scenarios if s.road_kind == "iso8608"}
    assert {c for c, _ in iso} == {"B", "C", "D"} and len({v for _, v in iso}) == 2
    assert len(iso) == 6
    assert {s.road_kind for s in cfg.scenarios if s.is_event} == {"bump", "pothole"}
    assert cfg.frequency.enabled and cfg.frequency.fidelity == "map"
    assert len(cfg.sweep_currents_a) >= 5 and cfg.reference_current_a in cfg.sweep_currents_a
    assert math.isclose(cfg.reference_current_a, 0.3)


def test_report_directory_copy_is_self_contained(cli_report, tmp_path):
    """The report directory moved elsewhere still has everything (no absolute links)."""
    out, _, _ = cli_report
    moved = tmp_path / "moved"
    shutil.copytree(out, moved)
    md = (moved / "report.md").read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md):
        assert (moved / link).is_file(), link


def test_one_name_one_law_the_tuned_gains_by_name_everywhere():
    """Issue 21 §3: ``skyhook`` in a ces-bench file is the law ``ces-train evaluate`` and
    ``default_laws`` call ``skyhook`` (the tuned gains), for every tuned law and either
    mode; ``<law>_derived`` keeps the gains derived from the car (and its own name)."""
    import gymnasium as gym

    from controllers import default_laws
    from controllers.report.controller_specs import DERIVED_LAWS, parse_controllers
    from controllers.tune import TUNED_LAWS, load_tuned_gains
    from training.evaluate import compare_controllers

    env = gym.make("ces_env/SemiActiveQuarterCar-v1", fidelity="map")
    tuned = load_tuned_gains()
    assert set(DERIVED_LAWS) == {f"{n}_derived" for n in TUNED_LAWS}

    def gains(ctrl, law):
        ctrl.bind(env)  # the LQR keeps its weights in a dict
        return {k: getattr(ctrl, k) if hasattr(ctrl, k)
                else ctrl.weights[k.removesuffix("_weight")] for k in tuned[law]}

    for mode in ("oracle", "sensors"):
        by_default = {c.name: c for c in default_laws(mode)}
        for law in TUNED_LAWS:
            (spec,) = parse_controllers([law], mode)
            name = law if mode == "oracle" else f"{law}[sensors]"
            assert spec.name == name
            got = gains(spec.build(), law)
            assert got == pytest.approx(tuned[law])
            assert got == pytest.approx(gains(by_default[name], law))
            assert got == pytest.approx(gains(compare_controllers([name])[name], law))
            (d,) = parse_controllers([f"{law}_derived"], mode)
            assert d.name == f"{law}_derived" + ("" if mode == "oracle" else "[sensors]")
            derived = gains(d.build(), law)
            assert derived != pytest.approx(got)  # the derived defaults differ
    # a mapping fills only the gains it does not set
    (h,) = parse_controllers([{"law": "hybrid", "alpha": 0.5}], "oracle")
    assert h.params == {**tuned["hybrid"], "alpha": 0.5}
    # the body's critical damping, 2 sqrt(k_s m_s), for the derived skyhook
    (d,) = parse_controllers(["skyhook_derived"], "oracle")
    car = env.unwrapped.config.car_params
    c = d.build().bind(env).c_sky_n_s_per_m
    assert c == pytest.approx(2.0 * (car.spring_rate_n_per_m * car.sprung_mass_kg) ** 0.5)
