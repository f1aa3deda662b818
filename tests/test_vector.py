"""The batched environment: equal to N single environments, and usable by stable-baselines3."""

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy

from controllers.policies import PaperAdaptive
from rehab_env.env import RehabArmEnv
from rehab_env.vector import BatchedRehabArm

N = 3


def singles_rollout(actions, seed, **kwargs):
    envs = [RehabArmEnv(**kwargs) for _ in range(N)]
    obs = [np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])]
    rewards, positions = [], []
    for a in actions:
        out = [e.step(a[i]) for i, e in enumerate(envs)]
        obs.append(np.stack([o[0] for o in out]))
        rewards.append([o[1] for o in out])
        positions.append(np.stack([e.plant.handle_position() for e in envs]))
    return obs, np.array(rewards), positions


def batched_rollout(actions, seed, physics, **kwargs):
    venv = BatchedRehabArm(N, physics=physics, **kwargs)
    venv.seed(seed)
    obs, rewards, positions, dones = [venv.reset()], [], [], []
    for a in actions:
        o, r, d, infos = venv.step(a)
        obs.append(np.stack([info["terminal_observation"] if d[i] else o[i] for i, info in enumerate(infos)]))
        rewards.append(r)
        dones.append(d)
        positions.append(np.stack([e.plant.handle_position() for e in venv.envs]))
    venv.close()
    return obs, np.array(rewards), positions, np.array(dones)


@pytest.fixture(scope="module")
def actions():
    return np.random.default_rng(0).uniform(-1, 1, (100, N, 2)).astype(np.float32)


def test_batched_episodes_equal_single_environment_episodes(actions):
    kwargs = {"human_distribution": "train"}
    single_obs, single_r, _ = singles_rollout(actions, 5, **kwargs)
    batch_obs, batch_r, _, dones = batched_rollout(actions, 5, "loop", **kwargs)
    for a, b in zip(single_obs, batch_obs, strict=True):
        np.testing.assert_array_equal(a, b)  # every observation, bit for bit
    np.testing.assert_allclose(batch_r, single_r.astype(np.float32), rtol=0, atol=0)
    assert dones[-1].all() and not dones[:-1].any()  # all arms end with the 10 s task


def test_rollout_physics_stays_within_solver_tolerance_of_the_single_env():
    actions = np.full((100, N, 2), -0.5, np.float32)  # a constant K_r: no estimate-driven feedback
    _, single_r, single_pos = singles_rollout(actions, 2)
    _, batch_r, batch_pos, _ = batched_rollout(actions, 2, "rollout")
    np.testing.assert_allclose(np.array(batch_pos[:-1]), np.array(single_pos[:-1]), atol=1e-5)
    np.testing.assert_allclose(batch_r, single_r, atol=1e-3)


def test_batched_env_serves_stable_baselines3():
    venv = BatchedRehabArm(4)
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    mean, _ = evaluate_policy(PaperAdaptive.from_env(venv.envs[0]), venv, n_eval_episodes=4)
    assert np.isfinite(mean)
    venv.close()


def test_bad_arguments():
    with pytest.raises(ValueError, match="physics"):
        BatchedRehabArm(2, physics="gpu")
    with pytest.raises(ValueError, match="n_envs"):
        BatchedRehabArm(0)


def test_one_arm_resets_alone_and_the_others_go_on():
    venv = BatchedRehabArm(N)
    venv.seed(7)
    venv.reset()
    a = np.zeros((N, 2), np.float32)
    for _ in range(5):
        venv.step(a)
    before = venv._observation()
    venv._seeds = [None, 11, None]
    venv._reset_rows(np.array([1]))
    after = venv._observation()
    fresh = RehabArmEnv()
    obs0, _ = fresh.reset(seed=11)
    np.testing.assert_array_equal(after[1], obs0)  # the reset arm starts like a fresh env
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])  # the others are untouched
    assert venv.k.tolist() == [5, 0, 5]
    # and the reset arm then runs exactly like a fresh single env
    for _ in range(3):
        obs, *_ = venv.step(a)
        single, *_ = fresh.step(a[1])
    np.testing.assert_array_equal(obs[1], single)
    venv.close()
