"""Package-wide API contract of ``ces_env``, ``controllers`` and ``training``.

In the manner of python-control's ``kwargs_test.py`` and ``docstrings_test.py``, the public
callables are listed by introspection (a new one is covered without editing this file):

* keyword overrides: every callable taking ``**kwargs`` (any ``**name``) or a ``changes`` /
  ``overrides`` argument has an entry in :data:`KWARG_CALLS` (how to call it with an
  unknown key) or in :data:`KWARG_EXEMPT` (why it is not an override), and the call with
  an unknown key raises an error naming the key;
* docstrings: every public module-level function and class and every public method or
  property has a numpydoc docstring (``GL08``; an override may inherit its base's); the
  parameters of the signature are documented (``PR01``) and no others (``PR02``), with a
  dataclass's fields in ``Parameters`` or ``Attributes``; the sections are numpydoc's own
  (``GL06``: a misspelt section is silently lost); a parameter whose name ends in a unit
  (``_m``, ``_s``, ``_a``, ``_n``, ``_hz``, ``_pa``, ``_kg`` ...) states the unit in
  brackets (``UNIT``: ``[m]``, ``[N s/m]``, ``[-]``).

The cases not fixed yet are listed in :data:`KNOWN_GAPS` and :data:`KWARG_GAPS`; both must
only shrink: a listed case that has been fixed fails the test until it is removed from the
list, so the lists cannot rot.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from numpydoc.docscrape import NumpyDocString

from ces_env.common import files, validation
from ces_env.env import presets, sb3
from ces_env.env.config import EnvConfig
from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv
from ces_env.physics.car import QuarterCarParams
from ces_env.physics.damper import DamperParams
from ces_env.physics.valve import ValveParams
from ces_env.tools.dyno import run_default_dyno
from controllers import registry
from controllers.harness import MetricsTable
from controllers.report.config import load_config
from controllers.tune import LAWS, Baseline
from training import hyperparams
from training.run import train

PACKAGES = ("ces_env", "controllers", "training")
UNKNOWN = "not_a_real_key"


# =======================================================================================
# Introspection
# =======================================================================================
def _modules() -> list[Any]:
    """Every public module of the three packages (no ``_private`` part in the name)."""
    out = []
    for pkg in PACKAGES:
        top = importlib.import_module(pkg)
        out.append(top)
        for info in pkgutil.walk_packages(top.__path__, pkg + "."):
            if not any(p.startswith("_") for p in info.name.split(".")):
                out.append(importlib.import_module(info.name))
    return out


def _public_callables() -> Iterator[tuple[str, Any, type | None]]:
    """``(qualified name, object, owning class or None)`` of every public callable.

    Module-level functions (numba dispatchers included) and classes defined in the module
    itself (not re-exports), and the public methods and properties a class defines.
    """
    for mod in _modules():
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            qn = f"{mod.__name__}.{name}"
            if inspect.isclass(obj):
                yield qn, obj, None
                for mname, member in vars(obj).items():
                    if mname.startswith("_"):
                        continue
                    if isinstance(member, (staticmethod, classmethod)):
                        member = member.__func__
                    if inspect.isfunction(member) or isinstance(member, property):
                        yield f"{qn}.{mname}", member, obj
            elif inspect.isfunction(obj) or hasattr(obj, "py_func"):
                yield qn, obj, None


def _own_init(cls: type) -> bool:
    """True when the constructor signature is the package's (not ``Exception``'s)."""
    init = cls.__dict__.get("__init__")
    if init is None:
        init = next((c.__dict__["__init__"] for c in cls.__mro__[1:]
                     if "__init__" in c.__dict__), None)
    return inspect.isfunction(init) and (init.__module__ or "").split(".")[0] in PACKAGES


def _signature(obj: Any) -> inspect.Signature | None:
    if isinstance(obj, property):
        return None
    if inspect.isclass(obj) and not _own_init(obj):
        return None
    try:
        return inspect.signature(getattr(obj, "py_func", obj))
    except (TypeError, ValueError):
        return None


def _takes_overrides(sig: inspect.Signature) -> bool:
    return any(p.kind is p.VAR_KEYWORD or p.name in ("changes", "overrides")
               for p in sig.parameters.values())


# =======================================================================================
# (a) keyword overrides reject an unknown key
# =======================================================================================
def _baseline() -> Baseline:
    return Baseline(fidelity="map", travel_metric="travel_rms_m", currents_a=[1.0],
                    metrics=[None], comfort_current_a=1.0, road_holding_current_a=1.0,
                    awk_ref_m_s2=1.0, tyre_ref=1.0, travel_ref_m=1.0)


def _table() -> MetricsTable:
    return MetricsTable([{"controller": "passive", "awk_rms_m_s2": 1.0}])


_TASK = "ces_env/SemiActiveQuarterCar-Comfort-v0"

#: How to call each override-taking callable with the unknown key ``k`` (like
#: ``kwarg_unittest`` of python-control); each gets ``(k, tmp_path)``.
KWARG_CALLS: dict[str, Callable[[str, Path], Any]] = {
    "ces_env.common.validation.replace_fields":
        lambda k, _: validation.replace_fields(QuarterCarParams(), {k: 1}),
    "ces_env.common.validation.merge_dataclass":
        lambda k, _: validation.merge_dataclass(EnvConfig(), {"road": {k: 1}}),
    "ces_env.env.config.EnvConfig.from_arguments":
        lambda k, _: EnvConfig.from_arguments(None, {k: 1}),
    "ces_env.env.config.EnvConfig.replace": lambda k, _: EnvConfig().replace(**{k: 1}),
    "ces_env.env.presets.TaskPreset.config":
        lambda k, _: presets.task_preset("Comfort").config(**{k: 1}),
    "ces_env.env.presets.make_task_env":
        lambda k, _: presets.make_task_env("Comfort", **{k: 1}),
    "ces_env.env.presets.make_task_vector_env":
        lambda k, _: presets.make_task_vector_env(num_envs=1, task="Comfort", **{k: 1}),
    "ces_env.env.sb3.CesVecEnv": lambda k, _: sb3.CesVecEnv(1, **{k: 1}),
    "ces_env.env.sb3.CesVecEnv.env_method":
        lambda k, _: sb3.CesVecEnv(1, episode_duration_s=0.05).env_method("reset", **{k: 1}),
    "ces_env.env.sb3.make_sb3_vec_env": lambda k, _: sb3.make_sb3_vec_env(None, 1, **{k: 1}),
    "ces_env.env.single.SemiActiveQuarterCarEnv":
        lambda k, _: SemiActiveQuarterCarEnv(**{k: 1}),
    "ces_env.env.vector.SemiActiveQuarterCarVectorEnv":
        lambda k, _: SemiActiveQuarterCarVectorEnv(1, **{k: 1}),
    "ces_env.physics.car.QuarterCarParams.replace":
        lambda k, _: QuarterCarParams().replace(**{k: 1}),
    "ces_env.physics.damper.DamperParams.replace":
        lambda k, _: DamperParams().replace(**{k: 1}),
    "ces_env.physics.valve.parameters.ValveParams.replace":
        lambda k, _: ValveParams().replace(**{k: 1}),
    "ces_env.tools.dyno.run_default_dyno":
        lambda k, tmp: run_default_dyno(tmp / "dyno", **{k: 1}),
    "controllers.harness.MetricsTable.where": lambda k, _: _table().where(**{k: 1}),
    "controllers.harness.MetricsTable.value":
        lambda k, _: _table().value("awk_rms_m_s2", **{k: 1}),
    "controllers.registry.Law.make": lambda k, _: registry.law("skyhook").make(**{k: 1}),
    "ces_env.common.files.atomic_write_json":
        lambda k, tmp: files.atomic_write_json(tmp / "x.json", {}, **{k: 1}),
    "controllers.report.config.BenchConfig.replace":
        lambda k, _: load_config().replace(**{k: 1}),
    "controllers.tune.space.LawSpec.make": lambda k, _: LAWS["skyhook"].make(**{k: 1}),
    "controllers.tune.objective.Baseline.best_value":
        lambda k, _: _baseline().best_value("comfort", **{k: 1}),
    "training.hyperparams.load_hyperparams":
        lambda k, _: hyperparams.load_hyperparams("ppo", _TASK, overrides=[f"{k}=1"]),
    "training.run.seed_protocol.train":
        lambda k, tmp: train("ppo", _TASK, tmp / "run", overrides=[f"{k}=1"]),
}

#: Callables whose ``**name`` is not a set of overrides, and why.
KWARG_EXEMPT: dict[str, str] = {
    "ces_env.physics.layout.Layout.pack": (
        "**sources is the namespace the slots' derive functions read: a missing source "
        "fails, an extra one is unused"),
    "training.hyperparams.apply_overrides": (
        "takes KEY=VALUE strings for the one entry point that checks them, "
        "load_hyperparams (in KWARG_CALLS), against the algorithm's allowed keys"),
}

#: Override-taking callables that accept an unknown key silently today (to be fixed; the
#: test fails once one raises, so that it leaves this set).
KWARG_GAPS: frozenset[str] = frozenset()


def _override_callables() -> list[str]:
    return sorted(qn for qn, obj, _ in _public_callables()
                  if (sig := _signature(obj)) is not None and _takes_overrides(sig))


def test_every_override_callable_is_in_the_table():
    found = set(_override_callables())
    listed = set(KWARG_CALLS) | set(KWARG_EXEMPT)
    missing = sorted(found - listed)
    assert not missing, (
        f"add these callables with keyword overrides to KWARG_CALLS (how to call them "
        f"with an unknown key) or KWARG_EXEMPT (why they are no overrides): {missing}")
    stale = sorted(listed - found)
    assert not stale, f"no longer public callables with overrides, remove them: {stale}"
    assert KWARG_GAPS <= set(KWARG_CALLS)


@pytest.mark.parametrize("qualname", sorted(KWARG_CALLS))
def test_unknown_keyword_is_rejected(qualname, tmp_path):
    call = KWARG_CALLS[qualname]
    if qualname in KWARG_GAPS:
        try:
            call(UNKNOWN, tmp_path)
        except Exception as exc:  # noqa: BLE001 (any error that names the key fixes it)
            if UNKNOWN in str(exc):
                pytest.fail(f"{qualname} now rejects an unknown key: remove it from "
                            f"KWARG_GAPS")
            raise
        return
    with pytest.raises(Exception, match=UNKNOWN):  # noqa: B017 (types differ per callable)
        call(UNKNOWN, tmp_path)


# =======================================================================================
# (b) numpydoc docstrings
# =======================================================================================
#: Last name part that is a unit (``speed_m_s``, ``current_a``, ``density_kg_m3``).
UNIT_TOKENS = frozenset({
    "m", "s", "a", "n", "hz", "pa", "kg", "m2", "m3", "s2", "s3", "s4", "lpm", "bar",
    "deg", "rad", "ohm", "mm", "ms", "w", "j", "nm",
})
#: A bracket that states a unit: ``[m]``, ``[N s/m]``, ``[m/s^2]``, ``[-]``; not the
#: source tags ``[std: ...]``, ``[est]``.
_UNIT_BRACKET = re.compile(r"\[(?!std\b|est\b|src\b|model\b)[^\]:]{1,30}\]")


def _has_unit_suffix(name: str) -> bool:
    parts = name.lstrip("*").lower().split("_")
    return len(parts) > 1 and parts[-1] in UNIT_TOKENS


def _doc_entries(doc: NumpyDocString, *sections: str) -> dict[str, str]:
    """``name -> description`` of the entries of ``sections`` (``a, b : float`` split)."""
    out: dict[str, str] = {}
    for section in sections:
        for p in doc[section]:
            for name in p.name.split(","):
                out[name.strip()] = " ".join(p.desc)
    return out


def _checks(qualname: str, obj: Any, owner: type | None) -> list[str]:
    """The violations ``"qualname: CODE"`` of one callable."""
    doc_text = inspect.getdoc(obj)
    own_doc = (obj.fget.__doc__ if isinstance(obj, property) and obj.fget else
               getattr(obj, "__doc__", None))
    if not doc_text:
        return [f"{qualname}: GL08"]
    if owner is not None and not own_doc:
        return []  # inherits its base's docstring (and contract)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        doc = NumpyDocString(doc_text)
    out = []
    if any("Unknown section" in str(w.message) for w in caught):
        out.append(f"{qualname}: GL06")
    sig = _signature(obj)
    if sig is None:
        return out
    params = {}
    for p in sig.parameters.values():
        if p.name in ("self", "cls"):
            continue
        prefix = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        params[p.name] = prefix + p.name
    sections = ("Parameters", "Other Parameters")
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj):
        sections += ("Attributes",)
    documented = _doc_entries(doc, *sections)
    plain = {n.lstrip("*"): d for n, d in documented.items()}
    if any(n not in plain for n in params):
        out.append(f"{qualname}: PR01")
    # a dataclass's Attributes may list more than its fields (properties)
    given = _doc_entries(doc, "Parameters", "Other Parameters")
    if any(n.lstrip("*") not in params for n in given):
        out.append(f"{qualname}: PR02")
    if any(_has_unit_suffix(n) and not _UNIT_BRACKET.search(d) for n, d in plain.items()):
        out.append(f"{qualname}: UNIT")
    return out


def _violations() -> set[str]:
    out: set[str] = set()
    for qualname, obj, owner in _public_callables():
        out.update(_checks(qualname, obj, owner))
    return out


#: Docstring gaps not fixed yet, ``"module.callable: CHECK"`` (codes of the module
#: docstring).  Fix one and remove it here: the test fails on a listed gap that is gone.
KNOWN_GAPS: frozenset[str] = frozenset({
    # ces_env/common/validation.py
    "ces_env.common.validation.Bool.check: GL08",
    "ces_env.common.validation.Choice.check: GL08",
    "ces_env.common.validation.Choice: PR01",
    "ces_env.common.validation.Int.check: GL08",
    "ces_env.common.validation.Int: PR01",
    "ces_env.common.validation.Real.check: GL08",
    "ces_env.common.validation.Real: PR01",
    "ces_env.common.validation.ValidationError.rebased: PR01",
    "ces_env.common.validation.ValidationError: PR01",
    "ces_env.common.validation.ValidationTypeError: PR01",
    "ces_env.common.validation.boolean: PR01",
    "ces_env.common.validation.choice: PR01",
    "ces_env.common.validation.finite: PR01",
    "ces_env.common.validation.in_range: PR01",
    "ces_env.common.validation.integer: PR01",
    "ces_env.common.validation.mapping: PR01",
    "ces_env.common.validation.non_negative: PR01",
    "ces_env.common.validation.path_like: PR01",
    "ces_env.common.validation.positive: PR01",
    "ces_env.common.validation.real_sequence: PR01",
    "ces_env.common.validation.replace_fields: PR01",
    "ces_env.common.validation.text: PR01",
    "ces_env.common.validation.text_sequence: PR01",
    "ces_env.common.validation.unit_of: PR01",
    # ces_env/env/batch.py
    "ces_env.env.batch.CarBatch.done: PR01",
    "ces_env.env.batch.CarBatch.failure: PR01",
    "ces_env.env.batch.CarBatch.info_row: PR01",
    "ces_env.env.batch.CarBatch.reset_car: PR01",
    "ces_env.env.batch.CarBatch.set_commands: PR01",
    "ces_env.env.batch.CarBatch.skip: PR01",
    "ces_env.env.batch.CarBatch.step: PR01",
    "ces_env.env.batch.actions_to_currents: PR01",
    "ces_env.env.batch.build_road: PR01",
    # ces_env/env/shell.py
    "ces_env.env.shell.ShellBuffers.args: PR01",
    "ces_env.env.shell.ShellBuffers.refill_noise: PR01",
    "ces_env.env.shell.ShellBuffers.set_car: PR01",
    "ces_env.env.shell.ShellBuffers.set_road_end: PR01",
    "ces_env.env.shell.ShellBuffers.summary: PR01",
    "ces_env.env.shell.ShellBuffers.term: PR01",
    "ces_env.env.shell.shell_reset: PR01",
    "ces_env.env.shell.shell_step_parallel: PR01",
    "ces_env.env.shell.sos_coefficients: PR01",
    # ces_env/metrics/ride.py
    "ces_env.metrics.ride.WeightingDesign: UNIT",
    "ces_env.metrics.ride.WeightingFilter: UNIT",
    "ces_env.metrics.ride.WeightingParameters: UNIT",
    "ces_env.metrics.ride.crest_factor: UNIT",
    "ces_env.metrics.ride.design_weighting: UNIT",
    "ces_env.metrics.ride.dynamic_tyre_load_ratio_rms: UNIT",
    "ces_env.metrics.ride.mtvv: UNIT",
    "ces_env.metrics.ride.ride_metrics: UNIT",
    "ces_env.metrics.ride.running_rms: UNIT",
    "ces_env.metrics.ride.solenoid_power: UNIT",
    "ces_env.metrics.ride.time_share_below: UNIT",
    "ces_env.metrics.ride.travel_usage: UNIT",
    "ces_env.metrics.ride.vdv: UNIT",
    "ces_env.metrics.ride.weight_signal: UNIT",
    "ces_env.metrics.ride.weighted_rms: UNIT",
    "ces_env.metrics.ride.weighting_gain: UNIT",
    # ces_env/physics/integrator.py
    "ces_env.physics.integrator.IntegrationError: PR01",
    "ces_env.physics.integrator.compiled_entry: PR01",
    "ces_env.physics.integrator.ros2_advance_ws: PR01",
    # ces_env/physics/system.py
    "ces_env.physics.system.QuarterCarSystem.command_and_events: PR01",
    "ces_env.physics.system.QuarterCarSystem.derivatives: PR01",
    "ces_env.physics.system.QuarterCarSystem.output: PR01",
    "ces_env.physics.system.QuarterCarSystem.reset: PR01",
    "ces_env.physics.system.QuarterCarSystem.set_car_params: PR01",
    "ces_env.physics.system.QuarterCarSystem.set_dyno: PR01",
    "ces_env.physics.system.QuarterCarSystem.set_road: PR01",
    "ces_env.physics.system.QuarterCarSystem.set_roads: PR01",
    "ces_env.physics.system.QuarterCarSystem.step: PR01",
    "ces_env.physics.system.ReducedValve: UNIT",
    "ces_env.physics.system.check_per_car_field: PR01",
    "ces_env.physics.system.damper_forces: PR01",
    "ces_env.physics.system.damper_side_maps: PR01",
    "ces_env.physics.system.differing_fields: PR01",
    "ces_env.physics.system.map_damper_force: PR01",
    "ces_env.physics.system.pack_car_damper: PR01",
    "ces_env.physics.system.pack_maps: PR01",
    "ces_env.physics.system.pack_static: PR01",
    "ces_env.physics.system.pack_valve: PR01",
    "ces_env.physics.system.project_dynamic: PR01",
    "ces_env.physics.system.project_reduced: PR01",
    "ces_env.physics.system.reduced_valve: PR01",
    "ces_env.physics.system.rhs_dynamic: PR01",
    "ces_env.physics.system.rhs_linear: PR01",
    "ces_env.physics.system.rhs_map: PR01",
    "ces_env.physics.system.step_dynamic: PR01",
    "ces_env.physics.system.step_dynamic_parallel: PR01",
    "ces_env.physics.system.step_linear: PR01",
    "ces_env.physics.system.step_linear_parallel: PR01",
    "ces_env.physics.system.step_map: PR01",
    "ces_env.physics.system.step_map_parallel: PR01",
    # ces_env/physics/tables.py
    "ces_env.physics.tables.laminar_shim_flow: PR01",
    "ces_env.physics.tables.load_table: PR01",
    "ces_env.physics.tables.main_table_illustrative: PR01",
    "ces_env.physics.tables.main_table_standard: PR01",
    "ces_env.physics.tables.pilot_table_from_geometry: PR01",
    "ces_env.physics.tables.pilot_table_standard: PR01",
    "ces_env.physics.tables.save_table: PR01",
    # ces_env/physics/valve.py
    "ces_env.physics.valve.MainStage: UNIT",
    "ces_env.physics.valve.Numerics: UNIT",
    "ces_env.physics.valve.Oil: UNIT",
    "ces_env.physics.valve.PilotStage: UNIT",
    "ces_env.physics.valve.Solenoid.force: PR01",
    "ces_env.physics.valve.Solenoid: UNIT",
    "ces_env.physics.valve.ValveModel.check_current: PR01",
    "ces_env.physics.valve.ValveModel.derivatives: PR01",
    "ces_env.physics.valve.ValveModel.flow_validity: UNIT",
    "ces_env.physics.valve.ValveModel.initial_state: PR01",
    "ces_env.physics.valve.ValveModel.simulate_reference: PR01",
    "ces_env.physics.valve.ValveParams.replace: PR01",
    "ces_env.physics.valve.ValveRun.output: PR01",
    "ces_env.physics.valve.ValveRun.state: PR01",
    "ces_env.physics.valve.ValveRun: UNIT",
    "ces_env.physics.valve.Volumes: UNIT",
    "ces_env.physics.valve.interp1: PR01",
    "ces_env.physics.valve.interval: PR01",
    "ces_env.physics.valve.interval_slope: PR01",
    "ces_env.physics.valve.laminar_turbulent: PR01",
    "ces_env.physics.valve.laminar_turbulent_slope: PR01",
    "ces_env.physics.valve.make_default_tables: PR01",
    "ces_env.physics.valve.signed_power: PR01",
    "ces_env.physics.valve.signed_sqrt: PR01",
    "ces_env.physics.valve.signed_sqrt_slope: PR01",
    "ces_env.physics.valve.stop_force: PR01",
    "ces_env.physics.valve.stop_force_slopes: PR01",
    "ces_env.physics.valve.valve_core: PR01",
    "ces_env.physics.valve.valve_core_jacobian: PR01",
    "ces_env.physics.valve.valve_jacobian: PR01",
    "ces_env.physics.valve.valve_project: PR01",
    "ces_env.physics.valve.valve_rhs: PR01",
    "ces_env.physics.valve.valve_run: PR01",
    # ces_env/roads/profile.py
    "ces_env.roads.profile.RoadProfile.height_ahead: UNIT",
    "ces_env.roads.profile.RoadProfile.time_series: UNIT",
    "ces_env.roads.profile.RoadProfile: UNIT",
    "ces_env.roads.profile.cosine_bump: UNIT",
    "ces_env.roads.profile.iso8608_band_variance: UNIT",
    "ces_env.roads.profile.iso8608_psd: UNIT",
    "ces_env.roads.profile.iso8608_road: UNIT",
    "ces_env.roads.profile.log_chirp: UNIT",
    "ces_env.roads.profile.pothole: UNIT",
    "ces_env.roads.profile.road_from_csv: UNIT",
    "ces_env.roads.profile.road_height_and_slope: UNIT",
    "ces_env.roads.profile.sine_road: UNIT",
    "ces_env.roads.profile.step: UNIT",
    # ces_env/tools/cli.py
    "ces_env.tools.cli.damper_main: PR01",
    "ces_env.tools.cli.valve_main: PR01",
    # ces_env/tools/dyno.py
    "ces_env.tools.dyno.DynoResult.equivalent_damping: PR01",
    "ces_env.tools.dyno.DynoResult.loop: PR01",
    "ces_env.tools.dyno.check_dyno_inputs: PR01",
    "ces_env.tools.dyno.plot_dyno: PR01",
    "ces_env.tools.dyno.read_dyno_csv: PR01",
    "ces_env.tools.dyno.run_default_dyno: PR01",
    "ces_env.tools.dyno.write_dyno: PR01",
    # ces_env/tools/flow_bench.py
    "ces_env.tools.flow_bench.SawtoothResult: UNIT",
    "ces_env.tools.flow_bench.SteadyMap.load: GL08",
    "ces_env.tools.flow_bench.SteadyMap.pressure_drop: PR01",
    "ces_env.tools.flow_bench.SteadyMap.save: PR01",
    "ces_env.tools.flow_bench.SteadyMap: UNIT",
    "ces_env.tools.flow_bench.StepResponse: PR01",
    "ces_env.tools.flow_bench.StepResponse: UNIT",
    "ces_env.tools.flow_bench.map_currents_a: PR01",
    "ces_env.tools.flow_bench.params_hash: PR01",
    "ces_env.tools.flow_bench.run_default_bench: PR01",
    "ces_env.tools.flow_bench.sawtooth_bench: PR02",
    "ces_env.tools.flow_bench.sawtooth_inputs: PR01",
    "ces_env.tools.flow_bench.steady_map: PR01",
    "ces_env.tools.flow_bench.step_response: PR01",
    # ces_env/tools/frequency.py
    "ces_env.tools.frequency.ConstantCurrent: PR01",
    "ces_env.tools.frequency.band_indices: PR01",
    "ces_env.tools.frequency.band_integral: PR01",
    "ces_env.tools.frequency.constant_current: PR01",
    "ces_env.tools.frequency.plot_frequency_responses: PR01",
    "ces_env.tools.frequency.steady_state_gain: PR01",
    "ces_env.tools.frequency.transmissibility: UNIT",
    "ces_env.tools.frequency.valve_damping: PR01",
    # controllers/agent.py
    "controllers.agent.AgentBundle.action_mode: GL08",
    "controllers.agent.AgentBundle.algo: GL08",
    "controllers.agent.AgentBundle.frame_stack: GL08",
    "controllers.agent.AgentBundle.mode_and_text: GL08",
    "controllers.agent.AgentBundle.name: GL08",
    "controllers.agent.AgentController.bind: PR01",
    "controllers.agent.AgentController.policy_action: PR01",
    "controllers.agent.bundle_label: PR01",
    "controllers.agent.is_bundle: PR01",
    "controllers.agent.read_manifest: PR01",
    # controllers/base.py
    "controllers.base.Controller.action: PR01",
    "controllers.base.Controller.command: PR01",
    "controllers.base.Controller.measure: PR01",
    "controllers.base.PolicyController.action: PR01",
    "controllers.base.PolicyController.bind: PR01",
    "controllers.base.PolicyController.policy_action: PR01",
    "controllers.base.PolicyController.reset: PR01",
    "controllers.base.as_controller: PR01",
    "controllers.base.current_to_action: PR01",
    "controllers.base.decision_hold_steps: PR01",
    # controllers/compare.py
    "controllers.compare.main: PR01",
    # controllers/estimator.py
    "controllers.estimator.QuarterCarKalmanFilter.from_env: UNIT",
    "controllers.estimator.road_velocity_intensity: UNIT",
    # controllers/executors.py
    "controllers.executors.LocalExecutor.map_groups: PR01",
    "controllers.executors.RayExecutor.map_groups: PR01",
    # controllers/inverse_map.py
    "controllers.inverse_map.InverseValveMap.force: PR01",
    "controllers.inverse_map.InverseValveMap.force_band: PR01",
    "controllers.inverse_map.InverseValveMap.from_env: PR01",
    "controllers.inverse_map.InverseValveMap.from_table: PR01",
    # controllers/observers.py
    "controllers.observers.EstimatorObservation.augment: PR01",
    "controllers.observers.EstimatorObservation.start: PR01",
    "controllers.observers.wrapper_class: PR01",
    # controllers/report/cli.py
    "controllers.report.cli.main: PR01",
    # controllers/report/config.py
    "controllers.report.config.BenchConfig.replace: PR01",
    "controllers.report.config.ScenarioSpec.is_event: GL08",
    "controllers.report.config.ScenarioSpec.name: GL08",
    "controllers.report.config.ScenarioSpec.road_kind: GL08",
    "controllers.report.config.sweep_name: PR01",
    # controllers/report/figures.py
    "controllers.report.figures.make_figures: PR01",
    "controllers.report.figures.plot_index_bars: PR01",
    "controllers.report.figures.plot_index_table: PR01",
    "controllers.report.figures.plot_scenario_bars: PR01",
    "controllers.report.figures.plot_traces: PR01",
    "controllers.report.figures.plot_valve_map: PR01",
    # controllers/report/output.py
    "controllers.report.output.check_out_dir: PR01",
    "controllers.report.output.report_json: PR01",
    "controllers.report.output.write_csv: PR01",
    "controllers.report.output.write_html: PR01",
    "controllers.report.output.write_markdown: PR01",
    # controllers/report/runner.py
    "controllers.report.runner.BenchResult.mean: PR01",
    "controllers.report.runner.ProgressBar.update: PR01",
    "controllers.report.runner.best_of: PR01",
    "controllers.report.runner.compute_indices: PR01",
    "controllers.report.runner.index_table_rows: PR01",
    "controllers.report.runner.scenario_table: PR01",
    "controllers.report.runner.summary_table: PR01",
    # controllers/tune.py
    "controllers.tune.Baseline.best_value: PR01",
    "controllers.tune.Baseline.objective: PR01",
    "controllers.tune.Baseline: UNIT",
    "controllers.tune.LawSpec.check_gains: PR01",
    "controllers.tune.LawSpec.make: PR01",
    "controllers.tune.LawSpec.to_kwargs: GL08",
    "controllers.tune.TuneResult.from_dict: PR01",
    "controllers.tune.TuneResult.load: PR01",
    "controllers.tune.TuneResult.save: PR01",
    "controllers.tune.Variable.from_unit: PR01",
    "controllers.tune.Variable.to_unit: PR01",
    "controllers.tune.main: PR01",
    "controllers.tune.save_tuned_gains: PR01",
    "controllers.tune.travel_metric: PR01",
    # training/cli.py
    "training.cli.main: PR01",
    "training.cli.parse_road_randomization: PR01",
    # training/envs.py
    "training.envs.evaluate_on_seeds: PR01",
    "training.envs.finite_or_nan: PR01",
    "training.envs.make_env: PR01",
    "training.envs.make_vec_env: PR01",
    # training/evaluate.py
    "training.evaluate.compare_controllers: PR01",
    "training.evaluate.env_config: PR01",
    "training.evaluate.evaluate_bundle: PR01",
    "training.evaluate.format_evaluation: PR01",
    "training.evaluate.goal_scenarios: PR01",
    "training.evaluate.scenario_for: UNIT",
    "training.evaluate.trained_roads: PR01",
    "training.evaluate.write_evaluation: PR01",
    # training/hyperparams.py
    "training.hyperparams.NNName.resolve: GL08",
    "training.hyperparams.NNName: PR01",
    "training.hyperparams.algorithm_class: PR01",
    "training.hyperparams.allowed_keys: PR01",
    "training.hyperparams.apply_overrides: PR01",
    "training.hyperparams.default_hyperparams_path: PR01",
    "training.hyperparams.model_kwargs: PR01",
    "training.hyperparams.parse_env_wrappers: PR01",
    "training.hyperparams.parse_normalize: PR01",
    "training.hyperparams.parse_policy_kwargs: PR01",
    "training.hyperparams.parse_value: PR01",
    "training.hyperparams.validate: PR01",
    "training.hyperparams.with_road_randomization: PR01",
    # training/protocol.py
    "training.protocol.held_out_seeds: PR01",
    "training.protocol.validation_seeds: PR01",
    # training/reference_returns.py
    "training.reference_returns.calibrate: PR01",
    "training.reference_returns.main: PR01",
    "training.reference_returns.markdown: PR01",
    "training.reference_returns.measure: PR01",
    "training.reference_returns.reference_for: PR01",
    # training/run.py
    "training.run.latest_checkpoint: PR01",
    "training.run.resume_run: PR01",
    "training.run.summarise: PR01",
    "training.run.summarise_dir: PR01",
    "training.run.summary_markdown: PR01",
    "training.run.task_name: PR01",
    "training.run.train: PR01",
    "training.run.train_run: PR01",
})


@pytest.fixture(scope="module")
def violations() -> set[str]:
    return _violations()


def test_docstrings_have_no_new_gaps(violations):
    new = sorted(violations - KNOWN_GAPS)
    assert not new, (
        "numpydoc docstring gaps (GL08 no docstring, PR01 parameter not documented, PR02 "
        "documented parameter not in the signature, GL06 unknown section, UNIT unit-suffixed "
        "parameter without [unit]):\n" + "\n".join(new))


def test_known_gaps_only_shrink(violations):
    fixed = sorted(KNOWN_GAPS - violations)
    assert not fixed, "fixed, remove them from KNOWN_GAPS:\n" + "\n".join(fixed)
