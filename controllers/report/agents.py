"""Trained agents in the ``ces-bench`` report: loading a bundle or a bare model, and the
controller that plays it.

May import :mod:`controllers` and :mod:`controllers.report.config`; stable-baselines3 and
torch are imported only when an agent is loaded.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

from controllers.agent import AgentBundle, is_bundle, load_bundle
from controllers.agent import AgentController as BundleController
from controllers.base import PolicyController
from controllers.report.config import AGENT_ALGOS, AgentSpec
from controllers.report.config_fields import ConfigError


def _sb3_algo_from_zip(path: str) -> str | None:
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        mod = data.get("policy_class", {}).get("__module__", "")
    except Exception:  # noqa: BLE001 - fall back to trying the algorithms
        return None
    for algo in AGENT_ALGOS:
        if f".{algo.lower()}." in f".{mod}.":
            return algo
    return None


def load_agent(spec: AgentSpec):
    """Load an agent bundle or a saved stable-baselines3 model (imports torch).

    Parameters
    ----------
    spec : AgentSpec
        ``path`` a bundle directory (``ces-train``, :mod:`controllers.agent`): the
        model with its normalisation statistics and control period; or a bare ``.zip``,
        which runs with raw observations at the scenario's period (a warning says so).

    Returns
    -------
    model : controllers.agent.AgentBundle or stable_baselines3 model
    algo : str

    Raises
    ------
    ConfigError
        The file is missing, stable-baselines3 is not installed, or no algorithm loads it.
    """
    p = Path(spec.path)
    if p.is_dir():
        if not is_bundle(p):
            raise ConfigError(f"agent {spec.name!r}: {spec.path} is a directory but not an "
                              "agent bundle (no agent.json)")
        try:
            bundle = load_bundle(p)
        except (ValueError, ImportError) as exc:
            raise ConfigError(f"agent {spec.name!r}: {exc}") from None
        return bundle, bundle.algo
    if not p.is_file():
        raise ConfigError(f"agent {spec.name!r}: no file {spec.path!r}")
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise ConfigError("an agent needs stable-baselines3: pip install 'ces-env[rl]'"
                          ) from None
    algos = [spec.algo] if spec.algo else []
    guess = _sb3_algo_from_zip(spec.path)
    algos += [a for a in ([guess] if guess else []) + list(AGENT_ALGOS) if a not in algos]
    errors = []
    for algo in algos:
        try:
            return getattr(sb3, algo).load(spec.path, device="cpu"), algo
        except Exception as exc:  # noqa: BLE001 - try the next algorithm
            errors.append(f"{algo}: {type(exc).__name__}: {exc}")
            if spec.algo:
                break
    raise ConfigError(f"agent {spec.name!r}: {spec.path} does not load as "
                      f"{'/'.join(algos)}: " + "; ".join(errors))


def make_agent_controller(spec: AgentSpec, model: Any = None, algo: str | None = None):
    """A :class:`controllers.PolicyController` for a trained agent.

    A bundle (:class:`controllers.agent.AgentBundle`) is played by
    :class:`controllers.agent.AgentController`: its saved normalisation, its control
    period (held inside the scenario's), and a ``mode`` (what it observes) in each row.
    A bare model: the agent's action space decides how its actions are read
    (:func:`controllers.base.infer_action_mode`): Box(-1, 1) is the environment's
    ``normalised`` mode (mapped linearly onto the current range by the environment's own
    mapping), Box(i_min, i_max) amperes; anything else is refused; it sees raw
    observations and decides every scenario period, which a warning states.  The
    controller pickles as its path (worker processes reload it).

    Parameters
    ----------
    spec : AgentSpec
    model : object, optional
        An already loaded model (anything with ``predict`` and ``action_space``); default
        :func:`load_agent`.
    algo : str, optional
        Recorded in the report.

    Raises
    ------
    ConfigError
        The model's action space is not a CES current command.
    """
    class AgentController(PolicyController):
        """A trained agent (see :func:`make_agent_controller`)."""

        def __init__(self, spec: AgentSpec, model: Any, algo: str | None) -> None:
            super().__init__(model, name=spec.name)
            self.spec, self.algo = spec, algo

        def __reduce__(self):
            return (make_agent_controller, (self.spec, None, self.algo))

    if model is None:
        model, algo = load_agent(spec)

    try:
        if isinstance(model, AgentBundle):
            return BundleController(model, name=spec.name)
        ctrl = AgentController(spec, model, algo)
    except ValueError as exc:
        raise ConfigError(f"agent {spec.name!r}: {exc}") from None
    if Path(spec.path).suffix == ".zip" and Path(spec.path).is_file():
        ctrl.warning = (f"{spec.path} is a bare model, not a ces-train bundle: no "
                        "observation-normalisation statistics and no training control "
                        "period are known, so it sees raw observations and decides every "
                        "scenario period; if it was trained with VecNormalize or at another "
                        "period its figures are wrong (save agents as bundles: ces-train)")
        warnings.warn(ctrl.warning, stacklevel=2)
    return ctrl
