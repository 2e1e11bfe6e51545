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

There are no exceptions lists: every public callable of the three packages passes both.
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
from ces_env.env.full_car import SemiActiveFullCarEnv, SemiActiveFullCarVectorEnv
from ces_env.env.full_car_config import FullCarConfig
from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv
from ces_env.physics.car import QuarterCarParams
from ces_env.physics.damper import DamperParams
from ces_env.physics.full_car import FullCarParams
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


_TASK = "ces_env/SemiActiveQuarterCar-Comfort-v1"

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
    "ces_env.env.presets.make_deprecated_env":
        lambda k, _: presets.make_deprecated_env("SemiActiveQuarterCar-v0", **{k: 1}),
    "ces_env.env.presets.make_deprecated_vector_env":
        lambda k, _: presets.make_deprecated_vector_env(
            num_envs=1, deprecated_id="ces_env/SemiActiveQuarterCar-Comfort-v0", **{k: 1}),
    "ces_env.env.sb3.CesVecEnv": lambda k, _: sb3.CesVecEnv(1, **{k: 1}),
    "ces_env.env.sb3.BatchVecEnv.env_method":
        lambda k, _: sb3.CesVecEnv(1, episode_duration_s=0.05).env_method("reset", **{k: 1}),
    "ces_env.env.sb3.FullCarVecEnv": lambda k, _: sb3.FullCarVecEnv(1, **{k: 1}),
    "ces_env.env.sb3.make_sb3_vec_env": lambda k, _: sb3.make_sb3_vec_env(None, 1, **{k: 1}),
    "ces_env.env.single.SemiActiveQuarterCarEnv":
        lambda k, _: SemiActiveQuarterCarEnv(**{k: 1}),
    "ces_env.env.vector.SemiActiveQuarterCarVectorEnv":
        lambda k, _: SemiActiveQuarterCarVectorEnv(1, **{k: 1}),
    "ces_env.env.full_car.SemiActiveFullCarEnv":
        lambda k, _: SemiActiveFullCarEnv(**{k: 1}),
    "ces_env.env.full_car.SemiActiveFullCarVectorEnv":
        lambda k, _: SemiActiveFullCarVectorEnv(1, **{k: 1}),
    "ces_env.env.full_car_config.FullCarConfig.from_arguments":
        lambda k, _: FullCarConfig.from_arguments(None, {k: 1}),
    "ces_env.env.full_car_config.FullCarConfig.replace":
        lambda k, _: FullCarConfig().replace(**{k: 1}),
    "ces_env.physics.car.QuarterCarParams.replace":
        lambda k, _: QuarterCarParams().replace(**{k: 1}),
    "ces_env.physics.full_car.FullCarParams.replace":
        lambda k, _: FullCarParams().replace(**{k: 1}),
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
    "ces_env.tools.fit_damper.DamperFit": (
        "a fit's result record: its `overrides` field is the fitted parameter file the fit "
        "wrote (checked when loaded by DamperParams.replace), not a keyword-override input"),
    "ces_env.tools.fit_valve.VariantFit": (
        "a fit's result record: its `overrides` field is the fitted parameter file the fit "
        "wrote (checked when loaded by ValveParams.replace), not a keyword-override input"),
    "ces_env.tools.fit_valve_step.StepFit": (
        "a fit's result record: its `overrides` field holds the fitted dynamic parameters "
        "(merged into the parameter file, checked when loaded by ValveParams.replace), not "
        "a keyword-override input"),
    "ces_env.tools.fit_valve_step.JointFit": (
        "a fit's result record: its `overrides` field holds the jointly fitted parameters "
        "(the parameter file's, checked when loaded by ValveParams.replace), not a "
        "keyword-override input"),
}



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


@pytest.mark.parametrize("qualname", sorted(KWARG_CALLS))
def test_unknown_keyword_is_rejected(qualname, tmp_path):
    call = KWARG_CALLS[qualname]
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


def test_every_public_callable_has_a_numpydoc_docstring_with_units():
    gaps = sorted(_violations())
    assert not gaps, (
        "numpydoc docstring gaps (GL08 no docstring, PR01 parameter not documented, PR02 "
        "documented parameter not in the signature, GL06 unknown section, UNIT unit-suffixed "
        "parameter without [unit]):\n" + "\n".join(gaps))
