"""The one loader of the ``ces-bench`` scenario file and its field specs.

:func:`read_section` turns a mapping of the file into a typed dataclass (unknown keys
refused, listing the allowed ones), whose ``__post_init__`` checks its fields with
:func:`check_section_fields`: :func:`ces_env.common.validation.check_fields` with the
specs of the validation layer (:class:`~ces_env.common.validation.Real`,
:class:`~ces_env.common.validation.Int`, :class:`~ces_env.common.validation.Bool`,
:class:`~ces_env.common.validation.Choice`) and the few of the file defined here (key sets,
seeds, text, number lists, name lists); a refusal names the range.  A
:class:`~ces_env.common.validation.ValidationError` becomes a :class:`ConfigError` under the
key's dotted path in the file (``scenarios[2] (C-25mps).duration_s = -1 is outside the
allowed range (0.0, 3600.0] s``).

May import :mod:`ces_env` only.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ces_env.common.validation import (
    Int,
    Real,
    ValidationError,
    ValidationTypeError,
    check_fields,
    integer,
    real_sequence,
    text,
)
from ces_env.env.config import EnvConfig, RoadConfig
from ces_env.physics.valve import ValveParams

#: EnvConfig fields a scenario sets through its own keys (not through ``env``).
ENV_RESERVED = ("fidelity", "episode_duration_s", "road", "action_mode")


class ConfigError(ValueError):
    """A malformed scenario file: the message names the key and the allowed values."""

# =======================================================================================
# Field specs of the file (beside those of ces_env.common.validation)
# =======================================================================================
def check_keys(where: str, data: Any, allowed: Sequence[str]) -> dict[str, Any]:
    """``data`` as a dict if it is a mapping whose keys are all ``allowed``."""
    if not isinstance(data, Mapping):
        raise ValidationTypeError(where, data, "is not a mapping", message=(
            f"{where} must be a mapping with keys {list(allowed)}, got {data!r}"))
    for k in data:
        if k not in allowed:
            raise ValidationError(f"{where}.{k}", data[k], "is not a key", message=(
                f"{where}: unknown key {k!r}; allowed keys: {list(allowed)}"))
    return dict(data)


def road_keys() -> list[str]:
    return [f.name for f in dataclasses.fields(RoadConfig)]


def env_keys() -> list[str]:
    return [f.name for f in dataclasses.fields(EnvConfig) if f.name not in ENV_RESERVED]


@dataclass(frozen=True)
class Keys:
    """A mapping (None: empty) whose keys are among ``names`` (a sequence, or a function
    that returns one: the EnvConfig and RoadConfig fields are looked up when needed)."""

    names: Any

    def check(self, name: str, value: Any) -> dict[str, Any]:
        names = self.names() if callable(self.names) else self.names
        return check_keys(name, {} if value is None else value, names)


@dataclass(frozen=True)
class Text:
    """A string."""

    def check(self, name: str, value: Any) -> str:
        return text(name, value)


@dataclass(frozen=True)
class Reals:
    """A list of real numbers in ``[lo, hi]`` (:func:`~ces_env.common.validation.real_sequence`)."""

    lo: float
    hi: float
    min_len: int = 0
    increasing: bool = False
    unit: str | None = None

    def check(self, name: str, value: Any) -> tuple[float, ...]:
        return real_sequence(name, value, self.lo, self.hi, unit=self.unit,
                             min_len=self.min_len, increasing=self.increasing)


@dataclass(frozen=True)
class Seeds:
    """Road seeds: a non-empty list of distinct integers >= 0, or ``n`` for 0..n-1."""

    optional: bool = False

    def check(self, name: str, value: Any) -> tuple[int, ...] | None:
        if value is None and self.optional:
            return None
        if isinstance(value, int) and not isinstance(value, bool):
            return tuple(range(integer(name, value, 1, 10_000)))
        if not isinstance(value, list | tuple) or not value:
            raise ValidationTypeError(name, value, "must be a non-empty list of integers >= 0 "
                                      "(or an integer n for 0..n-1)")
        out = tuple(integer(f"{name}[{k}]", s, 0, 2**31 - 1) for k, s in enumerate(value))
        if len(set(out)) != len(out):
            raise ValidationError(name, list(out), "has duplicates")
        return out


@dataclass(frozen=True)
class Names:
    """``all`` (or None): every controller; else a list of controller names."""

    def check(self, name: str, value: Any) -> tuple[str, ...] | None:
        if value == "all" or value is None:
            return None
        if isinstance(value, list | tuple) and all(isinstance(c, str) for c in value):
            return tuple(value)
        raise ValidationTypeError(name, value, "must be 'all' or a list of controller names")


@dataclass(frozen=True)
class NonEmptyList:
    """A non-empty list (its items are read by their own section)."""

    what: str

    def check(self, name: str, value: Any) -> Any:
        if not isinstance(value, list | tuple) or not value:
            raise ValidationTypeError(name, value, f"must be a non-empty list of {self.what}")
        return value


def _allowed(spec: Any) -> str:
    """The allowed range of a :class:`Real`, :class:`Int` or :class:`Reals` spec."""
    if isinstance(spec, Real | Reals) and not (math.isinf(spec.lo) and math.isinf(spec.hi)):
        lo_open, hi_open = (spec.lo_open, spec.hi_open) if isinstance(spec, Real) else (0, 0)
        return f"{'(' if lo_open else '['}{spec.lo!r}, {spec.hi!r}{')' if hi_open else ']'}"
    if isinstance(spec, Int) and (spec.lo is not None or spec.hi is not None):
        return f"[{spec.lo}, {spec.hi}] (an integer)"
    return ""


def check_section_fields(obj: Any, specs: Mapping[str, Any]) -> None:
    """:func:`~ces_env.common.validation.check_fields`; every refusal names the range."""
    try:
        check_fields(obj, specs)
    except ValidationError as exc:
        field_name = exc.path.rsplit(".", 1)[-1].split("[", 1)[0]
        rng = _allowed(specs.get(field_name))
        if not rng or exc._message is not None or "range" in exc.problem:
            raise
        raise type(exc)(exc.path, exc.value, f"{exc.problem}; allowed range {rng}") from None


def default_reference_current_a() -> float:
    return solenoid_range_a()[0]


def solenoid_range_a() -> tuple[float, float]:
    """The current range of the default valve's solenoid [A]."""
    sol = ValveParams().solenoid
    return sol.current_min_a, sol.current_max_a

def section_keys(cls: type) -> tuple[str, ...]:
    """The keys of a section: the fields of its dataclass."""
    return tuple(f.name for f in dataclasses.fields(cls))

# =======================================================================================
# The loader
# =======================================================================================
def read_section(cls: type, where: str, data: Any, root: str | None = None) -> Any:
    """The one loader: a mapping of the file as the typed dataclass ``cls``.

    Parameters
    ----------
    cls : dataclass type
        Checks its fields on construction (``__post_init__``, with
        :func:`~ces_env.common.validation.check_fields`).
    where : str
        The section's name in messages about its keys (``scenarios[2] (C-25mps)``).
    data : mapping or None
        The section (None: empty, every field its default).
    root : str, optional
        The dotted path of the section's fields in messages (default ``where``; ``""``:
        the top level, whose fields are named alone: ``seeds = ...``).

    Raises
    ------
    ConfigError
        An unknown key, or a field's :class:`~ces_env.common.validation.ValidationError`
        under its dotted path.
    """
    root = where if root is None else root
    try:
        given = check_keys(where, {} if data is None else data, section_keys(cls))
        return cls(**given)
    except ValidationError as exc:
        msg, name = str(exc), cls.__name__
        if msg.startswith(name) and msg[len(name):len(name) + 1] in (".", ":", " "):
            msg = root + msg[len(name):] if root else msg[len(name) + 1:].lstrip()
        raise ConfigError(msg) from None
