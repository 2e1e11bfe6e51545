"""How a run evaluates, checkpoints and reports (:class:`RunOptions`), and its file names.

:class:`RunOptions` checks its fields with the package's validation layer
(:mod:`ces_env.common.validation`): a bad value is refused with a message that names the
field, the value and the allowed range.  :func:`check_vec_env` refuses the hyperparameters
the batched vec env cannot take.  Imports the validation layer and :mod:`training.envs`'s
list of vec envs.
"""

from __future__ import annotations

from dataclasses import dataclass

from ces_env.common.validation import (
    Bool,
    Choice,
    Int,
    check_fields,
)
from training.envs import VEC_ENVS
from training.hyperparams import Hyperparams

#: The files of a run directory (beside the bundle files of :mod:`controllers.agent`): the
#: run's configuration, its checkpoints folder, a checkpoint's state and replay buffer, and
#: the seed protocol's summary.
RUN_CONFIG_FILE = "run_config.json"
CHECKPOINT_DIR = "checkpoints"
STATE_FILE = "state.json"
REPLAY_FILE = "replay_buffer.pkl"
SUMMARY_FILE = "summary.json"


#: What chooses the bundle's best model (:class:`RunOptions`'s ``select_by``).
SELECTION_SCORES = ("validation_return", "road_relative")
#: The allowed values of the :class:`RunOptions` fields.
_FIELDS = {"eval_freq": Int(0), "n_eval_episodes": Int(1), "n_test_episodes": Int(1),
           "checkpoint_freq": Int(0), "keep_checkpoints": Int(1), "progress": Bool(),
           "tensorboard": Bool(optional=True), "torch_threads": Int(1),
           "vec_env": Choice(VEC_ENVS), "select_by": Choice(("auto", *SELECTION_SCORES))}


@dataclass(frozen=True)
class RunOptions:
    """How a run evaluates, checkpoints and reports (not the learning itself).

    Attributes
    ----------
    eval_freq : int
        Training steps between validations (0: only at the start and the end).
    n_eval_episodes : int
        Validation roads (one episode each).
    n_test_episodes : int
        Test roads of the final evaluation.
    checkpoint_freq : int
        Training steps between checkpoints (0: none, except on Ctrl-C).
    keep_checkpoints : int
        Checkpoints kept (the older ones are deleted).
    progress : bool
        A progress line on ``stream`` at every validation and every 2 % of the steps
        (at most one per 15 s between validations).
    tensorboard : bool or None
        TensorBoard logs under ``<run>/tb``; None: when ``tensorboard`` is installed.
    torch_threads : int
        ``torch.set_num_threads`` (1 is fastest for these small networks on 2 cores:
        measured 5x faster than 2 for SAC).
    vec_env : {"dummy", "batched"}
        The training envs: SB3's ``DummyVecEnv`` over single envs (default; takes the
        observation wrappers) or the compiled batch (:class:`ces_env.env.sb3.CesVecEnv`,
        the same episodes in two compiled calls a step; :func:`training.envs.make_vec_env`).
    select_by : {"auto", "validation_return", "road_relative", "goal"}
        What chooses the best model (the bundle's ``model.zip``) at each validation:
        ``validation_return``, the env id's return per second on its own road (the
        preset's reward, e.g. the Comfort preset on class C at 20 m/s);
        ``road_relative``, the goal-aligned score of a road-relative reward (the mean
        road-relative return per second over every class of the road randomisation at
        its lowest and highest speed, on the validation roads, at the reward's
        starting tyre price: :meth:`training.run.loop.RunLoop.road_relative_validation`);
        ``goal``, the goal's own terms on the same episodes: minus the mean over the
        classes of the Wk RMS relative to each road's best constant current, minus
        :data:`training.run.loop.GOAL_PENALTY` times the mean excess of the RMS tyre
        load over ``target_tyre_ratio`` times the best constant's
        (:meth:`training.run.loop.RunLoop.goal_score`);
        ``auto`` (default), ``goal`` when the run has a road-relative reward with a
        dual ascent (a tyre-load target), ``road_relative`` when it has one with a fixed
        price, else ``validation_return``.
    """

    eval_freq: int = 20_000
    n_eval_episodes: int = 5
    n_test_episodes: int = 10
    checkpoint_freq: int = 50_000
    keep_checkpoints: int = 2
    progress: bool = True
    tensorboard: bool | None = None
    torch_threads: int = 1
    vec_env: str = "dummy"
    select_by: str = "auto"

    def __post_init__(self) -> None:
        check_fields(self, _FIELDS)


#: The options of a run given none (a frozen instance, shared as a default argument).
DEFAULT_OPTIONS = RunOptions()


def check_vec_env(hp: Hyperparams, options: RunOptions) -> None:
    """Refuse, before anything is written, what the batched vec env cannot take.

    Parameters
    ----------
    hp : Hyperparams
        The run's hyperparameters.
    options : RunOptions
        The run's options; only ``vec_env = "batched"`` is checked.

    Raises
    ------
    ValueError
        ``batched`` with an ``env_wrapper`` or a road randomisation.
    """
    if options.vec_env != "batched":
        return
    if hp.env_wrapper is not None:
        raise ValueError(f"vec_env = 'batched' takes no env_wrapper (got {hp.env_wrapper!r}):"
                         " observation wrappers wrap single envs; use --set "
                         "env_wrapper=null or vec_env = 'dummy'")
    if hp.road_randomization is not None:
        raise ValueError("vec_env = 'batched' takes no road randomisation: the batch resets "
                         "a car inside its step without per-episode options; use vec_env = "
                         "'dummy'")
