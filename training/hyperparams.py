"""Hyperparameter files of ``ces-train``: rl-zoo3's format, validated.

One YAML file per algorithm (``training/hyperparams/sac.yml``, ``td3.yml``, ``ppo.yml``,
and sb3-contrib's ``tqc.yml`` and ``ppo_lstm.yml``, rl-zoo3's name of RecurrentPPO), keyed
by environment id, each entry the keys rl-zoo3 reads::

    ces_env/SemiActiveQuarterCar-Comfort-v1:
      n_timesteps: !!float 3e5
      policy: MlpPolicy
      normalize: "{'norm_obs': True, 'norm_reward': True}"
      policy_kwargs: "dict(net_arch=[64, 64])"
      learning_rate: !!float 3e-4
      ...

so the same files work with ``python -m rl_zoo3.train --algo sac --env
ces_env/SemiActiveQuarterCar-Comfort-v1 --gym-packages ces_env --conf-file
training/hyperparams/sac.yml``.  Keys: :data:`ZOO_KEYS` (``n_timesteps``, ``policy``,
``n_envs``, ``normalize``, ``policy_kwargs``, ``env_kwargs``, ``frame_stack``,
``env_wrapper``, ``noise_type``, ``noise_std``) and the algorithm's constructor
arguments (e.g. SAC's ``learning_rate``, ``buffer_size``, ``gamma``); ``learning_rate``
and ``clip_range`` take rl-zoo3's ``lin_<value>`` linear schedules; ``env_wrapper`` takes
the observation wrappers of :data:`controllers.observers.OBSERVATION_WRAPPERS` (e.g.
``controllers.observers.EstimatorObservation``: the Kalman filter's velocity estimates
appended) and :class:`training.envs.RoadRandomization` (with its kwargs: a road class and
speed drawn per training episode), alone or as rl-zoo3's list::

    env_wrapper:
      - training.envs.RoadRandomization: {classes: [B, C, D], speeds_m_s: [10, 30]}
      - controllers.observers.EstimatorObservation

An unknown key is an error that lists the allowed ones; rl-zoo3 keys that
``ces-train`` does not implement (other wrappers, callbacks) are refused by name.
``--set key=value`` overrides one key (YAML value; dotted keys reach into
``env_kwargs``, ``normalize`` and ``policy_kwargs``).

``policy_kwargs`` strings are read by a small safe evaluator (``dict(...)``, lists,
numbers, strings and ``nn.<Module>`` names), not by ``eval``.

Every numeric and boolean value is checked against its allowed range before any training
starts (:data:`ARG_SPECS`, :data:`NORMALIZE_SPECS`, :data:`POLICY_KWARGS_SPECS`): the
message names the key and the range, and first what gave the value: the ``--set`` item
(``--set gamma=1.5: gamma = 1.5 is outside the allowed range [0.0, 1.0] (overriding
sac.yml [ces_env/...-v1])``) or else the file and the env id (``sac.yml
[ces_env/...-v1]: gamma = 1.5 ...``).

Why it is over 700 lines: one reader of rl-zoo3-format hyperparameter files; about 490
lines are code and the rest the documentation of every key, range and override rule.
"""

from __future__ import annotations

import ast
import copy
import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ces_env.common.validation import Bool, Int, Real, ValidationError
from ces_env.common.yaml_io import YamlError, YamlRefusal, load_yaml, parse_yaml
from controllers.observers import OBSERVATION_WRAPPERS
from training.envs import ROAD_RANDOMIZATION, road_randomization_spec
from training.protocol import MAX_ENVS

#: ``--algo`` name (rl-zoo3's) -> class name (stable-baselines3, or sb3-contrib's TQC and
#: RecurrentPPO, which rl-zoo3 calls ``ppo_lstm``).
ALGOS: dict[str, str] = {"sac": "SAC", "td3": "TD3", "ppo": "PPO", "tqc": "TQC",
                         "ppo_lstm": "RecurrentPPO"}
#: Algorithms of sb3-contrib (imported only when used: ``pip install sb3-contrib``).
CONTRIB_ALGOS = ("tqc", "ppo_lstm")
#: On-policy algorithms (no action noise, no replay buffer).
ON_POLICY_ALGOS = ("ppo", "ppo_lstm")
#: The ``policy`` each algorithm takes (the observation is a vector).
POLICIES: dict[str, str] = {a: "MlpLstmPolicy" if a == "ppo_lstm" else "MlpPolicy"
                            for a in ALGOS}
#: Directory of the shipped hyperparameter files.
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: rl-zoo3 keys that ``ces-train`` implements (beside the algorithm's arguments).
ZOO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs", "env_kwargs",
            "frame_stack", "env_wrapper", "noise_type", "noise_std")
#: rl-zoo3 keys that ``ces-train`` refuses (rl-zoo3 evaluates them as Python).
ZOO_ONLY_KEYS = ("vec_env_wrapper", "callback", "monitor_kwargs",
                 "replay_buffer_class", "replay_buffer_kwargs", "rollout_buffer_class",
                 "rollout_buffer_kwargs")
#: Algorithm arguments ``ces-train`` sets itself.
_OWN_ARGS = ("self", "policy", "env", "verbose", "seed", "device", "tensorboard_log",
             "_init_setup_model", "action_noise", "replay_buffer_class",
             "replay_buffer_kwargs", "rollout_buffer_class", "rollout_buffer_kwargs")
#: Keys of ``normalize`` (stable-baselines3 ``VecNormalize`` arguments).
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")
_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
_POSITIVE = Real(0.0, lo_open=True, hi_open=True)
_NON_NEGATIVE = Real(0.0, hi_open=True)
_UNIT = Real(0.0, 1.0)
_FLAG = Bool()
#: The allowed values of the algorithms' numeric and boolean arguments (the others are
#: left to the algorithm, which is built before any training step): a
#: :class:`~ces_env.common.validation.Real`, :class:`~ces_env.common.validation.Int` or
#: :class:`~ces_env.common.validation.Bool` spec, or a name of a special form checked by
#: :func:`_check_arg`.  Integers may be written as integral floats (``!!float 1e6``); their
#: upper bounds keep a typo from allocating the machine's memory or training for ever.
ARG_SPECS: dict[str, Any] = {
    "learning_rate": "schedule>0", "gamma": _UNIT, "gae_lambda": _UNIT,
    "clip_range": "schedule>0", "clip_range_vf": "optional schedule>0",
    "ent_coef": "ent_coef", "vf_coef": _NON_NEGATIVE, "max_grad_norm": _POSITIVE,
    "target_kl": Real(0.0, lo_open=True, hi_open=True, optional=True),
    "n_epochs": Int(1, 10**4), "batch_size": Int(1, 10**7), "n_steps": Int(1, 10**7),
    "buffer_size": Int(1, 10**8), "learning_starts": Int(0, 10**10),
    "tau": Real(0.0, 1.0, lo_open=True), "train_freq": "train_freq",
    "gradient_steps": "gradient_steps", "target_update_interval": Int(1, 10**10),
    "target_entropy": "target_entropy", "policy_delay": Int(1, 10**6),
    "target_policy_noise": _NON_NEGATIVE, "target_noise_clip": _NON_NEGATIVE,
    "top_quantiles_to_drop_per_net": Int(0, 10**4), "sde_sample_freq": Int(-1, 10**10),
    "stats_window_size": Int(1, 10**7), "use_sde": _FLAG, "use_sde_at_warmup": _FLAG,
    "optimize_memory_usage": _FLAG, "normalize_advantage": _FLAG,
}
#: The allowed values of ``normalize``'s keys (``VecNormalize`` arguments).
NORMALIZE_SPECS: dict[str, Any] = {"norm_obs": _FLAG, "norm_reward": _FLAG,
                                   "clip_obs": _POSITIVE, "clip_reward": _POSITIVE,
                                   "gamma": _UNIT, "epsilon": _POSITIVE}
#: The allowed values of numeric ``policy_kwargs`` (``net_arch`` is checked apart: a list
#: of layer sizes >= 1, or a mapping of such lists per network).
POLICY_KWARGS_SPECS: dict[str, Any] = {
    "log_std_init": Real(), "n_critics": Int(1, 100), "n_quantiles": Int(1, 10**4),
    "lstm_hidden_size": Int(1, 2**16), "n_lstm_layers": Int(1, 100), "ortho_init": _FLAG,
    "share_features_extractor": _FLAG, "enable_critic_lstm": _FLAG,
    "shared_lstm": _FLAG, "squash_output": _FLAG, "full_std": _FLAG, "use_expln": _FLAG,
}


class HyperparamError(ValueError):
    """A bad hyperparameter file or override: the message names the key.

    Parameters
    ----------
    message : str
        The message.
    key : str, optional
        The dotted key of the bad value (``gamma``, ``normalize.clip_obs``,
        ``policy_kwargs.net_arch``), when one is to blame; :func:`load_hyperparams` names
        the ``--set`` item that gave it.

    Attributes
    ----------
    key : str or None
    """

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key

    def __reduce__(self):  # picklable across worker processes
        return (type(self), (str(self), self.key))


@dataclass(frozen=True)
class Hyperparams:
    """One algorithm's hyperparameters for one environment, validated.

    Attributes
    ----------
    algo : str
        Key of :data:`ALGOS`.
    env_id : str
        The environment id the entry is keyed by.
    source : str
        The file (and overrides) it came from.
    raw : dict
        The entry as in the file with the overrides applied (what a bundle records).
    n_timesteps : int
        Training steps (all environments together).
    n_envs : int
        Environments stepped together (``DummyVecEnv``).
    normalize : dict or None
        ``VecNormalize`` arguments; None: no normalisation.
    frame_stack : int
        Observations stacked (1: none).
    env_kwargs : dict
        Environment overrides (merged recursively into the id's configuration).
    algo_kwargs : dict
        The algorithm's constructor arguments, still plain values (schedules as
        strings, ``policy_kwargs`` parsed with ``nn.`` names as :class:`NNName`).
    noise : tuple or None
        ``(noise_type, noise_std)`` of off-policy action noise.
    env_wrapper : str or None
        An observation wrapper of :data:`controllers.observers.OBSERVATION_WRAPPERS`.
    road_randomization : dict or None
        :class:`training.envs.RoadRandomization`'s options when the entry's
        ``env_wrapper`` has it (:func:`training.envs.road_randomization_spec`: ``classes``,
        ``speeds_m_s``); None: every training episode on the id's own road.
    policy : str
        ``MlpPolicy`` (``MlpLstmPolicy`` for ``ppo_lstm``).
    """

    algo: str
    env_id: str
    source: str
    raw: dict[str, Any]
    n_timesteps: int
    n_envs: int
    normalize: dict[str, Any] | None
    frame_stack: int
    env_kwargs: dict[str, Any]
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    noise: tuple[str, float] | None = None
    env_wrapper: str | None = None
    road_randomization: dict[str, Any] | None = None
    policy: str = "MlpPolicy"


@dataclass(frozen=True)
class NNName:
    """A ``torch.nn`` attribute named in ``policy_kwargs`` (e.g. ``nn.ReLU``).

    Attributes
    ----------
    name : str
        The attribute's name in ``torch.nn`` (``"ReLU"``).
    """

    name: str

    def resolve(self) -> Any:
        """The ``torch.nn`` attribute (imports torch).

        Returns
        -------
        Any
            ``getattr(torch.nn, name)``, e.g. the class ``torch.nn.ReLU``.

        Raises
        ------
        HyperparamError
            ``torch.nn`` has no such attribute.
        """
        import torch.nn as nn

        try:
            return getattr(nn, self.name)
        except AttributeError:
            raise HyperparamError(f"policy_kwargs: torch.nn has no {self.name!r}") from None


def _check_algo(algo: str) -> None:
    """The one check of an algorithm name: HyperparamError unless a key of ALGOS."""
    if algo not in ALGOS:
        raise HyperparamError(f"algo = {algo!r} is not one of {sorted(ALGOS)}")


def algorithm_class(algo: str):
    """The class of ``algo`` (imports stable-baselines3 and torch; sb3-contrib for
    :data:`CONTRIB_ALGOS`).

    Parameters
    ----------
    algo : str
        Key of :data:`ALGOS`.

    Returns
    -------
    type
        The algorithm class, e.g. ``stable_baselines3.SAC``.

    Raises
    ------
    HyperparamError
        An unknown algorithm.
    ImportError
        sb3-contrib is not installed (the message says how to install it).
    """
    _check_algo(algo)
    if algo in CONTRIB_ALGOS:
        try:
            import sb3_contrib
        except ImportError:
            raise ImportError(f"--algo {algo} ({ALGOS[algo]}) needs sb3-contrib: pip install "
                              "sb3-contrib (or pip install -e \".[rl]\")") from None
        return getattr(sb3_contrib, ALGOS[algo])
    import stable_baselines3 as sb3

    return getattr(sb3, ALGOS[algo])


def allowed_keys(algo: str) -> list[str]:
    """Every key an entry for ``algo`` may have, sorted.

    Parameters
    ----------
    algo : str
        Key of :data:`ALGOS` (imports its class, :func:`algorithm_class`).

    Returns
    -------
    list of str
        :data:`ZOO_KEYS` and the algorithm's constructor arguments that ``ces-train``
        does not set itself.
    """
    params = inspect.signature(algorithm_class(algo).__init__).parameters
    return sorted(set(ZOO_KEYS) | {p for p in params if p not in _OWN_ARGS})


def default_hyperparams_path(algo: str) -> Path:
    """The shipped file of ``algo``.

    Parameters
    ----------
    algo : str
        Key of :data:`ALGOS`.

    Returns
    -------
    Path
        ``training/hyperparams/<algo>.yml``.

    Raises
    ------
    HyperparamError
        An unknown algorithm.
    """
    _check_algo(algo)
    return HYPERPARAMS_DIR / f"{algo}.yml"


def parse_policy_kwargs(value: Any, where: str = "policy_kwargs") -> dict[str, Any]:
    """``policy_kwargs`` as a dict: a mapping, or rl-zoo3's string ``"dict(...)"``.

    The string is parsed, not evaluated: ``dict(...)`` / ``{...}``, lists, tuples,
    numbers, strings, booleans and ``nn.<Name>`` (kept as :class:`NNName`).

    Parameters
    ----------
    value : mapping or str
        The entry's ``policy_kwargs``.
    where : str
        The key named in error messages.

    Returns
    -------
    dict
        The keyword arguments (a mapping is copied shallowly).

    Raises
    ------
    HyperparamError
        Neither a mapping nor a string, a string that does not parse, uses anything else
        or is not a dict.
    """
    if isinstance(value, Mapping):
        return dict(value)
    if not isinstance(value, str):
        raise HyperparamError(f"{where} = {value!r}: must be a mapping or a string "
                              "'dict(...)'")
    try:
        tree = ast.parse(value, mode="eval").body
    except SyntaxError as exc:
        raise HyperparamError(f"{where} = {value!r}: not valid ({exc.msg})") from None

    def conv(node):
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.List):
            return [conv(e) for e in node.elts]
        if isinstance(node, ast.Tuple):
            return tuple(conv(e) for e in node.elts)
        if isinstance(node, ast.Dict):
            return {conv(k): conv(v) for k, v in zip(node.keys, node.values, strict=True)}
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id == "dict" and not node.args:
            return {k.arg: conv(k.value) for k in node.keywords}
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -conv(node.operand)
        if isinstance(node, ast.Attribute):
            parts = []
            n = node
            while isinstance(n, ast.Attribute):
                parts.append(n.attr)
                n = n.value
            if isinstance(n, ast.Name):
                parts.append(n.id)
            dotted = ".".join(reversed(parts))
            for prefix in ("nn.", "th.nn.", "torch.nn."):
                if dotted.startswith(prefix) and dotted.count(".") == prefix.count("."):
                    return NNName(dotted[len(prefix):])
        raise HyperparamError(
            f"{where} = {value!r}: {ast.unparse(node)!r} is not allowed (use dict(...), "
            "lists, numbers, strings and nn.<Module>)")

    out = conv(tree)
    if not isinstance(out, dict):
        raise HyperparamError(f"{where} = {value!r}: must be a dict")
    return out


def parse_normalize(value: Any, where: str = "normalize") -> dict[str, Any] | None:
    """rl-zoo3's ``normalize``: a bool, a mapping or a string of one -> VecNormalize kwargs.

    Parameters
    ----------
    value : bool, mapping or str
        The entry's ``normalize`` (a string is a Python literal or ``dict(...)``).
    where : str
        The key named in error messages.

    Returns
    -------
    dict or None
        ``VecNormalize`` arguments (``{}`` for true); None for false.

    Raises
    ------
    HyperparamError
        Another type, or a key not in :data:`NORMALIZE_KEYS`.
    """
    if isinstance(value, bool):
        return {} if value else None
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            try:
                value = parse_policy_kwargs(value, where)
            except HyperparamError:
                raise HyperparamError(
                    f"{where} = {value!r}: must be true, false or a mapping of "
                    f"{list(NORMALIZE_KEYS)}") from None
    if not isinstance(value, Mapping):
        raise HyperparamError(f"{where} = {value!r}: must be true, false or a mapping of "
                              f"{list(NORMALIZE_KEYS)}")
    bad = sorted(set(value) - set(NORMALIZE_KEYS))
    if bad:
        raise HyperparamError(f"{where}: unknown key(s) {bad}; allowed: {list(NORMALIZE_KEYS)}")
    return dict(value)


def _int(where: str, value: Any, lo: int, hi: int) -> int:
    """``value`` as an int in ``[lo, hi]`` (an integral float taken as one), or a
    HyperparamError naming ``where`` and the allowed range."""
    return _check_spec(where, Int(lo, hi), value)


def _integral(value: Any) -> Any:
    """An integral float (``1e6`` read from YAML) as an int; anything else unchanged."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _check_spec(name: str, spec: Any, value: Any) -> Any:
    """``spec.check`` of a Real / Int / Bool spec, integral floats taken as integers; a
    HyperparamError naming ``name`` (the key) when refused."""
    if isinstance(spec, Int):
        value = _integral(value)
    try:
        return spec.check(name, value)
    except ValidationError as exc:
        raise HyperparamError(str(exc), key=name) from None


def _check_arg(name: str, form: Any, value: Any) -> Any:
    """One algorithm argument against its :data:`ARG_SPECS` entry (see there).

    Parameters
    ----------
    name : str
        The key.
    form : spec or str
        Its :data:`ARG_SPECS` entry.
    value : Any
        The value (schedules still as ``lin_<value>`` strings).

    Returns
    -------
    Any
        The value, integers as ``int`` and reals as ``float`` (strings unchanged).

    Raises
    ------
    HyperparamError
        A value of the wrong type or out of range, naming the key and the allowed range.
    """
    if not isinstance(form, str):
        return _check_spec(name, form, value)
    if form.startswith("optional ") and value is None:
        return None
    form = form.removeprefix("optional ")
    if form == "schedule>0":
        if isinstance(value, str):
            sched, _, rest = value.partition("_")
            try:
                start = float(rest)
            except ValueError:
                sched = ""
            if sched != "lin":
                raise HyperparamError(f"{name} = {value!r}: a schedule must be 'lin_<value>'",
                                      key=name)
            _check_spec(f"{name} (the schedule's start)", _POSITIVE, start)
            return value
        return _check_spec(name, _POSITIVE, value)
    if form == "ent_coef":
        if isinstance(value, str):
            rest = value[4:] if value.startswith("auto") else "?"
            if rest == "":
                return value
            try:
                start = float(rest[1:]) if rest[0] == "_" else math.nan
            except ValueError:
                start = math.nan
            if math.isnan(start):
                raise HyperparamError(f"{name} = {value!r}: must be a number >= 0, 'auto' or "
                                      "'auto_<initial value>'", key=name)
            _check_spec(f"{name} (the initial value of {value!r})", _POSITIVE, start)
            return value
        return _check_spec(name, _NON_NEGATIVE, value)
    if form == "target_entropy":
        return value if value == "auto" else _check_spec(name, Real(), value)
    if form == "gradient_steps":
        value = _integral(value)
        if value == -1 and not isinstance(value, bool):
            return -1  # as many gradient steps as environment steps
        try:
            return _check_spec(name, Int(1, 10**4), value)
        except HyperparamError as exc:
            raise HyperparamError(f"{exc} (or -1: as many as the environment steps)",
                                  key=name) from None
    if form == "train_freq":
        if isinstance(value, list | tuple):
            if len(value) != 2 or value[1] not in ("step", "episode"):
                raise HyperparamError(f"{name} = {value!r}: must be an integer >= 1 or "
                                      "[n, 'step' | 'episode']", key=name)
            return (_check_spec(f"{name}[0]", Int(1, 10**10), value[0]), value[1])
        return _check_spec(name, Int(1, 10**10), value)
    raise AssertionError(form)  # pragma: no cover - every form is listed above


def _check_net_arch(value: Any, where: str = "policy_kwargs.net_arch") -> Any:
    """``net_arch``: a list of layer sizes (ints in [1, 65536]; ``[]``: no hidden layer) or
    a mapping of such lists (``pi``, ``vf``, ``qf``)."""
    if isinstance(value, Mapping):
        return {k: _check_net_arch(v, f"{where}.{k}") for k, v in value.items()}
    if not isinstance(value, list | tuple):
        raise HyperparamError(f"{where} = {value!r}: must be a list of layer sizes (e.g. "
                              "[64, 64]) or a mapping of such lists (pi, vf, qf)", key=where)
    return [_check_spec(f"{where}[{k}]", Int(1, 2**16), n) for k, n in enumerate(value)]


def _check_algo_kwargs(algo: str, kwargs: dict[str, Any], n_envs: int) -> dict[str, Any]:
    """The algorithm's arguments checked against :data:`ARG_SPECS` and
    :data:`POLICY_KWARGS_SPECS`, and PPO's batch against its rollout."""
    out = dict(kwargs)
    for key, value in kwargs.items():
        if key == "ent_coef" and algo in ON_POLICY_ALGOS:
            out[key] = _check_spec(key, _NON_NEGATIVE, value)  # no 'auto' on-policy
        elif key in ARG_SPECS:
            out[key] = _check_arg(key, ARG_SPECS[key], value)
    pk = out.get("policy_kwargs")
    if pk is not None:
        pk = dict(pk)
        for key, spec in POLICY_KWARGS_SPECS.items():
            if key in pk:
                pk[key] = _check_spec(f"policy_kwargs.{key}", spec, pk[key])
        if "net_arch" in pk and pk["net_arch"] is not None:
            pk["net_arch"] = _check_net_arch(pk["net_arch"])
        out["policy_kwargs"] = pk
    if algo in ON_POLICY_ALGOS:
        cls_defaults = {"n_steps": 128 if algo == "ppo_lstm" else 2048,
                        "batch_size": 128 if algo == "ppo_lstm" else 64}
        n_steps = out.get("n_steps", cls_defaults["n_steps"])
        batch = out.get("batch_size", cls_defaults["batch_size"])
        rollout = n_steps * n_envs
        lo = 2 if out.get("normalize_advantage", True) else 1
        if rollout < lo:
            raise HyperparamError(
                f"n_steps = {n_steps}: the rollout, n_steps x n_envs = {n_steps} x {n_envs}, "
                f"must hold at least 2 steps (advantages are normalised)", key="n_steps")
        if not lo <= batch <= rollout:
            why = (" (advantages are normalised per minibatch)" if lo == 2 else "")
            raise HyperparamError(
                f"batch_size = {batch} is outside the allowed range [{lo}, {rollout}]: at "
                f"most the rollout, n_steps x n_envs = {n_steps} x {n_envs}, and at least "
                f"{lo}{why}", key="batch_size")
    return out


def parse_value(text: str) -> Any:
    """A ``--set`` value: YAML, with ``1e-4``-style floats (YAML 1.1 reads them as text).

    Parameters
    ----------
    text : str
        The text after ``=``.

    Returns
    -------
    Any
        The YAML value; a string that reads as a float becomes one; text that is not
        valid YAML is returned unchanged.

    Raises
    ------
    HyperparamError
        A value that YAML 1.1 and 1.2 read differently (``yes``, ``0100``, ``8:32``:
        :data:`ces_env.common.yaml_io.YAML11_AMBIGUOUS`), or a mapping with a key twice.
    """
    try:
        v = parse_yaml(text, source="--set")
    except YamlRefusal as exc:
        raise HyperparamError(f"--set value {text!r}: {exc.problem}") from None
    except YamlError:
        return text
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return v
    return v


def apply_overrides(entry: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """``entry`` with ``key=value`` overrides applied (dotted keys reach into mappings).

    Parameters
    ----------
    entry : mapping
        A hyperparameter entry (copied).
    overrides : sequence of str
        ``key=value`` items (``--set``; values by :func:`parse_value`).

    Raises
    ------
    HyperparamError
        An override without ``=``, or a dotted key into something that is not a mapping.
    """
    out = copy.deepcopy(dict(entry))
    for item in overrides:
        if "=" not in item:
            raise HyperparamError(f"--set {item!r}: must be key=value")
        key, text = item.split("=", 1)
        path = key.strip().split(".")
        try:
            value = parse_value(text)
        except HyperparamError as exc:  # an ambiguous YAML value: name the whole item
            raise HyperparamError(str(exc).replace(f"--set value {text!r}", f"--set {item!r}",
                                                   1)) from None
        node = out
        for k, part in enumerate(path[:-1]):
            cur = node.get(part)
            if cur is None:
                cur = {}
            elif isinstance(cur, str) and k == 0 and part == "normalize":
                cur = parse_normalize(cur) or {}
            elif isinstance(cur, str) and k == 0 and part == "policy_kwargs":
                cur = parse_policy_kwargs(cur)
            elif isinstance(cur, bool) and part == "normalize":
                cur = {} if cur else {"norm_obs": False, "norm_reward": False}
            if not isinstance(cur, dict):
                raise HyperparamError(f"--set {item!r}: {'.'.join(path[:k + 1])} is "
                                      f"{cur!r}, not a mapping")
            node[part] = cur
            node = cur
        node[path[-1]] = value
    return out


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None,
                     overrides: Sequence[str] = (),
                     road_randomization: Mapping[str, Any] | None = None) -> Hyperparams:
    """Read, override and validate the entry of ``env_id`` for ``algo``.

    Parameters
    ----------
    algo : str
        Key of :data:`ALGOS`.
    env_id : str
        The environment id (the file's key).
    path : str or Path, optional
        The YAML file; default the shipped one (:func:`default_hyperparams_path`).
    overrides : sequence of str
        ``key=value`` items (``--set``).
    road_randomization : mapping, optional
        Train on a road class and speed drawn per episode
        (:func:`with_road_randomization`; ``--road-randomization``), after the overrides.

    Raises
    ------
    HyperparamError
        A missing file or entry, an unknown key (the message lists the allowed ones), or
        a bad value (naming the key).
    """
    path = Path(path) if path is not None else default_hyperparams_path(algo)
    if not path.is_file():
        raise HyperparamError(f"no hyperparameter file {path}")
    try:
        data = load_yaml(path)  # YAML 1.2 floats: ``learning_rate: 3e-4`` is a number
    except YamlError as exc:
        raise HyperparamError(str(exc)) from None
    if not isinstance(data, Mapping) or env_id not in data:
        keys = sorted(data) if isinstance(data, Mapping) else []
        raise HyperparamError(f"{path}: no entry for env id {env_id!r}; the file has {keys}")
    source = str(path) + (f" with --set {' '.join(overrides)}" if overrides else "")
    try:
        entry = apply_overrides(data[env_id] or {}, overrides)
        if road_randomization is not None:
            entry = with_road_randomization(entry, road_randomization)
            source += " with --road-randomization"
        return validate(algo, env_id, entry, source)
    except HyperparamError as exc:
        where = f"{path} [{env_id}]"
        item = _override_of(exc.key, overrides)
        if item is not None:  # the --set item is to blame, not the file it overrode
            raise HyperparamError(f"--set {item}: {exc} (overriding {where})",
                                  key=exc.key) from None
        raise HyperparamError(f"{where}: {exc}", key=exc.key) from None


def _override_of(key: str | None, overrides: Sequence[str]) -> str | None:
    """The last ``--set`` item that set ``key`` (a dotted key; an item setting a mapping
    above it or a key inside it counts), or None."""
    if not key:
        return None
    key = key.split("[", 1)[0].split(" ", 1)[0]
    for item in reversed(overrides):
        k = item.split("=", 1)[0].strip()
        if k == key or key.startswith(k + ".") or k.startswith(key + "."):
            return item
    return None


def parse_env_wrappers(value: Any) -> tuple[str | None, dict[str, Any] | None]:
    """rl-zoo3's ``env_wrapper`` -> (observation wrapper, road randomisation options).

    ``value``: None, a wrapper name, or a list of names and one-key mappings ``{name:
    kwargs}`` (rl-zoo3's format).  The names ces-train supports: the observation wrappers
    of :data:`controllers.observers.OBSERVATION_WRAPPERS` (no kwargs) and
    :data:`training.envs.ROAD_RANDOMIZATION` (kwargs ``classes``, ``speeds_m_s``), each
    at most once.  ces-train always applies the road randomisation innermost (rl-zoo3
    applies the list in order; both orders give the same episodes).

    Parameters
    ----------
    value : None, str or list
        The entry's ``env_wrapper``.

    Returns
    -------
    wrapper : str or None
        The observation wrapper's name.
    road_randomization : dict or None
        The road randomisation options (:func:`training.envs.road_randomization_spec`).

    Raises
    ------
    HyperparamError
        Another wrapper, a malformed entry, kwargs for a wrapper that takes none, a
        repeated wrapper, or bad road randomisation options (naming the field).
    """
    supported = [*OBSERVATION_WRAPPERS, ROAD_RANDOMIZATION]
    if value is None:
        return None, None
    items = value if isinstance(value, list) else [value]
    obs_wrapper: str | None = None
    road: dict[str, Any] | None = None
    seen: set[str] = set()
    for item in items:
        kwargs: Any = {}
        if isinstance(item, Mapping):
            if len(item) != 1:
                raise HyperparamError(f"env_wrapper entry {dict(item)!r}: must be one "
                                      "'name: {kwargs}' mapping (check the indentation)")
            item, kwargs = next(iter(item.items()))
            kwargs = {} if kwargs is None else kwargs
            if not isinstance(kwargs, Mapping):
                raise HyperparamError(f"env_wrapper {item!r}: its kwargs {kwargs!r} must be "
                                      "a mapping")
        if not isinstance(item, str) or item not in supported:
            raise HyperparamError(f"env_wrapper = {item!r}: ces-train supports {supported}")
        if item in seen:
            raise HyperparamError(f"env_wrapper: {item!r} is listed twice")
        seen.add(item)
        if item == ROAD_RANDOMIZATION:
            try:
                road = road_randomization_spec(kwargs)
            except ValueError as exc:
                raise HyperparamError(f"env_wrapper {item}: {exc}") from None
        else:
            if kwargs:
                raise HyperparamError(f"env_wrapper {item!r} takes no kwargs (got "
                                      f"{dict(kwargs)!r})")
            if obs_wrapper is not None:
                raise HyperparamError(f"env_wrapper: one observation wrapper at most (got "
                                      f"{obs_wrapper!r} and {item!r})")
            obs_wrapper = item
    return obs_wrapper, road


def with_road_randomization(entry: Mapping[str, Any], spec: Mapping[str, Any] | None
                            ) -> dict[str, Any]:
    """``entry`` whose ``env_wrapper`` list starts with :class:`RoadRandomization` of
    ``spec`` (replacing one already there; the other wrappers kept in order).

    What ``ces-train train --road-randomization`` does; the result is rl-zoo3's format.

    Parameters
    ----------
    entry : mapping
        A hyperparameter entry (copied).
    spec : mapping or None
        Road randomisation options (:func:`training.envs.road_randomization_spec`; None:
        its defaults).

    Returns
    -------
    dict
        The entry with the new ``env_wrapper`` list.

    Raises
    ------
    HyperparamError
        Bad options (naming the field).
    """
    out = copy.deepcopy(dict(entry))
    try:
        spec = road_randomization_spec(spec)
    except ValueError as exc:
        raise HyperparamError(str(exc)) from None
    cur = out.get("env_wrapper")
    items = [] if cur is None else list(cur) if isinstance(cur, list) else [cur]
    items = [w for w in items if not (w == ROAD_RANDOMIZATION or (
        isinstance(w, Mapping) and ROAD_RANDOMIZATION in w))]
    out["env_wrapper"] = [{ROAD_RANDOMIZATION: spec}, *items]
    return out


def validate(algo: str, env_id: str, entry: Mapping[str, Any], source: str = "<dict>"
             ) -> Hyperparams:
    """Validate one entry (see :func:`load_hyperparams`).

    Parameters
    ----------
    algo : str
        Key of :data:`ALGOS`.
    env_id : str
        The environment id the entry is for.
    entry : mapping
        The entry, overrides applied.
    source : str
        Where it came from (recorded in :attr:`Hyperparams.source`).

    Returns
    -------
    Hyperparams
        The validated hyperparameters.

    Raises
    ------
    HyperparamError
        An unknown or unsupported key (the message lists the allowed ones), a missing
        ``n_timesteps``, or a bad value (naming the key and the allowed range;
        ``n_envs`` in [1, :data:`training.protocol.MAX_ENVS`], ``frame_stack`` in [1,
        1000], the algorithm's arguments as :data:`ARG_SPECS` says, ``normalize`` as
        :data:`NORMALIZE_SPECS`, ``policy_kwargs`` as :data:`POLICY_KWARGS_SPECS` and
        ``net_arch`` layer sizes >= 1; ``noise_std`` >= 0 and only with a
        ``noise_type``; for PPO and RecurrentPPO ``batch_size`` at most the rollout,
        ``n_steps * n_envs``).
    """
    _check_algo(algo)
    entry = dict(entry)
    allowed = allowed_keys(algo)
    for key in entry:
        if key in ZOO_ONLY_KEYS:
            raise HyperparamError(f"key {key!r} is an rl-zoo3 key that ces-train does not "
                                  f"support; allowed: {', '.join(allowed)}")
        if key not in allowed:
            raise HyperparamError(f"unknown key {key!r} for {ALGOS[algo]}; allowed: "
                                  f"{', '.join(allowed)}")
    if "n_timesteps" not in entry:
        raise HyperparamError("missing key 'n_timesteps'")
    n_timesteps = _int("n_timesteps", entry["n_timesteps"], 1, 10**10)
    policy = entry.get("policy", POLICIES[algo])
    if policy != POLICIES[algo]:
        raise HyperparamError(f"policy = {policy!r}: {ALGOS[algo]} takes {POLICIES[algo]!r} "
                              "here (the observation is a vector)")
    n_envs = _int("n_envs", entry.get("n_envs", 1), 1, MAX_ENVS)
    fs = entry.get("frame_stack")
    try:
        frame_stack = 1 if fs is None else _int("frame_stack", fs, 1, 1000)
    except HyperparamError as exc:
        raise HyperparamError(f"{exc}; 1: no stacking", key="frame_stack") from None
    normalize = parse_normalize(entry.get("normalize", False))
    if normalize is not None:
        for key, spec in NORMALIZE_SPECS.items():
            if key in normalize:
                normalize[key] = _check_spec(f"normalize.{key}", spec, normalize[key])
    env_kwargs = entry.get("env_kwargs", {}) or {}
    if not isinstance(env_kwargs, Mapping):
        raise HyperparamError(f"env_kwargs = {env_kwargs!r}: must be a mapping of "
                              "EnvConfig fields")
    noise = None
    if entry.get("noise_type") is not None:
        if algo in ON_POLICY_ALGOS:
            raise HyperparamError(f"noise_type: {ALGOS[algo]} takes no action noise "
                                  "(off-policy only)")
        nt = str(entry["noise_type"]).strip()
        if nt not in NOISE_TYPES:
            raise HyperparamError(f"noise_type = {nt!r} is not one of {NOISE_TYPES}")
        std = _check_spec("noise_std", _NON_NEGATIVE, entry.get("noise_std", 0.1))
        noise = (nt, std)
    elif entry.get("noise_std") is not None:
        raise HyperparamError(f"noise_std = {entry['noise_std']!r} without noise_type has no "
                              f"effect: set noise_type ({' or '.join(NOISE_TYPES)})",
                              key="noise_std")
    wrapper, road = parse_env_wrappers(entry.get("env_wrapper"))
    kwargs = {k: v for k, v in entry.items() if k not in ZOO_KEYS}
    if "policy_kwargs" in entry:
        kwargs["policy_kwargs"] = parse_policy_kwargs(entry["policy_kwargs"])
    kwargs = _check_algo_kwargs(algo, kwargs, n_envs)
    return Hyperparams(algo, env_id, source, entry, n_timesteps, n_envs, normalize,
                       frame_stack, dict(env_kwargs), kwargs, noise, wrapper, road, policy)


def model_kwargs(hp: Hyperparams, n_actions: int = 1) -> dict[str, Any]:
    """The algorithm's constructor arguments: schedules, action noise and ``nn`` classes
    built (imports torch).

    Parameters
    ----------
    hp : Hyperparams
        Validated hyperparameters.
    n_actions : int
        Action dimension (of the action noise).

    Returns
    -------
    dict
        ``hp.algo_kwargs`` (copied) with ``lin_<value>`` schedules as SB3
        ``LinearSchedule``, :class:`NNName` resolved and ``action_noise`` when
        ``hp.noise`` is set.
    """
    kw = copy.deepcopy(hp.algo_kwargs)
    for key in _SCHEDULE_KEYS:
        v = kw.get(key)
        if isinstance(v, str):
            from stable_baselines3.common.utils import LinearSchedule

            kw[key] = LinearSchedule(float(v.partition("_")[2]), 0.0, 1.0)

    def resolve(x):
        if isinstance(x, NNName):
            return x.resolve()
        if isinstance(x, dict):
            return {k: resolve(v) for k, v in x.items()}
        if isinstance(x, list):
            return [resolve(v) for v in x]
        return x

    if "policy_kwargs" in kw:
        kw["policy_kwargs"] = resolve(kw["policy_kwargs"])
    if hp.noise is not None:
        import numpy as np
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        cls = NormalActionNoise if hp.noise[0] == "normal" else OrnsteinUhlenbeckActionNoise
        kw["action_noise"] = cls(np.zeros(n_actions), hp.noise[1] * np.ones(n_actions))
    return kw
