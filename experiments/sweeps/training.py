"""Training sweeps: a grid of training runs (algorithm x seed x settings) -> run directories
and tidy Parquet rows, on a local process pool or as Ray tasks, resumable.

A spec is a YAML file with ``kind: training``; ``rehab sweep SPEC`` reads ``kind`` and
sends it here (evaluation sweeps of fixed policies, :mod:`experiments.sweeps.parameters`, have no
``kind``)::

    name: training
    kind: training
    grid:                          # lists: every combination is one training run
      algo: [sac, ppo]
      passivity_filter: [false, true]
      seed: [0, 1, 2, 3, 4]
    fixed:                         # one value for every run (optional)
      eval_people: 20
      hyperparams: {learning_rate: 1.0e-3}

Keys (grid or fixed; :data:`FIELDS`): ``algo`` (sac | ppo, required), ``seed``, ``n_envs`` and
``n_timesteps`` (default: the algorithm's ``hyperparams/<algo>.yml``; another ``n_envs`` scales
what depends on it, :func:`agents.config.scaled_to`), ``human_distribution`` (a name of
:data:`rehab_env.human.DISTRIBUTIONS`, the training people), ``passivity_filter``,
``eval_freq`` and ``eval_episodes`` (the periodic evaluation during training: the learning
curve; 0: none), ``eval_people`` (the final model's held-out in-distribution people, 1-30) and
``hyperparams``: a mapping of keys of the rl_zoo3-layout YAML (the algorithm's constructor
arguments, e.g. ``learning_rate``, ``batch_size``, ``gamma``, ``policy_kwargs`` as a mapping;
and ``normalize``: true/false or VecNormalize's arguments) that replace the YAML's values
after the scaling to ``n_envs``. In a grid, ``hyperparams`` is a list of such mappings.
Everything is checked before anything runs (:class:`experiments.sweeps.parameters.SpecError`).

A run's id is a hash of its settings and of the resolved :class:`agents.config.TrainConfig`
(so editing ``hyperparams/<algo>.yml`` makes new runs). Each run (:func:`execute`) trains
with :func:`agents.train.train`, then runs the final model (``model.zip``) and the paper's
adaptive law on the same held-out people with the same seeds (person ``i`` with seed ``i``,
as ``rehab compare`` and ``rehab evaluate``) in the environment it trained in (its passivity
filter), and returns its rows and its files. The law's rows are computed in every worker
(once per filter setting and number of people: they depend on nothing else, and are cached)
and stored beside the model's in each row (``law_<metric>``), so every row is paired.

Layout of ``OUT`` (the driver alone writes it, whatever the backend)::

    spec.yaml                     the spec (with kind: training): `rehab sweep summarize OUT`
    runs/<run_id>/                model.zip, vecnormalize.pkl, config.json (with the time
                                  split and the run's sweep settings), train.monitor.csv,
                                  evaluations.npz, best_model.zip, tb/
    runs/<run_id>.curve.parquet   the learning curve (:data:`CURVE_COLUMNS`)
    runs/<run_id>.parquet         the final rows (:data:`FINAL_COLUMNS`), written last

Crash safety: a worker trains into a scratch directory (``runs/.<run_id>.partial.*`` on the
local backend and on a local Ray; the node's temporary folder on a Ray cluster) and sends
the files back; the driver writes them to ``runs/.<run_id>.partial``, renames that to
``runs/<run_id>``, writes the curve, then the final rows (each atomically: a temporary file
and a rename). A run is done exactly when ``runs/<run_id>.parquet`` says ``ok``. A resume
deletes every partial directory and the directory and curve of every run that is not done,
and retrains those runs from scratch: there is no checkpoint resume (runs take minutes). A
run that raised is recorded as ``failed`` with its error and retried by the next resume.
One sweep per output directory at a time. The machinery (ids, resume, commits, the
backends, failures, signals) is :mod:`experiments.sweeps.engine`'s; this module holds what
is a training sweep's own: its spec, what one run computes, and how its runs are read.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
import os
import shutil
import socket
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from agents.config import ALGOS, config_from_hyperparams
from agents.registry import parse_policy
from experiments.evaluation import heldout
from experiments.evaluation.compare import METRICS
from experiments.evaluation.episodes import episode_metrics, run_policy_episode
from experiments.io import git_sha, versions, write_table
from experiments.stats import STOPS
from experiments.sweeps import engine, rl_stats
from experiments.sweeps.engine import SpecError, read_yaml, run_id
from rehab_env.env import RehabArmEnv
from rehab_env.human import DISTRIBUTIONS

KIND = "training"
FIELDS: dict[str, tuple[type[Any], ...]] = {
    "algo": (str,),
    "seed": (int,),
    "n_envs": (int,),
    "n_timesteps": (int,),
    "human_distribution": (str,),
    "passivity_filter": (bool,),
    "eval_freq": (int,),
    "eval_episodes": (int,),
    "eval_people": (int,),
    "hyperparams": (dict,),
}
#: A run's settings where the spec leaves them out (None: the algorithm's YAML).
DEFAULTS: dict[str, Any] = {
    "seed": 0,
    "n_envs": None,
    "n_timesteps": None,
    "human_distribution": "train",
    "passivity_filter": False,
    "eval_freq": 5000,
    "eval_episodes": 10,
    "eval_people": 20,
    "hyperparams": {},
}
#: Constructor arguments that are not hyperparameters (the trainer sets them) or that a
#: YAML cannot express (classes, objects).
NOT_HYPERPARAMS = ("self", "policy", "env", "seed", "verbose", "tensorboard_log", "device",
                   "_init_setup_model", "action_noise", "replay_buffer_class", "replay_buffer_kwargs",
                   "rollout_buffer_class", "rollout_buffer_kwargs")  # fmt: skip
#: The final rows' columns, in order; one row per (run, held-out person). The metrics are
#: :data:`experiments.evaluation.compare.METRICS` plus the rest of
#: :func:`experiments.evaluation.episodes.episode_metrics`.
FINAL_KEYS = ("run_id", "status", "error", "algo", "seed", "passivity_filter", "n_envs", "n_timesteps",
              "human_distribution", "eval_freq", "eval_episodes", "eval_people", "hyperparams", "algo_kwargs",
              "config_label", "person", "group", "person_seed")  # fmt: skip
TIMING = ("wall_s", "train_s", "env_s", "eval_s", "learning_s", "final_eval_s", "steps_per_s")
#: Columns that differ between identical runs (time, machine); everything else is bit for bit.
VOLATILE = (*TIMING, "host")
PROVENANCE = ("host", "git_sha", "versions", "code_version")
CURVE_COLUMNS = ("run_id", "config_label", "algo", "seed", "passivity_filter", "timesteps",
                 "eval_reward_mean", "episode", "eval_reward", "episode_length")  # fmt: skip
MODEL_FILE = "model.zip"  # the final model (its vecnormalize.pkl belongs to it), as rehab compare


def metric_names() -> tuple[str, ...]:
    """The metrics of a final row: ``rehab compare``'s first, then the rest of episode_metrics,
    the safety monitor's last: ``safety_stops`` (1 if it stopped the episode) and
    ``stop_time`` (s; NaN if not). A stopped episode's ``mean_reward`` includes the stop penalty."""
    rest = ("max_reward", "at_k_min", "at_k_max", "mean_robot_stiffness", STOPS, "stop_time")
    return (*METRICS, *rest)


def final_columns() -> tuple[str, ...]:
    """The final rows' columns, in order: settings, model metrics, law metrics, timing, provenance."""
    metrics = metric_names()
    return (*FINAL_KEYS, *metrics, *(f"law_{m}" for m in metrics), *TIMING, *PROVENANCE)


# ---------------------------------------------------------------------------- the spec
def spec_kind(path: str | Path) -> str | None:
    """The spec's ``kind`` (``'training'``), or None for an evaluation sweep (no ``kind``)."""
    path = Path(path)
    if not path.exists():
        raise SpecError(f"sweep spec {path} does not exist")
    data = read_yaml(path)
    kind = data.get("kind") if isinstance(data, dict) else None
    if kind is not None and kind != KIND:
        raise SpecError(
            f"{path}: kind = {kind!r} is unknown; use kind: {KIND} for a training sweep, or leave "
            "kind out for an evaluation sweep of fixed policies"
        )
    return kind


@dataclass(frozen=True)
class TrainingSpec:
    name: str
    grid: dict[str, list[Any]]
    fixed: dict[str, Any]

    def runs(self) -> list[dict[str, Any]]:
        """Every run's settings (n_envs, n_timesteps resolved), in grid order, each with its
        ``run_id`` and ``config_label``."""
        keys = list(self.grid)
        out = []
        for cfg in engine.combinations(self.grid, self.fixed, DEFAULTS):
            config = train_config(cfg)
            cfg.update(n_envs=config.n_envs, n_timesteps=config.n_timesteps)
            rid = run_id({**cfg, "train_config": config.to_dict()})
            out.append({"run_id": rid, **cfg, "config_label": config_label(cfg, keys)})
        return out


def config_label(cfg: dict[str, Any], grid_keys: list[str]) -> str:
    """A readable name of a run's configuration without its seed: ``sac, filter on`` and
    ``key=value`` for every other axis of the grid (hyperparameters by name)."""
    parts = [str(cfg["algo"]), f"filter {'on' if cfg['passivity_filter'] else 'off'}"]
    for key in grid_keys:
        if key in ("algo", "passivity_filter", "seed"):
            continue
        if key == "hyperparams":
            parts += [f"{k}={v}" for k, v in sorted(cfg[key].items())] or ["YAML hyperparams"]
        else:
            parts.append(f"{key}={cfg[key]}")
    return ", ".join(parts)


def train_config(cfg: dict[str, Any]) -> Any:
    """The run's :class:`agents.config.TrainConfig`: the algorithm's YAML, scaled to
    ``n_envs``, the run's environment, evaluation and hyperparameter overrides on top."""
    env = {"human_distribution": cfg["human_distribution"], "passivity_filter": cfg["passivity_filter"]}
    config = config_from_hyperparams(
        cfg["algo"],
        seed=cfg["seed"],
        n_timesteps=cfg["n_timesteps"],
        n_envs=cfg["n_envs"],
        overrides={"env_kwargs": env},
    )
    hp = dict(cfg["hyperparams"])
    for key in ("policy_kwargs", "normalize"):
        if isinstance(hp.get(key), str):
            hp[key] = _literal(key, hp[key], "hyperparams")
    defaults = hyperparam_defaults(cfg["algo"])
    for key, value in hp.items():  # 1e5 for an int hyperparameter: the int
        if isinstance(defaults.get(key), int) and not isinstance(defaults[key], bool):
            if isinstance(value, float) and value.is_integer():
                hp[key] = int(value)
    if isinstance(hp.get("train_freq"), list):  # YAML's [4, episode] -> SB3's (4, "episode")
        hp["train_freq"] = tuple(hp["train_freq"])
    normalize = config.normalize
    if "normalize" in hp:
        value = hp.pop("normalize")
        normalize = (dict(value) if isinstance(value, dict) else {}) if value else None
    return dataclasses.replace(
        config,
        algo_kwargs={**config.algo_kwargs, **hp},
        normalize=normalize,
        eval_freq=cfg["eval_freq"],
        eval_episodes=cfg["eval_episodes"],
    )


def hyperparam_defaults(algo: str) -> dict[str, Any]:
    """The hyperparameters a spec may set for ``algo`` -> the constructor's default."""
    from agents.policy import ALGORITHMS  # stable-baselines3: the optional 'rl' extra

    params = inspect.signature(ALGORITHMS[algo].__init__).parameters
    names = {k: p.default for k, p in params.items() if k not in NOT_HYPERPARAMS}
    return {**names, "normalize": False}


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_hyperparam(algo: str, key: str, value: Any, where: str) -> None:
    allowed = hyperparam_defaults(algo)
    if key not in allowed:
        raise SpecError(
            f"{where}.hyperparams.{key} is not a hyperparameter of {algo.upper()}; its keys are "
            f"{sorted(allowed)} (run settings such as n_envs, n_timesteps, passivity_filter are "
            "top-level keys of grid/fixed)"
        )
    default = allowed[key]
    if key in ("policy_kwargs", "normalize") and isinstance(value, str):
        value = _literal(key, value, where)  # rl_zoo3's string form, as hyperparams/*.yml write it
    if key == "policy_kwargs":
        ok, want = isinstance(value, dict), "a mapping (e.g. {net_arch: [64, 64]})"
    elif key == "normalize":
        ok, want = isinstance(value, (bool, dict)), "true, false or a mapping of VecNormalize arguments"
    elif key == "train_freq":
        pair = isinstance(value, list) and len(value) == 2 and isinstance(value[0], int)
        pair = pair and value[1] in ("step", "episode")
        ok, want = (
            (isinstance(value, int) and not isinstance(value, bool)) or pair,
            "an int or [n, 'step'|'episode']",
        )
    elif isinstance(default, bool):
        ok, want = isinstance(value, bool), "true or false"
    elif isinstance(default, int):
        integral = isinstance(value, float) and value.is_integer()  # 1e5 in YAML 1.2
        ok, want = (isinstance(value, int) and not isinstance(value, bool)) or integral, "an int"
    elif isinstance(default, float):
        ok, want = _number(value), "a number"
    elif isinstance(default, str):
        ok, want = isinstance(value, str) or _number(value), f"a number or a string such as {default!r}"
    else:
        ok, want = True, ""
    if not ok:
        raise SpecError(
            f"{where}.hyperparams.{key} = {value!r} has type {type(value).__name__}; "
            f"{algo.upper()} expects {want}"
        )


def _literal(key: str, text: str, where: str) -> Any:
    """rl_zoo3's string form of a mapping (``"dict(net_arch=[64, 64])"``,
    ``"{'norm_obs': True}"``), evaluated as :func:`agents.config.config_from_hyperparams`
    does; a string that does not evaluate is a :class:`SpecError`."""
    import torch  # optional: the 'rl' extra (policy_kwargs may name torch.nn classes)

    try:
        return eval(text, {"dict": dict, "nn": torch.nn})
    except Exception as exc:
        raise SpecError(f"{where}.hyperparams.{key} = {text!r} does not evaluate: {exc}") from exc


def _normalised(key: str, value: Any, where: str) -> Any:
    """``value`` checked against :data:`FIELDS`; an integral float (``2e4``) for an int key
    becomes the int, so ``20000`` and ``2e4`` are the same run."""
    if key not in FIELDS:
        raise SpecError(f"unknown key {key!r} in {where}; valid keys are {sorted(FIELDS)}")
    types = FIELDS[key]
    if int in types and isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) and bool not in types or not isinstance(value, types):
        raise SpecError(
            f"{where}.{key} = {value!r} has type {type(value).__name__}; expected "
            f"{' or '.join('a mapping' if t is dict else t.__name__ for t in types)}"
        )
    _check_named(key, value, where)
    return value


def _check_named(key: str, value: Any, where: str) -> None:
    """Names and ranges: the algorithm, the training people, counts and the evaluation."""
    people = heldout.GROUPS["in_distribution"][1]
    if key == "algo" and value not in ALGOS:
        raise SpecError(f"{where}.algo = {value!r} is unknown; the algorithms are {list(ALGOS)}")
    if key == "human_distribution" and value not in DISTRIBUTIONS:
        raise SpecError(
            f"{where}.human_distribution = {value!r} is unknown; presets are {sorted(DISTRIBUTIONS)}"
        )
    if key == "eval_people" and not 1 <= value <= people:
        raise SpecError(
            f"{where}.eval_people = {value} must be in [1, {people}] (the in-distribution held-out people)"
        )
    if key in ("n_envs", "n_timesteps", "eval_episodes") and value < 1:
        raise SpecError(f"{where}.{key} = {value} must be a positive integer")
    if key == "eval_freq" and value < 0:
        raise SpecError(f"{where}.eval_freq = {value} must be >= 0 (0: no evaluation during training)")


def _check_run(cfg: dict[str, Any], where: str) -> None:
    """Cross-field checks of one run: its hyperparameters (from ``where``: grid or fixed)
    against its algorithm, and the training configuration they make."""
    for key, value in cfg["hyperparams"].items():
        _check_hyperparam(cfg["algo"], key, value, where)
    try:
        train_config(cfg)
    except (ValueError, TypeError) as exc:
        raise SpecError(f"run {cfg['algo']} seed {cfg['seed']}: {exc}") from exc


def load_spec(path: str | Path) -> TrainingSpec:
    """Parse and validate a training spec; every problem raises :class:`SpecError` naming it."""
    path = Path(path)
    if spec_kind(path) != KIND:
        raise SpecError(f"{path} is not a training sweep: add 'kind: {KIND}'")
    data = read_yaml(path)
    grid, fixed = engine.read_grid(data, ("name", "kind", "grid", "fixed"), _normalised)
    if "algo" not in grid and "algo" not in fixed:
        raise SpecError("a training spec needs 'algo' (sac or ppo) in grid or fixed")
    spec = TrainingSpec(str(data.get("name", path.stem)), grid, fixed)
    where = "grid" if "hyperparams" in grid else "fixed"
    for cfg in engine.combinations(grid, fixed, DEFAULTS):
        _check_run(cfg, where)
    check_seed_streams(spec.runs())
    return spec


def seed_streams(run: dict[str, Any]) -> set[int]:
    """The environment seeds a run draws its people from: training arm ``i`` is seeded
    ``seed + i`` (``n_envs`` arms), the evaluation arms during training ``seed +
    EVAL_SEED_OFFSET + i`` (``eval_episodes`` arms; :func:`agents.train.train`)."""
    from agents.train import EVAL_SEED_OFFSET  # stable-baselines3 and torch: the optional 'rl' extra

    s = int(run["seed"])
    train = range(s, s + int(run["n_envs"]))
    evaluation = range(s + EVAL_SEED_OFFSET, s + EVAL_SEED_OFFSET + int(run["eval_episodes"]))
    return {*train, *evaluation}


def check_seed_streams(runs: list[dict[str, Any]]) -> None:
    """Seeds that are replicates must not share people: two seeds whose arms' streams
    overlap (seeds 0 and 1 on 64 arms share 63 of them) train on the same people in shifted
    arm slots, and statistics over seeds would count one sample as several. Raises
    :class:`SpecError` naming the two seeds and the spacing that fixes it."""
    streams: dict[int, set[int]] = {}
    for run in runs:
        streams.setdefault(int(run["seed"]), set()).update(seed_streams(run))
    seeds = sorted(streams)
    for i, a in enumerate(seeds):
        for b in seeds[i + 1 :]:
            if shared := streams[a] & streams[b]:
                width = max(int(r["n_envs"]) for r in runs)
                raise SpecError(
                    f"seeds {a} and {b} share {len(shared)} environment seed stream(s) (arm i of a run "
                    f"is seeded seed + i, and these runs have up to {width} arms), so their people "
                    f"are the same: space the seeds at least {width} apart, e.g. "
                    f"{[k * 1000 for k in range(len(seeds))]}"
                )


# ---------------------------------------------------------------------------- one run
def _init_threads() -> None:
    """One thread per run: torch, OpenMP, MKL (a worker is one core)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"
    import torch  # optional: the 'rl' extra

    torch.set_num_threads(1)


def heldout_people(n: int) -> list[dict[str, Any]]:
    """The first ``n`` in-distribution held-out people (:mod:`experiments.evaluation.heldout`)."""
    return [p for p in heldout.load() if p["group"] == "in_distribution"][:n]


def person_metrics(
    policy: str, env_kwargs: dict[str, Any], people: list[dict[str, Any]]
) -> list[dict[str, Any]]:
    """``policy`` (a name of :mod:`agents.registry`) on each person, person ``i`` with seed
    ``i`` in a fresh ``RehabArmEnv(**env_kwargs)``, as ``rehab compare``: one dict per person."""
    spec = parse_policy(policy)
    model = spec.build(None, MODEL_FILE) if spec.kind == "model" else None
    rows = []
    for i, person in enumerate(people):
        env = RehabArmEnv(**{**env_kwargs, **spec.env_kwargs})
        pol = model if model is not None else spec.build(env)
        df = run_policy_episode(env, pol, i, {"human": person["profile"]})
        rows.append(
            {
                "person": person["id"],
                "group": person["group"],
                "person_seed": i,
                **episode_metrics(df, env.k_min, env.k_max),
            }
        )
    return rows


@functools.lru_cache(maxsize=8)
def law_metrics(passivity_filter: bool, people: int) -> tuple[dict[str, Any], ...]:
    """The paper's adaptive law on the first ``people`` held-out people (cached per worker:
    it depends on nothing else, and is deterministic)."""
    return tuple(person_metrics("adaptive", {"passivity_filter": passivity_filter}, heldout_people(people)))


def curve_rows(cfg: dict[str, Any], run_dir: Path) -> pd.DataFrame:
    """The learning curve from EvalCallback's ``evaluations.npz``: one row per evaluation and
    episode (``eval_reward``: the episode's return, eq. 8 summed over its steps)."""
    path = run_dir / "evaluations.npz"
    rows = []
    if path.exists():
        ev = np.load(path)
        for j, t in enumerate(ev["timesteps"]):
            mean = float(np.mean(ev["results"][j]))
            for e, (r, n) in enumerate(zip(ev["results"][j], ev["ep_lengths"][j], strict=True)):
                rows.append(
                    {
                        **{k: cfg[k] for k in CURVE_COLUMNS[:5]},
                        "timesteps": int(t),
                        "eval_reward_mean": mean,
                        "episode": e,
                        "eval_reward": float(r),
                        "episode_length": int(n),
                    }
                )
    return pd.DataFrame(rows, columns=list(CURVE_COLUMNS))


def _base(cfg: dict[str, Any]) -> dict[str, Any]:
    """The run's settings as row values (mappings as sorted JSON)."""
    return {
        k: json.dumps(cfg[k], sort_keys=True) if k == "hyperparams" else cfg[k]
        for k in FINAL_KEYS
        if k in cfg
    }


@functools.lru_cache(maxsize=1)
def _provenance() -> dict[str, str]:
    """The worker's host, the checkout's commit, the package versions and the code version
    (:func:`engine.code_version`; cached per worker)."""
    sha = git_sha()
    return {
        "host": socket.gethostname(),
        "git_sha": sha,
        "versions": json.dumps(versions(), sort_keys=True),
        "code_version": engine.code_version(sha),
    }


def _final_rows(cfg: dict[str, Any], run_dir: Path) -> pd.DataFrame:
    """The ``ok`` rows of a run trained into ``run_dir``: the model and the law on each person."""
    config = train_config(cfg)
    law = law_metrics(cfg["passivity_filter"], cfg["eval_people"])  # cached per worker: not timed
    t_eval = time.perf_counter()
    model = person_metrics(
        f"model:{run_dir}", {"passivity_filter": cfg["passivity_filter"]}, heldout_people(cfg["eval_people"])
    )
    meta = json.loads((run_dir / "config.json").read_text())
    final_eval = time.perf_counter() - t_eval
    timing = {
        "wall_s": meta["wall_seconds"] + final_eval,
        "train_s": meta["wall_seconds"],
        "env_s": meta["env_seconds"],
        "eval_s": meta["eval_seconds"],
        "learning_s": meta["learning_seconds"],
        "final_eval_s": final_eval,
        "steps_per_s": meta["steps_per_second"],
    }
    meta["sweep"] = {
        "run_id": cfg["run_id"],
        "settings": cfg,
        "final_eval_seconds": final_eval,
        "total_seconds": timing["wall_s"],
    }
    (run_dir / "config.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    base = {
        **_base(cfg),
        "status": "ok",
        "error": "",
        "algo_kwargs": json.dumps(config.algo_kwargs, sort_keys=True, default=str),
    }
    rows = [
        {**base, **m, **{f"law_{k}": v[k] for k in metric_names()}, **timing, **_provenance()}
        for m, v in zip(model, law, strict=True)
    ]
    return pd.DataFrame(rows, columns=list(final_columns()))


def failed_rows(cfg: dict[str, Any], error: str) -> pd.DataFrame:
    """The one row of a run that raised, or whose worker died."""
    row = {**_base(cfg), "status": "failed", "error": error, **_provenance()}
    return pd.DataFrame([row], columns=list(final_columns()))


def _read_files(root: Path) -> dict[str, bytes]:
    """Every file under ``root``: relative path -> bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def execute(cfg: dict[str, Any], scratch: str | None) -> engine.Result:
    """Train and evaluate one run in a scratch directory under ``scratch`` (None: the
    node's temporary folder); its final rows, curve rows and files (relative path ->
    bytes). Never raises: a failure is a ``failed`` row, no curve, no files."""
    from agents.train import train  # stable-baselines3 and torch: the optional 'rl' extra

    _init_threads()
    if scratch is not None and not Path(scratch).is_dir():
        scratch = None  # a Ray node that does not see the driver's folder
    tmp = Path(tempfile.mkdtemp(dir=scratch, prefix=f".{cfg['run_id']}.partial."))
    try:
        train(train_config(cfg), tmp, progress_bar=False, threads=1)  # one run per core
        rows = _final_rows(cfg, tmp)
        return engine.Result(rows, curve_rows(cfg, tmp), _read_files(tmp))
    except Exception as exc:  # recorded, retried on the next run of the spec
        error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"
        return engine.Result(failed_rows(cfg, error))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _died(cfg: dict[str, Any], error: str) -> engine.Result:
    """The result of a run whose worker died: its failed row, no curve, no files."""
    return engine.Result(failed_rows(cfg, error))


def _preload() -> None:
    """Import the trainer in the driver once, so that the forked workers inherit it (the
    driver never runs torch, so they inherit no thread pools; each sets its own to one)."""
    import agents.train  # noqa: F401 - stable-baselines3 and torch: the optional 'rl' extra


#: A training sweep for the engine: a training run per job, with its curve and files.
SWEEP_KIND = engine.Kind("training sweep", execute, _died, init_worker=_init_threads, prepare=_preload)


def pending(spec: TrainingSpec, out: Path) -> list[dict[str, Any]]:
    """Runs of the spec not done yet (never run, failed, or interrupted). Read-only."""
    return engine.pending(spec.runs(), out)


def run_sweep(
    spec: TrainingSpec,
    out: Path,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    retries: int = engine.DEAD_WORKER_RETRIES,
    allow_mixed_versions: bool = False,
) -> dict[str, int]:
    """Train the spec's pending runs, writing each as it finishes (:func:`engine.run`: one
    sweep per folder, a dead worker's run retried ``retries`` times, one code version per
    folder unless ``allow_mixed_versions``); counts of runs. The spec is written to
    ``OUT/spec.yaml`` first.

    ``workers``: local processes, or the CPUs of a local Ray (default ``REHAB_WORKERS`` or
    all cores); each run takes one core (one torch thread)."""
    record = {"name": spec.name, "kind": KIND, "grid": spec.grid, "fixed": spec.fixed}
    spec_yaml = yaml.safe_dump(record, sort_keys=False)
    return engine.run(
        SWEEP_KIND,
        spec.runs(),
        out,
        spec.name,
        backend,
        workers,
        address,
        progress,
        spec_yaml=spec_yaml,
        retries=retries,
        allow_mixed_versions=allow_mixed_versions,
    )


# ---------------------------------------------------------------------------- reading
def is_training_sweep(out: Path) -> bool:
    """Whether ``out`` holds a training sweep (its ``spec.yaml`` says ``kind: training``)."""
    path = Path(out) / "spec.yaml"
    return path.exists() and isinstance(data := read_yaml(path), dict) and data.get("kind") == KIND


def load_runs(out: str | Path, include_failed: bool = False) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every finished run of a training sweep's directory: ``(final, curves)``.

    ``final``: one row per run and held-out person, columns :func:`final_columns` (the
    run's settings, ``config_label``, ``person``, ``group``, ``person_seed``, every metric of
    :func:`metric_names` for the trained model and as ``law_<metric>`` for the paper's law on
    the same person and seed, timing in s, provenance); ``ok`` runs only unless
    ``include_failed``. ``curves``: one row per run, evaluation and evaluation episode,
    columns :data:`CURVE_COLUMNS`. Only the runs of the directory's spec (``OUT/spec.yaml``,
    its run ids as it resolves now) are read: runs of an earlier spec or of an edited
    ``hyperparams/*.yml`` left in the folder are not counted."""
    runs = Path(out) / "runs"
    finals = sorted(p for p in runs.glob("*.parquet") if not p.name.endswith(".curve.parquet"))
    wanted = None
    if (Path(out) / "spec.yaml").exists():
        wanted = {r["run_id"] for r in load_spec(Path(out) / "spec.yaml").runs()}
        finals = [p for p in finals if p.name.split(".")[0] in wanted]
    if not finals and (Path(out) / RUN_ROWS).exists():  # a shipped study: its rows, no run folders
        return _shipped_runs(Path(out), wanted, include_failed)
    if not finals:
        raise ValueError(f"no runs in {runs}; run `rehab sweep SPEC --out {out}` first")
    final = pd.concat([pd.read_parquet(p) for p in finals], ignore_index=True)
    if not include_failed:
        final = final[final.status == "ok"].reset_index(drop=True)
    done = set(final.run_id)
    curves = [
        pd.read_parquet(p) for p in sorted(runs.glob("*.curve.parquet")) if p.name.split(".")[0] in done
    ]
    curve = pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(columns=list(CURVE_COLUMNS))
    return final, curve


#: The per-run rows a summary ships beside its statistics (every run's final rows and its
#: learning curve, floats written exactly), so the statistics can be recomputed without the
#: run folders: ``rehab sweep summarize`` reads them where ``runs/`` holds no run.
RUN_ROWS, RUN_CURVES = "runs.csv", "run_curves.csv"


def _shipped_runs(
    out: Path, wanted: set[str] | None, include_failed: bool
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """:func:`load_runs` from the shipped :data:`RUN_ROWS` and :data:`RUN_CURVES`."""
    final = pd.read_csv(out / RUN_ROWS, keep_default_na=False, na_values=[""], dtype={"error": str})
    final["error"] = final["error"].fillna("")
    if wanted is not None:
        final = final[final.run_id.isin(wanted)]
        if not len(final):
            raise ValueError(
                f"{out / RUN_ROWS} holds no run of {out / 'spec.yaml'} as it resolves now (a run's id "
                "hashes its settings and the algorithm's hyperparams YAML, which changed since): train "
                f"the spec again with `rehab sweep {out / 'spec.yaml'} --out {out}`"
            )
    if not include_failed:
        final = final[final.status == "ok"]
    curves_path = out / RUN_CURVES
    curve = pd.read_csv(curves_path) if curves_path.exists() else pd.DataFrame(columns=list(CURVE_COLUMNS))
    return final.reset_index(drop=True), curve[curve.run_id.isin(set(final.run_id))].reset_index(drop=True)


def ship_runs(out: Path, final: pd.DataFrame, curves: pd.DataFrame) -> dict[str, Path]:
    """Write the per-run rows (:data:`RUN_ROWS`, :data:`RUN_CURVES`) into ``out``, exactly."""
    config = {"source": str(out), "what": "every run's final rows (one per held-out person) and curve"}
    return {
        "runs": write_table(final, out / RUN_ROWS, config, exact=True),
        "run_curves": write_table(curves, out / RUN_CURVES, config, exact=True),
    }


def summary_table(final: pd.DataFrame) -> pd.DataFrame:
    """Per configuration: runs, mean reward of the model and of the law (mean over runs and
    people, eq. 8 per step), mean training wall time per run (s), and how many of the model's
    and of the law's evaluation episodes the safety monitor stopped (``safety_stops``,
    ``law_safety_stops``: counts; 0 for runs made before it)."""
    final = final.assign(
        **{c: final[c].fillna(0).astype(float) if c in final else 0.0 for c in (STOPS, f"law_{STOPS}")}
    )
    per_run = final.groupby(["config_label", "run_id"], sort=False).agg(
        mean_reward=("mean_reward", "mean"),
        law_mean_reward=("law_mean_reward", "mean"),
        wall_s=("wall_s", "first"),
        stops=(STOPS, "sum"),
        law_stops=(f"law_{STOPS}", "sum"),
    )
    return (
        per_run.groupby("config_label", sort=False)
        .agg(
            runs=("mean_reward", "size"),
            mean_reward=("mean_reward", "mean"),
            law_mean_reward=("law_mean_reward", "mean"),
            wall_s_per_run=("wall_s", "mean"),
            safety_stops=("stops", "sum"),
            law_safety_stops=("law_stops", "sum"),
        )
        .astype({"safety_stops": int, "law_safety_stops": int})
    )


def summarize(out: Path) -> str:
    """The console summary of a training sweep, and the RL statistics of
    :func:`experiments.sweeps.rl_stats.summarize_training` (written into ``out``)."""
    final, curves = load_runs(out)
    if any((Path(out) / "runs").glob("*.parquet")):  # from the run folders: ship their rows
        ship_runs(Path(out), final, curves)
    text = "mean over runs and held-out people (reward: eq. 8 per step); wall time per run in s\n"
    text += summary_table(final).to_string(float_format=lambda v: f"{v:.4g}")
    try:
        result = rl_stats.summarize_training(out, final, curves)
    except ImportError as exc:  # rliable (or what it needs) missing: a message, not a traceback
        raise ValueError(f"the RL statistics need rliable: {exc}") from exc
    return text + "\n" + result["text"]


def cli(args: Any) -> str:
    """``rehab sweep SPEC`` for a training spec: dry run, or run (resuming) and summarize."""
    spec = load_spec(args.target)
    out = Path(args.out or f"results/sweeps/{spec.name}")
    args.out = str(out)
    runs, todo = spec.runs(), pending(spec, out)
    if args.dry_run:
        done = {r["run_id"] for r in runs} - {r["run_id"] for r in todo}
        lines = [
            f"{r['run_id']}  {'done' if r['run_id'] in done else 'todo'}  {r['config_label']}, "
            f"seed {r['seed']}, {r['n_timesteps']} steps on {r['n_envs']} arms"
            for r in runs
        ]
        return "\n".join([*lines, f"{len(runs)} training runs, {len(todo)} to run, into {out}"])
    try:
        counts = run_sweep(
            spec,
            out,
            backend=args.backend,
            workers=args.workers,
            address=args.address,
            allow_mixed_versions=getattr(args, "allow_mixed_versions", False),
        )
    except KeyboardInterrupt:
        left = len(pending(spec, out))
        print(f"interrupted: {len(runs) - left} of {len(runs)} runs are saved in {out}; rerun to finish")
        raise SystemExit(130) from None
    head = f"{counts['ok']} trained, {counts['failed']} failed, {counts['skipped']} already done"
    try:
        return head + "\n" + summarize(out)
    except ValueError as exc:  # the runs are saved; the summary can be made later
        return f"{head}\nno summary: {exc}\n(the runs are saved; then: rehab sweep summarize {out})"
