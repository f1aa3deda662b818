"""Side-by-side speed benchmark (``rehab bench``): the project's env against raw MuJoCo and
Gymnasium's Reacher-v5, measured in one run, medians over repeats.

    (a) raw physics from Python: ``mujoco.mj_step(model, data, nstep=N)`` on the project's
        MJCF, from the environment's reset state
    (b) raw physics from C: :func:`rehab_env.mjc.mj_step_n` (``mj_step`` called N times
        from numba, no Python between steps) on the same model and state: this machine's
        physics limit, MuJoCo's own ``mj_step``. The compiled action steps with
        :func:`rehab_env.mjc.step_physics`, which skips the sensor stage on every substep but
        the last of a control step (its readings would be overwritten; the state is the same
        bit for bit), so the env can run above this limit's share of its work
    (c) ``rehab_env/RehabArm-v0`` through ``gymnasium.make`` (default wrappers), random
        actions drawn before the timed runs: the default (compiled physics), with
        ``estimator="closed_loop"``, with every person feature, and with ``physics="python"``
        (the chain's kernels around ``mujoco.mj_step``, the previous way)
    (d) Gymnasium's ``Reacher-v5`` the same way, against (a) and (b) on Reacher's model

Prints agent steps per second, simulated seconds per wall second, the ratios env / Python
raw physics and env / compiled raw physics for every environment, and end-to-end figures
(Table 3 with both policies and one seed; SB3 SAC and PPO training throughput; 64 batched
arms with compiled physics on 2 of numba's threads against twice the single-core compiled
limit; the batch's rollout physics is gone, issue 23). Each ratio is the median over
repeats; within a repeat the env and both raw measurements alternate in short chunks, so a
slow spell of a shared machine hits every side. The machine's 1-minute load average is
read before and after the run. A per-control-step breakdown of RehabArm-v0 (the compiled
action, the physics inside it, the observation and info, the per-action Python) goes to
``results/bench_breakdown.csv``.
Writes ``results/bench.csv``.
"""

from __future__ import annotations

import copy
import os
import statistics
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast
from unittest import mock

import gymnasium as gym
import mujoco
import numpy as np
import pandas as pd

import rehab_env
from agents.config import config_from_hyperparams
from agents.registry import make_policy
from experiments.evaluation.episodes import run_policy_episode
from experiments.io import write_table
from experiments.paper.table3 import ENV_KWARGS, person
from rehab_env.env import RehabArmEnv
from rehab_env.human import EVERY_PERSON_FEATURE, profile_from_participation
from rehab_env.mjc import mj_step_n, replay_controls, step_physics
from rehab_env.reference import ReferenceEpisode

if TYPE_CHECKING:
    from gymnasium.envs.mujoco.mujoco_env import MujocoEnv

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
#: Threads of the batched arms and of their threaded physics limit (this machine has 2 cores).
BATCH_THREADS = 2


def _rate(fn: Callable[[], int]) -> float:
    """(work units done by ``fn``) / (wall seconds)."""
    start = time.perf_counter()
    n = fn()
    return n / (time.perf_counter() - start)


def _median_rate(fn: Callable[[], int], repeats: int) -> float:
    """Median over ``repeats`` of :func:`_rate`."""
    return statistics.median(_rate(fn) for _ in range(repeats))


def load_average() -> float:
    """The machine's 1-minute load average (``/proc/loadavg``'s first field; NaN where the
    system has none)."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return float("nan")


def _physics_data(model: mujoco.MjModel, state: np.ndarray | None) -> mujoco.MjData:
    """A fresh MjData of ``model`` at ``state`` (``mjSTATE_FULLPHYSICS``; the model's default
    state if None), forwarded."""
    data = mujoco.MjData(model)
    if state is not None:
        mujoco.mj_setState(model, data, state, STATE)
    mujoco.mj_forward(model, data)
    return data


def raw_physics_runner(
    model: mujoco.MjModel, steps: int, state: np.ndarray | None = None
) -> Callable[[], int]:
    """Open-loop ``mujoco.mj_step`` with ``nstep`` (one Python call per ``steps``) from
    ``state`` (``mjSTATE_FULLPHYSICS``; the model's default state if None); counts physics
    steps."""
    data = _physics_data(model, state)

    def run() -> int:
        mujoco.mj_step(model, data, nstep=steps)
        return steps

    return run


def compiled_physics_runner(
    model: mujoco.MjModel, steps: int, state: np.ndarray | None = None, n_sub: int | None = None
) -> Callable[[], int]:
    """Open-loop ``mj_step`` from C from ``state`` as :func:`raw_physics_runner`: the same
    steps, bit for bit, without the Python binding's call; counts physics steps. By default
    MuJoCo's own ``mj_step`` with its sensors on every step (:func:`rehab_env.mjc.mj_step_n`);
    with ``n_sub``, the env's loop (:func:`rehab_env.mjc.step_physics`) in calls of ``n_sub``
    steps, sensors on the last of each only (``steps`` a multiple of ``n_sub``)."""
    warm = _physics_data(model, state)  # held while the compiled loop steps it
    loop, chunk = (mj_step_n, steps) if n_sub is None else (step_physics, n_sub)
    if steps % chunk:
        raise ValueError(f"steps={steps} is not a multiple of n_sub={n_sub}")
    loop(model._address, warm._address, 1)  # load the compiled loop (cached on disk)
    data = _physics_data(model, state)

    def run() -> int:
        for _ in range(steps // chunk):
            loop(model._address, data._address, chunk)
        return steps

    return run


def one_core_arms_runner(
    model: mujoco.MjModel, state: np.ndarray, n_arms: int, steps: int
) -> Callable[[], int]:
    """The single-core compiled limit of ``n_arms`` arms: each arm's own MjData (one shared
    model, as the batched arms share one per hand mass) put back at ``state`` and stepped
    ``steps`` times by :func:`rehab_env.mjc.mj_step_n` (MuJoCo's own ``mj_step``, sensors on
    every step), one arm after another on the
    calling thread (as ``mujoco.rollout`` restarts from its initial state each call); counts
    physics steps."""
    datas = [_physics_data(model, state) for _ in range(n_arms)]
    mj_step_n(model._address, datas[0]._address, 1)  # load the compiled loop

    def run() -> int:
        _restart_and_step(model, datas, state, steps)
        return n_arms * steps

    return run


def _restart_and_step(
    model: mujoco.MjModel, datas: list[mujoco.MjData], state: np.ndarray, steps: int
) -> None:
    """Each of ``datas`` put back at ``state`` and stepped ``steps`` times from C, in turn."""
    for d in datas:
        mujoco.mj_setState(model, d, state, STATE)
        mj_step_n(model._address, d._address, steps)


def threaded_arms_runner(
    model: mujoco.MjModel, state: np.ndarray, n_arms: int, steps: int, threads: int
) -> tuple[Callable[[], int], Callable[[], None]]:
    """The ``threads``-core compiled limit of ``n_arms`` arms, measured rather than assumed:
    :func:`one_core_arms_runner`'s work split over ``threads`` Python threads, each stepping
    its share of the arms' MjData from C (``mj_step_n`` releases the GIL). Returns the
    runner (counting physics steps) and a close."""
    datas = [_physics_data(model, state) for _ in range(n_arms)]
    mj_step_n(model._address, datas[0]._address, 1)  # load the compiled loop
    shares = [datas[k::threads] for k in range(threads)]
    pool = ThreadPoolExecutor(threads)

    def run() -> int:
        list(pool.map(lambda ds: _restart_and_step(model, ds, state, steps), shares))
        return n_arms * steps

    return run, pool.shutdown


class _StepRecorder:
    """Stands in for the ``mujoco`` module inside :mod:`rehab_env.env`: its ``mj_step``
    records the controls it steps with, then steps (the env's ``physics="python"`` path)."""

    def __init__(self) -> None:
        self.controls: list[np.ndarray] = []

    def mj_step(self, model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        self.controls.append(data.ctrl.copy())
        mujoco.mj_step(model, data, nstep=nstep)

    def __getattr__(self, name: str) -> Any:
        return getattr(mujoco, name)


def own_physics_runner(steps: int, zero_actions: bool = False, **kwargs: Any) -> Callable[[], int]:
    """The physics of the env's own episodes, open loop: the episodes :func:`env_runner`
    steps first (``steps`` random actions drawn as it draws them, a reset at each end) are
    recorded, each episode's start state and every control step's controls, through the
    bit-identical ``physics="python"`` path; the runner replays them with
    :func:`rehab_env.mjc.replay_controls` (``mj_step`` from C, ``n_sub`` per control step).
    The env cannot be faster than this: it is the same physics on the same trajectory, without
    the chain. It differs from :func:`raw_physics_runner` (the arm released from its reset
    state with zero controls) by the solver work the trajectory's contacts and constraints ask
    for. ``zero_actions``: the episodes of zero actions instead (the breakdown's). Counts
    physics steps."""
    kwargs = {k: v for k, v in kwargs.items() if k != "physics"}  # the same trajectories either way
    env = gym.make(rehab_env.ENV_ID, physics="python", **kwargs)
    base = cast(RehabArmEnv, env.unwrapped)
    env.action_space.seed(0)
    episodes: list[tuple[np.ndarray, np.ndarray]] = []
    recorder = _StepRecorder()

    def start() -> None:
        state = np.empty(mujoco.mj_stateSize(base.plant.model, STATE))
        mujoco.mj_getState(base.plant.model, base.plant.data, state, STATE)
        episodes.append((state, np.empty(0)))

    env.reset(seed=0)
    start()
    actions = [np.zeros(2, np.float32) if zero_actions else env.action_space.sample() for _ in range(steps)]
    with mock.patch.object(rehab_env.env, "mujoco", recorder):
        for action in actions:
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                episodes[-1] = (episodes[-1][0], np.array(recorder.controls))
                recorder.controls = []
                env.reset()
                start()
    if recorder.controls:
        episodes[-1] = (episodes[-1][0], np.array(recorder.controls))
    episodes = [e for e in episodes if e[1].size]
    model, n_sub = base.plant.model, base.n_sub
    data = mujoco.MjData(model)
    env.close()

    def run() -> int:
        n = 0
        for state, controls in episodes:
            mujoco.mj_setState(model, data, state, STATE)
            replay_controls(model._address, data._address, data.ctrl.ctypes.data, controls, n_sub)
            n += len(controls) * n_sub
        return n

    run()  # load the compiled loop
    return run


def rehab_start_state() -> tuple[mujoco.MjModel, np.ndarray]:
    """RehabArm-v0's model and its state after ``reset``: the arm on the task's start, the
    hand gripping the handle. (At the MJCF's default qpos the grip is stretched by 0.8 m,
    a state the environment never runs.)"""
    env = RehabArmEnv()
    env.reset(seed=0)
    return env.plant.model, env.plant.get_state()


def env_runner(env_id: str, steps: int, **kwargs) -> tuple[Callable[[], int], float, Callable[[], None]]:
    """(runner counting agent steps with random actions, simulated s per agent step, close).
    The actions are drawn once, before any timed run (``action_space.sample`` costs about
    17 us a call here, which is the agent's time, not the environment's), and each run steps
    through the same ``steps`` of them."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(0)
    env.reset(seed=0)
    actions = [env.action_space.sample() for _ in range(steps)]

    def run() -> int:
        for action in actions:
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
        return steps

    run()  # warm up (compilation is cached on disk, but caches and branch predictors are not)
    dt = float(
        env.unwrapped.action_dt
        if hasattr(env.unwrapped, "action_dt")
        else cast("MujocoEnv", env.unwrapped).dt
    )
    return run, dt, env.close


def interleaved(
    runs: Sequence[tuple[Callable[[], int], float]],
    repeats: int,
    chunks: int = 5,
    spread: list[list[float]] | None = None,
) -> tuple[list[float], list[float]]:
    """Medians over ``repeats`` of each runner's rate, and of the first runner's simulated
    seconds per wall second over each runner's (1 for the first).

    ``runs`` are (runner counting its steps, simulated s of one counted step). Within a repeat
    the runners take turns in ``chunks`` short runs (ABCABC...) whose times are summed per
    runner, so a slow spell of a shared machine falls on every side. ``spread``, if given,
    receives one list per runner of every repeat's ratio."""
    rates: list[list[float]] = [[] for _ in runs]
    ratios: list[list[float]] = [[] for _ in runs]
    for _ in range(repeats):
        counts, times = [0] * len(runs), [0.0] * len(runs)
        for _ in range(chunks):
            start = time.perf_counter()
            for k, (fn, _) in enumerate(runs):
                counts[k] += fn()
                end = time.perf_counter()
                times[k], start = times[k] + end - start, end
        sim = [c / t * unit for c, t, (_, unit) in zip(counts, times, runs, strict=True)]
        for k, (c, t) in enumerate(zip(counts, times, strict=True)):
            rates[k].append(c / t)
            ratios[k].append(sim[0] / sim[k])
    if spread is not None:
        spread.extend(ratios)
    return [statistics.median(r) for r in rates], [statistics.median(r) for r in ratios]


def paired(
    env_run: Callable[[], int],
    env_unit: float,
    raw_run: Callable[[], int],
    raw_unit: float,
    repeats: int,
    chunks: int = 5,
    spread: list[float] | None = None,
) -> tuple[float, float, float]:
    """Medians over ``repeats`` of (env rate, raw rate, env sim s / raw sim s): env and raw
    alternate (ABAB..., :func:`interleaved`); ``*_unit`` is the simulated time of one counted
    step (s). ``spread``, if given, receives every repeat's ratio."""
    each: list[list[float]] = []
    (env_rate, raw_rate), (_, ratio) = interleaved(
        [(env_run, env_unit), (raw_run, raw_unit)], repeats, chunks, each
    )
    if spread is not None:
        spread.extend(each[1])
    return env_rate, raw_rate, ratio


def _action_call(env: RehabArmEnv, n_sub: int | None = None) -> Callable[[], None]:
    """One agent step's compiled action of ``env`` (``physics="compiled"``), the call its
    ``step`` makes (:meth:`rehab_env.hotpath.BoundChain.run`) with its own buffers, and
    nothing else (no noise draw, no observation copy, no info dict); ``n_sub=0``: the chain
    alone, the physics frozen."""
    p = env._pointers
    n = env.n_sub if n_sub is None else n_sub

    def call() -> None:
        env._bound.run(env._plan, env._person, env._probe, env._noise_buffer, p.table, p.dims, n,
                       (env.k_min, env.k_max), env._actions, env.task.total_time, env._rows,
                       env._obs_buffer, env._info_buffer)  # fmt: skip

    return call


#: A piece of the breakdown: (name, untimed preparation, timed run returning the control
#: steps it covered).
Piece = tuple[str, Callable[[], None], Callable[[], int]]


def _episode_of(env: RehabArmEnv, fn: Callable[[], None]) -> tuple[Callable[[], None], Callable[[], int]]:
    """(reset ``env`` to seed 0, ``fn`` once per agent step of an episode), for :func:`timed_in_turns`."""

    def prepare() -> None:
        env.reset(seed=0)

    def episode() -> int:
        for _ in range(env.n_steps):
            fn()
        return env.n_steps * env.n_ctrl

    return prepare, episode


def _gym_episode(**kwargs: Any) -> tuple[Callable[[], None], Callable[[], int], Callable[[], None]]:
    """(nothing to prepare, one episode of ``gymnasium.make(RehabArm-v0).step`` with zero
    actions, its reset included; close)."""
    genv = gym.make(rehab_env.ENV_ID, **kwargs)
    genv.reset(seed=0)
    inner = cast(RehabArmEnv, genv.unwrapped)
    action = np.zeros(2, np.float32)

    def episode() -> int:
        genv.reset()
        for _ in range(inner.n_steps):
            genv.step(action)
        return inner.n_steps * inner.n_ctrl

    return lambda: None, episode, genv.close


def timed_in_turns(pieces: Sequence[Piece], repeats: int) -> dict[str, float]:
    """Median over ``repeats`` of each piece's wall microseconds per control step. In each
    repeat the pieces run in turn (ABC...), each after its untimed preparation, so a slow
    spell of a shared machine falls on every piece; one untimed round first."""
    times: dict[str, list[float]] = {name: [] for name, _, _ in pieces}
    for r in range(repeats + 1):
        for name, prepare, run in pieces:
            prepare()
            start = time.perf_counter()
            n = run()
            if r:
                times[name].append((time.perf_counter() - start) / n * 1e6)
    return {name: statistics.median(t) for name, t in times.items()}


def control_step_breakdown(repeats: int) -> pd.DataFrame:
    """Microseconds per control step of RehabArm-v0's pieces, each timed alone over live
    episodes and all in turn (:func:`timed_in_turns`): the episode's own physics replayed from
    C (:func:`own_physics_runner`, zero actions), the compiled action with the physics frozen
    (the chain alone) and whole (:meth:`~rehab_env.hotpath.BoundChain.run`, one call per agent
    step of ``n_ctrl`` control steps), what the two cost together beyond their parts, the
    observation and info built in Python, ``gymnasium.make``'s ``env.step`` and what is left;
    for reference ``mujoco.mj_step(nstep)`` from Python (from the reset state), the
    ``physics="python"`` env and the numpy chain."""
    env = RehabArmEnv()
    env.reset(seed=0)
    n_act = env.n_sub * env.n_ctrl  # physics steps per agent step
    model, data = env.plant.model, copy.copy(env.plant.data)  # the reset state, stepped on its own
    start = env.plant.get_state()

    def physics(step: Callable[[], None]) -> tuple[Callable[[], None], Callable[[], int]]:
        def prepare() -> None:
            mujoco.mj_setState(model, data, start, STATE)

        def episode() -> int:
            for _ in range(env.n_steps):
                step()
            return env.n_steps * env.n_ctrl

        return prepare, episode

    def obs_and_info() -> None:
        env._obs_buffer[0].copy()
        env._info_of_buffer()

    closed = RehabArmEnv(estimator="closed_loop")
    gym_prepare, gym_run, gym_close = _gym_episode()
    py_prepare, py_run, py_close = _gym_episode(physics="python")
    ref = ReferenceEpisode({}, profile_from_participation(1.0), 0)
    requested = np.full(2, 100.0)

    def reference(n: int = 300) -> int:  # the same control step in plain numpy, as before
        for _ in range(n):
            ref.control_step(requested)
        return n

    own = own_physics_runner(env.n_steps, zero_actions=True)  # the same episode's physics
    frozen = RehabArmEnv()
    names = {
        "physics": "physics: the episode's own mj_steps replayed from C (recorded controls)",
        "chain": "chain and observation alone: the compiled action with the physics frozen",
        "together": "chain and physics together, beyond their parts (caches: action - physics - chain)",
        "action": f"compiled action: one run call per agent step of {env.n_ctrl} control steps",
        "closed": "compiled action, estimator closed_loop",
        "obs": "observation copy and info dict (Python), once per agent step",
        "total": "gymnasium.make env.step (+ reset), per control step",
        "rest": "rest: per-action Python, wrappers, reset",
        "py_physics": f"reference: mujoco.mj_step(nstep={n_act}) from Python, once per agent step",
        "py_total": "reference: gymnasium.make env.step (+ reset), physics python",
        "numpy": "numpy reference chain incl. physics (rehab_env.reference)",
    }
    us = timed_in_turns(
        [
            ("physics", lambda: None, lambda: own() // env.n_sub),
            ("chain", *_episode_of(frozen, _action_call(frozen, 0))),
            ("action", *_episode_of(env, _action_call(env))),
            ("closed", *_episode_of(closed, _action_call(closed))),
            ("obs", *_episode_of(env, obs_and_info)),
            ("total", gym_prepare, gym_run),
            ("py_physics", *physics(lambda: mujoco.mj_step(model, data, nstep=n_act))),
            ("py_total", py_prepare, py_run),
            ("numpy", lambda: None, reference),
        ],
        repeats,
    )
    gym_close()
    py_close()
    us["together"] = us["action"] - us["physics"] - us["chain"]
    us["rest"] = us["total"] - us["action"] - us["obs"]
    out = pd.DataFrame({"piece": list(names.values()), "us_per_control_step": [us[k] for k in names]})
    out["fraction_of_env_step"] = out.us_per_control_step / us["total"]
    return out


def end_to_end(repeats: int) -> dict[str, float]:
    """Wall seconds of Table 3 (both policies, one seed) and SB3 training steps/s on one
    environment (its default, compiled physics)."""
    import torch

    torch.set_num_threads(1)
    env = RehabArmEnv(**cast(dict[str, Any], ENV_KWARGS))

    def table3() -> float:
        start = time.perf_counter()
        for name in ("constant:100", "adaptive"):
            run_policy_episode(env, make_policy(name, env), 0, {"human": person(0)})
        return time.perf_counter() - start

    out = {"table3_two_policies_one_seed_s": statistics.median(table3() for _ in range(repeats))}
    from stable_baselines3 import PPO, SAC

    for algo, cls in (("sac", SAC), ("ppo", PPO)):
        cfg = config_from_hyperparams(algo, n_envs=1)  # the YAML scaled to one environment
        kwargs = dict(cfg.algo_kwargs)
        steps = 1500
        if algo == "sac":
            kwargs["learning_starts"] = 500
        model = cls("MlpPolicy", RehabArmEnv(**cfg.env_kwargs), seed=0, device="cpu", **kwargs)
        start = time.perf_counter()
        model.learn(steps)
        out[f"{algo}_train_steps_per_s_single_env"] = steps / (time.perf_counter() - start)
    return out


def batched(n_envs: int, repeats: int, steps: int = 10) -> dict[str, float]:
    """Simulated seconds per wall second of N batched arms, each physics against its limit,
    measured alternately with it in each repeat (:func:`paired`; min and max over repeats):

    - ``physics="compiled"`` on ``BATCH_THREADS`` of numba's threads against twice the
      single-core compiled limit (:func:`one_core_arms_runner`: the N arms' physics stepped
      from C on one thread, 1000 steps each, times 2), and against the same N arms stepped
      from C on ``BATCH_THREADS`` threads (:func:`threaded_arms_runner`).

    (The batch's ``physics="rollout"`` against ``mujoco.rollout``'s two-thread limit is no
    longer measured: issue 23 removed that physics, the compiled batch being faster.)
    """
    from agents.vec_env import BatchedRehabArm

    model, start = rehab_start_state()
    nstep = 1000
    h = model.opt.timestep
    out: dict[str, float] = {}

    def arms(physics: str) -> tuple[Callable[[], int], float, Callable[[], None]]:
        venv = BatchedRehabArm(n_envs, physics=physics, threads=BATCH_THREADS)
        venv.seed(0)
        venv.reset()
        actions = np.zeros((n_envs, 2), np.float32)

        def run() -> int:
            for _ in range(steps):
                venv.step(actions)
            return steps * n_envs

        run()  # warm up
        return run, venv.envs[0].action_dt, venv.close

    def record(physics: str, run: Callable[[], int], dt: float, raw: Callable[[], int], unit: float) -> float:
        ratios: list[float] = []
        env_rate, raw_rate, ratio = paired(run, dt, raw, unit, repeats, spread=ratios)
        key = f"batched{n_envs}_{physics}"
        out[f"{key}_sim_s_per_wall_s"] = env_rate * dt
        limit = "over_twice_one_core" if physics == "compiled" else "over_raw"
        out[f"{key}_{limit}"] = ratio
        out[f"{key}_{limit}_min"], out[f"{key}_{limit}_max"] = min(ratios), max(ratios)
        return raw_rate

    run, dt, close = arms("compiled")
    one_core = record("compiled", run, dt, one_core_arms_runner(model, start, n_envs, nstep), 2 * h)
    threaded, stop = threaded_arms_runner(model, start, n_envs, nstep, BATCH_THREADS)
    spread: list[list[float]] = []
    rates, ratios = interleaved([(run, dt), (threaded, h)], repeats, spread=spread)
    close()
    stop()
    out["one_core_compiled_sim_s_per_wall_s"] = one_core * h
    out["twice_one_core_compiled_sim_s_per_wall_s"] = 2 * one_core * h
    # what the cores give the physics together, measured: the limit the batch is really held to
    out["threads_compiled_sim_s_per_wall_s"] = rates[1] * h
    out[f"batched{n_envs}_compiled_over_threads_physics"] = ratios[1]
    out[f"batched{n_envs}_compiled_over_threads_physics_min"] = min(spread[1])
    out[f"batched{n_envs}_compiled_over_threads_physics_max"] = max(spread[1])
    return out


def ppo_batched_throughput(n_envs: int = 16, steps: int = 2048) -> float:
    """SB3 PPO's training steps/s on ``n_envs`` batched arms (their default, compiled
    physics, ``BATCH_THREADS`` threads)."""
    from stable_baselines3 import PPO

    from agents.vec_env import BatchedRehabArm

    venv = BatchedRehabArm(n_envs, threads=BATCH_THREADS)
    model = PPO("MlpPolicy", venv, n_steps=steps // n_envs, batch_size=256, seed=0, device="cpu")
    start = time.perf_counter()
    model.learn(steps)
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return rate


#: The environments of bench.csv: (row name, Gymnasium id, make's keyword arguments).
ROWS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("RehabArm-v0", rehab_env.ENV_ID, {}),
    ("RehabArm-v0, estimator closed_loop", rehab_env.ENV_ID, {"estimator": "closed_loop"}),
    ("RehabArm-v0, every person feature", rehab_env.ENV_ID, {"human": EVERY_PERSON_FEATURE}),
    ("RehabArm-v0, physics python", rehab_env.ENV_ID, {"physics": "python"}),
    ("Reacher-v5", "Reacher-v5", {}),
)


def run(out: Path, repeats: int = 5, env_steps: int = 300, physics_steps: int = 20000) -> pd.DataFrame:
    load_before = load_average()
    ours, start = rehab_start_state()
    # its default state is near its reset state
    reacher = cast("MujocoEnv", gym.make("Reacher-v5").unwrapped).model
    rows = []
    for name, env_id, kwargs in ROWS:
        model, state = (reacher, None) if env_id == "Reacher-v5" else (ours, start)
        run_env, dt, close = env_runner(env_id, env_steps, **kwargs)
        h = model.opt.timestep
        spread: list[list[float]] = []
        runners = [
            (run_env, dt),
            (raw_physics_runner(model, physics_steps, state), h),
            (compiled_physics_runner(model, physics_steps, state), h),
        ]
        if env_id != "Reacher-v5":  # the env's own trajectories' physics
            runners.append((own_physics_runner(env_steps, **kwargs), h))
        rates, ratios = interleaved(runners, repeats, spread=spread)
        (rate, raw, compiled), (over_raw, over_compiled) = rates[:3], ratios[1:3]
        close()
        own = (
            {
                "own_physics_steps_per_s": rates[3],
                "own_over_raw": rates[3] / raw,
                "env_over_own_physics": ratios[3],
                "env_over_own_physics_min": min(spread[3]),
                "env_over_own_physics_max": max(spread[3]),
            }
            if len(runners) == 4
            else {}
        )
        rows.append(
            {
                "environment": name,
                "raw_physics_steps_per_s": raw,
                "raw_sim_s_per_wall_s": raw * h,
                "compiled_physics_steps_per_s": compiled,
                "compiled_sim_s_per_wall_s": compiled * h,
                "compiled_over_raw": compiled / raw,
                "env_steps_per_s": rate,
                "env_sim_s_per_wall_s": rate * dt,
                "env_over_raw": over_raw,
                "env_over_raw_min": min(spread[1]),
                "env_over_raw_max": max(spread[1]),
                "env_over_compiled": over_compiled,
                "env_over_compiled_min": min(spread[2]),
                "env_over_compiled_max": max(spread[2]),
                "physics_timestep_s": h,
                "agent_step_s": dt,
                **own,
            }
        )
    table = pd.DataFrame(rows)
    e2e = end_to_end(max(1, repeats // 2))
    e2e |= batched(64, max(repeats, 9))  # the noisiest figure on a shared machine: more repeats
    e2e["ppo_train_steps_per_s_batched16"] = ppo_batched_throughput()
    breakdown = control_step_breakdown(repeats)
    e2e["load_before"], e2e["load_after"] = load_before, load_average()
    for key, value in e2e.items():
        table[key] = value
    meta = {"repeats": repeats, "env_steps": env_steps, "physics_steps": physics_steps}
    meta["cpu_count"] = os.cpu_count() or 0
    write_table(table, out / "bench.csv", meta)
    write_table(breakdown, out / "bench_breakdown.csv", meta)
    table.attrs["breakdown"] = breakdown
    return table


def print_table(table: pd.DataFrame) -> None:
    for _, r in table.iterrows():
        print(
            f"{r.environment:36s} raw {r.raw_physics_steps_per_s:7.0f} (Python) "
            f"{r.compiled_physics_steps_per_s:7.0f} (C) steps/s | env {r.env_steps_per_s:7.0f} steps/s = "
            f"{r.env_sim_s_per_wall_s:6.1f}x real time | env/raw {r.env_over_raw:.3f}, "
            f"env/compiled {r.env_over_compiled:.3f}"
        )
    r = table.iloc[0]
    print(f"Table 3 (two policies, one seed): {r.table3_two_policies_one_seed_s:.2f} s wall")
    print(
        f"SB3 training, single env: SAC {r.sac_train_steps_per_s_single_env:.0f} steps/s, "
        f"PPO {r.ppo_train_steps_per_s_single_env:.0f} steps/s; PPO on 16 batched arms "
        f"{r.ppo_train_steps_per_s_batched16:.0f} steps/s"
    )
    print(
        f"64 batched arms, compiled ({BATCH_THREADS} threads): "
        f"{r.batched64_compiled_sim_s_per_wall_s:.0f} sim s / wall s, "
        f"{r.batched64_compiled_over_twice_one_core:.2f} of twice the single-core compiled limit "
        f"({r.twice_one_core_compiled_sim_s_per_wall_s:.0f})"
    )
    print(f"1-minute load average: {r.load_before:.2f} before, {r.load_after:.2f} after")
    breakdown = table.attrs.get("breakdown")
    if breakdown is not None:
        print("RehabArm-v0 per control step (10 ms simulated):")
        for _, b in breakdown.iterrows():
            print(f"  {b.piece:72s} {b.us_per_control_step:7.1f} us  {b.fraction_of_env_step:6.1%}")
