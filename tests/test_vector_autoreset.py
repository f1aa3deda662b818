"""RehabArmVectorEnv's autoreset modes: each equals SyncVectorEnv of single envs, bit for bit."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import rehab_env
from controllers.observation import OBS_FIELDS
from rehab_env.vector import RehabArmVectorEnv

N = 3
MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED)
#: A 0.8 s reach: 8 agent steps an episode (the default task has 100); a new person each reset.
#: It peaks at 0.28 m/s, above the safety monitor's default 0.25 m/s: the limit is raised.
SHORT = {
    "task": {"waypoints": [[0.5, 0.0], [0.38, 0.0]], "durations": [0.8]},
    "human_distribution": "train",
    "safety": {"max_speed": 0.5},
}
STEPS = 8


def sync_env(mode, **kwargs):
    return gym.make_vec(
        rehab_env.ENV_ID,
        num_envs=N,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": mode},
        **kwargs,
    )


def native_env(mode, form, **kwargs):
    """``form``: the physics of a RehabArmVectorEnv, or "make_vec" (the registered vector entry
    point, which takes the mode as a keyword: make_vec refuses vector_kwargs for it)."""
    if form == "make_vec":
        env = gym.make_vec(rehab_env.ENV_ID, num_envs=N, autoreset_mode=mode, **kwargs)
        assert isinstance(env, RehabArmVectorEnv)
        return env
    return RehabArmVectorEnv(N, physics=form, autoreset_mode=mode, **kwargs)


def assert_infos_equal(want, got, where):
    assert want.keys() == got.keys(), where
    for key, a in want.items():
        b = got[key]
        if isinstance(a, dict):  # final_info: the per-arm infos, recursively
            assert_infos_equal(a, b, f"{where} {key}")
        elif a.dtype == object:  # final_obs: one array (or None) per arm
            assert b.dtype == object, f"{where} {key}"
            for x, y in zip(a, b, strict=True):
                assert (x is None) == (y is None), f"{where} {key}"
                if x is not None:
                    np.testing.assert_array_equal(x, y, err_msg=f"{where} {key}")
                    assert x.dtype == y.dtype, f"{where} {key}"
        else:
            np.testing.assert_array_equal(a, b, err_msg=f"{where} {key}")
            assert a.dtype == b.dtype, f"{where} {key}"


def assert_out_equal(want, got, where):
    """A reset's (obs, infos) or a step's (obs, rewards, terminated, truncated, infos)."""
    assert len(want) == len(got)
    for a, b in zip(want[:-1], got[:-1], strict=True):
        np.testing.assert_array_equal(a, b, err_msg=where)
        assert np.asarray(a).dtype == np.asarray(b).dtype, where
    assert_infos_equal(want[-1], got[-1], where)


def lockstep(sync, vec, mode, actions, seed, resets=None):
    """Run both with the same seed and actions, comparing every output; in DISABLED mode reset
    the arms that ended (``reset_mask``); ``resets`` {step: (mask, seeds)}: a masked reset of
    some arms before that step (their episodes then end at other times). Counts the ends."""
    resets = resets or {}
    assert_out_equal(sync.reset(seed=seed), vec.reset(seed=seed), "reset")
    ends = np.zeros(N, dtype=int)
    for t, a in enumerate(actions):
        if t in resets:
            mask, seeds = resets[t]
            want = sync.reset(seed=seeds, options={"reset_mask": mask.copy()})
            assert_out_equal(want, vec.reset(seed=seeds, options={"reset_mask": mask.copy()}), f"mask {t}")
        want, got = sync.step(a), vec.step(a)
        assert_out_equal(want, got, f"step {t}")
        ended = want[2] | want[3]
        ends += ended
        if mode is AutoresetMode.SAME_STEP:
            assert ("final_obs" in want[4]) == ended.any()
        if mode is AutoresetMode.DISABLED and ended.any():
            mask = ended.copy()
            assert_out_equal(
                sync.reset(options={"reset_mask": mask}),
                vec.reset(options={"reset_mask": mask}),
                f"after {t}",
            )
    return ends


def assert_plants_equal(sync, vec):
    """The arms' MuJoCo plants too (the native batch brings its envs up to date on get_attr)."""
    for want, got in zip(sync.get_attr("plant"), vec.get_attr("plant"), strict=True):
        np.testing.assert_array_equal(want.data.qpos, got.data.qpos)
        np.testing.assert_array_equal(want.data.qvel, got.data.qvel)
        np.testing.assert_array_equal(want.handle_position(), got.handle_position())


@pytest.mark.parametrize("form", ["compiled", "loop", "make_vec"])
@pytest.mark.parametrize("mode", MODES, ids=[m.value for m in MODES])
def test_each_autoreset_mode_equals_sync_vector_env(mode, form):
    """Past three episode ends (all arms end together: equal-length episodes)."""
    actions = np.random.default_rng(1).uniform(-1, 1, (3 * (STEPS + 1) + 2, N, 2)).astype(np.float32)
    sync, vec = sync_env(mode, **SHORT), native_env(mode, form, **SHORT)
    assert vec.metadata["autoreset_mode"] is mode and sync.metadata["autoreset_mode"] is mode
    ends = lockstep(sync, vec, mode, actions, seed=5)
    assert ends.tolist() == [3] * N
    assert_plants_equal(sync, vec)
    vec.close()
    sync.close()


@pytest.mark.parametrize("physics", ["compiled", "loop"])
@pytest.mark.parametrize("mode", MODES, ids=[m.value for m in MODES])
def test_arms_that_end_at_different_times_equal_sync_vector_env(mode, physics):
    """A masked reset of some arms moves their episodes: later steps end some arms while the
    others go on, and in NEXT_STEP mode step only those others (the reset arms are not stepped:
    their physics and random streams stay those of their single envs). No setting of the env
    ends arms at different times by itself (episodes are the task's length, and termination
    needs the simulation to diverge), hence the masked resets."""
    actions = np.random.default_rng(2).uniform(-1, 1, (4 * STEPS, N, 2)).astype(np.float32)
    resets = {
        3: (np.array([False, True, False]), [None, 42, None]),  # arm 1 restarts 3 steps in, seeded
        13: (np.array([True, False, True]), 8),  # arms 0 and 2 (seeds 8 and 10) later
    }
    sync, vec = sync_env(mode, **SHORT), native_env(mode, physics, **SHORT)
    ends = lockstep(sync, vec, mode, actions, seed=6, resets=resets)
    assert ends.min() >= 2
    assert_plants_equal(sync, vec)
    vec.close()
    sync.close()


def test_next_step_resets_the_arms_that_ended_on_the_next_step():
    vec = RehabArmVectorEnv(N, physics="loop", **SHORT)
    vec.reset(seed=0)
    a = np.zeros((N, 2), np.float32)
    for _ in range(STEPS):
        _, _, terminated, truncated, _ = vec.step(a)
    assert truncated.all() and not terminated.any()
    ignored = np.full((N, 2), np.nan, np.float32)  # the reset arms ignore their actions
    obs, rewards, terminated, truncated, infos = vec.step(ignored)  # the autoreset step
    np.testing.assert_array_equal(obs[:, OBS_FIELDS["phase"]], 0.0)  # the episodes start again
    assert rewards.tolist() == [0.0] * N and not (terminated.any() or truncated.any())
    assert infos["time"].tolist() == [0.0] * N and "final_obs" not in infos
    assert vec.batch.elapsed_steps.tolist() == [0] * N
    with pytest.raises(ValueError, match="finite"):  # but the arms that step do not
        vec.step(ignored)
    vec.step(a)
    assert vec.batch.elapsed_steps.tolist() == [1] * N
    vec.close()


def test_default_mode_is_next_step_and_modes_are_checked():
    assert RehabArmVectorEnv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    vec = RehabArmVectorEnv(2, physics="loop")
    assert vec.autoreset_mode is AutoresetMode.NEXT_STEP
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    vec.close()
    made = gym.make_vec(rehab_env.ENV_ID, num_envs=2)
    assert isinstance(made, RehabArmVectorEnv) and made.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    made.close()
    same = RehabArmVectorEnv(2, physics="loop", autoreset_mode="SameStep")  # the enum's value, too
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert RehabArmVectorEnv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP  # per instance
    same.close()
    with pytest.raises(ValueError, match=r"got 'same_step'") as err:
        RehabArmVectorEnv(2, autoreset_mode="same_step")
    for value in ("NextStep", "SameStep", "Disabled"):
        assert repr(value) in str(err.value)
    with pytest.raises(ValueError, match="autoreset_mode"):
        gym.make_vec(rehab_env.ENV_ID, num_envs=2, autoreset_mode=3)


def test_disabled_mode_needs_a_masked_reset_of_the_arms_that_ended():
    vec = RehabArmVectorEnv(2, physics="loop", autoreset_mode=AutoresetMode.DISABLED, **SHORT)
    vec.reset(seed=0)
    a = np.zeros((2, 2), np.float32)
    for _ in range(STEPS):
        vec.step(a)
    with pytest.raises(RuntimeError, match=r"arms \[0, 1\] ended .*reset_mask"):
        vec.step(a)
    options = {"reset_mask": np.array([True, False])}
    _, infos = vec.reset(options=options)
    assert "reset_mask" in options  # the caller's options are left as they were
    assert infos["_time"].tolist() == [True, False]
    with pytest.raises(RuntimeError, match=r"arms \[1\] ended"):
        vec.step(a)
    for bad, error in (
        ([True, True], TypeError),
        (np.array([True]), ValueError),
        (np.array([1, 0]), TypeError),
        (np.array([False, False]), ValueError),
    ):
        with pytest.raises(error, match="reset_mask"):
            vec.reset(options={"reset_mask": bad})
    vec.reset(options={"reset_mask": np.array([False, True])})
    vec.step(a)
    vec.close()


def test_gymnasium_vector_wrappers_read_the_mode():
    """RecordEpisodeStatistics counts episodes by the mode; NormalizeObservation needs NEXT_STEP."""
    from gymnasium.wrappers.vector import NormalizeObservation, RecordEpisodeStatistics

    actions = np.random.default_rng(3).uniform(-1, 1, (2 * STEPS + 2, N, 2)).astype(np.float32)
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        envs = [
            RecordEpisodeStatistics(e) for e in (sync_env(mode, **SHORT), native_env(mode, "loop", **SHORT))
        ]
        for e in envs:
            e.reset(seed=1)
        for a in actions:
            infos = [e.step(a)[4] for e in envs]
            assert ("episode" in infos[0]) == ("episode" in infos[1])
            if "episode" in infos[0]:
                assert_infos_equal(
                    {k: v for k, v in infos[0]["episode"].items() if k != "t"},
                    {k: v for k, v in infos[1]["episode"].items() if k != "t"},
                    mode.value,
                )
        assert envs[0].episode_count == envs[1].episode_count == 2 * N
        for e in envs:
            e.close()
    NormalizeObservation(RehabArmVectorEnv(2, physics="loop")).close()
