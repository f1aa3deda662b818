"""One compiled call per action (``physics="compiled"``, rehab_env.hotpath.run_actions) gives
the numbers of the Python loop around ``mujoco.mj_step`` (``physics="python"``) bit for bit, and
the pieces written once for numpy and numba (observation, info fields, the action's stiffness,
the person's share of the work) agree with their numpy twins."""

from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from controllers.identification import ESTIMATORS
from controllers.observation import OBS_FIELDS, OBS_SIZE, build_observation
from controllers.stiffness import action_to_stiffness, stiffness_from_action
from rehab_env import hotpath
from rehab_env.env import PHYSICS, RehabArmEnv, chain_infos, chain_observation, infos_from_buffer
from rehab_env.human import EVERY_PERSON_FEATURE, work_fraction
from rehab_env.vector import BATCH_PHYSICS, BatchedArms, RehabArmVectorEnv

#: A 0.8 s reach, 8 agent steps (the default task has 100); its planned speed peaks at
#: 0.28 m/s, above the monitor's default 0.25 m/s: the limit is raised.
SHORT: dict[str, Any] = {
    "task": {"waypoints": [[0.5, 0.0], [0.38, 0.0]], "durations": [0.8]},
    "human_distribution": "train",
    "safety": {"max_speed": 0.5},
}
SHORT_STEPS = 8

#: name -> (env arguments, episodes, steps per episode at most, whether the monitor must stop it)
CASES = {
    "default": ({}, 2, 30, False),
    "closed_loop": ({"estimator": "closed_loop"}, 2, 30, False),
    "closed_loop_full": ({"estimator": "closed_loop_full"}, 2, 30, False),
    "passivity_filter": ({"passivity_filter": True}, 2, 30, False),
    "every_person_feature": ({"human": EVERY_PERSON_FEATURE}, 2, 30, False),
    "gallery_spastic": ({"human": "spastic"}, 1, 30, False),
    "session": ({"session": 2}, 2, 30, False),
    "whole_trials_of_sessions": ({**SHORT, "session": 2, "human_distribution": None}, 3, 30, False),
    "force_stop": ({"safety": {"max_force": 1.8}}, 2, 30, True),  # the first action's transient
    "speed_stop": ({"safety": {"max_speed": 0.06}}, 1, 60, True),  # about 4.5 s in
}
if "closed_loop_full" not in ESTIMATORS:
    del CASES["closed_loop_full"]


def assert_infos_equal(want: dict, got: dict, where: str = "") -> None:
    """Every key, with its type, shape and dtype, and its value bit for bit."""
    assert got.keys() == want.keys(), where
    for key, a in want.items():
        b = got[key]
        assert type(b) is type(a), f"{where} {key}: {type(b)} vs {type(a)}"
        if isinstance(a, dict):  # the safety report
            assert b == a, f"{where} {key}"
        else:
            np.testing.assert_array_equal(b, a, err_msg=f"{where} {key}", strict=True)


def assert_states_equal(want: RehabArmEnv, got: RehabArmEnv, where: str) -> None:
    """The chain state (every field) and the MuJoCo state."""
    for f in fields(want.chain_state):
        np.testing.assert_array_equal(
            getattr(got.chain_state, f.name), getattr(want.chain_state, f.name), err_msg=f"{where} {f.name}"
        )
    for name in ("qpos", "qvel", "act", "ctrl", "sensordata", "time"):
        np.testing.assert_array_equal(
            getattr(got.plant.data, name), getattr(want.plant.data, name), err_msg=f"{where} {name}"
        )


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_physics_equals_python_physics(case):
    """The same reset and step outputs (obs, reward, terminated, truncated, every info key)
    and the same chain and MuJoCo states; actions beyond [-1, 1] exercise the clipping."""
    kwargs, episodes, steps, must_stop = CASES[case]
    envs = {physics: RehabArmEnv(physics=physics, **kwargs) for physics in PHYSICS}
    rng = np.random.default_rng(sum(map(ord, case)))
    stopped = 0
    for ep in range(episodes):
        seed = 17 if ep == 0 else None  # later episodes: unseeded resets (a session's next trial)
        outs = {physics: e.reset(seed=seed) for physics, e in envs.items()}
        np.testing.assert_array_equal(outs["compiled"][0], outs["python"][0], strict=True)
        assert_infos_equal(outs["python"][1], outs["compiled"][1], f"reset {ep}")
        for t, a in enumerate(rng.uniform(-1.3, 1.3, (steps, 2)).astype(np.float32)):
            want, got = envs["python"].step(a), envs["compiled"].step(a)
            where = f"episode {ep} step {t}"
            np.testing.assert_array_equal(got[0], want[0], err_msg=where, strict=True)
            assert type(got[1]) is type(want[1]) and got[1] == want[1], where
            assert got[2:4] == want[2:4], where
            assert_infos_equal(want[4], got[4], where)
            if want[2] or want[3]:
                stopped += "safety" in want[4]
                assert not must_stop or (want[2] and "safety" in want[4]), where
                break
        assert_states_equal(envs["python"], envs["compiled"], f"episode {ep}")
    assert (stopped > 0) == must_stop, f"{stopped} stops"


#: The info fields that this person holds constant: her damping (no schedule on it).
CONSTANT_PERSON_FIELDS = ("human_damping", "human_damping_matrix")


def test_the_compiled_info_fields_equal_the_numpy_info():
    """Each reset's and step's info, written by the compiled action, equals ``env._info``
    (numpy's ``arm_info`` from the chain state and the sensordata) key by key, bit for bit,
    over two trials of a session; the person, estimator and filter make every field move
    (off-diagonals, tank, the person's state; the learned command between the trials)."""
    learner = {**EVERY_PERSON_FEATURE, "learning": {"retention": 0.9, "gain": 200.0, "initial": 1.0}}
    env = RehabArmEnv(human=learner, estimator="closed_loop_full", passivity_filter=True, session=3)
    st = env.chain_state
    keys = {key for key, _ in hotpath.INFO_FIELDS}
    seen: dict[str, list] = {key: [] for key in keys}
    actions = np.random.default_rng(3).uniform(-1, 1, (2, 25, 2)).astype(np.float32)
    for trial, seed in enumerate((2, None)):
        _, info = env.reset(seed=seed)
        assert info.keys() == keys | {"trial", "session"} and info["trial"] == trial
        assert_infos_equal(env._info(float(st.reward[0, 0]), float(st.reward[0, 1])), info, f"reset {trial}")
        for t, a in enumerate(actions[trial]):
            _, _, terminated, _, info = env.step(a)
            assert not terminated
            where = f"trial {trial} step {t}"
            assert_infos_equal(env._info(float(st.reward[0, 0]), float(st.reward[0, 1])), info, where)
            for key, shape in hotpath.INFO_FIELDS:
                assert np.shape(info[key]) == shape, key
                seen[key].append(np.array(info[key], dtype=float))
    for key, values in seen.items():  # no field passes by being 0 throughout, and these move
        assert np.abs(np.array(values)).max() > 0, key
        if key not in CONSTANT_PERSON_FIELDS:
            assert np.ptp(np.array(values), axis=0).max() > 0, key
    assert np.abs(info["estimated_stiffness_matrix"][0, 1]) > 0 and info["human_damping_matrix"][0, 1] > 0


def test_infos_are_fresh_arrays_not_views_of_the_buffer():
    env = RehabArmEnv()
    env.reset(seed=0)
    a = np.zeros(2, np.float32)
    first = env.step(a)[4]
    row = env._info_buffer[0].copy()
    arrays = [key for key, shape in hotpath.INFO_FIELDS if shape]
    for key in arrays:
        assert not np.shares_memory(first[key], env._info_buffer)
        first[key][...] = np.nan  # the caller scribbles on its info
    np.testing.assert_array_equal(env._info_buffer[0], row)  # the buffer as the step left it
    second = env.step(a)[4]
    for key in arrays:
        assert np.all(np.isfinite(second[key])), key
        assert not np.shares_memory(second[key], first[key]) and not np.shares_memory(
            second[key], env._info_buffer
        ), key

    buffer = np.random.default_rng(1).normal(size=(3, hotpath.INFO_SIZE))
    kept = buffer.copy()
    rows = np.array([2, 0])
    infos = infos_from_buffer(buffer, rows)
    assert len(infos) == 2
    for info, i in zip(infos, rows.tolist(), strict=True):
        bounds = zip(hotpath.INFO_OFFSETS[:-1], hotpath.INFO_OFFSETS[1:], strict=True)
        for (key, shape), (lo, hi) in zip(hotpath.INFO_FIELDS, bounds, strict=True):
            if shape:
                np.testing.assert_array_equal(info[key], buffer[i, lo:hi].reshape(shape), strict=True)
                info[key][...] = 0.0
            else:
                assert type(info[key]) is float and info[key] == buffer[i, lo], key
    np.testing.assert_array_equal(buffer, kept)


def test_observe_kernel_equals_build_observation_on_a_live_batch():
    """``hotpath.observe`` on the rows [2, 0] of a batch mid-episode: the observations that
    ``build_observation`` makes of the chain state (as ``chain_observation`` reads it) and the
    info fields of numpy's ``chain_infos``; row 1, not asked for, is left alone; and the
    phase of a step past the task's end is clipped at 1 as numpy clips it."""
    batch = BatchedArms(3, physics="compiled", threads=1)
    batch.seed(4)
    batch.set_options([{"human": EVERY_PERSON_FEATURE}, None, {"human": "spastic"}])
    batch.reset()
    for a in np.random.default_rng(5).uniform(-1, 1, (6, 3, 2)).astype(np.float32):
        batch.step(a)
    st, chain, e0 = batch.state, batch.chain, batch.envs[0]
    plan, person, dt, total = batch._plan, batch._person, batch.dt, e0.task.total_time
    sensordata = np.stack([e.plant.data.sensordata for e in batch.envs])  # each arm's own MjData
    rows = np.array([2, 0])

    def observe():
        obs, info = np.zeros((3, OBS_SIZE), np.float32), np.zeros((3, hotpath.INFO_SIZE))
        hotpath.observe(chain.params.view(np.float64), chain.layout.view(np.int64), st.record(), plan, person,
                        sensordata, total, rows, obs, info)  # fmt: skip
        return obs, info

    obs, info = observe()
    m = st.step
    want = build_observation(st.measured[:, 0], st.velocity, plan[m, 0:2], plan[m, 2:4], st.measured[:, 1],
                             m * dt / total, st.stiffness, st.theta)  # fmt: skip
    np.testing.assert_array_equal(want, chain_observation(st, plan, dt, total))
    np.testing.assert_array_equal(obs[rows], want[rows], strict=True)
    np.testing.assert_array_equal(obs[rows], batch._obs_buffer[rows])  # what the step wrote
    assert not obs[1].any() and not info[1].any()
    signals = hotpath.true_signals(sensordata, chain.signal_columns, e0.plant.spring_stiffness)
    numpy_infos = chain_infos(st, plan, person, signals, dt, st.reward[:, 0], st.reward[:, 1])
    for got, i in zip(infos_from_buffer(info, rows), rows.tolist(), strict=True):
        assert_infos_equal(numpy_infos[i], got, f"arm {i}")

    st.step[2] = plan.shape[0] - 1  # past the task's end: phase > 1 before the clip
    obs, _ = observe()
    m = st.step
    want = build_observation(st.measured[:, 0], st.velocity, plan[m, 0:2], plan[m, 2:4], st.measured[:, 1],
                             m * dt / total, st.stiffness, st.theta)  # fmt: skip
    assert m[2] * dt / total > 1.0 and obs[2, OBS_FIELDS["phase"]] == 1.0
    np.testing.assert_array_equal(obs[rows], want[rows], strict=True)
    batch.close()


# ------------------------------------------------------------------ written once, compiled twice
def test_stiffness_of_action_equals_stiffness_from_action():
    """The compiled map of an action onto K_r is numpy's bit for bit, clipping included."""
    rng = np.random.default_rng(6)
    edges = [-1.0, 1.0, 0.0, -0.0, np.nextafter(-1.0, -2.0), np.nextafter(1.0, 2.0), -1e300, 1e300, 0.5]
    actions = np.concatenate([rng.uniform(-3.0, 3.0, 300), edges])
    for k_min, k_max in ((10.0, 400.0), (0.0, 1.0), (3.7, 1234.5)):
        got = np.array([hotpath.stiffness_of_action(a, k_min, k_max) for a in actions.tolist()])
        plain = np.array([stiffness_from_action(a, k_min, k_max) for a in actions.tolist()])
        want = action_to_stiffness(actions, k_min, k_max)
        np.testing.assert_array_equal(got, want, strict=True)
        np.testing.assert_array_equal(plain, want, strict=True)
        assert np.all(got[actions <= -1.0] == k_min)  # clipped: the range's ends
        assert np.all(got[actions >= 1.0] == hotpath.stiffness_of_action(1.0, k_min, k_max))
        assert hotpath.stiffness_of_action(1.0, k_min, k_max) == pytest.approx(k_max, rel=1e-15)
        order = np.argsort(actions)
        assert np.all(np.diff(got[order]) >= 0)  # monotone in the action


def test_work_share_equals_work_fraction():
    """The compiled person's share of the positive work is numpy's, the 0 / 0 case included."""
    rng = np.random.default_rng(7)
    pairs = [tuple(p) for p in rng.exponential(2.0, (200, 2)).tolist()]
    pairs += [(0.0, 0.0), (0.0, 2.5), (2.5, 0.0), (1e-300, 1e-300), (5e-324, 0.0), (1e300, 1e300)]
    for person, robot in pairs:
        got, want = hotpath.work_share(person, robot), work_fraction(person, robot)
        assert type(got) is float and got == want, (person, robot)
        assert 0.0 <= got <= 1.0
    assert hotpath.work_share(0.0, 0.0) == 0.0  # neither did positive work
    assert hotpath.work_share(2.5, 0.0) == 1.0 and hotpath.work_share(0.0, 2.5) == 0.0


# ------------------------------------------------------------------ the batch's threads
def batched_run(threads: int, actions: np.ndarray, seed: int) -> list:
    batch = BatchedArms(len(actions[0]), physics="compiled", threads=threads, **SHORT)
    assert batch.threads == threads
    batch.seed(seed)
    out: list = [batch.reset()]
    for a in actions:
        out.append(batch.step(a))
    batch.close()
    return out


def single_run(n: int, actions: np.ndarray, seed: int) -> list:
    """N single envs with seeds seed + i, reset in the step that ends them (SB3's convention)."""
    envs = [RehabArmEnv(**SHORT) for _ in range(n)]
    out: list = [np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])]
    for a in actions:
        steps = [e.step(a[i]) for i, e in enumerate(envs)]
        dones = np.array([s[2] or s[3] for s in steps])
        obs = np.stack([e.reset()[0] if d else s[0] for e, s, d in zip(envs, steps, dones, strict=True)])
        out.append((obs, np.array([s[1] for s in steps], dtype=np.float32), dones, [s[4] for s in steps]))
    return out


def test_batched_compiled_arms_on_one_or_two_threads_equal_single_envs():
    """Across two autoresets: numba's prange over two threads changes no number."""
    if hotpath.NUMBA_THREADS < 2:
        pytest.skip("numba has one thread here (NUMBA_NUM_THREADS=1)")
    actions = np.random.default_rng(8).uniform(-1, 1, (2 * SHORT_STEPS + 3, 4, 2)).astype(np.float32)
    one, two, singles = batched_run(1, actions, 30), batched_run(2, actions, 30), single_run(4, actions, 30)
    np.testing.assert_array_equal(two[0], one[0], strict=True)
    np.testing.assert_array_equal(singles[0], one[0], strict=True)
    for t, (a, b, s) in enumerate(zip(one[1:], two[1:], singles[1:], strict=True)):
        for k in range(3):  # obs, rewards, dones
            np.testing.assert_array_equal(b[k], a[k], err_msg=f"{t} {k}", strict=True)
            np.testing.assert_array_equal(s[k], a[k], err_msg=f"{t} {k}", strict=True)
        for i in range(4):
            assert_infos_equal(a[3][i], b[3][i], f"step {t} arm {i}")
            extra = {"terminal_observation", "TimeLimit.truncated"}
            assert_infos_equal({k: v for k, v in a[3][i].items() if k not in extra}, s[3][i], f"{t} {i}")
    assert one[SHORT_STEPS][2].all() and one[2 * SHORT_STEPS][2].all()  # both autoresets happened


def test_a_step_of_some_arms_leaves_the_others_untouched():
    """``_advance(actions, rows)`` on two threads steps only ``rows``: the other arms' MjData,
    chain rows, step counts and random streams are as they were."""
    batch = BatchedArms(4, physics="compiled", threads=2, **SHORT)
    batch.seed(9)
    batch.reset()
    a = np.random.default_rng(10).uniform(-1, 1, (4, 2)).astype(np.float32)
    batch.step(a)

    def snapshot(i):
        e, st = batch.envs[i], batch.state
        return (e.plant.get_state(), e.plant.data.sensordata.copy(), [getattr(st, f.name)[i].copy() for f in
                fields(st)], int(batch.elapsed_steps[i]), e.np_random.bit_generator.state)  # fmt: skip

    before = [snapshot(i) for i in range(4)]
    rows = np.array([0, 2])
    obs, _, terminated, truncated, infos = batch._advance(a, rows)
    assert obs.shape == (2, OBS_SIZE) and len(infos) == 2 and not (terminated.any() or truncated.any())
    after = [snapshot(i) for i in range(4)]
    for i in range(4):
        physics, sensors, chain, steps, stream = before[i]
        moved = i in rows
        assert (not np.array_equal(after[i][0], physics)) == moved, i
        assert (after[i][3] == steps + 1) if moved else (after[i][3] == steps), i
        assert (after[i][4] != stream) == moved, i
        if not moved:
            np.testing.assert_array_equal(after[i][1], sensors)
            for x, y in zip(after[i][2], chain, strict=True):
                np.testing.assert_array_equal(x, y)
    batch.close()


def test_a_next_step_autoreset_runs_the_same_on_one_or_two_threads():
    """Gymnasium's NEXT_STEP with masked resets: steps in which some arms reset and the others
    step (rows of the compiled call) give the same numbers on one thread and on two."""
    actions = np.random.default_rng(11).uniform(-1, 1, (3 * SHORT_STEPS, 3, 2)).astype(np.float32)
    runs = []
    for threads in (1, 2):
        vec = RehabArmVectorEnv(3, physics="compiled", threads=threads, **SHORT)
        out = [vec.reset(seed=12)]
        partial = 0
        for t, a in enumerate(actions):
            if t == 3:  # arm 1 restarts, seeded: its episodes end 3 steps after the others'
                mask = np.array([False, True, False])
                out.append(vec.reset(seed=[None, 40, None], options={"reset_mask": mask}))
            ended = vec._autoreset.copy()
            partial += bool(ended.any() and not ended.all())
            out.append(vec.step(a))
        assert partial >= 2  # steps with some arms resetting and the others stepping
        runs.append(out)
        vec.close()
    for t, (a, b) in enumerate(zip(*runs, strict=True)):
        for x, y in zip(a[:-1], b[:-1], strict=True):
            np.testing.assert_array_equal(y, x, err_msg=str(t), strict=True)
        assert a[-1].keys() == b[-1].keys(), t
        for key in a[-1]:
            np.testing.assert_array_equal(b[-1][key], a[-1][key], err_msg=f"{t} {key}", strict=True)


# ------------------------------------------------------------------ the argument
def test_physics_argument_is_checked_and_names_the_choices():
    assert PHYSICS == ("compiled", "python")
    assert RehabArmEnv().physics == "compiled"  # the default
    with pytest.raises(ValueError, match="physics") as err:
        RehabArmEnv(physics="gpu")
    for choice in (*PHYSICS, "gpu"):
        assert repr(choice) in str(err.value)
    with pytest.raises(ValueError, match="physics") as err:
        BatchedArms(2, physics="python")  # the batch's choices are its own
    for choice in BATCH_PHYSICS:
        assert repr(choice) in str(err.value)


def test_a_step_of_repeated_or_foreign_rows_is_refused():
    """Two of numba's threads must never step one MjData: rows are distinct arm indices."""
    from rehab_env.vector import BatchedArms

    batch = BatchedArms(3, threads=2, task={"waypoints": [[0.45, 0.0], [0.47, 0.0]], "durations": [1.0]})
    batch.seed(0)
    batch.reset()
    actions = np.zeros((3, 2))
    for rows in ([0, 0], [1, 3], [-1]):
        with pytest.raises(ValueError, match="distinct arm indices"):
            batch._advance(actions, np.array(rows))
    batch._advance(actions, np.array([0, 2]))  # distinct and in range: stepped
    assert batch.elapsed_steps.tolist() == [1, 0, 1]
    batch.close()


# ------------------------------------------------------------------ the state record
def test_the_state_record_holds_the_chain_states_own_arrays_in_every_binding():
    """The kernels' one state argument (hotpath.StateRecord) is ChainState's fields in order,
    the very arrays (what a kernel writes is the env's state); a deep copy's and an unpickled
    env's record hold their own state's arrays, and stepping the copy leaves the original's."""
    import copy
    import pickle

    assert hotpath.StateRecord._fields == tuple(f.name for f in fields(hotpath.ChainState))
    env = RehabArmEnv()
    env.reset(seed=1)
    for other in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        for e in (env, other):
            record = e._bound.record
            for f in fields(e.chain_state):
                assert getattr(record, f.name) is getattr(e.chain_state, f.name), f.name
        kept = {f.name: getattr(env.chain_state, f.name).copy() for f in fields(env.chain_state)}
        other.step(np.array([0.3, -0.2], dtype=np.float32))
        assert other.chain_state.step[0] == env.n_ctrl
        for name, values in kept.items():
            np.testing.assert_array_equal(getattr(env.chain_state, name), values, err_msg=name)
    batch = BatchedArms(4, physics="loop", **SHORT)  # the batch's binding, and a subgroup's copies
    batch.seed(3)
    batch.reset()
    sub = batch._subgroup(np.array([1, 3]))
    for f in fields(hotpath.ChainState):
        assert getattr(batch._bound.record, f.name) is getattr(batch.state, f.name), f.name
        copied, rows = getattr(sub.chain.record, f.name), getattr(batch.state, f.name)
        assert copied is getattr(sub.state, f.name) and not np.shares_memory(copied, rows), f.name
    batch.close()


@pytest.mark.parametrize("physics", PHYSICS)
def test_the_bound_chain_reuses_the_compiled_entry_point_for_the_same_buffers(physics):
    """After the first call with the env's buffers, BoundChain calls the entry point numba
    compiled for their types (the state record included), not the dispatcher; the record is
    one object for the binding's lifetime."""
    env = RehabArmEnv(physics=physics)
    env.reset(seed=2)
    bound, record = env._bound, env._bound.record
    split = {"_command_fn": hotpath.command, "_sense_fn": hotpath.sense, "_observe_fn": hotpath.observe}
    kernels = {"_run_fn": hotpath.run_actions} if physics == "compiled" else split
    for _ in range(2):
        env.step(np.zeros(2, dtype=np.float32))
        for name, kernel in kernels.items():
            fn = getattr(bound, name)
            assert fn is not kernel, name  # _entry_point found the exact overload
            assert fn in [o.entry_point for o in kernel.overloads.values()], name
    assert env._bound is bound and bound.record is record
