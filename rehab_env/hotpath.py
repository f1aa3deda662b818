"""The environment's hot path: the paper's control chain compiled with numba, for N arms.

Each agent step of :class:`~rehab_env.env.RehabArmEnv` (and of
:class:`~rehab_env.vector.BatchedArms`, over numba's threads) is one compiled call,
:func:`run_actions`, that runs every control step of the action period, MuJoCo included,
and then writes the observation and the info fields (:data:`INFO_FIELDS`) into buffers.
Each control step is::

    command   passivity filter -> admittance filter -> workspace clamp -> inverse
              kinematics -> deflection compensation -> motor set-point rates, and the
              person's actuator controls for the coming control period (the scheduled
              table row, the voluntary force under slack and fatigue, the spastic damping)
    physics   n_sub calls of MuJoCo's mj_step from its C library (rehab_env.mjc)
    sense     noisy encoders and F/T sensor -> the safety monitor -> state-variable
              filters -> LS / RLS / FFRLS / IV update of the estimate per axis; the
              reward terms (eq. 8's, the assist-as-needed cost's) from the true signals;
              the person's reaction (work and effort
              integrals, fatigue, slack, reflex); the probe's gate

The two halves are also kernels of their own (:func:`command`, :func:`sense`), which the
env's ``physics="python"`` and the batch's ``loop`` physics call around ``mujoco.mj_step``,
with the same numbers bit for bit.
``docs/howto/compiled-step.md`` says how the call is composed and how to add a term.

The equations are those of ``controllers/`` (plain numpy), which stays the reference:
each function here is tested against its numpy counterpart and a whole episode against
the numpy chain (``tests/test_hotpath.py``). Parameters are read from the reference
objects built in :meth:`CompiledChain.from_config` from a
:class:`~rehab_env.chain.ChainConfig`; each parameter is declared once in :data:`PARAMS`.

All state has a leading arm axis (:class:`ChainState`): one arm and a batch run the same
compiled code, the single environment being a batch of one. The kernels take the state as
one record argument ``S`` (:class:`StateRecord`, the same arrays as a named tuple). The plan (with the task's
direction of motion d(t), :data:`PLAN_COLUMNS`) and the person's time schedules are tables
on the control grid ``t_m = m dt`` (evaluated once per episode, vectorised), so a control
step only indexes them; what the person does in reaction (slack, fatigue, reflex, the
participation integrals) is a per-arm state (``person_state``, columns
:class:`PersonVar`) with per-arm parameters (``person_params``, :class:`PersonParam`: each
arm has its own person), updated by the kernels, twins of
:class:`~rehab_env.human.PersonDynamics`. Units SI throughout.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, fields
from enum import IntEnum
from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from controllers.admittance import AdmittanceFilter
from controllers.identification import HandImpedanceIdentifier
from controllers.joint_control import DeflectionCompensator
from controllers.kinematics import reachable_annulus
from controllers.passivity import StiffnessRateLimiter
from controllers.probe import gate_gains
from controllers.reward import assist_as_needed_terms
from controllers.safety import first_violation
from controllers.stiffness import stiffness_from_action
from rehab_env.human import ACCUMULATORS, HumanProfile, PersonDynamics, work_fraction
from rehab_env.mjc import PTR_ACT, PTR_CTRL, PTR_DATA, PTR_MODEL, PTR_SENSOR, doubles, step_physics

if TYPE_CHECKING:
    from rehab_env.chain import ChainConfig

Array = NDArray[np.float64]
jit = numba.njit(cache=True, nogil=True)
if "NUMBA_THREADING_LAYER" not in os.environ:
    # The batched arms' prange (run_actions_parallel) on numba's own thread pool: fork-safe
    # (the sweeps fork workers), unlike GNU OpenMP's; not safe for two launches at once from
    # two Python threads, which parallel_launch serialises. Set NUMBA_THREADING_LAYER to choose.
    numba.config.THREADING_LAYER = "workqueue"  # type: ignore[attr-defined]
_LAUNCH = threading.Lock()
#: numba's thread pool size (NUMBA_NUM_THREADS; the cores by default): the most a launch uses.
NUMBA_THREADS = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


@contextlib.contextmanager
def parallel_launch(threads: int) -> Iterator[None]:
    """Around a call of a parallel kernel: ``threads`` of numba's threads, one launch at a time
    in this process (numba's workqueue layer aborts on concurrent launches)."""
    with _LAUNCH:
        numba.set_num_threads(max(1, min(int(threads), NUMBA_THREADS)))
        yield
#: controllers.safety.first_violation, compiled (the numpy reference calls it as written)
check_safety = jit(first_violation)
#: controllers.probe.gate_gains, compiled (the numpy reference calls it as written)
probe_gains = jit(gate_gains)
#: controllers.stiffness.stiffness_from_action, compiled
stiffness_of_action = jit(stiffness_from_action)
#: rehab_env.human.work_fraction, compiled
work_share = jit(work_fraction)
#: controllers.reward.assist_as_needed_terms, compiled (the numpy reference calls it as written)
assist_cost = jit(assist_as_needed_terms)

# ---------------------------------------------------------------- parameters
EST_LS, EST_RLS, EST_ROBUST = 0, 1, 2  # the estimator kinds of the kernel


class ParamSources(NamedTuple):
    """What a parameter's value is read from: the config, the plant and the ``controllers/``
    objects built from them (their formulas give the derived values)."""

    config: ChainConfig
    plant: Any
    admittance: AdmittanceFilter
    compensator: DeflectionCompensator
    limiter: StiffnessRateLimiter
    identifier: HandImpedanceIdentifier
    estimator: dict[str, Any]  # HandImpedanceIdentifier.estimator_settings()
    annulus: tuple[float, float]  # reachable radii (m)
    highpass: tuple[float, float, float, float, float]  # (b0, b1, b2, a1, a2), zeros without


#: The compiled chain's scalar parameters, each declared once: (name, meaning and unit, its
#: value from :class:`ParamSources`). :meth:`CompiledChain.from_config` evaluates the sources
#: into a record of :data:`PARAM_DTYPE`; the kernels read its flat view by name (``P[Param.dt]``).
#: The names a user sets after construction (:data:`SETTABLE`) are fields of
#: :class:`~rehab_env.chain.ChainConfig` of the same name.
PARAMS: tuple[tuple[str, str, Callable[[ParamSources], float]], ...] = (
    ("dt", "control period (s)", lambda s: s.config.control_dt),
    ("n_ctrl", "control steps per action (reward average)", lambda s: s.config.n_ctrl),
    ("mass_x", "admittance M_r along x (kg)", lambda s: s.admittance.mass[0]),
    ("mass_y", "admittance M_r along y (kg)", lambda s: s.admittance.mass[1]),
    ("damping_x", "admittance B_r along x (N s/m)", lambda s: s.admittance.damping[0]),
    ("damping_y", "admittance B_r along y (N s/m)", lambda s: s.admittance.damping[1]),
    ("r_min", "workspace clamp, inner radius (m)", lambda s: s.annulus[0] + s.config.workspace_margin),
    ("r_max", "workspace clamp, outer radius (m)", lambda s: s.annulus[1] - s.config.workspace_margin),
    ("l1", "link 1 length (m)", lambda s: s.plant.link_lengths[0]),
    ("l2", "link 2 length (m)", lambda s: s.plant.link_lengths[1]),
    ("elbow", "IK branch, +1 or -1", lambda s: s.config.elbow),
    ("ks_1", "joint 1 spring stiffness K_s (N m/rad)", lambda s: s.compensator.spring_stiffness[0]),
    ("ks_2", "joint 2 spring stiffness K_s (N m/rad)", lambda s: s.compensator.spring_stiffness[1]),
    ("comp_alpha", "deflection-compensation low-pass gain per step", lambda s: s.compensator.alpha),
    ("speed_1", "motor 1 set-point speed limit (rad/s)", lambda s: s.plant.speed_limit[0]),
    ("speed_2", "motor 2 set-point speed limit (rad/s)", lambda s: s.plant.speed_limit[1]),
    ("passivity_filter", "1: the passivity filter acts on K_r; 0: it keeps the account only",
     lambda s: s.config.passivity_filter),
    ("tank_damping", "B_r that fills the energy tank (N s/m)", lambda s: s.limiter.damping),
    ("growth", "stiffness rate bound exp(2 alpha dt) per step", lambda s: s.limiter.growth),
    ("tank_max", "tank capacity (J)", lambda s: s.limiter.tank_max),
    ("power_reward_weight", "a1 of eq. 8 (1/W)", lambda s: s.config.power_reward_weight),
    ("error_cost_weight", "a2 of eq. 8 (1/m)", lambda s: s.config.error_cost_weight),
    ("aan_tolerance", "assist-as-needed: error band e_tol (m)", lambda s: s.config.reward.assist.tolerance),
    ("aan_force_scale", "assist-as-needed: force scale F_ref (N)",
     lambda s: s.config.reward.assist.force_scale),
    ("aan_error_weight", "assist-as-needed: weight w_e of the error beyond the band",
     lambda s: s.config.reward.assist.error_weight),
    ("aan_force_weight", "assist-as-needed: weight w_f of the robot's force",
     lambda s: s.config.reward.assist.force_weight),
    ("encoder_std", "encoder noise (rad)", lambda s: s.config.encoder_std),
    ("force_std", "force sensor noise (N)", lambda s: s.config.force_std),
    ("estimator", "0 LS, 1 RLS / FFRLS / IV (eq. 7), 2 robust",
     lambda s: {"ls": EST_LS, "rls": EST_RLS, "robust": EST_ROBUST}[s.estimator["kind"]]),
    ("lam", "forgetting factor", lambda s: s.estimator["lam"]),
    ("excitation", "robust: gate on |phi|^2 (|z|^2 for IV)", lambda s: s.estimator["excitation_threshold"]),
    ("trace_max", "robust: bound on trace(P)", lambda s: s.estimator["trace_max"]),
    ("n_theta", "parameters per axis: [K, B(, M)(, F0)(, K_ab, B_ab)]", lambda s: s.identifier.n_params),
    ("with_mass", "1: the regressor has the -x'' column", lambda s: s.identifier.with_mass),
    ("offset", "1: the regressor has the constant column", lambda s: s.identifier.offset),
    ("coupled", "1: the regressor ends with the other axis's [e_b, -x'_b] (the full 2x2 K, B)",
     lambda s: s.identifier.coupled),
    ("joint", "1: one estimator for both axes, the off-diagonal shared (ChainState.joint_theta)",
     lambda s: s.identifier.joint),
    ("n_estimated", "the estimator's parameters: n_theta, or both axes' when joint",
     lambda s: s.identifier.n_estimated),
    ("instrumental", "1: recursive IV with the probe's regressor as instrument",
     lambda s: s.identifier.instrumental),
    ("highpass", "1: every regression signal high-passed", lambda s: s.identifier.highpass is not None),
    ("hp_b0", "high-pass numerator (controllers.estimation.highpass_coefficients)", lambda s: s.highpass[0]),
    ("hp_b1", "high-pass numerator", lambda s: s.highpass[1]),
    ("hp_b2", "high-pass numerator", lambda s: s.highpass[2]),
    ("hp_a1", "high-pass denominator", lambda s: s.highpass[3]),
    ("hp_a2", "high-pass denominator", lambda s: s.highpass[4]),
    ("probe_gate", "1: the probe is gated (controllers.probe: plan radius, speed, force, freeze)",
     lambda s: s.config.probe.enabled and s.config.probe.gated),
    ("probe_r_ref", "gated probe: full amplitude from this plan radius (m)", lambda s: s.config.probe.r_ref),
    ("probe_v_lo", "gated probe: fades out from this speed (m/s)", lambda s: s.config.probe.fades()[0]),
    ("probe_v_hi", "gated probe: gone at this handle speed (m/s)", lambda s: s.config.probe.fades()[1]),
    ("probe_f_lo", "gated probe: fades out from this force (N)", lambda s: s.config.probe.fades()[2]),
    ("probe_f_hi", "gated probe: gone at this force (N)", lambda s: s.config.probe.fades()[3]),
    ("probe_freeze", "gated probe: control steps the estimator stays frozen after a fade",
     lambda s: round(s.config.probe.freeze / s.config.control_dt)),
    ("safety_on", "1: the safety monitor checks every control step", lambda s: s.config.safety.enabled),
    ("safety_force", "monitor: highest |F_h| (N)", lambda s: s.config.safety.max_force),
    ("safety_speed", "monitor: highest handle speed (m/s)", lambda s: s.config.safety.max_speed),
    ("safety_r_min", "monitor: lowest distance from the shoulder (m)",
     lambda s: s.annulus[0] + s.config.safety.workspace_margin),
    ("safety_r_max", "monitor: highest distance from the shoulder (m)",
     lambda s: s.annulus[1] - s.config.safety.workspace_margin),
    ("safety_q1_min", "monitor: link 1 angle, lowest (rad)", lambda s: s.config.safety.joint_bounds()[0]),
    ("safety_q1_max", "monitor: link 1 angle, highest (rad)", lambda s: s.config.safety.joint_bounds()[1]),
    ("safety_q2_min", "monitor: link 2 angle, lowest (rad)", lambda s: s.config.safety.joint_bounds()[2]),
    ("safety_q2_max", "monitor: link 2 angle, highest (rad)", lambda s: s.config.safety.joint_bounds()[3]),
    ("safety_energy", "monitor: lowest tank energy with the passivity filter on (J)",
     lambda s: s.config.safety.min_energy),
)  # fmt: skip
PARAM_DTYPE = np.dtype([(name, np.float64) for name, _, _ in PARAMS])
PARAM_NAMES = tuple(name for name, _, _ in PARAMS)
#: Parameters a user may change after construction (CompiledChain.set), ChainConfig's names.
SETTABLE = ("passivity_filter", "power_reward_weight", "error_cost_weight", "encoder_std", "force_std")
#: Most parameters one compiled estimator holds: per axis [K, B, M, F0, K_ab, B_ab] (6), or a
#: joint estimator's [own x columns, own y columns, K_xy, B_xy] (up to 2 * 4 + 2).
N_THETA_MAX = 10


class Vec(IntEnum):
    """Rows of ``CompiledChain.vectors`` (Vec, N_THETA_MAX): one value per estimated parameter."""

    P0 = 0  # initial covariance diagonal P(0)
    THETA0 = 1  # initial estimate (the prior's mean)
    LOWER = 2  # robust: projection bounds
    UPPER = 3


# ---------------------------------------------------------------- layout of the model
#: Where the kernels read and write MjData, each declared once: (name, (kind, MJCF name)) with
#: kind ``sensor`` (its sensordata address), ``ctrl`` (the actuator's control index) or
#: ``act`` (the actuator's activation index). :func:`plant_layout` resolves them by name.
LAYOUT: tuple[tuple[str, tuple[str, str]], ...] = (
    ("s_motor_1", ("sensor", "motor_1_pos")),
    ("s_motor_2", ("sensor", "motor_2_pos")),
    ("s_defl_1", ("sensor", "defl_1_pos")),
    ("s_defl_2", ("sensor", "defl_2_pos")),
    ("s_ft", ("sensor", "ft_force")),  # 3: F/T force, site frame
    ("s_pos", ("sensor", "handle_pos")),  # 3: handle position
    ("s_vel", ("sensor", "handle_vel")),  # 3: handle velocity
    ("s_xaxis", ("sensor", "handle_xaxis")),  # 3 each: handle frame axes in the world
    ("s_yaxis", ("sensor", "handle_yaxis")),
    ("s_zaxis", ("sensor", "handle_zaxis")),
    ("c_servo_1", ("ctrl", "servo_1")),
    ("c_servo_2", ("ctrl", "servo_2")),
    ("c_hand_k_x", ("ctrl", "hand_stiffness_x")),
    ("c_hand_k_y", ("ctrl", "hand_stiffness_y")),
    ("c_hand_b_x", ("ctrl", "hand_damping_x")),
    ("c_hand_b_y", ("ctrl", "hand_damping_y")),
    ("c_hand_f_x", ("ctrl", "hand_force_x")),
    ("c_hand_f_y", ("ctrl", "hand_force_y")),
    ("c_hand_k_xy", ("ctrl", "hand_stiffness_xy")),  # on the tendon hand_xy (x + y)
    ("c_hand_b_xy", ("ctrl", "hand_damping_xy")),
    ("a_servo_1", ("act", "servo_1")),  # the servo set-points
    ("a_servo_2", ("act", "servo_2")),
)
LAYOUT_DTYPE = np.dtype([(name, np.int64) for name, _ in LAYOUT])
#: Indices of the parameter and layout records in the flat views the kernels take (``P`` is
#: ``params.view(np.float64)``, ``L`` is ``layout.view(np.int64)``): ``P[Param.dt]``. Generated
#: from the declarations above; a flat array costs numba less per call than a record.
Param = IntEnum("Param", [(name, i) for i, name in enumerate(PARAM_NAMES)])  # type: ignore[misc]
Lay = IntEnum("Lay", [(name, i) for i, (name, _) in enumerate(LAYOUT)])  # type: ignore[misc]

#: Columns of the plan table (M, len(PLAN_COLUMNS)) on the control grid
#: (:func:`rehab_env.env.plan_table`): the plan X_d (m) and its velocity (m/s), and the
#: task's unit direction of motion d(t_m) (``Task.direction``), the direction the person's
#: effort, the robot's assistance and the error are taken along (constant for a one-segment
#: task, the tangent for a circle).
PLAN_COLUMNS = ("x_d", "y_d", "vx_d", "vy_d", "dir_x", "dir_y")
#: Columns of the person table (N, M, len(PERSON_COLUMNS)), the time-scheduled person on the
#: control grid (:func:`rehab_env.env.person_table`): the actuator controls of K = [[a, b],
#: [b, d]] (k_x = a - b, k_y = d - b, k_xy = b; B likewise), the involuntary force
#: g = K x_h + f_tremor (N), the voluntary force the person means, f_des (N), and the
#: equilibrium-point shift K (x_h - x_h(0)) (N) of the active work.
PERSON_COLUMNS = ("k_x", "k_y", "k_xy", "b_x", "b_y", "b_xy", "g_x", "g_y", "vol_x", "vol_y",
                  "shift_x", "shift_y")  # fmt: skip


def _indices(name: str, names: Any) -> Any:
    """An IntEnum of ``names`` in order (typed Any for mypy, which cannot see generated
    members; numba reads the members as integer constants, as it reads Param's)."""
    return IntEnum(name, [(n, i) for i, n in enumerate(names)])


Col = _indices("Col", PERSON_COLUMNS)
PlanCol = _indices("PlanCol", PLAN_COLUMNS)

#: Each arm's person parameters, declared once: (name, meaning and unit, its value from the
#: arm's :class:`~rehab_env.human.PersonDynamics`). Rows of ``ChainState.person_params``.
PERSON_PARAMS: tuple[tuple[str, str, Callable[[PersonDynamics], float]], ...] = (
    ("spastic_damping", "reflex damping B_s (N s/m)", lambda d: d.spastic_damping),
    ("spastic_threshold", "reflex speed threshold v_th (m/s)", lambda d: d.spastic_threshold),
    ("slack_gain", "slacking gain (1/N)", lambda d: d.slack_gain),
    ("slack_decay", "exp(-dt / tau) of the slack factor", lambda d: d.slack_decay),
    ("fatigue_rate", "fatigue rate F (1/s)", lambda d: d.fatigue_rate),
    ("fatigue_decay", "exp(-R dt) of the fatigued fraction", lambda d: d.fatigue_decay),
    ("fatigue_gain", "(1 - exp(-R dt)) / R (s; dt for R = 0)", lambda d: d.fatigue_gain),
    ("mvc", "maximum voluntary force (N)", lambda d: d.mvc),
    ("dt", "control period (s)", lambda d: d.dt),
)
#: Each arm's reactive person state, declared once: (name, meaning and unit, its value in a
#: :class:`~rehab_env.human.PersonDynamics`). Rows of ``ChainState.person_state``.
PERSON_VARS: tuple[tuple[str, str, Callable[[PersonDynamics], float]], ...] = (
    ("slack", "slack factor s in [0, 1]", lambda d: d.slack),
    ("fatigue", "fatigued fraction phi in [0, 1]", lambda d: d.fatigue),
    ("learned_command", "carried voluntary command u along d (N)", lambda d: d.learned_command),
    ("force_x", "voluntary force f_vol applied this period, x (N)", lambda d: d.force[0]),
    ("force_y", "voluntary force f_vol applied this period, y (N)", lambda d: d.force[1]),
    ("active_x", "f_active = f_vol + K (x_h - x_h(0)) this period, x (N)", lambda d: d.active[0]),
    ("active_y", "f_active this period, y (N)", lambda d: d.active[1]),
    ("extra_damping", "spastic damping b_s of the coming period (N s/m)", lambda d: d.extra_damping),
    *((name, "participation integral (J, N s, m s or s)", lambda d, n=name: getattr(d, n))
      for name in ACCUMULATORS),
)  # fmt: skip
PersonParam = _indices("PersonParam", [name for name, _, _ in PERSON_PARAMS])
PersonVar = _indices("PersonVar", [name for name, _, _ in PERSON_VARS])


def person_rows(dynamics: PersonDynamics) -> tuple[Array, Array]:
    """The ``person_params`` and ``person_state`` rows of one arm whose person is ``dynamics``."""
    params = np.array([float(source(dynamics)) for _, _, source in PERSON_PARAMS])
    return params, np.array([float(source(dynamics)) for _, _, source in PERSON_VARS])


#: Standard normals drawn per arm and control step: encoders theta (2), q (2), force (2).
NOISE_PER_STEP = 6
#: Rows of ``ChainState.measured``.
MEAS_POSITION, MEAS_FORCE, MEAS_TORQUE = 0, 1, 2
#: Columns of ``ChainState.reward``: eq. 8's [power, error] and the assist-as-needed cost's
#: [error beyond the band, robot force] (controllers.reward).
REWARD_POWER, REWARD_ERROR, REWARD_AAN_ERROR, REWARD_AAN_FORCE = 0, 1, 2, 3
N_REWARD_TERMS = 4
#: The columns of ``ChainState.reward`` whose sum is each reward's step reward (controllers.reward.REWARDS).
REWARD_COLUMNS: dict[str, tuple[int, int]] = {
    "eq8": (REWARD_POWER, REWARD_ERROR),
    "assist_as_needed": (REWARD_AAN_ERROR, REWARD_AAN_FORCE),
}
#: Rows of ``ChainState.filters``: the error, reference, force and probe state-variable filters.
FILTER_ERROR, FILTER_REF, FILTER_FORCE, FILTER_PROBE = 0, 1, 2, 3
#: Rows of ``ChainState.work`` (per arm and axis): regressor phi, instrument z, the update's
#: scratch P z, phi^T P and gain, and the axis's phi and z in a joint estimator's layout.
WORK_PHI, WORK_Z, WORK_PZ, WORK_PHIP, WORK_GAIN, WORK_JPHI, WORK_JZ = 0, 1, 2, 3, 4, 5, 6


@dataclass
class ChainState:
    """Everything the chain remembers between control steps, for N arms (leading axis).

    Attributes:
        dx, dv: admittance correction (m) and its rate (m/s), (N, 2).
        torque: low-passed joint torque of the deflection compensation (N m), (N, 2).
        stiffness: K_r in force (N/m), (N, 2). requested: the policy's K_r (N/m), (N, 2).
        tank: energy tank of the passivity filter (J), (N,).
        filters: state-variable filters [error, reference, force, probe] per axis, states
            [u_f, u_f', u_f'', u_prev], (N, 4, 2, 4).
        highpass: high-pass states [s1, s2] of the regression signals [F, phi_0.., z_0..]
            per axis, (N, 2, 21, 2).
        velocity: filtered handle velocity (m/s), (N, 2).
        theta: estimate [K_h, B_h(, M_h)(, F0)(, K_ab, B_ab)] per axis a, (N, 2, 10) (the first
            ``n_theta`` columns are used; b is the other axis; a joint estimator's, copied).
        coupling: the off-diagonal estimate [K_ab, B_ab] per axis a (the last two of theta's
            columns for a coupled estimator, zeros otherwise), (N, 2, 2).
        joint_theta, joint_cov: a joint estimator's theta (both axes, the off-diagonal shared,
            ``controllers.identification.HandImpedanceIdentifier.joint_index``) and its P,
            (N, 10) and (N, 10, 10); unused otherwise.
        cov: RLS / IV matrix P, or LS's sum of phi phi^T, (N, 2, 4, 4). rhs: LS's sum of
            phi y, (N, 2, 4).
        work: the last regressor, instrument, the update's scratch and a joint estimator's
            regressor and instrument, (N, 2, 7, 10).
        measured: noisy handle position (m), interaction force (N), joint torque (N m),
            (N, 3, 2).
        reward: running reward terms of the current action, (N, 4): eq. 8's [power, error]
            and the assist-as-needed cost's [error beyond the band, robot force]
            (``REWARD_*`` columns; ``controllers.reward``).
        step: control-grid index m of each arm (t = m dt), (N,).
        bad: 1 once a sensor read was not finite in this episode (that sample changed
            nothing: measurement, reward, filters and estimate kept their values), (N,).
        safety: the safety monitor's first violation in this episode: [code (1 + index in
            ``controllers.safety.LIMITS``, 0 none), value (SI), control step m], (N, 3).
        gate: the gated probe (``controllers.probe``): [g_geo of the coming row, g_safe of
            the last sample, control steps the estimator stays frozen, the instrument's probe
            x, y of the current row (m): g_geo times the table's, exogenous], (N, 5); the
            robot's reference gets g_safe times the instrument's; without a gate both gains
            are 1 and the probe is the table's.
        person_params: each arm's person parameters, columns :class:`PersonParam`.
        person_state: each arm's reactive person state, columns :class:`PersonVar`.
    """

    dx: Array
    dv: Array
    torque: Array
    stiffness: Array
    requested: Array
    tank: Array
    filters: Array
    highpass: Array
    velocity: Array
    theta: Array
    coupling: Array
    joint_theta: Array
    joint_cov: Array
    cov: Array
    rhs: Array
    work: Array
    measured: Array
    reward: Array
    step: NDArray[np.int64]
    bad: NDArray[np.int64]
    safety: Array
    gate: Array
    person_params: Array
    person_state: Array

    @classmethod
    def zeros(cls, n: int) -> ChainState:
        return cls(
            dx=np.zeros((n, 2)),
            dv=np.zeros((n, 2)),
            torque=np.zeros((n, 2)),
            stiffness=np.zeros((n, 2)),
            requested=np.zeros((n, 2)),
            tank=np.zeros(n),
            filters=np.zeros((n, 4, 2, 4)),
            highpass=np.zeros((n, 2, 1 + 2 * N_THETA_MAX, 2)),
            velocity=np.zeros((n, 2)),
            theta=np.zeros((n, 2, N_THETA_MAX)),
            coupling=np.zeros((n, 2, 2)),
            joint_theta=np.zeros((n, N_THETA_MAX)),
            joint_cov=np.zeros((n, N_THETA_MAX, N_THETA_MAX)),
            cov=np.zeros((n, 2, N_THETA_MAX, N_THETA_MAX)),
            rhs=np.zeros((n, 2, N_THETA_MAX)),
            work=np.zeros((n, 2, 7, N_THETA_MAX)),
            measured=np.zeros((n, 3, 2)),
            reward=np.zeros((n, N_REWARD_TERMS)),
            step=np.zeros(n, dtype=np.int64),
            bad=np.zeros(n, dtype=np.int64),
            safety=np.zeros((n, 3)),
            gate=np.zeros((n, 5)),
            person_params=np.zeros((n, len(PersonParam))),
            person_state=np.zeros((n, len(PersonVar))),
        )

    def copy_row(self, i: int, other: ChainState, j: int = 0) -> None:
        """Row ``i`` of this state becomes row ``j`` of ``other``."""
        for f in fields(self):
            getattr(self, f.name)[i] = getattr(other, f.name)[j]

    def record(self) -> StateRecord:
        """This state's arrays (the very objects, not copies: the kernels update them in
        place) in the one record argument the kernels take (:class:`StateRecord`)."""
        return StateRecord(**{f.name: getattr(self, f.name) for f in fields(self)})


class StateRecord(NamedTuple):
    """:class:`ChainState`'s arrays, in its field order, as the one argument the kernels take
    (``S``; numba types it as a heterogeneous named tuple of arrays, read as ``S.dx``):
    build with :meth:`ChainState.record`. Units and shapes as :class:`ChainState`'s."""

    dx: Array
    dv: Array
    torque: Array
    stiffness: Array
    requested: Array
    tank: Array
    filters: Array
    highpass: Array
    velocity: Array
    theta: Array
    coupling: Array
    joint_theta: Array
    joint_cov: Array
    cov: Array
    rhs: Array
    work: Array
    measured: Array
    reward: Array
    step: NDArray[np.int64]
    bad: NDArray[np.int64]
    safety: Array
    gate: Array
    person_params: Array
    person_state: Array


class CompiledChain:
    """The compiled chain's parameters for one :class:`~rehab_env.chain.ChainConfig` and plant.

    ``params`` is a record of :data:`PARAM_DTYPE` (shape (1,)), ``vectors`` the estimator's
    per-parameter values (rows :class:`Vec`), ``layout`` a record of :data:`LAYOUT_DTYPE`,
    ``svf`` the state-variable filter's matrices. Build with :meth:`from_config`.
    """

    def __init__(
        self,
        params: NDArray[Any],
        vectors: Array,
        layout: NDArray[Any],
        svf: Array,
        tank_initial: float,
        n_theta: int,
    ) -> None:
        self.params, self.vectors, self.layout, self.svf = params, vectors, layout, svf
        self.signal_columns = signal_columns(layout)  # for true_signals
        self.tank_initial, self.n_theta = float(tank_initial), int(n_theta)
        self.dt, self.n_ctrl = float(params[0]["dt"]), int(params[0]["n_ctrl"])
        # an arm reset without a person of its own: the default profile (nothing reactive)
        self.default_person = person_rows(PersonDynamics(HumanProfile(), (0.0, 0.0), self.dt))

    @classmethod
    def from_config(cls, config: ChainConfig, plant: Any) -> CompiledChain:
        """Compile ``config`` for ``plant`` (:class:`~rehab_env.plant.RehabPlant`: links,
        springs, speed limits and the model's layout). The chain's formulas stay in
        ``controllers/``: the admittance, compensation, passivity and identification objects
        built here give the derived values (gains, rate bound, estimator settings)."""
        dt = config.control_dt
        admittance = AdmittanceFilter(config.admittance_mass, config.admittance_damping, dt)
        compensator = DeflectionCompensator(plant.spring_stiffness, dt, config.compensation_time_constant)
        limiter = StiffnessRateLimiter(config.admittance_mass, config.admittance_damping, dt)
        identifier = HandImpedanceIdentifier(config.estimator, dt, config.filter_cutoff)
        est, n = identifier.estimator_settings(), identifier.n_estimated
        if est["kind"] == "ls" and n != 2:
            raise ValueError(
                "the compiled LS estimates [K, B] only; use an RLS / FFRLS preset for the mass, "
                "offset or coupled columns"
            )
        hp = identifier.highpass
        sources = ParamSources(
            config,
            plant,
            admittance,
            compensator,
            limiter,
            identifier,
            est,
            reachable_annulus(*plant.link_lengths),
            (0.0,) * 5 if hp is None else hp.coefficients,
        )
        params = np.zeros(1, PARAM_DTYPE)
        for name, _, source in PARAMS:
            params[0][name] = float(source(sources))
        vectors = np.zeros((len(Vec), N_THETA_MAX))
        vectors[Vec.P0] = 1.0
        vectors[Vec.LOWER], vectors[Vec.UPPER] = -np.inf, np.inf
        vectors[Vec.P0, :n] = est["p0"]
        vectors[Vec.THETA0, :n] = est["theta0"]
        vectors[Vec.LOWER, :n], vectors[Vec.UPPER, :n] = est["lower"], est["upper"]
        f = identifier.error_filter
        svf = np.column_stack([f.Ad, f.G0, f.G1])  # (3, 5): z' = Ad z + G0 u + G1 slope
        return cls(params, vectors, plant_layout(plant), svf, limiter.tank_initial, identifier.n_params)

    def set(self, **values: float) -> None:
        """Change the :data:`SETTABLE` parameters by name; they take effect at the next call."""
        for name in values:
            if name not in SETTABLE:
                raise ValueError(
                    f"chain parameter {name!r} cannot be set after construction; settable: {SETTABLE}"
                )
        for name, value in values.items():
            self.params[0][name] = float(value)

    def reset_rows(self, state: ChainState, rows: NDArray[np.int64], stiffness: float) -> None:
        """Arms ``rows`` start at rest with K_r = ``stiffness`` (N/m) and the default person
        (set each arm's own person rows after this, :func:`person_rows`); call :meth:`sense`
        with ``reset=True`` next to start their identification on the first sample."""
        for f in fields(state):
            getattr(state, f.name)[rows] = 0
        state.stiffness[rows] = stiffness
        state.requested[rows] = stiffness
        state.tank[rows] = self.tank_initial
        state.gate[rows, 0:2] = 1.0  # the probe's gains until the first sample says otherwise
        state.person_params[rows], state.person_state[rows] = self.default_person

    def bind(self, state: ChainState) -> BoundChain:
        """The kernels with this chain's parameters and ``state``'s arrays bound once (the
        hot loop then passes only what changes)."""
        return BoundChain(self, state)


class BoundChain:
    """:class:`CompiledChain` bound to one :class:`ChainState` (whose arrays are updated in
    place, never rebound; the parameter record too).

    The state goes to the kernels as one record, :class:`StateRecord`, built here once: the
    same object every call. A call whose arrays are the very objects of the previous call
    goes through numba's compiled entry point for their types, which skips the dispatcher's
    type resolution (about 1 us of a 2-3 us call); any other call goes through the
    dispatcher, which resolves (and checks) the types again. The single env and each group
    of the batched env pass the same buffers every control step. Pickling and deep copies
    rebuild the binding (the flat views and the record must alias the copy's own arrays).
    """

    def __init__(self, chain: CompiledChain, st: ChainState) -> None:
        self._chain, self._st = chain, st
        self.record = st.record()  # the state's arrays themselves, one argument
        flat, lay = chain.params.view(np.float64), chain.layout.view(np.int64)  # views: set() shows
        self._params = (flat, chain.vectors, lay, chain.svf)

    _command_fn: Any = None
    _command_key: tuple[Any, ...] = (None,) * 5
    _sense_fn: Any = None
    _sense_key: tuple[Any, ...] = (None,) * 4

    _run_fn: Any = None
    _run_key: tuple[Any, ...] = (None,) * 10
    _observe_fn: Any = None
    _observe_key: tuple[Any, ...] = (None,) * 6

    def __reduce__(self) -> tuple[Any, ...]:
        return BoundChain, (self._chain, self._st)

    def run(
        self,
        plan: Array,
        person: Array,
        probe: Array,
        noise: Array,
        pointers: NDArray[np.int64],
        dims: tuple[int, int, int],
        n_sub: int,
        stiffness_range: tuple[float, float],
        actions: Array,
        total_time: float,
        rows: NDArray[np.int64],
        obs: NDArray[np.float32],
        info: Array,
        parallel: bool = False,
    ) -> None:
        """One agent step of the arms ``rows``, physics included, in one compiled call
        (:func:`run_actions`; over numba's threads with ``parallel``): K_r from ``actions``
        (N, 2) in ``stiffness_range`` (k_min, k_max) (N/m), ``n_ctrl`` control steps of the
        chain and ``n_sub`` MuJoCo steps each on the arms' MjData (``pointers``, the table of
        a :class:`rehab_env.mjc.ArmPointers` that the caller keeps alive, ``dims`` its sizes),
        then each arm's observation into ``obs`` and its info fields into ``info``."""
        kernel = run_actions_parallel if parallel else run_actions
        k = self._run_key
        args = (*self._params, self.record, plan, person, probe, noise, pointers, dims, int(n_sub),
                float(stiffness_range[0]), float(stiffness_range[1]), actions, float(total_time), rows,
                obs, info)  # fmt: skip
        same = kernel is k[0] and plan is k[1] and person is k[2] and probe is k[3] and noise is k[4]
        if same and pointers is k[5] and actions is k[6] and rows is k[7] and obs is k[8] and info is k[9]:
            self._run_fn(*args)
            return
        kernel(*args)  # new buffers: the dispatcher, then its entry point for them
        self._run_fn = _entry_point(kernel, args)
        self._run_key = (kernel, plan, person, probe, noise, pointers, actions, rows, obs, info)

    def observe(
        self,
        plan: Array,
        person: Array,
        sensordata: Array,
        total_time: float,
        rows: NDArray[np.int64],
        obs: NDArray[np.float32],
        info: Array,
    ) -> None:
        """The observations and info fields of the arms ``rows`` (:func:`observe`) from their
        sensordata (N, nsensordata), without stepping."""
        P, _, L, _ = self._params
        args = (P, L, self.record, plan, person, sensordata, float(total_time), rows, obs, info)
        k = self._observe_key
        same = plan is k[0] and person is k[1] and sensordata is k[2] and rows is k[3]
        if same and obs is k[4] and info is k[5]:
            self._observe_fn(*args)
            return
        observe(*args)
        self._observe_fn = _entry_point(observe, args)
        self._observe_key = (plan, person, sensordata, rows, obs, info)

    def command(self, plan: Array, person: Array, probe: Array, act: Array, ctrl: Array) -> None:
        """Write the controls for the coming control period into ``ctrl`` (N, nu); ``probe``
        (N, M, 2) is the excitation added to the reference (m)."""
        P, _, L, _ = self._params
        k = self._command_key
        if plan is k[0] and person is k[1] and probe is k[2] and act is k[3] and ctrl is k[4]:
            self._command_fn(P, L, self.record, plan, person, probe, act, ctrl)
            return
        args = (P, L, self.record, plan, person, probe, act, ctrl)  # new buffers: the dispatcher,
        command(*args)  # then its entry point for them
        self._command_fn, self._command_key = _entry_point(command, args), (plan, person, probe, act, ctrl)

    def sense(
        self,
        sensordata: Array,
        noise: Array,
        j: int,
        plan: Array,
        probe: Array,
        advance: bool = True,
        reset: bool = False,
    ) -> None:
        """Read the sensors after the physics (noise row ``j`` of ``noise`` (N, n, 6)),
        update the identification and, when ``advance``, the reward terms."""
        k = self._sense_key
        if sensordata is k[0] and noise is k[1] and plan is k[2] and probe is k[3] and type(j) is int:
            self._sense_fn(*self._params, self.record, sensordata, noise, j, plan, probe, advance, reset)
            return
        args = (*self._params, self.record, sensordata, noise, j, plan, probe, bool(advance), bool(reset))
        sense(*args)  # new buffers: the dispatcher, then its entry point for them
        self._sense_fn, self._sense_key = _entry_point(sense, args), (sensordata, noise, plan, probe)


def _entry_point(kernel: Any, args: tuple[Any, ...]) -> Any:
    """The entry point of ``kernel`` compiled for the types of ``args`` (after a dispatcher
    call with them): a call then skips the dispatcher's type resolution. The dispatcher
    itself where no exact overload is found."""
    signature = tuple(numba.typeof(a) for a in args)
    overload = kernel.overloads.get(signature)
    return kernel if overload is None else overload.entry_point


@dataclass(frozen=True)
class TrueSignals:
    """Ground truth from the simulation's sensors for N arms, each (N, 2), SI units."""

    position: Array  # handle position (m)
    velocity: Array  # handle velocity (m/s)
    force: Array  # the person's force on the handle, world frame (N)
    joint_torque: Array  # spring torques K_s (theta - q) (N m)


def signal_columns(layout: NDArray[Any]) -> NDArray[np.int64]:
    """sensordata columns gathered by :func:`true_signals`: handle position (2), velocity (2),
    F/T force (3), handle x, y, z axes' world x-y (6), spring deflections (2)."""
    adr = {name: int(layout[0][name]) for name, (kind, _) in LAYOUT if kind == "sensor"}
    cols = [adr["s_pos"], adr["s_pos"] + 1, adr["s_vel"], adr["s_vel"] + 1]
    cols += [adr["s_ft"] + r for r in range(3)]
    cols += [adr[k] + r for k in ("s_xaxis", "s_yaxis", "s_zaxis") for r in (0, 1)]
    cols += [adr["s_defl_1"], adr["s_defl_2"]]
    return np.array(cols, dtype=np.int64)


def true_signals(sensordata: Array, columns: NDArray[np.int64], spring_stiffness: Array) -> TrueSignals:
    """:class:`TrueSignals` from sensordata of shape (N, nsensordata), vectorised;
    ``columns`` from :func:`signal_columns` (``CompiledChain.signal_columns``)."""
    v = sensordata[:, columns]  # one gather, (N, 15)
    force = -(v[:, 7:9] * v[:, 4:5] + v[:, 9:11] * v[:, 5:6] + v[:, 11:13] * v[:, 6:7])
    return TrueSignals(v[:, 0:2], v[:, 2:4], force, -np.asarray(spring_stiffness) * v[:, 13:15])


def plant_layout(plant: Any) -> NDArray[Any]:
    """:data:`LAYOUT` resolved by name in the plant's model: a record of :data:`LAYOUT_DTYPE`."""
    m = plant.model
    resolve = {
        "sensor": lambda name: m.sensor_adr[m.sensor(name).id],
        "ctrl": lambda name: m.actuator(name).id,
        "act": lambda name: m.actuator_actadr[m.actuator(name).id],
    }
    layout = np.zeros(1, LAYOUT_DTYPE)
    for field, (kind, name) in LAYOUT:
        layout[0][field] = int(resolve[kind](name))
    return layout


# ================================================================ compiled pieces
# Each mirrors a function of controllers/ (named in its docstring) on scalars.


@jit
def limit_stiffness(P, k_req, k_cur, dx, dv, tank):
    """controllers.passivity.StiffnessRateLimiter.__call__ for one arm: (k_x, k_y, tank)."""
    tank = min(tank + P[Param.tank_damping] * (dv[0] ** 2 + dv[1] ** 2) * P[Param.dt], P[Param.tank_max])
    on = P[Param.passivity_filter] != 0.0
    k0 = min(k_req[0], k_cur[0] * P[Param.growth]) if on else k_req[0]
    k1 = min(k_req[1], k_cur[1] * P[Param.growth]) if on else k_req[1]
    rise0, rise1 = max(k0 - k_cur[0], 0.0), max(k1 - k_cur[1], 0.0)
    total = 0.5 * rise0 * dx[0] ** 2 + 0.5 * rise1 * dx[1] ** 2
    if on:
        budget = max(tank, 0.0)
        if total > budget:  # pay what the tank can: cut the rises, keep any decrease
            scale = budget / total
            k0 = min(k0, k_cur[0]) + rise0 * scale
            k1 = min(k1, k_cur[1]) + rise1 * scale
            total = budget
    return k0, k1, tank - total


@jit
def admittance_step(m, b, k, dt, dx, dv, f):
    """controllers.admittance.AdmittanceFilter.step on one axis (admittance_step, implicit
    Euler): (dx, dv)."""
    dv_new = (m * dv + dt * (f - k * dx)) / (m + b * dt + k * dt * dt)
    return dx + dt * dv_new, dv_new


@jit
def clamp_to_annulus(x, y, r_min, r_max):
    """controllers.kinematics.clamp_to_annulus for one point (m)."""
    r = math.hypot(x, y)
    scale = min(max(r, r_min), r_max) / max(r, 1e-12)
    return x * scale, y * scale


@jit
def inverse_kinematics(x, y, l1, l2, elbow):
    """controllers.kinematics.inverse_kinematics (eqs. 3-4) for a reachable point: (q1, q2)."""
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    q2 = elbow * math.acos(min(max(c2, -1.0), 1.0))
    s2, c2 = math.sin(q2), math.cos(q2)
    k1, k2 = l1 + l2 * c2, l2 * s2
    return math.atan2(-k2 * x + k1 * y, k1 * x + k2 * y), q2


@jit
def forward_kinematics(q1, q2, l1, l2):
    """controllers.kinematics.forward_kinematics (eqs. 1-2): handle (x, y) in m."""
    return l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l1 * math.sin(q1) + l2 * math.sin(q1 + q2)


@jit
def svf_update(svf, z, u, dt):
    """controllers.estimation.StateVariableFilter.update in place on z = [u_f, u_f', u_f'', u_prev]."""
    slope = (u - z[3]) / dt
    z0, z1, z2, up = z[0], z[1], z[2], z[3]
    for r in range(3):
        z[r] = svf[r, 0] * z0 + svf[r, 1] * z1 + svf[r, 2] * z2 + up * svf[r, 3] + slope * svf[r, 4]
    z[3] = u


@jit
def iv_update(theta, cov, phi, z, n, y, lam, work):
    """controllers.estimation.iv_update in place on the first ``n`` parameters (eq. 7, RLS,
    when ``z`` is ``phi``); ``work`` (5, n_max) holds the scratch P z, phi^T P and gain."""
    pz, phi_p, gain = work[WORK_PZ], work[WORK_PHIP], work[WORK_GAIN]
    for r in range(n):  # P(k-1) z(k)
        acc = cov[r, 0] * z[0]
        for c in range(1, n):
            acc += cov[r, c] * z[c]
        pz[r] = acc
    acc = phi[0] * pz[0]
    for r in range(1, n):
        acc += phi[r] * pz[r]
    denom = lam + acc  # lam + phi^T P z
    for r in range(n):
        gain[r] = pz[r] / denom
    acc = phi[0] * theta[0]
    for r in range(1, n):
        acc += phi[r] * theta[r]
    err = y - acc  # y(k) - phi^T theta(k-1)
    for r in range(n):
        theta[r] += gain[r] * err
    for c in range(n):  # phi^T P(k-1)
        acc = phi[0] * cov[0, c]
        for r in range(1, n):
            acc += phi[r] * cov[r, c]
        phi_p[c] = acc
    for r in range(n):  # P(k) = (I - K phi^T) P(k-1) / lam
        for c in range(n):
            cov[r, c] = (cov[r, c] - gain[r] * phi_p[c]) / lam


@jit
def robust_update(theta, cov, phi, z, n, y, lam, excitation, trace_max, lower, upper, symmetrise, work):
    """controllers.estimation.robust_rls_update in place (``instrument`` z; RLS when z is
    phi, then ``symmetrise``): update, symmetrise, bound the trace, freeze when not
    excited, project onto [lower, upper]."""
    acc = z[0] * z[0]
    for r in range(1, n):
        acc += z[r] * z[r]
    if acc >= excitation:
        iv_update(theta, cov, phi, z, n, y, lam, work)
        if symmetrise:
            for r in range(n):
                for c in range(r + 1, n):
                    off = 0.5 * (cov[r, c] + cov[c, r])
                    cov[r, c] = off
                    cov[c, r] = off
        tr = cov[0, 0]
        for r in range(1, n):
            tr += cov[r, r]
        if tr > trace_max:
            scale = trace_max / tr
            for r in range(n):
                for c in range(n):
                    cov[r, c] *= scale
    for r in range(n):
        theta[r] = min(max(theta[r], lower[r]), upper[r])


@jit
def highpass_update(P, s, u):
    """controllers.estimation.HighPassFilter.update in place on the states s = [s1, s2]."""
    y = P[Param.hp_b0] * u + s[0]
    s[0] = P[Param.hp_b1] * u - P[Param.hp_a1] * y + s[1]
    s[1] = P[Param.hp_b2] * u - P[Param.hp_a2] * y
    return y


@jit
def highpass_rest(P, s, u):
    """controllers.estimation.HighPassFilter.reset: at rest on a constant input u."""
    s[0] = (P[Param.hp_b1] + P[Param.hp_b2]) * u
    s[1] = P[Param.hp_b2] * u


@jit
def pinv_solve_sym2(a, b, c, r0, r1):
    """numpy.linalg.pinv([[a, b], [b, c]], hermitian=True) @ (r0, r1) for a symmetric 2x2
    matrix, with numpy.linalg.pinv's cut-off (eigenvalues below 1e-15 times the largest are
    dropped)."""
    half, mean = 0.5 * (a - c), 0.5 * (a + c)
    rad = math.hypot(half, b)
    w1 = mean + rad if mean >= 0.0 else mean - rad  # eigenvalue of largest magnitude
    if w1 == 0.0:
        return 0.0, 0.0
    w2 = (a * c - b * b) / w1
    # eigenvector of w1: the longer of (b, w1 - a) and (w1 - c, b)
    vx, vy = b, w1 - a
    ux, uy = w1 - c, b
    if ux * ux + uy * uy > vx * vx + vy * vy:
        vx, vy = ux, uy
    norm = math.hypot(vx, vy)
    if norm == 0.0:
        vx, vy = 1.0, 0.0
    else:
        vx, vy = vx / norm, vy / norm
    cut = 1e-15 * max(abs(w1), abs(w2))
    inv1 = 1.0 / w1 if abs(w1) > cut else 0.0
    inv2 = 1.0 / w2 if abs(w2) > cut else 0.0
    p1 = inv1 * (vx * r0 + vy * r1)
    p2 = inv2 * (-vy * r0 + vx * r1)
    return vx * p1 - vy * p2, vy * p1 + vx * p2


@jit
def ls_update(theta, cov, rhs, phi0, phi1, y):
    """controllers.estimation.GrowingLeastSquares.update in place: the OLS solution over all
    samples so far (A = sum phi phi^T in ``cov``, b = sum phi y in ``rhs``)."""
    cov[0, 0] += phi0 * phi0
    cov[0, 1] += phi0 * phi1
    cov[1, 0] += phi1 * phi0
    cov[1, 1] += phi1 * phi1
    rhs[0] += phi0 * y
    rhs[1] += phi1 * y
    theta[0], theta[1] = pinv_solve_sym2(cov[0, 0], cov[0, 1], cov[1, 1], rhs[0], rhs[1])


@jit
def person_command(pp, ps, desired0, desired1, shift0, shift1, d0, d1):
    """rehab_env.human.PersonDynamics.command for one arm (parameters ``pp``, state ``ps``):
    the voluntary force f_vol = (1 - phi) s (f_des + u d) (N) held over the coming control
    period, kept in ``ps`` with f_active = f_vol + K (x_h - x_h(0)); (d0, d1) the task
    direction d at the period's start."""
    scale = (1.0 - ps[PersonVar.fatigue]) * ps[PersonVar.slack]
    u = ps[PersonVar.learned_command]
    f0 = scale * (desired0 + u * d0)
    f1 = scale * (desired1 + u * d1)
    ps[PersonVar.force_x], ps[PersonVar.force_y] = f0, f1
    ps[PersonVar.active_x], ps[PersonVar.active_y] = f0 + shift0, f1 + shift1
    return f0, f1


@jit
def person_observe(pp, ps, fx, fy, vx, vy, e0, e1, d0, d1, advance):
    """rehab_env.human.PersonDynamics.observe for one arm: at a control period's end, with
    the person's true force on the handle (fx, fy) (N), the handle velocity (vx, vy) (m/s),
    the tracking error (e0, e1) (m) and the task direction (d0, d1) there: the participation
    integrals, fatigue and slack move on (``advance``), and the spastic damping of the next
    period follows |v|."""
    if advance:
        dt = pp[PersonParam.dt]
        person = ps[PersonVar.active_x] * vx + ps[PersonVar.active_y] * vy  # f_active . v
        robot = -(fx * vx + fy * vy)  # (-F_h) . v
        magnitude = math.hypot(ps[PersonVar.force_x], ps[PersonVar.force_y])
        ps[PersonVar.work_person] += person * dt
        ps[PersonVar.work_robot] += robot * dt
        ps[PersonVar.work_person_positive] += max(person, 0.0) * dt
        ps[PersonVar.work_robot_positive] += max(robot, 0.0) * dt
        ps[PersonVar.effort_integral] += magnitude * dt
        ps[PersonVar.error_integral] += (e0 * d0 + e1 * d1) * dt
        ps[PersonVar.duration] += dt
        # fatigue (Liu, Brown & Yue 2002), exact for the period's held u = |f_vol| / mvc
        use = magnitude / pp[PersonParam.mvc]
        phi = ps[PersonVar.fatigue] * pp[PersonParam.fatigue_decay]
        phi += pp[PersonParam.fatigue_rate] * use * pp[PersonParam.fatigue_gain]
        ps[PersonVar.fatigue] = min(max(phi, 0.0), 1.0)
        # slack (Wolbrecht et al. 2008), exact for a = max(0, -F_h . d) held
        assistance = max(0.0, -(fx * d0 + fy * d1))
        target = min(max(1.0 - pp[PersonParam.slack_gain] * assistance, 0.0), 1.0)
        slack = target + (ps[PersonVar.slack] - target) * pp[PersonParam.slack_decay]
        ps[PersonVar.slack] = min(max(slack, 0.0), 1.0)
    speed, threshold = math.hypot(vx, vy), pp[PersonParam.spastic_threshold]
    extra = pp[PersonParam.spastic_damping] * (1.0 - threshold / speed) if speed > threshold else 0.0
    ps[PersonVar.extra_damping] = extra  # Lance 1980: B_s max(0, 1 - v_th / |v|)


# ================================================================ the two kernels


@jit
def command(P, L, S, plan, person, probe, act, ctrl):
    """rehab_env.reference.ReferenceEpisode.control_step up to the physics (the chain of Fig. 3)
    for every arm of the state record ``S`` (:class:`StateRecord`); writes ctrl (N, nu). See
    module docstring."""
    for i in range(S.dx.shape[0]):
        command_arm(P, L, S, plan, person, probe, act[i], ctrl[i], i)


@jit
def command_arm(P, L, S, plan, person, probe, act, ctrl, i):
    """rehab_env.reference.ReferenceEpisode.control_step up to the physics, as :func:`command`,
    for arm ``i`` alone, whose actuator states are ``act`` (na,) and controls ``ctrl`` (nu,)."""
    dx, dv, torque, stiffness, requested, tank = S.dx, S.dv, S.torque, S.stiffness, S.requested, S.tank
    measured, step, gate = S.measured, S.step, S.gate
    person_params, person_state = S.person_params, S.person_state
    dt = P[Param.dt]
    m = step[i]
    k0, k1, tank[i] = limit_stiffness(P, requested[i], stiffness[i], dx[i], dv[i], tank[i])
    stiffness[i, 0], stiffness[i, 1] = k0, k1
    f0, f1 = measured[i, MEAS_FORCE, 0], measured[i, MEAS_FORCE, 1]
    mx, my, bx, by = P[Param.mass_x], P[Param.mass_y], P[Param.damping_x], P[Param.damping_y]
    dx[i, 0], dv[i, 0] = admittance_step(mx, bx, k0, dt, dx[i, 0], dv[i, 0], f0)
    dx[i, 1], dv[i, 1] = admittance_step(my, by, k1, dt, dx[i, 1], dv[i, 1], f1)
    # X_r = X_d(t + dt) + dx + probe(t + dt), kept inside the workspace, then IK; the probe
    # applied (times the gate's gain when gated) is what the estimator reads next
    g_geo, g_safe = (gate[i, 0], gate[i, 1]) if P[Param.probe_gate] != 0.0 else (1.0, 1.0)
    gate[i, 3], gate[i, 4] = g_geo * probe[i, m + 1, 0], g_geo * probe[i, m + 1, 1]  # the instrument
    x, y = clamp_to_annulus(
        plan[m + 1, 0] + dx[i, 0] + g_safe * gate[i, 3],
        plan[m + 1, 1] + dx[i, 1] + g_safe * gate[i, 4],
        P[Param.r_min],
        P[Param.r_max],
    )
    q1, q2 = inverse_kinematics(x, y, P[Param.l1], P[Param.l2], P[Param.elbow])
    # theta = q_r + tau_f / K_s, tau_f low-passed; set-point rate toward it, speed-limited
    q, ks, speed = (q1, q2), (P[Param.ks_1], P[Param.ks_2]), (P[Param.speed_1], P[Param.speed_2])
    servo, setpoint = (L[Lay.c_servo_1], L[Lay.c_servo_2]), (L[Lay.a_servo_1], L[Lay.a_servo_2])
    for a in range(2):
        torque[i, a] = torque[i, a] + P[Param.comp_alpha] * (measured[i, MEAS_TORQUE, a] - torque[i, a])
        target = q[a] + torque[i, a] / ks[a]
        ctrl[servo[a]] = min(max((target - act[setpoint[a]]) / dt, -speed[a]), speed[a])
    # the person during [t_m, t_m+1]: K_h and B_h (+ the spastic reflex b_s I) as the
    # axis and tendon controls, K_h x_h + f_tremor + f_vol (slack and fatigue on f_des)
    row = person[i, m]
    f0, f1 = person_command(person_params[i], person_state[i], row[Col.vol_x], row[Col.vol_y],
                            row[Col.shift_x], row[Col.shift_y], plan[m, PlanCol.dir_x],
                            plan[m, PlanCol.dir_y])  # fmt: skip
    extra = person_state[i, PersonVar.extra_damping]
    ctrl[L[Lay.c_hand_k_x]] = row[Col.k_x]
    ctrl[L[Lay.c_hand_k_y]] = row[Col.k_y]
    ctrl[L[Lay.c_hand_k_xy]] = row[Col.k_xy]
    ctrl[L[Lay.c_hand_b_x]] = row[Col.b_x] + extra
    ctrl[L[Lay.c_hand_b_y]] = row[Col.b_y] + extra
    ctrl[L[Lay.c_hand_b_xy]] = row[Col.b_xy]
    ctrl[L[Lay.c_hand_f_x]] = row[Col.g_x] + f0
    ctrl[L[Lay.c_hand_f_y]] = row[Col.g_y] + f1


@jit
def sense(P, vectors, L, svf, S, sensordata, noise, j, plan, probe, advance, reset):
    """rehab_env.reference.ReferenceEpisode.control_step after the physics: sensors,
    identification and reward for every arm of the state record ``S`` (:class:`StateRecord`).
    See module docstring."""
    for i in range(sensordata.shape[0]):
        sense_arm(P, vectors, L, svf, S, sensordata[i], noise[i, j], plan, probe, advance, reset, i)


@jit
def sense_arm(P, vectors, L, svf, S, s, nz, plan, probe, advance, reset, i):
    """rehab_env.reference.ReferenceEpisode.control_step after the physics, as :func:`sense`,
    for arm ``i`` alone, whose sensordata is ``s`` (nsensordata,) and noise row ``nz`` (6,)."""
    step, filters, highpass, velocity, theta = S.step, S.filters, S.highpass, S.velocity, S.theta
    coupling, joint_theta, joint_cov, cov, rhs = S.coupling, S.joint_theta, S.joint_cov, S.cov, S.rhs
    work, measured, reward, bad, tank, safety = S.work, S.measured, S.reward, S.bad, S.tank, S.safety
    gate, person_params, person_state = S.gate, S.person_params, S.person_state
    dt = P[Param.dt]
    lower, upper = vectors[Vec.LOWER], vectors[Vec.UPPER]
    n = int(P[Param.n_theta])
    kind, instrumental = P[Param.estimator], P[Param.instrumental] != 0.0
    with_mass = P[Param.with_mass] != 0.0
    offset, hp = P[Param.offset] != 0.0, P[Param.highpass] != 0.0
    coupled, joint = P[Param.coupled] != 0.0, P[Param.joint] != 0.0
    n_est = int(P[Param.n_estimated])
    own = n - 2 if coupled else n  # each axis's own columns; a joint estimator's axis a: a * own + c
    n_filters = 4 if instrumental else 3
    if advance:
        step[i] += 1
    m = step[i]
    # true interaction force: minus the F/T reading rotated into the world frame
    fs0, fs1, fs2 = s[L[Lay.s_ft]], s[L[Lay.s_ft] + 1], s[L[Lay.s_ft] + 2]
    fx = -(s[L[Lay.s_xaxis]] * fs0 + s[L[Lay.s_yaxis]] * fs1 + s[L[Lay.s_zaxis]] * fs2)
    fy = -(s[L[Lay.s_xaxis] + 1] * fs0 + s[L[Lay.s_yaxis] + 1] * fs1 + s[L[Lay.s_zaxis] + 1] * fs2)
    motor0, motor1 = s[L[Lay.s_motor_1]], s[L[Lay.s_motor_2]]
    th0 = motor0 + P[Param.encoder_std] * nz[0]
    th1 = motor1 + P[Param.encoder_std] * nz[1]
    q0 = (motor0 + s[L[Lay.s_defl_1]]) + P[Param.encoder_std] * nz[2]
    q1 = (motor1 + s[L[Lay.s_defl_2]]) + P[Param.encoder_std] * nz[3]
    f0 = fx + P[Param.force_std] * nz[4]
    f1 = fy + P[Param.force_std] * nz[5]
    x0, x1 = forward_kinematics(q0, q1, P[Param.l1], P[Param.l2])
    e0, e1 = plan[m, 0] - s[L[Lay.s_pos]], plan[m, 1] - s[L[Lay.s_pos] + 1]
    power = P[Param.power_reward_weight] * (fx * s[L[Lay.s_vel]] + fy * s[L[Lay.s_vel] + 1])
    error = -((P[Param.error_cost_weight] * e0) ** 2 + (P[Param.error_cost_weight] * e1) ** 2)
    aan_error, aan_force = assist_cost(e0, e1, fx, fy, P[Param.aan_tolerance], P[Param.aan_force_scale],
                                       P[Param.aan_error_weight], P[Param.aan_force_weight])  # fmt: skip
    if not (
        math.isfinite(x0 + x1 + f0 + f1 + th0 + th1 + q0 + q1) and math.isfinite(power + error)
    ):  # a broken sample (the physics diverged): keep every state as it was, flag the arm
        bad[i] = 1
        return
    # the monitor: the first violation after a control period (the reset sample is the task's
    # start, checked against the workspace when the env is built)
    if P[Param.safety_on] != 0.0 and safety[i, 0] == 0.0 and not reset:
        code, value = check_safety(
            P[Param.safety_force], P[Param.safety_speed], P[Param.safety_r_min], P[Param.safety_r_max],
            P[Param.safety_q1_min], P[Param.safety_q1_max], P[Param.safety_q2_min],
            P[Param.safety_q2_max], P[Param.safety_energy], P[Param.passivity_filter] != 0.0,
            fx, fy, s[L[Lay.s_vel]], s[L[Lay.s_vel] + 1], s[L[Lay.s_pos]], s[L[Lay.s_pos] + 1],
            motor0 + s[L[Lay.s_defl_1]], motor1 + s[L[Lay.s_defl_2]], tank[i],
        )  # fmt: skip
        if code != 0:
            safety[i, 0], safety[i, 1], safety[i, 2] = code, value, m
    # the person reacts to the period just ended (true force, velocity, error)
    person_observe(person_params[i], person_state[i], fx, fy, s[L[Lay.s_vel]], s[L[Lay.s_vel] + 1],
                   e0, e1, plan[m, PlanCol.dir_x], plan[m, PlanCol.dir_y], advance)  # fmt: skip
    meas = measured[i]
    meas[MEAS_POSITION, 0], meas[MEAS_POSITION, 1] = x0, x1
    meas[MEAS_FORCE, 0], meas[MEAS_FORCE, 1] = f0, f1
    meas[MEAS_TORQUE, 0] = P[Param.ks_1] * (th0 - q0)
    meas[MEAS_TORQUE, 1] = P[Param.ks_2] * (th1 - q1)
    if advance:  # eq. 8 and the assist-as-needed cost from the true signals, averaged over the action
        reward[i, REWARD_POWER] += power / P[Param.n_ctrl]
        reward[i, REWARD_ERROR] += error / P[Param.n_ctrl]
        reward[i, REWARD_AAN_ERROR] += aan_error / P[Param.n_ctrl]
        reward[i, REWARD_AAN_FORCE] += aan_force / P[Param.n_ctrl]
    xs, fs = (x0, x1), (f0, f1)
    zf = filters[i]
    gated = P[Param.probe_gate] != 0.0
    if reset:  # the first sample's probe: the table's, times the plan radius's gain
        g = 1.0
        if gated:
            g, _ = probe_gains(math.sqrt(plan[m, 0] ** 2 + plan[m, 1] ** 2), 0.0, 0.0,
                               P[Param.probe_r_ref], P[Param.probe_v_lo], P[Param.probe_v_hi],
                               P[Param.probe_f_lo], P[Param.probe_f_hi])  # fmt: skip
        gate[i, 3], gate[i, 4] = g * probe[i, m, 0], g * probe[i, m, 1]
    frozen = gated and gate[i, 2] > 0.0 and not reset  # a faded probe: the estimate holds
    for a in range(2):  # both axes' filters first: a coupled regression reads the other's
        x_ref = plan[m, a]
        inputs = (x_ref - xs[a], x_ref, fs[a], gate[i, 3 + a])  # [error, reference, force, instrument]
        if reset:  # filters at rest on the first sample, estimate at zero
            for flt in range(4):
                zf[flt, a, 0] = zf[flt, a, 3] = inputs[flt]
                zf[flt, a, 1] = zf[flt, a, 2] = 0.0
            theta[i, a, :] = 0.0
            if joint and a == 0:  # one estimator for both axes: its prior mean and P(0)
                joint_theta[i, :] = 0.0
                joint_cov[i, :, :] = 0.0
                for r in range(n_est):
                    joint_theta[i, r], joint_cov[i, r, r] = vectors[Vec.THETA0, r], vectors[Vec.P0, r]
            for r in range(n if not joint else 0):
                theta[i, a, r] = vectors[Vec.THETA0, r]  # the prior's mean (0 unless the preset says)
            rhs[i, a, :] = 0.0
            cov[i, a, :, :] = 0.0
            if kind != EST_LS:
                for r in range(n):
                    cov[i, a, r, r] = vectors[Vec.P0, r]  # P(0) = diag(p0), p0 I for a scalar p0
            velocity[i, a] = 0.0
        for flt in range(n_filters):  # the probe's filter only where it is the instrument
            svf_update(svf, zf[flt, a], inputs[flt], dt)
        velocity[i, a] = zf[FILTER_REF, a, 1] - zf[FILTER_ERROR, a, 1]  # x'_f = x_ref'_f - e'_f
    for a in range(2):
        b = 1 - a  # the other axis
        if reset and hp:  # at rest on [F, e, -0(, -0)(, 1)(, e_b, -0), -p, -0(, -0)(, -p_b, -0)]
            rest = work[i, a, WORK_PHI]
            rest[:] = 0.0
            rest[0] = plan[m, a] - xs[a]
            if offset:
                rest[n - 3 if coupled else n - 1] = 1.0
            if coupled:
                rest[n - 2] = plan[m, b] - xs[b]
            highpass_rest(P, highpass[i, a, 0], fs[a])
            for c in range(n):
                highpass_rest(P, highpass[i, a, 1 + c], rest[c])
                p_rest = 0.0  # the instrument's rest: -p, and -p_b in a coupled one
                if c == 0:
                    p_rest = -gate[i, 3 + a]
                elif coupled and c == n - 2:
                    p_rest = -gate[i, 3 + b]
                highpass_rest(P, highpass[i, a, 1 + n + c], p_rest)
        # regressor [e_f, -x'_f(, -x''_f)(, 1)(, e_b,f, -x'_b,f)] and instrument
        # [-p_f, -p'_f(, -p''_f)(, 1)(, -p_b,f, -p'_b,f)]
        phi, z = work[i, a, WORK_PHI], work[i, a, WORK_Z]
        phi[0], phi[1] = zf[FILTER_ERROR, a, 0], -velocity[i, a]
        z[0], z[1] = -zf[FILTER_PROBE, a, 0], -zf[FILTER_PROBE, a, 1]
        c = 2
        if with_mass:
            phi[c] = -(zf[FILTER_REF, a, 2] - zf[FILTER_ERROR, a, 2])  # -x''_f
            z[c] = -zf[FILTER_PROBE, a, 2]
            c += 1
        if offset:
            phi[c] = 1.0
            z[c] = 1.0
            c += 1
        if coupled:  # F_a = ... + K_ab e_b - B_ab x'_b
            phi[c], phi[c + 1] = zf[FILTER_ERROR, b, 0], -velocity[i, b]
            z[c], z[c + 1] = -zf[FILTER_PROBE, b, 0], -zf[FILTER_PROBE, b, 1]
        y = zf[FILTER_FORCE, a, 0]
        if hp:  # the same high-pass on every signal of the regression
            y = highpass_update(P, highpass[i, a, 0], y)
            for c in range(n):
                phi[c] = highpass_update(P, highpass[i, a, 1 + c], phi[c])
                z[c] = highpass_update(P, highpass[i, a, 1 + n + c], z[c])
        inst = z if instrumental else phi
        if joint:  # axis a's equation in the joint layout; forgetting once per sample (axis x)
            jphi, jz = work[i, a, WORK_JPHI], work[i, a, WORK_JZ]
            jphi[:] = 0.0
            jz[:] = 0.0
            for c in range(n):
                r = a * own + c if c < own else 2 * own + c - own
                jphi[r], jz[r] = phi[c], inst[c]
            lam_a = P[Param.lam] if a == 0 else 1.0
            if frozen:
                pass
            elif kind == EST_RLS:
                iv_update(joint_theta[i], joint_cov[i], jphi, jz, n_est, y, lam_a, work[i, a])
            else:
                robust_update(joint_theta[i], joint_cov[i], jphi, jz, n_est, y, lam_a,
                              P[Param.excitation], P[Param.trace_max], lower, upper, not instrumental,
                              work[i, a])  # fmt: skip
        elif frozen:  # filters ran; estimate and covariance stay
            pass
        elif kind == EST_LS:
            ls_update(theta[i, a], cov[i, a], rhs[i, a], phi[0], phi[1], y)
        elif kind == EST_RLS:
            iv_update(theta[i, a], cov[i, a], phi, inst, n, y, P[Param.lam], work[i, a])
        else:
            robust_update(theta[i, a], cov[i, a], phi, inst, n, y, P[Param.lam], P[Param.excitation],
                          P[Param.trace_max], lower, upper, not instrumental, work[i, a])  # fmt: skip
        if coupled and not joint:
            coupling[i, a, 0], coupling[i, a, 1] = theta[i, a, n - 2], theta[i, a, n - 1]
    if joint:  # each axis's view of the joint estimate: [own columns, K_xy, B_xy]
        for a in range(2):
            for c in range(n):
                theta[i, a, c] = joint_theta[i, a * own + c if c < own else 2 * own + c - own]
            coupling[i, a, 0], coupling[i, a, 1] = joint_theta[i, 2 * own], joint_theta[i, 2 * own + 1]
    if gated:  # the coming row's gain and the freeze, from this sample (controllers.probe)
        g_geo, g_safe = probe_gains(
            math.sqrt(plan[m + 1, 0] ** 2 + plan[m + 1, 1] ** 2),
            math.sqrt(velocity[i, 0] ** 2 + velocity[i, 1] ** 2), math.sqrt(f0 * f0 + f1 * f1),
            P[Param.probe_r_ref], P[Param.probe_v_lo], P[Param.probe_v_hi], P[Param.probe_f_lo],
            P[Param.probe_f_hi],
        )  # fmt: skip
        gate[i, 0], gate[i, 1] = g_geo, g_safe
        if g_safe < 1.0:
            gate[i, 2] = P[Param.probe_freeze]
        elif gate[i, 2] > 0.0:
            gate[i, 2] -= 1.0


# ================================================================ one compiled call per action
#: The ``info`` fields the compiled action writes per arm, declared once: (key, shape). The
#: row of an arm in the info buffer (N, :data:`INFO_SIZE`) holds them in this order, flat;
#: :func:`rehab_env.env.infos_from_buffer` turns rows into the env's ``info`` dicts.
INFO_FIELDS: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("time", ()),
    ("reward_power", ()),
    ("reward_error", ()),
    ("reward_aan_error", ()),
    ("reward_aan_force", ()),
    ("human_stiffness", (2,)),
    ("human_damping", (2,)),
    ("human_stiffness_matrix", (2, 2)),
    ("human_damping_matrix", (2, 2)),
    ("estimated_stiffness", (2,)),
    ("estimated_damping", (2,)),
    ("estimated_stiffness_matrix", (2, 2)),
    ("estimated_damping_matrix", (2, 2)),
    ("robot_stiffness", (2,)),
    ("requested_stiffness", (2,)),
    ("tracking_error", (2,)),
    ("interaction_force", (2,)),
    ("handle_velocity", (2,)),
    ("joint_torque", (2,)),
    ("energy_margin", ()),
    ("spastic_damping", ()),
    ("slack", ()),
    ("fatigue", ()),
    ("learned_command", ()),
    ("person_work", ()),
    ("robot_work", ()),
    ("person_work_positive", ()),
    ("robot_work_positive", ()),
    ("task_error_integral", ()),
    ("voluntary_force", (2,)),
    ("person_work_fraction", ()),
    ("mean_voluntary_effort", ()),
)
INFO_OFFSETS = np.cumsum([0] + [int(np.prod(shape)) for _, shape in INFO_FIELDS])
INFO_SIZE = int(INFO_OFFSETS[-1])
#: Offsets of the info fields in an arm's info row: ``Info.time`` (numba reads them as constants).
Info = IntEnum("Info", [(key, int(o)) for (key, _), o in zip(INFO_FIELDS, INFO_OFFSETS[:-1], strict=True)])  # type: ignore[misc]
#: The person-state scalars of the info, in :data:`INFO_FIELDS` order: their PersonVar columns.
_INFO_PERSON = ("extra_damping", "slack", "fatigue", "learned_command", "work_person", "work_robot",
                "work_person_positive", "work_robot_positive", "error_integral")  # fmt: skip
INFO_PERSON_COLUMNS = np.array([int(PersonVar[name]) for name in _INFO_PERSON], dtype=np.int64)


@jit
def observe_arm(P, L, S, plan, person, sensordata, total_time, obs, info, i):
    """controllers.observation.build_observation of arm ``i`` (as rehab_env.env.chain_observation
    reads the chain state) into ``obs[i]`` (float32), and its info fields (:data:`INFO_FIELDS`)
    into ``info[i]``; ``sensordata`` (nsensordata,) is the arm's, after its last control step."""
    measured, velocity, stiffness, requested = S.measured, S.velocity, S.stiffness, S.requested
    theta, coupling, tank, reward = S.theta, S.coupling, S.tank, S.reward
    step, person_state = S.step, S.person_state
    m, dt, s = step[i], P[Param.dt], sensordata
    o = obs[i]
    x0, x1 = measured[i, MEAS_POSITION, 0], measured[i, MEAS_POSITION, 1]
    o[0], o[1] = x0, x1
    o[2], o[3] = velocity[i, 0], velocity[i, 1]
    o[4], o[5] = plan[m, 0], plan[m, 1]
    o[6], o[7] = plan[m, 2], plan[m, 3]
    o[8], o[9] = plan[m, 0] - x0, plan[m, 1] - x1
    o[10], o[11] = measured[i, MEAS_FORCE, 0], measured[i, MEAS_FORCE, 1]
    o[12] = min(m * dt / total_time, 1.0)
    o[13], o[14] = stiffness[i, 0], stiffness[i, 1]
    o[15], o[16] = theta[i, 0, 0], theta[i, 1, 0]
    o[17], o[18] = theta[i, 0, 1], theta[i, 1, 1]
    v = info[i]
    v[Info.time] = m * dt
    v[Info.reward_power], v[Info.reward_error] = reward[i, REWARD_POWER], reward[i, REWARD_ERROR]
    v[Info.reward_aan_error] = reward[i, REWARD_AAN_ERROR]
    v[Info.reward_aan_force] = reward[i, REWARD_AAN_FORCE]
    row = person[i, m]  # the controls (a - b, d - b, b): the diagonals are a = (a - b) + b
    kxy, bxy = row[Col.k_xy], row[Col.b_xy]
    k0, k1, b0, b1 = row[Col.k_x] + kxy, row[Col.k_y] + kxy, row[Col.b_x] + bxy, row[Col.b_y] + bxy
    v[Info.human_stiffness], v[Info.human_stiffness + 1] = k0, k1
    v[Info.human_damping], v[Info.human_damping + 1] = b0, b1
    at, bt = Info.human_stiffness_matrix, Info.human_damping_matrix  # [[a, b], [b, d]], row-major
    v[at], v[at + 1], v[at + 2], v[at + 3] = k0, kxy, kxy, k1
    v[bt], v[bt + 1], v[bt + 2], v[bt + 3] = b0, bxy, bxy, b1
    v[Info.estimated_stiffness], v[Info.estimated_stiffness + 1] = theta[i, 0, 0], theta[i, 1, 0]
    v[Info.estimated_damping], v[Info.estimated_damping + 1] = theta[i, 0, 1], theta[i, 1, 1]
    # the estimate's off-diagonal, symmetrised: the mean of axis x's K_xy and axis y's K_yx
    # (controllers.identification.estimated_matrix); 0 for a diagonal estimator
    k_off = 0.5 * (coupling[i, 0, 0] + coupling[i, 1, 0])
    b_off = 0.5 * (coupling[i, 0, 1] + coupling[i, 1, 1])
    at, bt = Info.estimated_stiffness_matrix, Info.estimated_damping_matrix
    v[at], v[at + 1], v[at + 2], v[at + 3] = theta[i, 0, 0], k_off, k_off, theta[i, 1, 0]
    v[bt], v[bt + 1], v[bt + 2], v[bt + 3] = theta[i, 0, 1], b_off, b_off, theta[i, 1, 1]
    v[Info.robot_stiffness], v[Info.robot_stiffness + 1] = stiffness[i, 0], stiffness[i, 1]
    v[Info.requested_stiffness], v[Info.requested_stiffness + 1] = requested[i, 0], requested[i, 1]
    # the true signals (rehab_env.hotpath.true_signals)
    px, py = s[L[Lay.s_pos]], s[L[Lay.s_pos] + 1]
    v[Info.tracking_error], v[Info.tracking_error + 1] = plan[m, 0] - px, plan[m, 1] - py
    fs0, fs1, fs2 = s[L[Lay.s_ft]], s[L[Lay.s_ft] + 1], s[L[Lay.s_ft] + 2]
    v[Info.interaction_force] = -(s[L[Lay.s_xaxis]] * fs0 + s[L[Lay.s_yaxis]] * fs1 + s[L[Lay.s_zaxis]] * fs2)
    v[Info.interaction_force + 1] = -(
        s[L[Lay.s_xaxis] + 1] * fs0 + s[L[Lay.s_yaxis] + 1] * fs1 + s[L[Lay.s_zaxis] + 1] * fs2
    )
    v[Info.handle_velocity], v[Info.handle_velocity + 1] = s[L[Lay.s_vel]], s[L[Lay.s_vel] + 1]
    v[Info.joint_torque] = -P[Param.ks_1] * s[L[Lay.s_defl_1]]
    v[Info.joint_torque + 1] = -P[Param.ks_2] * s[L[Lay.s_defl_2]]
    v[Info.energy_margin] = tank[i]
    ps = person_state[i]
    for c in range(INFO_PERSON_COLUMNS.shape[0]):
        v[Info.spastic_damping + c] = ps[INFO_PERSON_COLUMNS[c]]
    v[Info.voluntary_force], v[Info.voluntary_force + 1] = ps[PersonVar.force_x], ps[PersonVar.force_y]
    p_pos, r_pos = ps[PersonVar.work_person_positive], ps[PersonVar.work_robot_positive]
    v[Info.person_work_fraction] = work_share(p_pos, r_pos)
    duration = ps[PersonVar.duration]
    v[Info.mean_voluntary_effort] = ps[PersonVar.effort_integral] / duration if duration > 0 else 0.0


@jit
def action_arm(P, vectors, L, svf, S, plan, person, probe, noise, pointers, dims, n_sub, k_min, k_max,
               actions, i):  # fmt: skip
    """rehab_env.reference.ReferenceEpisode.control_step, ``n_ctrl`` times: one agent step of arm
    ``i`` of the state record ``S`` (:class:`StateRecord`), physics included: K_r requested from
    ``actions[i]`` (controllers.stiffness), then per control step :func:`command_arm`, ``n_sub``
    calls of MuJoCo's ``mj_step`` on the arm's MjModel and MjData (``pointers[i]``,
    :class:`rehab_env.mjc.ArmPointers`) and :func:`sense_arm` with noise row ``noise[i, j]``."""
    S.requested[i, 0] = stiffness_of_action(actions[i, 0], k_min, k_max)
    S.requested[i, 1] = stiffness_of_action(actions[i, 1], k_min, k_max)
    S.reward[i, :] = 0.0
    nu, na, ns = dims
    ctrl = doubles(pointers[i, PTR_CTRL], nu)
    act = doubles(pointers[i, PTR_ACT], na)
    s = doubles(pointers[i, PTR_SENSOR], ns)
    for j in range(int(P[Param.n_ctrl])):
        command_arm(P, L, S, plan, person, probe, act, ctrl, i)
        step_physics(pointers[i, PTR_MODEL], pointers[i, PTR_DATA], n_sub)
        sense_arm(P, vectors, L, svf, S, s, noise[i, j], plan, probe, True, False, i)
    return s


@jit
def run_actions(P, vectors, L, svf, S, plan, person, probe, noise, pointers, dims, n_sub, k_min, k_max,
                actions, total_time, rows, obs, info):  # fmt: skip
    """rehab_env.reference.ReferenceEpisode.control_step for one agent step of each arm in
    ``rows``, one after another (:func:`action_arm`), then its observation and info
    (:func:`observe_arm`); ``S`` the state record (:class:`StateRecord`). The single env's
    call (``rows`` = [0])."""
    for k in range(rows.shape[0]):
        i = rows[k]
        s = action_arm(P, vectors, L, svf, S, plan, person, probe, noise, pointers, dims, n_sub, k_min, k_max,
                       actions, i)  # fmt: skip
        observe_arm(P, L, S, plan, person, s, total_time, obs, info, i)


@numba.njit(cache=True, nogil=True, parallel=True)
def run_actions_parallel(P, vectors, L, svf, S, plan, person, probe, noise, pointers, dims, n_sub, k_min,
                         k_max, actions, total_time, rows, obs, info):  # fmt: skip
    """rehab_env.reference.ReferenceEpisode.control_step as :func:`run_actions`, the arms shared
    out over numba's threads (``prange``; each arm's numbers do not depend on the others').
    The same body as :func:`run_actions` but for ``prange``: one Python function compiled
    both ways would share one on-disk cache entry (numba keys it by function and signature,
    not by ``parallel``)."""
    for k in numba.prange(rows.shape[0]):
        i = rows[k]
        s = action_arm(P, vectors, L, svf, S, plan, person, probe, noise, pointers, dims, n_sub, k_min, k_max,
                       actions, i)  # fmt: skip
        observe_arm(P, L, S, plan, person, s, total_time, obs, info, i)


@jit
def observe(P, L, S, plan, person, sensordata, total_time, rows, obs, info):
    """controllers.observation.build_observation as :func:`observe_arm`, for the arms ``rows``
    of the state record ``S`` (:class:`StateRecord`), from their sensordata (N, nsensordata):
    after a reset, or after physics stepped outside the compiled action (the Python loops)."""
    for k in range(rows.shape[0]):
        i = rows[k]
        observe_arm(P, L, S, plan, person, sensordata[i], total_time, obs, info, i)
