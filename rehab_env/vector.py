"""N arms at once: a stable-baselines3 ``VecEnv`` with the control chain vectorised in numpy.

:class:`BatchedRehabArm` steps ``n_envs`` copies of :class:`~rehab_env.env.RehabArmEnv`'s
task. The control chain (admittance filter, workspace clamp, inverse kinematics,
deflection compensation, passivity filter, identification, reward, observation) runs
once per control step on arrays of shape (n_envs, 2). Only what is per arm by nature
stays a loop: the person's state, the writes of their parameters into each arm's MjModel,
the sensor noise (each arm's own seeded generator, drawn in the single env's order) and the
motor commands. Physics:

    physics="loop"     one ``mj_step(nstep)`` per arm, in this thread: every number equals
                       the single environment's for the same seeds (a test)
    physics="rollout"  ``mujoco.rollout`` over all arms on ``threads`` native threads (the
                       Python bindings' ``mj_step`` holds the GIL, rollout does not); the
                       constraint solver's warm start is not carried between control
                       steps, so results differ from the single env at the 1e-6 level

Episodes are all the same length, so arms finish together; an arm that ends early is
reset on its own (SB3's auto-reset, ``terminal_observation`` in its info).
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from controllers.identification import HandImpedanceIdentifier
from controllers.kinematics import clamp_to_annulus, inverse_kinematics
from controllers.observation import build_observation
from controllers.stiffness import action_to_stiffness
from rehab_env.env import RehabArmEnv

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


class BatchedRehabArm(VecEnv):
    """``n_envs`` rehabilitation arms stepped together (SB3 ``VecEnv``).

    Args:
        n_envs: number of arms.
        physics: ``"loop"`` (exact, one thread) or ``"rollout"`` (native threads).
        threads: native threads for ``physics="rollout"``.
        **env_kwargs: arguments of :class:`~rehab_env.env.RehabArmEnv`, the same for every arm.
    """

    def __init__(self, n_envs: int = 64, physics: str = "loop", threads: int = 2, **env_kwargs: Any) -> None:
        if physics not in ("loop", "rollout"):
            raise ValueError(f"physics must be 'loop' or 'rollout', got {physics!r}")
        if int(n_envs) != n_envs or n_envs < 1:
            raise ValueError(f"n_envs must be a positive integer, got {n_envs!r}")
        self.envs = [RehabArmEnv(**env_kwargs) for _ in range(n_envs)]
        e = self.envs[0]
        super().__init__(n_envs, e.observation_space, e.action_space)
        self.physics, self.threads = physics, int(threads)
        self.task, self.dt, self.n_sub, self.n_ctrl = e.task, e.control_dt, e.n_sub, e.n_ctrl
        self.link_lengths = e.plant.link_lengths
        self.admittance = copy.deepcopy(e.chain.admittance)
        self.admittance.batch_shape = (n_envs,)
        self.compensator = copy.deepcopy(e.chain.compensator)
        self.limiter = copy.deepcopy(e.passivity)
        spec = e.identifier
        self.identifier = HandImpedanceIdentifier(
            e.estimator_name, self.dt, spec.error_filter.cutoff_hz, batch_shape=(n_envs,)
        )
        self._r_min, self._r_max = e.chain._r_min, e.chain._r_max
        self._seeds: list[int | None] = [None] * n_envs
        self._options_list: list[dict | None] = [None] * n_envs
        self._actions = np.zeros((n_envs, 2))
        self._rollout: mj_rollout.Rollout | None = None
        self._thread_data: list[mujoco.MjData] = []
        if physics == "rollout":
            self._rollout = mj_rollout.Rollout(nthread=self.threads)
            self._thread_data = [mujoco.MjData(e.plant.model) for _ in range(self.threads)]
        self.reset_infos = [{} for _ in range(n_envs)]

    # ------------------------------------------------------------------ VecEnv API
    def seed(self, seed: int | None = None) -> list[int | None]:
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return list(self._seeds)

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        self._options_list = list(options) if isinstance(options, list) else [options] * self.num_envs

    def reset(self) -> np.ndarray:
        self._reset_rows(np.arange(self.num_envs))
        self._seeds, self._options_list = [None] * self.num_envs, [None] * self.num_envs
        return self._observation()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float).reshape(self.num_envs, 2)

    def step_wait(self):
        requested = action_to_stiffness(self._actions, self.envs[0].k_min, self.envs[0].k_max)
        power, error = np.zeros(self.num_envs), np.zeros(self.num_envs)
        for _ in range(self.n_ctrl):
            self.stiffness = self.limiter(
                requested, self.admittance.dx, self.admittance.dv, self.envs[0].passivity_filter
            )
            self._command(self.stiffness)
            self._physics()
            self._sense()
            p, err = self._reward_terms()
            power, error = power + p / self.n_ctrl, error + err / self.n_ctrl
        self.requested = requested
        self.k += 1
        obs = self._observation()
        rewards = (power + error).astype(np.float32)
        terminated = ~np.all(np.isfinite(obs), axis=1) | ~np.isfinite(power + error)
        truncated = self.k >= self.envs[0].n_steps
        dones = terminated | truncated
        infos = [self._info(i, power[i], error[i]) for i in range(self.num_envs)]
        if np.any(dones):
            done = np.flatnonzero(dones)
            for i in done:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            self._reset_rows(done)
            obs[done] = self._observation()[done]
        return obs, rewards, dones, infos

    def close(self) -> None:
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None
        for e in self.envs:
            e.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for i in self._get_indices(indices):
            setattr(self.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [
            getattr(self.envs[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [e.render() for e in self.envs]

    # ------------------------------------------------------------------ internals
    def _reset_rows(self, rows: np.ndarray) -> None:
        """Reset the arms ``rows`` (per-arm env reset, then their rows of the batched state)."""
        for i in rows:
            self.envs[i].reset(seed=self._seeds[i], options=self._options_list[i])
        if not hasattr(self, "k"):
            self.k = np.zeros(self.num_envs, dtype=int)
            self.admittance.reset()
            self.compensator.reset(np.zeros((self.num_envs, 2)))
            self.limiter.reset(np.full((self.num_envs, 2), self.envs[0].k_max))
            self.stiffness = self.limiter.stiffness.copy()
            self.requested = self.stiffness.copy()
            self._gather()
            self.identifier.reset(self.plan[0], self.meas_pos, self.meas_force)
        self.k[rows] = 0
        self.admittance.dx[rows] = 0.0
        self.admittance.dv[rows] = 0.0
        self.compensator.torque[rows] = 0.0
        self.limiter.stiffness[rows] = self.envs[0].k_max
        self.limiter.tank[rows] = self.limiter.tank_initial
        self.stiffness[rows] = self.envs[0].k_max
        self.requested[rows] = self.envs[0].k_max
        self._gather()
        self._reset_identifier_rows(rows)

    def _reset_identifier_rows(self, rows: np.ndarray) -> None:
        """Rows of the identifier as a fresh one after its reset and first update."""
        fresh = HandImpedanceIdentifier(
            self.envs[0].estimator_name,
            self.dt,
            self.identifier.error_filter.cutoff_hz,
            batch_shape=(len(rows),),
        )
        args = (self.plan[0][rows], self.meas_pos[rows], self.meas_force[rows])
        fresh.reset(*args)
        fresh.update(*args)
        for name in ("error_filter", "ref_filter", "force_filter"):
            mine, theirs = getattr(self.identifier, name), getattr(fresh, name)
            if mine.z is None:
                mine.reset(np.zeros((self.num_envs, 2)))
            mine.z[rows], mine.u_prev[rows] = theirs.z, theirs.u_prev
        for name in ("theta", "P", "A", "b"):
            if hasattr(fresh.estimator, name):
                getattr(self.identifier.estimator, name)[rows] = getattr(fresh.estimator, name)
        self.identifier.velocity[rows] = fresh.velocity
        self.theta = np.asarray(self.identifier.theta)

    def _command(self, stiffness: np.ndarray) -> None:
        """The chain for every arm at once: admittance, clamp, IK, compensated motor targets."""
        x_d = self.task.evaluate(self.times + self.dt)[0]
        dx = self.admittance.step(self.meas_force, stiffness)
        x_r = clamp_to_annulus(x_d + dx, self._r_min, self._r_max)
        q_r = inverse_kinematics(x_r, *self.link_lengths, elbow=self.envs[0].chain.elbow)
        theta = self.compensator(q_r, self.meas_torque)
        for i, e in enumerate(self.envs):
            e.plant.command_motors(theta[i], self.dt)

    def _physics(self) -> None:
        if self.physics == "loop":
            for e in self.envs:
                e.plant.step(self.n_sub)
            return
        models = [e.plant.model for e in self.envs]
        state0 = np.stack([e.plant.get_state() for e in self.envs])
        ctrl = np.stack(
            [np.broadcast_to(e.plant.data.ctrl, (self.n_sub, len(e.plant.data.ctrl))) for e in self.envs]
        )
        state, sensordata = self._rollout.rollout(models, self._thread_data, state0, ctrl, nstep=self.n_sub)
        for i, e in enumerate(self.envs):
            mujoco.mj_setState(e.plant.model, e.plant.data, state[i, -1], STATE)
            mujoco.mj_kinematics(e.plant.model, e.plant.data)  # site frames for the F/T rotation
            e.plant.data.sensordata[:] = sensordata[i, -1]

    def _sense(self) -> None:
        """Per arm: the person's state and noisy sensors (each arm's own generator); then
        the batched identification."""
        for e in self.envs:
            t = e.plant.time
            e.state = e.human.state(t)
            e.plant.set_human(e.state.stiffness, e.state.damping, e.state.intent, e.state.effort)
            e.meas = e.plant.measure(e.np_random, e.noise)
        self._gather()
        self.theta = self.identifier.update(self.plan[0], self.meas_pos, self.meas_force)

    def _gather(self) -> None:
        self.times = np.array([e.plant.time for e in self.envs])
        self.meas_pos = np.stack([e.meas.handle_position for e in self.envs])
        self.meas_force = np.stack([e.meas.interaction_force for e in self.envs])
        self.meas_torque = np.stack([e.meas.joint_torque for e in self.envs])
        self.plan = self.task.evaluate(self.times)

    def _reward_terms(self) -> tuple[np.ndarray, np.ndarray]:
        e0 = self.envs[0]
        force = np.stack([e.plant.interaction_force() for e in self.envs])
        vel = np.stack([e.plant.handle_velocity() for e in self.envs])
        err = self.plan[0] - np.stack([e.plant.handle_position() for e in self.envs])
        return e0.a1 * np.sum(force * vel, axis=1), -np.sum((e0.a2 * err) ** 2, axis=1)

    def _observation(self) -> np.ndarray:
        x_d, v_d, _ = self.plan
        return build_observation(
            self.meas_pos,
            self.identifier.velocity,
            x_d,
            v_d,
            self.meas_force,
            self.times / self.task.total_time,
            self.stiffness,
            self.theta,
        )

    def _info(self, i: int, power: float, error: float) -> dict[str, Any]:
        e = self.envs[i]
        return {
            "time": self.times[i],
            "reward_power": float(power),
            "reward_error": float(error),
            "human_stiffness": e.state.stiffness.copy(),
            "human_damping": e.state.damping.copy(),
            "estimated_stiffness": self.theta[i, :, 0].copy(),
            "estimated_damping": self.theta[i, :, 1].copy(),
            "robot_stiffness": self.stiffness[i].copy(),
            "requested_stiffness": self.requested[i].copy(),
            "energy_margin": float(self.limiter.tank[i]),
        }
