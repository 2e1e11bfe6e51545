"""``python -m controllers.tune`` refuses bad options in one line, writes where it is told
(never over the shipped gains unless asked) and never loses a finished search; a gains
file with bad values is refused naming the file, the law, the gain and the range (issue 22
item 5).

Cheap: the searches are the ``linear`` fidelity, 2 s episodes at 30 m/s, one seed, a grid
of 3 and 2 refinement evaluations (as tests/test_tune.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from controllers.tune import DEFAULT_GAINS_PATH, load_tuned_gains, main
from controllers.tune import cli as tune_cli

ROOT = Path(__file__).resolve().parents[1]
#: A tiny search that every bad-option case starts from (valid on its own).
TINY = ["--laws", "passive", "--objective", "road_holding", "--seeds", "0",
        "--duration-s", "2", "--discard-s", "0.5", "--speed-m-s", "30", "--fidelity",
        "linear", "--check-fidelity", "none", "--grid-points", "3", "--max-refine-evals",
        "2"]


def _with(base: list[str], **changes: list[str]) -> list[str]:
    """``base`` with the options in ``changes`` (``seeds=["-1"]``) replaced or added."""
    out, skip = [], False
    opts = {"--" + k.replace("_", "-"): v for k, v in changes.items()}
    for tok in base:
        if tok in opts:
            skip = True
            continue
        if skip and not tok.startswith("--"):
            continue
        skip = False
        out.append(tok)
    for k, v in opts.items():
        out += [k, *v]
    return out


BAD = [  # (changes, the option the message names)
    (dict(seeds=["-1"]), "--seeds"),
    (dict(seeds=["0", "0"]), "--seeds"),
    (dict(seeds=["2147483648"]), "--seeds"),
    (dict(duration_s=["nan"]), "--duration-s"),
    (dict(duration_s=["inf"]), "--duration-s"),
    (dict(duration_s=["0"]), "--duration-s"),
    (dict(duration_s=["-1"]), "--duration-s"),
    (dict(duration_s=["1e6"]), "--duration-s"),
    (dict(discard_s=["-0.5"]), "--discard-s"),
    (dict(discard_s=["2"]), "--discard-s"),  # = the duration: nothing measured
    (dict(discard_s=["nan"]), "--discard-s"),
    (dict(road_class=["Z"]), "--road-class"),
    (dict(speed_m_s=["0"]), "--speed-m-s"),
    (dict(speed_m_s=["nan"]), "--speed-m-s"),
    (dict(speed_m_s=["1"]), "--duration-s"),  # 2 m of road: ISO 8608 needs 45.5 m
    (dict(grid_points=["0"]), "--grid-points"),
    (dict(grid_points=["2"]), "--grid-points"),
    (dict(max_refine_evals=["-1"]), "--max-refine-evals"),
    (dict(penalty_weight=["-1"]), "--penalty-weight"),
    (dict(penalty_weight=["nan"]), "--penalty-weight"),
    (dict(comfort_share=["1.5"]), "--comfort-share"),
    (dict(processes=["0"]), "--processes"),
    (dict(search=["optuna"], trials=["0"]), "--trials"),
    (dict(search=["optuna"], trials_per_batch=["0"]), "--trials-per-batch"),
    (dict(search=["optuna"], search_seed=["-1"]), "--search-seed"),
    (dict(trials=["5"]), "--trials"),  # an Optuna option with the grid search
    (dict(address=["127.0.0.1:1"]), "--address"),  # without --executor ray
]


@pytest.mark.parametrize("changes, option", BAD,
                         ids=[" ".join(f"{k}={'_'.join(v)}" for k, v in c.items())
                              for c, _ in BAD])
def test_a_bad_option_is_one_line_naming_it_with_exit_2(tmp_path, capsys, changes, option):
    out = tmp_path / "g.json"
    rc = main(_with(TINY, **changes, out=[str(out)]))
    cap = capsys.readouterr()
    assert rc == 2, cap
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"python -m controllers.tune: error: {option} "), cap.err
    assert "Traceback" not in cap.err
    assert cap.out == "" and not out.exists()  # refused before anything ran


def test_a_bad_option_is_refused_without_a_traceback_in_a_subprocess(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "controllers.tune", "--seeds", "-1"],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120,
                       check=False)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == ("python -m controllers.tune: error: --seeds = -1 is outside "
                                "the allowed range [0, 2147483647] (an integer)")
    assert not (tmp_path / "results").exists()


# -- where the gains go ----------------------------------------------------------------------
def _under_a_file(d: Path) -> Path:
    (d / "file").write_text("x")
    return d / "file" / "g.json"


@pytest.mark.parametrize("make, problem", [
    (lambda d: d, "is a directory"),
    (lambda d: str(d) + os.sep, "is a directory"),
    (_under_a_file, "is not a directory"),
    (lambda d: "", "non-empty path"),
], ids=["directory", "trailing-separator", "under-a-file", "empty"])
def test_a_bad_out_path_is_refused_before_the_search(tmp_path, capsys, make, problem):
    out = make(tmp_path)
    assert main([*TINY, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m controllers.tune: error: --out ") and problem in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_an_unwritable_out_folder_is_refused_before_the_search(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main([*TINY, "--out", str(ro / "sub" / "g.json")]) == 2
    finally:
        ro.chmod(0o700)
    assert "no write permission" in capsys.readouterr().err


def test_the_default_out_is_a_results_file_not_the_shipped_one(tmp_path, monkeypatch,
                                                               capsys):
    shipped = DEFAULT_GAINS_PATH.read_bytes()
    monkeypatch.chdir(tmp_path)
    assert main(TINY) == 0
    out = tmp_path / "results" / "tune" / "tuned_gains.json"
    assert set(load_tuned_gains(out)) == {"passive"}
    assert f"wrote {tune_cli.DEFAULT_OUT}" in capsys.readouterr().out
    assert not (out.parent / "tuned_gains.partial.json").exists()  # removed at the end
    assert DEFAULT_GAINS_PATH.read_bytes() == shipped
    # an existing file is kept unless --overwrite is given
    before = out.read_bytes()
    assert main(TINY) == 2
    err = capsys.readouterr().err
    assert "--out = 'results/tune/tuned_gains.json' exists; pass --overwrite" in err
    assert out.read_bytes() == before
    assert main([*TINY, "--overwrite"]) == 0
    assert json.loads(out.read_text())["command"].endswith("--overwrite")


def test_the_shipped_file_is_refused_without_overwrite(capsys):
    shipped = DEFAULT_GAINS_PATH.read_bytes()
    assert main([*TINY, "--out", str(DEFAULT_GAINS_PATH)]) == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err
    assert DEFAULT_GAINS_PATH.read_bytes() == shipped


def test_a_finished_search_survives_a_failing_out(tmp_path, monkeypatch, capsys):
    """--out cannot be written at the end: the gains go to a fallback beside it, the
    message says where, exit status 1."""
    out = tmp_path / "g.json"
    real = tune_cli.save_tuned_gains

    def save(results, path, **kw):
        if Path(path) == out:
            raise PermissionError(13, "Permission denied", str(path))
        return real(results, path, **kw)

    monkeypatch.setattr(tune_cli, "save_tuned_gains", save)
    assert main([*TINY, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    fallback = [p for p in tmp_path.iterdir() if p.name.startswith("g.unsaved-")]
    assert len(fallback) == 1 and f"written to {fallback[0]} instead of {out}" in err
    assert set(load_tuned_gains(fallback[0])) == {"passive"}
    assert not out.exists()


def test_when_no_file_can_be_written_the_gains_are_printed(tmp_path, monkeypatch, capsys):
    def save(results, path, **kw):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(tune_cli, "save_tuned_gains", save)
    monkeypatch.chdir(tmp_path)
    assert main([*TINY, "--out", str(tmp_path / "g.json")]) == 1
    cap = capsys.readouterr()
    assert "the gains file follows on stdout" in cap.err
    start = cap.out.index("{\n")
    doc, _ = json.JSONDecoder().raw_decode(cap.out[start:])
    assert set(doc["gains"]) == {"passive"}


# -- the gains file's values -----------------------------------------------------------------
@pytest.mark.parametrize("law, gain, value, problem", [
    ("skyhook", "c_sky_n_s_per_m", -1000.0, "outside the allowed range (0.0, inf) N s/m"),
    ("skyhook", "c_sky_n_s_per_m", 0.0, "outside the allowed range (0.0, inf) N s/m"),
    ("groundhook", "c_gnd_n_s_per_m", "NaN", "must be finite"),
    ("hybrid", "alpha", 1.5, "outside the allowed range [0.0, 1.0]"),
    ("add", "high_current_a", "1.2", "is not a real number (got str"),
    ("lqr", "travel_weight", True, "is not a real number (got bool"),
    ("lqr", "road_holding_weight", None, "is not a real number (got NoneType"),
    ("sh_add", "crossover_rad_s", "Infinity", "must be finite"),
], ids=["negative", "zero", "nan", "alpha", "string", "bool", "null", "inf"])
def test_load_tuned_gains_refuses_bad_values_naming_file_law_gain_range(
        tmp_path, law, gain, value, problem):
    p = tmp_path / "g.json"
    shipped = json.loads(DEFAULT_GAINS_PATH.read_text())
    shipped["gains"][law][gain] = value
    text = json.dumps(shipped)
    for name in ("NaN", "Infinity"):  # JSON's non-standard forms, as json.dump writes them
        text = text.replace(f'"{name}"', name)
    p.write_text(text)
    with pytest.raises(ValueError) as e:
        load_tuned_gains(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: {law}.{gain} = ") and problem in msg, msg


@pytest.mark.parametrize("text, problem", [
    ("{not json", "not JSON"),
    ('{"format": "ces_env tuned gains v1", "gains": [1, 2]}', "'gains' must be a mapping"),
    ('{"format": "ces_env tuned gains v1", "gains": {"skyhook": 3}}', "must be a mapping"),
])
def test_load_tuned_gains_refuses_a_malformed_file_naming_it(tmp_path, text, problem):
    p = tmp_path / "g.json"
    p.write_text(text)
    with pytest.raises(ValueError, match=problem) as e:
        load_tuned_gains(p)
    assert str(e.value).startswith(str(p))


def test_the_shipped_gains_pass_the_checks():
    gains = load_tuned_gains()
    assert set(gains) == {"skyhook", "groundhook", "hybrid", "add", "sh_add", "lqr"}
