"""N arms at once on the compiled chain and batched physics, without stable-baselines3.

:class:`BatchedArms` steps ``n_envs`` copies of :class:`~rehab_env.env.RehabArmEnv`'s
task, on the compiled chain of :mod:`rehab_env.hotpath` (the code the single environment
runs as a batch of one). How the physics is stepped:

    physics="compiled" (the default) one compiled call per action for all the arms
                       (:func:`rehab_env.hotpath.run_actions_parallel`): a ``prange`` over
                       the arms on ``threads`` of numba's threads, each arm's whole action
                       period (chain and MuJoCo's ``mj_step`` from C, :mod:`rehab_env.mjc`)
                       on its own env's MjData, in place; no Python per control step
    physics="loop"     per control step, the chain's two kernels for all the arms and one
                       ``mj_step(nstep)`` per arm from Python, in this thread (the
                       reference the compiled batch is tested equal to)

Both give every number of N single environments with the same seeds, bit for bit (tests);
an arm's numbers do not depend on the thread that runs it or on the other arms. (A third
physics, ``mujoco.rollout`` on groups of arms in Python threads, was removed: at 64 arms
the compiled batch was faster on one thread and on two, measured, issue 23.)

Per arm, and only at reset: the person (each arm's own seeded generator), the plan and
person tables, the hand mass (each arm keeps its own ``MjModel``), and the person's
parameters and starting adaptive state (rows of ``ChainState.person_params`` and
``person_state``; ``set_options([{"human": ..., "person_state": ...}, ...])`` gives each
arm its own, ``get_attr("person_state")`` reads them back). Per agent step, each
arm draws its sensor noise from its own generator in the single env's order. The arms'
:class:`RehabArmEnv` objects in ``envs`` serve resets, random streams and rendering; their
chain states are brought up to date by :meth:`BatchedArms.sync_plants`. (Both physics step
each env's own MjData; the batch's ``ctrl``, ``_act`` and ``_sens`` arrays belong to the
loop path and hold the reset state only with compiled physics. The batch then owns those
MjData: an env's ``reset``, ``step`` or plant call made through ``env_method`` moves that
arm's physics under the batch's chain state; reset arms through the batch.)

Autoreset. Episodes are all the same length, so arms usually finish together; an arm can
end alone after a reset of its own (or a diverged simulation, ``terminated``).

    BatchedArms     SB3's convention: an arm whose episode ends is reset in the same
                        ``step`` (its last observation is ``terminal_observation`` in its
                        info, ``TimeLimit.truncated`` whether the time ran out).
    RehabArmVectorEnv   Gymnasium's ``autoreset_mode``, as ``SyncVectorEnv`` runs it:
                        ``NEXT_STEP`` (the default, Gymnasium's: the step after an arm's
                        end resets it and ignores its action), ``SAME_STEP`` (reset in the
                        same step, ``final_obs`` / ``final_info`` in the infos; the batch's
                        SB3 step underneath) or ``DISABLED`` (the caller resets the arms with
                        ``reset(options={"reset_mask": mask})``).

A ``NEXT_STEP`` step in which some arms reset steps only the others (the compiled call's
``rows``; with loop physics the remaining arms in copies of their rows,
:meth:`BatchedArms._subgroup`), so the resetting arms' physics and random streams stay
those of their single envs; when every arm resets, nothing is stepped. A step of every arm
runs in place.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from controllers.observation import OBS_SIZE
from controllers.stiffness import action_to_stiffness
from rehab_env.env import RehabArmEnv, chain_infos, chain_observation, infos_from_buffer
from rehab_env.hotpath import (
    INFO_SIZE,
    NOISE_PER_STEP,
    NUMBA_THREADS,
    PERSON_COLUMNS,
    PLAN_COLUMNS,
    REWARD_COLUMNS,
    ChainState,
    parallel_launch,
    true_signals,
)
from rehab_env.mjc import ArmPointers

#: How :class:`BatchedArms` steps its arms' physics (module docstring).
BATCH_PHYSICS = ("compiled", "loop")
#: Settings every arm of a batch shares (the kernels run on ``envs[0]``'s parameters).
SHARED_SETTINGS = ("power_reward_weight", "error_cost_weight", "passivity_filter", "noise", "k_min", "k_max")


@dataclass
class _Group:
    """Arms stepped by the loop physics and the batch's arrays they use: every arm in the
    batch's own arrays, or (a subgroup, :meth:`BatchedArms._subgroup`, a step of some arms
    only) the arms ``arms`` in copies of the batch's rows, written back after the step."""

    state: ChainState
    person: np.ndarray
    probe: np.ndarray
    noise: np.ndarray
    ctrl: np.ndarray
    act: np.ndarray
    sens: np.ndarray
    arms: list[int]  # the arms, in order
    chain: Any = None


@dataclass
class BatchSnapshot:
    """Every arm of a :class:`BatchedArms` as it was (:meth:`BatchedArms.snapshot`), to put
    back (:meth:`BatchedArms.restore`): the batch's rows that a reset writes and a step
    changes (chain state, controls, tables, physics states, step counts) and per arm its
    env's ``MjData`` (all of it, ``mj_copyData``: the warning counters too) and its noise
    stream's state (``np_random.bit_generator.state``)."""

    arrays: dict[str, np.ndarray]
    state: dict[str, np.ndarray]
    data: list[mujoco.MjData]
    rng: list[Mapping[str, Any]]


class BatchedArms:
    """``n_envs`` rehabilitation arms stepped together, with SB3's ``VecEnv`` interface.

    The methods and their conventions are stable-baselines3's ``VecEnv``
    (``reset() -> obs``, ``step(actions) -> obs, rewards, dones, infos``, an arm reset in the
    step that ends it), but the class does not need stable-baselines3: SB3's own
    ``VecEnv`` subclass is :class:`agents.vec_env.BatchedRehabArm` (the rl extra), and
    Gymnasium's vector env over the same arms is :class:`RehabArmVectorEnv`.

    Args:
        n_envs: number of arms.
        physics: ``"compiled"`` (one compiled call per action, the arms over ``threads`` of
            numba's threads) or ``"loop"`` (one thread, one ``mj_step`` per arm).
        threads: threads for ``"compiled"`` (at most ``n_envs`` and numba's
            ``NUMBA_NUM_THREADS``, the cores by default); ``"loop"`` runs on one.
        **env_kwargs: arguments of :class:`~rehab_env.env.RehabArmEnv`, the same for every arm.
    """

    def __init__(
        self, n_envs: int = 64, physics: str = "compiled", threads: int = 2, **env_kwargs: Any
    ) -> None:
        if physics not in BATCH_PHYSICS:
            raise ValueError(f"physics must be one of {BATCH_PHYSICS}, got {physics!r}")
        if int(n_envs) != n_envs or n_envs < 1:
            raise ValueError(f"n_envs must be a positive integer, got {n_envs!r}")
        if int(threads) != threads or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads!r}")
        if env_kwargs.get("task_distribution") is not None or env_kwargs.get("observation", "v0") != "v0":
            raise ValueError(
                "the batched arms share one plan and write v0's observation, so they take neither "
                f"task_distribution={env_kwargs.get('task_distribution')!r} nor "
                f"observation={env_kwargs.get('observation', 'v0')!r} (RehabArm-v1's settings); step "
                "RehabArm-v1 as single envs: gymnasium.make_vec(..., vectorization_mode='sync') or "
                "SB3's DummyVecEnv (rehab train --env v1 does)"
            )
        self.envs = [RehabArmEnv(**env_kwargs) for _ in range(n_envs)]
        e = self.envs[0]
        self._plants_synced = True
        # What SB3's VecEnv.__init__ sets (agents.vec_env.BatchedRehabArm does not call it).
        self.num_envs = n_envs
        self.observation_space, self.action_space = e.observation_space, e.action_space
        self.render_mode = e.render_mode
        self.metadata = {"render_modes": ["human", "rgb_array"] if self.render_mode == "rgb_array" else
                         [self.render_mode] if self.render_mode is not None else []}  # fmt: skip
        self.physics = physics
        # numba's threads: at most those it started with
        self.threads = 1 if physics == "loop" else min(int(threads), n_envs, NUMBA_THREADS)
        self.chain = e.compiled  # the same parameters for every arm
        self.dt, self.n_sub, self.n_ctrl, self.n_steps = e.control_dt, e.n_sub, e.n_ctrl, e.n_steps
        model = e.plant.model
        rows = self.n_steps * self.n_ctrl + 2  # the tables' length, as the single env's reset makes them
        self.state = ChainState.zeros(n_envs)
        self.elapsed_steps = np.zeros(n_envs, dtype=int)
        self.ctrl = np.zeros((n_envs, model.nu))
        self._plan = np.zeros((rows, len(PLAN_COLUMNS)))
        self._person = np.zeros((n_envs, rows, len(PERSON_COLUMNS)))
        self._probe = np.zeros((n_envs, rows, 2))
        self._noise = np.zeros((n_envs, self.n_ctrl, NOISE_PER_STEP))
        self._act = np.zeros((n_envs, model.na))
        self._sens = np.zeros((n_envs, model.nsensordata))
        # the compiled action: every arm on its own env's MjData, in place (rows of the batch)
        self._all_rows = np.arange(n_envs, dtype=np.int64)
        self._actions64 = np.zeros((n_envs, 2))
        self._obs_buffer = np.zeros((n_envs, OBS_SIZE), dtype=np.float32)
        self._info_buffer = np.zeros((n_envs, INFO_SIZE))
        arms = [(e.plant.model, e.plant.data) for e in self.envs]
        self._pointers = ArmPointers(arms) if physics == "compiled" else None
        self._bound = self.chain.bind(self.state)
        # the loop physics' arms: every arm, in the batch's own arrays and binding
        self._group = _Group(self.state, self._person, self._probe, self._noise, self.ctrl, self._act,
                             self._sens, list(range(n_envs)), self._bound)  # fmt: skip
        self._models_by_mass: dict[tuple[float, ...], mujoco.MjModel] = {}
        self._seeds: list[int | None] = [None] * n_envs
        self._options_list: list[dict | None] = [None] * n_envs
        self._actions = np.zeros((n_envs, 2))
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(n_envs)]
        self.last_terminated, self.last_truncated = np.zeros(n_envs, dtype=bool), np.zeros(n_envs, dtype=bool)
        self.last_rewards = np.zeros(n_envs)

    # ------------------------------------------------------------------ VecEnv API
    def _get_indices(self, indices: None | int | Any) -> list[int]:
        """SB3's indices: None (every arm), one int, or an iterable of ints."""
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def step(self, actions: np.ndarray):
        """One action per arm: ``step_async`` then ``step_wait`` (SB3's ``VecEnv.step``)."""
        self.step_async(actions)
        return self.step_wait()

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
        actions = np.asarray(actions, dtype=float).reshape(self.num_envs, 2)
        if not np.all(np.isfinite(actions)):
            raise ValueError(f"actions must be finite, got {actions!r}")
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, infos = self._advance(self._actions)
        dones = terminated | truncated
        self.last_terminated, self.last_truncated, self.last_rewards = terminated, truncated, reward
        if np.any(dones):
            done = np.flatnonzero(dones)
            for i in done:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            self._reset_rows(done)
            obs[done] = self._observation()[done]
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.sync_plants()
        for e in self.envs:
            e.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        self.sync_plants()
        return [getattr(self.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute of the arms' envs. The chain's settings (``SHARED_SETTINGS``)
        are one set for the whole batch: set them for every arm (``indices=None``)."""
        idx = list(self._get_indices(indices))
        if attr_name in SHARED_SETTINGS and sorted(idx) != list(range(self.num_envs)):
            raise ValueError(
                f"{attr_name} is shared by every arm of the batch (one compiled chain); "
                "set it for all arms (indices=None)"
            )
        for i in idx:
            setattr(self.envs[i], attr_name, value)  # envs[0] carries the batch's chain parameters

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        self.sync_plants()
        return [
            getattr(self.envs[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        self.sync_plants()
        return [e.render() for e in self.envs]

    #: The batch's arrays a :class:`BatchSnapshot` keeps (those the physics in use has).
    SNAPSHOT_ARRAYS = ("ctrl", "_sens", "_act", "_plan", "_person", "_probe", "elapsed_steps")

    def snapshot(self) -> BatchSnapshot:
        """Every arm as it is now. Taken right after a reset of every arm, :meth:`restore` is
        that reset again, bit for bit (a test), at a fraction of its cost (no person, tables
        or plant rebuilt): the planner's evaluator restarts its episodes this way."""
        data = []
        for e in self.envs:
            d = mujoco.MjData(e.plant.model)
            mujoco.mj_copyData(d, e.plant.model, e.plant.data)
            data.append(d)
        return BatchSnapshot(
            {a: getattr(self, a).copy() for a in self.SNAPSHOT_ARRAYS},
            {f.name: getattr(self.state, f.name).copy() for f in fields(ChainState)},
            data,
            [e.np_random.bit_generator.state for e in self.envs],
        )

    def restore(self, snap: BatchSnapshot) -> None:
        """Put every arm back as :meth:`snapshot` found it. The envs' own copies of the chain
        state lag until the batch syncs them, as after any step."""
        for a, values in snap.arrays.items():
            np.copyto(getattr(self, a), values)
        for name, values in snap.state.items():
            np.copyto(getattr(self.state, name), values)
        for e, d, rng in zip(self.envs, snap.data, snap.rng, strict=True):
            mujoco.mj_copyData(e.plant.data, e.plant.model, d)
            e.np_random.bit_generator.state = rng
        self._plants_synced = False

    def sync_plants(self) -> None:
        """Bring each arm's ``envs[i]`` up to the batch: its chain state and step count (the
        physics steps the env's own MjData). The batch steps the arms without their envs, so
        these lag until this runs; :meth:`get_images`, :meth:`get_attr`, :meth:`env_method`
        and :meth:`close` call it first."""
        if self._plants_synced:
            return
        for i, e in enumerate(self.envs):
            e.chain_state.copy_row(0, self.state, i)
            e.elapsed_steps = int(self.elapsed_steps[i])
        self._plants_synced = True

    # ------------------------------------------------------------------ internals
    def _advance(self, actions: np.ndarray, rows: np.ndarray | None = None):
        """One action period of the arms ``rows`` (sorted indices; every arm when None),
        without resetting any: their observations, rewards (float64), terminated, truncated
        (arrays over ``rows``) and infos. Arms outside ``rows`` are not touched: their chain
        state, physics, step count and random stream stay as they were, so each arm's
        numbers are those of its single env whichever arms step with it."""
        st, e0 = self.state, self.envs[0]
        if self.physics == "compiled":
            obs, infos = self._run_compiled(actions, rows)
        elif rows is None:  # the common path: every arm, in place
            st.requested[:] = action_to_stiffness(actions, e0.k_min, e0.k_max)
            st.reward[:] = 0.0
            obs, infos = self._run_group(self._group)
        else:
            st.requested[rows] = action_to_stiffness(actions[rows], e0.k_min, e0.k_max)
            st.reward[rows] = 0.0
            sub = self._subgroup(rows)
            obs, infos = self._run_group(sub)
            self._scatter(sub)
        if rows is None:
            self.elapsed_steps += 1
            reward, bad, elapsed = st.reward, st.bad, self.elapsed_steps
        else:
            self.elapsed_steps[rows] += 1
            reward, bad, elapsed = st.reward[rows], st.bad[rows], self.elapsed_steps[rows]
        self._plants_synced = False
        if e0.session is not None:  # the session counters, as the single env's info has them
            for info, i in zip(infos, range(self.num_envs) if rows is None else rows, strict=True):
                info["trial"], info["session"] = self.envs[i].trial, self.envs[i].session_index
        power, error = reward[:, 0].copy(), reward[:, 1].copy()
        a, b = REWARD_COLUMNS[e0.reward_config.kind]  # the step reward's terms, as the single env's
        total = reward[:, a] + reward[:, b]
        arms = np.arange(self.num_envs) if rows is None else np.asarray(rows)
        stopped = st.safety[arms, 0] != 0
        for k in np.flatnonzero(stopped):  # the arms the safety monitor stopped, as single envs report it
            stop = e0._stop_report_of(st.safety[arms[k]], self.n_steps - int(elapsed[k]))
            assert stop is not None
            infos[k]["safety"] = stop
            total[k] -= stop["penalty"]
        finite = np.isfinite(power + error) & np.isfinite(total)
        terminated = (bad != 0) | stopped | ~np.all(np.isfinite(obs), axis=1) | ~finite
        truncated = elapsed >= self.n_steps
        return obs, total, terminated, truncated, infos

    def _run_compiled(
        self, actions: np.ndarray, rows: np.ndarray | None
    ) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """One action period of the arms ``rows`` (every arm when None) in one compiled call
        (:meth:`rehab_env.hotpath.BoundChain.run`), each arm on its own env's MjData, the arms
        over ``threads`` of numba's threads: their sensor noise first (each arm's own stream,
        in the single env's order), then their observations and infos."""
        arms = self._all_rows if rows is None else np.asarray(rows, dtype=np.int64)
        distinct = rows is None or len(np.unique(arms)) == len(arms)
        if not distinct or len(arms) and not 0 <= arms.min() <= arms.max() < self.num_envs:
            # two threads must never step one MjData
            raise ValueError(f"rows must be distinct arm indices in [0, {self.num_envs}), got {rows!r}")
        noise = self._noise
        for i in arms.tolist():
            self.envs[i].np_random.standard_normal(out=noise[i])
        self._actions64[arms] = actions if rows is None else actions[arms]
        e0, p = self.envs[0], self._pointers
        assert p is not None  # compiled physics
        args = (self._plan, self._person, self._probe, noise, p.table, p.dims, self.n_sub,
                (e0.k_min, e0.k_max), self._actions64, e0.task.total_time, arms, self._obs_buffer,
                self._info_buffer)  # fmt: skip
        if self.threads > 1:
            with parallel_launch(self.threads):
                self._bound.run(*args, parallel=True)
        else:
            self._bound.run(*args)
        return self._obs_buffer[arms], infos_from_buffer(self._info_buffer, arms)

    def _subgroup(self, rows: np.ndarray) -> _Group:
        """The arms ``rows`` in copies of their rows of the batch's arrays (the chain bound
        to the copy of their state); :meth:`_scatter` writes them back."""
        rows = np.asarray(rows, dtype=np.intp)
        state = ChainState(**{f.name: getattr(self.state, f.name)[rows] for f in fields(ChainState)})
        sub = _Group(
            state,
            self._person[rows],
            self._probe[rows],
            np.zeros((len(rows), self.n_ctrl, NOISE_PER_STEP)),
            self.ctrl[rows],
            self._act[rows],
            self._sens[rows],
            rows.tolist(),
        )
        sub.chain = self.chain.bind(state)
        return sub

    def _scatter(self, sub: _Group) -> None:
        """Write a subgroup's rows back into the batch's arrays."""
        rows = np.asarray(sub.arms, dtype=np.intp)
        for f in fields(ChainState):
            getattr(self.state, f.name)[rows] = getattr(sub.state, f.name)
        self.ctrl[rows] = sub.ctrl
        self._act[rows] = sub.act
        self._sens[rows] = sub.sens

    def _run_group(self, g: _Group) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """One action period of the arms of ``g`` from Python (the loop physics): their sensor
        noise (each arm's own stream, in the single env's order), every control step's
        compiled chain and each arm's ``n_sub`` physics steps, then their observations and
        infos."""
        envs = [self.envs[i] for i in g.arms]
        for k, e in enumerate(envs):
            e.np_random.standard_normal(out=g.noise[k])
        chain, plan = g.chain, self._plan
        for j in range(self.n_ctrl):
            chain.command(plan, g.person, g.probe, g.act, g.ctrl)
            for i, e in enumerate(envs):
                d = e.plant.data
                d.ctrl[:] = g.ctrl[i]
                mujoco.mj_step(e.plant.model, d, nstep=self.n_sub)
                g.sens[i] = d.sensordata
                g.act[i] = d.act
            chain.sense(g.sens, g.noise, j, plan, g.probe)
        st = g.state
        obs = chain_observation(st, plan, self.dt, self.envs[0].task.total_time)
        signals = true_signals(g.sens, self.chain.signal_columns, self.envs[0].plant.spring_stiffness)
        infos = chain_infos(st, plan, g.person, signals, self.dt, st.reward[:, 0], st.reward[:, 1])
        return obs, infos

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Reset the arms ``rows``: each through its own env (person, tables, first sample),
        then copied into the batch. Every arm's options are checked first: a refused option
        resets no arm."""
        for i in rows:
            RehabArmEnv.parse_reset_options(self._options_list[i])
        for i in rows:
            e = self.envs[i]
            if e.session is not None:  # the trial's end state, for the session's next trial
                e.chain_state.person_state[0] = self.state.person_state[i]
            _, self.reset_infos[i] = e.reset(seed=self._seeds[i], options=self._options_list[i])
            if e._plan.shape != self._plan.shape:
                raise RuntimeError(
                    f"arm {i}'s tables have {e._plan.shape[0]} rows, not {self._plan.shape[0]}"
                )
            self._plan[:] = e._plan
            self._person[i] = e._person[0]
            self._probe[i] = e._probe[0]
            if self._pointers is not None:  # compiled physics: arms of one hand mass share a model
                self._pointers.set_model(i, self._shared_model(e))
            self.state.copy_row(i, e.chain_state)
            self._sens[i] = e.plant.data.sensordata
            self._act[i] = e.plant.data.act
            self.ctrl[i] = e.plant.data.ctrl
            self.elapsed_steps[i] = 0
        if len(rows) == self.num_envs:
            self._plants_synced = True  # every plant was just reset; a partial reset leaves the others

    def _shared_model(self, e: RehabArmEnv) -> mujoco.MjModel:
        """A batch-owned copy of ``e``'s model, one per distinct hand mass. Models that
        differ only in how their mass was reached are bit-identical (``mj_setConst`` is
        deterministic), and one model for all arms keeps it in cache: 3 % faster physics."""
        key = tuple(e.plant.hand_mass().tolist())
        if key not in self._models_by_mass:
            self._models_by_mass[key] = copy.deepcopy(e.plant.model)
        return self._models_by_mass[key]

    def _observation(self) -> np.ndarray:
        return chain_observation(self.state, self._plan, self.dt, self.envs[0].task.total_time)


SB3_KEYS = ("terminal_observation", "TimeLimit.truncated")
#: What ``autoreset_mode`` takes besides an :class:`~gymnasium.vector.AutoresetMode`: its values.
AUTORESET_MODES = tuple(mode.value for mode in AutoresetMode)


def as_autoreset_mode(value: AutoresetMode | str) -> AutoresetMode:
    """``value`` as an :class:`~gymnasium.vector.AutoresetMode` (the enum or its value, as
    ``SyncVectorEnv`` takes it); anything else is a ``ValueError`` naming the allowed ones."""
    if isinstance(value, AutoresetMode):
        return value
    try:
        return AutoresetMode(value)
    except (ValueError, TypeError):
        pass
    raise ValueError(
        f"autoreset_mode must be an AutoresetMode or one of its values {list(AUTORESET_MODES)}, got {value!r}"
    )


class RehabArmVectorEnv(gym.vector.VectorEnv):
    """Gymnasium's ``VectorEnv`` over :class:`BatchedArms` (same arms, same numbers).

    ``autoreset_mode`` is Gymnasium's (:class:`~gymnasium.vector.AutoresetMode` or its value,
    as ``gymnasium.vector.SyncVectorEnv`` takes it), and each mode gives what
    ``SyncVectorEnv(..., autoreset_mode=mode)`` gives for N single environments with the
    same seeds, bit for bit (tests); ``metadata["autoreset_mode"]`` is the instance's mode:

    - ``NEXT_STEP`` (the default, Gymnasium's): an arm whose episode ends on step t is reset
      on step t+1, which ignores its action and returns its reset observation and info,
      reward 0 and ``terminated = truncated = False``. That step does not step the arm (its
      physics and random stream are those of its single env); the other arms step. When
      every arm ended together (equal-length episodes) the step is a reset of all of them.
    - ``SAME_STEP``: an arm whose episode ends is reset in the same call; its last
      observation and info are in ``infos["final_obs"]`` and ``infos["final_info"]`` (masks
      ``infos["_final_obs"]``, ``infos["_final_info"]``), the observation and the rest of
      its info are the reset's.
    - ``DISABLED``: no reset; reset the arms that ended with
      ``reset(options={"reset_mask": mask})`` (a boolean array, one per arm) before the
      next step, which otherwise raises ``RuntimeError``.

    ``reset(options={"reset_mask": mask})`` resets only the arms of ``mask`` (seeds as in a
    full reset, the other options go to each arm's env) in every mode, as in ``SyncVectorEnv``.
    Infos are dicts of per-arm arrays with ``_key`` masks, Gymnasium's vector convention.

    ``gymnasium.make_vec(ENV_ID, num_envs=N, autoreset_mode=mode)`` passes the mode here:
    Gymnasium 1.4's ``make_vec`` refuses ``vector_kwargs`` for a vector entry point (they
    are for ``SyncVectorEnv`` and ``AsyncVectorEnv``: ``vectorization_mode="sync"``).

    Args:
        num_envs: number of arms.
        physics, threads, **env_kwargs: as :class:`BatchedArms`.
        autoreset_mode: ``NEXT_STEP`` (default), ``SAME_STEP`` or ``DISABLED``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 64,
        physics: str = "compiled",
        threads: int = 2,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **env_kwargs: Any,
    ) -> None:
        self.autoreset_mode = as_autoreset_mode(autoreset_mode)
        self.batch = BatchedArms(num_envs, physics=physics, threads=threads, **env_kwargs)
        self.num_envs = num_envs
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = self.batch.observation_space
        self.single_action_space = self.batch.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=bool)  # the arms whose episode ended

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Seeds as SyncVectorEnv: an int gives arm i ``seed + i``; a list one per arm.
        ``options["reset_mask"]`` (bool array, one per arm) resets only those arms; the
        other arms' observations are their current ones, the infos only the reset arms'."""
        mask = None
        if options is not None and "reset_mask" in options:
            options = dict(options)  # the caller's dict is left as it was
            mask = self._reset_mask(options.pop("reset_mask"))
        super().reset(seed=seed if isinstance(seed, int) else None)  # the VectorEnv's own np_random
        b, n = self.batch, self.num_envs
        if isinstance(seed, int):
            b.seed(seed)
        elif seed is not None:
            if len(seed) != n:
                raise ValueError(f"give one seed per arm ({n}), got {len(seed)}")
            b._seeds = list(seed)
        b.set_options(options)
        if mask is None:
            obs = b.reset()
            rows = np.arange(n)
            self._autoreset[:] = False
        else:
            rows = np.flatnonzero(mask)
            b._reset_rows(rows)
            b._seeds, b._options_list = [None] * n, [None] * n
            obs = b._observation()
            self._autoreset[rows] = False
        infos: dict[str, Any] = {}
        for i in rows.tolist():
            infos = self._add_info(infos, b.reset_infos[i], i)
        return obs, infos

    def step(self, actions: np.ndarray):
        if self.autoreset_mode is AutoresetMode.SAME_STEP:
            return self._step_same_step(actions)
        b, n, ended = self.batch, self.num_envs, self._autoreset
        actions = np.asarray(actions, dtype=float).reshape(n, 2)
        if not np.all(np.isfinite(actions[~ended])):  # an arm being reset ignores its action
            raise ValueError(f"actions must be finite, got {actions!r}")
        arm_infos: list[dict[str, Any]]
        if not ended.any():  # the common path: every arm steps
            obs, rewards, terminated, truncated, arm_infos = b._advance(actions)
        elif self.autoreset_mode is AutoresetMode.DISABLED:
            raise RuntimeError(
                f"arms {np.flatnonzero(ended).tolist()} ended their episodes and autoreset_mode is "
                "DISABLED: reset them with reset(options={'reset_mask': mask}) before stepping"
            )
        else:  # NEXT_STEP: the arms that ended on the last step are reset, not stepped
            done, active = np.flatnonzero(ended), np.flatnonzero(~ended)
            rewards, terminated, truncated = np.zeros(n), np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
            arm_infos = [{} for _ in range(n)]
            if active.size:
                o, r, te, tr, step_infos = b._advance(actions, active)
                rewards[active], terminated[active], truncated[active] = r, te, tr
                for k, info in zip(active.tolist(), step_infos, strict=True):
                    arm_infos[k] = info
            b._reset_rows(done)
            obs = b._observation()
            if active.size:
                obs[active] = o
            for k in done.tolist():
                arm_infos[k] = b.reset_infos[k]
        infos: dict[str, Any] = {}
        for i, info in enumerate(arm_infos):
            infos = self._add_info(infos, info, i)
        self._autoreset = terminated | truncated
        return obs, rewards, terminated, truncated, infos

    def _step_same_step(self, actions: np.ndarray):
        """``SAME_STEP``: the batch's own step (SB3's reset in the same call), its infos in
        Gymnasium's form."""
        obs, _, dones, step_infos = self.batch.step(actions)
        infos: dict[str, Any] = {}
        for i, info in enumerate(step_infos):
            info = {k: v for k, v in info.items() if k not in SB3_KEYS}
            if dones[i]:  # reset in this step: the final obs and info, then the reset's info
                final = step_infos[i]["terminal_observation"]
                infos = self._add_info(infos, {"final_obs": final, "final_info": info}, i)
                info = self.batch.reset_infos[i]
            infos = self._add_info(infos, info, i)
        b = self.batch
        return obs, b.last_rewards.copy(), b.last_terminated.copy(), b.last_truncated.copy(), infos

    def _reset_mask(self, mask: Any) -> np.ndarray:
        """``options["reset_mask"]`` checked as ``SyncVectorEnv`` checks it."""
        if not isinstance(mask, np.ndarray):
            raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
        if mask.shape != (self.num_envs,):
            raise ValueError(
                f"`options['reset_mask']` must have shape `({self.num_envs},)`, got {mask.shape}"
            )
        if mask.dtype != np.bool_:
            raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
        if not np.any(mask):
            raise ValueError(f"`options['reset_mask']` must have at least one True value, got {mask}")
        return mask

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name`` of every arm's env (as ``SyncVectorEnv.get_attr``)."""
        return tuple(self.batch.get_attr(name))

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` on every arm: one value for all, or a list with one per arm."""
        if isinstance(values, list | tuple):
            if len(values) != self.num_envs:
                raise ValueError(f"give one value per arm ({self.num_envs}), got {len(values)}")
            if name in SHARED_SETTINGS and any(v != values[0] for v in values):
                raise ValueError(f"{name} is shared by every arm of the batch; give one value")
            values = values[0] if name in SHARED_SETTINGS else values
        if isinstance(values, list | tuple):
            for i, v in enumerate(values):
                self.batch.set_attr(name, v, indices=[i])
        else:
            self.batch.set_attr(name, values)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call method ``name`` of every arm's env (or read the attribute if not callable)."""
        self.batch.sync_plants()
        out = []
        for e in self.batch.envs:
            attr = getattr(e, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def close_extras(self, **kwargs: Any) -> None:
        self.batch.close()
