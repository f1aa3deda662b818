"""Sessions of repeated trials (the person's adaptive state carries over) and the gallery of
people: every gallery person through every policy."""

import math

import numpy as np
import pytest

from agents.registry import make_policy
from agents.vec_env import BatchedRehabArm
from rehab_env.env import RehabArmEnv, Session
from rehab_env.human import HumanProfile, Learning, gallery, gallery_person

SHORT = {"waypoints": [[0.5, 0.0], [0.45, 0.0]], "durations": [0.5], "hold_end": 0.3}
PERSON = {
    "participation": 0.5,
    "slacking": {"gain": 0.2, "time_constant": 0.5},
    "fatigue": {"rate": 0.5, "recovery": 0.3, "mvc": 3.0},
    "learning": {"retention": 0.8, "gain": 50.0, "initial": 2.0},
}


def _episode(env, action=0.5):
    """Run to the episode's end at a constant action; return the last info."""
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.full(2, action, np.float32))
        done = terminated or truncated
    return info


def test_a_trial_starts_where_the_last_one_left_the_person():
    env = RehabArmEnv(task=SHORT, human=PERSON, session=Session(trials=3, rest=2.0))
    _, info = env.reset(seed=1)
    assert (info["trial"], info["session"]) == (0, 0)
    assert env.person_state == {"slack": 1.0, "fatigue": 0.0, "learned_command": 2.0}  # learning.initial
    last = _episode(env)
    profile = HumanProfile.from_dict(PERSON)
    mean_error = last["task_error_integral"] / env.time
    _, info = env.reset()
    assert (info["trial"], info["session"]) == (1, 0)
    state = env.person_state
    # the closed forms of the person's own laws over the rest (no assistance), and Emken's update
    assert state["slack"] == pytest.approx(1 - (1 - last["slack"]) * math.exp(-2.0 / 0.5), abs=1e-12)
    assert state["fatigue"] == pytest.approx(last["fatigue"] * math.exp(-0.3 * 2.0), abs=1e-12)
    expected = 0.8 * last["learned_command"] + 50.0 * mean_error
    assert state["learned_command"] == pytest.approx(expected, abs=1e-12)
    assert last["slack"] < 1.0 and last["fatigue"] > 0.0  # something was carried
    assert profile.learning == Learning(0.8, 50.0, 2.0)  # the dict's learning, parsed


def test_without_rest_the_state_carries_unchanged_and_sessions_end_after_their_trials():
    env = RehabArmEnv(task=SHORT, human=PERSON, session={"trials": 2})
    env.reset(seed=0)
    last = _episode(env)
    env.reset()
    assert env.person_state["slack"] == last["slack"] and env.person_state["fatigue"] == last["fatigue"]
    _episode(env)
    _, info = env.reset()  # the session had its 2 trials: a new one, the person fresh
    assert (info["trial"], info["session"]) == (0, 1)
    assert env.person_state == {"slack": 1.0, "fatigue": 0.0, "learned_command": 2.0}


def test_a_seeded_reset_a_new_person_or_new_session_starts_a_session():
    env = RehabArmEnv(task=SHORT, human=PERSON, session=30)
    env.reset(seed=0)
    _episode(env)
    assert env.reset()[1]["trial"] == 1
    assert env.reset(seed=3)[1]["trial"] == 0  # seeded: reproducible, so a new session
    _episode(env)
    assert env.reset(options={"human": "healthy"})[1]["trial"] == 0
    assert env.reset(options={"new_session": True})[1]["session"] == 3
    with pytest.raises(ValueError, match="new_session"):
        env.reset(options={"new_session": "yes"})
    for bad in ({"trials": 0}, {"trials": 2.5}, {"rest": -1.0}, {"trails": 3}):
        with pytest.raises(ValueError, match="session"):
            RehabArmEnv(session=bad)


def test_the_same_seed_gives_the_same_session():
    runs = []
    for _ in range(2):
        env = RehabArmEnv(task=SHORT, human=PERSON, session=3)
        env.reset(seed=5)
        runs.append([_episode(env)["person_work"], _episode_after_reset(env), _episode_after_reset(env)])
    assert runs[0] == runs[1]


def _episode_after_reset(env):
    env.reset()
    return _episode(env)["person_work"]


@pytest.mark.parametrize("physics", ["compiled", "loop"])
def test_batched_sessions_equal_single_env_sessions(physics):
    """Two arms with different people through 5 trials (two sessions of 3): the batch's
    autoreset carries each arm's state as its single env does."""
    people = ["slacker", "fatigues"]
    kwargs = {"task": SHORT, "session": 3}
    batch = BatchedRehabArm(2, physics=physics, **kwargs)
    batch.seed(10)
    batch.set_options([{"human": p} for p in people])
    obs_b = [batch.reset()]
    singles = [RehabArmEnv(**kwargs) for _ in people]
    pairs = enumerate(zip(singles, people, strict=True))
    obs_s = [np.stack([e.reset(seed=10 + i, options={"human": p})[0] for i, (e, p) in pairs])]
    actions = np.random.default_rng(0).uniform(-1, 1, (5 * singles[0].n_steps, 2, 2)).astype(np.float32)
    infos_b, infos_s = [], []
    for a in actions:
        o, _, dones, info = batch.step(a)
        obs_b.append(o)
        infos_b.append([(i["trial"], i["session"], i["learned_command"], i["slack"]) for i in info])
        row, row_info = [], []
        for e, act in zip(singles, a, strict=True):
            ob, _, term, trunc, inf = e.step(act)
            row_info.append((inf["trial"], inf["session"], inf["learned_command"], inf["slack"]))
            if term or trunc:
                ob, _ = e.reset()
            row.append(ob)
        obs_s.append(np.stack(row))
        infos_s.append(row_info)
    np.testing.assert_array_equal(np.stack(obs_b), np.stack(obs_s))
    assert infos_b == infos_s
    assert {t for row in infos_s for t, *_ in row} == {0, 1, 2}
    assert {s for row in infos_s for _, s, *_ in row} == {0, 1}


def test_gallery_people_are_data_with_anchors_and_load_by_name():
    people = gallery()
    wanted = {"flaccid", "spastic", "slacker", "learner", "fatigues", "tremor", "anisotropic",
              "lateral_deviation", "healthy"}  # fmt: skip
    assert wanted <= set(people)
    for name, entry in people.items():
        assert entry["anchor"] and entry["description"], name
        profile = gallery_person(name)
        assert HumanProfile.from_dict(profile.to_dict()) == profile
    env = RehabArmEnv()
    _, info = env.reset(seed=0, options={"human": "anisotropic"})
    k = info["human_stiffness_matrix"]
    assert abs(k[0, 1]) > 1.0 and np.isclose(np.sqrt(np.linalg.det(k)), 300.0)
    with pytest.raises(ValueError, match="gallery's people are"):
        env.reset(options={"human": "nobody"})


POLICIES = ["constant:10", "constant:400", "adaptive", "adaptive:closed_loop", "oracle"]
POLICIES += [f"model:agents/models/{name}" for name in ("sac", "ppo", "sac_passive")]


@pytest.mark.slow
def test_every_gallery_person_runs_every_policy_without_nan():
    env = RehabArmEnv()
    envs = {"adaptive:closed_loop": RehabArmEnv(estimator="closed_loop")}
    for policy in POLICIES:
        e = envs.get(policy, env)
        pol = make_policy(policy, e)
        for name in gallery():
            obs, _ = e.reset(seed=0, options={"human": name})
            pol.reset(seed=0)
            done, rewards = False, []
            while not done:
                obs, reward, terminated, truncated, info = e.step(pol.act(obs))
                rewards.append(reward)
                done = terminated or truncated
            # only the safety monitor may end one early (the probe against a sidestepping
            # person; sac_passive, trained with the passivity filter, run here without it)
            assert not terminated or info["safety"]["limit"] in ("force", "speed"), (policy, name)
            assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards)), (policy, name)


def test_the_slacker_slacks_under_a_stiff_robot_and_works_under_a_compliant_one(tmp_path):
    """The classic result, measured: over a session the slacker's effort and learned command
    fall at K_max and rise at K_min (Emken et al. 2007's forgetting under small errors)."""
    from experiments.paper import sessions

    rows = {name: sessions.session("slacker", name, seed=0, trials=8) for name in sessions.POLICIES}
    for name, sign in (("constant K_max = 400", -1), ("constant K_min = 10", 1)):
        first, last = rows[name][0], rows[name][-1]
        assert sign * (last["mean_voluntary_effort"] - first["mean_voluntary_effort"]) > 0.1, name
        assert sign * (last["learned_command"] - first["learned_command"]) > 0.1, name
    assert [r["trial"] for r in rows["adaptive"]] == list(range(8))


def test_the_gallery_spastic_reflex_fires_in_the_papers_movement():
    """The reach is slow (peak ~0.05 m/s): the gallery's threshold must lie below it."""
    env = RehabArmEnv(human="spastic")
    env.reset(seed=0)
    damping = [env.step(np.zeros(2, np.float32))[4]["spastic_damping"] for _ in range(env.n_steps)]
    assert np.mean(np.array(damping) > 0) > 0.3 and max(damping) > 5.0


def test_a_session_given_a_person_keeps_it_for_its_next_session():
    env = RehabArmEnv(task=SHORT, session=2)
    env.reset(seed=0, options={"human": "slacker"})
    for _ in range(2):
        _episode(env)
        env.reset()
    assert env.session_index == 1 and env.trial == 0
    assert env.profile == gallery_person("slacker")  # not the env's default person
    env.reset(seed=0)
    assert env.profile == env.default_human  # a seeded reset is history-free


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_gymnasium_vector_sessions_equal_sync_vector_env(mode):
    import gymnasium as gym

    from rehab_env.vector import RehabArmVectorEnv

    kwargs = {"task": SHORT, "session": 2, "human": PERSON}
    sync = gym.vector.SyncVectorEnv([lambda: RehabArmEnv(**kwargs)] * 2, autoreset_mode=mode)
    native = RehabArmVectorEnv(2, autoreset_mode=mode, **kwargs)
    o1, _ = sync.reset(seed=3)
    o2, _ = native.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    actions = np.random.default_rng(1).uniform(-1, 1, (4 * sync.envs[0].n_steps, 2, 2)).astype(np.float32)
    trials = set()
    for a in actions:
        r1, r2 = sync.step(a), native.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        np.testing.assert_array_equal(r1[1], r2[1])
        np.testing.assert_array_equal(r1[4]["learned_command"], r2[4]["learned_command"])
        trials |= set(r1[4]["trial"].tolist())
    assert {0, 1} <= trials


def test_an_unmoving_task_refuses_forces_along_its_direction():
    still = {"waypoints": [[0.5, 0.0], [0.5, 0.0]], "durations": [1.0]}
    env = RehabArmEnv(task=still, human={"participation": 0.0})
    with pytest.raises(ValueError, match="no direction for effort"):
        env.reset(options={"human": {"effort": 2.0}})
    with pytest.raises(ValueError, match="learning"):
        env.reset(options={"human": {"effort": 0.0, "learning": {"gain": 10.0}}})
    env.reset(options={"human": {"effort": 0.0, "effort_vector": [1.0, 0.0]}})  # a world-frame force works


def test_a_task_that_returns_to_its_start_pushes_along_each_leg():
    """Out and back: the effort is along the segment active at t (d(t)), so it flips sign."""
    loop = {"waypoints": [[0.5, 0.0], [0.35, 0.0], [0.5, 0.0]], "durations": [1.0, 1.0]}
    # 0.15 m in 1 s peaks at 0.28 m/s: above the safety monitor's default 0.25 m/s
    env = RehabArmEnv(task=loop, human={"effort": 2.0}, action_rate=100.0, safety={"max_speed": 0.5})
    env.reset(seed=0)
    vol = np.array([_step_info(env)["voluntary_force"] for _ in range(env.n_steps)])
    np.testing.assert_array_equal(vol[:100], np.tile([-2.0, 0.0], (100, 1)))  # f_vol of t = k dt, k < 100
    np.testing.assert_array_equal(vol[100:], np.tile([2.0, 0.0], (vol.shape[0] - 100, 1)))


def _step_info(env):
    return env.step(np.zeros(2, np.float32))[4]


def test_ellipses_are_checked_when_built_directly():
    from rehab_env.human import ImpedanceEllipse

    with pytest.raises(ValueError, match="anisotropy"):
        ImpedanceEllipse(100.0, 0.5)
    with pytest.raises(ValueError, match="magnitude"):
        ImpedanceEllipse("300")
    k = ImpedanceEllipse(300.0, 3.0, 45.0).matrix()
    assert np.isclose(np.sqrt(np.linalg.det(k)), 300.0) and np.allclose(k, k.T)
    assert np.allclose(sorted(np.linalg.eigvalsh(k)), [300 / np.sqrt(3), 300 * np.sqrt(3)])
