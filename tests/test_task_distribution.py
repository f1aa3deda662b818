"""Tasks drawn per episode: seeded, at the kinds' weights, inside the env's limits, at the paper's speeds."""

import json
import math

import numpy as np
import pytest

from controllers.kinematics import reachable_annulus
from controllers.safety import SafetyLimits
from controllers.trajectory import (
    CENTRE_OUT,
    CIRCLE,
    DISTRIBUTION_KINDS,
    TASK_DISTRIBUTIONS,
    TASKS,
    Circle,
    Task,
    TaskDistribution,
    check_in_workspace,
    check_speed,
    get_task,
    peak_speed,
)
from rehab_env.chain import WORKSPACE_MARGIN
from rehab_env.env import RehabArmEnv
from rehab_env.plant import RehabPlant

LINKS = RehabPlant().link_lengths
R_IN, R_OUT = reachable_annulus(*LINKS)
LO, HI = R_IN + WORKSPACE_MARGIN, R_OUT - WORKSPACE_MARGIN  # what the env checks a task against
MAX_SPEED = SafetyLimits().max_speed
AC = TASKS["reach_ac"]
AC_SPEED = float(np.linalg.norm(AC.end - AC.start)) / AC.durations[0]  # 0.3 m / 10 s
CIRCLE_SPEED = 2 * math.pi * CIRCLE.radius / CIRCLE.duration
WORKSPACE = TASK_DISTRIBUTIONS["workspace"]


def draws(n, seed=0, dist=WORKSPACE):
    rng = np.random.default_rng(seed)
    return [dist.draw(rng) for _ in range(n)]


def test_the_defaults_are_the_envs_arm_margin_and_speed_limit():
    d = TaskDistribution()
    assert d.link_lengths == LINKS and d.workspace_margin == WORKSPACE_MARGIN and d.max_speed == MAX_SPEED
    assert d.workspace == pytest.approx((LO, HI))


def test_the_same_seed_gives_the_same_tasks_and_another_seed_others():
    first = [t.to_dict() for _, t in draws(50, seed=3)]
    assert first == [t.to_dict() for _, t in draws(50, seed=3)]
    assert first != [t.to_dict() for _, t in draws(50, seed=4)]
    rng = np.random.default_rng(3)
    assert [WORKSPACE.sample(rng).to_dict() for _ in range(50)] == first  # sample is draw's task


def test_kind_frequencies_are_the_weights_within_a_binomial_bound():
    n = 400
    counts = {kind: 0 for kind in DISTRIBUTION_KINDS}
    for kind, _ in draws(n, seed=1):
        counts[kind] += 1
    total = sum(WORKSPACE.weights.values())
    for kind in DISTRIBUTION_KINDS:
        p = WORKSPACE.weights[kind] / total
        assert abs(counts[kind] - n * p) <= 4 * math.sqrt(n * p * (1 - p)), (kind, counts)
    only = TaskDistribution(weights={"circle": 1.0, "reach": 0.0})
    assert {kind for kind, _ in draws(50, dist=only)} == {"circle"}


def test_each_kind_draws_the_task_it_names():
    for kind, task in draws(200, seed=2):
        if kind == "reach_ac":
            assert task == AC
        elif kind == "centre_out":
            assert task in [get_task(name) for name in CENTRE_OUT]
        elif kind == "circle":
            assert isinstance(task, Circle)
        else:
            assert kind == "reach" and isinstance(task, Task) and len(task.durations) == 1


def test_500_tasks_pass_the_envs_workspace_and_speed_checks_and_round_trip():
    for _, task in draws(500, seed=5):
        check_in_workspace(task, LO, HI)
        check_speed(task, MAX_SPEED)
        assert get_task(json.loads(json.dumps(task.to_dict()))) == task


def test_a_reach_keeps_the_papers_average_and_peak_speed():
    reaches = [t for kind, t in draws(300, seed=6) if kind == "reach"]
    assert len(reaches) > 50
    for task in reaches:
        length, duration = float(np.linalg.norm(task.end - task.start)), task.durations[0]
        assert length / duration == pytest.approx(AC_SPEED, rel=1e-12)
        assert 0.1 <= length <= 0.3 + 1e-12
        assert duration / 0.1 == pytest.approx(round(duration / 0.1), abs=1e-9)  # whole actions
        # minimum jerk: peak 15/8 h / T at mid-move, the same as A -> C's
        assert peak_speed(task)[0] == pytest.approx(15 / 8 * AC_SPEED, rel=1e-9)
        assert peak_speed(task)[0] == pytest.approx(peak_speed(AC)[0], rel=1e-9)
    lengths = [float(np.linalg.norm(t.end - t.start)) for t in reaches]
    assert max(lengths) - min(lengths) > 0.15  # the range is used, not one length


def test_a_circle_keeps_the_presets_tangential_speed_and_lies_inside():
    circles = [t for kind, t in draws(300, seed=7) if kind == "circle"]
    assert len(circles) > 30
    for c in circles:
        assert 2 * math.pi * c.radius / c.duration == pytest.approx(CIRCLE_SPEED, rel=1e-12)
        assert 0.04 - 1e-12 <= c.radius <= 0.12 + 1e-12
        centre = math.hypot(*c.centre)
        assert LO <= centre - c.radius and centre + c.radius <= HI
        assert peak_speed(c)[0] == pytest.approx(peak_speed(CIRCLE)[0], rel=1e-6)
    assert {c.clockwise for c in circles} == {True, False}


def test_a_narrower_radius_range_is_kept():
    d = TaskDistribution(radius_range=(0.25, 0.6), weights={"reach": 1.0, "circle": 1.0})
    for _, task in draws(100, dist=d):
        check_in_workspace(task, 0.25, 0.6)


@pytest.mark.parametrize(
    "spec, named",
    [
        ({"weights": {"reach": -1.0}}, "-1.0"),
        ({"weights": {"reach": 0.0, "circle": 0}}, "all be zero"),
        ({"weights": {"spiral": 1.0}}, "'spiral'"),
        ({"weights": {"reach": float("nan")}}, "nan"),
        ({"wieghts": {"reach": 1.0}}, "'wieghts'"),
        ({"reach_length": [0.3, 0.1]}, "(0.3, 0.1)"),
        ({"radius_range": [0.01, 0.5]}, "(0.01, 0.5)"),
        ({"max_speed": 0.05}, "max_speed 0.05"),
        ({"weights": {"reach": 1.0}, "radius_range": [0.3, 0.302]}, "no segment that long"),
        ({"circle_radius": [0.04, 0.5]}, "does not fit"),
        ({"max_tries": 0}, "max_tries"),
    ],
)
def test_a_bad_spec_is_refused_naming_the_value(spec, named):
    with pytest.raises(ValueError) as err:
        TaskDistribution.get(spec)
    assert named in str(err.value)


def test_get_reads_a_preset_a_dict_and_its_own_dict():
    assert TaskDistribution.get("workspace") is WORKSPACE
    with pytest.raises(ValueError, match="'nowhere'.*workspace"):
        TaskDistribution.get("nowhere")
    spec = {"weights": {"reach": 1.0}, "reach_length": [0.15, 0.2]}
    d = TaskDistribution.get(spec)
    assert d.reach_length == (0.15, 0.2)
    assert TaskDistribution.get(json.loads(json.dumps(d.to_dict()))) == d


@pytest.mark.parametrize("kind", DISTRIBUTION_KINDS)
def test_each_kind_runs_in_the_env(kind):
    dist = TaskDistribution(weights={kind: 1.0})
    task = dist.sample(np.random.default_rng(8))
    env = RehabArmEnv(task=task)
    obs, _ = env.reset(seed=0)
    assert env.n_steps == round(task.total_time / env.action_dt)
    np.testing.assert_allclose(env.task.start, task.start)
    for _ in range(5):
        obs, reward, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward) and not terminated


def test_the_v1_preset_draws_only_in_its_frontal_sector() -> None:
    from controllers.trajectory import TASK_DISTRIBUTIONS

    dist = TASK_DISTRIBUTIONS["workspace"]
    assert dist.max_angle == 60.0 and dist.radius_range == (0.15, 0.75)
    rng = np.random.default_rng(7)
    for _ in range(200):
        kind, task = dist.draw(rng)
        if kind not in ("reach", "circle"):  # the presets are given, not drawn
            continue
        x, _, _ = task.evaluate(np.linspace(0.0, task.total_time, 200))
        angle = np.degrees(np.arctan2(x[:, 1], x[:, 0]))
        r = np.hypot(x[:, 0], x[:, 1])
        assert np.all(np.abs(angle) <= 60.0 + 1e-9), (kind, task.to_dict())
        assert np.all((r >= 0.15 - 1e-9) & (r <= 0.75 + 1e-9)), (kind, task.to_dict())
    unrestricted = [dist_free.draw(rng) for dist_free in [TaskDistribution()] * 200]
    behind = [t for k, t in unrestricted if k == "reach" and np.any(np.asarray(t.waypoints)[:, 0] < 0)]
    assert behind  # without the sector some reaches run behind the shoulder: the sector is what stops them
    with pytest.raises(ValueError, match="max_angle"):
        TaskDistribution(max_angle=120.0)
