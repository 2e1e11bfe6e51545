"""The one YAML reader of the package: YAML 1.2 floats, errors that name the file.

PyYAML implements YAML 1.1, whose float rule needs a decimal point and a signed exponent:
``2e-3``, ``1e5`` and ``1.0e5`` are read as *strings* there, so ``control_period_s: 2e-3``
in a ``ces-bench`` configuration used to fail deep inside the validation with
``'<=' not supported between 'float' and 'str'``.  YAML 1.2 (and JSON, and every user)
reads them as numbers.  :class:`Yaml12SafeLoader` is PyYAML's ``SafeLoader`` with one
more implicit resolver for the YAML 1.2 core-schema floats
(``[-+]?(\\.[0-9]+|[0-9]+(\\.[0-9]*)?)([eE][-+]?[0-9]+)?``, ``_`` digit separators
allowed as in YAML 1.1); integers, YAML 1.1 floats, ``.inf``/``.nan``, booleans and
explicit tags (``!!float 3e5``, the form rl-zoo3's files use) are read as before.

Every YAML file of the package is read here: the ``ces-bench`` scenario files
(:mod:`controllers.report.config`) and the ``ces-train`` hyperparameter files
(:mod:`training.hyperparams`).
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path
from typing import Any

import yaml

__all__ = ["YAML12_FLOAT", "Yaml12SafeLoader", "YamlError", "load_yaml", "parse_yaml"]

#: YAML 1.2 core-schema float without a decimal point or with an unsigned exponent (the
#: forms YAML 1.1 reads as strings); ``_`` separators allowed between digits.  Plain
#: integers never reach it: PyYAML's integer resolver is tried first.
YAML12_FLOAT = re.compile(
    r"""^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?$""")


class Yaml12SafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also resolves YAML 1.2 floats such as ``2e-3`` (module
    docstring).  Safe: it constructs only plain Python data."""


Yaml12SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", YAML12_FLOAT, list("-+0123456789."))


class YamlError(ValueError):
    """A YAML file or text that cannot be read or parsed; the message names the source
    (the file) and, where the parser knows it, the line and column."""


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
        Not valid YAML; the message starts with ``source`` and gives the parser's
        position.
    """
    stream = io.StringIO(text)
    stream.name = source  # the parser's messages then say 'in "<source>", line ...'
    try:
        return yaml.load(stream, Loader=Yaml12SafeLoader)  # noqa: S506 - a SafeLoader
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
        The file cannot be read (missing, a directory, not UTF-8) or is not valid YAML;
        the message names the file.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise YamlError(f"cannot read {p}: {exc}") from None
    return parse_yaml(text, source=str(p))
