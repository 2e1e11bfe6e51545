"""Trained agents as controllers: the agent bundle and :func:`load_agent`.

A trained agent is a directory (written by ``ces-train train``, :mod:`training.bundle`):

==========================  ==============================================================
file                        what
==========================  ==============================================================
``agent.json``              the manifest: algorithm, env id and kwargs, control period,
                            action mode, observation names and sensors, observation
                            wrapper, frame stack, training configuration, seeds,
                            package versions, results
``model.zip``               the stable-baselines3 model (the one chosen on validation roads)
``vecnormalize.pkl``        its observation (and reward) normalisation statistics
``learning_curve.csv``      validation return per second etc. against training steps
``final/``                  the model and statistics at the last training step
``checkpoints/``            resumable checkpoints (not needed to play the agent)
==========================  ==============================================================

:func:`load_agent` returns an :class:`AgentController` that plays the agent the way it
was trained whatever the scenario: observations wrapped (the Kalman estimates of
:mod:`controllers.observers`, on the training env's filter design, updated at the
agent's decisions), normalised with the saved statistics (frozen) and stacked as in
training, actions mapped through the environment's action
mapping in the agent's action mode, and the action held for the agent's control period
when the scenario's period is shorter (it must divide it).  A recurrent agent
(sb3-contrib's RecurrentPPO) gets its LSTM state back at every decision and
``episode_start`` at the first decision of each episode (the state is dropped at every
reset), as in training and in the training-time evaluation.  The scenario must give the
observation the agent was trained on (same sensor names in the same order); otherwise
:meth:`AgentController.bind` refuses, naming both.

Reading the manifest needs neither torch nor stable-baselines3; loading the model does
(the ``rl`` extra), and they are imported only then.

A damaged or foreign file is refused with a ``ValueError`` that names it and says what is
wrong: a manifest that is not JSON, not UTF-8 or not of this shape (:func:`read_manifest`
checks every field the loader reads), a ``model.zip`` that is not a complete zip or that
stable-baselines3 cannot load, or whose observation or action space is not the
manifest's, a ``vecnormalize.pkl`` that is truncated, not a pickle, not a
``VecNormalize`` or of another observation size (:func:`load_bundle`).
:func:`zip_problem` and :func:`pickle_problem` are the cheap integrity checks that
:mod:`training.run` also uses on checkpoints.

Why it is over 700 lines: the bundle's one reader (manifest, model, statistics, each
checked) and the controller that plays it; about 340 lines are code and the rest the
numpydoc docstrings of what each file must hold and how the agent is played.
"""

from __future__ import annotations

import json
import math
import pickle
import warnings
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ces_env.common.validation import (
    ValidationError,
    boolean,
    choice,
    integer,
    mapping,
    positive,
    real_sequence,
    text,
    text_sequence,
)
from ces_env.env.config import PRODUCTION_SENSORS
from ces_env.env.full_car_batch import OBSERVATION_NAMES as FULL_CAR_OBSERVATION_NAMES
from controllers.base import PolicyController, infer_action_mode
from controllers.observers import WRAPPER_CLASSES, wrapper_class

#: ``format`` of a bundle's manifest, and its version.
BUNDLE_FORMAT = "ces-agent bundle"
BUNDLE_VERSION = 1
MANIFEST_FILE = "agent.json"
MODEL_FILE = "model.zip"
VECNORMALIZE_FILE = "vecnormalize.pkl"
CURVE_FILE = "learning_curve.csv"
FINAL_DIR = "final"
#: Algorithm name -> (module, class) that loads it.
AGENT_CLASSES: dict[str, tuple[str, str]] = {
    "SAC": ("stable_baselines3", "SAC"), "TD3": ("stable_baselines3", "TD3"),
    "PPO": ("stable_baselines3", "PPO"), "A2C": ("stable_baselines3", "A2C"),
    "DDPG": ("stable_baselines3", "DDPG"), "TQC": ("sb3_contrib", "TQC"),
    "RecurrentPPO": ("sb3_contrib", "RecurrentPPO"),
}
#: Algorithms whose policy carries a state (an LSTM) from decision to decision.
RECURRENT_ALGOS = ("RecurrentPPO",)


def is_bundle(path: str | Path) -> bool:
    """True when ``path`` is a directory with an agent manifest.

    Parameters
    ----------
    path : str or Path
        A directory (or any path; a non-directory gives False).

    Returns
    -------
    bool
    """
    return (Path(path) / MANIFEST_FILE).is_file()


def read_json_file(path: str | Path, what: str) -> dict[str, Any]:
    """A JSON object from ``path``, or a ValueError that names the file and the problem.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file should be, for the message (``"an agent bundle manifest"``).

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        The file cannot be read, is not UTF-8, not JSON (truncated, garbage) or not a
        JSON object.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{p}: cannot read {what}: {exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{p}: not {what} (not UTF-8 text: a damaged or foreign file)"
                         ) from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not {what} (not valid JSON: {exc}; truncated or damaged?)"
                         ) from None
    if not isinstance(data, dict):
        raise ValueError(f"{p}: not {what} (a JSON {type(data).__name__}, not an object)")
    return data


def _check_manifest(m: dict[str, Any], p: Path) -> None:
    """Every field of a manifest that the loader and the controller read, checked."""
    try:
        integer("format_version", m.get("format_version", 0), 0)
        text("name", m.get("name"), empty=False)
        choice("algo", m.get("algo"), tuple(sorted(AGENT_CLASSES)))
        mapping("model", m.get("model", {}))
        env = mapping("env", m.get("env"))
        text("env.id", env.get("id"), empty=False)
        mapping("env.kwargs", env.get("kwargs"))
        positive("env.control_period_s", env.get("control_period_s"))
        text("env.action_mode", env.get("action_mode"), empty=False)
        mapping("env.sensors", env.get("sensors"))
        if env.get("road_randomization") is not None:
            mapping("env.road_randomization", env["road_randomization"])
        obs = mapping("observation", m.get("observation"))
        text_sequence("observation.names", obs.get("names"))
        text_sequence("observation.env_names", obs.get("env_names"))
        if "policy_inputs" in obs:
            text_sequence("observation.policy_inputs", obs["policy_inputs"])
        real_sequence("observation.preview_distances_m", obs.get("preview_distances_m", ()))
        integer("observation.frame_stack", obs.get("frame_stack", 1), 1)
        boolean("observation.normalised", obs.get("normalised", False))
        if obs.get("wrapper") is not None:
            choice("observation.wrapper", obs["wrapper"], tuple(WRAPPER_CLASSES))
    except ValidationError as exc:
        raise ValueError(f"{p}: {exc} (not the manifest ces-train train writes: a damaged "
                         "or foreign file)") from None


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The manifest of a bundle (no torch needed), checked.

    Parameters
    ----------
    path : str or Path
        The bundle directory (holding ``agent.json``).

    Returns
    -------
    dict
        The parsed ``agent.json``.

    Raises
    ------
    ValueError
        Not a bundle; a manifest that cannot be read, is not JSON (truncated, garbage),
        of another format or a newer version, or lacks a field the loader reads or has
        one of the wrong type (the message names the file and the field).
    """
    p = Path(path) / MANIFEST_FILE
    if not p.is_file():
        raise ValueError(f"{path}: not an agent bundle (no {MANIFEST_FILE}); a bundle is "
                         "the directory ces-train train writes")
    m = read_json_file(p, "an agent bundle manifest")
    if m.get("format") != BUNDLE_FORMAT:
        raise ValueError(f"{p}: format {m.get('format')!r} is not {BUNDLE_FORMAT!r}")
    _check_manifest(m, p)
    if int(m.get("format_version", 0)) > BUNDLE_VERSION:
        raise ValueError(f"{p}: format version {m['format_version']} is newer than this "
                         f"package reads ({BUNDLE_VERSION}); upgrade ces-env")
    return m


def zip_problem(path: str | Path) -> str | None:
    """What is wrong with a zip file (a stable-baselines3 model), or None when it is whole.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str or None
        ``"missing"``, ``"not a complete zip file (truncated or damaged)"``, ``"damaged
        (bad CRC in 'policy.pth')"``, ``"not a stable-baselines3 model (no 'data'
        member)"``; None: every member reads back with its checksum.
    """
    p = Path(path)
    if not p.is_file():
        return "missing"
    try:
        with zipfile.ZipFile(p) as z:
            bad = z.testzip()
            names = z.namelist()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError):
        return "not a complete zip file (truncated or damaged)"
    if bad is not None:
        return f"damaged (bad CRC in {bad!r})"
    if "data" not in names:
        return "not a stable-baselines3 model (no 'data' member)"
    return None


def pickle_problem(path: str | Path) -> str | None:
    """What is wrong with a pickle file, cheaply (it is not loaded), or None.

    A pickle ends with its STOP opcode (``.``); a truncated file does not.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str or None
        ``"missing"``, ``"empty"``, ``"not a pickle"`` or ``"truncated"``; None: it looks
        whole.
    """
    p = Path(path)
    if not p.is_file():
        return "missing"
    size = p.stat().st_size
    if size == 0:
        return "empty"
    with open(p, "rb") as fh:
        head = fh.read(2)
        fh.seek(-1, 2)
        last = fh.read(1)
    if head[:1] != b"\x80":  # the PROTO opcode every pickle of protocol 2+ starts with
        return "not a pickle"
    return None if last == b"." else "truncated"


def load_model_file(algo_class: Any, path: str | Path, *, env: Any = None, device: str = "cpu",
                    tensorboard_log: str | None = None) -> Any:
    """``algo_class.load(path, ...)``, or a ValueError that names the file and the problem.

    Parameters
    ----------
    algo_class : type
        A stable-baselines3 / sb3-contrib algorithm class.
    path : str or Path
        The ``model.zip``.
    env : VecEnv, optional
        The environment to attach (a resume); its spaces must be the model's.
    device : str
        The torch device.
    tensorboard_log : str, optional
        The TensorBoard directory of the resumed run.

    Returns
    -------
    stable_baselines3.common.base_class.BaseAlgorithm

    Raises
    ------
    ValueError
        A truncated, damaged or foreign file, or one of another algorithm (or another
        environment, with ``env``).
    """
    kwargs: dict[str, Any] = {"device": device}
    if env is not None:
        kwargs.update(env=env, tensorboard_log=tensorboard_log)
    problem = zip_problem(path)
    if problem is not None:
        raise ValueError(f"{path}: {problem}; not a loadable {algo_class.__name__} model")
    try:
        return algo_class.load(path, **kwargs)
    except Exception as exc:  # noqa: BLE001 - any failure of the loader, named
        raise ValueError(f"{path}: not a loadable {algo_class.__name__} model "
                         f"({type(exc).__name__}: {exc})") from None


def load_normaliser_file(path: str | Path, obs_size: int | None = None) -> Any:
    """A ``VecNormalize`` pickle (imports stable-baselines3), checked.

    Parameters
    ----------
    path : str or Path
        The ``vecnormalize.pkl``.
    obs_size : int, optional
        The observation size it must normalise (the model's, before frame stacking).

    Returns
    -------
    stable_baselines3.common.vec_env.VecNormalize
        Unpickled, with no environment attached.

    Raises
    ------
    ValueError
        Truncated, not a pickle, not a ``VecNormalize``, or of another observation size.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    problem = pickle_problem(path)
    if problem is not None:
        raise ValueError(f"{path}: {problem}; not the VecNormalize statistics ces-train "
                         "saves")
    try:
        with open(path, "rb") as fh:
            vn = pickle.load(fh)  # noqa: S301 - the bundle's own statistics
    except Exception as exc:  # noqa: BLE001 - any unpickling failure, named
        raise ValueError(f"{path}: not the VecNormalize statistics ces-train saves "
                         f"({type(exc).__name__}: {exc})") from None
    if not isinstance(vn, VecNormalize):
        raise ValueError(f"{path}: holds a {type(vn).__module__}.{type(vn).__name__}, not "
                         "the VecNormalize statistics ces-train saves")
    rms = getattr(vn, "obs_rms", None)
    shape = tuple(getattr(getattr(rms, "mean", None), "shape", ()) or ())
    if obs_size is not None and getattr(vn, "norm_obs", True) and shape != (obs_size,):
        raise ValueError(f"{path}: statistics of observations of shape {shape}, the model "
                         f"takes {obs_size} values per frame: the file of another agent?")
    return vn


def observation_label(names: Sequence[str], preview_m: Sequence[float] = (),
                      wrapper: str | None = None) -> tuple[str, str]:
    """What an agent observes: a mode and a description for tables.

    Parameters
    ----------
    names : sequence of str
        Sensor names of the observation (:data:`ces_env.env.config.SENSORS` keys), or the
        full car's observation names
        (:data:`ces_env.env.full_car_batch.OBSERVATION_NAMES`: its production sensors).
    preview_m : sequence of float
        Road preview distances [m].
    wrapper : str, optional
        The observation wrapper (:mod:`controllers.observers`); the Kalman estimates it
        adds are computed from production sensors, so they leave the mode unchanged.

    Returns
    -------
    mode : {"sensors", "preview", "oracle"}
        ``sensors``: only what a production CES car measures; ``preview``: that plus road
        preview; ``oracle``: true states a production car does not measure.
    text : str
        e.g. ``"production sensors"``, ``"production sensors + preview 2, 5 m"``,
        ``"true states: body_velocity, wheel_velocity"``,
        ``"production sensors + Kalman velocity estimates"``.
    """
    if tuple(names) == FULL_CAR_OBSERVATION_NAMES:  # the full car's fixed sensor set
        return "sensors", "production sensors (full car)"
    extra = [n for n in names if n not in PRODUCTION_SENSORS]
    if extra:
        return "oracle", "true states: " + ", ".join(extra)
    text = "production sensors"
    if len(names) < len(PRODUCTION_SENSORS):
        text += " (" + ", ".join(names) + ")"
    if wrapper in WRAPPER_CLASSES:
        text += " + " + WRAPPER_CLASSES[wrapper].ADDS
    if preview_m:
        return "preview", text + " + preview " + ", ".join(f"{d:g}" for d in preview_m) + " m"
    return "sensors", text


def bundle_label(path: str | Path) -> str:
    """The default table label of a bundle, ``<name>[<mode>]`` (no torch needed).

    Parameters
    ----------
    path : str or Path
        The bundle directory.

    Returns
    -------
    str
        Mode as in :func:`observation_label`.
    """
    m = read_manifest(path)
    obs = m["observation"]
    mode, _ = observation_label(obs["names"], obs.get("preview_distances_m", ()),
                                obs.get("wrapper"))
    return f"{m['name']}[{mode}]"


@dataclass
class AgentBundle:
    """A loaded bundle: manifest, model and frozen observation normaliser.

    Attributes
    ----------
    path : Path
    manifest : dict
    model : stable_baselines3.common.base_class.BaseAlgorithm
    normaliser : stable_baselines3.common.vec_env.VecNormalize or None
        Unpickled statistics (no environment attached); None when the agent was trained
        without observation normalisation.
    which : {"best", "final"}
        The model of the bundle that was loaded.
    """

    path: Path
    manifest: dict[str, Any]
    model: Any
    normaliser: Any
    which: str

    @property
    def name(self) -> str:
        """The agent's name in the manifest."""
        return str(self.manifest["name"])

    @property
    def algo(self) -> str:
        """The algorithm, a key of :data:`AGENT_CLASSES` (e.g. ``"SAC"``)."""
        return str(self.manifest["algo"])

    @property
    def control_period_s(self) -> float:
        """The period the agent decides at [s] (its training env's control period)."""
        return float(self.manifest["env"]["control_period_s"])

    @property
    def action_mode(self) -> str:
        """The action mode the agent was trained in (the training env's)."""
        return str(self.manifest["env"]["action_mode"])

    @property
    def observation_names(self) -> tuple[str, ...]:
        """What the scenario's environment must observe (sensor names, preview)."""
        return tuple(self.manifest["observation"]["env_names"])

    @property
    def wrapper(self) -> str | None:
        """The observation wrapper of training (:mod:`controllers.observers`), if any."""
        return self.manifest["observation"].get("wrapper")

    @property
    def frame_stack(self) -> int:
        """How many observations the policy input stacks (1: none)."""
        return int(self.manifest["observation"].get("frame_stack", 1))

    @property
    def recurrent(self) -> bool:
        """True when the policy carries an LSTM state (RecurrentPPO)."""
        return self.algo in RECURRENT_ALGOS

    @property
    def road_randomization(self) -> dict[str, Any] | None:
        """The training roads' distribution (``classes``, ``speeds_m_s``), or None when
        every training episode ran on the env id's road."""
        return self.manifest["env"].get("road_randomization")

    @property
    def mode_and_text(self) -> tuple[str, str]:
        """What the agent observes: ``(mode, text)`` of :func:`observation_label`."""
        obs = self.manifest["observation"]
        return observation_label(obs["names"], obs.get("preview_distances_m", ()),
                                 obs.get("wrapper"))


def _model_class(algo: str):
    choice("algorithm", algo, tuple(sorted(AGENT_CLASSES)))
    mod, cls = AGENT_CLASSES[algo]
    try:
        module = __import__(mod, fromlist=[cls])
    except ImportError:
        extra = "pip install 'ces-env[rl]'" if mod == "stable_baselines3" else \
            f"pip install {mod.replace('_', '-')}"
        raise ImportError(f"loading a {algo} agent needs {mod}: {extra}") from None
    return getattr(module, cls)


def load_bundle(path: str | Path, which: str = "best") -> AgentBundle:
    """Load a bundle's model and normalisation statistics (imports stable-baselines3).

    Parameters
    ----------
    path : str or Path
        The bundle directory.
    which : {"best", "final"}
        ``best``: the model chosen on the validation roads (``model.zip``); ``final``:
        the one at the last training step (``final/model.zip``).

    Raises
    ------
    ValueError
        Not a bundle, a file is missing, or a file is damaged or foreign (the message
        names it: :func:`read_manifest`, :func:`load_model_file`,
        :func:`load_normaliser_file`; a model whose observation size is not the
        manifest's).
    """
    choice("which", which, ("best", "final"))
    root = Path(path)
    m = read_manifest(root)
    where = root if which == "best" else root / FINAL_DIR
    model_path = where / MODEL_FILE
    if not model_path.is_file():
        raise ValueError(f"{root}: the bundle has no {model_path.relative_to(root)}")
    model = load_model_file(_model_class(m["algo"]), model_path, device="cpu")
    obs = m["observation"]
    frame_stack = int(obs.get("frame_stack", 1))
    n_inputs = len(obs.get("policy_inputs", obs["env_names"]))
    shape = tuple(getattr(model.observation_space, "shape", None) or ())
    if shape != (n_inputs * frame_stack,):
        raise ValueError(f"{model_path}: the model takes observations of shape {shape}, the "
                         f"manifest {MANIFEST_FILE} says {n_inputs} inputs x frame stack "
                         f"{frame_stack}: the model of another agent?")
    normaliser = None
    if obs.get("normalised", False):
        vn_path = where / VECNORMALIZE_FILE
        if not vn_path.is_file():
            raise ValueError(f"{root}: the agent was trained with normalised observations "
                             f"but {vn_path.relative_to(root)} is missing")
        normaliser = load_normaliser_file(vn_path, n_inputs)
        normaliser.training = False
        normaliser.norm_reward = False
    return AgentBundle(root, m, model, normaliser, which)


class AgentController(PolicyController):
    """A bundle played in the harness (see the module docstring).

    Parameters
    ----------
    bundle : AgentBundle
        From :func:`load_bundle`.
    name : str, optional
        Label in the tables; default ``<bundle name>[<mode>]`` (mode as in
        :func:`observation_label`: what the agent observes).
    deterministic : bool
        The policy's mean action (True) or a sample.

    Attributes
    ----------
    mode : {"sensors", "preview", "oracle"}
        What the agent observes; the harness writes it in each row's ``mode`` column.
    observes : str
        The same in words (e.g. ``"production sensors"``).
    recurrent : bool
        The policy carries an LSTM state: :meth:`policy_action` passes it back with
        ``episode_start`` (true at the episode's first decision), and :meth:`reset`
        drops it.
    """

    def __init__(self, bundle: AgentBundle, name: str | None = None,
                 deterministic: bool = True) -> None:
        mode, text = bundle.mode_and_text
        super().__init__(bundle.model, name=name or f"{bundle.name}[{mode}]",
                         deterministic=deterministic, action_mode=bundle.action_mode,
                         control_period_s=bundle.control_period_s)
        space_mode = None
        try:
            space_mode = infer_action_mode(getattr(bundle.model, "action_space", None))
        except ValueError:
            pass
        if space_mode is not None and space_mode != bundle.action_mode:
            raise ValueError(f"{bundle.path}: the manifest says action mode "
                             f"{bundle.action_mode!r} but the model's action space is "
                             f"{space_mode!r}")
        self.bundle = bundle
        self.mode = mode
        self.observes = text
        self.algo = bundle.algo
        self.recurrent = bundle.recurrent
        self.frame_stack = bundle.frame_stack
        self.which = bundle.which
        self._stack: np.ndarray | None = None
        self._observer = None
        self._first = True

    def bind(self, env) -> AgentController:
        """Attach to an environment; refuse one whose observation differs from training.

        Warns when the sensor delay, noise, bias or quantisation differ from training.

        Parameters
        ----------
        env : gymnasium.Env
            The scenario's environment (possibly wrapped; its ``unwrapped`` is read).

        Returns
        -------
        AgentController
            ``self``.

        Raises
        ------
        ValueError
            Other sensor names (or order), or a control period that does not divide the
            agent's.
        """
        u = env.unwrapped
        want = self.bundle.observation_names
        have = tuple(u.observation_names)
        if have != want:
            raise ValueError(
                f"{self.name} was trained on the observation {list(want)}, the scenario's "
                f"environment gives {list(have)}: give the scenario the agent's sensors "
                f"(env sensors = {self.bundle.manifest['env']['sensors']})")
        super().bind(env)
        if self.bundle.wrapper is not None and self._observer is None:
            # the wrapper of training, on the training env: the same filter design (car,
            # control period, road, sensors), run at the agent's decisions
            import copy

            import gymnasium as gym

            e = self.bundle.manifest["env"]
            self._observer = wrapper_class(self.bundle.wrapper)(
                gym.make(e["id"], **copy.deepcopy(e["kwargs"])))
        trained = self.bundle.manifest["env"]["sensors"]
        now = u.config.sensors
        delay_trained = float(trained.get("delay_steps", 0)) * self.bundle.control_period_s
        delay_now = now.delay_steps * float(u.dt)
        if not math.isclose(delay_trained, delay_now, abs_tol=1e-9):
            warnings.warn(f"{self.name}: sensor delay {delay_now * 1e3:g} ms here, "
                          f"{delay_trained * 1e3:g} ms in training", stacklevel=2)
        for key in ("noise_std", "bias", "quantisation"):
            if dict(getattr(now, key)) != dict(trained.get(key, {})):
                warnings.warn(f"{self.name}: sensor {key} {dict(getattr(now, key))} here, "
                              f"{trained.get(key, {})} in training", stacklevel=2)
        return self

    def reset(self, seed: int | None = None, obs=None, info=None) -> None:
        super().reset(seed, obs, info)
        self._stack = None
        self._first = True

    def policy_action(self, obs) -> np.ndarray:
        """The policy's raw action at a decision.

        Every stable-baselines3 / sb3-contrib model takes ``state`` and
        ``episode_start``: a recurrent one gets its LSTM (hidden, cell) state of the
        previous decision back and ``episode_start=[True]`` at the episode's first
        decision (its memory starts from zero, as in training, where the vector env
        flags each episode start); the others ignore both.

        Parameters
        ----------
        obs : array_like
            The environment's observation at the decision (before wrapping,
            normalisation and stacking, which this method applies).

        Returns
        -------
        numpy.ndarray
            The flat ``float32`` action, in the agent's action mode.
        """
        x = self._policy_input(obs)
        act, state = self.policy.predict(x, state=self._state,
                                         episode_start=np.array([self._start]),
                                         deterministic=self.deterministic)
        self._state = state if self.recurrent else None
        self._start = False
        act = np.asarray(act, np.float32)
        if hasattr(self._observer, "combine"):  # a residual policy: prior + residual
            act = self._observer.combine(act)
        return np.asarray(act, np.float32).reshape(-1)

    def _policy_input(self, obs) -> np.ndarray:
        """The observation as training fed it: wrapped (Kalman estimates), normalised
        (frozen statistics), stacked."""
        x = np.asarray(obs, np.float32)
        if self._observer is not None:
            x = self._observer.start(x) if self._first else self._observer.augment(x)
        self._first = False
        if self.bundle.normaliser is not None:
            x = np.asarray(self.bundle.normaliser.normalize_obs(x), np.float32)
        k = self.frame_stack
        if k <= 1:
            return x
        # as stable-baselines3's VecFrameStack: zeros at reset, newest frame last
        if self._stack is None:
            self._stack = np.zeros(x.size * k, np.float32)
        self._stack = np.roll(self._stack, -x.size)
        self._stack[-x.size:] = x
        return self._stack.copy()

    def __reduce__(self):
        return (load_agent, (str(self.bundle.path), self.name, self.which, self.deterministic))

    def __repr__(self) -> str:
        return (f"AgentController(name={self.name!r}, algo={self.algo!r}, "
                f"control_period_s={self.control_period_s!r}, observes={self.observes!r})")


def load_agent(path: str | Path, name: str | None = None, which: str = "best",
               deterministic: bool = True) -> AgentController:
    """A trained agent's bundle as a controller for :func:`controllers.evaluate`.

    Parameters
    ----------
    path : str or Path
        The bundle directory (``ces-train train --out DIR`` writes ``DIR/seed_<s>``).
    name : str, optional
        Label in the tables; default ``<bundle name>[<mode>]``.
    which : {"best", "final"}
        The model chosen on validation roads, or the last one.
    deterministic : bool
        The policy's mean action (True) or a sample.

    Returns
    -------
    AgentController
    """
    return AgentController(load_bundle(path, which), name=name, deterministic=deterministic)

