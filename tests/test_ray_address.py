"""Ray addresses (issue 22 item 11): an ``--address`` where no cluster answers is one line
within a bounded wait, not a traceback or minutes of retries; without an address a new
local Ray is started, never a cluster another program left running.

Only loopback addresses; nothing here starts Ray (``ray.init`` is replaced where a test
gets that far).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controllers.executors import RayConnectionError, RayExecutor, make_executor, ray_cluster

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[1]
#: Nothing listens on port 1 of the loopback.
NOWHERE = "127.0.0.1:1"


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env["PYTHONPATH"] = str(ROOT)
    return env


@pytest.mark.parametrize("address", [NOWHERE, "localhost:1", "[::1]:1", "ray://127.0.0.1:1"])
def test_the_executor_factory_refuses_an_address_where_nothing_answers(address):
    t0 = time.monotonic()
    with pytest.raises(RayConnectionError) as e:
        make_executor("ray", address=address)
    assert time.monotonic() - t0 < ray_cluster.CONNECT_TIMEOUT_S + 5
    msg = str(e.value)
    assert msg.startswith(f"address {address!r}: no Ray cluster answers") and "\n" not in msg
    assert isinstance(e.value, ValueError)  # a bad value, for callers that catch those
    assert not ray.is_initialized()


@pytest.mark.parametrize("address", ["nonsense", "127.0.0.1", "127.0.0.1:0", "host:http"])
def test_an_address_that_is_not_host_port_is_refused(address):
    with pytest.raises(RayConnectionError, match="is not auto, HOST:PORT or ray://"):
        RayExecutor(address=address)


def test_the_wait_is_bounded_and_a_silent_address_times_out(monkeypatch):
    waits = []

    def silent(addr, timeout=None):
        waits.append(timeout)
        raise TimeoutError("timed out")

    monkeypatch.setattr(ray_cluster.socket, "create_connection", silent)
    with pytest.raises(RayConnectionError, match="no answer.*waited up to 2 s"):
        ray_cluster.check_address(NOWHERE, timeout_s=2.0)
    assert waits and all(0 < w <= 2.0 for w in waits)


def test_a_failing_ray_init_at_a_listening_address_is_one_line(monkeypatch):
    """Something listens but ray.init fails (not a Ray cluster, a token missing, ...): the
    error is one line naming the address, raised by connect() before any run."""
    calls = []

    def init(**kw):
        calls.append(kw)
        raise RuntimeError("the handshake failed\n  long internal detail")

    monkeypatch.setattr(ray, "init", init)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen()
        address = f"127.0.0.1:{srv.getsockname()[1]}"
        ex = RayExecutor(address=address)  # the port answers: accepted
        with pytest.raises(RayConnectionError) as e:
            ex.connect()
    assert str(e.value) == (f"address {address!r}: ray.init failed: RuntimeError: the "
                            "handshake failed")
    assert calls[0]["address"] == address


def test_without_an_address_a_new_local_ray_is_started(monkeypatch):
    """No address and RAY_ADDRESS unset: ray.init(address="local"), which never joins the
    cluster `ray start` left on this machine; RAY_ADDRESS set: Ray's own choice."""
    calls = []
    monkeypatch.setattr(ray, "init", lambda **kw: calls.append(kw))
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    RayExecutor(num_cpus=2).connect()
    assert calls[-1]["address"] == "local" and calls[-1]["num_cpus"] == 2
    monkeypatch.setenv("RAY_ADDRESS", NOWHERE)
    RayExecutor().connect()
    assert calls[-1]["address"] is None


def test_ces_bench_refuses_an_address_where_nothing_answers_in_one_line(tmp_path):
    code = "import sys; from controllers.report.cli import main; sys.exit(main())"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", code, "--executor", "ray", "--address",
                        NOWHERE, "--out", str(tmp_path / "report"), "--no-progress"],
                       capture_output=True, text=True, cwd=tmp_path, env=_env(),
                       timeout=120, check=False)
    wall = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"ces-bench: --address {NOWHERE}: no Ray cluster answers"), r.stderr
    assert "Traceback" not in r.stderr
    assert wall < ray_cluster.CONNECT_TIMEOUT_S + 20  # the imports included
    assert not (tmp_path / "report").exists()


@pytest.mark.parametrize("command", ["tune", "ces-train"])
def test_tune_and_ces_train_refuse_an_address_where_nothing_answers(tmp_path, capsys,
                                                                    command):
    if command == "tune":
        from controllers.tune.cli import main

        argv = ["--executor", "ray", "--address", NOWHERE, "--out", str(tmp_path / "g.json")]
        prefix = f"python -m controllers.tune: error: --address {NOWHERE}: "
    else:
        pytest.importorskip("stable_baselines3")
        from training.cli import main

        argv = ["train", "--algo", "ppo", "--executor", "ray", "--address", NOWHERE,
                "--out", str(tmp_path / "runs")]
        prefix = f"ces-train: --address {NOWHERE}: "
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(prefix + "no Ray cluster answers"), err
    assert list(tmp_path.iterdir()) == []  # nothing was written
