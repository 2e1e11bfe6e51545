"""Lift-dependent flow tables of the CES valve, and their CSV / JSON files.

The paper's *coupled* (1D-3D) valve model replaces constant coefficients by tables over
poppet lift that a CFD campaign produces (docs/model.md §2.4; paper Fig. 10, 15, 18):

* pilot stage, over pilot stroke ``x`` [m]: the flow law ``Q = Kq(x) |dp|^n(x)`` (paper
  eq. 3), stored as the flow at a reference pressure drop ``q_ref(x) = Kq(x) dp_ref^n(x)``
  so that the column has one unit (m^3/s) whatever n is; the flow exponent ``n(x)``; and
  the effective pressurised shim area ``A*(x)`` (paper eq. 6) [m^2];
* main stage, over main lift ``x`` [m]: the turbulent ("von Mises") flow coefficients
  ``Cq_inf(x)`` of the inner and outer annular orifices (paper eqs. 1-2, Fig. 10) and a
  dimensionless flow-force coefficient ``kf(x)`` per orifice: the closing jet force is
  ``kf(x) * A(x) * dp`` with A the orifice area, i.e. the difference between the nominal
  and the effective pressure force (docs/model.md §2.3).  For the classic momentum result
  ``kf = 2 Cq Cv cos(theta)`` (docs/model.md §2.4).

Users load their own tables (CFD or bench) with :func:`load_table` without touching code.
A CSV file has one optional comment line starting with ``#`` and a header row whose
column names carry the unit as a suffix, exactly those of :data:`PILOT_COLUMNS` or
:data:`MAIN_COLUMNS`.  A JSON file is an object ``{"kind": "pilot"|"main", "source": str,
"columns": {name: [values...]}}`` with the same names.  May import numpy and
:mod:`ces_env.common.validation`.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ces_env.common.validation import Real

#: Reference pressure drop of the ``q_ref`` column [Pa] (10 bar, mid-range of a CES pilot).
PILOT_DP_REF_PA = 1.0e6

#: Pilot table columns and their units.
PILOT_COLUMNS: dict[str, str] = {
    "x_m": "pilot stroke [m]",
    "q_ref_m3_s": "flow at dp_ref = 1e6 Pa [m^3/s]",
    "n": "flow exponent [-], 0.5 (turbulent) .. 1 (laminar)",
    "a_eff_m2": "effective pressurised shim area A* [m^2]",
}
#: Main-stage table columns and their units.
MAIN_COLUMNS: dict[str, str] = {
    "x_m": "main poppet lift [m]",
    "cq_inf_inner": "turbulent flow coefficient of the inner orifice [-]",
    "cq_inf_outer": "turbulent flow coefficient of the outer orifice [-]",
    "kf_inner": "flow-force coefficient of the inner orifice [-]",
    "kf_outer": "flow-force coefficient of the outer orifice [-]",
}

#: Allowed range and unit of every column's values (checked by
#: :func:`ces_env.common.validation.check_range`).
COLUMN_RANGES: dict[str, Real] = {
    "x_m": Real(0.0, 0.01, unit="m"),
    "q_ref_m3_s": Real(0.0, 1.0e-2, unit="m^3/s"),
    "n": Real(0.5, 1.0, unit=""),
    "a_eff_m2": Real(1.0e-9, 1.0e-3, unit="m^2"),
    "cq_inf_inner": Real(0.05, 1.0, unit=""),
    "cq_inf_outer": Real(0.05, 1.0, unit=""),
    "kf_inner": Real(0.0, 2.0, unit=""),
    "kf_outer": Real(0.0, 2.0, unit=""),
}


def _validate_columns(kind: str, columns: dict[str, np.ndarray], where: str) -> None:
    names = PILOT_COLUMNS if kind == "pilot" else MAIN_COLUMNS
    missing = [c for c in names if c not in columns]
    extra = [c for c in columns if c not in names]
    if missing or extra:
        raise ValueError(
            f"{where}: {kind} table needs exactly the columns {list(names)}; "
            f"missing {missing}, unknown {extra}"
        )
    x = columns["x_m"]
    if x.ndim != 1 or x.size < 2:
        raise ValueError(f"{where}: column 'x_m' needs at least 2 values, got {x.size}")
    for name in names:
        col = columns[name]
        if col.shape != x.shape:
            raise ValueError(f"{where}: column '{name}' has {col.size} values, x_m has {x.size}")
        spec = COLUMN_RANGES[name]
        # NaN fails both comparisons: the first non-finite or out-of-range row, if any,
        # goes through the shared range check, which raises naming the column and the row
        bad = np.flatnonzero(~((col >= spec.lo) & (col <= spec.hi)))
        if bad.size:
            i = int(bad[0])
            spec.check(f"{where}: column '{name}' row {i}", float(col[i]))
    steps = np.diff(x)
    if np.any(steps <= 0.0):
        i = int(np.flatnonzero(steps <= 0.0)[0]) + 1
        raise ValueError(
            f"{where}: column 'x_m' must be strictly increasing; row {i} = {x[i]:.6g} "
            f"follows {x[i - 1]:.6g}"
        )
    if x[0] != 0.0:
        raise ValueError(f"{where}: column 'x_m' must start at 0 (closed poppet), got {x[0]:g}")


@dataclass(frozen=True)
class LiftTable:
    """A validated table over poppet lift.

    Parameters
    ----------
    kind : {"pilot", "main"}
        Which stage the table describes.
    columns : dict of str to ndarray
        The columns of :data:`PILOT_COLUMNS` or :data:`MAIN_COLUMNS` (SI units).
    source : str
        Where the numbers come from (shown in reports).  The shipped defaults say
        "illustrative".
    """

    kind: str
    columns: dict[str, np.ndarray] = field(repr=False)
    source: str = "user"

    def __post_init__(self) -> None:
        if self.kind not in ("pilot", "main"):
            raise ValueError(f"kind = {self.kind!r} is not allowed; use 'pilot' or 'main'")
        cols = {k: np.array(v, dtype=float) for k, v in self.columns.items()}
        _validate_columns(self.kind, cols, f"{self.kind} table ({self.source})")
        for v in cols.values():
            v.setflags(write=False)
        object.__setattr__(self, "columns", cols)

    @property
    def x_m(self) -> np.ndarray:
        """Lift grid [m]."""
        return self.columns["x_m"]

    def matrix(self) -> np.ndarray:
        """Value columns (all but ``x_m``) stacked as rows, C-contiguous, for compiled code."""
        names = list(PILOT_COLUMNS if self.kind == "pilot" else MAIN_COLUMNS)[1:]
        return np.ascontiguousarray(np.vstack([self.columns[c] for c in names]))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LiftTable):
            return NotImplemented
        return (
            self.kind == other.kind
            and self.columns.keys() == other.columns.keys()
            and all(np.array_equal(self.columns[k], other.columns[k]) for k in self.columns)
        )

    __hash__ = None  # type: ignore[assignment]


def save_table(table: LiftTable, path: str | Path) -> Path:
    """Write a table as CSV (``.csv``) or JSON (``.json``); returns the path.

    The file is written next to ``path`` first (``.part``) and then moved into place.

    Parameters
    ----------
    table : LiftTable
        The table to write.
    path : str or Path
        Target file; its suffix (``.csv`` or ``.json``) picks the format.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        For any other suffix.
    """
    path = Path(path)
    names = list(PILOT_COLUMNS if table.kind == "pilot" else MAIN_COLUMNS)
    tmp = path.with_suffix(path.suffix + ".part")
    if path.suffix == ".csv":
        with open(tmp, "w", newline="") as fh:
            fh.write(f"# ces_env {table.kind} table | source: {table.source}\n")
            writer = csv.writer(fh)
            writer.writerow(names)
            for row in zip(*(table.columns[c] for c in names), strict=True):
                writer.writerow([repr(float(v)) for v in row])
    elif path.suffix == ".json":
        doc = {
            "kind": table.kind,
            "source": table.source,
            "units": PILOT_COLUMNS if table.kind == "pilot" else MAIN_COLUMNS,
            "columns": {c: [float(v) for v in table.columns[c]] for c in names},
        }
        tmp.write_text(json.dumps(doc, indent=1))
    else:
        raise ValueError(f"path suffix = {path.suffix!r} is not allowed; use '.csv' or '.json'")
    tmp.replace(path)
    return path


def load_table(path: str | Path) -> LiftTable:
    """Read a pilot or main-stage table from CSV or JSON (see module docstring).

    Parameters
    ----------
    path : str or Path
        A ``.csv`` or ``.json`` file (suffix case-insensitive) in the format of the module
        docstring.

    Returns
    -------
    LiftTable
        The validated table; its ``source`` is the file's (the CSV comment line or the JSON
        ``source``), else the path.

    Raises
    ------
    ValueError
        For an unknown suffix, an unreadable or malformed file (not UTF-8, not JSON, a
        JSON document of the wrong shape, a repeated CSV column), an unknown ``kind``, a
        missing or unknown column, a non-increasing grid, a non-finite value or a value
        out of its physical range; the message starts with the file's path and names the
        column and the row.
    OSError
        The file cannot be opened (its message names the file).
    """
    path = Path(path)
    where = str(path)
    try:
        kind, cols, source = _read_table_file(path, where)
        _validate_columns(kind, cols, where)
        return LiftTable(kind=kind, columns=cols, source=source)
    except ValueError as exc:  # UnicodeDecodeError included
        if str(exc).startswith(where):
            raise
        raise ValueError(f"{where}: {exc}") from exc


def _read_table_file(path: Path, where: str) -> tuple[str, dict[str, np.ndarray], str]:
    """``(kind, columns, source)`` of a table file, before validation (:func:`load_table`)."""
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            kind = doc["kind"]
            raw = doc["columns"]
            if not isinstance(raw, dict):
                raise TypeError(f"'columns' must be an object of named columns, got "
                                f"{type(raw).__name__}")
            cols = {}
            for k, v in raw.items():
                try:
                    cols[k] = np.asarray(v, dtype=float)
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"column {k!r} is not a list of numbers ({exc})") from None
        except (KeyError, TypeError, AttributeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{where}: not a ces_env table JSON ({exc})") from exc
        source = str(doc.get("source", where))
    elif suffix == ".csv":
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
        source = where
        if lines and lines[0].startswith("#"):
            head = lines.pop(0)
            if "source:" in head:
                source = head.split("source:", 1)[1].strip()
        if len(lines) < 3:
            raise ValueError(f"{where}: needs a header row and at least 2 data rows")
        header = [h.strip() for h in lines[0].split(",")]
        repeated = sorted({h for h in header if header.count(h) > 1})
        if repeated:
            raise ValueError(f"{where}: header repeats the column(s) {repeated}")
        kind = "pilot" if "q_ref_m3_s" in header else "main"
        rows = []
        for i, ln in enumerate(lines[1:], start=1):
            parts = ln.split(",")
            if len(parts) != len(header):
                raise ValueError(
                    f"{where}: data row {i} has {len(parts)} fields, header has {len(header)}"
                )
            try:
                rows.append([float(p) for p in parts])
            except ValueError as exc:
                raise ValueError(f"{where}: data row {i}: {exc}") from exc
        data = np.array(rows, dtype=float)
        cols = {h: data[:, j] for j, h in enumerate(header)}
    else:
        raise ValueError(f"{where}: path suffix = {path.suffix!r} is not allowed; use "
                         "'.csv' or '.json'")
    if kind not in ("pilot", "main"):
        raise ValueError(f"{where}: kind = {kind!r} is not allowed; use 'pilot' or 'main'")
    return kind, cols, source


# --------------------------------------------------------------------------------------
# Generators of tables from geometry (the defaults, and the "standard" variant)
# --------------------------------------------------------------------------------------


def laminar_shim_flow(x_m, dp_pa, inner_radius_m, outer_radius_m, viscosity_pa_s):
    """Radial Poiseuille flow through the shim/seat overlap (paper eq. 4) [m^3/s].

    ``Q = pi x^3 dp / (6 mu ln(R2/R1))``

    Parameters
    ----------
    x_m : float or array_like
        Shim lift (gap height) x [m].
    dp_pa : float or array_like
        Pressure drop across the overlap [Pa]; broadcasts with ``x_m``.
    inner_radius_m : float
        Inner radius R1 of the overlap (the seat) [m].
    outer_radius_m : float
        Outer radius R2 of the overlap [m], larger than ``inner_radius_m``.
    viscosity_pa_s : float
        Dynamic viscosity mu of the oil [Pa s].

    Returns
    -------
    float or ndarray
        Flow Q [m^3/s], the broadcast shape of ``x_m`` and ``dp_pa``.
    """
    return (
        math.pi * np.asarray(x_m) ** 3 * np.asarray(dp_pa)
        / (6.0 * viscosity_pa_s * math.log(outer_radius_m / inner_radius_m))
    )


def pilot_table_from_geometry(
    x_grid_m: np.ndarray,
    inner_radius_m: float,
    outer_radius_m: float,
    viscosity_pa_s: float,
    density_kg_m3: float,
    discharge_coefficient: float,
    dp_fit_range_pa: tuple[float, float] = (2.0e5, 1.0e7),
    jet_angle_deg: float = 80.0,
    source: str = "illustrative",
) -> LiftTable:
    """Coupled-variant pilot table from a laminar + turbulent series resistance.

    The gap is modelled as the radial Poiseuille resistance of the overlap (paper eq. 4)
    in series with a sharp-edged turbulent entry (docs/model.md §2.2):
    ``dp = R_lam Q + R_turb Q^2`` with ``R_lam = 6 mu ln(R2/R1) / (pi x^3)`` and
    ``R_turb = rho / (2 (Cd 2 pi R1 x)^2)``.  At each stroke ``Kq`` and ``n`` of paper
    eq. 3 are fitted (least squares in log-log) over ``dp_fit_range_pa``, which gives
    ``n -> 1`` and eq. 4 at small strokes and ``n -> 0.5`` at large ones, the shape of the
    paper's Fig. 15.

    The effective area A* (paper eq. 6, Fig. 18) is built with the same physics: in the
    laminar limit the logarithmic pressure profile across the overlap acts on
    ``A*_lam = pi (R2^2 - R1^2) / (2 ln(R2/R1))`` (integral of the radial Poiseuille
    pressure over the annulus; the seat disc sees no pressure at gauge outlet), in the
    turbulent limit the drop sits at the entry edge and only the seat disc ``pi R1^2``
    less the axial jet momentum ``2 Cd A_gap cos(delta)`` is pressurised (paper eq. 5;
    the overlap turns the jet nearly radial, delta = 80 deg by default [est]); a weight
    equal to the laminar share of the pressure drop blends the two, and a stagnation rise
    of up to 8 % of the seat area at full stroke reproduces the paper's upturn at large
    strokes [est].

    Parameters
    ----------
    x_grid_m : array_like
        Pilot stroke grid [m]: strictly increasing from 0, at most 0.01 m.
    inner_radius_m : float
        Seat radius R1 [m].
    outer_radius_m : float
        Outer radius R2 of the shim/seat overlap [m].
    viscosity_pa_s : float
        Dynamic viscosity mu of the oil [Pa s].
    density_kg_m3 : float
        Oil density rho [kg/m^3].
    discharge_coefficient : float
        Discharge coefficient Cd of the turbulent entry [-].
    dp_fit_range_pa : tuple of float
        Pressure-drop range ``(lo, hi)`` over which ``Kq`` and ``n`` are fitted (25
        log-spaced points) [Pa].
    jet_angle_deg : float
        Jet angle delta to the axis in the turbulent limit [deg].
    source : str
        Provenance stored in the table.

    Returns
    -------
    LiftTable
        A ``"pilot"`` table; at zero stroke ``q_ref = 0``, ``n = 1`` and ``A* = A*_lam``.

    Raises
    ------
    ValueError
        When a column leaves its range of :data:`COLUMN_RANGES` or the grid is not strictly
        increasing from 0 (:class:`LiftTable` validation).
    """
    x = np.asarray(x_grid_m, dtype=float)
    r1, r2 = inner_radius_m, outer_radius_m
    dps = np.geomspace(dp_fit_range_pa[0], dp_fit_range_pa[1], 25)
    q_ref = np.zeros_like(x)
    n = np.ones_like(x)
    a_eff = np.zeros_like(x)
    a_seat = math.pi * r1**2
    a_lam = math.pi * (r2**2 - r1**2) / (2.0 * math.log(r2 / r1))
    for k, xk in enumerate(x):
        if xk <= 0.0:
            q_ref[k], n[k], a_eff[k] = 0.0, 1.0, a_lam
            continue
        r_lam = 6.0 * viscosity_pa_s * math.log(r2 / r1) / (math.pi * xk**3)
        a_gap = 2.0 * math.pi * r1 * xk
        r_turb = density_kg_m3 / (2.0 * (discharge_coefficient * a_gap) ** 2)
        # dp = r_lam Q + r_turb Q^2  ->  Q(dp)
        q = (-r_lam + np.sqrt(r_lam**2 + 4.0 * r_turb * dps)) / (2.0 * r_turb)
        slope, intercept = np.polyfit(np.log(dps), np.log(q), 1)
        n[k] = float(np.clip(slope, 0.5, 1.0))
        kq = math.exp(intercept)
        q_ref[k] = kq * PILOT_DP_REF_PA ** n[k]
        q_mid = (-r_lam + math.sqrt(r_lam**2 + 4.0 * r_turb * PILOT_DP_REF_PA)) / (2.0 * r_turb)
        laminar_share = r_lam * q_mid / PILOT_DP_REF_PA
        a_turb = a_seat - 2.0 * discharge_coefficient * a_gap * math.cos(
            math.radians(jet_angle_deg))
        stagnation = 0.08 * a_seat * (xk / x[-1]) ** 2
        a_eff[k] = laminar_share * a_lam + (1.0 - laminar_share) * a_turb + stagnation
    return LiftTable(
        kind="pilot",
        columns={"x_m": x, "q_ref_m3_s": q_ref, "n": n, "a_eff_m2": a_eff},
        source=source,
    )


def pilot_table_standard(
    x_grid_m: np.ndarray,
    seat_radius_m: float,
    density_kg_m3: float,
    discharge_coefficient: float,
    velocity_coefficient: float,
    jet_angle_deg: float,
) -> LiftTable:
    """Standard-variant pilot table: a constant-coefficient Bernoulli orifice.

    ``Q = Cq A(x) sqrt(2 dp / rho)`` with ``A = 2 pi R1 x`` (paper eq. 1 with constant Cq),
    i.e. ``n = 0.5`` at every stroke, and the classic flow force
    ``F = 2 Cq Cv A dp cos(theta)`` at a constant jet angle (docs/model.md §2.4), expressed as
    an effective area ``A* = pi R1^2 - 2 Cq Cv A(x) cos(theta)``.

    Parameters
    ----------
    x_grid_m : array_like
        Pilot stroke grid [m]: strictly increasing from 0, at most 0.01 m.
    seat_radius_m : float
        Seat radius R1 [m].
    density_kg_m3 : float
        Oil density rho [kg/m^3].
    discharge_coefficient : float
        Constant discharge coefficient Cq [-].
    velocity_coefficient : float
        Velocity coefficient Cv of the jet [-].
    jet_angle_deg : float
        Constant jet angle theta [deg].

    Returns
    -------
    LiftTable
        A ``"pilot"`` table with ``n = 0.5`` throughout.

    Raises
    ------
    ValueError
        When a column leaves its range of :data:`COLUMN_RANGES` (:class:`LiftTable`
        validation).
    """
    x = np.asarray(x_grid_m, dtype=float)
    a_gap = 2.0 * math.pi * seat_radius_m * x
    q_ref = discharge_coefficient * a_gap * math.sqrt(2.0 * PILOT_DP_REF_PA / density_kg_m3)
    cos_t = math.cos(math.radians(jet_angle_deg))
    a_eff = math.pi * seat_radius_m**2 - (
        2.0 * discharge_coefficient * velocity_coefficient * a_gap * cos_t
    )
    return LiftTable(
        kind="pilot",
        columns={"x_m": x, "q_ref_m3_s": q_ref, "n": np.full_like(x, 0.5), "a_eff_m2": a_eff},
        source="standard: constant Cq and jet angle",
    )


def main_table_standard(
    x_grid_m: np.ndarray,
    discharge_coefficient: float,
    velocity_coefficient: float,
    jet_angle_deg: float,
) -> LiftTable:
    """Standard-variant main-stage table: constant Cq_inf and jet angle on both orifices.

    Both flow-force coefficients are the classic ``kf = 2 Cq Cv cos(theta)`` (docs/model.md
    §2.4).

    Parameters
    ----------
    x_grid_m : array_like
        Main lift grid [m]: strictly increasing from 0, at most 0.01 m.
    discharge_coefficient : float
        Constant turbulent flow coefficient Cq_inf of both orifices [-], in [0.05, 1].
    velocity_coefficient : float
        Velocity coefficient Cv of the jet [-].
    jet_angle_deg : float
        Constant jet angle theta [deg].

    Returns
    -------
    LiftTable
        A ``"main"`` table.

    Raises
    ------
    ValueError
        When a column leaves its range of :data:`COLUMN_RANGES` (``kf`` in [0, 2]).
    """
    x = np.asarray(x_grid_m, dtype=float)
    kf = 2.0 * discharge_coefficient * velocity_coefficient * math.cos(math.radians(jet_angle_deg))
    return LiftTable(
        kind="main",
        columns={
            "x_m": x,
            "cq_inf_inner": np.full_like(x, discharge_coefficient),
            "cq_inf_outer": np.full_like(x, discharge_coefficient),
            "kf_inner": np.full_like(x, kf),
            "kf_outer": np.full_like(x, kf),
        },
        source="standard: constant Cq and jet angle",
    )


def main_table_illustrative(max_lift_m: float, n_points: int = 31) -> LiftTable:
    """Coupled-variant main-stage table, illustrative, shaped like the paper's Fig. 10.

    The CFD values of the paper are not published in its text.  These curves only carry
    the trends the paper describes [est]: the inner orifice coefficient rises from 0.62 at
    small lift to about 0.74 and falls slightly at full lift (the jet reattaches to the
    poppet face); the outer orifice, fed by the vortical toroid flow, sits lower
    (0.58 -> 0.68); the flow-force coefficients fall with lift as the jet angle opens
    (0.55 -> 0.30 inner, 0.45 -> 0.25 outer).

    Parameters
    ----------
    max_lift_m : float
        Full lift of the main poppet, the end of the grid [m], in (0, 0.01].
    n_points : int
        Number of grid points, evenly spaced from 0 to ``max_lift_m``.

    Returns
    -------
    LiftTable
        A ``"main"`` table.
    """
    x = np.linspace(0.0, max_lift_m, n_points)
    s = x / max_lift_m
    return LiftTable(
        kind="main",
        columns={
            "x_m": x,
            "cq_inf_inner": 0.62 + 0.20 * s - 0.08 * s**2,
            "cq_inf_outer": 0.58 + 0.13 * s - 0.03 * s**2,
            "kf_inner": 0.55 - 0.25 * s,
            "kf_outer": 0.45 - 0.20 * s,
        },
        source="illustrative (shaped like Pelosi et al. 2013 Fig. 10; not CFD data)",
    )
