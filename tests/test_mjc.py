"""MuJoCo's C ``mj_step`` called from numba (rehab_env.mjc): the bindings' physics bit for bit,
and no address outlives, or is shared between, the MjModel and MjData it points into."""

import copy
import gc
import pickle
import threading
import weakref

import mujoco
import numba
import numpy as np
import pytest

from rehab_env import mjc
from rehab_env.env import RehabArmEnv
from rehab_env.human import EVERY_PERSON_FEATURE
from rehab_env.plant import RehabPlant, asset_path
from rehab_env.vector import BatchedArms

PHYSICS = ("compiled", "python")


def moving_plant() -> RehabPlant:
    """A plant in motion: the person's hand pulled off the handle's rest, the motors driven."""
    plant = RehabPlant()
    plant.reset((0.5, 0.0))
    plant.set_human((200.0, 150.0), (10.0, 8.0), (0.53, 0.03), (1.0, -1.0))
    plant.command_motors(plant.data.act[plant._act_state] + np.array([0.1, 0.2]), 0.1)
    return plant


def twin_data(model: mujoco.MjModel, data: mujoco.MjData) -> mujoco.MjData:
    """A second MjData of ``model`` in ``data``'s state (controls included)."""
    twin = mujoco.MjData(model)
    mujoco.mj_copyData(twin, model, data)
    return twin


def physics_state(d: mujoco.MjData) -> dict[str, np.ndarray]:
    """What a step changes, with MuJoCo's warning counters."""
    return {
        "qpos": d.qpos.copy(),
        "qvel": d.qvel.copy(),
        "act": d.act.copy(),
        "sensordata": d.sensordata.copy(),
        "time": np.array(d.time),
        "warnings": np.array([w.number for w in d.warning]),
    }


def assert_states_equal(want: dict, got: dict) -> None:
    for key, a in want.items():
        np.testing.assert_array_equal(got[key], a, err_msg=key, strict=True)  # NaN equals NaN here


def row_of(model: mujoco.MjModel, data: mujoco.MjData) -> list[int]:
    """The pointer row (columns PTR_*) of this model and data, from the bindings."""
    return [model._address, data._address, data.ctrl.ctypes.data, data.act.ctypes.data,
            data.sensordata.ctypes.data]  # fmt: skip


def every_field(d: mujoco.MjData) -> dict[str, np.ndarray]:
    """Every numpy array of an MjData (181 in MuJoCo 4.0.1: state, controls, sensordata,
    warmstart, history, every intermediate), its scalars, warning and solver statistics and the
    timers' counts. The timers' durations are left out: MuJoCo's TM_START / TM_END read the
    bindings' wall clock, so no two runs share them. So are the sparse-Jacobian rows
    (efc_J_rownnz, _rowadr, _rowsuper, _colind) of a dense-Jacobian model (the arm: nv 6):
    MuJoCo leaves them unwritten, arena leftovers that differ between two MjData."""
    fields = {k: getattr(d, k).copy() for k in dir(d) if isinstance(getattr(d, k), np.ndarray)}
    if not mujoco.mj_isSparse(d.model):
        for k in ("efc_J_rownnz", "efc_J_rowadr", "efc_J_rowsuper", "efc_J_colind"):
            del fields[k]
    for k in ("time", "ncon", "nefc", "nisland", "nv_awake", "flg_energypos", "flg_energyvel",
              "flg_rnepost", "flg_subtreevel", "maxuse_stack", "maxuse_arena", "maxuse_efc"):  # fmt: skip
        fields[k] = np.array(getattr(d, k))
    fields["warnings"] = np.array([(w.number, w.lastinfo) for w in d.warning])
    fields["timer_counts"] = np.array([t.number for t in d.timer])
    solver = d.solver[: 4 * max(d.nisland, 1)]  # the solver's statistics, of each island
    fields["solver"] = np.array([(s.improvement, s.gradient, s.lineslope, s.nactive, s.nchange, s.neval,
                                  s.nupdate) for s in solver])  # fmt: skip
    return fields


# ------------------------------------------------------------------ the C call itself
@pytest.mark.parametrize("diverging", [False, True])
@pytest.mark.parametrize("loop", ["step_physics", "mj_step_n"])
def test_step_physics_equals_the_bindings_mj_step(diverging, loop):
    """The same state after n steps, and the same warnings and NaNs of a blown-up state (the
    MJCF turns MuJoCo's auto-reset off: the NaNs stay), for both compiled loops."""
    step = getattr(mjc, loop)
    plant = moving_plant()
    m, d = plant.model, plant.data
    twin = twin_data(m, d)
    start = physics_state(d)
    if diverging:
        d.qvel[0] = twin.qvel[0] = np.nan
    step(m._address, d._address, 37)
    mujoco.mj_step(m, twin, nstep=37)
    got, want = physics_state(d), physics_state(twin)
    assert_states_equal(want, got)
    assert_states_equal(every_field(twin), every_field(d))
    assert got["time"] == pytest.approx(start["time"] + 37 * m.opt.timestep)
    if diverging:
        assert np.isnan(got["qpos"]).any() and got["warnings"].sum() > 0
    else:
        assert np.abs(got["qpos"] - start["qpos"]).max() > 1e-3  # it moved: the test is not vacuous
        assert got["warnings"].sum() == 0
    step(m._address, d._address, 0)  # no steps: nothing changes
    assert_states_equal(got, physics_state(d))


# ------------------------------------------------------------------ substeps without sensors
def random_controls(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    low, high = model.actuator_ctrlrange.T
    return rng.uniform(low, high)


def start_states() -> list[RehabPlant]:
    """Plants in several states: at rest at two handle positions, and in motion."""
    plants = []
    for position in ((0.5, 0.0), (0.42, 0.12)):
        plant = RehabPlant()
        plant.reset(position)
        plants.append(plant)
    return plants + [moving_plant()]


@pytest.mark.parametrize("n", [1, 2, 10, 23])
def test_skipping_the_sensors_equals_n_mj_steps_in_every_field(n):
    """step_physics (sensors on the last of its n steps only) against n calls of the bindings'
    mj_step, from several states over random controls: every MjData field bit for bit after
    each call (timers' durations aside, see every_field)."""
    rng = np.random.default_rng(n)
    for plant in start_states():
        m, d = plant.model, plant.data
        assert mjc.skips_sensors(m._address)  # the env's model takes the skipping path
        twin = twin_data(m, d)
        moved = 0.0
        for _ in range(12):
            d.ctrl[:] = twin.ctrl[:] = random_controls(m, rng)
            before = d.qpos.copy()
            mjc.step_physics(m._address, d._address, n)
            mujoco.mj_step(m, twin, nstep=n)
            assert_states_equal(every_field(twin), every_field(d))
            moved = max(moved, np.abs(d.qpos - before).max())
        assert moved > 1e-6 and np.all(np.isfinite(d.sensordata))  # not vacuous


@numba.njit
def substep_without_sensors(model: int, data: int) -> None:
    mjc._step_without_sensors(mjc.as_pointer(model), mjc.as_pointer(data), data)


def test_a_substep_without_sensors_is_mj_step_but_for_the_sensors():
    """One skipped substep advances the state exactly as mj_step does and leaves sensordata as
    it was (the skipping is real: mj_step's own sensordata changed)."""
    plant = moving_plant()
    m, d = plant.model, plant.data
    twin = twin_data(m, d)
    sensors = d.sensordata.copy()
    substep_without_sensors(m._address, d._address)
    mujoco.mj_step(m, twin)
    for key in ("qpos", "qvel", "act", "qacc", "qacc_warmstart", "time", "ctrl"):
        np.testing.assert_array_equal(getattr(d, key), getattr(twin, key), err_msg=key, strict=True)
    np.testing.assert_array_equal(d.sensordata, sensors)
    assert not np.array_equal(twin.sensordata, sensors)
    assert d.timer[0].number == twin.timer[0].number  # mj_step's step timer counted


def history_model() -> mujoco.MjModel:
    """The arm with a sensor history (mj_advance copies sensordata into it each step)."""
    spec = mujoco.MjSpec.from_file(asset_path())
    spec.sensors[0].nsample = 4
    return spec.compile()


@pytest.mark.parametrize("option", ["euler", "rk4", "fwdinv", "history", "sensor_callback"])
def test_options_not_replicated_fall_back_to_mj_step(option):
    """For what the skipping substep does not replicate, step_physics is n plain mj_steps:
    skips_sensors says no, and every field equals the bindings' mj_step."""
    plant = moving_plant()
    m = history_model() if option == "history" else copy.deepcopy(plant.model)
    if option == "history":
        assert m.nhistory > 0
    if option in ("euler", "rk4"):
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{option.upper()}")
    if option == "fwdinv":
        m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_FWDINV
    fresh = mujoco.MjData(m)
    for key in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "time"):  # the plant's state
        setattr(fresh, key, getattr(plant.data, key))
    d, twin, third = twin_data(m, fresh), twin_data(m, fresh), twin_data(m, fresh)
    assert mjc.skips_sensors(plant.model._address)
    calls = []
    if option == "sensor_callback":
        mujoco.set_mjcb_sensor(lambda model, data, stage: calls.append(stage))
    try:
        assert not mjc.skips_sensors(m._address)
        mjc.step_physics(m._address, d._address, 10)
        mujoco.mj_step(m, twin, nstep=10)
        mujoco.mj_step(m, third, nstep=10)
    finally:
        mujoco.set_mjcb_sensor(None)
    # the state, outputs and counters (a fresh MjData's arena leftovers, which every_field
    # would see where a step writes nothing, differ between the three copies)
    want, again, got = every_field(twin), every_field(third), every_field(d)
    keys = ("qpos", "qvel", "act", "ctrl", "qacc", "qacc_warmstart", "sensordata", "history", "time",
            "xpos", "xquat", "actuator_force", "qfrc_constraint", "warnings", "timer_counts")  # fmt: skip
    for key in keys:
        np.testing.assert_array_equal(again[key], want[key], err_msg=key, strict=True)
        np.testing.assert_array_equal(got[key], want[key], err_msg=key, strict=True)
    if option == "sensor_callback":
        assert len(calls) == 0  # (the arm has no user sensor: mjcb_sensor is never called)
    assert mjc.skips_sensors(plant.model._address)  # the env's model again, callback unset
    if option == "history":  # the fallback matters: skipping would store stale sensordata
        skipped = twin_data(m, d)
        for _ in range(9):
            substep_without_sensors(m._address, skipped._address)
        mujoco.mj_step(m, skipped)
        mujoco.mj_step(m, twin, nstep=10)
        mjc.step_physics(m._address, d._address, 10)
        np.testing.assert_array_equal(d.history, twin.history)
        assert not np.array_equal(skipped.history, twin.history)


def test_doubles_is_a_view_of_mjdata_memory():
    plant = moving_plant()
    d = plant.data
    ctrl = mjc.doubles(d.ctrl.ctypes.data, d.ctrl.size)
    np.testing.assert_array_equal(ctrl, d.ctrl)
    values = np.arange(d.ctrl.size, dtype=float) - 3.5
    ctrl[:] = values  # through the view: into MjData
    np.testing.assert_array_equal(d.ctrl, values)
    d.ctrl[2] = 42.0  # and back
    assert ctrl[2] == 42.0
    sensors = mjc.doubles(d.sensordata.ctypes.data, d.sensordata.size)
    plant.step(5)  # the bindings step: the view sees the new sensordata
    np.testing.assert_array_equal(sensors, d.sensordata)


# ------------------------------------------------------------------ ArmPointers
def test_arm_pointers_table_holds_each_arms_own_addresses():
    plants = [moving_plant() for _ in range(3)]
    ptrs = mjc.ArmPointers([(p.model, p.data) for p in plants])
    m = plants[0].model
    assert ptrs.dims == (m.nu, m.na, m.nsensordata)
    assert ptrs.table.shape == (3, mjc.N_PTR) and ptrs.table.dtype == np.int64
    for i, p in enumerate(plants):
        assert ptrs.table[i].tolist() == row_of(p.model, p.data)
    assert len(set(ptrs.table.ravel().tolist())) == ptrs.table.size  # nothing shared between arms


def test_arm_pointers_keep_the_model_and_data_alive():
    """After the caller drops its references, stepping through the table still steps a live
    MjData (equal to a twin stepped by the bindings); the ArmPointers is what held them."""
    plant = moving_plant()
    m, d = plant.model, plant.data
    twin = twin_data(m, d)
    ptrs = mjc.ArmPointers([(m, d)])
    alive = weakref.ref(m), weakref.ref(d)
    del plant, m, d
    gc.collect()
    assert all(ref() is not None for ref in alive)
    row = ptrs.table[0]
    mjc.step_physics(int(row[mjc.PTR_MODEL]), int(row[mjc.PTR_DATA]), 25)
    mujoco.mj_step(twin.model, twin, nstep=25)
    nu, na, ns = ptrs.dims
    np.testing.assert_array_equal(mjc.doubles(int(row[mjc.PTR_SENSOR]), ns), twin.sensordata)
    np.testing.assert_array_equal(mjc.doubles(int(row[mjc.PTR_ACT]), na), twin.act)
    np.testing.assert_array_equal(alive[1]().qpos, twin.qpos)
    del ptrs, twin  # (an MjData holds its model)
    gc.collect()
    assert all(ref() is None for ref in alive)  # the weak references do see a release


def test_set_model_points_at_the_new_model_and_keeps_it_alive():
    plant = moving_plant()
    ptrs = mjc.ArmPointers([(plant.model, plant.data)])
    other = copy.deepcopy(plant.model)
    other.body_mass[plant._hand_body] *= 2.0  # a heavier hand: stepping it differs
    held = weakref.ref(other)
    ptrs.set_model(0, other)
    assert ptrs.table[0, mjc.PTR_MODEL] == other._address != plant.model._address
    assert ptrs.table[0].tolist()[1:] == row_of(plant.model, plant.data)[1:]  # the data's stay
    twin = twin_data(plant.model, plant.data)
    del other
    gc.collect()
    assert held() is not None
    mjc.step_physics(int(ptrs.table[0, mjc.PTR_MODEL]), int(ptrs.table[0, mjc.PTR_DATA]), 20)
    mujoco.mj_step(held(), twin, nstep=20)
    np.testing.assert_array_equal(plant.data.qpos, twin.qpos)  # stepped on the new model


def test_arm_pointers_refuse_copies_and_mismatched_sizes():
    plant = moving_plant()
    ptrs = mjc.ArmPointers([(plant.model, plant.data)])
    for copier in (pickle.dumps, copy.deepcopy, copy.copy):
        with pytest.raises(TypeError, match="raw addresses"):
            copier(ptrs)
    empty = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")  # nu = na = 0
    with pytest.raises(ValueError, match="sizes"):
        ptrs.set_model(0, empty)
    assert ptrs.table[0, mjc.PTR_MODEL] == plant.model._address  # refused: unchanged
    small = (empty, mujoco.MjData(empty))
    with pytest.raises(ValueError, match="differ in size"):
        mjc.ArmPointers([(plant.model, plant.data), small])
    with pytest.raises(ValueError, match="differ in size"):
        mjc.ArmPointers([(plant.model, small[1])])  # a model with another model's data


def test_arm_pointers_refuse_a_model_that_is_not_the_datas():
    """A model with the data's nu, na and nsensordata but more bodies and joints (nq 13 against
    the data's 6): stepping the pair would write past the data's arrays, so it must be refused
    (never stepped here)."""
    plant = RehabPlant()
    spec = mujoco.MjSpec.from_file(asset_path())
    spec.worldbody.add_body(name="extra", mass=1.0, inertia=[0.01, 0.01, 0.01]).add_freejoint()
    other = spec.compile()
    m = plant.model
    assert (other.nu, other.na, other.nsensordata) == (m.nu, m.na, m.nsensordata) and other.nq > m.nq
    with pytest.raises(ValueError):
        mjc.ArmPointers([(other, plant.data)])
    ptrs = mjc.ArmPointers([(m, plant.data)])
    with pytest.raises(ValueError):
        ptrs.set_model(0, other)


# ------------------------------------------------------------------ the env's copies
def episode(env: RehabArmEnv, actions: np.ndarray) -> list[tuple]:
    """(obs, reward, terminated, truncated, info) of each action."""
    return [env.step(a) for a in actions]


def assert_steps_equal(want: list[tuple], got: list[tuple]) -> None:
    assert len(want) == len(got)
    for t, (a, b) in enumerate(zip(want, got, strict=True)):
        np.testing.assert_array_equal(b[0], a[0], err_msg=f"obs {t}", strict=True)
        assert b[1:4] == a[1:4], t  # reward, terminated, truncated, exactly
        assert b[4].keys() == a[4].keys(), t
        for key in a[4]:
            np.testing.assert_array_equal(b[4][key], a[4][key], err_msg=f"{key} {t}", strict=True)


def actions_of(seed: int, n: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 2)).astype(np.float32)


@pytest.mark.parametrize("physics", PHYSICS)
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_env_steps_its_own_mjdata(physics, how):
    """A copy mid-episode binds its own MjModel and MjData (it used to write its controls into
    a detached array): stepping it leaves the original's MjData as it was, and both then give
    the same steps for the same actions."""
    env = RehabArmEnv(physics=physics)
    env.reset(seed=11)
    episode(env, actions_of(1, 5))
    twin = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    own = twin._pointers.table[0].tolist()
    assert own == row_of(twin.plant.model, twin.plant.data)
    assert not set(own) & set(env._pointers.table[0].tolist())  # no address of the original's
    for view, array in ((twin._ctrl, twin.plant.data.ctrl), (twin._act, twin.plant.data.act),
                        (twin._sensordata, twin.plant.data.sensordata)):  # fmt: skip
        assert np.shares_memory(view, array) and not np.shares_memory(view, env.plant.data.ctrl)
    before = physics_state(env.plant.data)
    later = actions_of(2, 8)
    copied = episode(twin, later)
    assert_states_equal(before, physics_state(env.plant.data))  # the original's MjData untouched
    assert twin.plant.data.time > before["time"]  # the copy's own moved
    assert_steps_equal(episode(env, later), copied)
    assert_states_equal(physics_state(env.plant.data), physics_state(twin.plant.data))


def test_a_copy_outlives_its_original():
    """The copy refers to nothing of the original's: freed, the original leaves it intact."""
    env, reference = RehabArmEnv(), RehabArmEnv()
    for e in (env, reference):
        e.reset(seed=4)
        episode(e, actions_of(3, 3))
    twin = copy.deepcopy(env)
    held = weakref.ref(env.plant.data)
    del env
    gc.collect()
    assert held() is None
    later = actions_of(4, 10)
    assert_steps_equal(episode(reference, later), episode(twin, later))


# ------------------------------------------------------------------ threads
def solo_run(seed: int, actions: np.ndarray, episodes: int = 1) -> list[tuple]:
    env = RehabArmEnv()
    out = []
    for k in range(episodes):
        env.reset(seed=seed + k)
        out += episode(env, actions)
    return out


def run_in_thread(target, *args) -> tuple[threading.Thread, dict]:
    """Start ``target(*args)`` on a thread; its result or exception lands in the dict."""
    box: dict = {}

    def body() -> None:
        try:
            box["out"] = target(*args)
        except BaseException as err:  # re-raised on the main thread
            box["error"] = err

    thread = threading.Thread(target=body)
    thread.start()
    return thread, box


def test_two_envs_stepped_on_two_threads_equal_their_solo_runs():
    """The compiled call releases the GIL: two envs step at the same time on two threads, on
    their own MjData, and each gives its solo trajectory."""
    actions = actions_of(5, 60)
    want = solo_run(7, actions)
    envs = [RehabArmEnv(), RehabArmEnv()]
    for e in envs:
        e.reset(seed=7)
    tables = [set(e._pointers.table[0].tolist()) for e in envs]
    assert not tables[0] & tables[1]
    start = threading.Barrier(2)

    def run(env: RehabArmEnv) -> list[tuple]:
        start.wait()
        return episode(env, actions)

    threads = [run_in_thread(run, e) for e in envs]
    for thread, box in threads:
        thread.join(60)
        assert not thread.is_alive()
        if "error" in box:
            raise box["error"]
        assert_steps_equal(want, box["out"])


def test_envs_freed_while_another_steps_leave_it_intact():
    """Thread A steps env B over two episodes while this thread builds, steps and frees
    other envs (their MjModel and MjData released by the garbage collector): B's trajectory
    is its solo run."""
    actions = actions_of(6, 100)
    want = solo_run(21, actions, episodes=2)
    thread, box = run_in_thread(solo_run, 21, actions, 2)
    freed_while_running = 0
    for k in range(10):
        other = RehabArmEnv()
        other.reset(seed=k)
        other.step(np.zeros(2, np.float32))
        held = weakref.ref(other.plant.data)
        del other
        gc.collect()
        assert held() is None  # its MjData was freed
        if not thread.is_alive():
            break
        freed_while_running += 1
    thread.join(60)
    if "error" in box:
        raise box["error"]
    assert freed_while_running >= 1  # the frees overlapped the stepping
    assert_steps_equal(want, box["out"])


def test_two_batches_launched_from_two_threads_equal_their_solo_runs():
    """Two batches on numba's thread pool, stepped from two Python threads at once: the
    launches take turns (numba's workqueue layer aborts on concurrent launches) and each batch
    gives the numbers it gives alone."""
    actions = np.random.default_rng(12).uniform(-1, 1, (20, 3, 2)).astype(np.float32)

    def run(seed: int, start: threading.Barrier | None = None) -> list[tuple]:
        batch = BatchedArms(3, physics="compiled", threads=2)
        batch.seed(seed)
        out = [(batch.reset(),)]
        if start is not None:
            start.wait()
        out += [batch.step(a)[:3] for a in actions]
        batch.close()
        return out

    want = [run(1), run(2)]
    start = threading.Barrier(2)
    threads = [run_in_thread(run, seed, start) for seed in (1, 2)]
    for (thread, box), solo in zip(threads, want, strict=True):
        thread.join(60)
        assert not thread.is_alive()
        if "error" in box:
            raise box["error"]
        for t, (a, b) in enumerate(zip(solo, box["out"], strict=True)):
            for x, y in zip(a, b, strict=True):  # obs (, rewards, dones)
                np.testing.assert_array_equal(y, x, err_msg=str(t), strict=True)


# ------------------------------------------------------------------ divergence
def test_a_diverging_simulation_ends_the_compiled_env_as_the_python_one():
    """NaN velocities: the compiled env reports what the Python loop reports, with MuJoCo's
    same warnings and NaN state (no reset inside the compiled call)."""
    outs, states = {}, {}
    for physics in PHYSICS:
        env = RehabArmEnv(physics=physics)
        env.reset(seed=0)
        env.step(np.zeros(2, np.float32))
        env.plant.data.qvel[0] = np.nan
        outs[physics] = episode(env, np.zeros((1, 2), np.float32))
        states[physics] = physics_state(env.plant.data)
    ((obs, reward, terminated, _, _),) = outs["compiled"]
    assert terminated and np.isnan(states["compiled"]["qpos"]).any()
    np.testing.assert_array_equal(outs["compiled"][0][0], outs["python"][0][0], strict=True)
    np.testing.assert_equal(reward, outs["python"][0][1])  # NaN equals NaN
    assert outs["compiled"][0][2:4] == outs["python"][0][2:4]
    assert_states_equal(states["python"], states["compiled"])
    assert states["compiled"]["warnings"].sum() > 0


# ------------------------------------------------------------------ the batch
def test_batched_arms_point_at_their_own_data_and_the_shared_models():
    """Each arm steps its own env's MjData on the batch's model of its hand mass; the table
    keeps those models alive; a copy of the batch is refused; close() then frees cleanly."""
    batch = BatchedArms(4, physics="compiled")
    table = batch._pointers.table
    for i, e in enumerate(batch.envs):  # before any reset: each env's own model
        assert table[i].tolist() == row_of(e.plant.model, e.plant.data)
    batch.seed(3)
    heavy = {"human": EVERY_PERSON_FEATURE}  # a hand of (1.5, 1.2) kg, not the default's
    batch.set_options([heavy, None, heavy, None])
    batch.reset()
    models = batch._models_by_mass
    assert len(models) == 2
    assert table[0, mjc.PTR_MODEL] == table[2, mjc.PTR_MODEL] != table[1, mjc.PTR_MODEL]
    assert table[1, mjc.PTR_MODEL] == table[3, mjc.PTR_MODEL]
    for i, e in enumerate(batch.envs):
        shared = models[tuple(e.plant.hand_mass().tolist())]
        assert shared is not e.plant.model
        assert table[i].tolist() == row_of(shared, e.plant.data)
        np.testing.assert_array_equal(shared.body_mass, e.plant.model.body_mass)
        np.testing.assert_array_equal(shared.dof_armature, e.plant.model.dof_armature)
    data_columns = table[:, mjc.PTR_DATA :].ravel().tolist()
    assert len(set(data_columns)) == len(data_columns)
    held = [weakref.ref(m) for m in models.values()]
    models.clear()  # the batch's dict lets go: the table still holds them
    gc.collect()
    assert all(ref() is not None for ref in held)
    for _ in range(3):
        obs, rewards, dones, _ = batch.step(actions_of(8, 4))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards)) and not dones.any()
    with pytest.raises(TypeError, match="raw addresses"):
        copy.deepcopy(batch)
    batch.close()
    data = [weakref.ref(e.plant.data) for e in batch.envs]
    del batch, table, e, shared
    gc.collect()
    assert all(ref() is None for ref in held + data)
