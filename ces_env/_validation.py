"""Scalar input checks shared by the physics modules.

Each raises ValueError naming the field, the value and the allowed range.
"""

from __future__ import annotations

import math
from typing import Any


def finite(name: str, value: Any) -> float:
    """``value`` as a finite float, or ValueError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return x


def positive(name: str, value: Any) -> float:
    """``value`` as a finite float > 0, or ValueError naming ``name``."""
    x = finite(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0 (allowed range (0, inf)), got {x!r}")
    return x


def non_negative(name: str, value: Any) -> float:
    """``value`` as a finite float >= 0, or ValueError naming ``name``."""
    x = finite(name, value)
    if x < 0.0:
        raise ValueError(f"{name} must be >= 0 (allowed range [0, inf)), got {x!r}")
    return x


def in_range(name: str, value: Any, lo: float, hi: float) -> float:
    """``value`` as a finite float in ``[lo, hi]``, or ValueError naming field and range."""
    x = finite(name, value)
    if not lo <= x <= hi:
        raise ValueError(f"{name} = {x!r} is outside the allowed range [{lo}, {hi}]")
    return x


def replace_fields(obj: Any, changes: dict[str, Any]) -> Any:
    """``dataclasses.replace`` of flat fields; unknown names raise ValueError listing them."""
    from dataclasses import fields, replace

    known = {f.name for f in fields(obj)}
    unknown = sorted(set(changes) - known)
    if unknown:
        raise ValueError(f"unknown {type(obj).__name__} field(s) {unknown}; "
                         f"known: {sorted(known)}")
    return replace(obj, **changes)


def merge_dataclass(obj: Any, changes: dict[str, Any]) -> Any:
    """Recursive ``dataclasses.replace``: nested dataclasses take dicts; unknown keys raise.

    ``merge_dataclass(cfg, {"road": {"road_class": "D"}})`` changes one nested field and
    keeps every other default (a shallow ``dict.update`` would drop them).
    """
    from dataclasses import fields, is_dataclass, replace

    names = {f.name for f in fields(obj)}
    updates: dict[str, Any] = {}
    for key, value in changes.items():
        if key not in names:
            raise ValueError(
                f"{type(obj).__name__} has no field {key!r}; known fields: {sorted(names)}")
        current = getattr(obj, key)
        if isinstance(value, dict) and is_dataclass(current):
            updates[key] = merge_dataclass(current, value)
        else:
            updates[key] = value
    return replace(obj, **updates)
