"""Shared fixtures: compile-once models, a private cache directory for valve maps, and
``ces-bench`` run in-process on a configuration text."""

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from ces_env.physics.reduction import steady_map
from ces_env.physics.valve import ValveModel, ValveParams


@pytest.fixture(scope="session")
def valve() -> ValveModel:
    """The default (coupled) valve; the first call compiles the numba code (cached)."""
    m = ValveModel()
    m.simulate(np.full(2, 1.0), 1e-4)
    return m


@pytest.fixture(scope="session")
def default_map(tmp_path_factory):
    """Steady p(Q, i) map of the default valve, made once per session in a temp cache."""
    return steady_map(ValveParams(), cache_dir=tmp_path_factory.mktemp("maps"))


@pytest.fixture(scope="session")
def bench_from_yaml():
    """``run(root, yaml_text, name)``: write the configuration to ``root/name``, run
    ``ces-bench --config root/name --out root/report --no-progress`` in this process and
    return ``(report dir, exit code, stdout)``."""
    from controllers.report.cli import main as bench_main

    def run(root: Path, yaml_text: str, name: str) -> tuple[Path, int, str]:
        cfg = root / name
        cfg.write_text(yaml_text)
        out = root / "report"
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = bench_main(["--config", str(cfg), "--out", str(out), "--no-progress"])
        return out, rc, buf.getvalue()

    return run
