"""A training population of people and tasks from files (issue 24 item 7): the lists, the env
that draws from them, and `rehab train --people FILE --tasks FILE`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from controllers.trajectory import TASKS, TaskDistribution, TaskList, get_task
from experiments import cli
from rehab_env.env import V1_DEFAULTS, RehabArmEnv
from rehab_env.human import HumanProfile, PeopleList, PersonDistribution

PEOPLE = [{"participation": 0.2}, {"participation": 0.9, "stiffness": 250.0}, {"participation": 0.5}]
TASK_LIST = ["centre_out_0", "circle", {"waypoints": [[0.45, 0.05], [0.3, 0.05]], "durations": [5.0]}]


def test_a_people_list_draws_only_its_people_the_same_for_a_seed() -> None:
    dist = PersonDistribution.get({"people": PEOPLE})
    assert isinstance(dist, PeopleList)
    listed = {json.dumps(HumanProfile.from_dict(p).to_dict(), sort_keys=True) for p in PEOPLE}
    rng = np.random.default_rng(0)
    drawn = [json.dumps(dist.sample(rng).to_dict(), sort_keys=True) for _ in range(60)]
    assert set(drawn) == listed  # every one of them, and nobody else
    again = [json.dumps(dist.sample(np.random.default_rng(0)).to_dict(), sort_keys=True)]
    assert again[0] == drawn[0]
    with pytest.raises(ValueError, match="entry 1"):
        PersonDistribution.get({"people": [{"participation": 0.5}, {"participation": "high"}]})
    with pytest.raises(ValueError, match=r"unknown people list key\(s\) \['extra'\]"):
        PersonDistribution.get({"people": PEOPLE, "extra": 1})


def test_a_task_list_draws_only_its_tasks_and_the_env_checks_them_all() -> None:
    dist = TaskDistribution.get({"tasks": TASK_LIST})
    assert isinstance(dist, TaskList)
    listed = {json.dumps(get_task(t).to_dict(), sort_keys=True) for t in TASK_LIST}
    env = RehabArmEnv(task_distribution={"tasks": TASK_LIST}, person_distribution={"people": PEOPLE})
    seen = set()
    for seed in range(30):
        _, info = env.reset(seed=seed)
        seen.add(json.dumps(info["task"], sort_keys=True))
        assert env.n_steps == int(round(env.task.total_time / env.action_dt))
    assert seen == listed
    outside = {"waypoints": [[0.5, 0.0], [0.95, 0.0]], "durations": [5.0]}  # beyond the 0.8 m reach
    with pytest.raises(ValueError, match="workspace"):
        RehabArmEnv(task_distribution={"tasks": ["circle", outside]})  # refused when built
    with pytest.raises(ValueError, match="entry 0"):
        TaskList(("no_such_task",))
    with pytest.raises(ValueError, match=r"unknown task list key\(s\) \['extra'\]"):
        TaskDistribution.get({"tasks": TASK_LIST, "extra": 1})
    assert TASKS["circle"].to_dict() == get_task("circle").to_dict()


@pytest.fixture
def seen(monkeypatch) -> dict:
    """What `rehab train` would train: the trainer replaced by one that keeps its config."""
    from agents import train as train_mod

    seen: dict = {}

    def fake_train(config, out, **kwargs):
        seen["config"] = config
        (out / "config.json").write_text(json.dumps({"wall_seconds": 1.0, "steps_per_second": 1.0}))

    monkeypatch.setattr(train_mod, "train", fake_train)
    return seen


def test_rehab_train_takes_people_and_tasks_from_files(tmp_path, capsys, seen) -> None:
    people, tasks = tmp_path / "people.json", tmp_path / "tasks.json"
    people.write_text(json.dumps(PEOPLE))
    tasks.write_text(json.dumps(TASK_LIST))
    argv = ["train", "--algo", "sac", "--people", str(people), "--tasks", str(tasks),
            "--model-dir", str(tmp_path / "run"), "--no-progress"]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    config = seen["config"]
    assert config.vec_env == "dummy"  # a task per episode: single envs
    assert "human_distribution" in config.env_kwargs and "person_distribution" not in config.env_kwargs
    assert [HumanProfile.from_dict(p) for p in config.env_kwargs["human_distribution"]["people"]] == [
        HumanProfile.from_dict(p) for p in PEOPLE
    ]
    assert config.env_kwargs["task_distribution"] == {"tasks": TASK_LIST}
    RehabArmEnv(**config.env_kwargs).reset(seed=0)  # what the trainer gets builds and runs
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(["circle", {"waypoints": [[0.5, 0.0], [0.95, 0.0]], "durations": [5.0]}]))
    argv = ["train", "--algo", "sac", "--tasks", str(bad), "--model-dir", str(tmp_path / "r2")]
    assert cli.main(argv) == 2
    assert "bad.json[1]" in capsys.readouterr().err


def test_rehab_train_session_trains_v1_in_sessions_of_the_drawn_person(tmp_path, capsys, seen) -> None:
    argv = ["train", "--algo", "sac", "--env", "v1", "--session", "5", "--model-dir", str(tmp_path / "run"),
            "--no-progress"]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    config = seen["config"]
    assert config.env_kwargs["session"] == 5
    env = RehabArmEnv(**{**V1_DEFAULTS, **config.env_kwargs})
    _, info = env.reset(seed=0)
    assert (info["trial"], info["session"]) == (0, 0)
    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--algo", "sac", "--session", "0", "--model-dir", str(tmp_path / "r")])
    assert exit_.value.code == 2 and "--session: 0 is not a count" in capsys.readouterr().err
