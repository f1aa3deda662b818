"""Side-by-side speed benchmark (``rehab bench``): the project's env against raw MuJoCo and
Gymnasium's Reacher-v5, measured in one run, medians over repeats.

    (a) raw physics: ``mujoco.mj_step(model, data, nstep=N)`` on the project's MJCF
    (b) ``rehab_env/RehabArm-v0`` through ``gymnasium.make`` (default wrappers), random actions
    (c) Gymnasium's ``Reacher-v5`` the same way
    (d) raw ``mj_step`` on Reacher's model

Prints agent steps per second, simulated seconds per wall second, the ratio env / raw
physics for both environments, and end-to-end figures (Table 3 with both policies and one
seed; SB3 SAC and PPO training throughput). Writes ``results/bench.csv``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pandas as pd

import rehab_env
from experiments.io import write_table


def _median_rate(fn: Callable[[], int], repeats: int) -> float:
    """Median over ``repeats`` of (work units done by ``fn``) / (wall seconds)."""
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        n = fn()
        rates.append(n / (time.perf_counter() - start))
    return statistics.median(rates)


def raw_physics(model: mujoco.MjModel, steps: int, repeats: int) -> float:
    """Physics steps per second of open-loop ``mj_step`` with ``nstep`` (no Python per step)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    def run() -> int:
        mujoco.mj_step(model, data, nstep=steps)
        return steps

    return _median_rate(run, repeats)


def env_rate(env_id: str, steps: int, repeats: int, **kwargs) -> tuple[float, float]:
    """(agent steps per second, simulated seconds per agent step) with random actions."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(0)
    env.reset(seed=0)

    def run() -> int:
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()
        return steps

    rate = _median_rate(run, repeats)
    dt = float(env.unwrapped.action_dt if hasattr(env.unwrapped, "action_dt") else env.unwrapped.dt)
    env.close()
    return rate, dt


def end_to_end(repeats: int) -> dict[str, float]:
    """Wall seconds of Table 3 (both policies, one seed) and SB3 training steps/s."""
    import torch

    from agents.config import config_from_hyperparams
    from controllers.policies import ConstantStiffness, PaperAdaptive
    from experiments.episodes import run_policy_episode
    from experiments.table3 import ENV_KWARGS, person
    from rehab_env.env import RehabArmEnv

    torch.set_num_threads(1)
    env = RehabArmEnv(**ENV_KWARGS)

    def table3() -> float:
        start = time.perf_counter()
        for pol in (ConstantStiffness(100.0), PaperAdaptive.from_env(env)):
            run_policy_episode(env, pol, 0, {"human": person(0)})
        return time.perf_counter() - start

    out = {"table3_two_policies_one_seed_s": statistics.median(table3() for _ in range(repeats))}
    from stable_baselines3 import PPO, SAC

    for algo, cls in (("sac", SAC), ("ppo", PPO)):
        cfg = config_from_hyperparams(algo)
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
    """Simulated seconds per wall second of N arms (loop and rollout physics) against the
    two-thread raw limit: the same MJCF stepped open loop by ``mujoco.rollout``."""
    from mujoco import rollout

    from rehab_env.vector import BatchedRehabArm

    out: dict[str, float] = {}
    for physics in ("loop", "rollout"):
        venv = BatchedRehabArm(n_envs, physics=physics)
        venv.seed(0)
        venv.reset()
        actions = np.zeros((n_envs, 2), np.float32)

        def run(venv=venv, actions=actions) -> int:
            for _ in range(steps):
                venv.step(actions)
            return steps * n_envs

        out[f"batched{n_envs}_{physics}_sim_s_per_wall_s"] = (
            _median_rate(run, repeats) * venv.envs[0].action_dt
        )
        venv.close()
    plant = rehab_env.RehabPlant()
    plant.reset([0.5, 0.0])
    state = np.tile(plant.get_state(), (n_envs, 1))
    nstep = 1000
    ctrl = np.zeros((n_envs, nstep, plant.model.nu))
    with rollout.Rollout(nthread=2) as r:
        datas = [mujoco.MjData(plant.model) for _ in range(2)]

        def raw() -> int:
            r.rollout(plant.model, datas, state, ctrl, nstep=nstep)
            return n_envs * nstep

        out["rollout_2_threads_raw_sim_s_per_wall_s"] = _median_rate(raw, repeats) * plant.model.opt.timestep
    for physics in ("loop", "rollout"):
        out[f"batched{n_envs}_{physics}_over_raw"] = (
            out[f"batched{n_envs}_{physics}_sim_s_per_wall_s"] / out["rollout_2_threads_raw_sim_s_per_wall_s"]
        )
    return out


def ppo_batched_throughput(n_envs: int = 16, steps: int = 2048) -> float:
    from stable_baselines3 import PPO

    from rehab_env.vector import BatchedRehabArm

    venv = BatchedRehabArm(n_envs, physics="rollout")
    model = PPO("MlpPolicy", venv, n_steps=steps // n_envs, batch_size=256, seed=0, device="cpu")
    start = time.perf_counter()
    model.learn(steps)
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return rate


def run(out: Path, repeats: int = 5, env_steps: int = 300, physics_steps: int = 20000) -> pd.DataFrame:
    ours = rehab_env.RehabPlant().model
    reacher = gym.make("Reacher-v5").unwrapped.model
    rows = []
    for name, env_id, model in (
        ("RehabArm-v0", rehab_env.ENV_ID, ours),
        ("Reacher-v5", "Reacher-v5", reacher),
    ):
        raw = raw_physics(model, physics_steps, repeats)
        rate, dt = env_rate(env_id, env_steps, repeats)
        raw_sim = raw * model.opt.timestep
        rows.append(
            {
                "environment": name,
                "raw_physics_steps_per_s": raw,
                "raw_sim_s_per_wall_s": raw_sim,
                "env_steps_per_s": rate,
                "env_sim_s_per_wall_s": rate * dt,
                "env_over_raw": rate * dt / raw_sim,
                "physics_timestep_s": model.opt.timestep,
                "agent_step_s": dt,
            }
        )
    table = pd.DataFrame(rows)
    e2e = end_to_end(max(1, repeats // 2))
    e2e |= batched(64, max(1, repeats // 2))
    e2e["ppo_train_steps_per_s_batched16"] = ppo_batched_throughput()
    for key, value in e2e.items():
        table[key] = value
    write_table(
        table, out / "bench.csv", {"repeats": repeats, "env_steps": env_steps, "physics_steps": physics_steps}
    )
    return table


def print_table(table: pd.DataFrame) -> None:
    for _, r in table.iterrows():
        print(
            f"{r.environment:12s} raw {r.raw_physics_steps_per_s:9.0f} steps/s"
            f" = {r.raw_sim_s_per_wall_s:6.1f}x "
            f"real time | env {r.env_steps_per_s:8.0f} steps/s = {r.env_sim_s_per_wall_s:6.1f}x real time | "
            f"env/raw {r.env_over_raw:.3f}"
        )
    r = table.iloc[0]
    print(f"Table 3 (two policies, one seed): {r.table3_two_policies_one_seed_s:.2f} s wall")
    print(
        f"SB3 training, single env: SAC {r.sac_train_steps_per_s_single_env:.0f} steps/s, "
        f"PPO {r.ppo_train_steps_per_s_single_env:.0f} steps/s; PPO on 16 batched arms "
        f"{r.ppo_train_steps_per_s_batched16:.0f} steps/s"
    )
    print(
        f"64 batched arms: {r.batched64_loop_sim_s_per_wall_s:.0f} (loop) and "
        f"{r.batched64_rollout_sim_s_per_wall_s:.0f} (rollout) sim s / wall s against a 2-thread raw limit "
        f"of {r.rollout_2_threads_raw_sim_s_per_wall_s:.0f}: "
        f"{r.batched64_loop_over_raw:.2f} and {r.batched64_rollout_over_raw:.2f} of it"
    )
