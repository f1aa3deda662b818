"""The batched environment: equal to N single environments, and usable by stable-baselines3."""

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy

from agents.vec_env import BatchedRehabArm
from controllers.policies import PaperAdaptive
from rehab_env.env import RehabArmEnv
from rehab_env.human import profile_from_participation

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
        venv.sync_plants()  # the envs' chain states (their MjData are the batch's physics)
        positions.append(np.stack([e.plant.handle_position() for e in venv.envs]))
    venv.close()
    return obs, np.array(rewards), positions, np.array(dones)


@pytest.fixture(scope="module")
def actions():
    return np.random.default_rng(0).uniform(-1, 1, (100, N, 2)).astype(np.float32)


@pytest.mark.parametrize(
    "physics, estimator",
    [("compiled", "FFRLS"), ("loop", "FFRLS"), ("compiled", "closed_loop"), ("loop", "closed_loop")],
)
def test_batched_episodes_equal_single_environment_episodes(actions, physics, estimator):
    """Also with the closed-loop estimator: each arm's own probe, drawn from its own stream."""
    kwargs = {"human_distribution": "train", "estimator": estimator}
    single_obs, single_r, single_pos = singles_rollout(actions, 5, **kwargs)
    batch_obs, batch_r, batch_pos, dones = batched_rollout(actions, 5, physics, **kwargs)
    for a, b in zip(single_obs, batch_obs, strict=True):
        np.testing.assert_array_equal(a, b)  # every observation, bit for bit
    np.testing.assert_array_equal(batch_r, single_r.astype(np.float32))
    np.testing.assert_array_equal(np.array(batch_pos[:-1]), np.array(single_pos[:-1]))  # the plants too
    assert dones[-1].all() and not dones[:-1].any()  # all arms end with the 10 s task


def test_batched_info_equals_the_single_env_info():
    a = np.random.default_rng(3).uniform(-1, 1, (N, 2)).astype(np.float32)
    envs = [RehabArmEnv(passivity_filter=True) for _ in range(N)]
    for i, e in enumerate(envs):
        e.reset(seed=9 + i)
    venv = BatchedRehabArm(N, passivity_filter=True)
    venv.seed(9)
    venv.reset()
    for _ in range(3):
        _, _, _, infos = venv.step(a)
        singles = [e.step(a[i])[4] for i, e in enumerate(envs)]
    for got, want in zip(infos, singles, strict=True):
        assert got.keys() == want.keys()
        for key in want:
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    venv.close()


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
    with pytest.raises(ValueError, match="threads"):
        BatchedRehabArm(2, threads=0)
    venv = BatchedRehabArm(2)
    venv.reset()
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[np.nan, 0.0], [0.0, 0.0]], np.float32))
    venv.close()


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
    assert venv.elapsed_steps.tolist() == [5, 0, 5]
    # and the reset arm then runs exactly like a fresh single env
    for _ in range(3):
        obs, *_ = venv.step(a)
        single, *_ = fresh.step(a[1])
    np.testing.assert_array_equal(obs[1], single)
    venv.sync_plants()  # the arms' envs catch up: plant, chain state, step count
    np.testing.assert_array_equal(venv.envs[1].plant.handle_position(), fresh.plant.handle_position())
    assert venv.get_attr("time") == [pytest.approx(0.8), pytest.approx(0.3), pytest.approx(0.8)]
    np.testing.assert_array_equal(venv.get_attr("theta")[1], fresh.theta)
    venv.close()


def test_gymnasium_vector_env_equals_sync_vector_env_of_single_envs():
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from rehab_env.vector import RehabArmVectorEnv

    kwargs = {"human_distribution": "train", "action_rate": 20.0}
    sync = SyncVectorEnv(
        [lambda: RehabArmEnv(**kwargs) for _ in range(N)], autoreset_mode=AutoresetMode.SAME_STEP
    )
    vec = RehabArmVectorEnv(N, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert vec.observation_space == sync.observation_space and vec.action_space == sync.action_space
    o1, i1 = sync.reset(seed=4)
    o2, i2 = vec.reset(seed=4)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(i1["human_stiffness"], i2["human_stiffness"])
    actions = np.random.default_rng(2).uniform(-1, 1, (205, N, 2)).astype(np.float32)
    ends = 0
    for a in actions:  # one episode of 200 steps (10 s at 20 Hz), the autoreset, the next begun
        s_out, v_out = sync.step(a), vec.step(a)
        for x, y in zip(s_out[:4], v_out[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        for key in ("time", "reward_power", "robot_stiffness", "estimated_stiffness", "_time"):
            np.testing.assert_array_equal(s_out[4][key], v_out[4][key], err_msg=key)
        if "final_obs" in s_out[4]:
            ends += 1
            np.testing.assert_array_equal(s_out[4]["_final_obs"], v_out[4]["_final_obs"])
            np.testing.assert_array_equal(np.stack(s_out[4]["final_obs"]), np.stack(v_out[4]["final_obs"]))
    assert ends == 1
    assert isinstance(vec, gym.vector.VectorEnv)
    vec.close()
    sync.close()


def test_vector_env_takes_a_seed_per_arm():
    from rehab_env.vector import RehabArmVectorEnv

    vec = RehabArmVectorEnv(2, physics="loop")
    obs, _ = vec.reset(seed=[7, 3])
    np.testing.assert_array_equal(obs[1], RehabArmEnv().reset(seed=3)[0])
    with pytest.raises(ValueError, match="one seed per arm"):
        vec.reset(seed=[1, 2, 3])
    vec.close()


def test_make_vec_gives_the_native_batch():
    import gymnasium as gym

    import rehab_env
    from rehab_env.vector import RehabArmVectorEnv

    vec = gym.make_vec(rehab_env.ENV_ID, num_envs=2, action_rate=20.0)
    assert isinstance(vec, RehabArmVectorEnv) and vec.batch.n_ctrl == 5
    obs, _ = vec.reset(seed=0)
    sync = gym.make_vec(rehab_env.ENV_ID, num_envs=2, vectorization_mode="sync", action_rate=20.0)
    np.testing.assert_array_equal(obs, sync.reset(seed=0)[0])
    vec.close()
    sync.close()


def test_shared_settings_are_set_for_the_whole_batch_or_refused():
    from rehab_env.vector import RehabArmVectorEnv

    venv = BatchedRehabArm(2, physics="loop")
    with pytest.raises(ValueError, match="shared by every arm"):
        venv.set_attr("power_reward_weight", 0.0, indices=[1])
    venv.set_attr("power_reward_weight", 0.0)
    venv.set_attr("error_cost_weight", 0.0)
    venv.seed(0)
    venv.reset()
    _, rewards, _, _ = venv.step(np.zeros((2, 2), np.float32))
    assert rewards.tolist() == [0.0, 0.0] and venv.get_attr("power_reward_weight") == [0.0, 0.0]
    venv.close()
    vec = RehabArmVectorEnv(2, physics="loop")
    vec.set_attr("passivity_filter", [True, True])
    assert vec.get_attr("passivity_filter") == (True, True)
    with pytest.raises(ValueError, match="one value"):
        vec.set_attr("power_reward_weight", [1.0, 2.0])
    vec.reset(seed=3)
    assert vec.call("true_impedance")[1][0].shape == (2,)
    vec.close()


def test_arms_with_different_hand_masses_equal_their_single_envs():
    """Compiled physics steps one shared model per distinct hand mass: still bit for bit."""
    people = [profile_from_participation(0.3, mass=m).to_dict() for m in (1.2, 2.0, 1.2)]
    people[2]["mass"] = [1.2, 1.9]
    venv = BatchedRehabArm(N, physics="compiled")
    venv.seed(4)
    venv.set_options([{"human": p} for p in people])
    obs = venv.reset()
    singles = [RehabArmEnv() for _ in range(N)]
    ref = np.stack([e.reset(seed=4 + i, options={"human": people[i]})[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs, ref)
    assert len(venv._models_by_mass) == 3
    a = np.random.default_rng(1).uniform(-1, 1, (N, 2)).astype(np.float32)
    for _ in range(15):
        obs, *_ = venv.step(a)
        ref = np.stack([e.step(a[i])[0] for i, e in enumerate(singles)])
        np.testing.assert_array_equal(obs, ref)
    venv.close()
