"""Agent bundles whose policy misbehaves when it acts: a segfault, ``os._exit(3)`` or a hang.

Not a test module: ``tests/test_agent_faults.py`` imports it, and the processes that load
such a bundle (``ces-bench`` in a subprocess, its workers) must import it too (it is on
their ``PYTHONPATH``): the model's policy class is :class:`FaultyPolicy`, by reference.
A bundle is made without training (an untrained PPO of one 8-unit layer, saved), in
about a second once torch is imported.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

from stable_baselines3.common.policies import ActorCriticPolicy

#: The task preset the bundles are made for (its sensors: the scenario's must match).
COMFORT = "ces_env/SemiActiveQuarterCar-Comfort-v1"
#: What the policy can do when asked for an action.
FAULTS = ("segfault", "exit", "hang", "none")


def misbehave(fault: str) -> None:
    """Do ``fault``: a SIGSEGV, ``os._exit(3)``, sleep for ever, or nothing (``none``)."""
    if fault == "segfault":
        import faulthandler

        faulthandler.disable()  # no dump of every thread on the test's stderr
        os.kill(os.getpid(), signal.SIGSEGV)
    elif fault == "exit":
        os._exit(3)
    elif fault == "hang":
        while True:
            time.sleep(1.0)


class FaultyPolicy(ActorCriticPolicy):
    """PPO's MLP policy that does ``fault`` (:data:`FAULTS`) when it predicts.

    Parameters
    ----------
    *args
        :class:`stable_baselines3.common.policies.ActorCriticPolicy`'s.
    fault : str
        One of :data:`FAULTS` (saved in the model's ``policy_kwargs``).
    **kwargs
        :class:`~stable_baselines3.common.policies.ActorCriticPolicy`'s.
    """

    def __init__(self, *args, fault: str = "none", **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.fault = fault

    def _predict(self, observation, deterministic: bool = False):
        misbehave(self.fault)
        return super()._predict(observation, deterministic)


def make_bundle(out: Path, fault: str, name: str | None = None) -> Path:
    """An agent bundle at ``out`` whose policy does ``fault`` when it acts.

    Parameters
    ----------
    out : Path
        The bundle directory (created).
    fault : str
        One of :data:`FAULTS`.
    name : str, optional
        The manifest's name (default ``fault-<fault>``).

    Returns
    -------
    Path
        ``out``.
    """
    import gymnasium as gym
    from stable_baselines3 import PPO

    from training.run.bundle import env_record

    out = Path(out)
    out.mkdir(parents=True)
    env = gym.make(COMFORT)
    model = PPO(FaultyPolicy, env, n_steps=16, batch_size=16, seed=0, device="cpu",
                policy_kwargs={"fault": fault, "net_arch": [8]})
    model.save(out / "model.zip")
    env.close()
    rec = env_record(COMFORT, {})
    sensors = rec["sensors"]
    manifest = {
        "format": "ces-agent bundle", "format_version": 1,
        "name": name or f"fault-{fault}", "algo": "PPO",
        "model": {"best": "model.zip"}, "env": rec,
        "observation": {"names": sensors["names"],
                        "preview_distances_m": sensors["preview_distances_m"],
                        "env_names": rec["observation_names"], "wrapper": None,
                        "policy_inputs": rec["policy_inputs"], "normalised": False,
                        "frame_stack": 1},
    }
    (out / "agent.json").write_text(json.dumps(manifest, indent=1))
    return out
