"""Flow tables: limits of the pilot flow law, file formats, validation."""

import json
import math

import numpy as np
import pytest

from ces_env.physics import tables
from ces_env.physics.valve import (
    DEFAULT_MAIN_TABLE_CSV,
    DEFAULT_PILOT_TABLE_CSV,
    Oil,
    PilotStage,
    ValveParams,
    make_default_tables,
)

OIL = Oil()
PILOT = PilotStage()


def table_flow(tab, x, dp):
    """Paper eq. 3, Q = Kq(x) dp^n(x), from a table with q_ref = Kq dp_ref^n."""
    q_ref = np.interp(x, tab.x_m, tab.columns["q_ref_m3_s"])
    n = np.interp(x, tab.x_m, tab.columns["n"])
    return q_ref * (dp / tables.PILOT_DP_REF_PA) ** n


def poiseuille(x, dp):
    """Paper eq. 4 written out here independently: radial flow between parallel discs."""
    mu = OIL.density_kg_m3 * OIL.kinematic_viscosity_m2_s
    r1, r2 = PILOT.seat_radius_m, PILOT.overlap_outer_radius_m
    return math.pi * x**3 * dp / (6.0 * mu * math.log(r2 / r1))


@pytest.mark.parametrize("x", [1e-6, 3e-6, 6e-6])
@pytest.mark.parametrize("dp", [2e5, 1e6, 1e7])
def test_coupled_pilot_law_is_laminar_poiseuille_at_small_openings(x, dp):
    pt, _ = ValveParams().tables()
    assert np.interp(x, pt.x_m, pt.columns["n"]) == pytest.approx(1.0, abs=0.01)
    assert table_flow(pt, x, dp) == pytest.approx(poiseuille(x, dp), rel=0.03)


def test_coupled_pilot_law_is_turbulent_square_root_at_full_stroke():
    pt, _ = ValveParams().tables()
    x = PILOT.max_stroke_m
    assert pt.columns["n"][-1] == pytest.approx(0.5, abs=0.02)
    ratio = table_flow(pt, x, 4e6) / table_flow(pt, x, 1e6)
    assert ratio == pytest.approx(2.0, rel=0.03)  # Q ~ sqrt(dp)
    # and close to a sharp-edged orifice of the gap area with Cd 0.7
    orifice = 0.7 * 2 * math.pi * PILOT.seat_radius_m * x * math.sqrt(2 * 1e6 / OIL.density_kg_m3)
    assert table_flow(pt, x, 1e6) == pytest.approx(orifice, rel=0.1)


def test_flow_exponent_falls_monotonically_from_laminar_to_turbulent():
    pt, _ = ValveParams().tables()
    n = pt.columns["n"]
    assert np.all(np.diff(n) <= 1e-6)  # up to the least-squares fit's noise
    assert n[0] == 1.0 and n[-1] < 0.52


def test_effective_area_shape_like_paper_fig18():
    pt, _ = ValveParams().tables()
    a = pt.columns["a_eff_m2"]
    seat = math.pi * PILOT.seat_radius_m**2
    # at the smallest openings upstream pressure enters the gap: A* above the seat area
    assert a[1] > seat
    # it falls as the gap opens ...
    k_min = int(np.argmin(a))
    assert a[k_min] < seat
    # laminar limit: pi (R2^2 - R1^2) / (2 ln(R2/R1)), integral of the log pressure profile
    r1, r2 = PILOT.seat_radius_m, PILOT.overlap_outer_radius_m
    assert a[0] == pytest.approx(math.pi * (r2**2 - r1**2) / (2 * math.log(r2 / r1)), rel=1e-9)


def test_shipped_tables_are_reproducible_from_geometry():
    # to round-off, not bit for bit: the last digits of the geometry model move with the
    # numpy/libm build (numpy 2.4 differs from the build the CSVs were written with by
    # up to 8e-15 relative), and the model reads the shipped CSVs, not this regeneration
    for fresh, path in zip(make_default_tables(), (DEFAULT_PILOT_TABLE_CSV,
                                                  DEFAULT_MAIN_TABLE_CSV), strict=True):
        shipped = tables.load_table(path)
        assert shipped.kind == fresh.kind and shipped.columns.keys() == fresh.columns.keys()
        for key in fresh.columns:
            np.testing.assert_allclose(shipped.columns[key], fresh.columns[key],
                                       rtol=1e-12, atol=0, err_msg=f"{path.name}: {key}")
    assert "illustrative" in tables.load_table(DEFAULT_PILOT_TABLE_CSV).source


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_round_trip(tmp_path, suffix):
    pt, mt = ValveParams().tables()
    for tab in (pt, mt):
        path = tables.save_table(tab, tmp_path / f"{tab.kind}{suffix}")
        back = tables.load_table(path)
        assert back == tab
        np.testing.assert_array_equal(back.matrix(), tab.matrix())


def test_user_table_changes_the_model(tmp_path):
    pt, _ = ValveParams().tables()
    cols = dict(pt.columns)
    cols["a_eff_m2"] = cols["a_eff_m2"] * 0.9
    path = tables.save_table(tables.LiftTable("pilot", cols, "user bench"), tmp_path / "p.csv")
    user = ValveParams(pilot_table=tables.load_table(path))
    assert user.tables()[0].source == "user bench"


def _write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows))
    return path


@pytest.mark.parametrize(
    "rows, match",
    [
        ([[0.0, 0.0, 1.0, 5e-6], [1e-4, 1e-6, 0.9, 5e-6], [5e-5, 2e-6, 0.8, 5e-6]],
         "strictly increasing"),
        ([[0.0, 0.0, 1.0, 5e-6], [1e-4, float("nan"), 0.9, 5e-6], [2e-4, 2e-6, 0.8, 5e-6]],
         "q_ref_m3_s' row 1"),
        ([[0.0, 0.0, 1.0, 5e-6], [1e-4, 1e-6, 1.3, 5e-6], [2e-4, 2e-6, 0.8, 5e-6]],
         "'n' row 1 = 1.3 is outside"),
        ([[1e-5, 0.0, 1.0, 5e-6], [1e-4, 1e-6, 0.9, 5e-6], [2e-4, 2e-6, 0.8, 5e-6]],
         "must start at 0"),
    ],
)
def test_bad_tables_are_rejected_with_the_column_and_row(tmp_path, rows, match):
    path = _write_csv(tmp_path / "bad.csv", list(tables.PILOT_COLUMNS), rows)
    with pytest.raises(ValueError, match=match):
        tables.load_table(path)


def test_missing_column_and_bad_suffix(tmp_path):
    path = _write_csv(tmp_path / "bad.csv", ["x_m", "q_ref_m3_s", "n"],
                      [[0, 0, 1], [1e-4, 1e-6, 1]])
    with pytest.raises(ValueError, match="missing"):
        tables.load_table(path)
    (tmp_path / "t.json").write_text(json.dumps({"kind": "main", "columns": {"x_m": [0, 1e-4]}}))
    with pytest.raises(ValueError, match="missing"):
        tables.load_table(tmp_path / "t.json")
    with pytest.raises(ValueError, match="suffix"):
        tables.load_table(tmp_path / "t.txt")


def test_table_shorter_than_stroke_is_rejected():
    pt, _ = ValveParams().tables()
    short = {k: v[:20] for k, v in pt.columns.items()}
    with pytest.raises(ValueError, match="short of the pilot max_stroke_m"):
        ValveParams(pilot_table=tables.LiftTable("pilot", short, "short"))
