"""Per-car parameters: domain randomisation drawn per reset, or fixed values per car.

A parameter is named by its dotted path from the environment config: ``car.<field>``
(:class:`ces_env.physics.car.QuarterCarParams`), ``damper.<field>``
(:class:`ces_env.physics.damper.DamperParams`) or ``valve.<group>.<field>``
(:class:`ces_env.physics.valve.ValveParams`, e.g. ``valve.oil.kinematic_viscosity_m2_s``).  A
distribution is a tuple ``(kind, a, b)``:

==============  ===========================================================
kind            value drawn
==============  ===========================================================
``uniform``     uniform in [a, b] (the field's unit)
``loguniform``  log-uniform in [a, b], 0 < a
``normal``      normal, mean a, standard deviation b, truncated at +-3 b
``scale``       the nominal value times a uniform factor in [a, b]
==============  ===========================================================

Draws come from the car's seeded RNG at each reset (after its road), so a seeded
environment is reproducible and N single environments seeded ``s + j`` draw what the
batch seeded ``s`` draws.  Which fields a car may change alone depends on the fidelity
(:meth:`ces_env.physics.system.QuarterCarSystem.set_car_params`).  Nothing here is physics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass, replace
from typing import Any

import numpy as np

from ces_env.common.validation import mapping, real_sequence, text

KINDS = ("uniform", "loguniform", "normal", "scale")
ROOTS = ("car", "damper", "valve")


@dataclass(frozen=True)
class Distribution:
    """One parameter's distribution (module docstring).

    Attributes
    ----------
    kind : {"uniform", "loguniform", "normal", "scale"}
    a, b : float
        Bounds (uniform, loguniform, scale) or mean and standard deviation (normal), in
        the field's unit (scale: dimensionless factors).
    """

    kind: str
    a: float
    b: float

    def sample(self, rng: np.random.Generator, nominal: float) -> float:
        """One value for a car.

        Parameters
        ----------
        rng : numpy.random.Generator
            The car's generator.
        nominal : float
            The car's nominal value, in the field's unit (used by ``scale``).

        Returns
        -------
        float
        """
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.a), math.log(self.b))))
        if self.kind == "normal":
            z = float(np.clip(rng.standard_normal(), -3.0, 3.0))
            return self.a + self.b * z
        return nominal * float(rng.uniform(self.a, self.b))  # scale


def parse_distribution(path: str, spec: Any) -> Distribution:
    """A :class:`Distribution` from ``(kind, a, b)``.

    Parameters
    ----------
    path : str
        The dotted field path, named in the error message.
    spec : Distribution or sequence
        ``(kind, a, b)``; a Distribution is returned as it is.

    Returns
    -------
    Distribution

    Raises
    ------
    ValueError
        A malformed ``spec``.
    """
    if isinstance(spec, Distribution):
        return spec
    if (not isinstance(spec, Sequence) or isinstance(spec, str) or len(spec) != 3
            or spec[0] not in KINDS):
        raise ValueError(f"randomize[{path!r}] = {spec!r} must be (kind, a, b) with kind one "
                         f"of {KINDS}")
    kind = spec[0]
    vals = []
    for name, v in zip(("a", "b"), spec[1:], strict=True):
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) \
                or not math.isfinite(float(v)):
            raise ValueError(f"randomize[{path!r}] {name} = {v!r} must be a finite real number")
        vals.append(float(v))
    a, b = vals
    if kind == "normal":
        if b < 0:
            raise ValueError(f"randomize[{path!r}]: the standard deviation {b!r} must be >= 0")
    elif not a <= b:
        raise ValueError(f"randomize[{path!r}]: need a <= b, got a = {a!r}, b = {b!r}")
    if kind in ("loguniform", "scale") and a <= 0:
        raise ValueError(f"randomize[{path!r}]: {kind} needs a > 0, got {a!r}")
    return Distribution(kind, a, b)


def resolve(root: Mapping[str, Any], path: str) -> float:
    """The nominal value at a dotted ``path``.

    Parameters
    ----------
    root : mapping
        ``{"car": ..., "damper": ..., "valve": ...}``.
    path : str
        E.g. ``"car.sprung_mass_kg"``.

    Returns
    -------
    float
        In the field's unit.

    Raises
    ------
    ValueError
        The path names no real-valued (not bool) field.
    """
    parts = path.split(".")
    if len(parts) < 2 or parts[0] not in ROOTS:
        raise ValueError(f"randomize key {path!r} must start with one of {ROOTS} and name a "
                         "field, e.g. 'car.sprung_mass_kg'")
    obj: Any = root[parts[0]]
    for k, part in enumerate(parts[1:], start=1):
        if not is_dataclass(obj):
            raise ValueError(f"randomize key {path!r}: {'.'.join(parts[:k])} has no fields")
        names = [f.name for f in fields(obj)]
        if part not in names:
            raise ValueError(f"randomize key {path!r}: {type(obj).__name__} has no field "
                             f"{part!r}; known: {sorted(names)}")
        obj = getattr(obj, part)
    if isinstance(obj, bool) or not isinstance(obj, int | float):
        raise ValueError(f"randomize key {path!r} is not a real-valued field "
                         f"(its value is {obj!r})")
    return float(obj)


def apply(values: Mapping[str, float], car: Any, damper: Any, valve: Any
          ) -> tuple[Any, Any, Any]:
    """The (car, damper, valve) dataclasses with the dotted-path ``values`` set.

    Parameters
    ----------
    values : mapping of str to float
        Dotted path -> value, in the field's unit.
    car, damper, valve : dataclass
        The nominal parameters.

    Returns
    -------
    tuple
        The changed ``(car, damper, valve)``.

    Raises
    ------
    ValueError
        A value the dataclass rejects (its message prefixed with the path).
    """
    roots = {"car": car, "damper": damper, "valve": valve}
    for path, value in values.items():
        parts = path.split(".")
        try:
            roots[parts[0]] = _set(roots[parts[0]], parts[1:], value)
        except ValueError as e:
            raise ValueError(f"{path} = {value!r}: {e}") from None
    return roots["car"], roots["damper"], roots["valve"]


def _set(obj: Any, parts: list[str], value: float) -> Any:
    if len(parts) == 1:
        return replace(obj, **{parts[0]: value})
    return replace(obj, **{parts[0]: _set(getattr(obj, parts[0]), parts[1:], value)})


def check_per_car(per_car: Mapping[str, Any], n_cars: int) -> dict[str, np.ndarray]:
    """Explicit per-car values ``{path: N values}`` as float arrays, checked.

    Each path's values are a list, tuple or 1-d array of ``n_cars`` real numbers (ints or
    floats, finite; not bools, strings or None), checked by
    :func:`ces_env.common.validation.real_sequence` as ``per_car['<path>'][k]``.

    Parameters
    ----------
    per_car : mapping
        Dotted path -> one value per car.
    n_cars : int
        Cars in the batch.

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    TypeError
        (:class:`ces_env.common.validation.ValidationTypeError`, also a ValueError) Not a
        mapping, a key that is not a string, or values that are not real numbers.
    ValueError
        Not ``n_cars`` values, or a value that is not finite.
    """
    out = {}
    for path, vals in mapping("per_car", per_car, "path: N values").items():
        text("per_car key", path)
        out[path] = np.array(real_sequence(f"per_car[{path!r}]", vals, min_len=n_cars,
                                           max_len=n_cars), dtype=float)
    return out
