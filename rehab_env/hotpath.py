"""The environment's hot path: the paper's control chain compiled with numba, for N arms.

Each control step of :class:`~rehab_env.env.RehabArmEnv` (and of
:class:`~rehab_env.vector.BatchedRehabArm`) is two compiled calls around MuJoCo::

    command   passivity filter -> admittance filter -> workspace clamp -> inverse
              kinematics -> deflection compensation -> motor set-point rates, and the
              person's actuator controls for the coming control period
    physics   mj_step(nstep) for one arm, mujoco.rollout for a batch
    sense     noisy encoders and F/T sensor -> state-variable filters -> LS / RLS / FFRLS
              update of [K_h, B_h] per axis; eq. 8's reward terms from the true signals

The equations are those of ``controllers/`` (plain numpy), which stays the reference:
each function here is tested against its numpy counterpart and a whole episode against
the numpy chain (``tests/test_hotpath.py``). Parameters are read from the reference
objects (:meth:`CompiledChain.__init__`), so they are defined once.

All state has a leading arm axis (:class:`ChainState`): one arm and a batch run the same
compiled code, the single environment being a batch of one. The plan and the person are
tables on the control grid ``t_m = m dt`` (evaluated once per episode, vectorised), so a
control step only indexes them. Units SI throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numba
import numpy as np
from numpy.typing import NDArray

from controllers.admittance import AdmittanceFilter
from controllers.identification import HandImpedanceIdentifier
from controllers.joint_control import DeflectionCompensator
from controllers.passivity import StiffnessRateLimiter

Array = NDArray[np.float64]
jit = numba.njit(cache=True, nogil=True)

# ---------------------------------------------------------------- parameter vector P
PARAMS = (
    "dt",  # control period (s)
    "n_ctrl",  # control steps per action (reward average)
    "mass_x",  # admittance M_r (kg)
    "mass_y",
    "damping_x",  # admittance B_r (N s/m)
    "damping_y",
    "r_min",  # workspace clamp radii (m)
    "r_max",
    "l1",  # link lengths (m)
    "l2",
    "elbow",  # IK branch, +1 or -1
    "ks_1",  # joint spring stiffness K_s (N m/rad)
    "ks_2",
    "comp_alpha",  # deflection-compensation low-pass gain per step
    "speed_1",  # motor set-point speed limits (rad/s)
    "speed_2",
    "enforce",  # passivity filter on (1) or accounting only (0)
    "tank_damping",  # B_r that fills the energy tank (N s/m)
    "growth",  # rate bound exp(2 alpha dt)
    "tank_max",  # tank capacity (J)
    "a1",  # eq. 8 weights
    "a2",
    "encoder_std",  # sensor noise (rad, N)
    "force_std",
    "estimator",  # 0 LS, 1 RLS/FFRLS (eq. 7), 2 robust FFRLS
    "lam",  # forgetting factor
    "p0",  # initial covariance P(0) = p0 I
    "excitation",  # robust: gate on |phi|^2
    "trace_max",  # robust: bound on trace(P)
    "lower_k",  # robust: projection bounds on [K, B]
    "lower_b",
    "upper_k",
    "upper_b",
    "n_theta",  # parameters per axis: [K, B(, M)(, F0)]
    "with_mass",  # 1: the regressor has the -x'' column
    "offset",  # 1: the regressor has the constant column
    "instrumental",  # 1: recursive IV with the probe's regressor as instrument
    "highpass",  # 1: every regression signal high-passed (biquad below)
    "hp_b0",  # high-pass coefficients (controllers.estimation.highpass_coefficients)
    "hp_b1",
    "hp_b2",
    "hp_a1",
    "hp_a2",
    "lower_2",  # robust: projection bounds on the third and fourth parameter
    "lower_3",
    "upper_2",
    "upper_3",
    "p0_1",  # initial covariance of the second to fourth parameter (P(0) = diag(p0, p0_1, ...))
    "p0_2",
    "p0_3",
    "theta0_0",  # initial estimate (the prior's mean) of each parameter
    "theta0_1",
    "theta0_2",
    "theta0_3",
)
(
    DT,
    N_CTRL,
    MASS_X,
    MASS_Y,
    DAMPING_X,
    DAMPING_Y,
    R_MIN,
    R_MAX,
    L1,
    L2,
    ELBOW,
    KS_1,
    KS_2,
    COMP_ALPHA,
    SPEED_1,
    SPEED_2,
    ENFORCE,
    TANK_DAMPING,
    GROWTH,
    TANK_MAX,
    A1,
    A2,
    ENCODER_STD,
    FORCE_STD,
    ESTIMATOR,
    LAM,
    P0,
    EXCITATION,
    TRACE_MAX,
    LOWER_K,
    LOWER_B,
    UPPER_K,
    UPPER_B,
    N_THETA,
    WITH_MASS,
    OFFSET,
    INSTRUMENTAL,
    HIGHPASS,
    HP_B0,
    HP_B1,
    HP_B2,
    HP_A1,
    HP_A2,
    LOWER_2,
    LOWER_3,
    UPPER_2,
    UPPER_3,
    P0_1,
    P0_2,
    P0_3,
    THETA0_0,
    THETA0_1,
    THETA0_2,
    THETA0_3,
) = range(len(PARAMS))
#: Most parameters per axis the compiled estimators hold: [K, B, M, F0].
N_THETA_MAX = 4
EST_LS, EST_RLS, EST_ROBUST = 0, 1, 2

# ---------------------------------------------------------------- layout vector L (ints)
LAYOUT = (
    "s_motor_1",  # sensordata addresses
    "s_motor_2",
    "s_defl_1",
    "s_defl_2",
    "s_ft",  # 3: F/T force, site frame
    "s_pos",  # 3: handle position
    "s_vel",  # 3: handle velocity
    "s_xaxis",  # 3 each: handle frame axes in the world
    "s_yaxis",
    "s_zaxis",
    "c_servo_1",  # ctrl indices
    "c_servo_2",
    "c_hand_k_x",
    "c_hand_k_y",
    "c_hand_b_x",
    "c_hand_b_y",
    "c_hand_f_x",
    "c_hand_f_y",
    "a_servo_1",  # act indices (the servo set-points)
    "a_servo_2",
)
(
    S_MOTOR_1,
    S_MOTOR_2,
    S_DEFL_1,
    S_DEFL_2,
    S_FT,
    S_POS,
    S_VEL,
    S_XAXIS,
    S_YAXIS,
    S_ZAXIS,
    C_SERVO_1,
    C_SERVO_2,
    C_HAND_K_X,
    C_HAND_K_Y,
    C_HAND_B_X,
    C_HAND_B_Y,
    C_HAND_F_X,
    C_HAND_F_Y,
    A_SERVO_1,
    A_SERVO_2,
) = range(len(LAYOUT))

#: Columns of the plan table (M, 4) and of the person table (N, M, 6).
PLAN_COLUMNS = ("x_d", "y_d", "vx_d", "vy_d")
PERSON_COLUMNS = ("k_x", "k_y", "b_x", "b_y", "f_x", "f_y")  # f = K_h x_h + f_effort
#: Standard normals drawn per arm and control step: encoders theta (2), q (2), force (2).
NOISE_PER_STEP = 6
#: Rows of ``ChainState.measured``.
MEAS_POSITION, MEAS_FORCE, MEAS_TORQUE = 0, 1, 2
#: Rows of ``ChainState.filters``: the error, reference, force and probe state-variable filters.
FILTER_ERROR, FILTER_REF, FILTER_FORCE, FILTER_PROBE = 0, 1, 2, 3
#: Rows of ``ChainState.work`` (per arm and axis): regressor phi, instrument z, and the
#: update's scratch P z, phi^T P and gain.
WORK_PHI, WORK_Z, WORK_PZ, WORK_PHIP, WORK_GAIN = 0, 1, 2, 3, 4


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
        highpass: high-pass states [s1, s2] of the regression signals [F, phi_0..3, z_0..3]
            per axis, (N, 2, 9, 2).
        velocity: filtered handle velocity (m/s), (N, 2).
        theta: estimate [K_h, B_h(, M_h)(, F0)] per axis, (N, 2, 4) (the first ``n_theta``
            columns are used).
        cov: RLS / IV matrix P, or LS's sum of phi phi^T, (N, 2, 4, 4). rhs: LS's sum of
            phi y, (N, 2, 4).
        work: the last regressor, instrument and the update's scratch, (N, 2, 5, 4).
        measured: noisy handle position (m), interaction force (N), joint torque (N m),
            (N, 3, 2).
        reward: running eq. 8 terms [power, error] of the current action, (N, 2).
        step: control-grid index m of each arm (t = m dt), (N,).
        bad: 1 once a sensor read was not finite in this episode (that sample changed
            nothing: measurement, reward, filters and estimate kept their values), (N,).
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
    cov: Array
    rhs: Array
    work: Array
    measured: Array
    reward: Array
    step: NDArray[np.int64]
    bad: NDArray[np.int64]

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
            cov=np.zeros((n, 2, N_THETA_MAX, N_THETA_MAX)),
            rhs=np.zeros((n, 2, N_THETA_MAX)),
            work=np.zeros((n, 2, 5, N_THETA_MAX)),
            measured=np.zeros((n, 3, 2)),
            reward=np.zeros((n, 2)),
            step=np.zeros(n, dtype=np.int64),
            bad=np.zeros(n, dtype=np.int64),
        )

    def copy_row(self, i: int, other: ChainState, j: int = 0) -> None:
        """Row ``i`` of this state becomes row ``j`` of ``other``."""
        for f in fields(self):
            getattr(self, f.name)[i] = getattr(other, f.name)[j]


class CompiledChain:
    """Parameters of the compiled chain, read from the numpy reference objects.

    Args:
        plant: the :class:`~rehab_env.plant.RehabPlant` (sensor and actuator layout, links,
            springs, speed limits).
        dt: control period (s). n_ctrl: control steps per action.
        admittance, compensator, limiter, identifier: the reference objects of
            ``controllers/`` whose parameters the compiled code uses.
        r_min, r_max: workspace clamp (m). elbow: IK branch.
        enforce_passivity: apply the passivity filter (else account only).
        a1, a2: eq. 8 weights. encoder_std (rad), force_std (N): sensor noise.
    """

    def __init__(
        self,
        plant,
        dt: float,
        n_ctrl: int,
        admittance: AdmittanceFilter,
        compensator: DeflectionCompensator,
        limiter: StiffnessRateLimiter,
        identifier: HandImpedanceIdentifier,
        r_min: float,
        r_max: float,
        elbow: int,
        enforce_passivity: bool,
        a1: float,
        a2: float,
        encoder_std: float,
        force_std: float,
    ) -> None:
        n = identifier.n_params
        est = identifier.estimator
        config = getattr(est, "config", None)
        if config is None:
            if n != 2:
                raise ValueError(
                    "the compiled LS estimates [K, B] only; use an RLS / FFRLS preset for the mass "
                    "or offset columns"
                )
            kind, lam, exc, trace, lower, upper = EST_LS, 1.0, 0.0, np.inf, None, None
            p0 = (1.0,) * N_THETA_MAX
        else:
            kind = EST_ROBUST if config.preset == "robust" else EST_RLS
            lam, p0, exc, trace = config.lam, config.p0, config.excitation_threshold, config.trace_max
            p0 = tuple(np.broadcast_to(np.asarray(p0, dtype=float), (n,))) + (1.0,) * (N_THETA_MAX - n)
            lower, upper = config.lower, config.upper
        lower = (-np.inf,) * N_THETA_MAX if lower is None else tuple(lower) + (-np.inf,) * (N_THETA_MAX - n)
        upper = (np.inf,) * N_THETA_MAX if upper is None else tuple(upper) + (np.inf,) * (N_THETA_MAX - n)
        hp = identifier.highpass
        b0, b1, b2, a1_, a2_ = (0.0,) * 5 if hp is None else hp.coefficients
        values = {
            "dt": dt,
            "n_ctrl": n_ctrl,
            "mass_x": admittance.mass[0],
            "mass_y": admittance.mass[1],
            "damping_x": admittance.damping[0],
            "damping_y": admittance.damping[1],
            "r_min": r_min,
            "r_max": r_max,
            "l1": plant.link_lengths[0],
            "l2": plant.link_lengths[1],
            "elbow": elbow,
            "ks_1": compensator.spring_stiffness[0],
            "ks_2": compensator.spring_stiffness[1],
            "comp_alpha": compensator.alpha,
            "speed_1": plant.speed_limit[0],
            "speed_2": plant.speed_limit[1],
            "enforce": float(enforce_passivity),
            "tank_damping": limiter.damping,
            "growth": limiter.growth,
            "tank_max": limiter.tank_max,
            "a1": a1,
            "a2": a2,
            "encoder_std": encoder_std,
            "force_std": force_std,
            "estimator": kind,
            "lam": lam,
            "p0": p0[0],
            "p0_1": p0[1],
            "p0_2": p0[2],
            "p0_3": p0[3],
            **{f"theta0_{r}": (identifier.theta0[r] if r < n else 0.0) for r in range(N_THETA_MAX)},
            "excitation": exc,
            "trace_max": trace,
            "lower_k": lower[0],
            "lower_b": lower[1],
            "upper_k": upper[0],
            "upper_b": upper[1],
            "n_theta": n,
            "with_mass": float(identifier.with_mass),
            "offset": float(identifier.offset),
            "instrumental": float(identifier.instrumental),
            "highpass": float(hp is not None),
            "hp_b0": b0,
            "hp_b1": b1,
            "hp_b2": b2,
            "hp_a1": a1_,
            "hp_a2": a2_,
            "lower_2": lower[2],
            "lower_3": lower[3],
            "upper_2": upper[2],
            "upper_3": upper[3],
        }
        self.params = np.array([float(values[name]) for name in PARAMS])
        f = identifier.error_filter
        self.svf = np.column_stack([f.Ad, f.G0, f.G1])  # (3, 5): z' = Ad z + G0 u + G1 slope
        self.layout = plant_layout(plant)
        self.signal_columns = signal_columns(self.layout)  # for true_signals
        self.tank_initial, self.dt, self.n_ctrl = limiter.tank_initial, float(dt), int(n_ctrl)
        self.n_theta = n

    def set(self, **values: float) -> None:
        """Change parameters by their ``PARAMS`` name (takes effect at the next call)."""
        for name, value in values.items():
            if name not in PARAMS:
                raise ValueError(f"unknown chain parameter {name!r}; names are {PARAMS}")
            self.params[PARAMS.index(name)] = float(value)

    def reset_rows(self, state: ChainState, rows: NDArray[np.int64], stiffness: float) -> None:
        """Arms ``rows`` start at rest with K_r = ``stiffness`` (N/m); call :meth:`sense`
        with ``reset=True`` next to start their identification on the first sample."""
        for f in fields(state):
            getattr(state, f.name)[rows] = 0
        state.stiffness[rows] = stiffness
        state.requested[rows] = stiffness
        state.tank[rows] = self.tank_initial

    def bind(self, state: ChainState) -> BoundChain:
        """The kernels with this chain's parameters and ``state``'s arrays bound once (the
        hot loop then passes only what changes)."""
        return BoundChain(self, state)


class BoundChain:
    """:class:`CompiledChain` bound to one :class:`ChainState` (whose arrays are updated in
    place, never rebound; the parameter vector too)."""

    def __init__(self, chain: CompiledChain, st: ChainState) -> None:
        self._command = (chain.params, chain.layout, st.dx, st.dv, st.torque, st.stiffness,
                         st.requested, st.tank, st.measured, st.step)  # fmt: skip
        self._sense = (chain.params, chain.layout, chain.svf)
        self._state = (st.step, st.filters, st.highpass, st.velocity, st.theta, st.cov, st.rhs,
                       st.work, st.measured, st.reward, st.bad)  # fmt: skip

    def command(self, plan: Array, person: Array, probe: Array, act: Array, ctrl: Array) -> None:
        """Write the controls for the coming control period into ``ctrl`` (N, nu); ``probe``
        (N, M, 2) is the excitation added to the reference (m)."""
        command(*self._command, plan, person, probe, act, ctrl)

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
        sense(*self._sense, sensordata, noise, j, plan, probe, *self._state, advance, reset)


@dataclass(frozen=True)
class TrueSignals:
    """Ground truth from the simulation's sensors for N arms, each (N, 2), SI units."""

    position: Array  # handle position (m)
    velocity: Array  # handle velocity (m/s)
    force: Array  # the person's force on the handle, world frame (N)
    joint_torque: Array  # spring torques K_s (theta - q) (N m)


def signal_columns(layout: NDArray[np.int64]) -> NDArray[np.int64]:
    """sensordata columns gathered by :func:`true_signals`: handle position (2), velocity (2),
    F/T force (3), handle x, y, z axes' world x-y (6), spring deflections (2)."""
    adr = {name: int(layout[LAYOUT.index(name)]) for name in LAYOUT if name.startswith("s_")}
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


def plant_layout(plant) -> NDArray[np.int64]:
    """Sensor addresses, actuator and activation indices of the plant's model, as ``LAYOUT``."""
    m = plant.model

    def adr(name: str) -> int:
        return int(m.sensor_adr[m.sensor(name).id])

    values = {
        "s_motor_1": adr("motor_1_pos"),
        "s_motor_2": adr("motor_2_pos"),
        "s_defl_1": adr("defl_1_pos"),
        "s_defl_2": adr("defl_2_pos"),
        "s_ft": adr("ft_force"),
        "s_pos": adr("handle_pos"),
        "s_vel": adr("handle_vel"),
        "s_xaxis": adr("handle_xaxis"),
        "s_yaxis": adr("handle_yaxis"),
        "s_zaxis": adr("handle_zaxis"),
        "c_servo_1": plant._act_servo[0],
        "c_servo_2": plant._act_servo[1],
        "c_hand_k_x": plant._act_hand_stiffness[0],
        "c_hand_k_y": plant._act_hand_stiffness[1],
        "c_hand_b_x": plant._act_hand_damping[0],
        "c_hand_b_y": plant._act_hand_damping[1],
        "c_hand_f_x": plant._act_hand_force[0],
        "c_hand_f_y": plant._act_hand_force[1],
        "a_servo_1": plant._act_state[0],
        "a_servo_2": plant._act_state[1],
    }
    return np.array([int(values[name]) for name in LAYOUT], dtype=np.int64)


# ================================================================ compiled pieces
# Each mirrors a function of controllers/ (named in its docstring) on scalars.


@jit
def limit_stiffness(P, k_req, k_cur, dx, dv, tank):
    """controllers.passivity.StiffnessRateLimiter.__call__ for one arm: (k_x, k_y, tank)."""
    tank = min(tank + P[TANK_DAMPING] * (dv[0] ** 2 + dv[1] ** 2) * P[DT], P[TANK_MAX])
    enforce = P[ENFORCE] != 0.0
    k0 = min(k_req[0], k_cur[0] * P[GROWTH]) if enforce else k_req[0]
    k1 = min(k_req[1], k_cur[1] * P[GROWTH]) if enforce else k_req[1]
    rise0, rise1 = max(k0 - k_cur[0], 0.0), max(k1 - k_cur[1], 0.0)
    total = 0.5 * rise0 * dx[0] ** 2 + 0.5 * rise1 * dx[1] ** 2
    if enforce:
        budget = max(tank, 0.0)
        if total > budget:  # pay what the tank can: cut the rises, keep any decrease
            scale = budget / total
            k0 = min(k0, k_cur[0]) + rise0 * scale
            k1 = min(k1, k_cur[1]) + rise1 * scale
            total = budget
    return k0, k1, tank - total


@jit
def admittance_step(m, b, k, dt, dx, dv, f):
    """controllers.admittance.admittance_step on one axis (implicit Euler): (dx, dv)."""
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
    y = P[HP_B0] * u + s[0]
    s[0] = P[HP_B1] * u - P[HP_A1] * y + s[1]
    s[1] = P[HP_B2] * u - P[HP_A2] * y
    return y


@jit
def highpass_rest(P, s, u):
    """controllers.estimation.HighPassFilter.reset: at rest on a constant input u."""
    s[0] = (P[HP_B1] + P[HP_B2]) * u
    s[1] = P[HP_B2] * u


@jit
def pinv_solve_sym2(a, b, c, r0, r1):
    """pinv([[a, b], [b, c]]) @ (r0, r1) for a symmetric 2x2 matrix, with numpy.linalg.pinv's
    cut-off (eigenvalues below 1e-15 times the largest are dropped)."""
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


# ================================================================ the two kernels


@jit
def command(P, L, dx, dv, torque, stiffness, requested, tank, measured, step, plan, person, probe, act, ctrl):
    """The chain of Fig. 3 for every arm; writes ctrl (N, nu). See module docstring."""
    dt = P[DT]
    for i in range(dx.shape[0]):
        m = step[i]
        k0, k1, tank[i] = limit_stiffness(P, requested[i], stiffness[i], dx[i], dv[i], tank[i])
        stiffness[i, 0], stiffness[i, 1] = k0, k1
        f0, f1 = measured[i, MEAS_FORCE, 0], measured[i, MEAS_FORCE, 1]
        dx[i, 0], dv[i, 0] = admittance_step(P[MASS_X], P[DAMPING_X], k0, dt, dx[i, 0], dv[i, 0], f0)
        dx[i, 1], dv[i, 1] = admittance_step(P[MASS_Y], P[DAMPING_Y], k1, dt, dx[i, 1], dv[i, 1], f1)
        # X_r = X_d(t + dt) + dx + probe(t + dt), kept inside the workspace, then IK
        x, y = clamp_to_annulus(
            plan[m + 1, 0] + dx[i, 0] + probe[i, m + 1, 0],
            plan[m + 1, 1] + dx[i, 1] + probe[i, m + 1, 1],
            P[R_MIN],
            P[R_MAX],
        )
        q1, q2 = inverse_kinematics(x, y, P[L1], P[L2], P[ELBOW])
        # theta = q_r + tau_f / K_s, tau_f low-passed; set-point rate toward it, speed-limited
        q, ks, speed = (q1, q2), (P[KS_1], P[KS_2]), (P[SPEED_1], P[SPEED_2])
        servo, setpoint = (L[C_SERVO_1], L[C_SERVO_2]), (L[A_SERVO_1], L[A_SERVO_2])
        for a in range(2):
            torque[i, a] = torque[i, a] + P[COMP_ALPHA] * (measured[i, MEAS_TORQUE, a] - torque[i, a])
            target = q[a] + torque[i, a] / ks[a]
            ctrl[i, servo[a]] = min(max((target - act[i, setpoint[a]]) / dt, -speed[a]), speed[a])
        # the person during [t_m, t_m+1]: K_h, B_h and K_h x_h + f_effort
        ctrl[i, L[C_HAND_K_X]] = person[i, m, 0]
        ctrl[i, L[C_HAND_K_Y]] = person[i, m, 1]
        ctrl[i, L[C_HAND_B_X]] = person[i, m, 2]
        ctrl[i, L[C_HAND_B_Y]] = person[i, m, 3]
        ctrl[i, L[C_HAND_F_X]] = person[i, m, 4]
        ctrl[i, L[C_HAND_F_Y]] = person[i, m, 5]


@jit
def sense(P, L, svf, sensordata, noise, j, plan, probe, step, filters, highpass, velocity, theta, cov, rhs,
          work, measured, reward, bad, advance, reset):  # fmt: skip
    """Sensors, identification and reward for every arm after the physics. See module docstring."""
    dt = P[DT]
    lower = np.array([P[LOWER_K], P[LOWER_B], P[LOWER_2], P[LOWER_3]])
    upper = np.array([P[UPPER_K], P[UPPER_B], P[UPPER_2], P[UPPER_3]])
    n = int(P[N_THETA])
    kind, instrumental, with_mass = P[ESTIMATOR], P[INSTRUMENTAL] != 0.0, P[WITH_MASS] != 0.0
    offset, hp = P[OFFSET] != 0.0, P[HIGHPASS] != 0.0
    for i in range(sensordata.shape[0]):
        if advance:
            step[i] += 1
        m = step[i]
        s, nz = sensordata[i], noise[i, j]
        # true interaction force: minus the F/T reading rotated into the world frame
        fs0, fs1, fs2 = s[L[S_FT]], s[L[S_FT] + 1], s[L[S_FT] + 2]
        fx = -(s[L[S_XAXIS]] * fs0 + s[L[S_YAXIS]] * fs1 + s[L[S_ZAXIS]] * fs2)
        fy = -(s[L[S_XAXIS] + 1] * fs0 + s[L[S_YAXIS] + 1] * fs1 + s[L[S_ZAXIS] + 1] * fs2)
        motor0, motor1 = s[L[S_MOTOR_1]], s[L[S_MOTOR_2]]
        th0 = motor0 + P[ENCODER_STD] * nz[0]
        th1 = motor1 + P[ENCODER_STD] * nz[1]
        q0 = (motor0 + s[L[S_DEFL_1]]) + P[ENCODER_STD] * nz[2]
        q1 = (motor1 + s[L[S_DEFL_2]]) + P[ENCODER_STD] * nz[3]
        f0 = fx + P[FORCE_STD] * nz[4]
        f1 = fy + P[FORCE_STD] * nz[5]
        x0, x1 = forward_kinematics(q0, q1, P[L1], P[L2])
        e0, e1 = plan[m, 0] - s[L[S_POS]], plan[m, 1] - s[L[S_POS] + 1]
        power = P[A1] * (fx * s[L[S_VEL]] + fy * s[L[S_VEL] + 1])
        error = -((P[A2] * e0) ** 2 + (P[A2] * e1) ** 2)
        if not (
            math.isfinite(x0 + x1 + f0 + f1 + th0 + th1 + q0 + q1) and math.isfinite(power + error)
        ):  # a broken sample (the physics diverged): keep every state as it was, flag the arm
            bad[i] = 1
            continue
        meas = measured[i]
        meas[MEAS_POSITION, 0], meas[MEAS_POSITION, 1] = x0, x1
        meas[MEAS_FORCE, 0], meas[MEAS_FORCE, 1] = f0, f1
        meas[MEAS_TORQUE, 0] = P[KS_1] * (th0 - q0)
        meas[MEAS_TORQUE, 1] = P[KS_2] * (th1 - q1)
        if advance:  # eq. 8 from the true signals, averaged over the action period
            reward[i, 0] += power / P[N_CTRL]
            reward[i, 1] += error / P[N_CTRL]
        xs, fs = (x0, x1), (f0, f1)
        zf = filters[i]
        for a in range(2):
            x_ref = plan[m, a]
            inputs = (x_ref - xs[a], x_ref, fs[a], probe[i, m, a])  # [error, reference, force, probe]
            if reset:  # filters at rest on the first sample, estimate at zero
                for flt in range(4):
                    zf[flt, a, 0] = zf[flt, a, 3] = inputs[flt]
                    zf[flt, a, 1] = zf[flt, a, 2] = 0.0
                theta[i, a, :] = 0.0
                for r in range(n):
                    theta[i, a, r] = P[THETA0_0 + r]  # the prior's mean (0 unless the preset says)
                rhs[i, a, :] = 0.0
                cov[i, a, :, :] = 0.0
                if kind != EST_LS:
                    cov[i, a, 0, 0] = P[P0]  # P(0) = diag(p0, p0_1, ...), p0 I for a scalar p0
                    for r in range(1, n):
                        cov[i, a, r, r] = P[P0_1 + r - 1]
                velocity[i, a] = 0.0
                if hp:  # at rest on [F, e, -0(, -0)(, 1), -p, -0(, -0)]
                    rest = work[i, a, WORK_PHI]
                    rest[:] = 0.0
                    rest[0] = inputs[0]
                    if offset:
                        rest[n - 1] = 1.0
                    highpass_rest(P, highpass[i, a, 0], inputs[2])
                    for c in range(n):
                        highpass_rest(P, highpass[i, a, 1 + c], rest[c])
                        highpass_rest(P, highpass[i, a, 1 + n + c], -inputs[3] if c == 0 else 0.0)
            for flt in range(4):
                svf_update(svf, zf[flt, a], inputs[flt], dt)
            velocity[i, a] = zf[FILTER_REF, a, 1] - zf[FILTER_ERROR, a, 1]  # x'_f = x_ref'_f - e'_f
            # regressor [e_f, -x'_f(, -x''_f)(, 1)] and instrument [-p_f, -p'_f(, -p''_f)]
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
            y = zf[FILTER_FORCE, a, 0]
            if hp:  # the same high-pass on every signal of the regression
                y = highpass_update(P, highpass[i, a, 0], y)
                for c in range(n):
                    phi[c] = highpass_update(P, highpass[i, a, 1 + c], phi[c])
                    z[c] = highpass_update(P, highpass[i, a, 1 + n + c], z[c])
            inst = z if instrumental else phi
            if kind == EST_LS:
                ls_update(theta[i, a], cov[i, a], rhs[i, a], phi[0], phi[1], y)
            elif kind == EST_RLS:
                iv_update(theta[i, a], cov[i, a], phi, inst, n, y, P[LAM], work[i, a])
            else:
                robust_update(theta[i, a], cov[i, a], phi, inst, n, y, P[LAM], P[EXCITATION], P[TRACE_MAX],
                              lower, upper, not instrumental, work[i, a])  # fmt: skip
