"""SIGTERM is handled as Ctrl-C is by every command (issue 22 item 4): exit status 143 and
the one-line ``prog: terminated (SIGTERM)`` message instead of dying with -15.

Each command runs in a subprocess that is sent SIGTERM once it is working: ``ces-valve``
and ``ces-damper`` with their work replaced by a long sleep (what is tested is the
command's handling of the signal, not the bench), ``ces-train train`` for real (a tiny
PPO run that must leave an intact checkpoint), ``python -m controllers.tune`` for real
(the laws it finished are kept).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    env.pop("RAY_ADDRESS", None)
    return env


def _terminate_when(proc: subprocess.Popen, marker: str, timeout_s: float,
                    delay_s: float = 0.0) -> tuple[str, str]:
    """Wait for ``marker`` in the process's stdout, SIGTERM it after ``delay_s``; its
    (stdout, stderr)."""
    lines = []
    t_end = time.monotonic() + timeout_s
    try:
        while time.monotonic() < t_end:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if marker in line:
                time.sleep(delay_s)
                proc.send_signal(signal.SIGTERM)
                break
        else:
            pytest.fail(f"no {marker!r} within {timeout_s} s: {''.join(lines)}")
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return "".join(lines) + out, err


def _start(code: str, *args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-u", "-c", code, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=cwd, env=_env())


_SLOW_WORK = """
import sys, time
import {module} as m
def slow(*args, **kwargs):
    print("working", flush=True)
    time.sleep(60)
m.{function} = slow
from ces_env.tools.cli import {main}
sys.exit({main}(sys.argv[1:]))
"""


@pytest.mark.parametrize("module, function, main, argv", [
    ("ces_env.tools.flow_bench", "run_default_bench", "valve_main", ["bench"]),
    ("ces_env.tools.dyno", "run_default_dyno", "damper_main", ["dyno"]),
], ids=["ces-valve", "ces-damper"])
def test_sigterm_of_the_physics_tools_exits_143(tmp_path, module, function, main, argv):
    code = _SLOW_WORK.format(module=module, function=function, main=main)
    proc = _start(code, *argv, "--out", str(tmp_path / "out"), cwd=tmp_path)
    t0 = time.monotonic()
    _, err = _terminate_when(proc, "working", timeout_s=60)
    assert proc.returncode == 143, err
    prog = "ces-valve" if main == "valve_main" else "ces-damper"
    assert f"{prog}: terminated (SIGTERM)" in err and "Traceback" not in err, err
    assert time.monotonic() - t0 < 30


@pytest.mark.slow
def test_sigterm_of_ces_train_writes_an_intact_checkpoint_and_exits_143(tmp_path):
    """A PPO run sent SIGTERM while it learns checkpoints (as Ctrl-C does) and exits 143;
    the checkpoint's model loads and its state names the steps it holds."""
    out = tmp_path / "run"
    code = "import sys; from training.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = _start(code, "train", "--algo", "ppo", "--total-steps", "500000", "--set",
                  "n_steps=64", "batch_size=64", "n_epochs=1", "n_envs=1",
                  "env_kwargs.episode_duration_s=2.5", "--eval-freq", "0",
                  "--checkpoint-freq", "0", "--eval-episodes", "1", "--test-episodes", "1",
                  "--no-tensorboard", "--out", str(out), cwd=tmp_path)
    # the step-0 progress line comes right before learning starts
    text, err = _terminate_when(proc, "0/500,000", timeout_s=120, delay_s=2.0)
    assert proc.returncode == 143, (text, err)
    assert "ces-train: terminated (SIGTERM)" in err and "Traceback" not in err, err
    assert "terminated (SIGTERM) at" in text and "--resume" in text, text
    from stable_baselines3 import PPO

    from training.run import latest_checkpoint

    run_dir = out / "seed_0"
    ck = latest_checkpoint(run_dir)
    state = json.loads((ck / "state.json").read_text())
    assert state["timesteps"] > 0 and ck.name == f"step_{state['timesteps']:010d}"
    assert PPO.load(ck / "model.zip", device="cpu").num_timesteps == state["timesteps"]
    assert (ck / "vecnormalize.pkl").is_file()
    assert not (run_dir / "agent.json").exists()  # not finished: resumable, not kept
    assert not [p for p in ck.parent.iterdir() if p.name.endswith(".partial")]


@pytest.mark.slow
def test_sigterm_of_the_tuning_keeps_the_finished_laws_and_exits_143(tmp_path):
    """SIGTERM while the second law is searched: exit 143, the message says where the
    first law's gains are (the partial file beside --out), --out is not written."""
    out = tmp_path / "g.json"
    code = ("import sys; from controllers.tune.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    proc = _start(code, "--laws", "passive", "lqr", "--objective", "road_holding",
                  "--seeds", "0", "--duration-s", "5", "--discard-s", "0.5", "--speed-m-s",
                  "30", "--fidelity", "linear", "--check-fidelity", "none",
                  "--grid-points", "3", "--max-refine-evals", "2", "--out", str(out),
                  cwd=tmp_path)
    text, err = _terminate_when(proc, "[passive] done", timeout_s=120)
    assert proc.returncode == 143, (text, err)
    partial = tmp_path / "g.partial.json"
    assert err.strip() == (f"python -m controllers.tune: terminated (SIGTERM); the finished "
                           f"laws (passive) are in {partial}"), err
    from controllers.tune import load_tuned_gains

    assert set(load_tuned_gains(partial)) == {"passive"}
    assert not out.exists()
