"""RehabArm-v1: the relative observation, a person and a task drawn per episode, v1's names.

The physics, the rewards and the info of an episode are v0's under either observation; the
v1 observation is its table (controllers.observation.fill_observation_v1) of the v0
observation and the plan, compiled and in Python alike.
"""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest

import rehab_env  # noqa: F401  (registers the envs)
from controllers.observation import LOOKAHEAD_S, OBS_FIELDS, OBS_V1_FIELDS, OBS_V1_SIZE, lookahead_rows
from controllers.policies import PaperAdaptive
from rehab_env import ENV_ID_V1
from rehab_env.env import V1_DEFAULTS, RehabArmEnv
from rehab_env.human import DISTRIBUTIONS
from rehab_env.observation import observe_v1, observe_v1_reference


def _episode(env: RehabArmEnv, seed: int, steps: int, actions: np.ndarray) -> tuple[list, list, list]:
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(actions[k])
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, rewards, infos


def test_compiled_v1_observation_equals_the_python_loop() -> None:
    rng = np.random.default_rng(3)
    obs0 = rng.normal(size=(4, 19)).astype(np.float32)
    plan = rng.normal(size=(60, 6))
    step, rows, ahead = np.array([0, 7, 59, 30]), np.array([3, 0, 2]), np.array([20, 50, 100])
    a, b = np.full((4, OBS_V1_SIZE), 7.0, np.float32), np.full((4, OBS_V1_SIZE), 7.0, np.float32)
    observe_v1(obs0, plan, step, rows, ahead, 10.0, 0.01, a)
    observe_v1_reference(obs0, plan, step, rows, ahead, 10.0, 0.01, b)
    assert np.array_equal(a, b)
    assert np.all(a[1] == 7.0)  # an arm not in rows is left alone


def test_v1_observation_is_its_table_of_the_v0_observation_and_the_plan() -> None:
    env0, env1 = RehabArmEnv(task="circle"), RehabArmEnv(task="circle", observation="v1")
    n = env0.n_steps
    actions = np.random.default_rng(0).uniform(-1, 1, size=(n, 2))
    o0, r0, i0 = _episode(env0, 5, n, actions)
    o1, r1, i1 = _episode(env1, 5, n, actions)
    assert len(r1) == n
    assert r0 == r1  # the same physics and reward, bit for bit
    key = "interaction_force"
    assert all(np.array_equal(a[key], b[key]) for a, b in zip(i0, i1, strict=True))
    assert env1.observation_space.shape == (OBS_V1_SIZE,) and o1[0].shape == (OBS_V1_SIZE,)
    f0, f1 = OBS_FIELDS, OBS_V1_FIELDS
    rows = lookahead_rows(env1.control_dt)
    assert rows == [int(round(h / env1.control_dt)) for h in LOOKAHEAD_S]
    last = env1._plan.shape[0] - 1
    for k, (a, b) in enumerate(zip(o0, o1, strict=True)):
        m = k * env1.n_ctrl
        x = a[f0["position"]].astype(float)
        for name in ("velocity", "desired_velocity", "interaction_force", "robot_stiffness",
                     "estimated_stiffness", "estimated_damping"):  # fmt: skip
            assert np.array_equal(b[f1[name]], a[f0[name]]), name
        np.testing.assert_allclose(b[f1["tracking_error"]], a[f0["tracking_error"]], atol=1e-6)
        ahead = np.concatenate([env1._plan[min(m + r, last), :2] - x for r in rows])
        assert np.array_equal(b[f1["plan_ahead"]], ahead.astype(np.float32))
        assert np.array_equal(b[f1["target"]], (env1._plan[last, :2] - x).astype(np.float32))
        assert b[f1["direction"]] == pytest.approx(env1._plan[m, 4:6], abs=1e-6)
        to_go = max(env1.task.total_time - m * env1.control_dt, 0.0)
        assert b[f1["time_to_go"]][0] == pytest.approx(to_go, abs=1e-5)
    assert o1[-1][f1["time_to_go"]][0] == pytest.approx(0.0, abs=1e-5)  # the circle's end
    assert np.array_equal(o1[-1][f1["plan_ahead"]][:2], o1[-1][f1["target"]])  # clipped at the end


def test_v1_draws_a_task_and_a_person_per_episode_from_the_seed() -> None:
    env = gymnasium.make(ENV_ID_V1).unwrapped
    assert {k: getattr(env, k) is not None for k in ("task_distribution", "human_distribution")} == {
        "task_distribution": True, "human_distribution": True}  # fmt: skip
    tasks, people = [], []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        tasks.append(info["task"])
        people.append(env.profile.to_dict())
        assert env.n_steps == int(round(env.task.total_time / env.action_dt))
    assert len({str(t) for t in tasks}) > 1 and len({str(p) for p in people}) > 1
    _, info = env.reset(seed=2)
    assert info["task"] == tasks[2] and env.profile.to_dict() == people[2]  # same seed, same draws


def test_v1_episode_ends_at_its_own_task_length() -> None:
    env = RehabArmEnv(**V1_DEFAULTS)
    lengths = set()
    for seed in range(3):
        env.reset(seed=seed)
        n, steps, truncated, terminated = env.n_steps, 0, False, False
        while not (truncated or terminated):
            _, _, terminated, truncated, _ = env.step(np.zeros(2))
            steps += 1
        assert truncated and not terminated and steps == n  # a constant K_r runs the task to its end
        lengths.add(n)
    assert len(lengths) > 1  # the drawn tasks differ in length


def test_the_v1_observation_does_not_see_where_the_task_is() -> None:
    rng = np.random.default_rng(1)
    obs0 = rng.normal(size=(1, 19)).astype(np.float32)
    obs0[0, :2] = [0.4, 0.1]  # the handle's position
    plan = rng.normal(scale=0.1, size=(80, 6))
    moved_obs, moved_plan = obs0.copy(), plan.copy()
    moved_obs[0, :2] += np.float32(0.125)  # the handle and the plan moved by the same 0.125 m
    moved_plan[:, :2] += 0.125
    a, b = np.zeros((1, OBS_V1_SIZE), np.float32), np.zeros((1, OBS_V1_SIZE), np.float32)
    args = (np.array([30]), np.array([0]), np.array([20, 50, 100]), 8.0, 0.01)
    observe_v1(obs0, plan, args[0], args[1], args[2], args[3], args[4], a)
    observe_v1(moved_obs, moved_plan, args[0], args[1], args[2], args[3], args[4], b)
    np.testing.assert_allclose(a, b, atol=1e-6)  # (float32 rounding of the moved position aside)
    assert not np.allclose(a[0, :2], 0.0)


def test_person_is_the_same_argument_as_human() -> None:
    a, b = RehabArmEnv(human="spastic"), RehabArmEnv(person="spastic")
    assert a.default_human == b.default_human
    with pytest.raises(ValueError, match="not both"):
        RehabArmEnv(human="spastic", person="flaccid")
    env = RehabArmEnv()
    env.reset(seed=0, options={"person": "flaccid"})
    assert env.profile == RehabArmEnv(human="flaccid").default_human
    with pytest.raises(ValueError, match="observation must be one of"):
        RehabArmEnv(observation="v2")


def test_the_analytic_policies_refuse_a_v1_observation_by_name() -> None:
    env = RehabArmEnv(observation="v1")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="RehabArm-v0"):
        PaperAdaptive().act(obs)


def test_v1_passes_the_gymnasium_and_sb3_checkers() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(ENV_ID_V1)
    check_env(env.unwrapped, skip_render_check=True)
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(RehabArmEnv(**V1_DEFAULTS), warn=True)


def test_the_batched_arms_refuse_v1_settings_by_name() -> None:
    from rehab_env.vector import BatchedArms

    for kwargs in ({"task_distribution": "workspace"}, {"observation": "v1"}):
        with pytest.raises(ValueError, match="single envs"):
            BatchedArms(2, **kwargs)


def test_make_vec_of_v1_steps_single_envs() -> None:
    envs = gymnasium.make_vec(ENV_ID_V1, num_envs=2, vectorization_mode="sync")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, OBS_V1_SIZE)
    envs.close()


def test_v1_sessions_keep_the_drawn_person_and_task_across_trials_and_carry_their_learning() -> None:
    """Issue 24: people drawn with every feature, in sessions where it matters. A session's
    trials share the person and the task drawn at its start (so trial-to-trial learning,
    slacking and fatigue act across them), and the next session draws both again."""
    every = dataclasses.asdict(DISTRIBUTIONS["every_feature"])
    learner = {**every, "learning_probability": 1.0, "slacking_probability": 1.0}
    env = gymnasium.make(ENV_ID_V1, session=3, person_distribution=learner)
    base = env.unwrapped
    sessions = []
    _, info = env.reset(seed=4)
    for _ in range(3):
        trials = []
        for trial in range(3):
            if trial or sessions:
                _, info = env.reset()
            trials.append((info["trial"], info["session"], str(info["task"]), str(base.profile.to_dict()),
                           base.person_state))  # fmt: skip
            done = False
            while not done:
                _, _, terminated, truncated, info = env.step(np.full(2, -0.5))
                done = terminated or truncated
        sessions.append(trials)
    for s, trials in enumerate(sessions):
        assert [t[:2] for t in trials] == [(0, s), (1, s), (2, s)]
        assert len({t[2] for t in trials}) == 1 and len({t[3] for t in trials}) == 1  # one person, one task
        starts = [t[4] for t in trials]
        assert starts[0] != starts[1] and starts[1] != starts[2]  # learning and slacking carried over
    assert len({t[0][2] for t in sessions}) > 1 and len({t[0][3] for t in sessions}) == 3  # drawn again
