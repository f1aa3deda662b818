"""Training configuration: hyperparameters in rl_zoo3's YAML layout, keyed by env id."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rehab_env import ENV_ID

ALGOS = ("sac", "ppo")
#: The shipped YAMLs, package data of ``agents`` (a non-editable install has them too); the
#: repository's ``hyperparams/`` (rl_zoo3's ``--conf-file``) is a link to this folder.
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: keys of the YAML that configure the run rather than the algorithm
RUN_KEYS = ("n_timesteps", "policy", "normalize", "env_kwargs", "n_envs", "vec_env")
#: How the training environments are stepped: ``batched`` is
#: :class:`agents.vec_env.BatchedRehabArm` (compiled chain, batched physics; the same
#: numbers as ``dummy``, N single environments in SB3's ``DummyVecEnv``, a test).
VEC_ENVS = ("batched", "dummy")


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs, saved beside the model as ``config.json``.

    Attributes:
        algo: ``sac`` or ``ppo``.
        seed: the run's seed (training people are drawn from it).
        n_timesteps: environment steps.
        n_envs: parallel environments (arms of the batch).
        vec_env: ``batched`` (:class:`agents.vec_env.BatchedRehabArm`, default) or
            ``dummy`` (SB3's ``DummyVecEnv`` of single environments); see ``VEC_ENVS``.
        normalize: VecNormalize keyword arguments, or None for none.
        env_kwargs: keyword arguments of :class:`rehab_env.env.RehabArmEnv`.
        algo_kwargs: keyword arguments of the stable-baselines3 algorithm.
        eval_freq: evaluate every this many environment steps (all arms together; 0: never).
        eval_episodes: evaluate on that many people (episodes), stepped as one batch.
    """

    algo: str
    seed: int = 0
    n_timesteps: int = 30000
    n_envs: int = 1
    vec_env: str = "batched"
    policy: str = "MlpPolicy"
    normalize: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 5000
    eval_episodes: int = 10

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo {self.algo!r} is not supported; choose one of {ALGOS}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env {self.vec_env!r} is not one of {VEC_ENVS}")
        for name in ("n_timesteps", "n_envs", "eval_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if isinstance(self.eval_freq, bool) or not isinstance(self.eval_freq, int) or self.eval_freq < 0:
            raise ValueError(f"eval_freq must be a non-negative integer (0: never), got {self.eval_freq!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def load_hyperparams(algo: str, path: Path | None = None, env_id: str = ENV_ID) -> dict[str, Any]:
    """The YAML entry for ``env_id`` in ``path`` (default: the shipped
    ``agents/hyperparams/<algo>.yml``); ``ValueError`` naming the file for a missing file,
    bad YAML or no entry."""
    if algo not in ALGOS:
        raise ValueError(f"algo {algo!r} is not supported; choose one of {ALGOS}")
    path = path or HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        raise ValueError(f"hyperparameter file {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"hyperparameter file {path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"hyperparameter file {path} must map env ids to settings (rl_zoo3's layout), "
            f"got {type(data).__name__}"
        )
    if env_id not in data:
        raise ValueError(f"{path} has no entry for {env_id!r} (keys: {sorted(data)})")
    return dict(data[env_id])


def scaled_to(algo: str, algo_kwargs: dict[str, Any], yaml_envs: int, n_envs: int) -> dict[str, Any]:
    """The YAML's algorithm settings for ``n_envs`` arms instead of the YAML's ``yaml_envs``,
    keeping what the batch size changes: PPO's rollout (``n_steps`` x arms) and SAC's
    gradient steps per transition (``gradient_steps`` / (``train_freq`` x arms))."""
    kw = dict(algo_kwargs)
    if algo == "ppo":
        rollout = int(kw.get("n_steps", 2048)) * yaml_envs
        kw["n_steps"] = max(rollout // n_envs, 1)
        kw["batch_size"] = min(int(kw.get("batch_size", 64)), kw["n_steps"] * n_envs)
    else:
        freq = kw.get("train_freq", 1)
        if not isinstance(freq, int):
            return kw  # (n, "episode") schedules: left as they are
        ratio = int(kw.get("gradient_steps", 1)) / (freq * yaml_envs)  # gradient steps per transition
        steps = ratio * n_envs
        if steps >= 1:
            kw["train_freq"], kw["gradient_steps"] = 1, int(round(steps))
        else:
            kw["train_freq"], kw["gradient_steps"] = int(round(1 / steps)), 1
    return kw


def config_from_hyperparams(
    algo: str,
    seed: int = 0,
    n_timesteps: int | None = None,
    n_envs: int | None = None,
    overrides: dict[str, Any] | None = None,
    path: Path | None = None,
    env_id: str = ENV_ID,
) -> TrainConfig:
    """Build a :class:`TrainConfig` from the YAML's entry for ``env_id`` (rl_zoo3 semantics
    for ``normalize``; ``vec_env`` ``dummy`` where the env draws a task per episode, which
    the batched arms, sharing one plan, cannot, else ``batched``); ``n_envs`` other than the
    YAML's scales the settings that depend on it (:func:`scaled_to`)."""
    hp = load_hyperparams(algo, path, env_id)
    normalize = hp.get("normalize", False)
    if isinstance(normalize, str):
        normalize = eval(normalize)
    elif normalize is True:
        normalize = {}
    env_kwargs = dict(hp.get("env_kwargs") or {})
    env_kwargs.update((overrides or {}).get("env_kwargs", {}))
    algo_kwargs = {k: v for k, v in hp.items() if k not in RUN_KEYS}
    if isinstance(algo_kwargs.get("policy_kwargs"), str):
        algo_kwargs["policy_kwargs"] = eval(algo_kwargs["policy_kwargs"])
    yaml_envs = int(hp.get("n_envs", 1))
    if n_envs is not None and n_envs != yaml_envs:  # keep what the YAML means at N arms
        algo_kwargs = scaled_to(algo, algo_kwargs, yaml_envs, int(n_envs))
    return TrainConfig(
        algo=algo,
        seed=seed,
        n_timesteps=int(n_timesteps or hp.get("n_timesteps", 30000)),
        n_envs=yaml_envs if n_envs is None else int(n_envs),
        policy=hp.get("policy", "MlpPolicy"),
        normalize=normalize or None,
        env_kwargs=env_kwargs,
        algo_kwargs=algo_kwargs,
        vec_env="dummy" if env_kwargs.get("task_distribution") is not None else "batched",
    )
