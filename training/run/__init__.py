"""One training run and the seed protocol (imports stable-baselines3 and torch).

:func:`train_run` trains one agent and writes its bundle (:mod:`controllers.agent`
describes the files); :func:`resume_run` continues one from its latest checkpoint;
:func:`train` runs the seed protocol (``--seeds N``: N independent runs, then a summary
with the mean over runs and a 95 % bootstrap interval, :mod:`training.protocol`).

During a run, every ``eval_freq`` steps the deterministic policy plays one episode on
each validation road (:data:`training.protocol.VALIDATION_SEEDS`) with the training
normalisation statistics frozen; the validation return per second goes to the learning
curve and, when it is the best so far, the model and its statistics become the bundle's
``model.zip`` and ``vecnormalize.pkl``.  Every ``checkpoint_freq`` steps (and on Ctrl-C
or SIGTERM) a checkpoint holds the model, the statistics, the replay buffer (off-policy)
and the curve so far.  At the end the chosen model is tested on the test roads
(:data:`training.protocol.TEST_SEEDS`), which nothing before has seen.

Modules: :mod:`~training.run.options` (:class:`RunOptions`, validated, and the run
directory's file names), :mod:`~training.run.loop` (the training loop: validations, the
learning curve, checkpoints, progress lines), :mod:`~training.run.bundle` (what a bundle
records: the environment, the manifest), :mod:`~training.run.single` (:func:`train_run`,
:func:`resume_run`) and :mod:`~training.run.seed_protocol` (:func:`train`,
:func:`summarise`); this ``__init__`` only re-exports their public names.
"""

from training.run.options import (
    CHECKPOINT_DIR,
    REPLAY_FILE,
    RUN_CONFIG_FILE,
    STATE_FILE,
    SUMMARY_FILE,
    RunOptions,
)
from training.run.seed_protocol import summarise, summarise_dir, summary_markdown, train
from training.run.single import latest_checkpoint, resume_run, train_run

__all__ = ["CHECKPOINT_DIR", "REPLAY_FILE", "RUN_CONFIG_FILE", "STATE_FILE", "SUMMARY_FILE",
           "RunOptions", "latest_checkpoint", "resume_run", "summarise", "summarise_dir",
           "summary_markdown", "train", "train_run"]
