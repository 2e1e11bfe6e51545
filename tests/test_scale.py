"""Scale-out on Ray (issue 14): the same results as a local run, bit for bit, from
``evaluate``, ``ces-bench``, the gain search and ``ces-train --seeds``; a worker killed
mid-run is retried or reported without losing the others; the core package imports
without Ray.

One local Ray with 2 CPUs serves the module (started once, shut down after): a new one,
``ray.init(address="local")`` with ``RAY_ADDRESS`` unset, never a cluster another program
left running on this machine.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from test_sweep_faults import Dies

from controllers import (
    ClippedLQR,
    PassiveConstant,
    RayExecutor,
    Scenario,
    SkyhookOnOff,
    TaskFailure,
    evaluate,
)

SC = Scenario(name="C-map", fidelity="map", duration_s=2.0, discard_s=0.5,
              road={"kind": "iso8608", "road_class": "C", "speed_m_s": 25.0})

from test_report import TINY_YAML  # noqa: E402  (the same tiny set)


@pytest.fixture(scope="module")
def ray_local():
    """A new local Ray with 2 CPUs for the module (the executors use it and leave it up).

    ``address="local"`` starts one even when a cluster is running on this machine, and
    ``RAY_ADDRESS`` is unset meanwhile so nothing the tests start (a ``RayExecutor``
    without an address) joins another program's cluster.
    """
    import ray
    from ray import cloudpickle

    # The test modules are not importable on Ray's workers (pytest puts tests/ on this
    # process's path only): their controllers travel by value.
    for name in ("test_sweep_faults", __name__):
        cloudpickle.register_pickle_by_value(sys.modules[name])
    saved = os.environ.pop("RAY_ADDRESS", None)
    try:
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
        yield ray
    finally:
        ray.shutdown()
        if saved is not None:
            os.environ["RAY_ADDRESS"] = saved
        for name in ("test_sweep_faults", __name__):
            cloudpickle.unregister_pickle_by_value(sys.modules[name])


def _rows(res):
    """Rows without the per-run wall time (the only column that may differ)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in res.table]


def _laws():
    return {"soft": PassiveConstant("softest"), "sky": SkyhookOnOff(),
            "lqr": ClippedLQR()}


@pytest.fixture(scope="module")
def local_result():
    return evaluate(_laws(), SC, seeds=[0, 1, 2])


@pytest.mark.slow
def test_evaluate_on_ray_equals_local(ray_local, local_result):
    seen = []
    res = evaluate(_laws(), SC, seeds=[0, 1, 2], executor="ray",
                   progress=lambda d, n, r: seen.append(d))
    assert ray_local.is_initialized()  # the module's Ray: used, not shut down
    assert seen == list(range(1, 10))
    assert _rows(res) == _rows(local_result)  # same rows, same order, same bits
    assert not res.failures
    assert list(res.series) == list(local_result.series)
    for key, ser in res.series.items():
        for name, x in ser.items():
            np.testing.assert_array_equal(x, local_result.series[key][name])
            assert x.flags.writeable, (key, name)  # plain arrays, as a local run's
    two = evaluate(_laws(), SC, seeds=[0, 1, 2], processes=2, keep_series=False)
    assert _rows(two) == _rows(local_result)


@pytest.mark.slow
def test_ces_bench_on_ray_equals_local(ray_local, tmp_path):
    from ces_env.common.provenance import jsonable as _jsonable
    from controllers.report import parse_config, report_json, run_bench
    from controllers.report.cli import main as bench_main

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY_YAML)
    out = tmp_path / "report"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = bench_main(["--config", str(cfg), "--out", str(out), "--no-progress",
                         "--executor", "ray"])
    assert rc == 0, buf.getvalue()
    got = json.loads((out / "metrics.json").read_text())
    import yaml

    local = run_bench(parse_config(yaml.safe_load(TINY_YAML)))
    want = json.loads(json.dumps(_jsonable(report_json(local))))

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    assert strip(got["rows"]) == strip(want["rows"])
    assert got["frequency"] == want["frequency"] and got["indices"] == want["indices"]
    assert got["meta"]["executor"]["name"] == "ray"
    assert want["meta"]["executor"]["name"] == "local"


@pytest.mark.slow
def test_killed_ray_worker_is_retried_or_reported(ray_local, tmp_path, local_result):
    marker = tmp_path / "died"
    ref_soft = [r for r in _rows(local_result) if r["controller"] == "soft"]
    # dies once on seed 1: Ray reruns the task on a fresh worker, nothing is lost
    marker.write_text("")  # the local reference does not die
    ctrls = {"soft": PassiveConstant("softest"), "dies": Dies({1: "exit"}, str(marker))}
    ref = evaluate(ctrls, SC, seeds=[0, 1, 2], keep_series=False)
    marker.unlink()
    res = evaluate(ctrls, SC, seeds=[0, 1, 2], keep_series=False,
                   executor=RayExecutor(max_retries=1))
    assert marker.exists()  # a worker did die
    assert _rows(res) == _rows(ref) and not res.failures
    # dies every time on seed 1: reported as that group's error rows, the others kept
    ctrls = {"soft": PassiveConstant("softest"), "dies": Dies({1: "exit"})}
    res = evaluate(ctrls, SC, seeds=[0, 1, 2], keep_series=False,
                   executor=RayExecutor(max_retries=0))
    by = {(r["seed"], r["controller"]): r for r in _rows(res)}
    for c in ("soft", "dies"):
        assert by[(1, c)]["status"].startswith("error: "), by[(1, c)]["status"]
        assert "Crash" in by[(1, c)]["status"] or "died" in by[(1, c)]["status"]
    assert [by[(s, "soft")] for s in (0, 2)] == [ref_soft[0], ref_soft[2]]
    assert by[(0, "dies")]["status"] == by[(2, "dies")]["status"] == "ok"
    assert {(f.seed, f.controller) for f in res.failures} == {(1, "soft"), (1, "dies")}


def _square(x):
    if x == 3:
        raise SystemExit("no")
    return x * x


@pytest.mark.slow
def test_ray_executor_outcomes_in_task_order(ray_local):
    outs = RayExecutor().map_groups(_square, [(k,) for k in range(5)])
    assert outs[:3] == [0, 1, 4] and outs[4] == 16
    assert isinstance(outs[3], TaskFailure) and outs[3].error == "SystemExit: no"
    with pytest.raises(ValueError, match=r"num_cpus: 2 .*address='auto'"):
        RayExecutor(address="auto", num_cpus=2)


@pytest.mark.slow
def test_gain_search_on_ray_equals_local(ray_local):
    from controllers.tune import default_scenario, find_baseline, tune

    sc = dataclasses.replace(default_scenario(speed_m_s=30.0, duration_s=2.0, discard_s=0.5),
                             fidelity="linear")
    bases = {"linear": find_baseline(sc, [0])}
    kw = dict(scenario=sc, seeds=[0], objective="road_holding", fidelity="linear",
              check_fidelity=None, baselines=bases)
    loc = tune("passive", grid_points=3, max_refine_evals=2, **kw)
    ray_ = tune("passive", grid_points=3, max_refine_evals=2, executor=RayExecutor(), **kw)
    assert ray_.history == loc.history and ray_.gains == loc.gains
    pytest.importorskip("optuna")
    opt = [tune("passive", search="optuna", n_trials=6, trials_per_batch=3, executor=ex, **kw)
           for ex in (None, RayExecutor())]
    assert opt[0].history == opt[1].history and len(opt[0].history) == 6
    assert opt[0].gains == opt[1].gains
    assert opt[0].config["search"] == "optuna" and "--search optuna" in opt[0].command


@pytest.mark.slow
def test_train_seeds_on_ray_summary_equals_local(ray_local, tmp_path):
    from training.cli import main

    args = ["train", "--algo", "sac", "--seeds", "2", "--total-steps", "200", "--set",
            "learning_starts=100", "env_kwargs.episode_duration_s=2.5", "--eval-freq", "0",
            "--checkpoint-freq", "0", "--eval-episodes", "1", "--test-episodes", "1",
            "--no-tensorboard", "--no-progress"]
    summaries = []
    for where in ("local", "ray"):
        out = tmp_path / where
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = main([*args, "--out", str(out), "--executor", where])
        assert rc == 0, buf.getvalue()
        assert (out / "seed_0" / "agent.json").is_file()
        assert (out / "seed_1" / "agent.json").is_file()
        summaries.append(json.loads((out / "summary.json").read_text()))
    loc, ray_ = summaries
    timing = {"steps_per_s"}
    for a, b in zip(loc["runs"], ray_["runs"], strict=True):
        assert {k: v for k, v in a.items() if k not in timing} == \
            {k: v for k, v in b.items() if k not in timing}
    for k in loc["over_runs"]:
        if k not in timing:
            assert loc["over_runs"][k] == ray_["over_runs"][k], k


def test_core_package_imports_without_ray(tmp_path):
    """Ray blocked: the core package, the report, the CLIs and the executors import; the
    local executor works; asking for Ray says how to install it."""
    code = (
        "import importlib.abc, sys\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] == 'ray':\n"
        "            raise ImportError(f'{name} is blocked')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import ces_env, controllers, controllers.executors, controllers.tune\n"
        "import controllers.report, controllers.report.cli, training.cli\n"
        "from controllers import LocalExecutor, make_executor\n"
        "assert LocalExecutor(2).map_groups(divmod, [(7, 2), (9, 4)]) == [(3, 1), (2, 1)]\n"
        "try:\n"
        "    make_executor('ray')\n"
        "    sys.exit(3)\n"
        "except ImportError as exc:\n"
        "    assert 'pip install \"ces-env[scale]\"' in str(exc), exc\n"
        f"rc = controllers.report.cli.main(['--executor', 'ray', '--out', "
        f"{str(tmp_path / 'r')!r}])\n"
        "assert rc == 2, rc\n"
        "sys.exit(int('ray' in sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=False)
    assert r.returncode == 0, r.stderr
    assert 'pip install "ces-env[scale]"' in r.stderr
