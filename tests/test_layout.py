"""The one layout module: generated constants, packers and the numba-cache guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ces_env import layout
from ces_env.car import CAR_PRESETS
from ces_env.damper import DamperParams
from ces_env.system import pack_car_damper
from ces_env.valve import ValveModel, ValveParams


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
    # an orifice Cd A sqrt(2 / rho), written here from physics.md §2.1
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


def test_stale_numba_cache_is_dropped_when_the_layouts_change(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    pkg = str(__import__("pathlib").Path(layout.__file__).resolve().parent)
    cache = tmp_path / pkg.lstrip("/")
    cache.mkdir(parents=True)
    (cache / "system.step_map-1.py311.nbi").write_text("stale")
    (cache / "layout-0000000000000000.stamp").touch()
    layout._invalidate_stale_numba_cache()
    assert not (cache / "system.step_map-1.py311.nbi").exists()
    assert (cache / f"layout-{layout.fingerprint()}.stamp").exists()
    (cache / "system.step_map-1.py311.nbi").write_text("fresh")
    layout._invalidate_stale_numba_cache()  # same layouts: the cache is kept
    assert (cache / "system.step_map-1.py311.nbi").exists()
