"""A trained stable-baselines3 model behind the shared policy interface.

:class:`SB3Policy` loads a run directory of either layout (:func:`agents.runs.find_run`):
``rehab train``'s (``config.json``) or rl_zoo3's (``<ENV>.zip``, ``<ENV>/args.yml``,
``<ENV>/config.yml``, ``<ENV>/vecnormalize.pkl``), reading an rl_zoo3 run as
``rl_zoo3.enjoy`` does: the algorithm from ``args.yml``, ``env_kwargs`` from ``config.yml``
unless ``args.yml`` has its own (``--env-kwargs``), the statistics from its pkl.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.utils import ConstantSchedule

from agents.config import ALGOS
from agents.runs import RunFiles, find_run
from controllers.observation import OBSERVATIONS
from rehab_env import ENV_ID

#: The one algorithm table (training and loading); its keys are ``agents.config.ALGOS``
#: (which the CLI reads without importing stable-baselines3).
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"sac": SAC, "ppo": PPO}
if tuple(ALGORITHMS) != ALGOS:
    raise RuntimeError(f"agents.config.ALGOS {ALGOS} must list ALGORITHMS' keys {tuple(ALGORITHMS)}")

#: rl_zoo3 hyperparameters that change what the model sees; a raw-observation policy cannot
#: reproduce them, so a run trained with one is refused.
ZOO_OBSERVATION_WRAPPERS = ("env_wrapper", "vec_env_wrapper", "frame_stack")
OFF_POLICY = ("sac",)


class _ZooYamlLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads what rl_zoo3's ``yaml.dump`` writes into
    ``args.yml``/``config.yml`` (an ``OrderedDict``, tuples) and nothing else."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[Any, Any]:
    assert isinstance(node, yaml.SequenceNode)
    (pairs,) = loader.construct_sequence(node, deep=True)
    return dict(pairs)


def _tuple(loader: yaml.SafeLoader, node: yaml.Node) -> tuple[Any, ...]:
    assert isinstance(node, yaml.SequenceNode)
    return tuple(loader.construct_sequence(node, deep=True))


_ZooYamlLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)
_ZooYamlLoader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)


def read_zoo_yaml(path: Path) -> dict[str, Any]:
    """An rl_zoo3 ``args.yml`` or ``config.yml`` as a dict (``{}`` if absent)."""
    if not path.is_file():
        return {}
    try:
        data = yaml.load(path.read_text(), Loader=_ZooYamlLoader)
    except yaml.YAMLError as exc:
        raise ValueError(f"cannot read rl_zoo3 file {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"rl_zoo3 file {path} is not a mapping")
    return data


def _zoo_settings(run: RunFiles) -> tuple[str, dict[str, Any], bool]:
    """(algo, env_kwargs, normalize) of an rl_zoo3 run, read as ``rl_zoo3.enjoy`` reads them."""
    assert run.params is not None
    args = read_zoo_yaml(run.params / "args.yml")
    config = read_zoo_yaml(run.params / "config.yml")
    algo, env = args.get("algo"), args.get("env")
    if env != ENV_ID:
        raise ValueError(f"{run.directory} is an rl_zoo3 run of env {env!r}, not {ENV_ID!r}")
    if algo not in ALGORITHMS:
        raise ValueError(
            f"{run.directory} is an rl_zoo3 run of algo {algo!r}; SB3Policy loads {sorted(ALGORITHMS)}"
        )
    if wrappers := [k for k in ZOO_OBSERVATION_WRAPPERS if config.get(k)]:
        raise ValueError(
            f"{run.directory} was trained with rl_zoo3 {wrappers} (in config.yml), which change the "
            "observations; SB3Policy acts on the environment's raw observations"
        )
    env_kwargs = dict(config.get("env_kwargs") or {})
    if args.get("env_kwargs") is not None:  # --env-kwargs replaced the YAML's (rl_zoo3/enjoy.py)
        env_kwargs = dict(args["env_kwargs"])
    return str(algo), env_kwargs, bool(config.get("normalize", False))


class SB3Policy:
    """Load a trained model and act deterministically on raw observations, normalising them
    as in training.

    Either layout of :func:`agents.runs.find_run`: a ``rehab train`` run (``model.zip``
    + ``vecnormalize.pkl`` and ``config.json`` beside it) or an rl_zoo3 run folder
    (``logs/<algo>/rehab_env-RehabArm-v0_<n>``: ``rehab_env-RehabArm-v0.zip`` and
    ``rehab_env-RehabArm-v0/{args,config}.yml`` + ``vecnormalize.pkl``).

    Only load files you produced: model zips and VecNormalize files are pickles.

    Args:
        model_dir: a run directory written by :func:`agents.train.train` or by ``rl_zoo3 train``.
        model_file: ``model.zip`` (final; rl_zoo3's ``<ENV>.zip``), ``best_model.zip``
            (EvalCallback's best) or another zip of the run.

    Attributes:
        algo, env_kwargs: the run's algorithm and environment arguments.
        layout: ``"rehab"`` or ``"rl_zoo3"``; model_path: the zip loaded.
    """

    privileged = False

    def __init__(self, model_dir: str | Path, model_file: str = "model.zip") -> None:
        model_dir = Path(model_dir)
        run = find_run(model_dir, model_file)
        self.layout, self.model_path = run.layout, run.model
        if run.layout == "rehab":
            config = json.loads((run.directory / "config.json").read_text())["config"]
            self.algo, self.env_kwargs = config["algo"], config.get("env_kwargs", {})
            self.model = ALGORITHMS[self.algo].load(run.model, device="cpu")
        else:
            self.algo, self.env_kwargs, normalize = _zoo_settings(run)
            if normalize and not run.vecnormalize.exists():
                raise ValueError(
                    f"{run.vecnormalize.parent / 'config.yml'} says normalize but {run.vecnormalize} "
                    "is missing"
                )
            # as rl_zoo3/enjoy.py: no schedules to unpickle, no replay buffer to allocate
            custom = {
                "learning_rate": 0.0,
                "lr_schedule": ConstantSchedule(0.0),
                "clip_range": ConstantSchedule(0.0),
            }
            extra: dict[str, Any] = {"buffer_size": 1} if self.algo in OFF_POLICY else {}
            self.model = ALGORITHMS[self.algo].load(run.model, device="cpu", custom_objects=custom, **extra)
        self.obs_rms = None
        if run.vecnormalize.exists():
            with run.vecnormalize.open("rb") as f:
                vn = pickle.load(f)
            if vn.norm_obs:  # as VecNormalize.normalize_obs (norm_reward only: raw observations)
                self.obs_rms, self.clip_obs, self.epsilon = vn.obs_rms, vn.clip_obs, vn.epsilon
        self.name = f"{self.algo.upper()} ({run.directory.name})"
        #: the observation layout the model was trained on ("v0" or "v1", RehabArmEnv's argument)
        self.observation = str(self.env_kwargs.get("observation", "v0"))
        self.obs_size = OBSERVATIONS[self.observation][1]

    def reset(self, seed: int | None = None) -> None:
        """Stateless: nothing to reset."""

    def _normalize(self, obs: NDArray[np.float64]) -> NDArray[np.float32]:
        if self.obs_rms is None:
            return obs.astype(np.float32)
        z = (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def act(self, obs: ArrayLike) -> NDArray[np.float32]:
        """Deterministic action for one observation (obs_size,) or a batch (n, obs_size)."""
        o = np.asarray(obs, dtype=float)
        if o.shape[-1:] != (self.obs_size,):
            raise ValueError(
                f"{self.name} was trained on observation {self.observation!r}: it takes {self.obs_size} "
                f"entries in the last axis, got shape {o.shape} (run it in "
                f"RehabArmEnv(observation={self.observation!r}))"
            )
        action, _ = self.model.predict(self._normalize(o), deterministic=True)
        return np.asarray(action, dtype=np.float32)

    def predict(
        self, observation: ArrayLike, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[NDArray[np.float32], Any]:
        """stable-baselines3's ``predict`` signature (always deterministic here)."""
        return self.act(observation), state
