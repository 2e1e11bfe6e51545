"""The one YAML reader of the package: YAML 1.2 scalars, no silent surprises, errors that
name the file and the line.

PyYAML implements YAML 1.1, which reads some plain scalars differently from YAML 1.2 (and
JSON, and every user).  :class:`Yaml12SafeLoader` is PyYAML's ``SafeLoader`` with:

* **YAML 1.2 core-schema floats**: YAML 1.1's float rule needs a decimal point and a
  signed exponent, so ``2e-3``, ``1e5`` and ``1.0e5`` were *strings* there
  (``control_period_s: 2e-3`` in a ``ces-bench`` file used to fail deep inside the
  validation with ``'<=' not supported between 'float' and 'str'``).  One more implicit
  resolver reads them as numbers
  (``[-+]?(\\.[0-9]+|[0-9]+(\\.[0-9]*)?)([eE][-+]?[0-9]+)?``, ``_`` digit separators
  allowed as in YAML 1.1);
* **YAML 1.2 octal** ``0o100`` (64) as an integer;
* **refused**, with the line: the plain scalars whose meaning changed between the two
  versions, so that none is read as the other version's value without a word
  (:data:`YAML11_AMBIGUOUS`):

  - ``yes``/``no``/``on``/``off`` (any case): booleans in YAML 1.1, strings in YAML
    1.2; write ``true``/``false``, or quote them for the text (``y``/``n``, booleans in
    the YAML 1.1 spec, are strings here as in YAML 1.2 and in PyYAML, so a boolean field
    refuses them: ``x``/``y`` stay usable keys);
  - integers with a leading zero (``0100``): octal in YAML 1.1 (64), decimal in YAML
    1.2 (100); write ``100`` or ``0o100``;
  - base-60 numbers (``8:32``: 512 in YAML 1.1, a string in YAML 1.2); quote them, or
    write the number;

* **duplicate keys refused** (PyYAML keeps the last value): a key written twice in one
  mapping (an env id twice in a hyperparameter file, ``gamma`` twice in an entry) names
  both lines.  Keys brought in by a merge (``<<: *base``) may be overridden, as YAML
  intends.

Integers, YAML 1.1 floats, ``true``/``false``, ``null``, ``.inf``/``.nan``, quoted
scalars and explicit tags (``!!float 3e5``, the form rl-zoo3's files use) are read as
before.  Every YAML file of the package is read here: the ``ces-bench`` scenario files
(:mod:`controllers.report.config`) and the ``ces-train`` hyperparameter files and
``--set`` values (:mod:`training.hyperparams`).
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path
from typing import Any

import yaml

__all__ = ["YAML11_AMBIGUOUS", "YAML12_FLOAT", "Yaml12SafeLoader", "YamlError", "YamlRefusal",
           "load_yaml", "parse_yaml"]

#: YAML 1.2 core-schema float without a decimal point or with an unsigned exponent (the
#: forms YAML 1.1 reads as strings); ``_`` separators allowed between digits.  Plain
#: integers never reach it: PyYAML's integer resolver is tried first.
YAML12_FLOAT = re.compile(
    r"""^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?$""")
#: Plain scalars that YAML 1.1 and YAML 1.2 read differently, refused by
#: :class:`Yaml12SafeLoader`: the YAML 1.1 boolean words, integers with a leading zero
#: (YAML 1.1 octal) and base-60 numbers.
YAML11_AMBIGUOUS = re.compile(r"""^(?:
      (?i:yes|no|on|off)
    | [-+]?0[0-9_]+
    | [-+]?[0-9][0-9_]*(?::[0-9_]*)+(?:\.[0-9_]*)?
    )$""", re.X)
_YAML12_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_YAML12_OCTAL = re.compile(r"^[-+]?0o[0-7_]+$")
_AMBIGUOUS_TAG = "tag:ces-env,2024:yaml11-ambiguous"
_BOOL_TAG = "tag:yaml.org,2002:bool"
_INT_TAG = "tag:yaml.org,2002:int"
_MERGE_TAG = "tag:yaml.org,2002:merge"


class _Refused(yaml.YAMLError):
    """A form the loader refuses: ``line`` (1-based) and what to write instead."""

    def __init__(self, node: yaml.Node, problem: str) -> None:
        super().__init__(problem)
        self.line = node.start_mark.line + 1
        self.problem = problem


def _ambiguity(text: str) -> str:
    """Why a :data:`YAML11_AMBIGUOUS` scalar is refused, and what to write instead."""
    body = text.lstrip("+-").replace("_", "")
    if body[:1].isalpha():
        return (f"{text!r} is a boolean in YAML 1.1 and a string in YAML 1.2: write true "
                f"or false, or quote it ('{text}') for the text")
    if ":" in text:
        return (f"{text} is a base-60 number in YAML 1.1 (8:32 is 512 there) and a string "
                f"in YAML 1.2: quote it ('{text}') for the text, or write the number")
    sign = "-" if text.startswith("-") else ""
    digits = body.lstrip("0") or "0"
    if set(body) <= set("01234567"):
        return (f"{text} has a leading zero: octal in YAML 1.1 ({sign}{int(body, 8)}), "
                f"decimal in YAML 1.2 ({sign}{digits}): write {sign}{digits} or "
                f"{sign}0o{digits} explicitly (or quote it for the text)")
    return (f"{text} has a leading zero (a string in YAML 1.1, {sign}{digits} in YAML 1.2): "
            f"write {sign}{digits} explicitly (or quote it for the text)")


class Yaml12SafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2 scalars, refusing what YAML 1.1 reads otherwise
    and duplicate keys (module docstring).  Safe: it constructs only plain Python data.

    Parameters
    ----------
    stream : str or file-like
        The YAML text (as for ``yaml.SafeLoader``).
    """

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._keys_checked: set[int] = set()

    def flatten_mapping(self, node: yaml.MappingNode) -> None:
        """Refuse a key written twice in ``node``, then resolve its merges (``<<``).

        Checked once per node, on the keys as written (before a merge adds its own, which
        the written ones may override).

        Parameters
        ----------
        node : yaml.MappingNode
            The mapping.

        Raises
        ------
        yaml.YAMLError
            A duplicate key (its line and the first one's).
        """
        if id(node) not in self._keys_checked:
            self._keys_checked.add(id(node))
            first: dict[Any, int] = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = ("<<",) if key_node.tag == _MERGE_TAG else \
                    self.construct_object(key_node)
                try:
                    line = first.get(key)
                except TypeError:  # an unhashable key: PyYAML refuses it itself
                    continue
                if line is not None:
                    shown = "<<" if key == ("<<",) else repr(key)
                    raise _Refused(key_node, f"duplicate key {shown} (first at line {line}): "
                                             "YAML would keep only the last value; remove "
                                             "one" + (" (merge several mappings with one "
                                                      "'<<: [*a, *b]')" if shown == "<<"
                                                      else ""))
                first[key] = key_node.start_mark.line + 1
        super().flatten_mapping(node)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        """An integer: YAML 1.2 octal ``0o17`` read; a leading zero (``!!int 017``) and
        base 60 refused (:data:`YAML11_AMBIGUOUS`), the rest as PyYAML reads it.

        Parameters
        ----------
        node : yaml.ScalarNode
            The scalar.

        Returns
        -------
        int
        """
        text = self.construct_scalar(node)
        if _YAML12_OCTAL.match(text):
            body = text.replace("_", "")
            return (-1 if body.startswith("-") else 1) * int(body.lstrip("+-")[2:], 8)
        if YAML11_AMBIGUOUS.match(text):
            raise _Refused(node, _ambiguity(text))
        return super().construct_yaml_int(node)

    def construct_ambiguous(self, node: yaml.ScalarNode) -> Any:
        """Refuse a plain scalar of :data:`YAML11_AMBIGUOUS` (the message says what to
        write instead).

        Parameters
        ----------
        node : yaml.ScalarNode
            The scalar.

        Raises
        ------
        yaml.YAMLError
            Always.
        """
        raise _Refused(node, _ambiguity(self.construct_scalar(node)))


def _install_resolvers(cls: type[yaml.SafeLoader]) -> None:
    """YAML 1.2 implicit resolvers on ``cls``: the YAML 1.1 booleans replaced by
    ``true``/``false``, YAML 1.2 floats and octal added, :data:`YAML11_AMBIGUOUS` first."""
    cls.yaml_implicit_resolvers = {
        ch: [(tag, rx) for tag, rx in rules if tag != _BOOL_TAG]
        for ch, rules in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    cls.add_implicit_resolver(_BOOL_TAG, _YAML12_BOOL, list("tTfF"))
    cls.add_implicit_resolver("tag:yaml.org,2002:float", YAML12_FLOAT,
                              list("-+0123456789."))
    cls.add_implicit_resolver(_INT_TAG, _YAML12_OCTAL, list("-+0"))
    for ch in "yYnNoO-+0123456789":
        cls.yaml_implicit_resolvers.setdefault(ch, []).insert(
            0, (_AMBIGUOUS_TAG, YAML11_AMBIGUOUS))
    cls.add_constructor(_INT_TAG, cls.construct_yaml_int)
    cls.add_constructor(_AMBIGUOUS_TAG, cls.construct_ambiguous)


_install_resolvers(Yaml12SafeLoader)


class YamlError(ValueError):
    """A YAML file or text that cannot be read or parsed; the message names the source
    (the file) and, where the parser knows it, the line and column."""


class YamlRefusal(YamlError):
    """Valid YAML that :class:`Yaml12SafeLoader` refuses: a duplicate key, or a scalar that
    YAML 1.1 and 1.2 read differently (:data:`YAML11_AMBIGUOUS`).

    Parameters
    ----------
    message : str
        The whole message (``<source>: line <n>: <problem>``).
    line : int, optional
        The line (1-based).
    problem : str, optional
        What is refused and what to write instead (the message without its source and
        line).

    Attributes
    ----------
    line : int or None
    problem : str
    """

    def __init__(self, message: str, line: int | None = None,
                 problem: str | None = None) -> None:
        super().__init__(message)
        self.line = line
        self.problem = message if problem is None else problem


def parse_yaml(text: str, source: str = "<string>") -> Any:
    """Parse YAML text with :class:`Yaml12SafeLoader`.

    Parameters
    ----------
    text : str
        The YAML document.
    source : str
        Where the text came from (a file name), the prefix of error messages.

    Returns
    -------
    Any
        The document: mappings, lists, strings, numbers, booleans or None.

    Raises
    ------
    YamlError
        Not valid YAML, or (:class:`YamlRefusal`) a duplicate key or a scalar that YAML
        1.1 and 1.2 read differently (``yes``, ``0100``, ``8:32``:
        :data:`YAML11_AMBIGUOUS`); the message
        starts with ``source`` and gives the line (``<source>: line 3: duplicate key
        'gamma' (first at line 2) ...``, or the parser's position).
    """
    stream = io.StringIO(text)
    stream.name = source  # the parser's messages then say 'in "<source>", line ...'
    try:
        return yaml.load(stream, Loader=Yaml12SafeLoader)  # noqa: S506 - a SafeLoader
    except _Refused as exc:
        raise YamlRefusal(f"{source}: line {exc.line}: {exc.problem}", exc.line,
                          exc.problem) from None
    except yaml.YAMLError as exc:
        raise YamlError(f"{source}: not valid YAML: {exc}") from None


def load_yaml(path: str | os.PathLike) -> Any:
    """Read and parse a YAML file with :class:`Yaml12SafeLoader`.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    Any
        The document (see :func:`parse_yaml`).

    Raises
    ------
    YamlError
        The file cannot be read (missing, a directory, not UTF-8), is not valid YAML, or
        has a duplicate key or an ambiguous scalar (:class:`YamlRefusal`); the message
        names the file (and the line).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise YamlError(f"cannot read {p}: {exc}") from None
    return parse_yaml(text, source=str(p))
