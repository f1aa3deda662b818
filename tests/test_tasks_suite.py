"""The benchmark's task families beyond the paper's A -> C reach: the eight centre-out reaches
(MIT-Manus) and the circle, and the task's direction of motion d(t) that the person's effort,
slacking and learning are taken along (the compiled path against the numpy reference)."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rehab_env
from agents.registry import make_policy
from agents.vec_env import BatchedRehabArm
from controllers.trajectory import (
    CENTRE_OUT,
    CENTRE_OUT_CENTRE,
    CENTRE_OUT_RADIUS,
    CIRCLE,
    TASKS,
    Circle,
    Task,
    get_task,
)
from rehab_env.env import RehabArmEnv
from rehab_env.hotpath import PlanCol
from rehab_env.human import Human, HumanProfile, gallery
from rehab_env.reference import ReferenceEpisode

PAPER_PEAK_SPEED = 1.875 * 0.3 / 10.0  # m/s: A -> C, 0.3 m in 10 s
FOLLOWER = {"effort": 0.0}  # p = 1 (K_h = 300 N/m), following the plan, no push


def constant_episode(task, human=None, stiffness=100.0, seed=0, **kwargs):
    """One episode under ``constant:<stiffness>``: (env, steps, infos)."""
    env = RehabArmEnv(task=task, human=human, **kwargs)
    policy = make_policy(f"constant:{stiffness:g}", env)
    obs, _ = env.reset(seed=seed)
    policy.reset()
    infos, done = [], False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        infos.append(info)
        done = terminated or truncated
    assert not terminated
    return env, infos


def series(infos, key):
    return np.array([info[key] for info in infos])


# ---------------------------------------------------------------- centre-out: geometry
def test_centre_out_targets_lie_on_the_circle_45_degrees_apart():
    assert CENTRE_OUT == tuple(f"centre_out_{k}" for k in range(8))
    for k, name in enumerate(CENTRE_OUT):
        task = TASKS[name]
        assert isinstance(task, Task) and len(task.durations) == 1
        np.testing.assert_array_equal(task.start, CENTRE_OUT_CENTRE)
        offset = task.end - task.start
        assert np.linalg.norm(offset) == pytest.approx(CENTRE_OUT_RADIUS, abs=1e-11)
        angle = math.degrees(math.atan2(offset[1], offset[0])) % 360.0
        assert angle == pytest.approx(45.0 * k, abs=1e-8)
        # the paper's peak speed (1.875 h / T), within 2 %
        assert 1.875 * CENTRE_OUT_RADIUS / task.total_time == pytest.approx(PAPER_PEAK_SPEED, rel=0.02)


@pytest.mark.parametrize("k", range(8))
def test_each_centre_out_target_is_reached(k):
    """constant:100 N/m: a follower ends on the target (< 1 mm) tracking within 5 mm; the
    default person (p = 1, 2 N of effort along d) ends past it by the closed form
    f / (K_r + K_h) = 2 / (100 + 300) = 5 mm along the reach's direction d."""
    task = TASKS[CENTRE_OUT[k]]
    env, infos = constant_episode(CENTRE_OUT[k], FOLLOWER)
    assert len(infos) == round(task.total_time * 10.0)
    assert np.linalg.norm(env.plant.handle_position() - task.end) < 1e-3
    assert np.linalg.norm(series(infos, "tracking_error"), axis=1).max() < 5e-3
    env, _ = constant_episode(CENTRE_OUT[k])
    d = task.direction(task.total_time)
    np.testing.assert_allclose(env.plant.handle_position() - task.end, 2.0 / 400.0 * d, atol=5e-4)


# ---------------------------------------------------------------- the circle: geometry
T_SAMPLES = np.linspace(-1.0, 11.0, 2401)


@pytest.mark.parametrize("circle", [CIRCLE, Circle((0.3, 0.1), 0.05, 4.0, 30.0, True, 0.5, 1.0)])
def test_the_circle_stays_on_its_radius_starts_and_ends_at_rest_and_closes(circle):
    pos, vel, acc = circle.evaluate(T_SAMPLES)
    radius = np.linalg.norm(pos - np.asarray(circle.centre), axis=1)
    np.testing.assert_allclose(radius, circle.radius, rtol=1e-14)
    t0, t1 = circle.hold_start, circle.hold_start + circle.duration
    for t in (T_SAMPLES[0], t0, t1, circle.total_time, T_SAMPLES[-1]):
        p, v, a = circle.evaluate(t)
        np.testing.assert_array_equal(v, 0.0)
        np.testing.assert_allclose(a, 0.0, atol=1e-15)
        np.testing.assert_allclose(p, circle.start, atol=1e-15)  # at rest on the start point
    np.testing.assert_allclose(circle.end, circle.start, atol=1e-15)  # it closes
    # one full turn, in its sense: the unwrapped angle goes 0 -> +-2 pi
    rel = pos - np.asarray(circle.centre)
    turn = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    assert turn[-1] - turn[0] == pytest.approx(-2 * math.pi if circle.clockwise else 2 * math.pi)
    # velocity and acceleration are the derivatives of the position (central differences)
    h = 1e-4
    pos, vel, acc = circle.evaluate(np.arange(-0.5, circle.total_time + 0.5, h))
    np.testing.assert_allclose((pos[2:] - pos[:-2]) / (2 * h), vel[1:-1], atol=1e-8)
    np.testing.assert_allclose((vel[2:] - vel[:-2]) / (2 * h), acc[1:-1], atol=2e-5)  # O(h) at the jerk steps
    assert np.abs(vel).max() > 0.05


def test_the_circles_scalar_fast_path_equals_its_vectorised_form():
    circle = Circle((0.3, 0.1), 0.05, 4.0, 30.0, True, 0.5, 1.0)
    pos, vel, acc = circle.evaluate(T_SAMPLES[::40])
    for i, t in enumerate(T_SAMPLES[::40]):
        for got, want in zip(circle.evaluate(float(t)), (pos[i], vel[i], acc[i]), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-16)


# ---------------------------------------------------------------- direction of motion
@pytest.mark.parametrize("circle", [CIRCLE, Circle((0.3, 0.1), 0.05, 4.0, 30.0, True, 0.5, 1.0)])
def test_the_circles_direction_is_its_unit_tangent_along_the_motion(circle):
    pos, vel, _ = circle.evaluate(T_SAMPLES)
    d = circle.direction(T_SAMPLES)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-15)
    np.testing.assert_allclose(np.sum(d * (pos - np.asarray(circle.centre)), axis=1), 0.0, atol=1e-16)
    speed = np.linalg.norm(vel, axis=1)
    moving = speed > 1e-9
    assert moving.sum() > 700 and (~moving).sum() > 100  # both at rest and moving were sampled
    cosine = np.sum(d[moving] * vel[moving], axis=1) / speed[moving]
    np.testing.assert_allclose(cosine, 1.0, rtol=1e-12)
    for t in (-1.0, 0.3, 11.0):  # scalar form, at rest too
        np.testing.assert_allclose(circle.direction(t), circle.direction(np.array([t]))[0], rtol=1e-15)
    sense = -1.0 if circle.clockwise else 1.0  # at rest on the start point: its tangent
    phi = math.radians(circle.start_angle)
    np.testing.assert_allclose(circle.direction(-1.0), sense * np.array([-math.sin(phi), math.cos(phi)]))


@pytest.mark.parametrize("name", ["reach_ac", "identification", "centre_out_5"])
def test_a_one_segment_tasks_direction_is_start_to_end_at_every_time(name):
    task = TASKS[name]
    h = task.end - task.start
    d = h / max(float(np.linalg.norm(h)), 1e-12)  # what the person used before d(t)
    np.testing.assert_array_equal(task.direction(T_SAMPLES), np.tile(d, (T_SAMPLES.size, 1)))
    for t in (-1.0, 0.0, 5.0, task.total_time, 20.0):
        np.testing.assert_array_equal(task.direction(t), d)


def test_a_waypoint_tasks_direction_is_the_active_segments():
    """Before the first segment: its direction; a repeated waypoint (a hold) keeps the last
    moving segment's; after the end: the last segment's."""
    task = Task(((0.5, 0.0), (0.3, 0.0), (0.3, 0.0), (0.3, 0.2)), (1.0, 0.5, 2.0), hold_start=0.25)
    t = np.array([0.0, 0.25, 1.2, 1.25, 1.7, 1.75, 3.0, 3.75, 9.0])
    want = [[-1, 0], [-1, 0], [-1, 0], [-1, 0], [-1, 0], [0, 1], [0, 1], [0, 1], [0, 1]]
    np.testing.assert_array_equal(task.direction(t), want)
    np.testing.assert_array_equal([task.direction(x) for x in t], want)
    assert not Task(((0.4, 0.0), (0.4, 0.0)), (1.0,)).moves
    np.testing.assert_array_equal(Task(((0.4, 0.0), (0.4, 0.0)), (1.0,)).direction(0.5), [0.0, 0.0])


def test_the_persons_effort_follows_the_circles_tangent():
    """f_des = effort d(t): the voluntary force of each control period (action_rate = control
    rate: every period in info) is 2 N along the tangent at the period's start; at the end
    the hand rests past the start point by f / (K_r + K_h) along the closing tangent (+y)."""
    env, infos = constant_episode("circle", action_rate=100.0)
    t = np.arange(len(infos)) * env.control_dt
    want = 2.0 * CIRCLE.direction(t)
    np.testing.assert_allclose(series(infos, "voluntary_force"), want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(env.plant.handle_position() - CIRCLE.end, [0.0, 2.0 / 400.0], atol=5e-4)
    np.testing.assert_array_equal(env._plan[: t.size, PlanCol.dir_x :], CIRCLE.direction(t))


def test_the_error_along_the_task_integrates_the_error_along_the_tangent():
    """The person's task_error_integral (what learning feeds on) is sum e(t_m) . d(t_m) dt
    over the samples, with the circle's d(t)."""
    env, infos = constant_episode("circle", {"participation": 0.3}, action_rate=100.0)
    t = np.arange(1, len(infos) + 1) * env.control_dt
    along = np.sum(series(infos, "tracking_error") * CIRCLE.direction(t), axis=1)
    np.testing.assert_allclose(series(infos, "task_error_integral"), np.cumsum(along) * env.control_dt,
                               rtol=1e-9, atol=1e-15)  # fmt: skip
    assert abs(infos[-1]["task_error_integral"]) > 1e-4


# ---------------------------------------------------------------- compiled == numpy reference
#: A person who lags the plan by 0.5 s (so the robot assists), pushes 1 N along the task,
#: slacks with the assistance and carries a learned command (the gallery's slacker's learning).
SLACKING_LEARNER = {"participation": 1.0, "intent_lead": -0.5, "effort": 1.0,
                    "slacking": {"gain": 0.3, "time_constant": 0.5},
                    "learning": gallery()["slacker"]["profile"]["learning"]}  # fmt: skip


@pytest.mark.parametrize("task", ["circle", "centre_out_3"])
def test_compiled_person_equals_the_numpy_reference_along_a_changing_direction(task):
    """Effort, slacking and a learned command (u = 3 N along d(t)), on the circle (d turns)
    and on a diagonal centre-out reach: the env (direction columns of the plan table, the
    kernels) against ReferenceEpisode (PersonDynamics given Human.direction(t))."""
    person = HumanProfile.from_dict(SLACKING_LEARNER)
    kwargs = {"task": task}
    env = RehabArmEnv(**kwargs)
    reference = ReferenceEpisode(kwargs, person, 4)
    env.reset(seed=4, options={"human": SLACKING_LEARNER})
    actions = np.random.default_rng(8).uniform(-1, 1, (env.n_steps, 2)).astype(np.float32)
    names = {"slack": "slack", "learned_command": "learned_command", "person_work": "work_person",
             "robot_work": "work_robot", "task_error_integral": "error_integral",
             "voluntary_force": "force"}  # fmt: skip
    slack = []
    for k, a in enumerate(actions):
        obs_ref, r_ref = reference.step(a)
        obs, r, _, _, info = env.step(a)
        np.testing.assert_allclose(obs, obs_ref, rtol=3e-7, atol=1e-9, err_msg=f"step {k}")
        assert r == pytest.approx(r_ref, rel=1e-8, abs=1e-12), k
        for key, attr in names.items():
            want = getattr(reference.person, attr)
            np.testing.assert_allclose(info[key], want, rtol=1e-8, atol=1e-10, err_msg=f"{key}, step {k}")
        slack.append(info["slack"])
    assert min(slack) < 0.8 and info["learned_command"] == 3.0  # slacking acted; u carried
    turned = np.ptp(env._plan[:, PlanCol.dir_x :], axis=0)
    assert (turned.max() > 1.9) == (task == "circle")  # the circle's d(t) turned all the way round


def test_a_batch_on_the_circle_equals_single_envs():
    """vector.py carries the plan's direction columns: each arm equals its single env."""
    people = [{"human": SLACKING_LEARNER}, {"human": {"effort": 2.0}}]
    batch = BatchedRehabArm(n_envs=2, physics="loop", task="circle")
    batch.seed(7)
    batch.set_options(people)
    obs = [batch.reset()]
    singles = [RehabArmEnv(task="circle") for _ in people]
    single_obs = [[e.reset(seed=7 + i, options=people[i])[0]] for i, e in enumerate(singles)]
    actions = np.random.default_rng(3).uniform(-1, 1, (30, 2, 2)).astype(np.float32)
    for a in actions:
        obs.append(batch.step(a)[0])
        for i, e in enumerate(singles):
            single_obs[i].append(e.step(a[i])[0])
    batch.close()
    for i in range(2):
        np.testing.assert_array_equal(np.array(obs)[:, i], np.array(single_obs[i]))


# ---------------------------------------------------------------- the registered env
@pytest.mark.parametrize(("task", "action_rate"), [("circle", 10.0), ("centre_out_3", 20.0)])
def test_gym_make_runs_a_whole_episode_of_the_task_and_passes_check_env(task, action_rate):
    env = gym.make(rehab_env.ENV_ID, task=task, action_rate=action_rate)
    steps = round(TASKS[task].total_time * action_rate)
    assert env.unwrapped.n_steps == steps and env.spec.max_episode_steps == steps
    env.reset(seed=0)
    n, done = 0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        n, done = n + 1, terminated or truncated
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
    assert n == steps and truncated and not terminated
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


# ---------------------------------------------------------------- plain data and errors
def test_task_dicts_round_trip_and_the_old_dicts_load_unchanged():
    assert get_task(CIRCLE.to_dict()) == CIRCLE
    assert CIRCLE.to_dict()["kind"] == "circle"
    reach = TASKS["reach_ac"]
    assert "kind" not in reach.to_dict()
    assert get_task(reach.to_dict()) == reach
    assert get_task({**reach.to_dict(), "kind": "waypoints"}) == reach
    env = RehabArmEnv(task={"kind": "circle", "centre": [0.35, 0.0], "radius": 0.08, "duration": 10})
    assert env.task == CIRCLE and env.n_steps == 100


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"radius": -0.08}, r"circle radius must be a positive, finite length in m, got -0.08"),
        ({"radius": 0.0}, r"radius .* got 0.0"),
        ({"duration": 0.0}, r"circle duration must be a finite time in s, > 0, got 0.0"),
        ({"duration": float("inf")}, r"circle duration .* got inf"),
        (
            {"centre": [float("nan"), 0.0]},
            r"circle centre must be a finite point \(x, y\) in m, got \(nan, 0.0\)",
        ),
        ({"centre": [0.35]}, r"circle centre must be a finite point"),
        ({"hold_end": -1.0}, r"circle hold_end must be a finite time in s, >= 0, got -1.0"),
        ({"start_angle": float("nan")}, r"start_angle must be a finite angle in deg"),
        ({"clockwise": "yes"}, r"clockwise must be True or False, got 'yes'"),
        ({"diameter": 0.1}, r"unknown circle task key\(s\) \['diameter'\]"),
        ({"kind": "square"}, r"unknown task kind 'square'; kinds are \['circle', 'path', 'waypoints'\]"),
    ],
)
def test_bad_circles_raise_naming_the_value_and_the_fix(data, match):
    with pytest.raises(ValueError, match=match):
        get_task({**CIRCLE.to_dict(), **data})


def test_a_circle_needs_its_centre_radius_and_duration():
    with pytest.raises(ValueError, match="needs 'radius'"):
        get_task({"kind": "circle", "centre": [0.35, 0.0], "duration": 10.0})


def test_the_person_on_the_circle_has_a_direction_everywhere():
    """A circle ends where it starts, yet effort, slacking and learning work on it; a task
    that does not move at all still refuses them."""
    Human(HumanProfile.from_dict(SLACKING_LEARNER), CIRCLE, np.random.default_rng(0))
    still = Task(((0.4, 0.0), (0.4, 0.0)), (1.0,))
    with pytest.raises(ValueError, match="does not move, so it has no direction for effort"):
        Human(HumanProfile(effort=1.0), still, np.random.default_rng(0))
