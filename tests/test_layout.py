"""The one layout module: generated constants, packers and the numba-cache guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ces_env.physics import layout
from ces_env.physics.car import CAR_PRESETS
from ces_env.physics.damper import DamperParams
from ces_env.physics.system_kernel import pack_car_damper
from ces_env.physics.valve import ValveModel, ValveParams


def test_every_layout_generates_contiguous_unique_constants():
    seen = set()
    for lay in layout.LAYOUTS:
        for k, slot in enumerate(lay.slots):
            assert getattr(layout, slot.const) == k, slot.const
            assert slot.const not in seen
            seen.add(slot.const)
            assert slot.unit and slot.source, slot.const
    assert layout.N_OUT == len(layout.OUTPUT_NAMES) == layout.OUTPUTS.size
    assert layout.OUTPUT_NAMES[layout.O_DEFL] == "deflection_m"
    assert layout.N_OUT_COMMON == layout.O_XP  # the valve internals come last


def test_car_packer_reads_the_dataclass_fields():
    car = CAR_PRESETS["benchmark"]
    damper = DamperParams(base_check_diameter_m=0.011)
    cp = pack_car_damper(car, damper, 0.008, 870.0, 1.0e4)
    assert cp[layout.C_MS] == car.sprung_mass_kg
    assert cp[layout.C_KT] == car.tyre_rate_n_per_m
    assert cp[layout.C_AANN] == damper.annulus_area_m2
    assert cp[layout.C_TAU_LAG] == 0.008
    # an orifice Cd A sqrt(2 / rho), written here from docs/model.md §2.1
    expected = (damper.check_discharge_coefficient * math.pi / 4 * 0.011**2
                * math.sqrt(2 / 870.0))
    assert cp[layout.C_K_BC] == pytest.approx(expected, rel=1e-14)
    assert cp[layout.C_FD0] == 0.0  # written at reset, not by the packer


def test_valve_packer_fills_every_slot_from_its_source():
    v = ValveParams().replace(solenoid={"force_gain": 1.2})
    p = ValveModel(v).packed
    assert p.shape == (layout.N_PARAMS,) and np.all(np.isfinite(p))
    assert p[layout.P_SOL_GAIN] == 1.2
    assert p[layout.P_PIL_PRE] == pytest.approx(v.pilot.shim_preload_n
                                                - v.pilot.return_spring_force_n)
    assert p[layout.P_AO] == pytest.approx(math.pi / 4 * v.main.outer_seat_diameter_m**2)


def test_a_layout_edit_invalidates_the_numba_cache(tmp_path, monkeypatch):
    """The kernels freeze the layout constants: an edit of layout.py alone must drop the
    cached kernels (ces_env.common.numba_cache hashes every source file of the package)."""
    import shutil
    from pathlib import Path

    from ces_env.common import numba_cache as _numba_cache
    pkg = Path(layout.__file__).resolve().parent
    for f in pkg.glob("*.py"):
        shutil.copy(f, tmp_path / f.name)
    monkeypatch.setattr(_numba_cache, "_PKG", tmp_path)
    (tmp_path / "__pycache__").mkdir()
    _numba_cache.refresh()
    (tmp_path / "__pycache__" / "system.step_map-1.py311.nbi").write_text("cached")
    assert not _numba_cache.refresh()  # nothing changed: the cache is kept
    text = (tmp_path / "layout.py").read_text()
    (tmp_path / "layout.py").write_text(text.replace('Slot("C_MU"', 'Slot("C_MU" ', 1))
    assert _numba_cache.refresh()
    assert not (tmp_path / "__pycache__" / "system.step_map-1.py311.nbi").exists()


def test_a_source_edit_also_drops_the_caches_under_numba_cache_dir(tmp_path, monkeypatch):
    """With NUMBA_CACHE_DIR set numba keeps the kernels there, one folder per source
    folder: an edit of any source must drop those too (a stale kernel there would run
    old physics silently), each location judged by its own stamp; numba's user-wide cache,
    which numba has not created here, is not created."""
    import shutil
    from pathlib import Path

    import numba

    from ces_env.common import numba_cache as _numba_cache
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    src = Path(layout.__file__).resolve().parent
    for f in src.glob("*.py"):
        shutil.copy(f, pkg / f.name)
    (pkg / "sub" / "mod.py").write_text("X = 1\n")
    cache = tmp_path / "numba-cache"
    monkeypatch.setattr(_numba_cache, "_PKG", pkg)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache))
    names = [n for n, _, _ in _numba_cache.cache_locations()]
    assert names == ["in-tree", "NUMBA_CACHE_DIR", "user-wide"]
    (_, _, in_tree), (_, root, external), (_, wide_root, _) = _numba_cache.cache_locations()
    assert len(external) == 2 and all(p.parent == cache for p in external)
    assert {p.name.split("_")[0] for p in external} == {"pkg", "sub"}
    assert not _numba_cache.refresh()  # first sight: stamps written, nothing to remove
    assert (root / _numba_cache._STAMP).exists() and not wide_root.exists()
    kept = []
    for folder in (*external, *in_tree):
        folder.mkdir(parents=True, exist_ok=True)
        kept.append(folder / "system.step_map-1.py311.nbi")
        kept[-1].write_text("cached")
    assert not _numba_cache.refresh()  # nothing changed: every cache kept
    assert all(f.exists() for f in kept)
    (pkg / "sub" / "mod.py").write_text("X = 2\n")  # another file than the kernel's
    assert _numba_cache.refresh()
    assert not any(f.exists() for f in kept)
    assert not wide_root.exists()
    # numba itself, not the paths computed above: a cached kernel of the package writes
    # its index where numba's locator puts it, and an edit elsewhere removes it
    import importlib.util
    (pkg / "sub" / "kern.py").write_text(
        "import numba\n\n\n@numba.njit(cache=True)\ndef plus_one(x):\n    return x + 1\n")
    _numba_cache.refresh()  # the sources changed (kern.py is new): stamped anew
    spec = importlib.util.spec_from_file_location("pkg_sub_kern", pkg / "sub" / "kern.py")
    kern = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(kern)
    assert kern.plus_one(1) == 2  # compiles and writes its cache under NUMBA_CACHE_DIR
    written = list(cache.rglob("kern.plus_one-*.nbi"))
    assert len(written) == 1 and written[0].parent in external
    assert not _numba_cache.refresh() and written[0].exists()  # nothing changed: kept
    (pkg / "sub" / "mod.py").write_text("X = 3\n")
    assert _numba_cache.refresh() and not written[0].exists()
