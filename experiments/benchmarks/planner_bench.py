"""The optimum planner's cost per planned episode: the evaluation it had against the one it has.

    python -m experiments.benchmarks.planner_bench [--repeats 3] [--out results]

One planned episode is what the score card and ``optimum.run`` pay per person
(:func:`experiments.evaluation.optimum.plan_person`): the 7 baselines, the search's
``population x iterations`` episodes (16 x 8) on the :class:`~experiments.evaluation.
optimum.Evaluator`'s arms, and the replay of the optimum in a plain env: 136 episodes.
Two ways of running them:

    before  the planner as it was up to commit ae8372a: the 7 baselines closed loop in plain
            envs (:func:`plain_baselines`), the search on :class:`PaddedEvaluator`: every
            arm stepped every step through the batch's SB3 step (the chunk padded to the
            population, an arm stopped by the monitor reset and stepped on, every arm reset
            again at the episode's end), on one thread. That planner ran the arms on
            ``physics="rollout"`` (``mujoco.rollout`` per control step), which the batch no
            longer has (issue 23: the compiled batch measured faster); this side runs them on
            ``physics="loop"``, the Python loop that remains, one ``mj_step`` per arm and
            control step, so its figures are not those of the planner at ae8372a
    after   the constant grid open loop on the search's arms, the law and the oracle in plain
            envs; :class:`~experiments.evaluation.optimum.Evaluator`: ``physics="compiled"``
            (one compiled call per action for every arm), the arms reset once and put back
            for each later episode (:meth:`rehab_env.vector.BatchedArms.snapshot`),
            only the running arms stepped; with 1 and with 2 of numba's threads

on a held-out person at 10 Hz (the score card's suites) and Table 3's first person at
100 Hz. The sides alternate, ``repeats`` times, so a slow spell of a shared machine hits
each; the medians are reported. Each side's plan must be the same (actions and reward bit
for bit), else the benchmark raises. CPU is the process's user + system time, every thread
included (``getrusage``). The physics floor is the plan's simulated episodes times their
``mj_step`` count at the time of one ``mj_step`` called from C (the compiled action's loop)
measured in the same run, from the reset state. Prints the figures; writes
``results/planner_bench.csv`` (``--out``). Not a test: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pandas as pd

from experiments.evaluation import optimum
from experiments.io import write_table
from rehab_env.env import RehabArmEnv
from rehab_env.mjc import mj_step_n
from rehab_env.vector import RehabArmVectorEnv


class PaddedEvaluator(optimum.Evaluator):
    """The planner's evaluation up to commit ae8372a, kept to measure against: a padded
    chunk, the batch's SB3 step (autoreset included), on one thread; loop physics (that
    planner's rollout physics is gone: module docstring)."""

    def __init__(self, profile: dict, seed: int, n: int, env_kwargs: dict[str, Any] | None = None,
                 physics: str = "loop", threads: int = 1) -> None:  # fmt: skip
        self.vec = RehabArmVectorEnv(n, physics="loop", threads=1, **(env_kwargs or {}))
        self.profile, self.seed, self.n = profile, int(seed), int(n)
        self.n_steps = int(self.vec.batch.n_steps)
        self.episodes = 0
        self.stopped = np.zeros(0, dtype=bool)
        self.steps = np.zeros(0, dtype=int)

    def _episode(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = len(actions)
        actions = np.concatenate([actions, np.repeat(actions[-1:], self.n - m, axis=0)])
        self.vec.reset(seed=[self.seed] * self.n, options={"human": self.profile})
        batch, rewards = self.vec.batch, np.empty((self.n, self.n_steps))
        steps = np.full(self.n, self.n_steps)
        for k in range(self.n_steps):
            batch.step_async(actions[:, k])
            batch.step_wait()
            live = steps == self.n_steps
            rewards[live, k] = batch.last_rewards[live]
            steps[live & batch.last_terminated] = k + 1
        for i in np.flatnonzero(steps < self.n_steps):
            rewards[i, steps[i] :] = rewards[i, : steps[i]].mean()
        return rewards[:m], steps[:m]


def plain_baselines(
    profile: dict, seed: int, env_kwargs: dict[str, Any] | None, evaluate: optimum.Evaluator
) -> dict[str, tuple[np.ndarray, dict[str, float]]]:
    """The planner's baselines up to commit ae8372a: all 7 closed loop in plain envs."""
    names = [f"constant:{k:g}" for k in optimum.CONSTANT_GRID] + [optimum.LAW, optimum.ORACLE]
    return {name: optimum.policy_episode(name, profile, seed, env_kwargs) for name in names}


def cpu_seconds() -> float:
    """The process's CPU seconds so far, user + system, every thread."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def load_average() -> float:
    """The 1-minute load average (NaN where the system has none)."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return float("nan")


def planned_episode(
    profile: dict, seed: int, env_kwargs: dict[str, Any], side: str
) -> tuple[np.ndarray, float, dict[str, Any]]:
    """One planned episode as :func:`~experiments.evaluation.optimum.plan_person` pays it
    (plan, then the replay), default settings, on ``side``: ``"before"``, ``"after"`` or
    ``"after, 2 threads"``."""
    if side == "before":
        with (
            mock.patch.object(optimum, "Evaluator", PaddedEvaluator),
            mock.patch.object(optimum, "baselines", plain_baselines),
        ):
            out = optimum.plan(profile, seed, env_kwargs)
    else:
        out = optimum.plan(profile, seed, env_kwargs, threads=2 if "2 threads" in side else 1)
    optimum.replay(out[0], profile, seed, env_kwargs)
    return out


def timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    """``fn()``, its wall seconds and its CPU seconds."""
    wall, cpu = time.perf_counter(), cpu_seconds()
    out = fn()
    return out, time.perf_counter() - wall, cpu_seconds() - cpu


def physics_step_us(env_kwargs: dict[str, Any], steps: int = 20000) -> float:
    """Microseconds of one ``mj_step`` called from C (:func:`rehab_env.mjc.mj_step_n`, the
    loop the compiled action runs) from the env's reset state: the physics floor per step."""
    env = RehabArmEnv(**env_kwargs)
    env.reset(seed=0)
    model, data = env.plant.model, env.plant.data
    mj_step_n(model._address, data._address, 1)  # loaded (cached on disk)
    start = time.perf_counter()
    mj_step_n(model._address, data._address, steps)
    return (time.perf_counter() - start) / steps * 1e6


SIDES = ("before", "after", "after, 2 threads")


def measure(
    case: str, profile: dict, seed: int, env_kwargs: dict[str, Any], repeats: int
) -> list[dict[str, Any]]:
    """The sides of :data:`SIDES` alternating ``repeats`` times on one person: one row per side."""
    times: dict[str, list[tuple[float, float]]] = {s: [] for s in SIDES}
    answer: tuple[np.ndarray, float] | None = None  # the first plan; every other must equal it
    episodes = 0
    floor_us = []
    load = [load_average()]
    planned_episode(profile, seed, env_kwargs, "after")  # compiled and cached, first
    for _ in range(repeats):
        for side in SIDES:
            (actions, reward, info), wall, cpu = timed(
                partial(planned_episode, profile, seed, env_kwargs, side)
            )
            times[side].append((wall, cpu))
            episodes = info["episodes"] + 1  # the replay
            answer = answer or (actions, reward)
            if not (np.array_equal(actions, answer[0]) and reward == answer[1]):
                raise AssertionError(f"{case}: the plan '{side}' differs from the plan 'before'")
        floor_us.append(physics_step_us(env_kwargs))
    load.append(load_average())
    assert answer is not None
    env = RehabArmEnv(**env_kwargs)
    mj_steps = episodes * env.n_steps * env.n_ctrl * env.n_sub
    floor = mj_steps * statistics.median(floor_us) * 1e-6
    cpu_before = statistics.median(c for _, c in times["before"])
    rows = []
    for side in SIDES:
        wall = statistics.median(w for w, _ in times[side])
        cpu = statistics.median(c for _, c in times[side])
        rows.append({"case": case, "side": side, "episodes": episodes, "wall_s": wall, "cpu_s": cpu,
                     "cpu_ratio_to_before": cpu_before / cpu, "physics_floor_s": floor,
                     "cpu_over_floor": cpu / floor, "mj_step_us": statistics.median(floor_us),
                     "reward": answer[1], "same_plan": True, "repeats": repeats,
                     "load_before": load[0], "load_after": load[1]})  # fmt: skip
    return rows


def cases() -> list[tuple[str, dict, int, dict[str, Any]]]:
    """(name, profile, seed, env kwargs): held-out person 3 (10 Hz, a plan the search wins) and
    Table 3's first person (100 Hz)."""
    people = {(p[0], p[3]): p for p in optimum.planned_people()}
    held, t3 = people[("heldout", 3)], people[("table3", 0)]
    return [(f"heldout {held[1]} (10 Hz)", held[2], held[3], held[4]),
            (f"table3 {t3[1]} (100 Hz)", t3[2], t3[3], t3[4])]  # fmt: skip


def main(argv: list[str] | None = None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default="results")
    parser.add_argument("--case", choices=["heldout", "table3", "both"], default="both")
    args = parser.parse_args(argv)
    rows = []
    for name, profile, seed, env_kwargs in cases():
        if args.case in ("both", name.split()[0]):
            rows += measure(name, profile, seed, env_kwargs, args.repeats)
    table = pd.DataFrame(rows)
    for r in rows:
        print(f"{r['case']:28s} {r['side']:17s} CPU {r['cpu_s']:6.2f} s  wall {r['wall_s']:6.2f} s  "
              f"before/this {r['cpu_ratio_to_before']:4.2f}  CPU/physics floor {r['cpu_over_floor']:4.2f} "
              f"(floor {r['physics_floor_s']:.2f} s: {r['episodes']} episodes at {r['mj_step_us']:.2f} us "
              f"per mj_step)  load {r['load_before']:.2f}-{r['load_after']:.2f}")  # fmt: skip
    write_table(table, Path(args.out) / "planner_bench.csv", {"repeats": args.repeats, "sides": SIDES})
    return table


if __name__ == "__main__":
    main()
