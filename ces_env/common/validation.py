"""The one validation layer of the package: every public entry point checks through it.

Every parameter dataclass (:mod:`ces_env.env.config`, :mod:`ces_env.physics.car`,
:mod:`ces_env.physics.damper`, :mod:`ces_env.physics.valve`,
:class:`ces_env.physics.system.SystemNumerics`), the
road generators (:mod:`ces_env.roads`), the metrics and the flow bench validate their
inputs with the helpers below, so that a value is either accepted as what it says it is or
rejected with a message that names the field (its dotted path), the value, the allowed
range and the unit.  What they guarantee:

* **a real number is a real number**: ``int``, ``float``, a numpy integer or floating
  scalar (or a 0-d array of one); never a ``bool`` (``True`` is not 1 s), a ``str``
  (``"1e-3"``), a ``complex``, ``None``, a list or an array; finite (no NaN, no inf); in its
  range.  Accepted values are stored as Python ``float`` (so ``400`` and
  ``numpy.float32(400)`` give the parameters ``400.0`` gives);
* an integer field takes an integer (not a bool, not ``2.0``); a bool field takes only
  ``True``/``False`` (not ``"no"``, not 0/1); a choice is one of its listed values;
* a sequence field takes a list or tuple (or 1-d array) of valid items and rejects a
  scalar and a string (``"deflection"`` is not a sequence of sensor names); a mapping
  field takes a mapping;
* wrong *types* raise :class:`ValidationTypeError`, wrong *values* :class:`ValidationError`;
  the first is a ``TypeError`` and the second a ``ValueError``, and both are
  ``ValueError`` (code that caught ``ValueError`` keeps working);
* nested overrides (:func:`merge_dataclass`, e.g. ``EnvConfig().replace(reward={...})``)
  re-raise a nested field's error under its full dotted path:
  ``EnvConfig.reward.comfort_ref_m_s2 = 1e-300 is outside the allowed range
  [0.01, 100.0] m/s^2``.

:func:`check_range` is the one range check; :func:`finite`, :func:`positive`,
:func:`non_negative` and :func:`in_range` are its common forms.  A field's unit is read
from its name (``_m``, ``_kg``, ``_n_per_m``, ...; :func:`unit_of`).  :func:`lookup` is the one
lookup of a name among named things (laws, objectives), with its one message.

Why it is over 700 lines: the one validation layer is one idea; about 380 lines are code
and the rest the numpydoc docstrings of its helpers, which the API reference and every
error message the package gives rest on.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass, replace
from typing import Any

import numpy as np

__all__ = [
    "ValidationError", "ValidationTypeError", "unit_of", "real", "finite", "check_range",
    "in_range", "positive", "non_negative", "integer", "boolean", "choice", "lookup", "text",
    "path_like", "sequence", "real_sequence", "text_sequence", "mapping", "Real", "Int",
    "Bool",
    "Choice", "Text", "Reals", "check_fields", "replace_fields", "merge_dataclass",
]


def _show(value: Any, limit: int = 120) -> str:
    """``repr`` of a value, shortened for a message."""
    try:
        text = " ".join(repr(value).split())  # one line (numpy arrays print several)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still reported
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _num(x: float) -> str:
    """A bound as messages print it (``60.0``, ``1e-06``, ``inf``)."""
    return repr(float(x)) if math.isfinite(x) else ("inf" if x > 0 else "-inf")


#: Default of :class:`ValidationError`'s ``value``: told apart from a rejected None.
_MESSAGE_ONLY = object()


class ValidationError(ValueError):
    """A value rejected by the validation layer.

    Parameters
    ----------
    path : str
        Dotted path of the field (``EnvConfig.reward.comfort_ref_m_s2``); given alone, the
        whole message (see Notes).
    value : Any, optional
        The rejected value.
    problem : str, optional
        What is wrong with it and what is allowed.
    message : str, optional
        The whole message; default ``"<path> = <value> <problem>"``.

    Notes
    -----
    ``ValidationError("some message")`` (one argument) is the form Python's own
    exceptions take, and the one libraries use to re-raise an exception with more
    context: ``gymnasium.make`` re-raises a ``TypeError`` from the environment creator
    as ``type(e)(f"{e} was raised from the environment creator ...")``.  Such an error
    keeps the message whole; its ``path`` is ``""``, its ``value`` None and its
    ``problem`` the message.

    Attributes
    ----------
    path : str
        Dotted path of the field (``EnvConfig.reward.comfort_ref_m_s2``).
    value : Any
        The rejected value.
    problem : str
        What is wrong with it and what is allowed (``is outside the allowed range ...``).
    """

    def __init__(self, path: str, value: Any = _MESSAGE_ONLY, problem: str | None = None,
                 message: str | None = None) -> None:
        if value is _MESSAGE_ONLY and problem is None and message is None:
            # one argument: a whole message (Python's exception form, used by re-raisers)
            path, value, problem, message = "", None, str(path), str(path)
        elif value is _MESSAGE_ONLY or problem is None:
            raise TypeError("ValidationError takes (message) or (path, value, problem"
                            "[, message])")
        self.path = path
        self.value = value
        self.problem = problem
        self._message = message
        super().__init__(message if message is not None
                         else f"{path} = {_show(value)} {problem}")

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (self.path, self.value, self.problem, self._message))

    def rebased(self, old_root: str, new_root: str) -> ValidationError:
        """The same error with the path's root ``old_root`` replaced by ``new_root``.

        A path that does not start with ``old_root`` is prefixed with ``new_root.``; a
        custom message that starts with ``old_root`` has that root replaced too.

        Parameters
        ----------
        old_root : str
            The root the path has now (a class name, ``EnvConfig``).
        new_root : str
            The dotted path it takes instead (``EnvConfig.reward``).

        Returns
        -------
        ValidationError
            A new error of the same type.
        """
        path = self.path
        if path == old_root or path.startswith(old_root + ".") \
                or path.startswith(old_root + "["):
            path = new_root + path[len(old_root):]
        else:
            path = f"{new_root}.{path}"
        msg = self._message
        if msg is not None and msg.startswith(old_root):
            msg = new_root + msg[len(old_root):]
        return type(self)(path, self.value, self.problem, msg)


class ValidationTypeError(ValidationError, TypeError):
    """A value of the wrong type (a ``TypeError`` that is also a :class:`ValidationError`).

    Parameters
    ----------
    path : str
        Dotted path of the field.
    value : Any, optional
        The rejected value.
    problem : str, optional
        What is wrong with it and what is allowed.
    message : str, optional
        The whole message; default ``"<path> = <value> <problem>"``.

    Notes
    -----
    Like :class:`ValidationError`, constructible from a single message.
    """


# ------------------------------------------------------------------------------------
# Units from field names
# ------------------------------------------------------------------------------------
#: Field-name suffixes and their units, longest first (the package puts the unit in the
#: name of every dimensional field).
_UNIT_SUFFIXES: tuple[tuple[str, str], ...] = tuple(sorted((
    ("_n_s_per_m", "N s/m"), ("_n_per_m", "N/m"), ("_m3_s_pa", "m^3/(s Pa)"),
    ("_m2_s", "m^2/s"), ("_kg_m3", "kg/m^3"), ("_m_s2", "m/s^2"), ("_m3_s", "m^3/s"),
    ("_m_s", "m/s"), ("_m3", "m^3"), ("_m2", "m^2"), ("_kg", "kg"), ("_pa", "Pa"),
    ("_hz", "Hz"), ("_deg", "deg"), ("_ohm", "ohm"), ("_lpm", "L/min"), ("_a", "A"),
    ("_s", "s"), ("_m", "m"), ("_n", "N"),
), key=lambda p: -len(p[0])))


def unit_of(name: str) -> str:
    """The unit a field's name carries (``"speed_m_s"`` -> ``"m/s"``; ``""`` if none).

    Only the last component of a dotted path counts; an index (``[k]``) is ignored.

    Parameters
    ----------
    name : str
        Field name or dotted path (``EnvConfig.road.speed_m_s``, ``noise_std_m[0]``).

    Returns
    -------
    str
        The unit (``"N s/m"``, ``"m^3/s"``) of the longest matching suffix, or ``""``.
    """
    leaf = name.rsplit(".", 1)[-1].split("[", 1)[0].lower()
    for suffix, unit in _UNIT_SUFFIXES:
        if leaf.endswith(suffix):
            return unit
    return ""


def _with_unit(text: str, unit: str) -> str:
    return f"{text} {unit}" if unit else text


# ------------------------------------------------------------------------------------
# Scalars
# ------------------------------------------------------------------------------------
def _is_bool(value: Any) -> bool:
    return isinstance(value, bool | np.bool_)


def _type_name(value: Any) -> str:
    return type(value).__name__


def real(name: str, value: Any, unit: str | None = None) -> float:
    """``value`` as a finite Python float, or an error naming ``name``.

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        ``int``, ``float``, numpy real scalar or 0-d real array.
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.

    Returns
    -------
    float

    Raises
    ------
    ValidationTypeError
        Not a real number: bool, str, complex, None, sequence, array, ...
    ValidationError
        NaN or infinite.
    """
    unit = unit_of(name) if unit is None else unit
    if isinstance(value, float | int) and not isinstance(value, bool):
        x = float(value)  # the common case first (np.float64 is a float)
    elif isinstance(value, numbers.Real) and not _is_bool(value):
        x = float(value)
    elif (isinstance(value, np.ndarray) and value.ndim == 0
          and value.dtype.kind in "fiu"):
        x = float(value)
    else:
        raise ValidationTypeError(
            name, value, _with_unit(f"is not a real number (got {_type_name(value)}; "
                                    "allowed: an int or float, not a bool or str)", unit))
    if not math.isfinite(x):
        raise ValidationError(name, value, "must be finite (not NaN or inf)"
                              + (f", in {unit}" if unit else ""))
    return x


def finite(name: str, value: Any, unit: str | None = None) -> float:
    """``value`` as a finite float, or an error naming ``name`` (see :func:`real`).

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        ``int``, ``float``, numpy real scalar or 0-d real array.
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.

    Returns
    -------
    float

    Raises
    ------
    ValidationTypeError
        Not a real number.
    ValidationError
        NaN or infinite.
    """
    return real(name, value, unit)


def check_range(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *,
                unit: str | None = None, lo_open: bool = False, hi_open: bool = False
                ) -> float:
    """The range check of the package: ``value`` as a finite float in its range.

    Parameters
    ----------
    name : str
        Dotted path of the field.
    value : Any
        A real number (:func:`real`).
    lo, hi : float
        Bounds, in the field's unit; infinite bounds are allowed.
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.
    lo_open, hi_open : bool
        Exclude the bound.

    Returns
    -------
    float

    Raises
    ------
    ValidationTypeError, ValidationError
        Naming the field, the value, the allowed range and the unit.
    """
    unit = unit_of(name) if unit is None else unit
    x = real(name, value, unit)
    if (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi):
        return x
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    raise ValidationError(name, value, _with_unit(
        f"is outside the allowed range {left}{_num(lo)}, {_num(hi)}{right}", unit))


def in_range(name: str, value: Any, lo: float, hi: float, unit: str | None = None) -> float:
    """``value`` as a finite float in ``[lo, hi]`` (:func:`check_range`).

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        A real number (:func:`real`).
    lo, hi : float
        Closed bounds, in the field's unit.
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.

    Returns
    -------
    float

    Raises
    ------
    ValidationTypeError
        Not a real number.
    ValidationError
        NaN, infinite or out of range.
    """
    return check_range(name, value, lo, hi, unit=unit)


def _above_zero(name: str, value: Any, unit: str | None, strict: bool) -> float:
    """:func:`positive` (``strict``) or :func:`non_negative`: one check, one message."""
    unit = unit_of(name) if unit is None else unit
    x = real(name, value, unit)
    if x <= 0.0 if strict else x < 0.0:
        sign, rng = ("> 0", "(0, inf)") if strict else (">= 0", "[0, inf)")
        raise ValidationError(name, value, f"must be {sign} (allowed range "
                              + _with_unit(rng, unit) + ")")
    return x


def positive(name: str, value: Any, unit: str | None = None) -> float:
    """``value`` as a finite float > 0 (:func:`check_range` on ``(0, inf)``).

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        A real number (:func:`real`).
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.

    Returns
    -------
    float

    Raises
    ------
    ValidationTypeError
        Not a real number.
    ValidationError
        NaN, infinite or out of range.
    """
    return _above_zero(name, value, unit, strict=True)


def non_negative(name: str, value: Any, unit: str | None = None) -> float:
    """``value`` as a finite float >= 0 (:func:`check_range` on ``[0, inf)``).

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        A real number (:func:`real`).
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.

    Returns
    -------
    float

    Raises
    ------
    ValidationTypeError
        Not a real number.
    ValidationError
        NaN, infinite or out of range.
    """
    return _above_zero(name, value, unit, strict=False)


def integer(name: str, value: Any, lo: int | None = None, hi: int | None = None,
            unit: str | None = None) -> int:
    """``value`` as a Python int in ``[lo, hi]``: an int or numpy integer, not a bool.

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        An ``int`` or numpy integer (``2.0`` and ``True`` are rejected).
    lo, hi : int, optional
        Closed bounds; None: unbounded on that side.
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.

    Returns
    -------
    int

    Raises
    ------
    ValidationTypeError
        Not an integer.
    ValidationError
        Out of range.
    """
    unit = unit_of(name) if unit is None else unit
    if not isinstance(value, numbers.Integral) or _is_bool(value):
        raise ValidationTypeError(name, value, f"is not an integer (got {_type_name(value)})")
    k = int(value)
    if (lo is not None and k < lo) or (hi is not None and k > hi):
        raise ValidationError(name, value, _with_unit(
            f"is outside the allowed range [{lo if lo is not None else '-inf'}, "
            f"{hi if hi is not None else 'inf'}] (an integer)", unit))
    return k


def boolean(name: str, value: Any) -> bool:
    """``value`` as a bool: only ``True`` or ``False`` (or a numpy bool).

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        ``True``, ``False`` or a numpy bool (not ``0``/``1``, not ``"no"``).

    Returns
    -------
    bool

    Raises
    ------
    ValidationTypeError
        Not a bool.
    """
    if not _is_bool(value):
        raise ValidationTypeError(name, value, f"must be True or False (got "
                                  f"{_type_name(value)})")
    return bool(value)


def choice(name: str, value: Any, allowed: Sequence[Any]) -> Any:
    """``value`` if it is one of ``allowed`` (compared with the same type), else an error.

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        The candidate; it matches an option of the same type only (``1`` is not ``True``,
        ``1.0`` is not ``1``).
    allowed : sequence
        The options.

    Returns
    -------
    Any
        The matching option.

    Raises
    ------
    ValidationTypeError
        Not a string where every option is one.
    ValidationError
        Not one of ``allowed``.
    """
    for a in allowed:
        same = isinstance(value, str) if isinstance(a, str) else type(value) is type(a)
        if same and value == a:
            return a
    if allowed and all(isinstance(a, str) for a in allowed) and not isinstance(value, str):
        raise ValidationTypeError(name, value, f"is not one of {tuple(allowed)} (got "
                                  f"{_type_name(value)})")
    raise ValidationError(name, value, f"is not one of {tuple(allowed)}")


def lookup(what: str, name: Any, table: Mapping[Any, Any] | Sequence[Any]) -> Any:
    """``table[name]`` (or ``name``, for a sequence of names), checked by :func:`choice`.

    The one lookup of a name among named things (laws, objectives, ...): an unknown name
    raises :func:`choice`'s error, which names ``what`` and lists the allowed names.

    Parameters
    ----------
    what : str
        What the names are, for the message (``"law"``: ``law = 'x' is not one of
        (...)``).
    name : Any
        The name looked up.
    table : mapping or sequence
        The named things (name -> thing), or just their names, in the order the message
        lists them.

    Returns
    -------
    Any
        ``table[name]`` for a mapping, ``name`` for a sequence.

    Raises
    ------
    ValueError
        ``name`` is not in ``table``.
    """
    key = choice(what, name, tuple(table))
    return table[key] if isinstance(table, Mapping) else key


def text(name: str, value: Any, *, empty: bool = True) -> str:
    """``value`` if it is a ``str`` (non-empty unless ``empty``).

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        The candidate string.
    empty : bool
        Whether an empty (or all-whitespace) string is allowed.

    Returns
    -------
    str

    Raises
    ------
    ValidationTypeError
        Not a ``str``.
    ValidationError
        Empty or blank while ``empty`` is false.
    """
    if not isinstance(value, str):
        raise ValidationTypeError(name, value, f"must be a string (got {_type_name(value)})")
    if not empty and not value.strip():
        raise ValidationError(name, value, "must be a non-empty string")
    return value


def path_like(name: str, value: Any) -> str:
    """``value`` (a ``str`` or ``os.PathLike``) as a non-empty ``str``.

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        A ``str`` or ``os.PathLike``.

    Returns
    -------
    str
        ``os.fspath(value)``.

    Raises
    ------
    ValidationTypeError
        Neither a ``str`` nor path-like (a bytes path is rejected too).
    ValidationError
        The empty path.
    """
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if not isinstance(value, str):
        raise ValidationTypeError(name, value, f"must be a path (str or os.PathLike; got "
                                  f"{_type_name(value)})")
    if not value:
        raise ValidationError(name, value, "must be a non-empty path")
    return value


def _as_sequence(name: str, value: Any, what: str) -> list[Any]:
    if isinstance(value, np.ndarray):
        if value.ndim != 1:
            raise ValidationTypeError(name, value, f"must be a 1-d sequence of {what}, got "
                                      f"an array of shape {value.shape}")
        return list(value)
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence):
        raise ValidationTypeError(name, value, f"must be a sequence of {what} (a list or "
                                  f"tuple), not a {_type_name(value)}")
    return list(value)


def sequence(name: str, value: Any, what: str, length: int | None = None) -> list[Any]:
    """``value``'s items if it is a list, tuple or 1-d array (of ``length`` items if given).

    A string, bytes, a mapping, a set, a scalar and an array that is not 1-d are refused
    (``b"ab"`` is not the sequence ``[97, 98]``); the items are not checked.

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        The candidate sequence.
    what : str
        What the items are, for the message (``"seeds"``).
    length : int, optional
        The number of items required; None: any.

    Returns
    -------
    list
        The items, in order.

    Raises
    ------
    ValidationTypeError
        Not a sequence.
    ValidationError
        Not ``length`` items.
    """
    items = _as_sequence(name, value, what)
    if length is not None and len(items) != length:
        raise ValidationError(name, value, f"must have {length} items ({what}), got "
                              f"{len(items)}")
    return items


def real_sequence(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *,
                  unit: str | None = None, min_len: int = 0, max_len: int | None = None,
                  increasing: bool = False) -> tuple[float, ...]:
    """A list, tuple or 1-d array of real numbers as a tuple of floats, each in range.

    A scalar and a string are rejected (``noise_std = 0.1`` where a sequence belongs).
    Items are named ``name[k]``; ``increasing`` requires strictly increasing values.

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        A list, tuple or 1-d array of real numbers.
    lo, hi : float
        Closed bounds of every item, in the field's unit.
    unit : str, optional
        Unit for the message; default :func:`unit_of` ``(name)``.
    min_len : int
        Fewest items allowed.
    max_len : int, optional
        Most items allowed; None: no limit.
    increasing : bool
        Require strictly increasing items.

    Returns
    -------
    tuple of float

    Raises
    ------
    ValidationTypeError
        Not a sequence (a scalar, a string, a mapping, an array that is not 1-d), or an
        item that is not a real number.
    ValidationError
        Wrong length, an item that is not finite or out of range, or not increasing.
    """
    unit = unit_of(name) if unit is None else unit
    items = _as_sequence(name, value, "real numbers")
    if len(items) < min_len or (max_len is not None and len(items) > max_len):
        size = (f"{min_len}" if max_len == min_len else
                f"{min_len}" + ("+" if max_len is None else f"-{max_len}"))
        raise ValidationError(name, value, f"must have {size} items, got {len(items)}")
    out = tuple(check_range(f"{name}[{k}]", v, lo, hi, unit=unit) for k, v in enumerate(items))
    if increasing and any(b <= a for a, b in zip(out, out[1:], strict=False)):
        raise ValidationError(name, value, "must be strictly increasing")
    return out


def text_sequence(name: str, value: Any, allowed: Sequence[str] | None = None
                  ) -> tuple[str, ...]:
    """A list or tuple of strings (each one of ``allowed`` if given), not a single str.

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        A list, tuple or 1-d array of strings; items are named ``name[k]``.
    allowed : sequence of str, optional
        The options of every item (:func:`choice`); None: any string.

    Returns
    -------
    tuple of str

    Raises
    ------
    ValidationTypeError
        Not a sequence (a single string included), or an item that is not a string.
    ValidationError
        An item not in ``allowed``.
    """
    items = _as_sequence(name, value, "strings")
    out = []
    for k, v in enumerate(items):
        out.append(text(f"{name}[{k}]", v) if allowed is None
                   else choice(f"{name}[{k}]", v, tuple(allowed)))
    return tuple(out)


def mapping(name: str, value: Any, what: str = "key: value") -> dict[Any, Any]:
    """``value`` as a dict if it is a mapping (not a scalar, list or string).

    Parameters
    ----------
    name : str
        Dotted path of the field, for the message.
    value : Any
        The candidate mapping.
    what : str
        What the mapping holds, for the message (``"sensor: std"``).

    Returns
    -------
    dict
        A shallow copy.

    Raises
    ------
    ValidationTypeError
        Not a mapping.
    """
    if not isinstance(value, Mapping):
        raise ValidationTypeError(name, value, f"must be a mapping {{{what}}} (got "
                                  f"{_type_name(value)})")
    return dict(value)


def _range_text(lo: float | None, hi: float | None, lo_open: bool = False,
                hi_open: bool = False, suffix: str = "") -> str:
    """``[lo, hi]`` as the messages write it; empty when neither end bounds anything."""
    lo_inf = lo is None or (isinstance(lo, float) and math.isinf(lo))
    hi_inf = hi is None or (isinstance(hi, float) and math.isinf(hi))
    if lo_inf and hi_inf:
        return ""
    lo_s = "-inf" if lo is None else repr(lo)
    hi_s = "inf" if hi is None else repr(hi)
    return (f"{'(' if lo_open else '['}{lo_s}, {hi_s}{')' if hi_open else ']'}{suffix}")


def _with_allowed_range(exc: ValidationError, allowed: str) -> ValidationError:
    """``exc`` with "; allowed range ..." added when its message does not say the range.

    A field spec's refusal of a wrong type or a NaN names the range the field takes too,
    so that one message says what would have been accepted.
    """
    if not allowed or exc._message is not None or "range" in exc.problem:
        return exc
    return type(exc)(exc.path, exc.value, f"{exc.problem}; allowed range {allowed}")


# ------------------------------------------------------------------------------------
# Field specifications for dataclasses
# ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Real:
    """A real-valued field in a range (``optional``: None is allowed too).

    Attributes
    ----------
    lo, hi : float
        Bounds, in the field's unit; infinite bounds are allowed.
    lo_open, hi_open : bool
        Exclude the bound.
    optional : bool
        Whether None is accepted (and kept).
    unit : str, optional
        Unit for the message; default :func:`unit_of` of the field name.
    """

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    optional: bool = False
    unit: str | None = None

    def check(self, name: str, value: Any) -> float | None:
        """``value`` as a finite float in this range, or None if optional.

        Parameters
        ----------
        name : str
            Dotted path of the field, for the message.
        value : Any
            The field's value.

        Returns
        -------
        float or None

        Raises
        ------
        ValidationTypeError, ValidationError
            As for :func:`check_range`.
        """
        if value is None and self.optional:
            return None
        try:
            return check_range(name, value, self.lo, self.hi, unit=self.unit,
                               lo_open=self.lo_open, hi_open=self.hi_open)
        except ValidationError as exc:
            raise _with_allowed_range(exc, _range_text(
                self.lo, self.hi, self.lo_open, self.hi_open)) from None


@dataclass(frozen=True)
class Int:
    """An integer field in ``[lo, hi]``.

    Attributes
    ----------
    lo, hi : int, optional
        Closed bounds; None: unbounded on that side.
    """

    lo: int | None = None
    hi: int | None = None

    def check(self, name: str, value: Any) -> int:
        """``value`` as an int in ``[lo, hi]`` (:func:`integer`).

        Parameters
        ----------
        name : str
            Dotted path of the field, for the message.
        value : Any
            The field's value.

        Returns
        -------
        int

        Raises
        ------
        ValidationTypeError, ValidationError
            As for :func:`integer`.
        """
        try:
            return integer(name, value, self.lo, self.hi)
        except ValidationError as exc:
            raise _with_allowed_range(exc, _range_text(self.lo, self.hi,
                                                       suffix=" (an integer)")) from None


@dataclass(frozen=True)
class Bool:
    """A bool field (``optional``: None is allowed too).

    Attributes
    ----------
    optional : bool
        Accept None (e.g. "decided at run time").
    """

    optional: bool = False

    def check(self, name: str, value: Any) -> bool | None:
        """``value`` as a bool (:func:`boolean`), or None when optional.

        Parameters
        ----------
        name : str
            Dotted path of the field, for the message.
        value : Any
            The field's value.

        Returns
        -------
        bool or None

        Raises
        ------
        ValidationTypeError
            As for :func:`boolean`.
        """
        if value is None and self.optional:
            return None
        return boolean(name, value)


@dataclass(frozen=True)
class Text:
    """A string field (:func:`text`).

    Attributes
    ----------
    empty : bool
        Accept the empty string.
    """

    empty: bool = True

    def check(self, name: str, value: Any) -> str:
        """``value`` if it is a string.

        Parameters
        ----------
        name : str
            Dotted path of the field, for the message.
        value : Any
            The field's value.

        Returns
        -------
        str

        Raises
        ------
        ValidationTypeError, ValidationError
            As for :func:`text`.
        """
        return text(name, value, empty=self.empty)


@dataclass(frozen=True)
class Reals:
    """A sequence of real numbers in ``[lo, hi]`` (:func:`real_sequence`).

    Attributes
    ----------
    lo, hi : float
        The closed range of each item.
    min_len : int
        The fewest items.
    increasing : bool
        Require strictly increasing items.
    unit : str, optional
        The unit in messages; default from the field name's suffix.
    """

    lo: float = -math.inf
    hi: float = math.inf
    min_len: int = 0
    increasing: bool = False
    unit: str | None = None

    def check(self, name: str, value: Any) -> tuple[float, ...]:
        """The items as a tuple of floats, each checked.

        Parameters
        ----------
        name : str
            Dotted path of the field, for the message.
        value : Any
            The field's value.

        Returns
        -------
        tuple of float

        Raises
        ------
        ValidationTypeError, ValidationError
            As for :func:`real_sequence`.
        """
        try:
            return real_sequence(name, value, self.lo, self.hi, unit=self.unit,
                                 min_len=self.min_len, increasing=self.increasing)
        except ValidationError as exc:
            raise _with_allowed_range(exc, _range_text(self.lo, self.hi)) from None


@dataclass(frozen=True)
class Choice:
    """A field that takes one of ``options``.

    Attributes
    ----------
    options : tuple
        The allowed values.
    """

    options: tuple[Any, ...]

    def check(self, name: str, value: Any) -> Any:
        """The option ``value`` matches (:func:`choice`).

        Parameters
        ----------
        name : str
            Dotted path of the field, for the message.
        value : Any
            The field's value.

        Returns
        -------
        Any

        Raises
        ------
        ValidationTypeError, ValidationError
            As for :func:`choice`.
        """
        return choice(name, value, self.options)


def check_fields(obj: Any, specs: Mapping[str, Any]) -> None:
    """Validate and normalise fields of a (frozen) dataclass in place.

    Parameters
    ----------
    obj : dataclass instance
        Its fields named in ``specs`` are checked as ``<ClassName>.<field>``; accepted
        values are stored normalised (reals as float, integers as int).
    specs : mapping
        Field name -> :class:`Real`, :class:`Int`, :class:`Bool`, :class:`Choice`, or a
        tuple ``(lo, hi)`` / ``(lo, hi, lo_open)`` for a :class:`Real`.
    """
    cls = type(obj).__name__
    for name, spec in specs.items():
        if isinstance(spec, tuple):
            spec = Real(spec[0], spec[1], lo_open=bool(spec[2]) if len(spec) > 2 else False)
        value = spec.check(f"{cls}.{name}", getattr(obj, name))
        object.__setattr__(obj, name, value)


# ------------------------------------------------------------------------------------
# Overrides
# ------------------------------------------------------------------------------------
def replace_fields(obj: Any, changes: Mapping[str, Any]) -> Any:
    """``dataclasses.replace`` of flat fields; unknown names raise ValueError listing them.

    Parameters
    ----------
    obj : dataclass instance
        What is changed (not modified: a new instance is returned).
    changes : mapping
        Field name -> new value (no merging of nested dataclasses:
        :func:`merge_dataclass` does that).

    Returns
    -------
    dataclass instance
        A new instance, validated by its class's ``__post_init__``.

    Raises
    ------
    ValueError
        An unknown field name (the known ones are listed).
    """
    known = {f.name for f in fields(obj)}
    unknown = sorted(str(k) for k in set(changes) - known)
    if unknown:
        raise ValueError(f"unknown {type(obj).__name__} field(s) {unknown}; "
                         f"known: {sorted(known)}")
    return replace(obj, **changes)


def merge_dataclass(obj: Any, changes: Mapping[str, Any], path: str | None = None) -> Any:
    """Recursive ``dataclasses.replace``: nested dataclasses take dicts; unknown keys raise.

    ``merge_dataclass(cfg, {"road": {"road_class": "D"}})`` changes one nested field and
    keeps every other default (a shallow ``dict.update`` would drop them).  An error of a
    nested field is re-raised under its dotted path from the root
    (``EnvConfig.road.speed_m_s = '20' is not a real number ...``).

    Parameters
    ----------
    obj : dataclass instance
        What is changed (not modified: a new instance is returned).
    changes : mapping
        Field name -> new value; a mapping for a nested dataclass field merges into it.
        A class may name the dataclass a mapping merges into for a field that holds
        something else (``EnvConfig.car``, a preset name) with ``_merge_base(name)``.
    path : str, optional
        Dotted path of ``obj`` for messages; default its class name.

    Raises
    ------
    ValidationError, ValidationTypeError
        An unknown key, or a value the (nested) dataclass rejects, named by its path.
    """
    cls = type(obj).__name__
    path = path or cls
    if not isinstance(changes, Mapping):
        raise ValidationTypeError(path, changes, "must be a mapping of field overrides "
                                  f"{{field: value}} (got {_type_name(changes)})")
    names = {f.name for f in fields(obj)}
    updates: dict[str, Any] = {}
    for key, value in changes.items():
        if key not in names:
            raise ValidationError(f"{path}.{key}", value, "is not a field",
                                  message=f"{path} has no field {key!r}; known fields: "
                                          f"{sorted(names)}")
        current = getattr(obj, key)
        if isinstance(value, Mapping) and not is_dataclass(current):
            base = getattr(obj, "_merge_base", None)
            current = base(key) if base is not None else current
        if isinstance(value, Mapping) and is_dataclass(current):
            updates[key] = merge_dataclass(current, value, f"{path}.{key}")
        else:
            updates[key] = value
    try:
        return replace(obj, **updates)
    except ValidationError as exc:
        if path != cls:
            raise exc.rebased(cls, path) from None
        raise
    except (ValueError, TypeError) as exc:
        if path != cls:
            raise type(exc)(f"{path}: {exc}") from None
        raise
