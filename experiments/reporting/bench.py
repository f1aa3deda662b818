"""The generated blocks of the performance page (docs/performance.md) from results/bench*.csv:
the goals of `rehab bench` and the readings against them."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import Any

import pandas as pd

from experiments.reporting.markdown import markdown_table


def bench_sentence(bench: pd.DataFrame) -> str:
    """The single-environment goal (>= 0.6 of raw physics), read from bench.csv."""
    ratio = bench.set_index("environment").env_over_raw
    parts = [f"{name} keeps {value:.2f} of raw physics" for name, value in ratio.items()]
    short = [k for k, v in ratio.items() if k.startswith("RehabArm-v0") and v < BENCH_GOALS["env_over_raw"]]
    verdict = "met for every RehabArm-v0 row" if not short else "not met for " + ", ".join(short)
    return "In the committed run " + "; ".join(parts) + f": the goal is {verdict}."


#: The goals of `rehab bench` (docs/performance.md): a single environment keeps this share of
#: raw physics; 64 batched arms this share of the two-thread rollout limit; Table 3 with two
#: policies and one seed within this many seconds.
BENCH_GOALS = {"env_over_raw": 0.6, "batched64_rollout_over_raw": 0.8, "table3_two_policies_one_seed_s": 2.0}


def bench_batched_sentence(bench: pd.DataFrame) -> str:
    """64 batched arms against the two-thread raw limit, and whether that meets the goal."""
    b = bench.iloc[0]
    ratio = b.batched64_rollout_over_raw
    return (
        f"the committed run gives {ratio:.2f} (median of paired repeats, which ranged "
        f"{b.batched64_rollout_over_raw_min:.2f}-{b.batched64_rollout_over_raw_max:.2f}): the goal is "
        + (
            "met in this run."
            if ratio >= BENCH_GOALS["batched64_rollout_over_raw"]
            else "not met in this run."
        )
    )


def bench_e2e_sentence(bench: pd.DataFrame) -> str:
    """Table 3 with two policies and one seed against its goal; SB3's training speed."""
    r = bench.iloc[0]
    goal = BENCH_GOALS["table3_two_policies_one_seed_s"]
    return (
        f"{r.table3_two_policies_one_seed_s:.2f} s wall (goal ≤ {goal:g} s: "
        f"{'met' if r.table3_two_policies_one_seed_s <= goal else 'not met'}); SB3 training runs at "
        f"{r.sac_train_steps_per_s_single_env:.0f} (SAC) and {r.ppo_train_steps_per_s_single_env:.0f} (PPO) "
        f"steps/s on one environment and {r.ppo_train_steps_per_s_batched16:.0f} steps/s (PPO) on 16 "
        "batched arms."
    )


def bench_breakdown_blocks(breakdown: pd.DataFrame, n_ctrl: int) -> dict[str, str]:
    """README's readings of the breakdown: how much faster the compiled environment is than
    the numpy chain (``bench_speedup``) and what is left of ``env.step`` (``bench_left``)."""
    b = breakdown.set_index("piece").fraction_of_env_step
    us = breakdown.set_index("piece").us_per_control_step
    physics = next(p for p in b.index if p.startswith("physics:"))
    numpy_chain = next(p for p in b.index if p.startswith("numpy reference chain"))
    rest = next(p for p in b.index if p.startswith("rest:"))
    return {
        "bench_speedup": f"the compiled environment is {b[numpy_chain]:.1f}× faster end to end",
        "bench_left": (
            f"What is left is MuJoCo itself ({b[physics]:.0%} of `env.step`) and "
            f"{us[rest] * n_ctrl:.0f} µs of Python per action of {n_ctrl} control steps"
        ),
    }


def bench_markdown(bench: pd.DataFrame) -> str:
    df = bench.copy()
    cols = [
        "environment",
        "raw_physics_steps_per_s",
        "raw_sim_s_per_wall_s",
        "env_steps_per_s",
        "env_sim_s_per_wall_s",
        "env_over_raw",
    ]
    return markdown_table(
        df,
        cols,
        digits=2,
        headers=[
            "environment",
            "raw mj_step steps/s",
            "raw sim s / wall s",
            "env steps/s",
            "env sim s / wall s",
            "env / raw",
        ],
    )


def _range(r: pd.Series, physics: str) -> str:
    lo, hi = r[f"batched64_{physics}_over_raw_min"], r[f"batched64_{physics}_over_raw_max"]
    return f"{lo:.2f}-{hi:.2f}"


def bench_batched_markdown(bench: pd.DataFrame) -> str:
    """64 batched arms against the two-thread rollout limit, and the end-to-end figures."""
    r = bench.iloc[0]
    limit = r.rollout_2_threads_raw_sim_s_per_wall_s
    rows = [
        {
            "what": "raw limit: `mujoco.rollout`, 2 threads, open loop, 64 arms",
            "sim s / wall s": limit,
            "of the limit (median of paired repeats)": 1.0,
            "range over repeats": "",
        },
        {
            "what": "`BatchedRehabArm(64)`, physics `rollout` (2 threads)",
            "sim s / wall s": r.batched64_rollout_sim_s_per_wall_s,
            "of the limit (median of paired repeats)": r.batched64_rollout_over_raw,
            "range over repeats": _range(r, "rollout"),
        },
        {
            "what": "`BatchedRehabArm(64)`, physics `loop` (1 thread)",
            "sim s / wall s": r.batched64_loop_sim_s_per_wall_s,
            "of the limit (median of paired repeats)": r.batched64_loop_over_raw,
            "range over repeats": _range(r, "loop"),
        },
    ]
    return markdown_table(pd.DataFrame(rows), digits=2)


def _numba(versions: dict[str, str]) -> str:
    """numba's version as major.minor: the run's, where its ``.meta.json`` records it; else
    the installed one (``experiments.io.versions`` does not record numba)."""
    try:
        full = versions.get("numba") or version("numba")
    except PackageNotFoundError:
        return ""
    return ".".join(full.split(".")[:2])


def bench_protocol(meta: dict[str, Any]) -> str:
    """What `rehab bench` measures and how, from bench.csv's ``.meta.json``: the versions,
    the physics steps of the raw measurement, the repeats."""
    v, c = meta["versions"], meta["config"]
    numba = _numba(v)
    return (
        "`rehab bench` measures, in one run on this machine (2 cores, Python "
        f"{'.'.join(v['python'].split('.')[:2])}, "
        f"MuJoCo {v['mujoco']}" + (f", numba {numba}" if numba else "") + "): (a) raw physics, "
        f"`mj_step(nstep={c['physics_steps']})` on the project's MJCF from the environment's reset state "
        "(arm on "
        "the task's start, hand gripping the handle; the MJCF's default qpos stretches the grip by 0.8 m, a "
        "state "
        "the environment never runs); (b) `rehab_env/RehabArm-v0` through `gymnasium.make` with its default "
        "wrappers and random actions; (c) Gymnasium's `Reacher-v5` the same way; (d) raw `mj_step` on "
        "Reacher's "
        f"model. Each ratio is the median over {c['repeats']} repeats; within a repeat env and raw "
        "alternate in 5 "
        "short chunks whose times are summed, so a slow spell of this shared machine (raw physics alone "
        "varies "
        "from one short window to the next here) falls on both sides; `results/bench.csv`."
    )


def bench_versus_reacher(bench: pd.DataFrame) -> str:
    """RehabArm-v0's share of raw physics against Reacher-v5's, from bench.csv."""
    ratio = bench.set_index("environment").env_over_raw
    more = "more" if ratio["RehabArm-v0"] > ratio["Reacher-v5"] else "less"
    return (
        f"RehabArm-v0 keeps {more} of its physics than Reacher-v5 does, while running the paper's whole "
        "chain, "
        "a noisy sensor model and an online estimator every 10 ms."
    )
