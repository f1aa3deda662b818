"""Gymnasium environment: choose the robot's stiffness during a rehabilitation movement."""

from __future__ import annotations

import importlib
import math
import numbers
import os
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from controllers.config import check_number, reject_unknown_keys
from controllers.identification import estimator_probe
from controllers.kinematics import reachable_annulus
from controllers.observation import OBS_SIZE, OBSERVATIONS, build_observation, lookahead_rows
from controllers.probe import ProbeConfig, probe_phases, probe_signal
from controllers.reward import RewardConfig
from controllers.safety import LIMITS, SafetyLimits
from controllers.stiffness import action_to_stiffness
from controllers.trajectory import (
    AnyTask,
    TaskDistribution,
    TaskList,
    check_in_workspace,
    check_speed,
    get_task,
    peak_speed,
)
from rehab_env.chain import ChainConfig
from rehab_env.hotpath import (
    INFO_FIELDS,
    INFO_OFFSETS,
    INFO_SIZE,
    NOISE_PER_STEP,
    PERSON_COLUMNS,
    PLAN_COLUMNS,
    REWARD_AAN_ERROR,
    REWARD_AAN_FORCE,
    REWARD_COLUMNS,
    ChainState,
    Col,
    CompiledChain,
    PersonVar,
    TrueSignals,
    person_rows,
    true_signals,
)
from rehab_env.human import (
    Human,
    HumanProfile,
    HumanState,
    PersonDistribution,
    PersonDynamics,
    PersonState,
    gallery_person,
    profile_from_participation,
    work_fraction,
)
from rehab_env.mjc import ArmPointers
from rehab_env.observation import observe_v1
from rehab_env.plant import RehabPlant, SensorNoise
from rehab_env.simulation import substeps

Array = NDArray[np.float64]
DEFAULT_PARTICIPATION = 1.0  # the paper's section 3.3 subject: high participation


@dataclass(frozen=True)
class Session:
    """Repeated trials of one person: the person's adaptive state carries over between them.

    With a session, :meth:`RehabArmEnv.reset` starts a new session (the person's state at
    its start values) on the first reset, on a seeded reset, on ``options={"human": ...}``
    or ``{"new_session": True}``, and after ``trials`` trials. Its person: the ``human``
    option, else the distribution's next draw, else, unseeded, the same person as the
    session before, else (first or seeded reset) the env's default person. Every other reset is the
    session's next trial of the same person, starting from where the last trial left the
    person (:meth:`next_trial`): the slack and the fatigue as they were, relaxed over
    ``rest`` seconds without assistance by the person's own laws (slack toward 1 with its
    time constant, fatigue by exp(-recovery rest)), and the learned command updated by the
    person's trial-to-trial learning (:class:`~rehab_env.human.Learning`, Emken et al. 2007)
    from the trial's mean tracking error along the task. ``info["trial"]`` and
    ``info["session"]`` count them (from 0).

    Attributes:
        trials: trials per session (>= 1).
        rest: rest between trials (s, >= 0).
    """

    trials: int = 30
    rest: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.trials, bool) or not isinstance(self.trials, numbers.Integral) or self.trials < 1:
            raise ValueError(f"session trials must be a positive integer, got {self.trials!r}")
        object.__setattr__(self, "trials", int(self.trials))
        check_number("session rest (s)", self.rest, minimum=0.0)

    @classmethod
    def get(cls, spec: Session | dict[str, Any] | int | None) -> Session | None:
        """A session from its dict (``{"trials": 30, "rest": 0}``) or a number of trials."""
        if spec is None or isinstance(spec, Session):
            return spec
        if isinstance(spec, dict):
            reject_unknown_keys(cls, spec, "session")
            return cls(**spec)
        if isinstance(spec, numbers.Integral) and not isinstance(spec, bool):
            return cls(trials=int(spec))
        raise ValueError(f"session must be a dict, a number of trials or None, got {spec!r}")

    def next_trial(self, profile: HumanProfile, final: Array) -> PersonState:
        """The person's state at the start of the next trial, from the ``person_state`` row
        ``final`` the last trial ended with (columns :class:`~rehab_env.hotpath.PersonVar`)."""
        info = person_info(final)
        duration = float(final[_DURATION])
        mean_error = info["task_error_integral"] / duration if duration > 0 else 0.0
        slack, fatigue = float(info["slack"]), float(info["fatigue"])
        if self.rest > 0:
            slack = 1.0 - (1.0 - slack) * math.exp(-self.rest / profile.slacking.time_constant)
            fatigue *= math.exp(-profile.fatigue.recovery * self.rest)
        command = profile.learning.next_command(
            float(info["learned_command"]), mean_error, profile.fatigue.mvc
        )
        return PersonState(
            slack=min(max(slack, 0.0), 1.0), fatigue=min(max(fatigue, 0.0), 1.0), learned_command=command
        )


class RehabArmEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Choose the robot's Cartesian stiffness K_r while a person makes a guided movement.

    The MuJoCo plant is the paper's two-link tabletop arm with series-elastic joints
    (170 N m/rad, motor PD inside MuJoCo) and a simulated person at the handle
    (:mod:`rehab_env.human`). Every control step runs the paper's chain (Fig. 3): quintic
    plan X_d -> admittance filter ``M_r dx'' + B_r dx' + K_r dx = F_h`` -> X_r = X_d + dx
    -> inverse kinematics -> deflection-compensated motor targets -> MuJoCo PD; the person's
    stiffness and damping are estimated online from the noisy sensors (eq. 9 regression).

    ## Action space
    ``Box(-1, 1, (2,), float32)``: the robot stiffness for x and y, mapped linearly onto
    ``[k_min, k_max]`` (N/m): ``K_r = k_min + (a + 1) / 2 (k_max - k_min)`` (actions are
    clipped), held for one action period ``1 / action_rate`` s.

    ## Observation space
    ``Box(-inf, inf, (19,), float32)``, SI units (see :mod:`controllers.observation`):
    handle position (m, from the link encoders) and filtered velocity (m/s), desired
    position and velocity, tracking error X_d - x (m), measured interaction force (N),
    phase t/T, current K_r (N/m), estimated K_h (N/m) and B_h (N s/m).

    ## Rewards
    ``reward="eq8"`` (the default): eq. 8 of the paper, averaged over the control steps of the
    action period, from the simulation's true signals: ``reward = reward_power + reward_error``
    with ``reward_power = a1 F_h . V`` (the person's power into the robot, W, times a1) and
    ``reward_error = -||a2 e||^2`` (e = X_d - x, m). ``a1 = power_reward_weight``,
    ``a2 = error_cost_weight``. Both terms are in ``info``.

    ``reward="assist_as_needed"``: an assist-as-needed cost (:mod:`controllers.reward`),
    averaged and sampled the same way: ``reward = reward_aan_error + reward_aan_force`` with
    ``reward_aan_error = -w_e (max(0, |e| - e_tol) / e_tol)^2`` (tracking error beyond a band
    of radius e_tol costs, error inside it nothing) and ``reward_aan_force = -w_f (|F_h| /
    F_ref)^2`` (the robot's force on the person's hand, -F_h, costs, assisting or resisting).
    Its form is the robot's error-plus-force cost of Emken, Benitez & Reinkensmeyer (JNER 4:8,
    2007), whose assistance decays unless the error demands it (a force decay in Wolbrecht et
    al., IEEE TNSRE 16(3):286, 2008); the band and the two scales are this project's
    assumptions: e_tol = 0.01 m, F_ref = 10 N, w_e = w_f = 1 by default, set by a dict such as
    ``reward={"kind": "assist_as_needed", "tolerance": 0.02, "force_weight": 0.5}`` (keys
    ``tolerance`` m, ``force_scale`` N, ``error_weight``, ``force_weight``). Whichever reward
    is the step's, all four terms are in ``info`` (the assist-as-needed ones with the dict's
    constants, also under ``{"kind": "eq8", ...}``), so one episode is read under both.

    ## Starting state
    The arm at rest on the task's start (its first waypoint), springs relaxed, the person's
    hand on the handle, the identification filters at rest, estimates at zero, K_r = k_max.

    ## Episode end
    Truncated when the task's time is up, after ``task.total_time * action_rate`` steps
    (100 by default; the registered entry point wraps the env in a ``TimeLimit`` of that
    many steps for whatever task and action rate it is made with). Terminated when the
    safety monitor stops the robot, or if the simulation produces non-finite values.

    ## Safety monitor
    On by default (``safety=False`` turns it off). Every control step it compares the true
    interaction force, handle speed, the handle's distance from the shoulder, the link angles
    and, with the passivity filter on, the energy tank with the limits of
    :class:`~controllers.safety.SafetyLimits` (40 N, 0.25 m/s after ISO 10218-1's reduced
    speed, the reachable annulus less 1 cm, no joint limits, 0 J; their sources are in
    :mod:`controllers.safety`). The first crossing ends the episode as ``terminated`` at the
    end of that action period (the chain runs on until then; a device would halt at once): a
    terminal state of the task, not a time limit, so a value function must not bootstrap
    through it. ``info["safety"]`` then names the ``limit``, the ``value`` of its first
    crossing, the ``threshold``, the ``unit`` and the ``time`` (s) of the crossing, and the
    step's reward carries ``-penalty`` (``stop_penalty``, 10 per action step left, so that
    stopping does not pay unless the rest of the episode would average below -10 per step;
    a stop in the last action period pays nothing). A task whose planned speed exceeds
    ``max_speed`` is refused when the env is built. The monitor only reads: an episode it
    does not stop is bit-identical with and without it.

    ## Arguments
    | argument | default | description |
    |---|---|---|
    | task | "reach_ac" | a ``TASKS`` preset (``centre_out_0``-``7``, ``circle``), dict, or a task object |
    | human | None | profile dict, a gallery name or a :class:`~rehab_env.human.HumanProfile`; None: p = 1 |
    | power_reward_weight | 10.0 | a1 of eq. 8 (1/W) |
    | error_cost_weight | 2.0 | a2 of eq. 8 (1/m) |
    | reward | "eq8" | the step's reward: "eq8" or "assist_as_needed", or a dict with its constants (above) |
    | k_min | 10.0 | lowest robot stiffness (N/m) |
    | k_max | 400.0 | highest robot stiffness (N/m) |
    | admittance_mass | 5.0 | M_r of the admittance filter (kg); see docs/reproduction/table3.md |
    | admittance_damping | 50.0 | B_r of the admittance filter (N s/m) |
    | physics_timestep | 0.001 | MuJoCo step (s) |
    | control_rate | 100.0 | rate of the chain and the estimator (Hz) |
    | action_rate | 10.0 | rate at which K_r is chosen (Hz) |
    | sensor_noise | None | dict or :class:`~rehab_env.plant.SensorNoise`; None: defaults |
    | estimator | "FFRLS" | a key of ``controllers.identification.ESTIMATORS``, or such a spec dict |
    | probe_amplitude | None | RMS probe added to X_r (m, :mod:`controllers.probe`); None: the estimator's |
    | filter_cutoff | 5.0 | state-variable filter cut-off (Hz) |
    | compensation_time_constant | 1.0 | deflection-compensation low-pass (s) |
    | passivity_filter | False | rate-bound and energy-tank filter on K_r (:mod:`controllers.passivity`) |
    | safety | None | the safety monitor: None its defaults, False off, a dict of its limits (below) |
    | human_distribution | None | draw a person at each reset: a ``human.DISTRIBUTIONS`` key or a dict |
    | person | None | the same as ``human`` (v1's name; give one of the two) |
    | person_distribution | None | the same as ``human_distribution`` (v1's name; give one of the two) |
    | task_distribution | None | draw a task at each reset: a ``TASK_DISTRIBUTIONS`` key or a dict |
    | observation | "v0" | the observation: "v0" (absolute, :mod:`controllers.observation`) or "v1" |
    | session | None | repeated trials of one person: a :class:`Session`, its dict, or a number of trials |
    | render_mode | None | "rgb_array" or "human" |
    | width | 480 | render width (px) |
    | height | 480 | render height (px) |
    | physics | "compiled" | "compiled" or "python": how a step runs (below); the same numbers |

    ``task``: a preset of ``controllers.trajectory.TASKS`` (the paper's "reach_ac" and
    "identification", the centre-out reaches "centre_out_0" ... "centre_out_7", "circle"),
    a dict (:func:`~controllers.trajectory.get_task`: a Task's fields, ``"kind": "circle"``
    and a :class:`~controllers.trajectory.Circle`'s, or ``"kind": "path"`` and a
    :class:`~controllers.trajectory.SampledPath`'s: sampled points and a timing law) or a
    task object.

    ``physics="compiled"`` runs each step as one compiled call: every control step's chain
    and MuJoCo's ``mj_step`` from its C library (:mod:`rehab_env.mjc`), then the observation
    and the info fields. ``physics="python"`` runs the chain's two kernels around
    ``mujoco.mj_step`` per control step; both give the same numbers bit for bit (a test).

    ``estimator="closed_loop"`` adds a known multisine probe (2 mm RMS, 0.6-1.4 Hz, gated:
    scaled down near the shoulder, faded out when the handle is fast or the force high) to the
    robot's reference and identifies [K_h, B_h, M_h] by instrumental variables, which stay
    unbiased in closed loop (:mod:`controllers.identification`); the paper's estimators
    (eq. 9 by least squares) have no probe unless ``probe_amplitude`` asks for one.

    ``reset(seed=..., options={"human": <profile dict>})`` sets the person for that episode
    (:class:`~rehab_env.human.HumanProfile`: impedance matrices or ellipses, intent, effort,
    tremor, spasticity, slacking, fatigue); ``options={"person_state": {"slack": s,
    "fatigue": phi, "learned_command": u}}`` starts the person's adaptive state there (default
    s = 1, phi = 0, u = 0 N), and :attr:`person_state` reads it after any step (a session's
    trials carry it). Options are checked before anything changes: a refused reset leaves
    the env as it was.

    ## Info
    Every step: ``time`` (s), the four reward terms, the person's true ``human_stiffness`` and
    ``human_damping`` (diagonals, N/m and N s/m) and their 2x2 ``*_matrix``, the estimates,
    ``robot_stiffness``, ``requested_stiffness``, ``tracking_error`` (m),
    ``interaction_force`` (N), ``handle_velocity`` (m/s), ``joint_torque`` (N m),
    ``energy_margin`` (J); the person's reaction: ``voluntary_force`` (N, f_vol applied),
    ``spastic_damping`` (N s/m), ``slack``, ``fatigue``, ``learned_command`` (N); and the
    participation so far in the episode: ``person_work`` W_a and ``robot_work`` W_r (J),
    their positive parts ``person_work_positive``, ``robot_work_positive`` (J),
    ``person_work_fraction`` W_a+ / (W_a+ + W_r+), ``mean_voluntary_effort`` (N) and
    ``task_error_integral`` (m s, the tracking error along the task direction d(t)); see
    :mod:`rehab_env.human` for their definitions.

    ## Units, signs and sampling
    Everything is SI (m, m/s, N, N/m, N s/m, J, s) in the observation, ``info`` and the
    tables the experiments write, except a column whose name ends in its unit
    (``tracking_rms_mm``); printed summaries show lengths in mm, and their headers say so
    (``experiments.io.UNITS``). Signs, where the names are read:

    - ``interaction_force``: the person's force on the robot's handle (world frame), the
      negative of the F/T sensor's reading of the arm's force on the handle
      (:mod:`rehab_env.plant`);
    - ``reward_power = a1 F_h . V``: positive when the person pushes the handle along its
      motion (the person does the work), negative when the robot drives the person's hand
      (the robot does the work);
    - ``reward_error = -||a2 e||^2``: never positive; ``tracking_error`` e = X_d - x;
    - ``reward_aan_error`` and ``reward_aan_force``: never positive;
    - ``joint_torque``: the spring torque on the link, K_s (theta - q).

    ``info`` is sampled once per agent step, at the action rate (``action_rate``, 10 Hz by
    default): the signals at the end of the action period, the reward terms averaged over
    its control steps (``control_rate``, 100 Hz). The per-step metrics and plots of
    :mod:`experiments.evaluation.episodes` and ``rehab episode`` are at that rate too.
    The person is called ``human`` in v0's arguments (``human=``, ``human_distribution=``)
    and in ``info`` keys (``human_stiffness``), as in the published v0 API; ``person=``,
    ``person_distribution=`` and ``reset(options={"person": ...})`` are the same arguments
    under v1's name, and the docs say "the person" (:class:`~rehab_env.human.HumanProfile`).

    ## RehabArm-v1
    ``RehabArm-v1`` is this env with ``observation="v1"``, ``person_distribution=
    "every_feature"`` and ``task_distribution="workspace"``: each reset draws a person with
    every feature the person model has and a task across the workspace (reaches, centre-out,
    circles, A->C), and the observation is relative to the handle, so a policy is not tied to
    one path or one place (:func:`controllers.observation.fill_observation_v1`: the tracking
    error, the plan's next points and its target relative to the handle, the velocities, the
    plan's direction, the force, K_r, the estimate and the time to go; no absolute position,
    no phase). Its physics, rewards and info are v0's. ``RehabArm-v0`` stays as published.
    A task drawn at a reset sets the episode's length (``n_steps``); the task of an episode is
    ``env.task``, and its dict ``info["task"]`` on the reset.

    ## Rendering
    ``render_mode="rgb_array"`` draws the arm from the MJCF's ``top`` camera, one frame per
    call. ``metadata["render_fps"]`` is the instance's action rate, ``1 / action period``
    (10 for the defaults; the class attribute holds that default), so a video of one frame
    per step (``gymnasium.wrappers.RecordVideo``) plays at the simulation's speed.
    ``scene_callback``, when set, is called with the ``mujoco.MjvScene`` after each scene
    update and before drawing, to add user geoms (e.g. the force arrow of
    :mod:`experiments.evaluation.episode`).
    """

    # render_fps is per instance (1 / action period, set in __init__); the class value is that
    # of the default action rate (10 Hz), for code that reads the class's metadata.
    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str | AnyTask | dict[str, Any] = "reach_ac",
        human: HumanProfile | dict[str, Any] | str | None = None,
        power_reward_weight: float = 10.0,
        error_cost_weight: float = 2.0,
        reward: str | dict[str, Any] | RewardConfig = "eq8",
        k_min: float = 10.0,
        k_max: float = 400.0,
        admittance_mass: float = 5.0,
        admittance_damping: float = 50.0,
        physics_timestep: float = 0.001,
        control_rate: float = 100.0,
        action_rate: float = 10.0,
        sensor_noise: SensorNoise | dict[str, Any] | None = None,
        estimator: str | dict[str, Any] = "FFRLS",
        probe_amplitude: float | None = None,
        filter_cutoff: float = 5.0,
        compensation_time_constant: float = 1.0,
        passivity_filter: bool = False,
        safety: SafetyLimits | dict[str, Any] | bool | None = None,
        human_distribution: str | dict[str, Any] | None = None,
        session: Session | dict[str, Any] | int | None = None,
        person: HumanProfile | dict[str, Any] | str | None = None,
        person_distribution: str | dict[str, Any] | None = None,
        task_distribution: str | dict[str, Any] | None = None,
        observation: str = "v0",
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        physics: str = "compiled",
    ) -> None:
        if physics not in PHYSICS:
            raise ValueError(f"physics must be one of {PHYSICS}, got {physics!r}")
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {sorted(OBSERVATIONS)}, got {observation!r}")
        human = _one_of("human", human, "person", person)
        human_distribution = _one_of("human_distribution", human_distribution, "person_distribution",
                                     person_distribution)  # fmt: skip
        self.physics, self.observation = physics, observation
        self.task_distribution = (
            None if task_distribution is None else TaskDistribution.get(task_distribution)
        )
        self.k_min, self.k_max = _stiffness_range(k_min, k_max, passivity_filter)
        check_number("control_rate (Hz)", control_rate, minimum=1e-6)
        check_number("action_rate (Hz)", action_rate, minimum=1e-6)
        self.render_mode, self.width, self.height = _render_settings(
            render_mode, width, height, self.metadata
        )
        self.task = get_task(task)
        self.default_human = _profile(human)
        self._noise = (
            sensor_noise
            if isinstance(sensor_noise, SensorNoise)
            else SensorNoise.from_dict(sensor_noise or {})
        )
        self.plant = RehabPlant(timestep=physics_timestep)
        self.n_sub = substeps(control_rate, self.plant.timestep)
        self.control_dt = self.n_sub * self.plant.timestep
        self.n_ctrl = substeps(action_rate, self.control_dt)
        self.action_dt = self.n_ctrl * self.control_dt
        self.metadata = {**type(self).metadata, "render_fps": _frame_rate(self.action_dt)}
        self.n_steps = int(round(self.task.total_time / self.action_dt))
        # the chain's settings, validated once; the compiled hot path is built from them
        limits = SafetyLimits.get(safety)
        self.probe_config = _probe(estimator, probe_amplitude).with_limits(limits.max_speed, limits.max_force)
        self.chain_config = ChainConfig(
            control_dt=self.control_dt,
            n_ctrl=self.n_ctrl,
            admittance_mass=admittance_mass,
            admittance_damping=admittance_damping,
            compensation_time_constant=compensation_time_constant,
            estimator=estimator,
            filter_cutoff=filter_cutoff,
            passivity_filter=bool(passivity_filter),
            power_reward_weight=power_reward_weight,
            error_cost_weight=error_cost_weight,
            encoder_std=self._noise.encoder_std,
            force_std=self._noise.force_std,
            safety=limits,
            probe=self.probe_config,
            reward=RewardConfig.get(reward),
        )
        self._reward_columns = REWARD_COLUMNS[self.chain_config.reward.kind]  # the step reward's terms
        self._check_task(self.task)  # before anything is built on it
        if isinstance(self.task_distribution, TaskList):  # every task of a list, now
            for task in self.task_distribution.all():
                self._check_task(task)
        probe = self.probe_config
        v_lo, v_hi, _, _ = probe.fades()
        if probe.enabled and probe.gated and (top := peak_speed(self.task)[0]) > v_lo:
            warnings.warn(
                f"the task's planned speed reaches {top:.3f} m/s, above the gated probe's speed fade "
                f"({v_lo:g}-{v_hi:g} m/s): the probe fades and the "
                "estimator freezes while the handle is that fast; slow the task or raise the probe's "
                "speed_gate in the estimator spec",
                stacklevel=2,
            )
        self.compiled = CompiledChain.from_config(self.chain_config, self.plant)
        self.human_distribution = (
            None if human_distribution is None else PersonDistribution.get(human_distribution)
        )
        self.session = Session.get(session)
        self.trial, self.session_index = -1, -1  # counters of the session's trials (0-based)
        self.chain_state = ChainState.zeros(1)  # the single env is a batch of one arm
        self._bind_plant()
        self._rows = np.zeros(1, dtype=np.int64)  # the compiled action's arms: this one
        self._actions = np.zeros((1, 2))
        self._obs_buffer = np.zeros((1, OBS_SIZE), dtype=np.float32)  # v0's, which the chain writes
        self._ahead = np.array(lookahead_rows(self.control_dt), dtype=np.int64)
        self._obs_v1 = np.zeros((1, OBSERVATIONS["v1"][1]), dtype=np.float32)
        self._info_buffer = np.zeros((1, INFO_SIZE))
        self._plan = np.zeros((0, len(PLAN_COLUMNS)))
        self._plan_task: AnyTask | None = None  # the task self._plan is of
        self._person = np.zeros((1, 0, len(PERSON_COLUMNS)))
        self._probe = np.zeros((1, 0, 2))
        self._probe_phases: tuple[Array, Array] | None = None
        self._noise_buffer = np.empty((1, self.n_ctrl, NOISE_PER_STEP))
        self._reset_noise = np.empty((1, 1, NOISE_PER_STEP))
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBSERVATIONS[observation][1],), np.float32)
        self._renderer: mujoco.Renderer | None = None
        self.scene_callback: Callable[[mujoco.MjvScene], None] | None = None
        self._viewer: Any = None
        self.human: Human | None = None
        self.profile: HumanProfile = self.default_human
        self.elapsed_steps = 0

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        given, person_state, new_session = self.parse_reset_options(options)  # before anything changes
        if self.session is not None and not (
            seed is not None or given is not None or new_session or self.trial < 0
            or self.trial + 1 >= self.session.trials
        ):  # fmt: skip
            # the session's next trial: the same person, carrying the adaptive state
            self.trial += 1
            if person_state is None:
                person_state = self.session.next_trial(self.profile, self._final_person_row())
            profile = self.profile
            super().reset(seed=seed)
        else:
            continuing = self.session is not None and seed is None and self.trial >= 0
            self.trial, self.session_index = 0, self.session_index + 1
            super().reset(seed=seed)
            if self.task_distribution is not None:  # from a child of the episode's seed
                self._set_task(self.task_distribution.sample(self.np_random.spawn(1)[0]))
            if given is not None:
                profile = given
            elif self.human_distribution is not None:  # fitted to a drawn task (v1), else as in v0
                task = self.task if self.task_distribution is not None else None
                profile = self.human_distribution.sample(self.np_random, task)
            elif continuing:  # a session ended (or new_session): the same person, fresh
                profile = self.profile
            else:
                profile = self.default_human
        person_state = person_state or profile.initial_state()
        self.profile = profile
        self.human = Human(profile, self.task, self.np_random)
        # the probe's phases come from a child of the episode's seed (Generator.spawn), so the
        # person and the sensor noise draw the same numbers with and without a probe
        probe = self.probe_config
        self._probe_phases = probe_phases(probe, self.np_random.spawn(1)[0]) if probe.enabled else None
        self.plant.reset(self.task.start, elbow=self.chain_config.elbow)
        self.plant.set_hand_mass(profile.mass)
        self._build_tables(self.n_steps * self.n_ctrl + 2)
        self.compiled.reset_rows(self.chain_state, np.array([0]), self.k_max)
        dynamics = PersonDynamics(profile, self.task.direction(0.0), self.control_dt, person_state)
        self.chain_state.person_params[0], self.chain_state.person_state[0] = person_rows(dynamics)
        noise = self._reset_noise  # the same stream as standard_normal((1, 1, 6)), in a kept buffer
        self.np_random.standard_normal(out=noise)
        self._bound.sense(self._sensordata, noise, 0, self._plan, self._probe, advance=False, reset=True)
        self.elapsed_steps = 0
        if self.render_mode == "human":
            self.render()
        self._bound.observe(self._plan, self._person, self._sensordata, self.task.total_time, self._rows,
                            self._obs_buffer, self._info_buffer)  # fmt: skip
        info = self._info_of_buffer()
        if self.task_distribution is not None:
            info["task"] = self.task.to_dict()
        return self._observe(), info

    def _check_task(self, task: AnyTask) -> None:
        """``task`` inside the workspace (less the monitor's margin) and, with the monitor on,
        slower than its speed limit; ValueError naming what is not."""
        r_in, r_out = reachable_annulus(*self.plant.link_lengths)
        margin = self.chain_config.workspace_margin
        check_in_workspace(task, r_in + margin, r_out - margin)
        if self.safety.enabled:
            check_speed(task, self.safety.max_speed)

    def _set_task(self, task: AnyTask) -> None:
        """The episode's task (drawn at a reset): checked, then its length in agent steps."""
        self._check_task(task)
        self.task = task
        self.n_steps = int(round(task.total_time / self.action_dt))

    def _observe(self) -> NDArray[np.float32]:
        """The observation the policy gets, from the v0 observation the chain wrote."""
        if self.observation == "v0":
            return self._obs_buffer[0].copy()
        observe_v1(self._obs_buffer, self._plan, self.chain_state.step, self._rows, self._ahead,
                   self.task.total_time, self.control_dt, self._obs_v1)  # fmt: skip
        return self._obs_v1[0].copy()

    @staticmethod
    def parse_reset_options(
        options: dict[str, Any] | None,
    ) -> tuple[HumanProfile | None, PersonState | None, bool]:
        """``reset``'s options, checked: (the person of ``options["human"]`` or None, the
        starting :class:`~rehab_env.human.PersonState` or None (the default, or in a session
        the carried state), whether ``new_session`` asks for a new session); a bad option
        raises ``ValueError``."""
        options = dict(options or {})
        given = _one_of("reset option 'human'", options.pop("human", None), "'person'",
                        options.pop("person", None))  # fmt: skip
        profile = None if given is None else _profile(given)
        state = options.pop("person_state", None)
        if state is None or isinstance(state, PersonState):
            person_state = state
        else:
            person_state = PersonState.from_dict(state)
        new_session = options.pop("new_session", False)
        if not isinstance(new_session, bool):
            raise ValueError(f"reset option new_session must be True or False, got {new_session!r}")
        if options:
            raise ValueError(
                f"unknown reset option(s) {sorted(options)}; the options are 'human' (or 'person'), "
                "'person_state' and 'new_session'"
            )
        return profile, person_state, new_session

    def _final_person_row(self) -> Array:
        """The person's state row at the end of the episode just run (batch arms write theirs
        back before resetting, :meth:`rehab_env.vector.BatchedArms._reset_rows`)."""
        return self.chain_state.person_state[0].copy()

    def step(self, action: NDArray[np.float32]):
        if self.human is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, dtype=float)
        if action.shape != (2,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be a finite array of shape (2,), got {action!r}")
        st, chain = self.chain_state, self._bound
        self._ensure_tables(int(st.step[0]) + self.n_ctrl + 2)
        noise = self._noise_buffer  # the same buffer every step (the compiled chain's fast call)
        self.np_random.standard_normal(out=noise)  # the same stream as standard_normal((1, n, 6))
        plan, person, probe = self._plan, self._person, self._probe
        if self.physics == "compiled":  # the whole action in one call, mj_step from C
            self._actions[0] = action
            pointers = self._pointers
            chain.run(plan, person, probe, noise, pointers.table, pointers.dims, self.n_sub,
                      (self.k_min, self.k_max), self._actions, self.task.total_time, self._rows,
                      self._obs_buffer, self._info_buffer)  # fmt: skip
        else:  # the same steps from Python: the chain's two kernels around mujoco.mj_step
            st.requested[0] = action_to_stiffness(action, self.k_min, self.k_max)
            st.reward[0] = 0.0
            model, data, n_sub = self.plant.model, self.plant.data, self.n_sub
            for j in range(self.n_ctrl):
                chain.command(plan, person, probe, self._act, self._ctrl)
                mujoco.mj_step(model, data, nstep=n_sub)
                chain.sense(self._sensordata, noise, j, plan, probe)
            chain.observe(plan, person, self._sensordata, self.task.total_time, self._rows,
                          self._obs_buffer, self._info_buffer)  # fmt: skip
        self.elapsed_steps += 1
        power, error = float(st.reward[0, 0]), float(st.reward[0, 1])
        a, b = self._reward_columns  # eq. 8's (power, error) or the assist-as-needed cost's terms
        reward = float(st.reward[0, a]) + float(st.reward[0, b])
        obs = self._observe()
        stop = self._stop_report(0, self.n_steps - self.elapsed_steps)
        terminated = (
            bool(st.bad[0])
            or stop is not None
            or not (np.all(np.isfinite(obs)) and math.isfinite(power + error) and math.isfinite(reward))
        )
        truncated = self.elapsed_steps >= self.n_steps
        if self.render_mode == "human":
            self.render()
        info = self._info_of_buffer()
        if stop is not None:
            info["safety"] = stop
            reward -= stop["penalty"]
        return obs, reward, terminated, bool(truncated), info

    def render(self):
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.plant.model, self.height, self.width)
            self._renderer.update_scene(self.plant.data, camera="top")
            if self.scene_callback is not None:
                self.scene_callback(self._renderer.scene)
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                if not (
                    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or sys.platform == "darwin"
                ):
                    # MuJoCo's viewer aborts the process without a display: refuse first.
                    raise RuntimeError(
                        "render_mode='human' needs a display (DISPLAY is not set); "
                        "use render_mode='rgb_array' when headless"
                    )
                viewer = importlib.import_module("mujoco.viewer")
                self._viewer = viewer.launch_passive(self.plant.model, self.plant.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()  # asynchronous: wait for the viewer thread to let go of GLFW
            deadline = time.monotonic() + 2.0
            while self._viewer.is_running() and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(0.2)
            self._viewer = None

    # Settings the compiled chain reads from its parameter record: assigning them after
    # construction (or through SB3's ``set_attr``) takes effect at the next step.
    def _configure(self, **changes: Any) -> None:
        """Replace fields of ``chain_config`` (validated) and push them to the compiled chain;
        only :data:`~rehab_env.hotpath.SETTABLE` fields (checked before anything changes)."""
        config = replace(self.chain_config, **changes)
        self.compiled.set(**{name: float(value) for name, value in changes.items()})
        self.chain_config = config

    @property
    def power_reward_weight(self) -> float:
        """a1 of eq. 8 (1/W)."""
        return self.chain_config.power_reward_weight

    @power_reward_weight.setter
    def power_reward_weight(self, value: float) -> None:
        self._configure(power_reward_weight=value)

    @property
    def reward_config(self) -> RewardConfig:
        """The step's reward and the assist-as-needed cost's constants (the ``reward`` argument)."""
        return self.chain_config.reward

    @property
    def error_cost_weight(self) -> float:
        """a2 of eq. 8 (1/m)."""
        return self.chain_config.error_cost_weight

    @error_cost_weight.setter
    def error_cost_weight(self, value: float) -> None:
        self._configure(error_cost_weight=value)

    @property
    def passivity_filter(self) -> bool:
        """Whether the rate-bound and energy-tank filter acts on K_r."""
        return self.chain_config.passivity_filter

    @passivity_filter.setter
    def passivity_filter(self, value: bool) -> None:
        _stiffness_range(self.k_min, self.k_max, value)
        self._configure(passivity_filter=bool(value))

    @property
    def noise(self) -> SensorNoise:
        """The sensor noise (:class:`~rehab_env.plant.SensorNoise`)."""
        return self._noise

    @noise.setter
    def noise(self, value: SensorNoise | dict[str, Any]) -> None:
        noise = value if isinstance(value, SensorNoise) else SensorNoise.from_dict(value)
        self._configure(encoder_std=noise.encoder_std, force_std=noise.force_std)
        self._noise = noise

    @property
    def safety(self) -> SafetyLimits:
        """The safety monitor's limits (:class:`~controllers.safety.SafetyLimits`)."""
        return self.chain_config.safety

    def _stop_report(self, i: int, steps_left: int) -> dict[str, Any] | None:
        """:func:`safety_report` of arm ``i`` of this env's chain state (None: no stop)."""
        return self._stop_report_of(self.chain_state.safety[i], steps_left)

    def _stop_report_of(self, row: Array, steps_left: int) -> dict[str, Any] | None:
        """:func:`safety_report` of a monitor row ``[code, value, step]`` under this env's
        limits (the batched arms report theirs through their first env)."""
        if row[0] == 0:  # the common case, cheaply
            return None
        r_in, r_out = reachable_annulus(*self.plant.link_lengths)
        return safety_report(row, self.safety, self.control_dt, r_in, r_out, steps_left)

    @property
    def admittance_damping(self) -> float:
        """B_r of the admittance filter (N s/m), fixed at construction."""
        return self.chain_config.admittance_damping

    def true_impedance(self) -> tuple[Array, Array]:
        """Privileged ground truth: the person's K_h (N/m) and B_h (N s/m) now, per axis (the
        matrices' diagonals; the spastic reflex's extra damping not included)."""
        kx, ky, kxy, bx, by, bxy = self._person[0, self.chain_state.step[0], _IMPEDANCE]
        return np.array([kx + kxy, ky + kxy]), np.array([bx + bxy, by + bxy])  # a = (a - b) + b

    @property
    def person_state(self) -> dict[str, float]:
        """The person's adaptive state now: ``{"slack": s, "fatigue": phi, "learned_command":
        u (N)}``; ``reset(options={"person_state": ...})`` starts an episode from it."""
        ps = self.chain_state.person_state[0]
        names = ("slack", "fatigue", "learned_command")
        return {name: float(ps[PersonVar[name]]) for name in names}

    @property
    def time(self) -> float:
        """Time on the control grid (s): control steps taken times the control period."""
        return float(self.chain_state.step[0]) * self.control_dt

    @property
    def robot_stiffness(self) -> Array:
        """K_r in force (N/m), per axis."""
        return self.chain_state.stiffness[0].copy()

    @property
    def theta(self) -> Array:
        """The estimate [K_h (N/m), B_h (N s/m)(, M_h (kg))(, F0 (N))] per axis, shape (2, n)."""
        return self.chain_state.theta[0, :, : self.compiled.n_theta].copy()

    def probe_table(self, rows: int) -> Array:
        """The episode's probe p (m) on the control grid, (rows, 2); zeros without a probe."""
        if self._probe_phases is None:
            return np.zeros((rows, 2))
        return probe_signal(self.probe_config, self._probe_phases, np.arange(rows) * self.control_dt)

    @property
    def plan(self) -> tuple[Array, Array, Array]:
        """The plan X_d now: position (m), velocity (m/s), acceleration (m/s^2)."""
        return self.task.evaluate(self.time)

    @property
    def state(self) -> HumanState:
        """The person's parameters now."""
        if self.human is None:
            raise RuntimeError("call reset() first")
        return self.human.state(self.time)

    # ------------------------------------------------------------------ internals
    def _ensure_tables(self, rows: int) -> None:
        """Plan and person on the control grid t_m = m dt for m < ``rows`` (at least)."""
        if self._plan.shape[0] < rows:
            self._build_tables(max(rows, 2 * self._plan.shape[0]))

    def _build_tables(self, rows: int) -> None:
        """The episode's plan, person and probe tables of ``rows`` rows; written into the
        arrays already there when they have that size (a reset), so the compiled calls keep
        seeing the same buffers (their fast entry point)."""
        t = np.arange(rows) * self.control_dt
        person = person_table(self.human.trajectory(t))  # type: ignore[union-attr]
        probe = self.probe_table(rows)[None]
        if self._person.shape[1] == rows:
            self._person[0], self._probe[:] = person, probe
        else:
            self._person, self._probe = person[None], np.ascontiguousarray(probe)
        if self._plan.shape[0] != rows or self._plan_task is not self.task:  # the plan: the task's alone
            self._plan, self._plan_task = plan_table(self.task, t), self.task

    def _observation(self) -> NDArray[np.float32]:
        return chain_observation(self.chain_state, self._plan, self.control_dt, self.task.total_time)[0]

    def _bind_plant(self) -> None:
        """Bind the compiled chain to this env's chain state, and the compiled action to its
        own MjModel and MjData (at construction, and again in a copy or an unpickled env,
        whose MuJoCo structures are its own)."""
        self._bound = self.compiled.bind(self.chain_state)
        d = self.plant.data
        self._sensordata, self._ctrl, self._act = (a.reshape(1, -1) for a in (d.sensordata, d.ctrl, d.act))
        self._pointers = ArmPointers([(self.plant.model, d)])

    def __getstate__(self) -> dict[str, Any]:
        """Pickling and deep copies leave out what points into MuJoCo's memory (the views of
        MjData, the addresses of the compiled action) and what draws (renderer, viewer);
        :meth:`__setstate__` rebinds the copy to its own MjModel and MjData."""
        state = self.__dict__.copy()
        for name in ("_bound", "_sensordata", "_ctrl", "_act", "_pointers"):
            state.pop(name, None)
        state["_renderer"] = state["_viewer"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_plant()

    def _info_of_buffer(self) -> dict[str, Any]:
        """The step's ``info`` from the info fields the compiled call wrote."""
        info = infos_from_buffer(self._info_buffer, self._rows)[0]
        if self.session is not None:
            info["trial"], info["session"] = self.trial, self.session_index
        return info

    def _info(self, power: float, error: float) -> dict[str, Any]:
        """:func:`chain_infos` of this one arm, from numpy: the reference of the info fields
        the compiled action writes (:func:`infos_from_buffer`)."""
        sig = true_signals(self._sensordata, self.compiled.signal_columns, self.plant.spring_stiffness)
        info = arm_info(self.chain_state, 0, self._plan, self._person, sig, self.control_dt, power, error)
        if self.session is not None:
            info["trial"], info["session"] = self.trial, self.session_index
        return info


#: The env's ``physics`` settings.
PHYSICS = ("compiled", "python")
#: (key, start, stop, shape) of each info field in an arm's info row (INFO_FIELDS).
_INFO_SLICES = tuple(
    (key, int(a), int(b), shape)
    for (key, shape), a, b in zip(INFO_FIELDS, INFO_OFFSETS[:-1], INFO_OFFSETS[1:], strict=True)
)
_INFO_SCALARS = tuple((key, a) for key, a, _, shape in _INFO_SLICES if shape == ())
_INFO_VECTORS = tuple((key, a, b) for key, a, b, shape in _INFO_SLICES if shape == (2,))
_INFO_MATRICES = tuple((key, a, b) for key, a, b, shape in _INFO_SLICES if shape == (2, 2))


def infos_from_buffer(buffer: Array, arms: NDArray[np.int64]) -> list[dict[str, Any]]:
    """The ``info`` dicts of the ``arms`` from their rows of the info buffer (columns
    :data:`~rehab_env.hotpath.INFO_FIELDS`): scalars as floats, vectors and matrices as
    views of a fresh copy of the arm's row (nothing aliases the buffer)."""
    rows = buffer[arms]  # a copy (integer indexing)
    values = rows.tolist()
    out = []
    for k in range(len(values)):
        row, v = rows[k], values[k]
        info: dict[str, Any] = {key: v[a] for key, a in _INFO_SCALARS}
        for key, a, b in _INFO_VECTORS:
            info[key] = row[a:b]
        for key, a, b in _INFO_MATRICES:
            info[key] = row[a:b].reshape(2, 2)
        out.append(info)
    return out


def safety_report(
    row: Array, limits: SafetyLimits, dt: float, r_in: float, r_out: float, steps_left: int
) -> dict[str, Any] | None:
    """What stopped an arm: None if its monitor row ``[code, value, step]`` (``ChainState.safety``)
    holds no violation, else ``{"limit", "value", "threshold", "unit", "time", "penalty"}``
    (``time``: the control step of the first violation, s; ``penalty``: ``stop_penalty`` times
    the ``steps_left`` action steps the episode had left)."""
    code = int(row[0])
    if code == 0:
        return None
    value = float(row[1])
    name, unit = LIMITS[code - 1]
    margin = limits.workspace_margin
    return {
        "limit": name,
        "value": value,
        "threshold": limits.threshold(code, value, r_in + margin, r_out - margin),
        "unit": unit,
        "time": float(row[2]) * dt,
        "penalty": limits.stop_penalty * max(int(steps_left), 0),
    }


def chain_observation(st: ChainState, plan: Array, dt: float, total_time: float) -> NDArray[np.float32]:
    """Observations (N, 19) of N arms from their chain state and the plan table."""
    m = st.step
    return build_observation(
        st.measured[:, 0],
        st.velocity,
        plan[m, 0:2],
        plan[m, 2:4],
        st.measured[:, 1],
        m * dt / total_time,
        st.stiffness,
        st.theta,
    )


def arm_info(
    st: ChainState,
    i: int,
    plan: Array,
    person: Array,
    signals: TrueSignals,
    dt: float,
    power: float,
    error: float,
) -> dict[str, Any]:
    """The ``info`` dict of arm ``i`` (person tables ``person``, (N, M, 12)); every array is
    fresh or a view of a per-call array (``signals``). ``power`` and ``error`` are eq. 8's
    terms; the assist-as-needed terms are read from ``st.reward``."""
    m = int(st.step[i])
    kx, ky, kxy, bx, by, bxy = person[i, m, _IMPEDANCE].tolist()  # controls (a - b, d - b, b)
    k, b = (kx + kxy, ky + kxy), (bx + bxy, by + bxy)  # the diagonals (a, d)
    (k_xx, b_xx), (k_yy, b_yy) = st.theta[i, :, 0:2].tolist()
    # the estimate's off-diagonal, symmetrised: the mean of axis x's K_xy and axis y's K_yx
    # (controllers.identification.estimated_matrix); 0 for a diagonal estimator
    (k_xy, b_xy), (k_yx, b_yx) = st.coupling[i].tolist()
    k_off, b_off = 0.5 * (k_xy + k_yx), 0.5 * (b_xy + b_yx)
    return {
        "time": m * dt,
        "reward_power": power,
        "reward_error": error,
        "reward_aan_error": float(st.reward[i, REWARD_AAN_ERROR]),
        "reward_aan_force": float(st.reward[i, REWARD_AAN_FORCE]),
        "human_stiffness": np.array(k),
        "human_damping": np.array(b),
        "human_stiffness_matrix": np.array([[k[0], kxy], [kxy, k[1]]]),
        "human_damping_matrix": np.array([[b[0], bxy], [bxy, b[1]]]),
        "estimated_stiffness": st.theta[i, :, 0].copy(),
        "estimated_damping": st.theta[i, :, 1].copy(),
        "estimated_stiffness_matrix": np.array([[k_xx, k_off], [k_off, k_yy]]),
        "estimated_damping_matrix": np.array([[b_xx, b_off], [b_off, b_yy]]),
        "robot_stiffness": st.stiffness[i].copy(),
        "requested_stiffness": st.requested[i].copy(),
        "tracking_error": plan[m, 0:2] - signals.position[i],
        "interaction_force": signals.force[i],
        "handle_velocity": signals.velocity[i],
        "joint_torque": signals.joint_torque[i],
        "energy_margin": float(st.tank[i]),
        **person_info(st.person_state[i]),
    }


_IMPEDANCE = [int(Col[name]) for name in ("k_x", "k_y", "k_xy", "b_x", "b_y", "b_xy")]
#: info key -> PersonVar column, the scalars of :func:`person_info`.
_PERSON_SCALARS = tuple(
    (key, int(PersonVar[name]))
    for key, name in (
        ("spastic_damping", "extra_damping"),
        ("slack", "slack"),
        ("fatigue", "fatigue"),
        ("learned_command", "learned_command"),
        ("person_work", "work_person"),
        ("robot_work", "work_robot"),
        ("person_work_positive", "work_person_positive"),
        ("robot_work_positive", "work_robot_positive"),
        ("task_error_integral", "error_integral"),
    )
)
_FORCE, _EFFORT, _DURATION = (int(PersonVar[n]) for n in ("force_x", "effort_integral", "duration"))


def person_info(ps: Array) -> dict[str, Any]:
    """The person's reaction and participation so far from one arm's ``person_state`` row
    (columns :class:`~rehab_env.hotpath.PersonVar`; definitions in :mod:`rehab_env.human`)."""
    v = ps.tolist()
    info: dict[str, Any] = {key: v[j] for key, j in _PERSON_SCALARS}
    info["voluntary_force"] = np.array(v[_FORCE : _FORCE + 2])
    info["person_work_fraction"] = work_fraction(info["person_work_positive"], info["robot_work_positive"])
    duration = v[_DURATION]
    info["mean_voluntary_effort"] = v[_EFFORT] / duration if duration > 0 else 0.0
    return info


def chain_infos(
    st: ChainState,
    plan: Array,
    person: Array,
    signals: TrueSignals,
    dt: float,
    power: Array,
    error: Array,
) -> list[dict[str, Any]]:
    """The ``info`` dicts of N arms: :func:`arm_info` of each (``power`` and ``error`` (N,))."""
    power_, error_ = np.asarray(power, dtype=float).tolist(), np.asarray(error, dtype=float).tolist()
    return [arm_info(st, i, plan, person, signals, dt, power_[i], error_[i]) for i in range(len(st.step))]


def plan_table(task: AnyTask, t: NDArray[Any]) -> Array:
    """The plan on the times ``t`` (s): (len(t), 6), columns
    :data:`~rehab_env.hotpath.PLAN_COLUMNS` (x_d, v_d, the task direction d)."""
    x_d, v_d, _ = task.evaluate(t)
    return np.ascontiguousarray(np.concatenate([x_d, v_d, task.direction(t)], axis=1))


def person_table(hs: HumanState) -> Array:
    """The person table (n, 12) of a :meth:`~rehab_env.human.Human.trajectory`: the
    controls (a - b, d - b, b) of K_h and of B_h, g = K_h x_h + f_tremor, f_des and the
    equilibrium-point shift K_h (x_h - x_h(0)) (N), x_h(0) the intent at the first row."""
    (kx, ky), kxy = hs.stiffness.T, np.broadcast_to(hs.stiffness_xy, hs.stiffness.shape[:1])
    (bx, by), bxy = hs.damping.T, np.broadcast_to(hs.damping_xy, hs.damping.shape[:1])
    x, y = hs.intent.T
    dx, dy = (hs.intent - hs.intent[0]).T
    columns = (
        kx - kxy, ky - kxy, kxy, bx - bxy, by - bxy, bxy,
        kx * x + kxy * y + hs.tremor[:, 0], kxy * x + ky * y + hs.tremor[:, 1],
        hs.effort[:, 0], hs.effort[:, 1],
        kx * dx + kxy * dy, kxy * dx + ky * dy,
    )  # fmt: skip
    return np.ascontiguousarray(np.stack(columns, axis=1))


def _stiffness_range(k_min: float, k_max: float, passivity_filter: bool) -> tuple[float, float]:
    """Validated (k_min, k_max) in N/m; the passivity filter's rate bound needs k_min > 0."""
    check_number("k_min (N/m)", k_min, minimum=0.0)
    check_number("k_max (N/m)", k_max, minimum=0.0)
    if k_max <= k_min:
        raise ValueError(f"k_max ({k_max}) must exceed k_min ({k_min}); both in N/m")
    if passivity_filter and k_min <= 0:
        raise ValueError(f"passivity_filter needs k_min > 0 (the rate bound multiplies K), got k_min={k_min}")
    return float(k_min), float(k_max)


def _render_settings(
    render_mode: str | None, width: int, height: int, metadata: dict[str, Any]
) -> tuple[str | None, int, int]:
    """Validated render mode and size (px)."""
    for name, px in (("width", width), ("height", height)):
        if not isinstance(px, int) or not 16 <= px <= 640:
            raise ValueError(
                f"{name} must be an int in [16, 640] px (the MJCF's offscreen buffer), got {px!r}"
            )
    if render_mode not in (None, *metadata["render_modes"]):
        raise ValueError(f"render_mode {render_mode!r} is not one of {metadata['render_modes']}")
    return render_mode, int(width), int(height)


def _frame_rate(period: float) -> float:
    """Frames per second of one frame per action ``period`` (s), ``1 / period``, snapped to
    the whole number it is within rounding error of (10.0 for the default 0.1 s)."""
    fps = 1.0 / period
    return float(round(fps)) if abs(fps - round(fps)) < 1e-9 * fps else fps


def _probe(estimator: str | dict[str, Any], amplitude: float | None) -> ProbeConfig:
    """The estimator's probe, its RMS replaced by ``amplitude`` (m) when given."""
    probe = estimator_probe(estimator)
    if amplitude is None:
        return probe
    check_number("probe_amplitude (m)", amplitude, minimum=0.0)
    return ProbeConfig.from_dict({**probe.to_dict(), "amplitude": float(amplitude)})


def _one_of(name: str, value: Any, alias: str, alias_value: Any) -> Any:
    """``value`` or, under v1's name, ``alias_value``: the same argument; giving both raises."""
    if value is not None and alias_value is not None:
        raise ValueError(f"give {name}= or {alias}= (the same argument under v1's name), not both")
    return alias_value if value is None else value


def _profile(human: HumanProfile | dict[str, Any] | str | None) -> HumanProfile:
    """A person: a profile, its dict, a name of the gallery (:func:`rehab_env.human.gallery`),
    or None (participation 1)."""
    if human is None:
        return profile_from_participation(DEFAULT_PARTICIPATION)
    if isinstance(human, HumanProfile):
        return human
    if isinstance(human, str):
        return gallery_person(human)
    return HumanProfile.from_dict(human)


def make_rehab_arm(**kwargs: Any) -> gym.Env:
    """Registered entry point: :class:`RehabArmEnv` in a ``TimeLimit`` of one task.

    The limit is ``task.total_time * action_rate`` steps (100 for the defaults), computed
    from the arguments, so ``gymnasium.make(ENV_ID, action_rate=100.0)`` runs the whole
    10 s task (1000 steps) instead of being cut at a fixed count.
    """
    env = RehabArmEnv(**kwargs)
    return gym.wrappers.TimeLimit(env, max_episode_steps=env.n_steps)


#: What ``RehabArm-v1`` changes from v0's defaults (the env's docstring, "RehabArm-v1").
V1_DEFAULTS: dict[str, Any] = {
    "observation": "v1",
    "person_distribution": "every_feature",
    "task_distribution": "workspace",
}


def v1_kwargs(**kwargs: Any) -> dict[str, Any]:
    """``RehabArm-v1``'s arguments: :data:`V1_DEFAULTS` under ``kwargs`` (a v0 name given,
    ``human_distribution=``, replaces its v1 default)."""
    defaults = dict(V1_DEFAULTS)
    if "human_distribution" in kwargs:
        defaults.pop("person_distribution")
    return {**defaults, **kwargs}


def make_rehab_arm_v1(**kwargs: Any) -> gym.Env:
    """Registered entry point of ``RehabArm-v1``: :class:`RehabArmEnv` with :data:`V1_DEFAULTS`.
    No ``TimeLimit``: the task, drawn at each reset, sets the episode's length, and the env
    truncates the episode at its end itself (``truncated`` after ``env.n_steps`` steps)."""
    return RehabArmEnv(**v1_kwargs(**kwargs))
