"""A trained stable-baselines3 model behind the shared policy interface."""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm

from agents.config import ALGOS
from controllers.observation import OBS_SIZE

#: The one algorithm table (training and loading); its keys are ``agents.config.ALGOS``
#: (which the CLI reads without importing stable-baselines3).
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"sac": SAC, "ppo": PPO}
if tuple(ALGORITHMS) != ALGOS:
    raise RuntimeError(f"agents.config.ALGOS {ALGOS} must list ALGORITHMS' keys {tuple(ALGORITHMS)}")


class SB3Policy:
    """Load ``model.zip`` (+ ``vecnormalize.pkl`` and ``config.json`` beside it) and act
    deterministically on raw observations, normalising them as in training.

    Only load files you produced: model zips and VecNormalize files are pickles.

    Args:
        model_dir: a run directory written by :func:`agents.train.train`.
        model_file: ``model.zip`` (final) or ``best_model.zip`` (EvalCallback's best).
    """

    privileged = False

    def __init__(self, model_dir: str | Path, model_file: str = "model.zip") -> None:
        model_dir = Path(model_dir)
        path = model_dir / model_file
        if not path.exists():
            raise ValueError(f"no trained model at {path}; train one with `rehab train` first")
        config = json.loads((model_dir / "config.json").read_text())["config"]
        self.algo, self.env_kwargs = config["algo"], config.get("env_kwargs", {})
        self.model = ALGORITHMS[self.algo].load(path, device="cpu")
        self.obs_rms = None
        # the statistics saved with this model: best_model.zip pairs with best_vecnormalize.pkl
        norm_path = model_dir / (
            "best_vecnormalize.pkl" if model_file.startswith("best") else "vecnormalize.pkl"
        )
        if (
            model_file.startswith("best")
            and not norm_path.exists()
            and (model_dir / "vecnormalize.pkl").exists()
        ):
            raise ValueError(
                f"{path} has no best_vecnormalize.pkl beside it; use model.zip (its statistics are "
                "vecnormalize.pkl) or retrain with this version of agents.train"
            )
        if norm_path.exists():
            with norm_path.open("rb") as f:
                vn = pickle.load(f)  # noqa: S301 - our own file
            self.obs_rms, self.clip_obs, self.epsilon = vn.obs_rms, vn.clip_obs, vn.epsilon
        self.name = f"{self.algo.upper()} ({model_dir.name})"

    def reset(self, seed: int | None = None) -> None:
        """Stateless: nothing to reset."""

    def _normalize(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        if self.obs_rms is None:
            return obs.astype(np.float32)
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def act(self, obs: ArrayLike) -> NDArray[np.float32]:
        """Deterministic action for one observation (19,) or a batch (n, 19)."""
        o = np.asarray(obs, dtype=float)
        if o.shape[-1:] != (OBS_SIZE,):
            raise ValueError(
                f"observation must have {OBS_SIZE} entries in its last axis, got shape {o.shape}"
            )
        action, _ = self.model.predict(self._normalize(o), deterministic=True)
        return np.asarray(action, dtype=np.float32)

    def predict(
        self, observation: ArrayLike, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[NDArray[np.float32], Any]:
        """stable-baselines3's ``predict`` signature (always deterministic here)."""
        return self.act(observation), state
