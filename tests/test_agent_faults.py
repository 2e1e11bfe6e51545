"""Agents that cannot take a report down, and runs that cannot hang it (issue 22, items 2
and 3).

An agent whose process segfaults or calls ``os._exit`` costs its own rows only: in
``ces-bench`` (its runs go to the worker processes like the laws', each agent in runs of
its own) and in ``ces-train evaluate`` (the agent plays on the laws' processes).  A run
that never returns is killed at its time limit (``--run-timeout``, ``run_timeout_s``)
and is a failed row that says so; every other row, and the report, is kept.  The faulty
agents are bundles of :mod:`fault_agents`; the crash tests run the command in a
subprocess (on the old code the crash ended the command: no report).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

import fault_agents  # noqa: E402 - after the skip: it imports stable-baselines3

from controllers import PassiveConstant, Scenario, SkyhookOnOff, evaluate  # noqa: E402
from controllers.executors import LocalExecutor, TaskFailure  # noqa: E402

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
#: One 2 s map scenario, one seed; a tiny variance gain (2 frequencies).
BENCH_YAML = """
title: agent faults
seeds: [0]
processes: 2
scenarios:
  - {name: C-25mps, fidelity: map, duration_s: 2.0, discard_s: 0.5,
     road: {kind: iso8608, road_class: C, speed_m_s: 25.0}}
controllers: [passive_softest]
passive_sweep: {currents_a: [1.6], reference_current_a: 0.3}
frequency: {fidelity: map, freq_hz: [0.5, 20.0], settle_s: 0.3, measure_s: 0.3}
agent_evaluation: {enabled: false}   # the report's rows are tested here, not the 20 roads
"""
#: The harness's scenario (as tests/test_sweep_faults.py).
SC = Scenario(name="C-map", fidelity="map", duration_s=2.0, discard_s=0.5,
              road={"kind": "iso8608", "road_class": "C", "speed_m_s": 25.0})


@pytest.fixture(scope="module")
def bundles(tmp_path_factory):
    """One bundle per fault of :data:`fault_agents.FAULTS` (``none``: a healthy agent)."""
    root = tmp_path_factory.mktemp("fault_bundles")
    # the subprocesses and their workers load the compiled map fidelity and the valve map
    # from the caches: compile and make them here first, once, so that a cold cache (a
    # fresh clone, where this file's tests run first) is not paid by every worker at once
    # under the subprocess timeout and the runs' time limits
    from ces_env.env.single import SemiActiveQuarterCarEnv

    warm = SemiActiveQuarterCarEnv(fidelity="map", episode_duration_s=0.01)
    warm.reset(seed=0)
    warm.step(warm.action_space.sample())
    warm.close()
    return {f: fault_agents.make_bundle(root / f, f) for f in fault_agents.FAULTS}


def _env() -> dict[str, str]:
    """The subprocesses import this checkout and :mod:`fault_agents`."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(TESTS),
                                         *filter(None, [env.get("PYTHONPATH")])])
    env.pop("RAY_ADDRESS", None)
    return env


def _command(module_main: str, args: list[str], cwd: Path, timeout: float = 240
             ) -> subprocess.CompletedProcess:
    code = f"import sys; from {module_main} import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                          text=True, cwd=cwd, env=_env(), timeout=timeout)


def _bench(tmp_path: Path, agents: list[Path], *extra: str) -> tuple[int, str, Path]:
    cfg = tmp_path / "bench.yaml"
    cfg.write_text(BENCH_YAML)
    out = tmp_path / "report"
    args = ["--config", str(cfg), "--out", str(out), "--no-progress", *extra]
    for a in agents:
        args += ["--agent", str(a)]
    p = _command("controllers.report.cli", args, tmp_path)
    return p.returncode, p.stdout + p.stderr, out


def _rows(out: Path) -> dict[str, dict]:
    data = json.loads((out / "metrics.json").read_text())
    rows = data["rows"] if isinstance(data, dict) else data
    return {r["controller"]: r for r in rows}


# -- ces-bench ---------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("fault, how", [("segfault", "signal SIGSEGV"),
                                        ("exit", "exit code 3")])
def test_bench_agent_that_dies_costs_only_its_own_rows(bundles, tmp_path, fault, how):
    args = [] if fault == "segfault" else ["--no-frequency"]
    rc, text, out = _bench(tmp_path, [bundles[fault], bundles["none"]], *args)
    assert rc == 1, text  # the report is written, some runs failed
    rows = _rows(out)
    bad = rows[f"fault-{fault}[sensors]"]
    assert bad["status"].startswith("error: WorkerCrashed") and how in bad["status"], bad
    # everyone else ran to the end: the laws, the sweep and the healthy agent
    for name in ("passive_softest", "sweep_1.60A", "sweep_0.30A", "fault-none[sensors]"):
        assert rows[name]["status"] == "ok", (name, rows[name]["status"])
    assert (out / "index.html").is_file()
    assert f"not ok: fault-{fault}[sensors] | C-25mps | seed 0: error: WorkerCrashed" in text
    if fault == "segfault":  # its variance gain too: failed, the others measured
        assert f"variance gain fault-{fault}[sensors] failed: WorkerCrashed" in text
        freq = json.loads((out / "metrics.json").read_text()).get("frequency", {})
        assert "fault-none[sensors]" in json.dumps(freq)


@pytest.mark.slow
def test_bench_agent_that_hangs_is_a_timed_out_row(bundles, tmp_path):
    t0 = time.monotonic()
    # 20 s: far above a healthy 2 s map run even on a loaded machine (a worker's start,
    # its imports and the cached kernels' load count against the limit)
    rc, text, out = _bench(tmp_path, [bundles["hang"]], "--no-frequency",
                           "--run-timeout", "20")
    assert rc == 1, text
    rows = _rows(out)
    st = rows["fault-hang[sensors]"]["status"]
    assert st.startswith("error: TimeLimitExceeded: exceeded the time limit of 20 s per "
                         "run"), st
    assert "was killed" in st
    assert rows["passive_softest"]["status"] == "ok"
    assert rows["sweep_1.60A"]["status"] == "ok"
    assert time.monotonic() - t0 < 120


def test_bench_refuses_a_bad_run_timeout(tmp_path, capsys):
    from controllers.report.cli import main

    for bad in ("0", "-2", "nan", "inf"):
        assert main(["--run-timeout", bad, "--out", str(tmp_path / "r")]) == 2
        assert "--run-timeout" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


# -- ces-train evaluate ------------------------------------------------------------------
def test_ces_train_evaluate_agent_that_dies_costs_only_its_own_rows(bundles, tmp_path):
    out = tmp_path / "ev"
    p = _command("training.cli", [
        "evaluate", str(bundles["segfault"]), "--fidelity", "map", "--duration", "2",
        "--discard", "0.5", "--road", "C@25", "--seeds", "20000", "--calibration-roads",
        "0", "--compare", "passive_softest", "--processes", "2", "--out", str(out)],
        tmp_path)
    assert p.returncode == 1, p.stdout + p.stderr
    ev = json.loads((out / "evaluation.json").read_text())
    rows = {r["controller"]: r for r in ev["rows"]}
    bad = rows["fault-segfault[sensors]"]["status"]
    assert bad.startswith("error: WorkerCrashed") and "SIGSEGV" in bad, bad
    assert rows["passive_softest"]["status"] == "ok"
    assert [f["controller"] for f in ev["failures"]] == ["fault-segfault[sensors]"]


# -- the harness -------------------------------------------------------------------------
class Hangs(PassiveConstant):
    """A passive law that never returns on the given seeds."""

    def __init__(self, seeds, **kw) -> None:
        super().__init__(0.8, **kw)
        self.hang_seeds = set(seeds)

    def reset(self, seed=None, obs=None, info=None) -> None:
        super().reset(seed=seed, obs=obs, info=info)
        if seed in self.hang_seeds:
            fault_agents.misbehave("hang")


def _table(res):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in res.table]


def test_evaluate_kills_a_run_over_its_time_limit():
    ctrls = {"soft": PassiveConstant("softest"), "sky": SkyhookOnOff(), "hangs": Hangs([1])}
    reference = evaluate({"soft": PassiveConstant("softest"), "sky": SkyhookOnOff()}, SC,
                         seeds=[0, 2], keep_series=False)
    t0 = time.monotonic()
    res = evaluate(ctrls, SC, seeds=[0, 1, 2], processes=2, keep_series=False,
                   run_timeout_s=2.0)
    assert time.monotonic() - t0 < 60
    by = {(r["seed"], r["controller"]): r for r in _table(res)}
    assert len(by) == 9
    for c in ctrls:  # the group of the hung run: killed at 3 runs x 2 s
        st = by[(1, c)]["status"]
        assert st.startswith("error: TimeLimitExceeded: exceeded the time limit of 2 s per "
                             "run (3 runs of this scenario and seed, 6 s in all"), st
    assert {(f.seed, f.controller) for f in res.failures} == {(1, c) for c in ctrls}
    ref = {(r["seed"], r["controller"]): r for r in _table(reference)}
    for seed in (0, 2):  # the other groups: exactly the serial values
        assert by[(seed, "soft")] == ref[(seed, "soft")]
        assert by[(seed, "sky")] == ref[(seed, "sky")]
        assert by[(seed, "hangs")]["status"] == "ok"


def test_evaluate_with_a_time_limit_isolates_an_agent_in_this_process_too(bundles):
    """processes None with a time limit: the runs go to one worker process, so a hung or
    dying agent costs its own rows and this process lives on."""
    from controllers.agent import load_agent

    hang = load_agent(bundles["hang"])
    dies = load_agent(bundles["exit"])
    res = evaluate({hang.name: hang}, SC, seeds=[0], keep_series=False, run_timeout_s=2.0)
    assert res.table.rows[0]["status"].startswith("error: TimeLimitExceeded"), res.table.rows
    res = evaluate({dies.name: dies}, SC, seeds=[0], keep_series=False, run_timeout_s=60)
    st = res.table.rows[0]["status"]
    assert st.startswith("error: WorkerCrashed") and "exit code 3" in st, st
    ok = load_agent(bundles["none"])
    here = evaluate({ok.name: ok}, SC, seeds=[0], keep_series=False)  # in this process
    there = evaluate({ok.name: ok}, SC, seeds=[0], keep_series=False, run_timeout_s=60)
    assert _table(here) == _table(there) and here.table.rows[0]["status"] == "ok"


def test_evaluate_refuses_a_bad_time_limit():
    for bad in (0, -1.0, float("nan"), True, "2"):
        with pytest.raises(ValueError, match=r"run_timeout_s = .* (must be|is not a real)"):
            evaluate(PassiveConstant(), SC, seeds=[0], run_timeout_s=bad)


# -- the executor ------------------------------------------------------------------------
def _nap(x: float) -> float:
    time.sleep(x)
    return x


def test_local_executor_kills_a_task_over_its_limit():
    t0 = time.monotonic()
    outs = LocalExecutor(2).map_groups(_nap, [(0.0,), (3600.0,), (0.1,)],
                                       timeout_s=[None, 1.0, 5.0])
    assert time.monotonic() - t0 < 30
    assert outs[0] == 0.0 and outs[2] == 0.1
    assert isinstance(outs[1], TaskFailure) and outs[1].kind == "timeout"
    assert outs[1].error.startswith("TimeLimitExceeded: the task ran over its time limit "
                                    "of 1 s; worker process ")
    # in this process a task cannot be stopped: with a limit it goes to one worker
    outs = LocalExecutor(1).map_groups(_nap, [(3600.0,), (0.0,)], timeout_s=1.0)
    assert outs[0].kind == "timeout" and outs[1] == 0.0
    with pytest.raises(ValueError, match="timeout_s"):
        LocalExecutor(2).map_groups(_nap, [(0.0,)], timeout_s=[1.0, 2.0])


# -- Ray -----------------------------------------------------------------------------------
def _descendants(pid: int) -> set[int]:
    """Every process under ``pid`` (from /proc), at this moment."""
    children: dict[int, list[int]] = {}
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(p.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _running(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.slow  # a Ray start and fresh workers that import torch: 30-50 s here
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_bench_on_ray_an_agent_that_hangs_leaves_no_helper_running(bundles, tmp_path):
    """On Ray the hung agent's task is cancelled (its worker killed) at the limit; the
    report is written and the Ray that ces-bench started is stopped, every process of it.
    (A dying agent on Ray is retried by Ray, 4 attempts in fresh workers that each import
    torch: too slow for here; the crash path is the laws' of tests/test_scale.py.)"""
    pytest.importorskip("ray")
    cfg = tmp_path / "bench.yaml"
    cfg.write_text(BENCH_YAML)
    out = tmp_path / "report"
    code = "import sys; from controllers.report.cli import main; sys.exit(main())"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "--config", str(cfg), "--out", str(out), "--no-progress",
         "--no-frequency", "--executor", "ray", "--processes", "2", "--run-timeout", "12",
         "--agent", str(bundles["hang"]), "--agent", str(bundles["none"])],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
        env=_env())
    seen: set[int] = set()
    t_end = time.monotonic() + 240
    try:
        while proc.poll() is None and time.monotonic() < t_end:
            seen |= _descendants(proc.pid)
            time.sleep(0.2)
        text, _ = proc.communicate(timeout=max(1.0, t_end - time.monotonic()))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, text
    rows = _rows(out)
    st = rows["fault-hang[sensors]"]["status"]
    assert st.startswith("error: TimeLimitExceeded: exceeded the time limit of 12 s"), st
    for name in ("passive_softest", "sweep_1.60A", "fault-none[sensors]"):
        assert rows[name]["status"] == "ok", (name, rows[name]["status"])
    assert len(seen) >= 3, "no Ray processes were seen"  # gcs, raylet, workers
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_running(p) for p in seen):
        time.sleep(0.2)
    assert not [p for p in seen if _running(p)], "Ray helper processes left running"
