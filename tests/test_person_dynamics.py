"""The person as a participant (issue 12): impedance matrices, 2-D intent, effort and tremor,
the reactive person (spasticity, slacking, fatigue), the participation integrals, the carried
state, and validation. Closed forms and laws first; compiled == numpy in tests/test_hotpath.py
and below."""

import copy
import math

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from agents.vec_env import BatchedRehabArm
from controllers.trajectory import TASKS
from rehab_env import hotpath
from rehab_env.env import RehabArmEnv
from rehab_env.hotpath import Col, PersonVar, person_rows
from rehab_env.human import (
    EVERY_PERSON_FEATURE,
    Human,
    HumanProfile,
    ImpedanceEllipse,
    PersonDynamics,
    Schedule,
)
from rehab_env.plant import RehabPlant
from rehab_env.vector import RehabArmVectorEnv

SHORT_TASK = {"waypoints": [[0.5, 0.0], [0.45, 0.0]], "durations": [1.0]}  # 1 s: 10 actions
D = np.array([-1.0, 0.0])  # reach_ac's task direction (A -> C)


def run(env, options, action=0.0, seed=0):
    """One episode at a constant action; the infos of every step."""
    env.reset(seed=seed, options=options)
    infos, done = [], False
    while not done:
        _, _, term, trunc, info = env.step(np.full(2, action, np.float32))
        infos.append(info)
        done = term or trunc
    assert not term
    return infos


def series(infos, key):
    return np.array([info[key] for info in infos])


# ---------------------------------------------------------------- impedance matrices
def test_anisotropic_stiffness_gives_minus_k_dx_through_the_tendon():
    """The table, the compiled command and the MJCF's tendon together: the hand displaced by
    dx from its intent feels -K dx (closed form), off-diagonal included."""
    k = np.array([[400.0, 150.0], [150.0, 200.0]])
    env = RehabArmEnv()
    env.reset(seed=0, options={"human": {"stiffness": k.tolist(), "damping": 0.0, "intent_gain": 0.0}})
    env._bound.command(env._plan, env._person, env._probe, env._act, env._ctrl)
    m, d, plant = env.plant.model, env.plant.data, env.plant
    assert d.ctrl[m.actuator("hand_stiffness_xy").id] == 150.0  # k_xy = b, axes a - b, d - b
    np.testing.assert_array_equal(d.ctrl[plant._act_hand_stiffness], [250.0, 50.0])
    for dx in ([0.01, 0.0], [0.0, -0.02], [0.013, 0.007]):
        d.qpos[plant._qpos_hand] = TASKS["reach_ac"].start + dx
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(plant.human_force(), -k @ dx, rtol=1e-12, atol=1e-12)


def test_ellipse_is_the_matrix_of_its_eigenvalues_and_axis():
    e = ImpedanceEllipse(magnitude=300.0, anisotropy=4.0, orientation=30.0)
    k = HumanProfile(stiffness={"magnitude": 300.0, "anisotropy": 4.0, "orientation": 30.0}).stiffness_matrix
    w, v = np.linalg.eigh(k)
    np.testing.assert_allclose(w, [150.0, 600.0], rtol=1e-12)  # m / sqrt(r), m sqrt(r)
    assert math.sqrt(w[0] * w[1]) == pytest.approx(300.0)  # magnitude: geometric mean
    axis = v[:, 1] * np.sign(v[0, 1])
    np.testing.assert_allclose(axis, [math.cos(math.radians(30)), math.sin(math.radians(30))], atol=1e-12)
    np.testing.assert_allclose(e.matrix(), k, rtol=0, atol=0)
    # an env with the ellipse runs exactly the episode of the same matrix
    env = RehabArmEnv(task=SHORT_TASK)
    ellipse = {"stiffness": {"magnitude": 300.0, "anisotropy": 4.0, "orientation": 30.0}}
    a, b = run(env, {"human": ellipse}), run(env, {"human": {"stiffness": k.tolist()}})
    for key in ("interaction_force", "human_stiffness_matrix", "reward_power"):
        np.testing.assert_array_equal(series(a, key), series(b, key))


def test_schedules_scale_a_matrix_by_congruence():
    """Per-axis factors: diagonal times f_x, f_y, off-diagonal times sqrt(f_x f_y); so K(t)
    = S K S stays symmetric positive definite, and a pair keeps its per-axis product."""
    k = [[300.0, 100.0], [100.0, 200.0]]
    prof = HumanProfile(
        stiffness=k,
        stiffness_schedule=(Schedule("constant", value=0.25), Schedule("constant", value=0.64)),
    )
    hs = Human(prof, TASKS["reach_ac"], np.random.default_rng(0)).state(1.0)
    s = np.diag(np.sqrt([0.25, 0.64]))
    np.testing.assert_allclose(hs.stiffness_matrix, s @ np.array(k) @ s, rtol=1e-14)


def test_implicitfast_integrates_the_tendon_damping_implicitly():
    """The tendon damper's derivative is in qDeriv (off-diagonal included), so a damping far
    beyond the explicit limit B dt / M < 2 stays stable under implicitfast and explodes
    under Euler."""
    b = ImpedanceEllipse(magnitude=5000.0, anisotropy=4.0, orientation=45.0).matrix()  # up to 10^4 N s/m

    def final_speed(integrator):
        plant = RehabPlant()
        plant.model.opt.integrator = integrator
        plant.reset([0.5, 0.0])
        plant.set_human(np.zeros((2, 2)) + [[800.0, 300.0], [300.0, 400.0]], b, [0.52, 0.01])
        plant.data.qvel[plant._dof_hand] = [0.3, -0.2]
        plant.step(2000)
        return float(np.linalg.norm(plant.handle_velocity())), plant

    speed, plant = final_speed(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    assert speed < 0.01  # creeping toward x_h (overdamped), bounded
    m, d = plant.model, plant.data
    dense = np.zeros((m.nv, m.nv))
    mujoco.mju_sparse2dense(dense, d.qDeriv, m.D_rownnz, m.D_rowadr, m.D_colind)
    hand = plant._dof_hand
    np.testing.assert_allclose(dense[np.ix_(hand, hand)], -b, rtol=1e-12)
    with np.errstate(all="ignore"):
        explicit, _ = final_speed(mujoco.mjtIntegrator.mjINT_EULER)
    assert not explicit < 1e3  # diverged (or non-finite)


def test_a_stiff_anisotropic_person_stays_stable_in_the_env():
    person = {
        "stiffness": {"magnitude": 1200.0, "anisotropy": 4.0, "orientation": -60.0},
        "damping": {"magnitude": 60.0, "anisotropy": 3.0, "orientation": 20.0},
        "spasticity": {"damping": 50.0, "threshold": 0.05},
    }
    # the physics' claim, with the monitor off: a person this stiff against K_max passes 40 N
    infos = run(RehabArmEnv(safety=False), {"human": person}, action=1.0)
    assert np.all(np.isfinite(series(infos, "interaction_force")))
    assert np.abs(series(infos, "tracking_error")).max() < 0.05


# ---------------------------------------------------------------- 2-D intent, effort, tremor
def test_window_schedule_makes_a_lateral_deviation_between_two_times():
    prof = HumanProfile.from_dict(
        {
            "intent_offset": [0, 0.03],
            "intent_offset_schedule": {
                "kind": "window",
                "value": 0,
                "end_value": 1,
                "t_start": 3,
                "t_end": 7,
            },
        }
    )
    t = np.arange(1001) * 0.01
    hs = Human(prof, TASKS["reach_ac"], np.random.default_rng(0)).trajectory(t)
    inside = (t >= 3) & (t < 7)
    np.testing.assert_array_equal(hs.intent[:, 1], np.where(inside, 0.03, 0.0))
    np.testing.assert_allclose(hs.intent[:, 0], TASKS["reach_ac"].evaluate(t)[0][:, 0])


def test_tremor_effort_vector_and_learned_command_reach_the_hand():
    """f_vol = effort d + effort_vector + u d (slack, fatigue off); the tremor is in the
    involuntary force control, at its frequency in Hz, and a spent person (phi = 1) keeps it."""
    prof = {
        "effort": 2.0,
        "effort_vector": [0.5, -1.0],
        "tremor": {"amplitude": [0.4, 0.2], "frequency_hz": 5.0, "phase": 0.3},
    }
    env = RehabArmEnv(task=SHORT_TASK, action_rate=100.0)
    infos = run(env, {"human": prof, "person_state": {"learned_command": 1.5}})
    np.testing.assert_allclose(series(infos, "voluntary_force"), np.tile(3.5 * D + [0.5, -1.0], (100, 1)))
    t = np.arange(env._person.shape[1]) * env.control_dt
    k, x_h = env._person[0, :, Col.k_x], env._plan[:, 0]  # intent_gain 1: x_h = x_d
    tremor = 0.4 * np.sin(2 * np.pi * 5.0 * t + 0.3)
    np.testing.assert_allclose(env._person[0, :, Col.g_x], k * x_h + tremor, rtol=1e-12, atol=1e-12)
    sine = Schedule("sinusoid", value=0.0, amplitude=1.0, frequency_hz=5.0).realize(
        np.random.default_rng(0), 1
    )
    assert sine(0.07) == pytest.approx(math.sin(2 * math.pi * 5.0 * 0.07), rel=1e-14)
    lazy = run(env, {"human": prof, "person_state": {"fatigue": 1.0}})  # no recovery: phi stays 1
    assert np.all(series(lazy, "voluntary_force") == 0.0)
    m, plant = env.plant.model, env.plant
    last = env.chain_state.step[0] - 1  # the row the last command used
    np.testing.assert_array_equal(
        plant.data.ctrl[plant._act_hand_force], env._person[0, last, Col.g_x : Col.g_y + 1]
    )
    assert m.nu == 10


# ---------------------------------------------------------------- spasticity
@pytest.mark.parametrize("velocity", [[0.03, 0.04], [0.0, -0.09], [0.3, -0.4], [-0.2, 0.0]])
def test_spastic_damping_adds_the_reflex_force_above_the_threshold_only(velocity):
    """The compiled reflex (from |v| at the period's start) through the damping controls:
    -B v below v_th = 0.1 m/s, -B v - B_s (|v| - v_th) v / |v| above."""
    b = np.array([[20.0, 5.0], [5.0, 10.0]])
    prof = HumanProfile(stiffness=0.0, damping=b.tolist(), spasticity={"damping": 40.0, "threshold": 0.1})
    pp, ps = person_rows(PersonDynamics(prof, D, 0.01))
    v = np.array(velocity)
    hotpath.person_observe(pp, ps, 0.0, 0.0, v[0], v[1], 0.0, 0.0, *D, False)
    plant = RehabPlant()
    plant.reset([0.5, 0.0])
    plant.set_human(np.zeros((2, 2)), b + ps[PersonVar.extra_damping] * np.eye(2), [0.5, 0.0])
    plant.data.qvel[plant._dof_hand] = v
    mujoco.mj_forward(plant.model, plant.data)
    speed = np.linalg.norm(v)
    reflex = -40.0 * (speed - 0.1) * v / speed if speed > 0.1 else np.zeros(2)
    np.testing.assert_allclose(plant.human_force(), -b @ v + reflex, rtol=1e-12, atol=1e-13)


def test_spastic_damping_follows_the_hand_speed_in_an_episode():
    env = RehabArmEnv(action_rate=100.0)
    infos = run(env, {"human": {"spasticity": {"damping": 30.0, "threshold": 0.03}}}, action=1.0)
    speed = np.linalg.norm(series(infos, "handle_velocity"), axis=1)
    expected = np.where(speed > 0.03, 30.0 * (1 - 0.03 / np.maximum(speed, 1e-300)), 0.0)
    np.testing.assert_allclose(series(infos, "spastic_damping"), expected, rtol=1e-12, atol=1e-14)
    assert (expected > 0).sum() > 200 and (expected == 0).sum() > 50  # both sides were visited


# ---------------------------------------------------------------- slacking
SLACKER = {"intent_lead": -0.5, "effort": 2.0, "slacking": {"gain": 0.3, "time_constant": 1.0}}


def test_slacking_follows_its_first_order_law_and_the_robots_assistance():
    """A lagging person: a stiff robot (K_r = 400 N/m) drags them, its assistance a =
    max(0, -F_h . d) drives s* = clip(1 - g a, 0, 1) to 0 and s decays as exp(-t / tau);
    a compliant robot (K_r = 10 N/m) barely assists and s stays near 1."""
    env = RehabArmEnv(action_rate=100.0)  # one control step per env step: every sample in info
    decay = math.exp(-env.control_dt / 1.0)
    for action in (1.0, -1.0):
        infos = run(env, {"human": SLACKER}, action=action)
        s, force = series(infos, "slack"), series(infos, "interaction_force")
        target = np.clip(1 - 0.3 * np.maximum(0.0, -force @ D), 0.0, 1.0)
        previous = np.concatenate([[1.0], s[:-1]])
        np.testing.assert_allclose(s, target + (previous - target) * decay, rtol=1e-12, atol=1e-15)
        effort = series(infos, "voluntary_force") @ D
        np.testing.assert_allclose(effort[1:], 2.0 * s[:-1], rtol=1e-12)  # f_vol = s f_des
        if action == 1.0:
            assert s.min() < 0.05
            run_of_zero = np.flatnonzero(target == 0.0)
            m0, m1 = run_of_zero[0], run_of_zero[0] + 100
            assert np.all(target[m0 : m1 + 1] == 0.0)
            assert s[m1] == pytest.approx(s[m0] * math.exp(-100 * env.control_dt / 1.0), rel=1e-12)
        else:
            assert s.min() > 0.8 and s.mean() > 0.9


# ---------------------------------------------------------------- fatigue
def test_fatigue_rises_as_the_linear_ode_predicts_and_recovers_exponentially():
    """Constant demand c = |f_des| / mvc: dphi/dt = F c (1 - phi) - R phi (u = (1 - phi) c,
    the capacity on the force), phi(t) = phi_ss (1 - exp(-(F c + R) t)); at rest
    phi(t) = phi_0 exp(-R t)."""
    rate, recovery, mvc, effort = 0.5, 0.1, 40.0, 20.0
    fatigue = {"rate": rate, "recovery": recovery, "mvc": mvc}
    env = RehabArmEnv(action_rate=100.0)
    infos = run(env, {"human": {"effort": effort, "fatigue": fatigue}})
    phi, t = series(infos, "fatigue"), np.arange(1, 1001) * env.control_dt
    c = effort / mvc
    lam = rate * c + recovery
    np.testing.assert_allclose(phi, rate * c / lam * (1 - np.exp(-lam * t)), rtol=2e-3)
    force = np.linalg.norm(series(infos, "voluntary_force"), axis=1)
    np.testing.assert_allclose(force[1:], (1 - phi[:-1]) * effort, rtol=1e-12)  # capacity 1 - phi
    assert np.all(force / mvc <= 1 - np.concatenate([[0.0], phi[:-1]]) + 1e-15)  # u <= 1 - phi
    rest = run(env, {"human": {"effort": 0.0, "fatigue": fatigue}, "person_state": {"fatigue": 0.6}})
    np.testing.assert_allclose(series(rest, "fatigue"), 0.6 * np.exp(-recovery * t), rtol=1e-12)
    assert env.person_state == {
        "slack": 1.0,
        "fatigue": pytest.approx(0.6 * math.exp(-1.0)),
        "learned_command": 0.0,
    }


# ---------------------------------------------------------------- participation
def test_robot_work_is_minus_the_rewards_power_and_the_integrals_add_up():
    env = RehabArmEnv()
    infos = run(env, {"human": EVERY_PERSON_FEATURE}, action=0.3)
    power = series(infos, "reward_power") / env.power_reward_weight  # F_h . v averaged per action
    w_r = series(infos, "robot_work")
    np.testing.assert_allclose(w_r, -np.cumsum(power) * env.action_dt, rtol=1e-9, atol=1e-12)
    last = infos[-1]
    assert last["robot_work_positive"] >= max(last["robot_work"], 0.0)
    assert last["person_work_positive"] >= max(last["person_work"], 0.0)
    share = last["person_work_positive"] / (last["person_work_positive"] + last["robot_work_positive"])
    assert last["person_work_fraction"] == pytest.approx(share) and 0 < share < 1
    assert last["mean_voluntary_effort"] > 0


def test_a_passive_limb_does_no_active_work_and_a_steady_effort_is_its_mean():
    # a limb held at the start against K_max passes 40 N: the accounting's claim, monitor off
    env = RehabArmEnv(action_rate=100.0, safety=False)
    passive = run(env, {"human": {"intent_gain": 0.0, "effort": 0.0}}, action=1.0)
    assert all(i["person_work"] == 0.0 and i["person_work_fraction"] == 0.0 for i in passive)
    assert passive[-1]["robot_work_positive"] > 0.0  # the robot moved the limb
    steady = run(env, {"human": {"effort": 2.0}}, action=1.0)
    assert steady[-1]["mean_voluntary_effort"] == pytest.approx(2.0, rel=1e-12)
    error = series(steady, "tracking_error") @ D
    assert steady[-1]["task_error_integral"] == pytest.approx(error.sum() * env.control_dt, rel=1e-9)


# ---------------------------------------------------------------- the carried state
def test_person_state_is_carried_between_episodes_and_validated():
    person = {**SLACKER, "fatigue": {"rate": 0.2, "recovery": 0.05, "mvc": 30.0}}
    env = RehabArmEnv(task=SHORT_TASK)
    run(env, {"human": person}, action=1.0)
    carried = env.person_state
    assert carried["fatigue"] > 0 and carried["slack"] < 1
    first = run(env, {"human": person, "person_state": carried}, seed=4)
    again = RehabArmEnv(task=SHORT_TASK)
    second = run(again, {"human": person, "person_state": carried}, seed=4)
    np.testing.assert_array_equal(series(first, "slack"), series(second, "slack"))
    for bad, match in (
        ({"slak": 1.0}, "unknown person_state key"),
        ({"slack": 1.5}, r"slack must be <= 1"),
        ({"fatigue": -0.1}, r"fatigue must be >= 0"),
        ({"learned_command": "3"}, "learned_command"),
    ):
        with pytest.raises(ValueError, match=match):
            env.reset(options={"person_state": bad})


def test_batched_arms_with_different_people_equal_their_single_envs():
    people = [
        {"human": EVERY_PERSON_FEATURE, "person_state": {"slack": 0.8, "learned_command": 1.0}},
        {"human": SLACKER},
        {"human": {"spasticity": {"damping": 20.0}, "stiffness": [[300, 80], [80, 150]]}},
        None,
    ]
    actions = np.random.default_rng(1).uniform(-1, 1, (12, 4, 2)).astype(np.float32)
    singles = [RehabArmEnv(task=SHORT_TASK) for _ in people]
    want = [
        [e.reset(seed=20 + i, options=o)[0] for i, (e, o) in enumerate(zip(singles, people, strict=True))]
    ]
    want_infos = []
    for a in actions[:9]:
        out = [e.step(a[i]) for i, e in enumerate(singles)]
        want.append([o[0] for o in out])
        want_infos.append([o[4] for o in out])
    for physics in ("compiled", "loop"):
        venv = BatchedRehabArm(4, physics=physics, task=SHORT_TASK)
        venv.seed(20)
        venv.set_options(people)
        got = [venv.reset()]
        for k, a in enumerate(actions[:9]):
            obs, _, _, infos = venv.step(a)
            got.append(obs)
            for info, single in zip(infos, want_infos[k], strict=True):
                for key in ("slack", "fatigue", "person_work", "robot_work", "voluntary_force"):
                    np.testing.assert_array_equal(info[key], single[key], err_msg=key)
        np.testing.assert_array_equal(np.array(got), np.array(want))
        assert venv.get_attr("person_state") == [e.person_state for e in singles]
        venv.set_options([None, None, {"person_state": {"slak": 0}}, None])
        before = venv.state.person_state.copy()
        with pytest.raises(ValueError, match="unknown person_state key"):
            venv.reset()
        np.testing.assert_array_equal(venv.state.person_state, before)  # no arm was reset
        venv.close()


def test_the_gymnasium_vector_env_takes_and_reports_the_person_state():
    vec = RehabArmVectorEnv(2, physics="loop", task=SHORT_TASK)
    vec.reset(seed=0, options={"person_state": {"slack": 0.5, "learned_command": 2.0}})
    want = {"slack": 0.5, "fatigue": 0.0, "learned_command": 2.0}
    assert vec.get_attr("person_state") == (want, want)
    _, _, _, _, infos = vec.step(np.zeros((2, 2), np.float32))
    np.testing.assert_array_equal(infos["learned_command"], [2.0, 2.0])
    vec.close()


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "data, match",
    [
        ({"stiffness": "300"}, r"stiffness must be a number.*'300'"),
        ({"damping": [10.0, "5"]}, "damping must be a number"),
        ({"effort": "2"}, r"effort \(N\) must be a finite number.*str"),
        ({"intent_gain": True}, "intent_gain must be a finite number"),
        ({"stiffness": [[300, 100], [90, 200]]}, "stiffness matrix must be symmetric"),
        ({"stiffness": [[100, 200], [200, 100]]}, "positive definite.*eigenvalues -100"),
        ({"damping": [[1, 2], [2, 1]]}, "positive semi-definite"),
        ({"stiffness": {"magnitude": 100, "anisotropy": 0.5}}, r"anisotropy.*>= 1"),
        ({"stiffness": {"magnitude": 100, "angle": 3}}, "unknown stiffness ellipse key.*angle"),
        (
            {"stiffness_schedule": {"kind": "sinusoid", "value": 1, "amplitude": 1.5}},
            r"value - \|amplitude\|",
        ),
        ({"damping_schedule": {"kind": "random", "low": -0.1, "high": 1}}, r"damping_schedule\[x\].*low"),
        ({"effort_schedule": {"kind": "step", "end_value": -1}}, r"effort_schedule.*\[0, inf\)"),
        (
            {"effort_vector_schedule": {"kind": "window", "end_value": -2, "t_start": 1, "t_end": 2}},
            "effort_vector",
        ),
        ({"effort_schedule": {"kind": "sinusoid", "frequency": 2, "frequency_hz": 1}}, "not both"),
        ({"effort_schedule": {"kind": "window", "t_start": 2, "t_end": 2}}, "window needs t_end > t_start"),
        ({"slacking": {"gain": 0.1, "tau": 1}}, "unknown slacking key.*tau"),
        ({"slacking": {"time_constant": 0}}, r"time_constant \(s\) must be > 0"),
        ({"fatigue": {"mvc": 0}}, r"mvc \(N\) must be > 0"),
        ({"fatigue": {"rate": -1}}, r"fatigue rate \(1/s\) must be >= 0"),
        ({"fatigue": "tired"}, "fatigue must be a dict"),
        ({"spasticity": {"damping": 10, "velocity": 0.1}}, "unknown spasticity key"),
        ({"tremor": {"amplitude": 1, "frequency": 5}}, "unknown tremor key.*frequency"),
        ({"tremor": {"frequency_hz": float("nan")}}, "tremor frequency_hz"),
        ({"tremor": {"schedule": {"kind": "step", "value": -1}}}, "tremor schedule"),
    ],
)
def test_bad_person_fields_raise_naming_the_field_and_range(data, match):
    with pytest.raises(ValueError, match=match):
        HumanProfile.from_dict(data)


def test_a_signed_intent_offset_schedule_is_allowed():
    prof = HumanProfile.from_dict({"intent_offset": [0.0, 0.02], "intent_offset_schedule": {"value": -1.0}})
    assert prof.intent_offset_schedule[1].value == -1.0


def _snapshot(env):
    st = env.chain_state
    return (
        {name: getattr(st, name).copy() for name in st.__dataclass_fields__},
        env._person.copy(),
        env._plan.copy(),
        env.plant.get_state(),
        env.np_random.bit_generator.state,
        env.profile,
    )


def _assert_same(a, b):
    for x, y in zip(a[0].values(), b[0].values(), strict=True):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(a[1:4], b[1:4], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[4] == b[4] and a[5] == b[5]


def test_a_refused_reset_changes_nothing_and_the_next_reset_is_unaffected():
    bad = {"stiffness": [[300, 100], [0, 200]]}
    env, twin = RehabArmEnv(task=SHORT_TASK), RehabArmEnv(task=SHORT_TASK)
    for e in (env, twin):
        e.reset(seed=1, options={"human": EVERY_PERSON_FEATURE})
        e.step(np.zeros(2, np.float32))
    before = _snapshot(env)
    with pytest.raises(ValueError, match="symmetric"):
        env.reset(seed=5, options={"human": bad})
    with pytest.raises(ValueError, match="person_state"):
        env.reset(seed=5, options={"human": EVERY_PERSON_FEATURE, "person_state": {"slack": 2}})
    _assert_same(_snapshot(env), before)
    a, b = env.reset(), twin.reset()  # no seed: the generator goes on as if no failed reset
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(env.step(np.ones(2, np.float32))[0], twin.step(np.ones(2, np.float32))[0])


# Random profile dicts: a valid person, then (half the time) one field made bad or one
# unknown key added, at any depth. Each either raises ValueError or runs finite.
def _spd(lo, hi):
    """A symmetric positive-definite matrix with eigenvalues in [lo, hi], any orientation."""
    return st.tuples(st.floats(lo, hi), st.floats(lo, hi), st.floats(-180, 180)).map(lambda t: _rotated(*t))


def _rotated(major, minor, degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    r = np.array([[c, -s], [s, c]])
    return (r @ np.diag([major, minor]) @ r.T).tolist()


def _impedance(top, low):
    return st.one_of(
        st.floats(low, top),
        st.lists(st.floats(low, top), min_size=2, max_size=2),
        _spd(max(low, 1.0), top),
        st.fixed_dictionaries(
            {"magnitude": st.floats(max(low, 1.0), top / 2)},
            optional={"anisotropy": st.floats(1, 4), "orientation": st.floats(-180, 180)},
        ),
    )


def _factor():
    """A valid schedule whose factor stays in [0, 2]."""
    t0 = st.floats(0, 0.5)
    return st.one_of(
        st.fixed_dictionaries({"kind": st.just("constant"), "value": st.floats(0, 2)}),
        st.fixed_dictionaries(
            {"kind": st.just("step"), "value": st.floats(0, 2), "end_value": st.floats(0, 2), "t_start": t0}
        ),  # fmt: skip
        st.fixed_dictionaries(
            {
                "kind": st.sampled_from(["ramp", "window"]),
                "value": st.floats(0, 2),
                "end_value": st.floats(0, 2),
                "t_start": t0,
                "t_end": st.floats(0.6, 1.0),
            }
        ),  # fmt: skip
        st.fixed_dictionaries(
            {
                "kind": st.just("sinusoid"),
                "value": st.floats(0.5, 1.5),
                "amplitude": st.floats(-0.5, 0.5),
                "frequency_hz": st.floats(0, 12),
            }
        ),  # fmt: skip
        st.fixed_dictionaries(
            {
                "kind": st.just("random"),
                "low": st.floats(0, 1),
                "high": st.floats(1, 2),
                "period": st.floats(0.05, 1),
            }
        ),  # fmt: skip
    )


_valid_profiles = st.fixed_dictionaries(
    {},
    optional={
        "stiffness": _impedance(1500.0, 0.0),
        "damping": _impedance(60.0, 0.0),
        "mass": st.floats(0.5, 3),
        "intent_gain": st.floats(-0.5, 1.5),
        "intent_lead": st.floats(-0.5, 0.5),
        "intent_offset": st.lists(st.floats(-0.03, 0.03), min_size=2, max_size=2),
        "intent_offset_schedule": _factor(),
        "effort": st.floats(-20, 20),
        "effort_schedule": _factor(),
        "effort_vector": st.lists(st.floats(-10, 10), min_size=2, max_size=2),
        "effort_vector_schedule": _factor(),
        "stiffness_schedule": st.one_of(_factor(), st.lists(_factor(), min_size=2, max_size=2)),
        "damping_schedule": _factor(),
        "tremor": st.fixed_dictionaries(
            {},
            optional={
                "amplitude": st.floats(-3, 3),
                "frequency_hz": st.floats(0, 12),
                "phase": st.floats(-4, 4),
                "schedule": _factor(),
            },
        ),  # fmt: skip
        "spasticity": st.fixed_dictionaries(
            {}, optional={"damping": st.floats(0, 80), "threshold": st.floats(0, 0.3)}
        ),
        "slacking": st.fixed_dictionaries(
            {}, optional={"gain": st.floats(0, 1), "time_constant": st.floats(0.01, 5)}
        ),
        "fatigue": st.fixed_dictionaries(
            {}, optional={"rate": st.floats(0, 1), "recovery": st.floats(0, 1), "mvc": st.floats(1, 100)}
        ),
        "participation": st.floats(0, 1),
    },
)
UNKNOWN = object()  # the corruption "add an unknown key here"
_bad_values = st.sampled_from(
    ["300", None, True, float("nan"), float("inf"), -5.0, [1.0, 2.0, 3.0], {"a": 1},
     [[300.0, 100.0], [90.0, 200.0]], [[100.0, 200.0], [200.0, 100.0]], UNKNOWN]
)  # fmt: skip
_paths = st.sampled_from(
    [("stiffness",), ("damping",), ("mass",), ("intent_gain",), ("intent_offset",), ("effort",),
     ("effort_vector",), ("stiffness", "magnitude"), ("stiffness", "anisotropy"), ("damping", "orientation"),
     ("effort_schedule", "value"), ("effort_schedule", "amplitude"), ("effort_schedule", "low"),
     ("stiffness_schedule", "end_value"), ("intent_offset_schedule", "frequency"), ("tremor", "amplitude"),
     ("tremor", "frequency_hz"), ("tremor", "schedule", "value"), ("spasticity", "damping"),
     ("spasticity", "threshold"), ("slacking", "gain"), ("slacking", "time_constant"), ("fatigue", "rate"),
     ("fatigue", "mvc"), ("participation",), ()]
)  # fmt: skip


def _corrupt(profile, path, bad):
    """``profile`` with the value at ``path`` replaced by ``bad`` (dicts made on the way), or
    an unknown key added at that depth."""
    out = copy.deepcopy(profile)
    node = out
    for key in path[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    if bad is UNKNOWN:
        if path and not isinstance(node.get(path[-1]), dict):
            node[path[-1]] = {}
        (node[path[-1]] if path else node)["bogus_key"] = 1.0
    elif path:
        node[path[-1]] = bad
    return out


_profiles = st.one_of(
    _valid_profiles,
    st.builds(_corrupt, _valid_profiles, _paths, _bad_values),
)


@pytest.fixture(scope="module")
def short_env():
    env = RehabArmEnv(task=SHORT_TASK)
    env.reset(seed=0)
    return env


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=_profiles)
def test_random_profiles_raise_value_error_or_run_finite(short_env, data):
    env = short_env
    try:
        HumanProfile.from_dict(data)
    except ValueError as error:
        event(f"refused: {str(error).split(' ')[0]}")
        before = _snapshot(env)
        with pytest.raises(ValueError):
            env.reset(seed=1, options={"human": data})
        _assert_same(_snapshot(env), before)
        return
    event("valid: runs")
    obs, _ = env.reset(seed=1, options={"human": data})
    assert np.all(np.isfinite(obs))
    for _ in range(env.n_steps):
        obs, reward, terminated, _, info = env.step(np.zeros(2, np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if terminated:  # only the safety monitor may end it early, and it says why
            event(f"stopped: {info['safety']['limit']}")
            break
    assert 0.0 <= info["slack"] <= 1.0 and 0.0 <= info["fatigue"] <= 1.0


# ---------------------------------------------------------------- compiled pieces
def test_compiled_person_pieces_equal_the_numpy_person():
    """hotpath.person_command / person_observe against PersonDynamics.command / observe on
    random inputs, every feature on, to the last bit."""
    rng = np.random.default_rng(7)
    prof = HumanProfile.from_dict({**EVERY_PERSON_FEATURE, "slacking": {"gain": 0.5, "time_constant": 0.3},
                                   "fatigue": {"rate": 2.0, "recovery": 0.5, "mvc": 10.0}})  # fmt: skip
    direction = np.array([0.6, -0.8])
    ref = PersonDynamics(prof, direction, 0.01, {"slack": 0.7, "fatigue": 0.1, "learned_command": -0.4})
    pp, ps = person_rows(ref)
    for k in range(500):
        desired, shift = rng.normal(0, 4, 2), rng.normal(0, 10, 2)
        force, velocity, error = rng.normal(0, 5, 2), rng.normal(0, 0.1, 2), rng.normal(0, 0.01, 2)
        f_ref = ref.command(desired, shift)
        f = hotpath.person_command(pp, ps, desired[0], desired[1], shift[0], shift[1], *direction)
        np.testing.assert_array_equal(f, f_ref)
        advance = k % 7 != 0
        ref.observe(force, velocity, error, advance)
        hotpath.person_observe(pp, ps, *force, *velocity, *error, *direction, advance)
        _, expected = person_rows(ref)
        np.testing.assert_allclose(ps, expected, rtol=1e-14, atol=1e-15, err_msg=f"sample {k}")
    assert 0 < ref.slack < 1 and 0 < ref.fatigue < 1 and ref.extra_damping > 0  # all exercised


# ---------------------------------------------------------------- nothing old moved
def test_defaults_keep_the_numbers_from_before_issue_12():
    """Episodes recorded before the person gained matrices and dynamics (the same numbers bit
    for bit on the machine that recorded them; 1e-9 leaves room for another CPU's rounding)."""
    scheduled = HumanProfile(
        stiffness=(180.0, 90.0), damping=(9.0, 5.0), mass=(1.5, 1.2), intent_gain=0.7, intent_lead=0.2,
        intent_offset=(0.01, -0.02), effort=1.5,
        stiffness_schedule=Schedule("ramp", value=1.0, end_value=0.5, t_start=2.0, t_end=8.0),
        damping_schedule=(Schedule("sinusoid", value=1.0, amplitude=0.3, frequency=2.0),
                          Schedule("random", low=0.5, high=1.5, period=0.7)),
        effort_schedule=Schedule("step", value=1.0, end_value=0.0, t_start=5.005),
    )  # fmt: skip
    for person, total, theta in (
        (None, 19.80322745865815, None),
        (scheduled.to_dict(), -105.0616671968477, [[-224.5511777809846, 0.18824779464474228],
                                                   [-204.503215076958, 2.211336497705085]]),
    ):  # fmt: skip
        env = RehabArmEnv()
        env.reset(seed=3, options=None if person is None else {"human": person})
        rng = np.random.default_rng(103)
        rewards = [env.step(rng.uniform(-1, 1, 2).astype(np.float32))[1] for _ in range(env.n_steps)]
        assert sum(rewards) == pytest.approx(total, rel=1e-9)
        if theta is not None:
            np.testing.assert_allclose(env.theta, theta, rtol=1e-9)
