"""The training loop of one run: validations, the learning curve, checkpoints, progress.

:class:`RunLoop` holds a run's state while it trains (model, envs, curve, best model,
timing) and drives stable-baselines3's ``learn`` with one callback that validates every
``eval_freq`` steps (the best model becomes the bundle's ``model.zip``), checkpoints every
``checkpoint_freq`` steps (and on Ctrl-C or SIGTERM) and prints progress lines.  Imports
stable-baselines3 lazily, :mod:`training.envs` and :mod:`training.protocol`.
"""

from __future__ import annotations

import csv
import math
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ces_env.common.cli import Terminated
from ces_env.common.files import atomic_write_json
from ces_env.common.provenance import jsonable
from controllers.agent import CURVE_FILE, MODEL_FILE, VECNORMALIZE_FILE
from training.envs import ROAD_REWARD_RANGES, evaluate_on_seeds
from training.hyperparams import Hyperparams
from training.protocol import held_out_seeds, validation_seeds
from training.reference_returns import reference_for
from training.run.bundle import task_name
from training.run.options import CHECKPOINT_DIR, REPLAY_FILE, STATE_FILE, RunOptions

#: Columns of ``learning_curve.csv``.
CURVE_COLUMNS = ("timesteps", "wall_s", "episodes", "train_return_per_s", "val_return_per_s",
                 "val_return_per_s_std", "val_awk_rms_m_s2", "val_tyre_load_rms_ratio",
                 "val_terminated", "best_val_return_per_s", "tyre_prices",
                 "val_road_relative_per_s", "val_score", "best_val_score")


#: Weight of the tyre-load excess in :meth:`RunLoop.goal_score`: 1 % of tyre load above
#: the target costs as much as 10 % of comfort (an exterior penalty that acts almost as
#: the goal's hard limit, as the gain tuning's travel penalty does).
GOAL_PENALTY = 10.0


class RunLoop:
    """The state of one run while it trains (model, envs, curve, best, timing).

    The caller sets ``model``, ``venv``, ``vn`` (the ``VecNormalize`` or None) and ``dt``
    before :meth:`validate` and :meth:`learn`; a resume restores ``curve``, ``best``,
    ``best_step``, ``wall_before``, ``eval_wall`` and ``episodes_before`` from the
    checkpoint.

    Parameters
    ----------
    hp : Hyperparams
        The run's hyperparameters.
    out : Path
        The run (bundle) directory.
    seed : int
        The run seed.
    total_steps : int
        Training steps of the whole run (resumes included).
    options : RunOptions
        Validation, checkpoint and progress options.
    stream : file-like
        Where progress lines go.
    generation : int
        0 for a fresh run, incremented by every resume (recorded in checkpoints;
        :func:`training.protocol.training_road_seed`).
    """

    def __init__(self, hp: Hyperparams, out: Path, seed: int, total_steps: int,
                 options: RunOptions, stream: TextIO, generation: int = 0) -> None:
        self.hp, self.out, self.seed, self.total = hp, out, seed, int(total_steps)
        self.opt, self.stream, self.generation = options, stream, generation
        self.tag = f"{hp.algo} {task_name(hp.env_id)} seed {seed}"
        self.curve: list[dict[str, Any]] = []
        self.best = -math.inf
        self.best_step = -1
        self.wall_before = 0.0
        self.eval_wall = 0.0
        self.t0 = time.perf_counter()
        self.val_seeds = validation_seeds(options.n_eval_episodes)
        self.test_seeds = held_out_seeds(options.n_test_episodes)
        self.gamma = float(hp.algo_kwargs.get("gamma", 0.99))
        rw = (hp.road_randomization or {}).get("reward")
        has_rr = bool(rw)
        self.select_by = options.select_by if options.select_by != "auto" else (
            ("goal" if rw["price_rate"] > 0 else "road_relative") if has_rr
            else "validation_return")
        if self.select_by in ("road_relative", "goal") and not has_rr:
            raise ValueError(f"select_by = {self.select_by!r} needs a road-relative reward "
                             "(a road randomisation with a 'reward' key); use "
                             "'validation_return'")
        #: The best selection score so far (``best`` keeps the best validation return).
        self.best_score = -math.inf
        self._logged: set[int] = set()  # curve steps already written to TensorBoard

        ref = reference_for(hp.env_id, self.val_seeds, hp.env_kwargs)
        self.val_ref = "" if ref is None else "; on these roads " + ", ".join(
            f"{k} {ref['returns_per_s'][k]:+.3f}" for k in
            ("passive_softest", "best_constant", "skyhook[sensors]")
            if k in ref["returns_per_s"])
        self.next_eval = self.next_ckpt = self.next_progress = 0
        self.model: Any = None
        self.venv: Any = None
        self.vn: Any = None
        self.dt = math.nan
        self.last_line = -math.inf
        self.episodes_before = 0
        self.start_step = 0
        self.eval_wall_at_start = 0.0

    # -- timing ---------------------------------------------------------------------------
    def wall(self) -> float:
        """Wall time of the run so far, earlier sessions included [s]."""
        return self.wall_before + time.perf_counter() - self.t0

    def schedule(self, t: int) -> None:
        """The next validation, checkpoint and progress line after step ``t``.

        Parameters
        ----------
        t : int
            Training steps done.
        """
        ef, cf = self.opt.eval_freq, self.opt.checkpoint_freq
        self.next_eval = (t // ef + 1) * ef if ef else self.total
        self.next_ckpt = (t // cf + 1) * cf if cf else math.inf
        step = max(1, self.total // 50)
        self.next_progress = (t // step + 1) * step

    # -- evaluation -----------------------------------------------------------------------
    def train_return_per_s(self) -> float:
        """Mean return per second of the last 20 training episodes (NaN before any).

        Returns
        -------
        float
            From the model's ``ep_info_buffer`` (return / (length * ``dt``)).
        """
        buf = list(getattr(self.model, "ep_info_buffer", None) or [])[-20:]
        vals = [e["r"] / (e["l"] * self.dt) for e in buf if e.get("l")]
        return float(np.mean(vals)) if vals else math.nan

    def episodes(self) -> int:
        """Training episodes finished (this run, resumes included)."""
        n = 0
        for e in getattr(self.venv.unwrapped, "envs", []):
            while e is not None and not hasattr(e, "get_episode_lengths"):
                e = getattr(e, "env", None)
            n += len(e.get_episode_lengths()) if e is not None else 0
        return self.episodes_before + n

    def validate(self, t: int) -> dict[str, Any]:
        """Validate at step ``t``: a curve row, the best model saved if it improved.

        Plays one episode per validation road (:func:`training.envs.evaluate_on_seeds`,
        on the id's own road), saves the model (and normalisation) as the bundle's
        ``model.zip`` when the return per second beats the best, appends the row to
        the learning curve and TensorBoard, and prints a progress line.

        Parameters
        ----------
        t : int
            Training steps done.

        Returns
        -------
        dict
            :func:`training.envs.evaluate_on_seeds`'s result.
        """
        t1 = time.perf_counter()
        per_road = self.road_relative_validation()
        self.update_tyre_prices(per_road)
        res = evaluate_on_seeds(self.model, self.hp.env_id, self.hp.env_kwargs,
                                self.val_seeds, self.vn, self.hp.frame_stack,
                                wrapper=self.hp.env_wrapper)  # the id's road
        rel = (float(np.mean([r["return_per_s"] for r in per_road.values()]))
               if per_road else math.nan)
        if self.select_by == "goal":
            score = self.goal_score(per_road)
        elif self.select_by == "road_relative":
            score = rel
        else:
            score = res["return_per_s"]
        if score > self.best_score:
            self.best_score, self.best, self.best_step = score, res["return_per_s"], t
            self.model.save(self.out / MODEL_FILE)
            if self.vn is not None:
                self.vn.save(self.out / VECNORMALIZE_FILE)
        self.eval_wall += time.perf_counter() - t1
        row = {"timesteps": t, "wall_s": round(self.wall(), 2),
               "episodes": self.episodes(),
               "train_return_per_s": self.train_return_per_s(),
               "val_return_per_s": res["return_per_s"],
               "val_return_per_s_std": res["return_per_s_std"],
               "val_awk_rms_m_s2": res["awk_rms_m_s2"],
               "val_tyre_load_rms_ratio": res["tyre_load_rms_ratio"],
               "val_terminated": res["terminated"], "best_val_return_per_s": self.best,
               "tyre_prices": self.tyre_prices(), "val_road_relative_per_s": rel,
               "val_score": score, "best_val_score": self.best_score}
        self.curve.append(row)
        self.write_curve()
        self.log_curve()
        self.print_progress(t, validated=True)
        return res

    def log_curve(self) -> None:
        """Write the curve rows not yet in TensorBoard (``eval/...`` scalars at their step).

        The validation at step 0 runs before ``learn`` has made the model's logger, so
        its row waits here until the logger exists (:meth:`learn` calls this at the
        training start) instead of being lost.
        """
        logger = getattr(self.model, "_logger", None)
        if logger is None:
            return
        for row in self.curve:
            if row["timesteps"] in self._logged:
                continue
            for k in ("val_return_per_s", "val_awk_rms_m_s2", "val_tyre_load_rms_ratio",
                      "train_return_per_s", "val_road_relative_per_s", "val_score"):
                v = row.get(k)
                if isinstance(v, float) and math.isfinite(v):
                    logger.record(f"eval/{k}", v)
            logger.dump(row["timesteps"])
            self._logged.add(row["timesteps"])

    def road_relative_validation(self) -> dict[tuple[str, float], dict[str, Any]]:
        """The validation roads on every class of a road-relative reward's randomisation.

        For each class of the road randomisation the deterministic policy plays the
        validation roads at the lowest and the highest speed drawn, priced by the
        road-relative reward at its *starting* tyre price (``tyre_price``; a dual ascent's
        moving prices would make scores of different validations incomparable).  The
        mean of the returns per second is the goal-aligned selection score
        (:class:`~training.run.options.RunOptions` ``select_by="road_relative"``): each
        road's comfort and tyre load relative to its best constant current, on both
        roads, instead of one preset's return on one road.

        Returns
        -------
        dict
            ``(class, speed)`` -> :func:`training.envs.evaluate_on_seeds`'s result; empty
            without a road-relative reward (or before the model and envs exist).
        """
        rr = self.hp.road_randomization
        rw = (rr or {}).get("reward")
        if not rw or self.venv is None or self.model is None:
            return {}
        lo, hi = rr["speeds_m_s"]
        out: dict[tuple[str, float], dict[str, Any]] = {}
        for cls in rr["classes"]:
            for speed in sorted({lo, hi}):
                one = {"classes": [cls], "speeds_m_s": [speed, speed],
                       "reward": {**rw, "price_rate": 0.0}}
                out[(cls, float(speed))] = evaluate_on_seeds(
                    self.model, self.hp.env_id, self.hp.env_kwargs, self.val_seeds, self.vn,
                    self.hp.frame_stack, wrapper=self.hp.env_wrapper, road_randomization=one)
        return out

    def goal_score(self, per_road: dict[tuple[str, float], dict[str, Any]]) -> float:
        """The goal's own terms on :meth:`road_relative_validation`'s episodes.

        ``-(mean_k a_k / A_k) - GOAL_PENALTY mean_k max(0, r_k - target)``, over the
        (class, speed) pairs ``k``: ``a_k`` the policy's Wk RMS and ``A_k`` the best
        constant current's (the yardstick, :class:`training.road_references.
        RoadReferences`: ``sqrt(mean(a_w^2))``), ``r_k`` the RMS dynamic tyre force over
        the best constant's, ``target`` the reward's ``target_tyre_ratio``.  The best
        constant scores about -1; a policy 5 % better in comfort within the tyre target
        about -0.95.

        Parameters
        ----------
        per_road : dict
            :meth:`road_relative_validation`'s result.

        Returns
        -------
        float
            The score (NaN without episodes).
        """
        if not per_road:
            return math.nan
        target = self.hp.road_randomization["reward"]["target_tyre_ratio"]
        ratios = self.yardstick_ratios(per_road).values()
        comfort = [c for c, _ in ratios]
        excess = [max(0.0, r - target) for _, r in ratios]
        return float(-np.mean(comfort) - GOAL_PENALTY * np.mean(excess))

    def yardstick_ratios(self, per_road: dict[tuple[str, float], dict[str, Any]]
                         ) -> dict[tuple[str, float], tuple[float, float]]:
        """Each validation road set's Wk RMS and RMS dynamic tyre force over the best
        constant current's (:class:`training.road_references.RoadReferences`).

        Parameters
        ----------
        per_road : dict
            :meth:`road_relative_validation`'s result.

        Returns
        -------
        dict
            ``(class, speed)`` -> (comfort ratio ``a / sqrt(mean(a_w^2))``, tyre ratio
            ``F / sqrt(mean(F_dyn^2))``) of the yardstick at that class and speed.
        """
        from training.road_references import RoadReferences

        refs = RoadReferences()
        f_static = self._static_tyre_load_n()
        out = {}
        for (cls, speed), res in per_road.items():
            ref = refs.lookup(cls, speed)
            out[(cls, speed)] = (
                res["awk_rms_m_s2"] / math.sqrt(ref.awk_sq_mean_m2_s4),
                res["tyre_load_rms_ratio"] * f_static / math.sqrt(ref.tyre_force_sq_mean_n2))
        return out

    def update_tyre_prices(self, per_road: dict[tuple[str, float], dict[str, Any]] | None = None
                           ) -> dict[str, float] | None:
        """One dual-ascent step of the road-relative reward's tyre prices (at a validation).

        Only with a road-relative reward whose ``price_rate`` is above 0.  For each class of
        the road randomisation, ``r_c`` is the mean over the episodes of
        :meth:`road_relative_validation` (the validation roads at the lowest and the
        highest speed drawn, deterministic policy) of the RMS dynamic tyre force over the
        best constant's (the yardstick, :class:`training.road_references.RoadReferences`),
        and the price moves to ``clip(lambda_c + price_rate (r_c^2 -
        target_tyre_ratio^2), 0, 100)`` in every training env.  Deterministic episodes
        measure the constraint of the policy that is shipped: the training episodes carry
        the exploration noise, whose switching alone raises the tyre load (prices driven
        by them climbed on both classes).

        Parameters
        ----------
        per_road : dict, optional
            :meth:`road_relative_validation`'s result (measured here when not given).

        Returns
        -------
        dict or None
            The new price of each class, or None when there is nothing to update.
        """
        rr = self.hp.road_randomization
        rw = (rr or {}).get("reward")
        if not rw or rw["price_rate"] <= 0.0 or self.venv is None or self.model is None:
            return None
        if per_road is None:
            per_road = self.road_relative_validation()
        price_lo, price_hi = ROAD_REWARD_RANGES["tyre_price"]
        tyre = {k: r for k, (_, r) in self.yardstick_ratios(per_road).items()}
        current = self.venv.get_attr("tyre_prices")[0]
        new: dict[str, float] = {}
        for cls in rr["classes"]:
            r = float(np.mean([v for (c, _), v in tyre.items() if c == cls]))
            new[cls] = min(max(current[cls] + rw["price_rate"] * (
                r * r - rw["target_tyre_ratio"] ** 2), price_lo), price_hi)
        self.venv.env_method("set_tyre_prices", new)
        return new

    def _static_tyre_load_n(self) -> float:
        env0 = self.venv.unwrapped.envs[0].unwrapped
        return float(env0.config.car_params.static_tyre_load_n)

    def tyre_prices(self) -> str:
        """The road-relative reward's tyre price of each class, mean over the training
        envs (``"C:0.12 D:1.4"``; empty without that reward: docs/training.md)."""
        rr = self.hp.road_randomization
        if not rr or not rr.get("reward") or self.venv is None:
            return ""
        prices = self.venv.get_attr("tyre_prices")
        return " ".join(f"{c}:{np.mean([p[c] for p in prices]):.4g}" for c in rr["classes"])

    def write_curve(self) -> None:
        """Write ``learning_curve.csv`` (:data:`CURVE_COLUMNS`) from the curve so far."""
        with open(self.out / CURVE_FILE, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(CURVE_COLUMNS))
            w.writeheader()
            for r in self.curve:
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                            for k, v in r.items()})

    def print_progress(self, t: int, validated: bool = False) -> None:
        """A progress line: at every validation, else at most one per 15 s.

        Parameters
        ----------
        t : int
            Training steps done.
        validated : bool
            The line follows a validation (printed always, with its figures).
        """
        if not self.opt.progress:
            return
        now = time.perf_counter()
        if not validated and now - self.last_line < 15.0:
            return
        self.last_line = now
        el = self.wall()
        train_s = max(el - self.eval_wall, 1e-9)
        done = t - self.start_step
        sps = done / max(time.perf_counter() - self.t0 - self.eval_wall_since_start(), 1e-9)
        eta = (self.total - t) / sps if sps > 0 and done > 0 else math.nan
        pct = 100.0 * t / self.total
        val = ""
        if validated and self.curve:
            last = self.curve[-1]
            if self.select_by == "goal":
                val = (f"  val goal score {last['val_score']:+.3f} (best {self.best_score:+.3f} "
                       f"at {self.best_step:,}; best constant about -1); road-relative "
                       f"{last['val_road_relative_per_s']:+.3f}/s; own road "
                       f"{last['val_return_per_s']:+.3f}/s{self.val_ref}")
            elif self.select_by == "road_relative":
                val = (f"  val road-relative {last['val_road_relative_per_s']:+.3f}/s (best "
                       f"{self.best_score:+.3f} at {self.best_step:,}; best constant about "
                       f"-1); own road {last['val_return_per_s']:+.3f}/s, a_wk "
                       f"{last['val_awk_rms_m_s2']:.3f}{self.val_ref}")
            else:
                val = (f"  val {last['val_return_per_s']:+.3f}/s, a_wk "
                       f"{last['val_awk_rms_m_s2']:.3f} (best {self.best:+.3f} at "
                       f"{self.best_step:,}){self.val_ref}")
            if self.curve[-1].get("tyre_prices"):
                val += f"  tyre prices {self.curve[-1]['tyre_prices']}"
        tr = self.train_return_per_s()
        # before the first step and the first finished episode there is no rate, no ETA
        # and no training return: say so instead of printing nan
        rate = f"{sps:6.0f} steps/s" if done > 0 else "   -- steps/s"
        eta_text = f"{eta / 60:5.1f} min" if math.isfinite(eta) else "   -- min"
        train = f"{tr:+.3f}/s" if math.isfinite(tr) else "-- (no episode yet)"
        print(f"[{self.tag}] {t:>9,}/{self.total:,} {pct:3.0f}%  {rate}  "
              f"elapsed {el / 60:5.1f} min (training {train_s / 60:.1f}), ETA "
              f"{eta_text}  train {train}{val}", file=self.stream, flush=True)

    def eval_wall_since_start(self) -> float:
        """Validation wall time since :meth:`learn` started this session [s]."""
        return self.eval_wall - self.eval_wall_at_start

    # -- checkpoints ----------------------------------------------------------------------
    def checkpoint(self, t: int) -> Path:
        """Write a checkpoint at step ``t`` and keep the newest ``keep_checkpoints``.

        The model, the normalisation statistics, the replay buffer (off-policy) and the
        loop's state (curve, best, wall times, episodes, generation) go to a partial
        directory renamed to ``checkpoints/step_<t>`` when complete.

        Parameters
        ----------
        t : int
            Training steps done.

        Returns
        -------
        Path
            The checkpoint directory.
        """
        root = self.out / CHECKPOINT_DIR
        root.mkdir(exist_ok=True)
        final = root / f"step_{t:010d}"
        tmp = root / f".step_{t:010d}.partial"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        self.model.save(tmp / MODEL_FILE)
        if self.vn is not None:
            self.vn.save(tmp / VECNORMALIZE_FILE)
        if hasattr(self.model, "save_replay_buffer") and \
                getattr(self.model, "replay_buffer", None) is not None:
            self.model.save_replay_buffer(tmp / REPLAY_FILE)
        rr = self.hp.road_randomization
        prices = (dict(self.venv.get_attr("tyre_prices")[0])
                  if rr and rr.get("reward") and self.venv is not None else None)
        state = {"timesteps": t, "generation": self.generation, "curve": self.curve,
                 "tyre_prices": prices,
                 "best": self.best, "best_step": self.best_step,
                 "best_score": self.best_score, "wall_s": self.wall(),
                 "eval_wall_s": self.eval_wall, "episodes": self.episodes()}
        atomic_write_json(tmp / STATE_FILE, jsonable(state), indent=1)
        if final.exists():
            shutil.rmtree(final)
        tmp.rename(final)
        old = sorted(p for p in root.glob("step_*") if p.is_dir())
        for p in old[:-self.opt.keep_checkpoints]:
            shutil.rmtree(p)
        return final

    # -- the learning loop ----------------------------------------------------------------
    def learn(self, start_step: int, extra_callbacks: Sequence[Any] = ()) -> None:
        """Train from ``start_step`` to the total, validating, checkpointing, reporting.

        Parameters
        ----------
        start_step : int
            Steps already done (0 for a fresh run, the checkpoint's on resume).
        extra_callbacks : sequence of stable-baselines3 callbacks
            Run after the loop's own callback at every step.

        Raises
        ------
        KeyboardInterrupt
            Re-raised after a checkpoint is written and the resume command printed (also
            :class:`ces_env.common.cli.Terminated`, SIGTERM under ``ces-train``).
        """
        from stable_baselines3.common.callbacks import BaseCallback, CallbackList

        run = self
        self.start_step = start_step
        self.eval_wall_at_start = self.eval_wall
        # the time since the run object was made (env and model set-up, the validation at
        # step 0, which eval_wall holds) stays in the wall time
        now = time.perf_counter()
        self.wall_before += now - self.t0
        self.t0 = now

        class _Callback(BaseCallback):
            def _on_training_start(self) -> None:
                run.log_curve()  # the validation at the start, now that a logger exists

            def _on_step(self) -> bool:
                t = self.num_timesteps
                if t >= run.next_eval and t < run.total:
                    run.validate(t)
                if t >= run.next_ckpt:
                    run.checkpoint(t)
                if t >= run.next_progress and t < run.next_eval:
                    run.print_progress(t)
                run.schedule(t)
                return True

        self.schedule(start_step)
        cb = CallbackList([_Callback(), *extra_callbacks])
        remaining = self.total - start_step
        if remaining <= 0:
            return
        try:
            self.model.learn(remaining, callback=cb, reset_num_timesteps=start_step == 0,
                             tb_log_name=self.hp.algo, progress_bar=False)
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (exit_status raises it so)
            ck = self.checkpoint(int(self.model.num_timesteps))
            what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
            print(f"\n[{self.tag}] {what} at {self.model.num_timesteps:,} steps; "
                  f"checkpoint {ck}; continue with: ces-train train --resume {self.out}",
                  file=self.stream, flush=True)
            raise
