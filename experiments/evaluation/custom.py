"""Custom cases: a policy on a user's own people and task, against the baselines, paired.

``rehab evaluate POLICY --people FILE.json --task FILE.json|NAME`` (:func:`run`) runs the
policy, the paper's law (``adaptive``), constant K_min and constant K_max (:func:`baselines`,
the environment's stiffness range) and, unless switched off, the optimum (the privileged
planner of :mod:`experiments.evaluation.optimum`, cached as the score card's) on every person
of the file, each with ``seeds`` episode seeds, on the task; the machinery is the score
card's (:func:`experiments.evaluation.scorecard.collect`).

**The people file** (:func:`load_people`): JSON, a list of people or a ``{name: person}``
mapping, a person being a profile dict (:meth:`~rehab_env.human.HumanProfile.from_dict`,
which validates every field), an entry ``{"id": ..., "profile": {...}}`` as in
``experiments/data/heldout_humans.json``, or a name (a gallery person, a held-out id,
``participation:P``). A file holding one profile dict is one person.

**The task** (:func:`load_task`): a preset of :data:`controllers.trajectory.TASKS` or a JSON
file of a task dict (:func:`controllers.trajectory.get_task`: waypoints, ``"kind":
"circle"`` or ``"kind": "path"``), checked against the arm's workspace and the safety
monitor's speed before anything runs.

**The statistics** are the project's (:mod:`experiments.stats`): the person is the unit.
Each person's seeds are averaged, then every policy meets every baseline paired over the
people (:func:`~experiments.stats.paired_table`: mean difference, 95 % Student-t CI,
wins, Wilcoxon p, stops); per person, the same over that person's seeds; the means carry a
95 % bootstrap CI over the people (:func:`~experiments.stats.bootstrap_ci`).

Writes into ``out``: ``custom_runs.csv`` (one row per policy, person and seed: the metrics
of :data:`experiments.evaluation.compare.METRICS`, SI units, and the regret, optimum minus
policy), ``custom_people.csv`` (per policy and person, the seeds' means),
``custom_summary.csv`` (per policy and metric: mean over the people and its bootstrap CI)
and ``custom_paired.csv`` (policy minus baseline; ``person`` ``all`` with ``unit`` ``person``:
over the people, seeds averaged; a person's id with ``unit`` ``seed``: over that person's
seeds), each with its ``.meta.json`` (the people, the task dict, the seeds).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import pandas as pd

from controllers.trajectory import TASKS, get_task
from experiments.evaluation import scorecard as sc
from experiments.evaluation.compare import METRICS
from experiments.evaluation.episode import resolve_human
from experiments.evaluation.optimum import LAW, PlannerSettings
from experiments.evaluation.scorecard import VERDICTS
from experiments.evaluation.suites import Episode
from experiments.io import write_table
from experiments.stats import (
    STOPS,
    bootstrap_ci,
    interval,
    number,
    paired_table,
    row_reading,
    row_stopped_said,
)
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile

SUITE = "custom"
GROUP = "custom"
#: Episode seeds per person when none are given.
DEFAULT_SEEDS = 3
#: The paired unit across people (seeds averaged) and within one person.
ACROSS, WITHIN = "person", "seed"
#: The intervals' methods, named in every table.
BOOTSTRAP = "bootstrap BCa over people (seeds averaged)"
STUDENT_T = "Student t of the paired differences"


@dataclass(frozen=True)
class CustomEpisode(Episode):
    """An :class:`~experiments.evaluation.suites.Episode` whose task is a dict (a user's task),
    named ``task`` (its label) in the tables and run as ``task_spec``."""

    task_spec: dict[str, Any] = field(default_factory=dict)

    def env(self) -> dict[str, Any]:
        return {**self.env_kwargs, "task": self.task_spec or self.task}


# ------------------------------------------------------------------ reading the files
def _read_json(path: Path, what: str) -> Any:
    """The JSON in ``path``, or a ``ValueError`` naming the file and the problem."""
    if not path.is_file():
        raise ValueError(f"{what} file {str(path)!r} does not exist")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{what} file {str(path)!r} is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
        ) from None


def _person(entry: Any, name: str | None, index: int, path: Path) -> tuple[str, dict[str, Any]]:
    """(id, validated profile dict) of one entry of a people file: ``name`` its key in a
    ``{name: person}`` file (None in a list, where the id is the entry's ``id``, its name, or
    ``person-<index>``)."""
    pid = name or (entry if isinstance(entry, str) else f"person-{index:02d}")
    try:
        if isinstance(entry, str):
            return pid, resolve_human(entry)[1].to_dict()
        if not isinstance(entry, dict):
            raise ValueError(f"a person is a profile dict or a name, got {entry!r}")
        if "profile" in entry:
            pid = str(entry.get("id", pid))
            entry = entry["profile"]
        return pid, HumanProfile.from_dict(entry).to_dict()
    except ValueError as exc:
        raise ValueError(f"people file {str(path)!r}, person {pid!r}: {exc}") from None


def _is_profile(data: dict[str, Any]) -> bool:
    """Whether a dict is one profile (its keys are profile fields) rather than {name: person}."""
    known = {f.name for f in fields(HumanProfile)} | {"participation", "profile", "id"}
    return bool(data) and set(data) <= known


def load_people(path: str | Path) -> list[tuple[str, dict[str, Any]]]:
    """The people of a JSON file (module docstring) as (id, profile dict), each validated;
    ``ValueError`` naming the file, the person and the bad field otherwise."""
    path = Path(path)
    data = _read_json(path, "people")
    if isinstance(data, dict) and _is_profile(data):
        data = [data if "id" in data else {"id": path.stem, "profile": data}]
    if isinstance(data, dict):
        items: list[tuple[str | None, Any]] = [(str(k), v) for k, v in data.items()]
    elif isinstance(data, list):
        items = [(None, entry) for entry in data]
    else:
        raise ValueError(
            f"people file {str(path)!r} must hold a list of people or a {{name: person}} mapping, "
            f"got {type(data).__name__}"
        )
    if not items:
        raise ValueError(f"people file {str(path)!r} holds no people")
    people = [_person(entry, name, i, path) for i, (name, entry) in enumerate(items)]
    ids = [p[0] for p in people]
    if len(set(ids)) < len(ids):
        raise ValueError(
            f"people file {str(path)!r} names a person twice: {sorted({i for i in ids if ids.count(i) > 1})}"
        )
    return people


def load_task(text: str | dict[str, Any]) -> tuple[str, str | dict[str, Any]]:
    """(label, task): a preset name of :data:`~controllers.trajectory.TASKS` as itself, or a
    JSON file of a task dict as (the file's stem, the dict), validated by
    :func:`~controllers.trajectory.get_task` (not yet against the arm: :func:`check_task`)."""
    if isinstance(text, dict):
        get_task(text)
        return str(text.get("kind", "waypoints")), text
    if text in TASKS:
        return text, text
    path = Path(text)
    if path.suffix != ".json" and not path.is_file():
        raise ValueError(
            f"task {text!r} is neither a preset ({', '.join(TASKS)}) nor a JSON file of a task dict"
        )
    data = _read_json(path, "task")
    if not isinstance(data, dict):
        raise ValueError(f"task file {text!r} must hold one task dict, got {type(data).__name__}")
    try:
        get_task(data)
    except ValueError as exc:
        raise ValueError(f"task file {text!r}: {exc}") from None
    return path.stem, data


def read_task_list(path: str | Path) -> list[str | dict[str, Any]]:
    """The tasks of a JSON file: a list of presets (:data:`~controllers.trajectory.TASKS`) or
    task dicts, each checked against the arm (:func:`check_task`); ``ValueError`` naming the
    file and the entry otherwise (``rehab train --tasks``)."""
    path = Path(path)
    data = _read_json(path, "tasks")
    if not isinstance(data, list) or not data:
        raise ValueError(f"{path}: a task list is a non-empty JSON list of presets or task dicts")
    tasks: list[str | dict[str, Any]] = []
    for i, entry in enumerate(data):
        if not isinstance(entry, str | dict):
            raise ValueError(f"{path}: entry {i} is {entry!r}, not a preset name or a task dict")
        label, task = load_task(entry)
        check_task(f"{path.name}[{i}] ({label})", task)
        tasks.append(task)
    return tasks


def check_task(label: str, task: str | dict[str, Any]) -> RehabArmEnv:
    """The default environment on ``task``: it refuses a path outside the arm's workspace or
    faster than the safety monitor allows, named by ``label``."""
    try:
        return RehabArmEnv(task=task)
    except ValueError as exc:
        raise ValueError(f"task {label!r}: {exc}") from None


def baselines(env: RehabArmEnv) -> list[str]:
    """The baselines every custom case meets: the paper's law, constant K_min and K_max (N/m)."""
    return [LAW, f"constant:{env.k_min:g}", f"constant:{env.k_max:g}"]


def episodes(
    people: Sequence[tuple[str, dict[str, Any]]], label: str, task: str | dict[str, Any], seeds: Sequence[int]
) -> list[Episode]:
    """Every person with every seed on ``task`` (a preset's name, or a dict labelled ``label``)."""
    spec = task if isinstance(task, dict) else {}
    return [CustomEpisode(SUITE, GROUP, pid, profile, int(s), label, task_spec=spec)
            for pid, profile in people for s in seeds]  # fmt: skip


# ------------------------------------------------------------------ the tables
def per_person(runs: pd.DataFrame) -> pd.DataFrame:
    """Per policy and person: the mean of every metric over the seeds, ``seeds`` and the
    stopped episodes (``safety_stops``, summed)."""
    cols = [c for c in (*METRICS, "regret") if c in runs]
    g = runs.groupby(["policy", "person"], sort=False)
    table = g[cols].mean().join(g.size().rename("seeds"))
    if STOPS in runs:
        table[STOPS] = g[STOPS].sum()
    return table.reset_index()


def summarize(people: pd.DataFrame) -> pd.DataFrame:
    """Per policy and metric: n people, the mean over them and its 95 % bootstrap CI."""
    rows = []
    for name, g in people.groupby("policy", sort=False):
        for metric in [c for c in (*METRICS, "regret") if c in g]:
            x = g[metric].to_numpy(dtype=float)
            if metric == "regret" and pd.isna(x).all():
                continue
            m, lo, hi = bootstrap_ci(x)
            rows.append({"policy": name, "metric": metric, "n_people": len(x), "mean": m, "ci_low": lo,
                         "ci_high": hi, "ci_method": BOOTSTRAP})  # fmt: skip
    return pd.DataFrame(rows)


def paired(runs: pd.DataFrame, people: pd.DataFrame, against: Sequence[str]) -> pd.DataFrame:
    """Every policy minus each baseline of ``against``: over the people (seeds averaged;
    ``person`` = ``all``) and within each person over the seeds."""
    parts = []
    for base in against:
        if base not in set(runs.policy):
            continue
        across = paired_table(people, "person", "policy", list(METRICS), base)
        parts.append(across.assign(person="all", unit=ACROSS))
        within = paired_table(runs, "seed", "policy", list(METRICS), base, by=["person"])
        parts.append(within.assign(unit=WITHIN))
    table = pd.concat(parts, ignore_index=True)
    table["ci_method"] = STUDENT_T
    head = ["person", "unit", "policy", "baseline", "metric"]
    return table[head + [c for c in table.columns if c not in head]]


# ------------------------------------------------------------------ the entry point
def run(
    policy: str,
    people: str | Path | Sequence[tuple[str, dict[str, Any]]],
    task: str | dict[str, Any] = "reach_ac",
    out: Path = Path("results") / "evaluate" / "custom",
    seeds: int | Sequence[int] = DEFAULT_SEEDS,
    workers: int | None = None,
    optimum: bool = True,
    settings: PlannerSettings | dict[str, Any] | None = None,
    cache: Path | None = None,
) -> dict[str, pd.DataFrame]:
    """Score ``policy`` (a name of :func:`experiments.evaluation.scorecard.resolve_policy`) on
    ``people`` (a file for :func:`load_people`, or (id, profile) pairs) and ``task``
    (:func:`load_task`), ``seeds`` episode seeds each (a count: 0 ... n - 1), against
    :func:`baselines` and the optimum; writes the tables of the module docstring into
    ``out`` and returns them by name (``runs``, ``people``, ``summary``, ``paired``)."""
    name = sc.resolve_policy(policy)
    crowd = load_people(people) if isinstance(people, str | Path) else list(people)
    label, spec = load_task(task)
    base = baselines(check_task(label, spec))
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not seed_list:
        raise ValueError(f"give at least one episode seed, got {seeds!r}")
    cfg = sc.card_settings(settings)
    eps = episodes(crowd, label, spec, seed_list)
    out = Path(out)
    runs, cost = sc.collect([name, *base], eps, workers, LAW, optimum, cfg,
                            sc.OptimumCache(cache if cache is not None else out / sc.CACHE_DIR))  # fmt: skip
    by_person = per_person(runs)
    against = [*base, *([sc.OPTIMUM] if optimum else [])]
    tables = {"runs": runs, "people": by_person, "summary": summarize(by_person),
              "paired": paired(runs, by_person, against)}  # fmt: skip
    meta = {"policy": name, "baselines": against, "people": {pid: prof for pid, prof in crowd},
            "task": {"label": label, "spec": get_task(spec).to_dict()}, "seeds": seed_list,
            "planner": cfg if optimum else None, "planner_cost": cost}  # fmt: skip
    for key, table in tables.items():
        write_table(table, out / f"custom_{key}.csv", meta)
    return tables


def summary_text(tables: dict[str, pd.DataFrame], policy: str) -> str:
    """The printed reading: per baseline, the policy's reward minus the baseline's over the
    people (seeds averaged), its 95 % CI, wins and the verdict
    (:func:`experiments.stats.row_reading`, no verdict where the safety monitor stopped
    either side); the regret where the optimum ran."""
    summary, pairs = tables["summary"], tables["paired"]
    n = int(tables["people"].person.nunique())
    seeds = int(tables["people"].seeds.max())
    lines = [f"{policy} on {n} people x {seeds} seed{'s' * (seeds != 1)} (the person is the unit, seeds "
             "averaged); reward: eq. 8 per step, mean [95 % CI]"]  # fmt: skip
    for name, g in summary[summary.metric == "mean_reward"].groupby("policy", sort=False):
        r = g.iloc[0]
        regret = summary[(summary.policy == name) & (summary.metric == "regret")]
        extra = "" if regret.empty else f"; regret {number(float(regret['mean'].iloc[0]), 4)}"
        lines.append(f"  {name:34s} {interval(r['mean'], r.ci_low, r.ci_high, 4)}{extra}".rstrip())
    across = pairs[(pairs.unit == ACROSS) & (pairs.policy == policy) & (pairs.metric == "mean_reward")]
    for r in across.itertuples():
        word = row_reading(r)
        base = str(r.baseline)
        said = row_stopped_said(r, "the policy", base) if word == "stopped" else VERDICTS[word].format(base)
        diff = interval(r.mean_diff, r.ci_low, r.ci_high, 4, sign=True)
        lines.append(f"  {policy} - {base}: {diff}, ahead for {r.wins} of {r.n} people: {said}")
    return "\n".join(lines)
