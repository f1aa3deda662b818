"""Train a stiffness policy with stable-baselines3 (SAC or PPO) on ``rehab_env/RehabArm-v0``.

A run directory holds ``model.zip``, ``config.json``, ``vecnormalize.pkl`` (if used),
``train.monitor.csv`` (VecMonitor: one row per finished training episode),
``evaluations.npz`` and ``best_model.zip`` (EvalCallback) and TensorBoard logs (``tb/``).
People are drawn from the environment's ``human_distribution`` (default ``train``) at every
reset, from the run's seed: arm ``i`` of ``n_envs`` starts from seed ``seed + i``.

The training arms are one :class:`agents.vec_env.BatchedRehabArm` (``vec_env="batched"``,
the default) or SB3's ``DummyVecEnv`` of single environments (``vec_env="dummy"``); both give
the same observations, rewards and so the same trained model (a test). The evaluation
people (``eval_episodes`` of them, from seed ``seed + EVAL_SEED_OFFSET``) are stepped as one
batch of that many arms.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecMonitor, VecNormalize

from agents.config import TrainConfig
from agents.policy import ALGORITHMS
from rehab_env.env import RehabArmEnv

EVAL_SEED_OFFSET = 10_000  # evaluation people come from a different stream than training people


class TimedVecEnv(VecEnvWrapper):
    """Counts the wall seconds spent stepping and resetting the wrapped arms (``seconds``),
    so a run can say where its time went (environment against learning)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.seconds = 0.0

    def reset(self) -> Any:
        start = time.perf_counter()
        obs = self.venv.reset()
        self.seconds += time.perf_counter() - start
        return obs

    def step_wait(self) -> Any:
        start = time.perf_counter()
        out = self.venv.step_wait()
        self.seconds += time.perf_counter() - start
        return out


class TimedEvalCallback(EvalCallback):
    """EvalCallback that counts its own wall seconds (``seconds``)."""

    seconds = 0.0

    def _on_step(self) -> bool:
        start = time.perf_counter()
        out = super()._on_step()
        self.seconds += time.perf_counter() - start
        return out


def make_env(config: TrainConfig, seed: int, n_envs: int, log_dir: Path | None, threads: int = 2) -> VecEnv:
    """``n_envs`` arms (``config.vec_env``), seeded ``seed + i``, episode statistics
    recorded (VecMonitor; to ``log_dir/train.monitor.csv`` when given), VecNormalize'd as
    the config says. ``threads``: the batched arms' physics threads (speed only: the same
    numbers for any count)."""
    venv: VecEnv
    if config.vec_env == "batched" and config.env_kwargs.get("task_distribution") is not None:
        raise ValueError(
            "the batched arms share one plan, so they cannot draw a task per episode "
            f"(env_kwargs task_distribution={config.env_kwargs['task_distribution']!r}); "
            "train with vec_env 'dummy' (rehab train --vec-env dummy), as RehabArm-v1's YAML entry does"
        )
    if config.vec_env == "batched":
        from agents.vec_env import BatchedRehabArm

        venv = BatchedRehabArm(n_envs, threads=threads, **config.env_kwargs)
    else:
        kwargs = config.env_kwargs
        venv = DummyVecEnv([lambda: RehabArmEnv(**kwargs)] * n_envs)
    venv.seed(seed)
    venv = VecMonitor(TimedVecEnv(venv), filename=str(log_dir / "train") if log_dir else None)
    if config.normalize is not None:
        venv = VecNormalize(venv, **config.normalize)
    return venv


class SaveVecNormalizeOnBest(BaseCallback):
    """With EvalCallback's ``callback_on_new_best``: save ``best_vecnormalize.pkl`` beside
    ``best_model.zip`` so the best model is always paired with its own statistics."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        venv = self.model.get_vec_normalize_env()
        if venv is not None:
            venv.save(str(self.path))
        return True


def _timed(venv: VecEnv) -> TimedVecEnv:
    """The :class:`TimedVecEnv` inside ``venv``'s wrappers."""
    while not isinstance(venv, TimedVecEnv):
        venv = venv.venv  # type: ignore[attr-defined]
    return venv


#: Files a run folder of :func:`train` holds; a folder with none of them is not cleared.
RUN_FILES = ("config.json", "model.zip", "vecnormalize.pkl", "evaluations.npz", "best_model.zip", "tb")


def prepare_run_folder(out: Path, overwrite: bool = False) -> None:
    """Make ``out`` an empty folder for a new run. A non-empty ``out`` is refused (a new
    run's files would mix with an old run's best model and evaluations) unless
    ``overwrite``, which clears it, and only if it is a run folder (holds one of
    :data:`RUN_FILES`): anything else is refused even then, so nothing is deleted by mistake."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"the run folder {out} is a file; give another --model-dir")
    held = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if held and not overwrite:
        shown = ", ".join(held[:5]) + (f" and {len(held) - 5} more" if len(held) > 5 else "")
        raise ValueError(
            f"the run folder {out} is not empty ({shown}); give --overwrite to clear it "
            "(overwrite=True in Python), or another --model-dir"
        )
    if held:
        if not set(held) & set(RUN_FILES):
            raise ValueError(
                f"{out} holds files but no run of `rehab train` ({', '.join(RUN_FILES)}); "
                "not clearing it: give another --model-dir"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def train(
    config: TrainConfig,
    out: Path,
    progress_bar: bool = True,
    verbose: int = 0,
    threads: int = 2,
    overwrite: bool = False,
) -> Path:
    """Train, save everything into ``out``, return the path of ``model.zip``.

    ``out`` must be empty or absent; ``overwrite`` clears an earlier run there first
    (:func:`prepare_run_folder`). ``threads``: physics threads of the batched arms (2, this
    machine's cores; 1 where several runs share the cores, as in a training sweep's pool).
    Speed only: the trained weights do not depend on it."""
    prepare_run_folder(out, overwrite)
    torch.set_num_threads(1)
    venv = make_env(config, config.seed, config.n_envs, out, threads)
    callback, eval_env = None, None
    if config.eval_freq:
        eval_env = make_env(config, config.seed + EVAL_SEED_OFFSET, config.eval_episodes, None, threads)
        if isinstance(venv, VecNormalize):
            assert isinstance(eval_env, VecNormalize)  # same config.normalize as venv
            eval_env.training, eval_env.norm_reward = False, False
            eval_env.obs_rms = venv.obs_rms  # share the statistics
        on_best = (
            SaveVecNormalizeOnBest(out / "best_vecnormalize.pkl") if isinstance(venv, VecNormalize) else None
        )
        callback = TimedEvalCallback(
            eval_env,
            n_eval_episodes=config.eval_episodes,
            eval_freq=max(config.eval_freq // config.n_envs, 1),
            best_model_save_path=str(out),
            log_path=str(out),
            deterministic=True,
            verbose=verbose,
            callback_on_new_best=on_best,
        )
    model = ALGORITHMS[config.algo](
        config.policy,
        venv,
        seed=config.seed,
        verbose=verbose,
        tensorboard_log=str(out / "tb"),
        device="cpu",
        **config.algo_kwargs,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=config.n_timesteps, callback=callback, progress_bar=progress_bar)
    wall = time.perf_counter() - start
    model.save(out / "model.zip")
    if isinstance(venv, VecNormalize):
        venv.save(str(out / "vecnormalize.pkl"))
    timed = _timed(venv)
    eval_seconds = callback.seconds if callback is not None else 0.0
    meta: dict[str, Any] = {
        "config": config.to_dict(),
        "wall_seconds": wall,
        "steps_per_second": config.n_timesteps / wall,
        # where the time went: stepping the training arms, evaluating, the rest (the
        # algorithm: policy inference, gradient steps, buffers)
        "env_seconds": timed.seconds,
        "eval_seconds": eval_seconds,
        "learning_seconds": wall - timed.seconds - eval_seconds,
    }
    (out / "config.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    venv.close()
    if eval_env is not None:
        eval_env.close()
    return out / "model.zip"
