"""Issue 23: the command lines' hygiene.

``--version`` on every command; a help text on every option of every (sub)command; one
spelling of the progress switch; a bad value blamed on the option that gave it, not on
the default file it overrode, in the command line's words (``--overwrite``, not
``overwrite=True``); the first-run compile notice decided from numba's cache index.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import sys
import tomllib
from pathlib import Path

import pytest

import ces_env
from ces_env.common import numba_cache

ROOT = Path(__file__).resolve().parents[1]


def _valve(argv):
    from ces_env.tools.cli import valve_main

    return valve_main(argv)


def _damper(argv):
    from ces_env.tools.cli import damper_main

    return damper_main(argv)


def _bench(argv):
    from controllers.report.cli import main

    return main(argv)


def _train(argv):
    from training.cli import main

    return main(argv)


def _tune(argv):
    from controllers.tune.cli import main

    return main(argv)


COMMANDS = {"ces-valve": _valve, "ces-damper": _damper, "ces-bench": _bench,
            "ces-train": _train, "python -m controllers.tune": _tune}


class _Captured(Exception):
    def __init__(self, parser):
        super().__init__()
        self.parser = parser


def _parser_of(main, monkeypatch) -> argparse.ArgumentParser:
    """The parser ``main`` builds (its ``parse_args`` is stopped before anything runs)."""
    def stop(self, args=None, namespace=None):
        raise _Captured(self)

    with monkeypatch.context() as m:
        m.setattr(argparse.ArgumentParser, "parse_args", stop)
        with pytest.raises(_Captured) as info:
            main([])
    return info.value.parser


def _walk(parser: argparse.ArgumentParser, name: str):
    """(command name, action) of every action of ``parser`` and its subcommands."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for pseudo in action._choices_actions:  # the subcommands' own help lines
                yield f"{name} {pseudo.dest}", pseudo
            for sub_name, sub in action.choices.items():
                yield from _walk(sub, f"{name} {sub_name}")
        else:
            yield name, action


@pytest.mark.parametrize("prog", list(COMMANDS))
def test_version_prints_the_package_version(prog, capsys):
    with pytest.raises(SystemExit) as info:
        COMMANDS[prog](["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"{prog} {ces_env.__version__}"


def test_the_version_is_the_distributions_else_the_checkouts(monkeypatch):
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    try:
        installed = importlib.metadata.version("ces-env")
    except importlib.metadata.PackageNotFoundError:
        installed = None
    assert ces_env._package_version() == (installed or project["version"])

    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    assert ces_env._package_version() == project["version"]  # the source checkout's


@pytest.mark.parametrize("prog", list(COMMANDS))
def test_every_option_of_every_subcommand_has_help(prog, monkeypatch):
    parser = _parser_of(COMMANDS[prog], monkeypatch)
    seen, missing = 0, []
    for where, action in _walk(parser, prog):
        if isinstance(action, argparse._HelpAction):
            continue
        seen += 1
        if not action.help or action.help == argparse.SUPPRESS:
            missing.append(f"{where}: {'/'.join(action.option_strings) or action.dest}")
    assert seen > 3, f"{prog}: the walk found only {seen} actions"
    assert not missing, missing


@pytest.mark.parametrize("prog, sub, default", [
    ("ces-bench", [], True), ("ces-train", ["train"], True),
    ("ces-train", ["evaluate", "BUNDLE"], False),
])
def test_one_progress_switch_in_both_spellings(prog, sub, default, monkeypatch):
    """``--progress`` / ``--no-progress`` everywhere; the old spellings (``ces-bench
    --no-progress``, ``ces-train train --no-progress``, ``ces-train evaluate
    --progress``) are halves of it, so old command lines still parse."""
    parser = _parser_of(COMMANDS[prog], monkeypatch)
    assert parser.parse_args(sub).progress is default
    assert parser.parse_args([*sub, "--progress"]).progress is True
    assert parser.parse_args([*sub, "--no-progress"]).progress is False


# ----------------------------------------------------------------------------------------
# Bad values blamed on their option
# ----------------------------------------------------------------------------------------
@pytest.fixture
def no_bench_run(monkeypatch):
    """ces-bench must refuse before it runs anything: a run fails the test at once."""
    import controllers.report

    def refuse(*args, **kwargs):
        raise AssertionError("ces-bench ran despite a bad option")

    monkeypatch.setattr(controllers.report, "run_and_write", refuse)


@pytest.mark.parametrize("args, expected", [
    (["--seeds", "-1"], "ces-bench: --seeds -1: seeds[0] = -1 is outside the allowed range"),
    (["--processes", "0"],  # was ignored (a falsy override), and the report ran
     "ces-bench: --processes 0: processes = 0 is outside the allowed range [1, "),
    (["--processes", "100000"], "ces-bench: --processes 100000: processes = 100000 is "),
    (["--controllers", "skyhook", "nosuch"],
     "ces-bench: --controllers skyhook nosuch: controllers[1]: unknown controller 'nosuch'"),
    (["--agent", str(ROOT / "docs")], f"ces-bench: --agent {ROOT / 'docs'}: "),
])
def test_ces_bench_blames_the_option_not_the_default_file(args, expected, tmp_path, capsys,
                                                          no_bench_run):
    rc = _bench([*args, "--out", str(tmp_path / "r"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(expected), err
    assert "bench_default.yaml" not in err
    assert not (tmp_path / "r").exists()


def test_a_bad_value_in_the_file_is_still_blamed_on_the_file(tmp_path, capsys, no_bench_run):
    cfg = tmp_path / "bench.yaml"
    cfg.write_text("seeds: [-1]\n")
    rc = _bench(["--config", str(cfg), "--out", str(tmp_path / "r"), "--processes", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(f"ces-bench: {cfg}: seeds[0] = -1 is outside"), err


@pytest.mark.parametrize("prog, argv", [
    ("ces-valve", ["bench"]), ("ces-damper", ["dyno"]), ("ces-bench", ["--no-progress"]),
])
def test_an_existing_output_directory_asks_for_the_option(prog, argv, tmp_path, capsys,
                                                         no_bench_run):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("x")
    assert COMMANDS[prog]([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"{prog}: --out {out} exists and is not empty; pass --overwrite to "
                   "replace its files, or choose another --out\n")
    assert (out / "mine.txt").read_text() == "x"
    assert COMMANDS[prog]([*argv, "--out", str(out / "mine.txt")]) == 2
    assert capsys.readouterr().err == f"{prog}: --out {out / 'mine.txt'} exists and is not " \
                                      "a directory\n"


@pytest.mark.parametrize("args, expected", [
    (["--currents", "0.5", "5"], "--currents[1] = 5.0 A is outside the allowed range "
                                 "[0.3, 1.6] A"),
    (["--velocities", "-1"], "--velocities[0] = -1.0 m/s is outside the allowed range"),
    (["--amplitude-mm", "0"], "--amplitude-mm = 0.0 is outside the allowed range "
                              "(0.0, 60.0] mm"),
    (["--amplitude-mm", "100"], "--amplitude-mm = 100.0 is outside the allowed range"),
    (["--settle-cycles", "-1"], "--settle-cycles = -1 must be an integer in [0, 50]"),
    (["--velocities", "0.0001"], "--velocities[0] = 0.0001 m/s is outside the allowed "
                                 "range [0.000628, 5] m/s: at --amplitude-mm 25 its"),
])
def test_ces_damper_names_its_options_not_the_api_arguments(args, expected, tmp_path, capsys):
    out = tmp_path / "dyno"
    assert _damper(["dyno", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ces-damper: {expected}"), err
    for api in ("currents_a", "velocities_m_s", "amplitude_m", "settle_cycles",
                "control_period_s", "compiling"):
        assert api not in err, err
    assert not out.exists()


def test_ces_train_blames_the_set_item_and_the_env_id_option(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    for item, expected in (("n_envs=0", "n_envs = 0 is outside the allowed range [1, "),
                           ("learning_rate=-1", "learning_rate = -1 is outside the allowed")):
        rc = _train(["train", "--algo", "sac", "--set", item, "--out", str(out),
                     "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2 and err.startswith(f"ces-train: --set {item}: {expected}"), err
        assert err.rstrip().endswith("sac.yml [ces_env/SemiActiveQuarterCar-Comfort-v1])")
    rc = _train(["train", "--env-id", "NoSuch-v0", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("ces-train: --env-id NoSuch-v0: "), err
    assert "no entry for env id 'NoSuch-v0'" in err
    assert not out.exists()


def test_ces_train_trains_the_current_id_of_a_deprecated_one(tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    import training.run

    got = {}

    def fake_train(algo, env_id, out, **kwargs):
        got.update(algo=algo, env_id=env_id)

    monkeypatch.setattr(training.run, "train", fake_train)
    old = "ces_env/SemiActiveQuarterCar-Comfort-v0"
    assert _train(["train", "--env-id", old, "--out", str(tmp_path / "r")]) == 0
    assert got["env_id"] == ces_env.TASK_IDS["Comfort"]
    err = capsys.readouterr().err
    assert f"ces-train: --env-id {old} is deprecated: training {got['env_id']}" in err


# ----------------------------------------------------------------------------------------
# The compile notice
# ----------------------------------------------------------------------------------------
KERNEL_SOURCE = '''
import numba


@numba.njit(cache=True)
def plus_one(x):
    return x + 1
'''


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_cold_and_warm_are_told_from_the_cache_index(tmp_path, monkeypatch):
    """A private NUMBA_CACHE_DIR and a one-line kernel: cold before its first call, warm
    after it, cold again when its source changes (numba's own staleness rule)."""
    import numba

    cache = tmp_path / "cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache))
    src = tmp_path / "tiny_kernel.py"
    src.write_text(KERNEL_SOURCE)
    mod = _load(src, "tiny_kernel_a")
    assert numba_cache.cached_overloads(mod.plus_one) == 0
    assert numba_cache.cache_is_cold([mod.plus_one])
    assert mod.plus_one(1) == 2  # compiles (a trivial function) and writes the index
    assert list(cache.rglob("tiny_kernel.plus_one-*.nbi"))  # under NUMBA_CACHE_DIR
    assert numba_cache.cached_overloads(mod.plus_one) == 1
    assert not numba_cache.cache_is_cold([mod.plus_one])
    assert numba_cache.cached_overloads(_load(src, "tiny_kernel_b").plus_one) == 1
    src.write_text(KERNEL_SOURCE + "\n# changed\n")  # another size: the index is stale
    assert numba_cache.cache_is_cold([_load(src, "tiny_kernel_c").plus_one])
    # what is not a caching dispatcher cannot be told: never "cold"
    assert numba_cache.cached_overloads(len) is None
    assert not numba_cache.cache_is_cold([len, None])


def test_the_notice_is_printed_once_and_only_when_cold(monkeypatch, capsys):
    class Fake:
        def __init__(self, n):
            self.n = n

    monkeypatch.setattr(numba_cache, "cached_overloads", lambda d: d.n)
    monkeypatch.setattr(numba_cache, "_NOTICE_PRINTED", False)
    assert not numba_cache.compile_notice("ces-x", [Fake(1), Fake(2)], "2")  # warm
    assert capsys.readouterr().err == ""
    assert numba_cache.compile_notice("ces-x", [Fake(1), Fake(0)], "2")
    assert capsys.readouterr().err == ("ces-x: compiling the numba kernels (first run only, "
                                       "about 2 min; cached after) ...\n")
    assert not numba_cache.compile_notice("ces-x", [Fake(0)], "2")  # once per process
    assert capsys.readouterr().err == ""


def test_the_commands_watch_real_caching_kernels():
    """The kernels the commands look at are ``cache=True`` dispatchers whose index can be
    read (a renamed kernel or a numba whose internals moved would make the notice
    silent: this fails instead)."""
    from ces_env.env.shell import shell_step
    from ces_env.physics import system_kernel
    from ces_env.physics.valve.kernel import valve_rhs, valve_run

    for d in (valve_run, valve_rhs, shell_step, system_kernel.step_dynamic,
              system_kernel.step_map, system_kernel.step_linear):
        assert numba_cache.cached_overloads(d) is not None, d


def test_a_cold_cache_is_announced_before_the_run(monkeypatch, tmp_path, capsys):
    """ces-valve on a cache made to look cold: the line comes before any output."""
    import ces_env.tools.flow_bench as fb

    monkeypatch.setattr(numba_cache, "cached_overloads", lambda d: 0)
    monkeypatch.setattr(numba_cache, "_NOTICE_PRINTED", False)

    def stop(*args, **kwargs):
        print("RUN", file=sys.stderr)
        raise KeyboardInterrupt

    monkeypatch.setattr(fb, "run_default_bench", stop)
    assert _valve(["bench", "--out", str(tmp_path / "v")]) == 130
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("ces-valve: compiling the numba kernels (first run only, about")
    assert err[1] == "RUN"
