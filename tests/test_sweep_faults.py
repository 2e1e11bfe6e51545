"""Crash-proof sweeps (issue 13): a dead worker costs only its own group, SystemExit in a
controller is a failed run, a SIGTERM of ``ces-bench`` leaves no worker behind, and stale
hidden directories of killed runs are cleaned up."""

from __future__ import annotations

import ctypes
import faulthandler
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controllers import PassiveConstant, Scenario, SkyhookOnOff, evaluate
from controllers.executors import LocalExecutor, TaskFailure, make_executor

#: Short, cheap scenario (map fidelity, 2 s at 25 m/s: 50 m of ISO road).
SC = Scenario(name="C-map", fidelity="map", duration_s=2.0, discard_s=0.5,
              road={"kind": "iso8608", "road_class": "C", "speed_m_s": 25.0})


class Dies(PassiveConstant):
    """A passive law whose process dies on given seeds: ``os._exit`` or a segfault."""

    def __init__(self, how: dict[int, str], marker: str | None = None, **kw) -> None:
        super().__init__(0.8, **kw)
        self.how = dict(how)
        self.marker = marker
        self.label = "dies"

    def reset(self, seed=None, obs=None, info=None) -> None:
        super().reset(seed=seed, obs=obs, info=info)
        what = self.how.get(int(seed))
        if what is None:
            return
        if self.marker is not None:  # die once only: the marker says it happened
            if os.path.exists(self.marker):
                return
            Path(self.marker).write_text("died once")
        if what == "exit":
            os._exit(3)
        elif what == "segfault":
            faulthandler.disable()  # no dump of every thread on the test's stderr
            ctypes.string_at(0)  # SIGSEGV
        elif what == "sys.exit":
            sys.exit(7)


def _rows(res):
    """The table without the timing column (which is the only one that may differ)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in res.table]


@pytest.fixture(scope="module")
def reference():
    """The serial run of the innocent laws (the values every other run must match)."""
    return evaluate({"soft": PassiveConstant("softest"), "sky": SkyhookOnOff()}, SC,
                    seeds=[0, 1, 2, 3], keep_series=False)


def test_dead_worker_costs_only_its_own_group(reference):
    ctrls = {"soft": PassiveConstant("softest"), "sky": SkyhookOnOff(),
             "dies": Dies({1: "exit", 2: "segfault"})}
    seen = []
    res = evaluate(ctrls, SC, seeds=[0, 1, 2, 3], processes=2, keep_series=False,
                   progress=lambda d, n, r: seen.append(d))
    assert seen == list(range(1, 13))  # every run reported, the crashed ones included
    rows = _rows(res)
    assert [(r["seed"], r["controller"]) for r in rows] == [
        (s, c) for s in range(4) for c in ("soft", "sky", "dies")]
    by = {(r["seed"], r["controller"]): r for r in rows}
    for seed, how in ((1, "exit code 3"), (2, "signal SIGSEGV")):
        for c in ("soft", "sky", "dies"):  # the whole group ran in the dead worker
            st = by[(seed, c)]["status"]
            assert st.startswith("error: WorkerCrashed") and how in st, st
    assert {(f.seed, f.controller) for f in res.failures} == {
        (s, c) for s in (1, 2) for c in ("soft", "sky", "dies")}
    # the innocent groups ran to the end, with exactly the serial run's values
    ref = {(r["seed"], r["controller"]): r for r in _rows(reference)}
    for seed in (0, 3):
        for c in ("soft", "sky"):
            assert by[(seed, c)] == ref[(seed, c)]
        assert by[(seed, "dies")]["status"] == "ok"


def test_a_crash_is_retried_when_asked(reference, tmp_path):
    marker = tmp_path / "died"
    ctrls = {"soft": PassiveConstant("softest"), "dies": Dies({2: "exit"}, str(marker))}
    res = evaluate(ctrls, SC, seeds=[1, 2], keep_series=False,
                   executor=LocalExecutor(2, max_retries=1))
    assert marker.exists()  # it did die once
    assert not res.failures and all(r["status"] == "ok" for r in res.table)
    ref = {(r["seed"], r["controller"]): r for r in _rows(reference)}
    assert [r for r in _rows(res) if r["controller"] == "soft"] == [ref[(1, "soft")],
                                                                     ref[(2, "soft")]]


@pytest.mark.parametrize("processes", [None, 2])
def test_system_exit_in_a_controller_is_a_failed_run(reference, processes):
    ctrls = {"soft": PassiveConstant("softest"), "dies": Dies({1: "sys.exit"})}
    res = evaluate(ctrls, SC, seeds=[0, 1], processes=processes, keep_series=False)
    by = {(r["seed"], r["controller"]): r for r in _rows(res)}
    assert by[(1, "dies")]["status"] == "error: SystemExit: 7"
    assert [(f.controller, f.seed) for f in res.failures] == [("dies", 1)]
    assert "SystemExit" in res.failures[0].traceback
    ref = {(r["seed"], r["controller"]): r for r in _rows(reference)}
    assert by[(0, "soft")] == ref[(0, "soft")] and by[(1, "soft")] == ref[(1, "soft")]
    assert by[(0, "dies")]["status"] == "ok"


def _boom(x):
    if x == 2:
        raise SystemExit("bye")
    if x == 3:
        os._exit(9)
    return x * 10


def test_local_executor_outcomes_in_task_order():
    outs = LocalExecutor(2).map_groups(_boom, [(k,) for k in range(6)])
    assert outs[:2] == [0, 10] and outs[4:] == [40, 50]
    assert isinstance(outs[2], TaskFailure) and outs[2].kind == "exception"
    assert outs[2].error == "SystemExit: bye"
    assert isinstance(outs[3], TaskFailure) and outs[3].kind == "crash"
    assert "exit code 9" in outs[3].error
    here = LocalExecutor(1).map_groups(_boom, [(0,), (1,), (2,)])
    assert here[:2] == [0, 10] and here[2].error == "SystemExit: bye"


def test_bad_executor_input_names_the_field():
    with pytest.raises(ValueError, match=r"executor: unknown value 'dask'.*'local', 'ray'"):
        make_executor("dask")
    with pytest.raises(ValueError, match=r"address: 'auto' needs executor='ray'"):
        make_executor("local", address="auto")
    with pytest.raises(ValueError, match="processes: -1"):
        LocalExecutor(-1)
    with pytest.raises(ValueError, match="executor: unknown value"):
        evaluate(PassiveConstant(), SC, seeds=[0], executor="threads")


# -- ces-bench: SIGTERM, and stale hidden directories ----------------------------------------
#: Enough work for a few seconds with 2 workers (the shipped laws on 10 s map roads).
SLOW_YAML = """
title: sigterm
seeds: [0, 1, 2, 3, 4, 5, 6, 7]
processes: 2
scenarios:
  - {name: C-20mps, fidelity: map, duration_s: 10.0, discard_s: 1.0,
     road: {kind: iso8608, road_class: C, speed_m_s: 20.0}}
controllers: [passive_softest, skyhook, groundhook]
passive_sweep: {currents_a: [1.6], reference_current_a: 0.3}
frequency: {enabled: false}
"""


def _children(pid: int) -> set[int]:
    """Child pids of ``pid`` (from /proc)."""
    out = set()
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            stat = (p / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid:
            out.add(int(p.name))
    return out


def _running(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is dead


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigterm_of_ces_bench_leaves_no_worker_and_no_partial_dir(tmp_path):
    cfg = tmp_path / "slow.yaml"
    cfg.write_text(SLOW_YAML)
    out = tmp_path / "report"
    stale = tmp_path / ".report.partial-stale1"  # left by an earlier SIGKILLed run
    stale.mkdir()
    (stale / "metrics.csv").write_text("half\n")
    code = "import sys; from controllers.report.cli import main; sys.exit(main())"
    proc = subprocess.Popen([sys.executable, "-c", code, "--config", str(cfg), "--out",
                             str(out), "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    workers: set[int] = set()
    t_end = time.monotonic() + 60
    try:
        while time.monotonic() < t_end and proc.poll() is None:
            workers |= _children(proc.pid)
            if len(workers) >= 2:
                break
            time.sleep(0.05)
        assert len(workers) >= 2, "ces-bench started no worker processes"
        time.sleep(0.3)  # the workers are busy with their runs
        workers |= _children(proc.pid)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    assert "terminated" in err
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_running(p) for p in workers):
        time.sleep(0.05)
    assert not [p for p in workers if _running(p)], "orphaned worker processes"
    assert not out.exists()
    assert not stale.exists()  # cleaned at the start of the run
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".report.")]


def test_stale_hidden_dirs_are_cleaned_and_a_moved_report_restored(tmp_path):
    from controllers.report.directory import report_dir_lock

    out = tmp_path / "report"
    (tmp_path / ".report.partial-abc").mkdir()
    old = tmp_path / ".report.old-12345"  # the previous report, moved aside by --overwrite
    old.mkdir()
    (old / "metrics.json").write_text("{}")
    other = tmp_path / ".other.partial-abc"  # another report's: not ours to touch
    other.mkdir()
    with report_dir_lock(out) as cleaned:
        assert sorted(p.name for p in cleaned) == [".report.old-12345",
                                                   ".report.partial-abc"]
        assert (out / "metrics.json").is_file()  # restored: out had gone
        # a second holder of the parent directory: cleaning is skipped, not forced
        (tmp_path / ".report.partial-def").mkdir()
        with report_dir_lock(out) as again:
            assert again == []
        assert (tmp_path / ".report.partial-def").exists()
    assert other.exists()
    with report_dir_lock(out) as cleaned:  # nobody else: the leftover goes
        assert [p.name for p in cleaned] == [".report.partial-def"]
