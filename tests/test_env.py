"""The Gymnasium environment: contracts, reward terms, determinism, documentation."""

import inspect
import os
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rehab_env
from controllers.observation import OBS_FIELDS, OBS_SIZE
from rehab_env.env import RehabArmEnv
from rehab_env.human import profile_from_participation


@pytest.fixture(scope="module")
def env():
    return RehabArmEnv()


def rollout(env, seed, actions=None, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    out, done, k = [obs], False, 0
    while not done:
        a = np.zeros(2, np.float32) if actions is None else actions[k]
        obs, r, term, trunc, info = env.step(a)
        out.append(np.concatenate([obs, [r, info["reward_power"], info["reward_error"]]]))
        done, k = term or trunc, k + 1
    return out


def test_registered_and_made_with_a_time_limit():
    e = gym.make(rehab_env.ENV_ID)
    assert e.spec.max_episode_steps == 100
    obs, _ = e.reset(seed=0)
    assert obs.shape == (OBS_SIZE,) and obs.dtype == np.float32
    e.action_space.seed(0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        *_, terminated, truncated, info = e.step(e.action_space.sample())
        steps += 1
    assert (steps, truncated, terminated) == (100, True, False)  # 10 s at 10 Hz
    assert info["time"] == pytest.approx(10.0)
    fast = gym.make(rehab_env.ENV_ID, action_rate=100.0)  # the limit follows the action rate
    assert fast.spec.max_episode_steps == 1000
    e.close()


def test_passes_gymnasium_and_sb3_checkers(env):
    gym_check_env(RehabArmEnv(), skip_render_check=True)
    sb3_check_env(RehabArmEnv(), warn=True)


def test_reward_is_the_sum_of_its_named_terms(env):
    env.reset(seed=3)
    for a in np.random.default_rng(0).uniform(-1, 1, (20, 2)).astype(np.float32):
        _, r, _, _, info = env.step(a)
        assert r == pytest.approx(info["reward_power"] + info["reward_error"], abs=1e-12)
        assert info["reward_error"] <= 0.0


def test_reward_follows_eq8_from_the_reported_signals():
    """At one control step per action, r = a1 F.V - a2^2 |e|^2 from info's own signals."""
    env = RehabArmEnv(action_rate=100.0, power_reward_weight=7.0, error_cost_weight=3.0)
    env.reset(seed=2)
    powers = []
    for a in np.random.default_rng(1).uniform(-1, 1, (60, 2)).astype(np.float32):
        _, r, _, _, info = env.step(a)
        f, v, e = info["interaction_force"], info["handle_velocity"], info["tracking_error"]
        assert r == pytest.approx(7.0 * f @ v - 9.0 * e @ e, rel=1e-9, abs=1e-12)
        powers.append(f @ v)
    assert np.std(powers) > 0  # the power term is exercised, not identically zero


def test_same_seed_gives_a_bit_identical_episode():
    env = RehabArmEnv()
    actions = np.random.default_rng(1).uniform(-1, 1, (100, 2)).astype(np.float32)
    a, b = rollout(env, 5, actions), rollout(env, 5, actions)
    c = rollout(env, 6, actions)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_action_maps_linearly_onto_the_stiffness_range(env):
    env.reset(seed=0)
    for a, k in ((-1.0, 10.0), (1.0, 400.0), (0.0, 205.0), (5.0, 400.0)):
        _, _, _, _, info = env.step(np.full(2, a, np.float32))
        np.testing.assert_allclose(info["robot_stiffness"], k)
    obs, *_ = env.step(np.array([-1.0, 1.0], np.float32))
    np.testing.assert_allclose(obs[OBS_FIELDS["robot_stiffness"]], [10.0, 400.0])


def test_reset_option_sets_the_person_and_info_reports_ground_truth(env):
    prof = profile_from_participation(0.0).to_dict()
    _, info = env.reset(seed=0, options={"human": prof})
    np.testing.assert_allclose(info["human_stiffness"], prof["stiffness"])
    np.testing.assert_allclose(info["human_damping"], prof["damping"])
    for key in (
        "estimated_stiffness",
        "estimated_damping",
        "robot_stiffness",
        "tracking_error",
        "interaction_force",
        "joint_torque",
    ):
        assert info[key].shape == (2,)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs[OBS_FIELDS["desired_position"]], [0.5, 0.0])


def test_documented_defaults_equal_the_signature():
    doc = RehabArmEnv.__doc__
    rows = dict(re.findall(r"^\s*\| (\w+) \| ([^|]+?) \|", doc, flags=re.M))
    params = inspect.signature(RehabArmEnv.__init__).parameters
    documented = {k: v for k, v in rows.items() if k in params}
    assert set(documented) == set(params) - {"self"}
    for name, text in documented.items():
        assert eval(text) == params[name].default, name


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"k_min": -5.0}, r"k_min \(N/m\) must be >= 0"),
        ({"k_min": 300.0, "k_max": 200.0}, "k_max"),
        ({"power_reward_weight": float("nan")}, r"power_reward_weight \(1/W\) must be a finite"),
        ({"admittance_mass": 0.0}, r"admittance_mass \(kg\) must be >= 1e-06"),
        ({"estimator": "kalman"}, "estimator 'kalman' is unknown"),
        ({"control_rate": 300.0}, "must divide"),
        ({"action_rate": 30.0}, "must divide"),
        ({"human": {"stiffness": -1.0}}, r"stiffness\[x\]"),
        ({"task": "nowhere"}, "unknown task preset"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"sensor_noise": {"force": 0.1}}, "unknown noise key"),
    ],
)
def test_bad_arguments_raise_naming_the_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RehabArmEnv(**kwargs)


def test_bad_reset_options_and_actions_raise(env):
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"persona": {}})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite array of shape"):
        env.step(np.array([np.nan, 0.0], np.float32))


def test_rgb_array_renders_the_arm_headless():
    env = RehabArmEnv(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
    env.close()


def test_human_render_without_a_display_refuses_instead_of_crashing(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = RehabArmEnv(render_mode="human")
    if os.uname().sysname == "Darwin":
        pytest.skip("macOS always has a display server")
    with pytest.raises(RuntimeError, match="needs a display"):
        env.reset(seed=0)
        env.step(np.zeros(2, np.float32))


HUMAN_SCRIPT = """
import numpy as np
from rehab_env import hotpath
from rehab_env.env import RehabArmEnv
env = RehabArmEnv(render_mode="human")
env.reset(seed=0)
for _ in range(3):
    env.step(np.zeros(2, np.float32))
print("viewer running:", env._viewer.is_running())
env.close()
"""


@pytest.mark.slow
def test_human_render_opens_mujocos_viewer_on_a_display(tmp_path):
    import shutil
    import subprocess
    import sys

    if shutil.which("xvfb-run") is None:
        pytest.skip("no xvfb-run: `make test` installs Xvfb where apt-get works")
    script = tmp_path / "human.py"
    script.write_text(HUMAN_SCRIPT)
    env = {**os.environ, "MUJOCO_GL": "glfw"}
    res = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 800x600x24", sys.executable, str(script)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert "viewer running: True" in res.stdout


def test_reward_weights_and_filter_set_after_construction_take_effect():
    """SB3's set_attr and plain assignment reach the compiled chain."""
    env = RehabArmEnv()
    env.reset(seed=1)
    _, _, _, _, before = env.step(np.zeros(2, np.float32))
    env.power_reward_weight, env.error_cost_weight = 0.0, 0.0
    _, r, _, _, after = env.step(np.zeros(2, np.float32))
    assert before["reward_power"] != 0.0 and (r, after["reward_power"], after["reward_error"]) == (
        0.0,
        0.0,
        -0.0,
    )
    with pytest.raises(ValueError, match="error_cost_weight"):
        env.error_cost_weight = -1.0
    env.passivity_filter = True
    assert env.compiled.params[0]["passivity_filter"] == 1.0


@pytest.mark.parametrize("physics", [None, "python", "compiled", "loop"])
def test_a_diverging_simulation_terminates_the_episode(physics):
    """MuJoCo's auto-reset is off: a blown-up state is reported, not silently replaced."""
    if physics in (None, "python"):
        env = RehabArmEnv() if physics is None else RehabArmEnv(physics=physics)
        env.reset(seed=0)
        env.step(np.zeros(2, np.float32))
        env.plant.data.qvel[0] = np.nan
        obs, r, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
        assert terminated and not truncated and np.all(np.isfinite(obs)) and np.isfinite(r)
        return
    from agents.vec_env import BatchedRehabArm

    venv = BatchedRehabArm(2, physics=physics)
    venv.seed(0)
    venv.reset()
    venv.step(np.zeros((2, 2), np.float32))
    venv.envs[1].plant.data.qvel[0] = np.nan  # arm 1 steps its own env's MjData
    obs, _, dones, infos = venv.step(np.zeros((2, 2), np.float32))
    assert dones.tolist() == [False, True] and "terminal_observation" in infos[1]
    assert np.all(np.isfinite(obs)) and venv.elapsed_steps.tolist() == [2, 0]  # arm 1 reset, arm 0 goes on
    venv.close()


def test_a_copied_or_pickled_env_keeps_its_own_chain_settings():
    """The compiled chain reads flat views of the parameter record: a deep copy or a pickle
    must rebind them to the copy's own record (so setting a weight there takes effect)."""
    import copy
    import pickle

    env = RehabArmEnv()
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        twin.power_reward_weight, twin.error_cost_weight = 0.0, 0.0
        _, reward, *_ = twin.step(np.zeros(2, np.float32))
        assert reward == 0.0
    _, reward, *_ = env.step(np.zeros(2, np.float32))
    assert reward != 0.0  # the original keeps its own weights
