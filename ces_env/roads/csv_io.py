"""Measured roads from and to CSV files (``distance_m,height_m``).

:func:`road_from_csv` reads a measured profile and resamples it onto the uniform grid of
a :class:`ces_env.roads.profile.RoadProfile`; :func:`road_to_csv` writes one back. Imports
the standard ``csv`` module, numpy and :mod:`ces_env.roads.profile` only.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ces_env.common.validation import positive as _positive
from ces_env.roads.profile import MAX_SAMPLES, RoadProfile

__all__ = ["road_from_csv", "road_to_csv"]

_CSV_HEADER = ("distance_m", "height_m")


def road_from_csv(
    path: str | Path, *, dx_m: float | None = None, name: str | None = None
) -> RoadProfile:
    """Read a measured road from CSV and resample it onto a uniform grid.

    Parameters
    ----------
    path : str or pathlib.Path
        CSV file with the header row ``distance_m,height_m`` (distance in m, height in
        m) and at least 2 data rows; distance strictly increasing, all values finite.
        Blank lines are skipped.
    dx_m : float, optional
        Grid spacing [m], > 0. Default: the median spacing of the file's distances.
    name : str, optional
        Profile name. Default: the file name without extension.

    Returns
    -------
    RoadProfile
        ``start_m`` = first distance; samples at ``start_m + i dx`` up to the last
        distance (the last grid point may fall short of it by less than ``dx``), heights
        linearly interpolated.

    Raises
    ------
    ValueError
        Naming the file line (1-based, header = line 1) for a missing or wrong header, a
        wrong number of columns, a value that is not a finite number, or a distance that
        does not increase.
    """
    p = Path(path)
    dist: list[float] = []
    hgt: list[float] = []
    header_seen = False
    with p.open(newline="") as f:
        for line_no, row in enumerate(csv.reader(f), start=1):
            if not row or all(not c.strip() for c in row):
                continue
            cells = [c.strip() for c in row]
            if not header_seen:
                if tuple(c.lower() for c in cells) != _CSV_HEADER:
                    raise ValueError(
                        f"{p}: line {line_no}: missing or wrong header: expected "
                        f"'distance_m,height_m', got {','.join(cells)!r}"
                    )
                header_seen = True
                continue
            if len(cells) != 2:
                raise ValueError(
                    f"{p}: line {line_no}: expected 2 columns (distance_m,height_m), "
                    f"got {len(cells)}: {row!r}"
                )
            vals = []
            for col, cell in zip(_CSV_HEADER, cells, strict=True):
                try:
                    v = float(cell)
                except ValueError:
                    raise ValueError(
                        f"{p}: line {line_no}: {col} is not a number: {cell!r}"
                    ) from None
                if not math.isfinite(v):
                    raise ValueError(f"{p}: line {line_no}: {col} must be finite, got {cell!r}")
                vals.append(v)
            if dist and not vals[0] > dist[-1]:
                raise ValueError(
                    f"{p}: line {line_no}: distance_m must be strictly increasing, got "
                    f"{vals[0]!r} after {dist[-1]!r}"
                )
            dist.append(vals[0])
            hgt.append(vals[1])
    if not header_seen:
        raise ValueError(f"{p}: empty file: missing header 'distance_m,height_m'")
    if len(dist) < 2:
        raise ValueError(f"{p}: need >= 2 data rows, got {len(dist)}")
    d = np.asarray(dist)
    z = np.asarray(hgt)
    dx = float(np.median(np.diff(d))) if dx_m is None else _positive("dx_m", dx_m)
    span = d[-1] - d[0]
    m = int(math.floor(span / dx + 1e-9))
    if m < 1:
        raise ValueError(
            f"dx_m={dx!r} m is longer than the file's distance span {span!r} m "
            f"(allowed dx_m <= {span!r})"
        )
    if m + 1 > MAX_SAMPLES:
        raise ValueError(
            f"resampling {span!r} m at dx_m={dx!r} m needs {m + 1} samples; allowed "
            f"maximum is {MAX_SAMPLES}"
        )
    grid = d[0] + dx * np.arange(m + 1, dtype=np.float64)
    grid[-1] = min(grid[-1], d[-1])
    return RoadProfile(name or p.stem, float(d[0]), dx, np.interp(grid, d, z))


def road_to_csv(profile: RoadProfile, path: str | Path) -> None:
    """Write a profile as CSV (``distance_m,height_m`` header, one row per grid sample).

    Values are written with 17 significant digits, so :func:`road_from_csv` reads the
    same grid back (to floating-point round-off in the distances).

    Parameters
    ----------
    profile : RoadProfile
        Road to write.
    path : str or pathlib.Path
        Output file (overwritten).
    """
    if not isinstance(profile, RoadProfile):
        raise ValueError(f"profile must be a RoadProfile, got {type(profile).__name__}")
    data = np.column_stack([profile.distances_m, profile.heights_m])
    np.savetxt(
        Path(path), data, fmt="%.17g", delimiter=",", header=",".join(_CSV_HEADER), comments=""
    )
