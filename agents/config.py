"""Training configuration: hyperparameters in rl_zoo3's YAML layout, keyed by env id."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rehab_env import ENV_ID

ALGOS = ("sac", "ppo")
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"
#: keys of the YAML that configure the run rather than the algorithm
RUN_KEYS = ("n_timesteps", "policy", "normalize", "env_kwargs", "n_envs")


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs, saved beside the model as ``config.json``.

    Attributes:
        algo: ``sac`` or ``ppo``.
        seed: the run's seed (training people are drawn from it).
        n_timesteps: environment steps.
        n_envs: parallel environments (``DummyVecEnv``).
        normalize: VecNormalize keyword arguments, or None for none.
        env_kwargs: keyword arguments of :class:`rehab_env.env.RehabArmEnv`.
        algo_kwargs: keyword arguments of the stable-baselines3 algorithm.
        eval_freq: evaluate every this many steps (per env); eval_episodes: on that many people.
    """

    algo: str
    seed: int = 0
    n_timesteps: int = 30000
    n_envs: int = 1
    policy: str = "MlpPolicy"
    normalize: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 5000
    eval_episodes: int = 10

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def load_hyperparams(algo: str, path: Path | None = None, env_id: str = ENV_ID) -> dict[str, Any]:
    """The YAML entry for ``env_id`` in ``hyperparams/<algo>.yml``."""
    if algo not in ALGOS:
        raise ValueError(f"algo {algo!r} is not supported; choose one of {ALGOS}")
    path = path or HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.exists():
        raise ValueError(f"hyperparameter file {path} does not exist")
    data = yaml.safe_load(path.read_text())
    if env_id not in data:
        raise ValueError(f"{path} has no entry for {env_id!r} (keys: {sorted(data)})")
    return dict(data[env_id])


def config_from_hyperparams(
    algo: str,
    seed: int = 0,
    n_timesteps: int | None = None,
    overrides: dict[str, Any] | None = None,
    path: Path | None = None,
) -> TrainConfig:
    """Build a :class:`TrainConfig` from the YAML (rl_zoo3 semantics for ``normalize``)."""
    hp = load_hyperparams(algo, path)
    normalize = hp.get("normalize", False)
    if isinstance(normalize, str):
        normalize = eval(normalize)  # noqa: S307 - rl_zoo3's syntax, our own file
    elif normalize is True:
        normalize = {}
    env_kwargs = dict(hp.get("env_kwargs") or {})
    env_kwargs.update((overrides or {}).get("env_kwargs", {}))
    algo_kwargs = {k: v for k, v in hp.items() if k not in RUN_KEYS}
    if isinstance(algo_kwargs.get("policy_kwargs"), str):
        algo_kwargs["policy_kwargs"] = eval(algo_kwargs["policy_kwargs"])  # noqa: S307
    return TrainConfig(
        algo=algo,
        seed=seed,
        n_timesteps=int(n_timesteps or hp.get("n_timesteps", 30000)),
        n_envs=int(hp.get("n_envs", 1)),
        policy=hp.get("policy", "MlpPolicy"),
        normalize=normalize or None,
        env_kwargs=env_kwargs,
        algo_kwargs=algo_kwargs,
    )
