"""The virtual flow bench and the ces-valve command, end to end."""

import csv
import json

import numpy as np
import pytest

from ces_env.physics.reduction import SteadyMap, params_hash, steady_map
from ces_env.physics.valve import LPM, ValveParams
from ces_env.tools.cli import valve_main
from ces_env.tools.flow_bench import sawtooth_bench


def test_sawtooth_family_is_ordered_by_current():
    res = sawtooth_bench(ramp_s=0.2)
    # once the main stage has cracked and closed onto its pilot: on this fast ramp (40
    # L/min in 0.2 s from rest) the balanced main poppet of the hard settings is first
    # blown open by the pressure rise and needs about 25 ms (5 L/min) to close onto the
    # pilot pressure; the steady map (tests/test_valve.py) is ordered from 1 L/min
    above = res.q_lpm >= 6.0
    assert np.all(np.diff(res.dp_bar[:, above], axis=0) > 0.0)
    pilot = sawtooth_bench(pilot_only=True, q_max_lpm=3.0, ramp_s=0.2)
    assert np.all(np.diff(pilot.dp_bar[:, pilot.q_lpm >= 0.5], axis=0) > 0.0)


def test_steady_map_is_cached_and_keyed_by_parameters(tmp_path):
    grid = dict(currents_a=(0.5, 1.5), q_lpm=(0.0, 5.0, 20.0), cache_dir=tmp_path)
    a = steady_map(ValveParams(), **grid)
    files = list(tmp_path.glob("valve_map_*.npz"))
    assert len(files) == 1
    b = steady_map(ValveParams(), **grid)
    np.testing.assert_array_equal(a.dp_pa, b.dp_pa)
    assert SteadyMap.load(files[0]).params_hash == a.params_hash
    other = ValveParams().replace(pilot={"shim_preload_n": 1.0})
    assert params_hash(other) != params_hash(ValveParams())
    c = steady_map(other, **grid)
    assert len(list(tmp_path.glob("valve_map_*.npz"))) == 2
    assert not np.array_equal(a.dp_pa, c.dp_pa)
    # interpolation reproduces the grid points
    assert a.pressure_drop(5 * LPM, 1.5) == pytest.approx(a.dp_pa[1, 1])


def test_ces_valve_bench_writes_files_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "bench"
    assert valve_main(["bench", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "dp @ 10 L/min" in text and "t63" in text
    for name in ("pq_full_valve.csv", "pq_full_valve.png", "pq_pilot_stage.csv",
                 "pq_pilot_stage.png", "step_response.csv", "step_response.png",
                 "steady_map.csv", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob("*.part*"))
    with open(out / "pq_full_valve.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0] == "q_lpm" and len(rows) == 42
    summary = json.loads((out / "summary.json").read_text())
    assert summary["step_up_t63_ms"] <= 10.0
    assert summary["dp_bar_at_10_lpm"] == sorted(summary["dp_bar_at_10_lpm"])
    assert (out / "pq_full_valve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second run into the same directory is refused without --overwrite
    assert valve_main(["bench", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
