"""The MuJoCo plant: physical laws checked against the model's own constants."""

import mujoco
import numpy as np
import pytest

from controllers.kinematics import jacobian
from controllers.trajectory import TASKS
from rehab_env.human import profile_from_participation
from rehab_env.plant import RehabPlant, SensorNoise
from rehab_env.simulation import simulate_position_control


@pytest.fixture
def plant():
    return RehabPlant()


def test_constants_are_read_back_from_the_mjcf(plant):
    m = plant.model
    assert plant.link_lengths == (0.4, 0.4)
    np.testing.assert_allclose(plant.spring_stiffness, 170.0)
    np.testing.assert_allclose(plant.torque_limit, 19.0)
    np.testing.assert_allclose(plant.speed_limit, 28.5 * 2 * np.pi / 60, rtol=1e-4)
    np.testing.assert_allclose(m.body_mass[[m.body("link1").id, m.body("link2").id]], [1.0, 0.7])
    np.testing.assert_allclose(m.body_inertia[[m.body("link1").id, m.body("link2").id], 2], [0.25, 0.1])
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -9.81])  # normal to the plane of motion
    np.testing.assert_allclose(plant.armature, 766.222**2 * 1.0e-5, rtol=1e-4)


def _hold_with_force(plant, force, seconds=4.0):
    """Arm held by its servos at (0.45, 0.15), the person pushing with a constant force."""
    plant.reset([0.45, 0.15])
    plant.set_human(stiffness=[0, 0], damping=[30, 30], intent=plant.handle_position(), effort=force)
    plant.command_motors(plant.motor_setpoints(), 1.0)
    torques = []
    for _ in range(int(seconds / plant.timestep)):
        plant.step()
        torques.append(plant.motor_torque())
    return np.array(torques)


def test_static_load_deflects_the_springs_by_tau_over_k(plant):
    force = np.array([3.0, -2.0])
    _hold_with_force(plant, force)
    tau_load = jacobian(plant.link_angles(), *plant.link_lengths).T @ force  # statics: J^T F
    # spring torque balances the load: K_s (theta - q) + J^T F = 0  =>  delta = J^T F / K_s
    np.testing.assert_allclose(plant.spring_deflection(), tau_load / 170.0, rtol=0.01)
    np.testing.assert_allclose(plant.joint_torque(), -tau_load, rtol=0.01)
    np.testing.assert_allclose(plant.interaction_force(), force, rtol=0.01)


def test_motor_torque_never_exceeds_19_nm_even_when_overloaded(plant):
    torques = _hold_with_force(plant, np.array([50.0, 50.0]), seconds=1.0)
    assert np.max(np.abs(torques)) <= 19.0 + 1e-9
    assert np.max(np.abs(torques)) == pytest.approx(19.0)  # it did saturate


def test_spring_torque_exceeds_19_nm_only_transiently(plant):
    """The clamp is on the motor; the rotor's momentum can push the spring past it briefly,
    but in steady state the spring carries what the motor delivers (README, plant table)."""
    plant.reset([0.45, 0.15])
    plant.set_human(stiffness=[0, 0], damping=[30, 30], intent=plant.handle_position(), effort=[50.0, 50.0])
    plant.command_motors(plant.motor_setpoints(), 1.0)
    spring = []
    for _ in range(3000):
        plant.step()
        spring.append(np.abs(plant.joint_torque()))
    spring = np.array(spring)
    assert spring[-500:].mean(axis=0).max() <= 19.0 + 0.05


def test_set_point_speed_honours_28_5_rpm(plant):
    plant.reset(TASKS["reach_ac"].start)
    plant.set_human([0, 0], [0, 0], plant.handle_position())
    rate = plant.command_motors(plant.motor_setpoints() + [1.0, -1.0], 0.01)  # asks 100 rad/s
    np.testing.assert_allclose(np.abs(rate), 28.5 * 2 * np.pi / 60, rtol=1e-4)
    speeds = []
    for _ in range(300):
        plant.step()
        speeds.append(np.abs(plant.data.qvel[plant._qpos_motor]))
    assert np.max(speeds) <= 28.5 * 2 * np.pi / 60 * 1.02


def _free_arm(plant):
    """No actuation, no damping, no hand: the conservative two-link SEA chain."""
    m = plant.model
    m.dof_damping[:] = 0.0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION | mujoco.mjtDisableBit.mjDSBL_EQUALITY
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY


def _analytic_mass_matrix(m, q2):
    """Mass matrix in (theta1, delta1, theta2, delta2) from the model's inertias."""
    (m1, i1), (m2, i2) = [
        (m.body_mass[m.body(b).id], m.body_inertia[m.body(b).id, 2]) for b in ("link1", "link2")
    ]
    mh = m.body_mass[m.body("handle").id]
    l1 = m.body_pos[m.body("motor2").id, 0]
    lc1, lc2 = m.body_ipos[m.body("link1").id, 0], m.body_ipos[m.body("link2").id, 0]
    l2 = m.body_pos[m.body("handle").id, 0]
    # link 2 with the handle as a point mass at l2: mass, first and second moments about joint 2
    m2t, s2, j2 = m2 + mh, m2 * lc2 + mh * l2, i2 + m2 * lc2**2 + mh * l2**2
    c = np.cos(q2)
    mq = np.array(
        [
            [i1 + m1 * lc1**2 + m2t * l1**2 + j2 + 2 * l1 * s2 * c, j2 + l1 * s2 * c],
            [j2 + l1 * s2 * c, j2],
        ]
    )
    s = np.array([[1, 1, 0, 0], [0, 0, 1, 1]], dtype=float)  # q = S (theta1, delta1, theta2, delta2)
    arm = m.dof_armature[[m.joint("motor_1").dofadr[0], m.joint("motor_2").dofadr[0]]]
    return s.T @ mq @ s + np.diag([arm[0], 0, arm[1], 0])


def test_small_oscillation_frequency_matches_the_model(plant):
    _free_arm(plant)
    plant.reset([0.5, 0.1])
    m, d = plant.model, plant.data
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    q2 = plant.link_angles()[1]
    mass = _analytic_mass_matrix(m, q2)
    stiff = np.diag([0, 170.0, 0, 170.0])
    w2, modes = np.linalg.eig(np.linalg.solve(mass, stiff))
    k = int(np.argmax(w2.real))  # the stiffer of the two elastic modes
    omega = np.sqrt(w2.real[k])
    amp = 1e-4 / np.abs(modes[[1, 3], k]).max()
    dofs = np.array([m.joint(j).qposadr[0] for j in ("motor_1", "defl_1", "motor_2", "defl_2")])
    d.qpos[dofs] += amp * modes[:, k].real
    mujoco.mj_forward(m, d)
    n = int(6 * 2 * np.pi / omega / plant.timestep)
    sig = np.empty(n)
    for i in range(n):
        plant.step()
        sig[i] = d.qpos[dofs[3]]
    crossings = np.nonzero(np.diff(np.sign(sig)) != 0)[0]
    period = 2 * np.mean(np.diff(crossings)) * plant.timestep
    assert 2 * np.pi / period == pytest.approx(omega, rel=0.01)
    # sanity: the stiff mode is the link-side mode near sqrt(K_s / I_link)
    assert 10 < omega < 60


def _free_energy(plant, steps):
    """Initial energy and its trace over ``steps`` of the deflected, undamped, unactuated arm."""
    _free_arm(plant)
    plant.reset([0.5, 0.1])
    plant.data.qpos[plant._qpos_defl] = [0.01, -0.02]
    mujoco.mj_forward(plant.model, plant.data)
    e0 = plant.data.energy.sum()
    energy = []
    for _ in range(steps):
        plant.step()
        energy.append(plant.data.energy.sum())
    return e0, np.array(energy)


def test_energy_is_conserved_without_damping_or_actuation(plant):
    plant.model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    e0, energy = _free_energy(plant, 10_000)  # 10 s
    assert e0 > 0
    assert np.max(np.abs(energy - e0)) / e0 < 1e-3


def test_default_integrator_energy_error_is_bounded(plant):
    """implicitfast (the default, 1 ms) is first order: on the undamped chain its energy
    error oscillates with an amplitude ~ omega*dt (about 2 %), with no secular growth."""
    e0, energy = _free_energy(plant, 20_000)  # 20 s
    rel = energy / e0 - 1.0
    assert np.max(np.abs(rel)) < 0.03
    assert abs(rel[-5000:].mean() - rel[:5000].mean()) < 0.01


def test_held_arm_measures_k_h_times_intent_error(plant):
    plant.reset([0.45, 0.1])
    k, offset = np.array([250.0, 120.0]), np.array([0.02, -0.01])
    intent = plant.handle_position() + offset
    plant.set_human(stiffness=k, damping=[10, 10], intent=intent)
    plant.command_motors(plant.motor_setpoints(), 1.0)
    plant.step(3000)
    noise = SensorNoise(force_std=0.1)
    rng = np.random.default_rng(1)
    expected = k * (intent - plant.handle_position())
    samples = np.array([plant.measure(rng, noise).interaction_force for _ in range(400)])
    assert np.all(np.abs(expected) > 0.5)
    np.testing.assert_allclose(samples.mean(axis=0), expected, atol=4 * 0.1 / np.sqrt(400))
    np.testing.assert_allclose(samples.std(axis=0), 0.1, rtol=0.15)


def test_free_hand_is_the_damped_oscillator_of_eq5(plant):
    """Grip off: the hand alone obeys M x'' = K (x_h - x) - B x' + f, with the analytic
    damped frequency and decay (the person's actuators act as one spring-damper)."""
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EQUALITY
    plant.model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4  # 4th order: tight comparison
    plant.reset([0.45, 0.1])
    mass, k, b, effort = 1.5, 150.0, 3.0, 1.2
    rest = plant.hand_position() + [0.01, 0.0]
    plant.set_human(stiffness=[k, k], damping=[b, b], intent=rest, effort=[effort, 0.0])
    x0 = plant.hand_position()
    xs = []
    for _ in range(4000):
        plant.step()
        xs.append(plant.hand_position()[0])
    xs = np.array(xs)
    equilibrium = rest[0] + effort / k  # K (x_h - x) + f = 0
    wd = np.sqrt(k / mass - (b / (2 * mass)) ** 2)
    t = plant.timestep * np.arange(1, len(xs) + 1)
    a0 = x0[0] - equilibrium
    expected = equilibrium + a0 * np.exp(-b / (2 * mass) * t) * (
        np.cos(wd * t) + b / (2 * mass * wd) * np.sin(wd * t)
    )
    np.testing.assert_allclose(xs, expected, atol=1e-6 * abs(a0))
    plant.step(20000)
    np.testing.assert_allclose(plant.human_force(), [0.0, 0.0], atol=1e-6)  # at rest: no net force


def test_a_very_stiff_damper_stays_stable_under_the_default_integrator(plant):
    """implicitfast integrates the person's damping actuator implicitly: B_h dt / M_h = 7
    (explicit Euler would diverge above 2) decays without overshoot."""
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EQUALITY
    plant.model.opt.timestep = 0.005
    plant.reset([0.45, 0.1])
    plant.data.qvel[plant._dof_hand] = [0.5, -0.5]
    plant.set_human(stiffness=[0, 0], damping=[2000.0, 2000.0], intent=[0, 0])
    speeds = []
    for _ in range(50):
        plant.step()
        speeds.append(np.abs(plant.data.qvel[plant._dof_hand]))
    speeds = np.array(speeds)
    assert np.all(np.diff(speeds, axis=0) <= 0) and speeds[-1].max() < 1e-3


def test_per_axis_hand_mass_sets_the_inertia_along_each_axis(plant):
    """Free hand (grip and arm out of the way): a = F / M_h per axis."""
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EQUALITY
    plant.reset([0.45, 0.1])
    plant.set_hand_mass([2.0, 0.8])
    np.testing.assert_allclose(plant.hand_mass(), [2.0, 0.8])
    plant.set_human(stiffness=[0, 0], damping=[0, 0], intent=[0, 0], effort=[3.0, 3.0])
    v0 = plant.data.qvel[plant._dof_hand].copy()
    plant.step(100)
    accel = (plant.data.qvel[plant._dof_hand] - v0) / (100 * plant.timestep)
    np.testing.assert_allclose(accel, [3.0 / 2.0, 3.0 / 0.8], rtol=1e-6)


def test_hand_mass_change_is_applied_with_set_const_and_keeps_the_state(plant):
    plant.reset([0.45, 0.1])
    before = plant.handle_position()
    plant.set_hand_mass(2.5)
    assert plant.model.body_mass[plant._hand_body] == 2.5
    assert plant.model.body_subtreemass[plant._hand_body] == pytest.approx(2.5)
    np.testing.assert_allclose(plant.handle_position(), before, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(stiffness=[-1.0, 5.0], damping=[1, 1], intent=[0.4, 0]), "must be >= 0"),
        (dict(stiffness=[np.nan, 5.0], damping=[1, 1], intent=[0.4, 0]), "finite"),
        (dict(stiffness=[1.0, 5.0, 3.0], damping=[1, 1], intent=[0.4, 0]), "pair"),
    ],
)
def test_plant_rejects_bad_human_parameters(plant, kwargs, match):
    before = plant.data.ctrl.copy()
    with pytest.raises(ValueError, match=match):
        plant.set_human(**kwargs)
    np.testing.assert_array_equal(plant.data.ctrl, before)  # nothing half-applied


def test_plant_rejects_bad_commands(plant):
    with pytest.raises(ValueError, match="motor target"):
        plant.command_motors([np.inf, 0.0], 0.01)
    with pytest.raises(ValueError, match="hand mass"):
        plant.set_hand_mass(-2.0)
    with pytest.raises(ValueError, match="timestep"):
        RehabPlant(timestep=0.05)
    with pytest.raises(ValueError, match="not reachable"):
        plant.reset([1.0, 0.0])


def test_position_control_tracks_the_plan_and_is_seed_deterministic():
    task, person = TASKS["reach_ac"], profile_from_participation(0.0)
    a = simulate_position_control(task, person, seed=3)
    b = simulate_position_control(task, person, seed=3)
    c = simulate_position_control(task, person, seed=4)
    assert a.equals(b)
    assert not a.equals(c)
    err = np.hypot(a.x - a.x_desired, a.y - a.y_desired)
    assert err.max() < 0.005  # 5 mm while a passive limb resists with up to ~9 N
    assert a.force_x.abs().max() > 5.0
