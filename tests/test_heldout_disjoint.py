"""The held-out and test people stay disjoint from everything a training run sees.

Training draws its people from each arm's environment generator: arm i of a run seeded s
starts from seed s + i, the evaluation arms from s + EVAL_SEED_OFFSET + i
(agents/train.py make_env), and every later episode continues that arm's stream. The
held-out people (experiments/data/heldout_humans.json) and the test people
(experiments/data/test_people.json) come from seed lists of their own. These tests sample
people the way training does and check that none of them is a held-out or test person, and
that the seed lists cannot be reached by any integer seed: a test set drawn with
``default_rng(0)`` fails here.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from agents.train import EVAL_SEED_OFFSET
from agents.vec_env import BatchedRehabArm
from experiments.evaluation import heldout, suites
from rehab_env.env import RehabArmEnv
from rehab_env.human import DISTRIBUTIONS, HumanProfile

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "agents" / "models").glob("*/config.json"))


def fingerprint(profile: dict | HumanProfile) -> str:
    """A person as canonical text (exact floats: JSON keeps a float's repr)."""
    if isinstance(profile, dict):
        profile = HumanProfile.from_dict(profile)
    return json.dumps(profile.to_dict(), sort_keys=True)


def reserved() -> dict[str, str]:
    """fingerprint -> id of every held-out and test person."""
    people = heldout.load() + suites.load_test_people()
    return {fingerprint(p["profile"]): p["id"] for p in people}


def seed_as_integer(seed: int | list[int]) -> int:
    """The integer seed numpy treats as the same entropy as the list ``seed`` (32-bit words,
    least significant first; trailing zero words drop out)."""
    if isinstance(seed, int):
        return seed
    return sum(int(w) << (32 * k) for k, w in enumerate(seed))


def training_people(seed: int, arms: int, episodes: int, env_kwargs: dict) -> list[dict]:
    """The first ``episodes`` people of arms 0..arms-1 of a batch seeded ``seed``, drawn
    as training draws them (BatchedRehabArm, seed(), reset(), autoreset at the episode's end;
    a run that draws a task per episode, RehabArm-v1, trains on single envs: SB3's DummyVecEnv
    seeds env i with seed + i and resets it unseeded at each episode's end)."""
    if env_kwargs.get("task_distribution") is not None:
        people = []
        for i in range(arms):
            env = RehabArmEnv(**env_kwargs)
            env.reset(seed=seed + i)
            people.append(env.profile.to_dict())
            for _ in range(episodes - 1):
                env.reset()
                people.append(env.profile.to_dict())
        return people
    venv = BatchedRehabArm(arms, **env_kwargs)
    venv.seed(seed)
    venv.reset()
    people = [e.profile.to_dict() for e in venv.envs]
    for _ in range(episodes - 1):
        for _ in range(venv.envs[0].n_steps):
            venv.step_async(np.zeros((arms, 2)))
            venv.step_wait()
        people += [e.profile.to_dict() for e in venv.envs]
    venv.close()
    return people


def test_every_stored_seed_reproduces_its_person():
    """The seeds in the files are the ones the people came from (so the seed checks below
    are about the people themselves)."""
    for p in heldout.load() + suites.load_test_people():
        drawn = DISTRIBUTIONS[p["distribution"]].sample(np.random.default_rng(p["seed"]))
        assert fingerprint(drawn) == fingerprint(p["profile"]), p["id"]
    assert suites.load_test_people() == json.loads(json.dumps(suites.generate_test_people()))


def test_seed_lists_are_distinct_and_no_integer_seed_reaches_them():
    seeds = [p["seed"] for p in heldout.load() + suites.load_test_people()]
    as_int = [seed_as_integer(s) for s in seeds]
    assert len(set(as_int)) == len(seeds)  # held-out and test streams all differ
    assert min(as_int) >= 2**64  # beyond every 64-bit integer seed (runs use 0, 1, ... + 10000)
    # the equivalence the bound rests on: numpy reads the list as that integer
    s = seeds[-1]
    assert np.random.default_rng(s).random() == np.random.default_rng(seed_as_integer(s)).random()
    assert np.random.default_rng([7, 0, 0]).random() == np.random.default_rng(7).random()


def test_first_training_people_of_many_seeds_are_never_held_out_or_test_people():
    """An arm's first person is DISTRIBUTIONS['train'] drawn from default_rng(its seed):
    checked for a batch, then used for arm seeds 0-599 and their evaluation streams."""
    first = training_people(3, 2, 1, {"human_distribution": "train"})
    for i, p in enumerate(first):
        assert fingerprint(p) == fingerprint(DISTRIBUTIONS["train"].sample(np.random.default_rng(3 + i)))
    taken = reserved()
    for seed in [*range(600), *range(EVAL_SEED_OFFSET, EVAL_SEED_OFFSET + 600)]:
        key = fingerprint(DISTRIBUTIONS["train"].sample(np.random.default_rng(seed)))
        assert key not in taken, (seed, taken.get(key))


@pytest.mark.parametrize("config", SHIPPED, ids=lambda p: p.parent.name)
def test_shipped_runs_training_and_evaluation_people_are_not_reserved(config):
    """The shipped runs' own streams (their seed, env_kwargs), the first people of their
    first arms and evaluation arms, later episodes included."""
    cfg = json.loads(config.read_text())["config"]
    taken = reserved()
    train = training_people(cfg["seed"], min(cfg["n_envs"], 3), 2, cfg["env_kwargs"])
    evaluation = training_people(cfg["seed"] + EVAL_SEED_OFFSET, 2, 2, cfg["env_kwargs"])
    assert len({fingerprint(p) for p in train}) == len(train)  # each episode a new person
    for p in train + evaluation:
        assert fingerprint(p) not in taken, taken.get(fingerprint(p))


def test_a_test_set_drawn_from_a_training_seed_would_be_caught():
    """The check itself can fail: a person drawn with default_rng(0) is training's first."""
    leaked = DISTRIBUTIONS["train"].sample(np.random.default_rng(0))
    first = training_people(0, 1, 1, {"human_distribution": "train"})[0]
    assert fingerprint(leaked) == fingerprint(first)
    assert seed_as_integer([0]) < 2**64
