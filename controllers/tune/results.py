"""What a tuning run produces: :class:`TuneResult` and the tuned-gains file.

The shipped tuned gains live in ``controllers/data/tuned_gains.json``
(:data:`DEFAULT_GAINS_PATH`, package data), read by :func:`load_tuned_gains`; a gains
file is written by :func:`save_tuned_gains` (atomically).  The command line writes
``results/tune/tuned_gains.json`` by default; it rewrites the shipped file only when
told to, ``--out controllers/data/tuned_gains.json --overwrite``.
:func:`tuned_default_laws` is :func:`controllers.default_laws` with the shipped gains.
Imports the search space (to check a file's laws, keywords and values) and the registry.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ces_env import __version__
from ces_env.common.validation import ValidationError
from controllers.base import Controller
from controllers.registry import DEFAULT_LAWS, make_default_laws
from controllers.tune.space import LAWS, law_spec

#: The shipped gains file, which :func:`load_tuned_gains` reads by default.
DEFAULT_GAINS_PATH = Path(__file__).resolve().parent.parent / "data" / "tuned_gains.json"
_FORMAT = "ces_env tuned gains v1"


@dataclass
class TuneResult:
    """What :func:`tune` returns (and :meth:`save` writes).

    Attributes
    ----------
    law : str
        Name in :data:`LAWS`.
    objective : str
        One of :data:`OBJECTIVES`.
    gains : dict
        Best gains, as constructor keywords of the law class (units in their names).
    fidelity, check_fidelity : str
        Where it searched, where it re-evaluated (None: no check).
    values : dict
        Objective of the best gains by fidelity (``{"map": ..., "dynamic": ...}``):
        [m/s^2] for ``comfort``, dimensionless otherwise.
    default_gains : dict
        The law's derived defaults (what it uses with no gains given).
    default_values : dict
        Objective of the derived defaults by fidelity.
    baseline : dict
        By fidelity: the best constant current of the objective (``current_a``), its
        objective value (``value``) and the :class:`Baseline` fields (``references``).
    metrics : dict
        By fidelity, means over seeds of ``awk_rms_m_s2``, ``tyre_load_rms_ratio``,
        ``travel_m`` for ``"tuned"`` and ``"default"`` gains.
    n_evaluations : int
        Distinct gain sets evaluated in the search (each over every seed).
    history : list of (dict, float)
        The search: gains (constructor keywords) and objective value, in order.
    variables : list of dict
        The search box (:class:`Variable` fields).
    at_bounds : list of str
        Search variables whose best value lies on a bound of the box: the optimum may lie
        outside it (or the law cannot beat the bound's limit, e.g. skyhook tending to the
        softest current), worth a look before the gains become defaults.
    config : dict
        Scenario, seeds, mode, search and objective options: everything :func:`tune` got.
    command : str or None
        The command line that redoes this (None where the scenario has no CLI form).
    version : str
        ``ces_env.__version__``.
    wall_s : float
        Wall time [s].
    """

    law: str
    objective: str
    gains: dict[str, float]
    fidelity: str
    check_fidelity: str | None
    values: dict[str, float]
    default_gains: dict[str, float]
    default_values: dict[str, float]
    baseline: dict[str, dict[str, Any]]
    metrics: dict[str, dict[str, dict[str, float] | None]]
    n_evaluations: int
    history: list[tuple[dict[str, float], float]]
    variables: list[dict[str, Any]]
    at_bounds: list[str]
    config: dict[str, Any]
    command: str | None
    version: str
    wall_s: float = 0.0

    @property
    def value(self) -> float:
        """Objective of the best gains on the search fidelity."""
        return self.values[self.fidelity]

    @property
    def check_value(self) -> float | None:
        """Objective of the best gains on the check fidelity (None: no check)."""
        return None if self.check_fidelity is None else self.values[self.check_fidelity]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (history as lists)."""
        d = dataclasses.asdict(self)
        d["history"] = [[dict(g), float(v)] for g, v in self.history]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TuneResult:
        """Inverse of :meth:`to_dict`; unknown or missing fields raise.

        Parameters
        ----------
        d : mapping
            The fields, as :meth:`to_dict` gives them.

        Returns
        -------
        TuneResult

        Raises
        ------
        ValueError
            An unknown field.
        TypeError
            A missing field.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"TuneResult has no field(s) {unknown}")
        kw = dict(d)
        kw["history"] = [(dict(g), float(v)) for g, v in d.get("history", [])]
        return cls(**kw)

    def save(self, path: str | os.PathLike) -> Path:
        """Write JSON atomically (a temp file in the same folder, then ``os.replace``).

        Parameters
        ----------
        path : str or os.PathLike
            The file; its folder is created if needed.

        Returns
        -------
        Path
            ``path``.
        """
        return _write_json_atomic(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> TuneResult:
        """Read a file written by :meth:`save`.

        Parameters
        ----------
        path : str or os.PathLike
            The JSON file.

        Returns
        -------
        TuneResult
        """
        return cls.from_dict(json.loads(Path(path).read_text()))


def _write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(obj, fh, indent=1, allow_nan=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; the file is package data
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def package_version() -> str:
    """``ces_env.__version__``, recorded in the results and the gains file."""
    return str(__version__)


def save_tuned_gains(results: Sequence[TuneResult], path: str | os.PathLike, *,
                     command: str | None = None) -> Path:
    """Write the gains file that :func:`load_tuned_gains` reads (atomically).

    Layout: ``{"format", "version", "command", "created_utc", "gains": {law: gains},
    "results": {law: TuneResult fields}}``.

    Parameters
    ----------
    results : sequence of TuneResult
        One per law (a later result of the same law wins).
    path : str or os.PathLike
        The file; its folder is created if needed.
    command : str, optional
        The command line that produced the results (recorded).

    Returns
    -------
    Path
        ``path``.
    """
    return _write_json_atomic(path, tuned_gains_document(results, command=command))


def tuned_gains_document(results: Sequence[TuneResult], *, command: str | None = None
                         ) -> dict[str, Any]:
    """The content of the gains file :func:`save_tuned_gains` writes.

    Parameters
    ----------
    results : sequence of TuneResult
        One per law (a later result of the same law wins).
    command : str, optional
        The command line that produced the results (recorded).

    Returns
    -------
    dict
        ``{"format", "version", "command", "created_utc", "gains", "results"}``.
    """
    return {"format": _FORMAT, "version": package_version(), "command": command,
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "gains": {r.law: dict(r.gains) for r in results},
            "results": {r.law: r.to_dict() for r in results}}


def load_tuned_gains(path: str | os.PathLike | None = None) -> dict[str, dict[str, float]]:
    """The tuned gains, ``{law: {constructor keyword: value}}``.

    Parameters
    ----------
    path : path, optional
        A file written by :func:`save_tuned_gains` (``python -m controllers.tune``).
        Default :data:`DEFAULT_GAINS_PATH`; when that file does not exist, ``{}``.

    Raises
    ------
    FileNotFoundError
        A given ``path`` does not exist.
    ValueError
        Not JSON or not a gains file, a law or keyword that :data:`LAWS` does not know,
        or a gain that is not a real number in its range (NaN, negative, a string, ...;
        :data:`controllers.tune.space.GAIN_RANGES`): the message starts with the file
        and names the law, the gain and the allowed range
        (``<file>: skyhook.c_sky_n_s_per_m = -1.0 is outside the allowed range ...``).
    """
    p = DEFAULT_GAINS_PATH if path is None else Path(path)
    if path is None and not p.exists():
        return {}
    try:
        doc = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p}: not a tuned-gains file (not JSON: {exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise ValueError(f"{p} is not a tuned-gains file (format {_FORMAT!r})")
    gains = doc.get("gains")
    if not isinstance(gains, dict):
        raise ValueError(f"{p}: 'gains' must be a mapping law -> {{gain: value}}, got "
                         f"{type(gains).__name__}")
    out = {}
    for law, g in gains.items():
        try:
            if not isinstance(g, dict):
                raise ValueError(f"gains of law {law!r} must be a mapping gain -> value, "
                                 f"got {type(g).__name__}")
            out[law] = law_spec(law).check_gains(g)
        except ValidationError as exc:
            raise type(exc)(f"{p}: {exc}") from None
        except ValueError as exc:
            raise ValueError(f"{p}: {exc}") from None
    return out


def tuned_default_laws(mode: str = "oracle", path: str | os.PathLike | None = None,
                       ) -> list[Controller]:
    """:func:`controllers.default_laws` with the tuned gains overriding derived defaults.

    Each law of ``default_laws(mode)`` (:data:`controllers.registry.DEFAULT_LAWS`) whose
    name has gains in the gains file (:func:`load_tuned_gains`) is rebuilt with those
    gains; the others (passive ends, on-off skyhook and groundhook, and every law when
    there is no file) are unchanged.
    The names stay the default ones, so tables compare like with like.

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        As :func:`controllers.default_laws`.
    path : path, optional
        The gains file; default :data:`DEFAULT_GAINS_PATH`.
    """
    tuned = load_tuned_gains(path)
    out = []
    for name, ctrl in zip(DEFAULT_LAWS, make_default_laws(mode), strict=True):
        gains = tuned.get(name)
        out.append(ctrl if gains is None else LAWS[name].make(mode, name=ctrl.name, **gains))
    return out
