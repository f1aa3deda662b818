"""Named benchmark suites: fixed lists of episodes (person, task, episode seed, env kwargs).

A suite is deterministic data: the same name and size give the same episodes, so every
policy meets the same people with the same sensor noise and can be compared paired
(:mod:`experiments.evaluation.scorecard`). :data:`SUITES` holds them:

| suite | episodes (default size) |
|---|---|
| ``heldout`` | the 30 in-distribution held-out people (:mod:`experiments.evaluation.heldout`), A->C |
| ``ood`` | the three out-of-distribution held-out groups, 10 people each (30) |
| ``gallery`` | the 9 named people of the gallery, 3 noise seeds each (27) |
| ``centre_out`` | reaching to 8 centre-out targets (MIT-Manus style), 4 held-out people (32) |
| ``circle`` | a circle, by the first 8 in-distribution held-out people (8) |
| ``test`` | 20 people nobody has looked at (``experiments/data/test_people.json``) |
| ``figure_eight`` | a figure eight (a task in no training distribution), by the first 4 held-out people (4) |
| ``changing`` | people who change within the movement: 5 kinds, 4 people each, A->C (20) |

``heldout`` and ``test``: the hyperparameters of the shipped models (``hyperparams/``) and
the budget of :mod:`experiments.benchmarks.train_benchmark` were chosen looking at the held-out people
(the benchmark evaluates there), so ``heldout`` is a **validation** set. ``test`` is the
**test** set: people drawn once, from a stream nothing else uses, kept for the final claim
(10 from the training distribution ``train``, 5 each from ``ood_low_participation`` and
``ood_fast_fatigue``). Its seeds ``[HELDOUT_SEED, 11 + group, 1 + i]`` differ from the
held-out people's ``[HELDOUT_SEED, 1 + group, 1 + i]`` and from every plain-integer seed a
training run uses (``tests/test_heldout_disjoint.py``). Regenerate the file with
``python -m experiments.evaluation.suites`` (it is committed; regenerating gives the same people).

``changing`` (issue 24, item 3: a suite where adapting should pay) holds people whose
interaction changes during the movement, one kind per group, each drawn with only that feature
on (:data:`CHANGING_GROUPS`: a :class:`~rehab_env.human.PersonDistribution` of the ``train``
participation with that feature's probability 1, every other 0, its ranges the distribution's
own, given for the paper's 10 s A->C reach): a sudden **effort drop** (to 0, at 3-7 s);
**fatigue** of the motor-unit pool (Liu, Brown & Yue 2002) that sets in during the reach;
**slacking** (the effort decays as the robot helps, 1-4 s time constant: within the trial;
slacking over a session's trials is the env's ``session=``, which a single-episode card does
not run); an **intent window** (the intended path leaves the line sideways for 2-6 s);
**spasticity** whose reflex threshold (0.005-0.02 m/s) lies below the reach's speed, so it
fires during the movement. The people come from their own stream, ``[HELDOUT_SEED,
CHANGING_TAG + group, 1 + i]``, drawn when the suite is built (no data file); the episode seed
is the person's index.

``episodes(name, people=N)`` limits a suite: the first N people (of each group for
``ood`` and ``test``, all of a smaller group; each with all their tasks or seeds), and
refuses more than the suite has (``SUITES[name].largest()``). The heldout, ood and test
episode seeds are the person's index in their data file, as :mod:`experiments.evaluation.compare` and
:mod:`experiments.evaluation.optimum` use, so the optimum of ``results/optimum_runs.csv`` (set
``heldout``) was planned on the same episodes.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.trajectory import TASKS
from experiments import DATA
from experiments.evaluation import heldout
from rehab_env.human import DISTRIBUTIONS, gallery, sample_profile

TEST_PATH = DATA / "test_people.json"
#: The test people's stream tag: seeds [HELDOUT_SEED, TEST_TAG + group, 1 + i] (the
#: held-out people use tags 1-4; tags are non-zero, as numpy drops trailing zeros).
TEST_TAG = 11
TEST_GROUPS = {
    "in_distribution": ("train", 10),
    "ood_low_participation": ("ood_low_participation", 5),
    "ood_fast_fatigue": ("ood_fast_fatigue", 5),
}
#: The changing people's stream tag (module docstring; held-out 1-4, test 11-13).
CHANGING_TAG = 21
#: The changing suite's groups: each kind of change, the distribution field that turns it on.
CHANGING_GROUPS = {
    "effort_drop": "effort_drop_probability",
    "fatigue": "fatigue_model_probability",
    "slacking": "slacking_probability",
    "intent_window": "intent_window_probability",
    "spasticity": "spasticity_probability",
}
CHANGING_PER_GROUP = 4
TARGETS = 8  # centre-out targets (the task presets centre_out_0 ... centre_out_7)
GALLERY_SEEDS = (1000, 1001, 1002)  # the gallery's noise seeds (as experiments.evaluation.compare)
DEFAULT_TASK = "reach_ac"
#: Table 3's protocol (section 3.3): people of high participation, the law in the loop at 100 Hz.
TABLE3_PARTICIPATION = 1.0
TABLE3_ENV_KWARGS: dict[str, Any] = {"action_rate": 100.0}
#: Length units per metre in which eq. 8 and eq. 15 are read (DESIGN.md section 2).
TABLE3_READINGS = {"SI": 1.0, "mm": 1000.0}


def table3_variant(reading: str, participation: float) -> str:
    """A Table 3 variant's name: ``"SI, p = 1"`` (the paper's protocol), ``"mm, p = 0.8"``, ..."""
    return f"{reading}, p = {participation:g}"


def table3_person(seed: int, participation: float = TABLE3_PARTICIPATION) -> dict:
    """Table 3's person of ``seed`` as a profile dict, drawn from its own generator
    (``default_rng([seed, 7])``, :func:`rehab_env.human.sample_profile`)."""
    return sample_profile(np.random.default_rng([seed, 7]), participation).to_dict()


@dataclass(frozen=True)
class Episode:
    """One episode of a suite: who, which task, which noise.

    Attributes:
        suite: the suite's name.
        group: the person's group (``in_distribution``, an OOD group, ``gallery:<name>``).
        person: the person's id (unique in the suite).
        profile: the person (a :meth:`~rehab_env.human.HumanProfile.to_dict` dict).
        seed: the episode seed (sensor noise, the person's random schedules).
        task: a task preset of :data:`controllers.trajectory.TASKS`.
        env_kwargs: other :class:`~rehab_env.env.RehabArmEnv` arguments (default env: none).
    """

    suite: str
    group: str
    person: str
    profile: dict[str, Any]
    seed: int
    task: str = DEFAULT_TASK
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def unit(self) -> str:
        """The pairing unit: the same person, task and seed for every policy."""
        return f"{self.person}/{self.task}/{self.seed}"

    def env(self) -> dict[str, Any]:
        """The environment's arguments for this episode (the suite's task over env_kwargs)."""
        return {**self.env_kwargs, "task": self.task}

    def keys(self) -> dict[str, Any]:
        """The columns that name the episode in a table."""
        return {"suite": self.suite, "group": self.group, "person": self.person, "task": self.task,
                "seed": self.seed, "unit": self.unit}  # fmt: skip


@dataclass(frozen=True)
class Suite:
    """A named suite: ``build(people)`` lists its episodes; ``people``: see :func:`episodes`.

    Attributes:
        name, description: the registry key and one line saying what it holds.
        build: people (None: the default size) -> episodes.
        largest: the most people ``build`` takes.
        per_group: whether ``people`` limits each group (``ood``, ``test``) or the whole suite.
    """

    name: str
    description: str
    build: Callable[[int | None], list[Episode]]
    largest: Callable[[], int]
    per_group: bool = False


def _limit(people: int | None, available: int, suite: str, default: int | None = None, per: str = "") -> int:
    """How many people to take: ``people`` (checked against ``available``) or the default."""
    if people is None:
        return available if default is None else default
    if not isinstance(people, int) or not 1 <= people <= available:
        raise ValueError(
            f"suite {suite!r} takes 1 to {available} people{per}, got {people!r}; "
            f"give --people N with N in [1, {available}]"
        )
    return people


def _indexed(group: str) -> list[tuple[int, dict[str, Any]]]:
    """(index in heldout_humans.json = the episode seed, person) of one held-out group."""
    return [(i, p) for i, p in enumerate(heldout.load()) if p["group"] == group]


def _grouped(suite: str, people: list[dict[str, Any]], groups: list[str], n: int | None) -> list[Episode]:
    """The first ``n`` people of each group (all of a smaller group; seed: the index in ``people``)."""
    members = {g: [(i, p) for i, p in enumerate(people) if p["group"] == g] for g in groups}
    k = _limit(n, max(len(m) for m in members.values()), suite, per=" per group")
    return [Episode(suite, g, p["id"], p["profile"], i) for g in groups for i, p in members[g][:k]]


def heldout_episodes(people: int | None = None) -> list[Episode]:
    pool = _indexed("in_distribution")
    n = _limit(people, len(pool), "heldout")
    return [Episode("heldout", p["group"], p["id"], p["profile"], i) for i, p in pool[:n]]


def ood_episodes(people: int | None = None) -> list[Episode]:
    groups = [g for g in heldout.GROUPS if g != "in_distribution"]
    return _grouped("ood", heldout.load(), groups, people)


def gallery_episodes(people: int | None = None) -> list[Episode]:

    names = list(gallery().items())
    n = _limit(people, len(names), "gallery")
    return [Episode("gallery", f"gallery:{name}", name, entry["profile"], s)
            for name, entry in names[:n] for s in GALLERY_SEEDS]  # fmt: skip


def _tasks(names: list[str]) -> list[str]:
    """The task presets ``names``, checked to exist in controllers.trajectory.TASKS."""

    missing = [t for t in names if t not in TASKS]
    if missing:
        raise ValueError(
            f"task presets {missing} are not in controllers.trajectory.TASKS (presets: {sorted(TASKS)}); "
            "this suite needs them"
        )
    return names


def centre_out_episodes(people: int | None = None) -> list[Episode]:
    tasks = _tasks([f"centre_out_{j}" for j in range(TARGETS)])
    pool = _indexed("in_distribution")
    n = _limit(people, len(pool), "centre_out", default=4)
    return [Episode("centre_out", p["group"], p["id"], p["profile"], i, task)
            for i, p in pool[:n] for task in tasks]  # fmt: skip


def circle_episodes(people: int | None = None) -> list[Episode]:
    (task,) = _tasks(["circle"])
    pool = _indexed("in_distribution")
    n = _limit(people, len(pool), "circle", default=8)
    return [Episode("circle", p["group"], p["id"], p["profile"], i, task) for i, p in pool[:n]]


def figure_eight_episodes(people: int | None = None) -> list[Episode]:
    (task,) = _tasks(["figure_eight"])
    pool = _indexed("in_distribution")
    n = _limit(people, len(pool), "figure_eight", default=4)
    return [Episode("figure_eight", p["group"], p["id"], p["profile"], i, task) for i, p in pool[:n]]


def changing_people() -> list[dict[str, Any]]:
    """The changing suite's people (module docstring): per group of :data:`CHANGING_GROUPS`,
    :data:`CHANGING_PER_GROUP` people with only that feature on, as ``{"id", "group",
    "profile"}``."""
    base = DISTRIBUTIONS["train"]  # its ranges are the paper's 10 s A->C reach's: no task to fit
    off: dict[str, Any] = {name: 0.0 for name in CHANGING_GROUPS.values()}
    people = []
    for g, (group, field_name) in enumerate(CHANGING_GROUPS.items()):
        dist = dataclasses.replace(base, **{**off, "fatigue_probability": 0.0, field_name: 1.0})
        for i in range(CHANGING_PER_GROUP):
            rng = np.random.default_rng([heldout.HELDOUT_SEED, CHANGING_TAG + g, 1 + i])
            people.append({"id": f"changing-{group}-{i:02d}", "group": group,
                           "profile": dist.sample(rng).to_dict()})  # fmt: skip
    return people


def changing_episodes(people: int | None = None) -> list[Episode]:
    return _grouped("changing", changing_people(), list(CHANGING_GROUPS), people)


def testset_episodes(people: int | None = None) -> list[Episode]:
    return _grouped("test", load_test_people(), list(TEST_GROUPS), people)


def _in_distribution() -> int:
    return len(_indexed("in_distribution"))


def _largest_group(people: list[dict[str, Any]]) -> int:
    return max(sum(p["group"] == g for p in people) for g in {p["group"] for p in people})


def _gallery_size() -> int:

    return len(gallery())


SUITES: dict[str, Suite] = {
    s.name: s
    for s in (
        Suite("heldout", "the 30 in-distribution held-out people, A->C (validation: tuning looked here)",
              heldout_episodes, _in_distribution),
        Suite("ood", "the 3 out-of-distribution held-out groups (low participation, fast fatigue, "
              "effort drop), 10 people each", ood_episodes,
              lambda: _largest_group([p for p in heldout.load() if p["group"] != "in_distribution"]),
              per_group=True),
        Suite("gallery", "the 9 named people of the gallery (slacker, spastic, ...), 3 noise seeds each",
              gallery_episodes, _gallery_size),
        Suite("centre_out", "centre-out reaching to 8 targets (MIT-Manus style) by the first 4 "
              "in-distribution held-out people", centre_out_episodes, _in_distribution),
        Suite("circle", "a circle by the first 8 in-distribution held-out people", circle_episodes,
              _in_distribution),
        Suite("test", "20 fresh people never used for training or tuning (10 train, 5 + 5 OOD): the "
              "test set", testset_episodes, lambda: _largest_group(load_test_people()), per_group=True),
        Suite("figure_eight", "a figure eight, a task no training distribution holds (v0's A->C, "
              "v1's workspace), by the first 4 in-distribution held-out people", figure_eight_episodes,
              _in_distribution),
        Suite("changing", "people who change within the movement (effort drop, fatigue, slacking, an "
              "intent window, spasticity at the reach's speed), 4 of each, A->C: where adapting should pay",
              changing_episodes, lambda: CHANGING_PER_GROUP, per_group=True),
    )
}  # fmt: skip


def get_suite(name: str) -> Suite:
    """The suite ``name``; an unknown name lists the suites."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; the suites are {', '.join(SUITES)}")
    return SUITES[name]


def episodes(name: str, people: int | None = None) -> list[Episode]:
    """The episodes of suite ``name``: all (its default size) or its first ``people``
    people (of each group for ``ood`` and ``test``); ``ValueError`` naming the suite and
    the allowed range for more than it has."""
    return get_suite(name).build(people)


# ------------------------------------------------------------------ the test people
def testset_seed(group_index: int, i: int) -> list[int]:
    """The seed list of test person ``i`` of group ``group_index`` (module docstring)."""
    return [heldout.HELDOUT_SEED, TEST_TAG + group_index, 1 + i]


def generate_test_people() -> list[dict[str, Any]]:
    """The test people, drawn from their own stream (the file's content)."""
    people = []
    for g, (name, (dist, n)) in enumerate(TEST_GROUPS.items()):
        for i in range(n):
            seed = testset_seed(g, i)
            profile = DISTRIBUTIONS[dist].sample(np.random.default_rng(seed))
            people.append({"id": f"test-{name}-{i:02d}", "group": name, "distribution": dist,
                           "seed": seed, "profile": profile.to_dict()})  # fmt: skip
    return people


def load_test_people(path: Path = TEST_PATH) -> list[dict[str, Any]]:
    """The test people of ``test_people.json``, each profile validated."""
    if not path.exists():
        raise ValueError(f"{path} is missing; write it with `python -m experiments.evaluation.suites`")
    return heldout.load(path)  # the same file format and validation as the held-out people


if __name__ == "__main__":
    TEST_PATH.write_text(json.dumps(generate_test_people(), indent=1) + "\n")
    print(f"wrote {TEST_PATH}")
