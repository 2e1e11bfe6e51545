"""The one loader of the ``ces-bench`` scenario file and its field specs.

:func:`read_section` turns a mapping of the file into a typed dataclass (unknown keys
refused, listing the allowed ones), whose ``__post_init__`` checks its fields with
:func:`ces_env.common.validation.check_fields` and the specs of the validation layer
(:class:`~ces_env.common.validation.Real`, :class:`~ces_env.common.validation.Int`,
:class:`~ces_env.common.validation.Bool`, :class:`~ces_env.common.validation.Choice`, ...)
and the few of the file defined here
(key sets, seeds, name lists); a refusal names the range (the specs add it).  A
:class:`~ces_env.common.validation.ValidationError` becomes a :class:`ConfigError` under the
key's dotted path in the file (``scenarios[2] (C-25mps).duration_s = -1 is outside the
allowed range (0.0, 3600.0] s``).

May import :mod:`ces_env` only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ces_env.common.validation import (
    ValidationError,
    ValidationTypeError,
    integer,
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
    """``data`` as a dict if it is a mapping whose keys are all ``allowed``.

    Parameters
    ----------
    where : str
        The mapping's name in messages.
    data : object
        The raw value.
    allowed : sequence of str
        The allowed keys.

    Returns
    -------
    dict

    Raises
    ------
    ValidationTypeError
        ``data`` is not a mapping.
    ValidationError
        An unknown key (the message lists the allowed ones).
    """
    if not isinstance(data, Mapping):
        raise ValidationTypeError(where, data, "is not a mapping", message=(
            f"{where} must be a mapping with keys {list(allowed)}, got {data!r}"))
    for k in data:
        if k not in allowed:
            raise ValidationError(f"{where}.{k}", data[k], "is not a key", message=(
                f"{where}: unknown key {k!r}; allowed keys: {list(allowed)}"))
    return dict(data)


def road_keys() -> list[str]:
    """The keys of a scenario's ``road``: the :class:`ces_env.env.config.RoadConfig` fields."""
    return list(section_keys(RoadConfig))


def env_keys() -> list[str]:
    """The keys of a scenario's ``env``: the :class:`ces_env.env.config.EnvConfig` fields
    but :data:`ENV_RESERVED`."""
    return [k for k in section_keys(EnvConfig) if k not in ENV_RESERVED]


@dataclass(frozen=True)
class Keys:
    """A mapping (None: empty) whose keys are among ``names``.

    Parameters
    ----------
    names : sequence of str or callable
        The allowed keys, or a function that returns them (the EnvConfig and RoadConfig
        fields are looked up when needed).
    """

    names: Any

    def check(self, name: str, value: Any) -> dict[str, Any]:
        """The mapping as a dict ({} for None), its keys checked (:func:`check_keys`).

        Parameters
        ----------
        name : str
            The value's dotted name in messages (``BenchFile.seeds``).
        value : object
            The raw value from the file.

        Returns
        -------
        dict

        Raises
        ------
        ValidationError
            Not a mapping, or an unknown key.
        """
        names = self.names() if callable(self.names) else self.names
        return check_keys(name, {} if value is None else value, names)


@dataclass(frozen=True)
class Seeds:
    """Road seeds: a non-empty list of distinct integers >= 0, or ``n`` for 0..n-1.

    Parameters
    ----------
    optional : bool
        Accept None (the section's seeds are then the file's default).
    """

    optional: bool = False

    def check(self, name: str, value: Any) -> tuple[int, ...] | None:
        """The seeds as a tuple of int (``n``, 1 to 10000, gives ``range(n)``).

        Parameters
        ----------
        name : str
            The value's dotted name in messages (``BenchFile.seeds``).
        value : object
            The raw value from the file.

        Returns
        -------
        tuple of int or None
            None only for None with :attr:`optional`.

        Raises
        ------
        ValidationError
            Not a non-empty list of integers in [0, 2**31 - 1], or duplicates.
        """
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
        """The names as a tuple, or None for ``all`` (or None).

        Parameters
        ----------
        name : str
            The value's dotted name in messages (``BenchFile.seeds``).
        value : object
            The raw value from the file.

        Returns
        -------
        tuple of str or None

        Raises
        ------
        ValidationError
            Neither ``all`` nor a list of strings.
        """
        if value == "all" or value is None:
            return None
        if isinstance(value, list | tuple) and all(isinstance(c, str) for c in value):
            return tuple(value)
        raise ValidationTypeError(name, value, "must be 'all' or a list of controller names")


@dataclass(frozen=True)
class NonEmptyList:
    """A non-empty list (its items are read by their own section).

    Parameters
    ----------
    what : str
        What the items are, in the message (``mappings with keys [...]``).
    """

    what: str

    def check(self, name: str, value: Any) -> Any:
        """The value, unchanged, if it is a non-empty list or tuple.

        Parameters
        ----------
        name : str
            The value's dotted name in messages (``BenchFile.seeds``).
        value : object
            The raw value from the file.

        Returns
        -------
        list or tuple

        Raises
        ------
        ValidationError
            Not a non-empty list or tuple.
        """
        if not isinstance(value, list | tuple) or not value:
            raise ValidationTypeError(name, value, f"must be a non-empty list of {self.what}")
        return value


def default_reference_current_a() -> float:
    """The default reference current of the passive sweep [A]: the solenoid's minimum."""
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

    ``cls`` (a dataclass type) checks its fields on construction (``__post_init__``, with
    :func:`~ces_env.common.validation.check_fields`); its fields are the section's keys.

    Parameters
    ----------
    where : str
        The section's name in messages about its keys (``scenarios[2] (C-25mps)``).
    data : mapping or None
        The section (None: empty, every field its default).
    root : str, optional
        The dotted path of the section's fields in messages (default ``where``; ``""``:
        the top level, whose fields are named alone: ``seeds = ...``).

    Returns
    -------
    object
        An instance of ``cls``.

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
