"""The generated blocks of the performance page (docs/performance.md) from results/bench*.csv:
the goals of `rehab bench` and the readings against them, each goal said met or not met with
its figure, and the machine's load during the run."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import Any

import pandas as pd

from experiments.reporting.markdown import markdown_table

#: The goals of `rehab bench` (docs/performance.md), each by the bench.csv column it judges.
#: Issue 23: every compiled RehabArm-v0 row (the default, ``estimator="closed_loop"``, every
#: person feature) keeps ``env_over_raw`` of Python's raw physics (``mj_step(nstep)``) and
#: ``env_over_compiled`` of the compiled C limit (``rehab_env.mjc.step_physics``); 64 batched
#: arms with compiled physics keep ``batched64_compiled_over_twice_one_core`` of twice the
#: single-core compiled limit (the batch's rollout physics is gone: compiled measured faster,
#: issue 23). Kept from before: Table 3 with two policies
#: and one seed within ``table3_two_policies_one_seed_s`` seconds; ``env_over_raw_floor``,
#: issue 22's floor of the single environment's share of raw physics, which the Python path
#: (``physics="python"``, the previous way) is held to.
BENCH_GOALS = {
    "env_over_raw": 0.95,
    "env_over_compiled": 0.85,
    "batched64_compiled_over_twice_one_core": 0.9,
    "table3_two_policies_one_seed_s": 2.0,
    "env_over_raw_floor": 0.6,
}
#: bench.csv's row of RehabArm-v0 on the Python path (``physics="python"``): shown beside the
#: compiled rows, judged against the floor only.
PYTHON_ROW = "RehabArm-v0, physics python"


def _met(value: float, goal: float) -> str:
    return "met" if value >= goal else "not met"


def share(value: float, goal: float) -> str:
    """``value`` to 2 decimals, or to as many more (up to 6) as keep it on its own side of
    ``goal`` (0.7996 against 0.8 reads 0.7996, not a 0.80 that is 'not met')."""
    for digits in range(2, 7):
        text = f"{value:.{digits}f}"
        if (float(text) >= goal) == (value >= goal):
            break
    return text


def goal_rows(bench: pd.DataFrame) -> list[str]:
    """The rows the single-environment goals judge: RehabArm-v0 on compiled physics."""
    return [n for n in bench.environment if n.startswith("RehabArm-v0") and n != PYTHON_ROW]


def load_said(bench: pd.DataFrame) -> str:
    """The machine's 1-minute load average before and after the run (/proc/loadavg)."""
    r = bench.iloc[0]
    return (
        f"the machine's 1-minute load average was {r.load_before:.2f} before the run and "
        f"{r.load_after:.2f} after it (the run's own threads included)"
    )


def bench_sentence(bench: pd.DataFrame) -> str:
    """The single-environment goals, each row's figures against them, and the load."""
    b = bench.set_index("environment")
    g_raw, g_c, floor = (BENCH_GOALS[k] for k in ("env_over_raw", "env_over_compiled", "env_over_raw_floor"))
    parts, short = [], []
    for name in goal_rows(bench):
        raw, comp = b.env_over_raw[name], b.env_over_compiled[name]
        parts.append(
            f"{name} keeps {share(raw, g_raw)} of Python raw physics (goal ≥ {g_raw:g}: {_met(raw, g_raw)}) "
            f"and {share(comp, g_c)} of the compiled C limit (goal ≥ {g_c:g}: {_met(comp, g_c)})"
        )
        missed = [what for what, v, g in (("Python", raw, g_raw), ("C", comp, g_c)) if v < g]
        short += [f"{name} ({' and '.join(missed)})"] if missed else []
    for name in (n for n in b.index if n not in goal_rows(bench)):
        raw, comp = b.env_over_raw[name], b.env_over_compiled[name]
        floor_said = f" (issue 22's floor ≥ {floor:g}: {_met(raw, floor)})" if name == PYTHON_ROW else ""
        parts.append(
            f"{name} keeps {share(raw, floor)} of Python raw physics{floor_said} and {comp:.2f} of "
            "its C limit"
        )
    verdict = "met for every compiled RehabArm-v0 row" if not short else "not met for " + ", ".join(short)
    return (
        "In the committed run "
        + "; ".join(parts)
        + f": the goals are {verdict}. "
        + (own_physics_said(bench) + " " if own_physics_said(bench) else "")
        + "In this run "
        + load_said(bench)
        + "."
    )


def own_physics_said(bench: pd.DataFrame) -> str:
    """What the env's own episodes' physics says about the goal against raw physics: that
    physics, replayed open loop from C with the recorded controls (``own_physics_steps_per_s``),
    against the compiled raw figure of the same row (both from C), and the env against it;
    "" for a table without those columns."""
    if "env_over_own_physics" not in bench:
        return ""
    b = bench.set_index("environment")
    rows = [n for n in goal_rows(bench) if pd.notna(b.env_over_own_physics[n])]
    if not rows:
        return ""
    goal = BENCH_GOALS["env_over_raw"]
    own = {n: b.own_physics_steps_per_s[n] / b.compiled_physics_steps_per_s[n] for n in rows}
    env = [b.env_over_own_physics[n] for n in rows]
    bound = [n for n in rows if own[n] < goal]
    said = (
        f"for {len(bound)} of the {len(rows)} rows ({', '.join(bound)}) that physics alone runs below "
        f"{goal:g} of the raw figure, so there the goal is above what the physics allows"
        if bound
        else f"so the physics alone would allow the goal of {goal:g} on every row"
    )
    return (
        "The physics of the env's own episodes, replayed open loop from C with their recorded "
        f"controls (no chain), runs at {min(own.values()):.2f}-{max(own.values()):.2f} of the compiled raw "
        f"figure over these rows: {said}. Against its own physics the env keeps "
        f"{min(env):.2f}-{max(env):.2f}; the rest is the chain, the Python of each step and the two "
        "sharing the caches (the breakdown below)."
    )


def bench_batched_sentence(bench: pd.DataFrame) -> str:
    """64 batched arms against their limit (twice the single-core compiled limit), whether
    it meets its goal, and the load."""
    b = bench.iloc[0]
    said = []
    for physics, limit, column in (
        ("compiled", "twice the single-core compiled limit", "batched64_compiled_over_twice_one_core"),
    ):
        ratio, goal, lo, hi = b[column], BENCH_GOALS[column], b[f"{column}_min"], b[f"{column}_max"]
        said.append(
            f'{share(ratio, goal)} of {limit} for `physics="{physics}"` (median of paired repeats, '
            f"which ranged {lo:.2f}-{hi:.2f}; goal ≥ {goal:g}: {_met(ratio, goal)} in this run)"
        )
    measured = ""
    if "batched64_compiled_over_threads_physics" in bench:
        threads, twice = b.threads_compiled_sim_s_per_wall_s, b.twice_one_core_compiled_sim_s_per_wall_s
        measured = (
            f". The two cores together step the arms' physics at {threads:.0f} sim s / wall s when "
            f"measured (two threads of `mj_step`), {threads / twice:.2f} of twice one core's "
            f"{twice:.0f}; against that measured limit the compiled batch keeps "
            f"{b.batched64_compiled_over_threads_physics:.2f} (range "
            f"{b.batched64_compiled_over_threads_physics_min:.2f}-"
            f"{b.batched64_compiled_over_threads_physics_max:.2f})"
        )
    return "the committed run gives " + " and ".join(said) + measured + "; " + load_said(bench) + "."


def bench_e2e_sentence(bench: pd.DataFrame) -> str:
    """Table 3 with two policies and one seed against its goal; SB3's training speed."""
    r = bench.iloc[0]
    goal = BENCH_GOALS["table3_two_policies_one_seed_s"]
    return (
        f"{r.table3_two_policies_one_seed_s:.2f} s wall (goal ≤ {goal:g} s: "
        f"{'met' if r.table3_two_policies_one_seed_s <= goal else 'not met'}); SB3 training runs at "
        f"{r.sac_train_steps_per_s_single_env:.0f} (SAC) and {r.ppo_train_steps_per_s_single_env:.0f} (PPO) "
        f"steps/s on one environment and {r.ppo_train_steps_per_s_batched16:.0f} steps/s (PPO) on 16 "
        "batched arms, all on compiled physics."
    )


def bench_breakdown_blocks(breakdown: pd.DataFrame, n_ctrl: int) -> dict[str, str]:
    """README's readings of the breakdown: how much faster the compiled environment is than
    the numpy chain (``bench_speedup``) and what is left of ``env.step`` (``bench_left``)."""
    b = breakdown.set_index("piece").fraction_of_env_step
    us = breakdown.set_index("piece").us_per_control_step
    physics = next(p for p in b.index if p.startswith("physics:"))
    chain = next(p for p in b.index if p.startswith("chain and observation"))
    numpy_chain = next(p for p in b.index if p.startswith("numpy reference chain"))
    rest = next(p for p in b.index if p.startswith("rest:"))
    together = [p for p in b.index if p.startswith("chain and physics together")]
    joint = f", the two together beyond their parts ({b[together[0]]:.0%})" if together else ""
    return {
        "bench_speedup": f"the compiled environment is {b[numpy_chain]:.1f}× faster end to end",
        "bench_left": (
            f"What is left is MuJoCo itself ({b[physics]:.0%} of `env.step`), the compiled chain "
            f"({b[chain]:.0%}){joint} and {us[rest] * n_ctrl:.0f} µs of Python per action of {n_ctrl} "
            "control steps"
        ),
    }


def _span(bench: pd.DataFrame, column: str) -> pd.Series:
    return bench[f"{column}_min"].map("{:.2f}".format) + "-" + bench[f"{column}_max"].map("{:.2f}".format)


def bench_markdown(bench: pd.DataFrame) -> str:
    """Every environment's rate against raw physics from Python and from C."""
    df = bench.assign(raw_span=_span(bench, "env_over_raw"), compiled_span=_span(bench, "env_over_compiled"))
    cols = [
        "environment",
        "raw_physics_steps_per_s",
        "compiled_physics_steps_per_s",
        "env_steps_per_s",
        "env_sim_s_per_wall_s",
        "env_over_raw",
        "raw_span",
        "env_over_compiled",
        "compiled_span",
    ]
    return markdown_table(
        df,
        cols,
        digits=2,
        headers=[
            "environment",
            "raw steps/s, Python `mj_step(nstep)`",
            "raw steps/s, C `step_physics`",
            "env steps/s",
            "env sim s / wall s",
            "env / Python raw",
            "range",
            "env / C raw",
            "range",
        ],
    )


def _range(r: pd.Series, column: str) -> str:
    return f"{r[f'{column}_min']:.2f}-{r[f'{column}_max']:.2f}"


def bench_batched_markdown(bench: pd.DataFrame) -> str:
    """64 batched arms against their limit: compiled physics against twice the single-core
    compiled limit (MuJoCo's own ``mj_step``, 64 arms in turn on one core)."""
    r = bench.iloc[0]
    twice = r.twice_one_core_compiled_sim_s_per_wall_s
    compiled = "batched64_compiled_over_twice_one_core"
    rows = [
        ("limit: twice the single-core compiled limit (`mj_step`, 64 arms in turn on one core, × 2)",
         twice, 1.0, ""),
        ("single-core compiled limit (measured)", r.one_core_compiled_sim_s_per_wall_s, 0.5, ""),
        ("`BatchedRehabArm(64)`, physics `compiled` (2 of numba's threads)",
         r.batched64_compiled_sim_s_per_wall_s, r[compiled], _range(r, compiled)),
    ]  # fmt: skip
    table = pd.DataFrame(
        rows,
        columns=["what", "sim s / wall s", "of its limit (median of paired repeats)", "range over repeats"],
    )
    return markdown_table(table, digits=2)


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
    the machine's cores, the physics steps of the raw measurements, the repeats."""
    v, c = meta["versions"], meta["config"]
    numba = _numba(v)
    cores = f"{c['cpu_count']} cores, " if c.get("cpu_count") else ""
    n = c["physics_steps"]
    return (
        f"`rehab bench` measures, in one run on this machine ({cores}Python "
        f"{'.'.join(v['python'].split('.')[:2])}, "
        f"MuJoCo {v['mujoco']}" + (f", numba {numba}" if numba else "") + "): (a) raw physics from Python, "
        f"`mujoco.mj_step(model, data, nstep={n})` on the project's MJCF from the environment's reset state "
        "(arm on the task's start, hand gripping the handle; the MJCF's default qpos stretches the grip by "
        "0.8 m, a state the environment never runs); (b) the same steps from C, "
        f"`rehab_env.mjc.step_physics(model, data, {n})` (MuJoCo's `mj_step` called {n} times from numba, "
        "no Python between steps, the loop the compiled action runs): this machine's physics limit; "
        "(c) `rehab_env/RehabArm-v0` through `gymnasium.make` with its default wrappers and random actions "
        "(drawn before the timed runs: the sampler is the agent's time): "
        'the default, with `estimator="closed_loop"`, with every person feature, and with '
        '`physics="python"` (the chain\'s kernels around `mujoco.mj_step`, the previous way); (d) '
        "Gymnasium's `Reacher-v5` the same way, against (a) and (b) on Reacher's model. Each ratio is the "
        f"median over {c['repeats']} repeats; within a repeat the env and both raw measurements take turns "
        "in 5 short chunks whose times are summed, so a slow spell of this shared machine (raw physics "
        "alone varies from one short window to the next here) falls on every side; the 1-minute load "
        "average is read before and after the run; `results/bench.csv`."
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


#: Issue 23's goals outside bench.csv: PPO on 64 arms beats the paper's law in at most
#: ``train_wall_over_baseline`` of the baseline commit's wall time, the arms' share of it at
#: most ``train_arms_share``; the planner at least ``planner_cpu_ratio`` times less CPU per
#: planned episode than before.
OTHER_GOALS = {"train_wall_over_baseline": 0.5, "train_arms_share": 0.3, "planner_cpu_ratio": 4.0}


def training_side_by_side_sentence(table: pd.DataFrame) -> str:
    """``results/train_side_by_side.csv`` (:mod:`experiments.benchmarks.train_compare`): each
    algorithm's wall time here against the baseline commit's, the arms' share, whether the
    two trained the same policy, and the goals."""
    parts = []
    g_wall, g_share = OTHER_GOALS["train_wall_over_baseline"], OTHER_GOALS["train_arms_share"]
    for algo, rows in table.groupby("algo", sort=False):
        base = rows[rows.code == "baseline"].iloc[0]
        new = rows[rows.code != "baseline"].iloc[0]
        ratio, share_ = new.wall_s / base.wall_s, new.arms_share
        same = (
            "the same trained policy (held-out reward equal)"
            if new.reward == base.reward
            else (f"held-out reward {new.reward:+.3f} against {base.reward:+.3f}")
        )
        beats = "beats" if new.paired_difference > 0 else "does not beat"
        goals = (
            f"goal ≤ {g_wall:g}: {'met' if ratio <= g_wall else 'not met'}" if algo == "ppo" else "no goal"
        )
        parts.append(
            f"{algo.upper()} on {int(new.n_envs)} arms, {int(new.timesteps)} steps: {new.wall_s:.1f} s wall "
            f"against {base.wall_s:.1f} s at {base.commit} ({ratio:.2f} of it; {goals}), the arms "
            f"{new.env_s:.1f} s against {base.env_s:.1f} s ({share_:.0%} of the wall time; goal ≤ "
            f"{g_share:.0%}: {'met' if share_ <= g_share else 'not met'}), the algorithm "
            f"{new.learning_s:.1f} s against {base.learning_s:.1f} s; {same}; it {beats} the paper's law "
            f"(paired {new.paired_difference:+.3f})"
        )
    return "; ".join(parts) + "."


def planner_sentence(table: pd.DataFrame) -> str:
    """``results/planner_bench.csv`` (:mod:`experiments.benchmarks.planner_bench`): CPU per
    planned episode before and after, against the goal and against the physics floor."""
    goal = OTHER_GOALS["planner_cpu_ratio"]
    parts = []
    for case, rows in table.groupby("case", sort=False):
        before = rows[rows.side == "before"].iloc[0]
        after = rows[rows.side == "after"].iloc[0]
        ratio = after.cpu_ratio_to_before
        parts.append(
            f"{case}: {after.cpu_s:.1f} s of CPU per planned episode against {before.cpu_s:.1f} s before "
            f"({ratio:.2f}× less; goal ≥ {goal:g}×: {'met' if ratio >= goal else 'not met'}), "
            f"{after.cpu_over_floor:.2f}× its physics floor ({after.physics_floor_s:.1f} s of `mj_step` "
            f"for {int(after.episodes)} simulated episodes; before: {before.cpu_over_floor:.2f}×)"
        )
    return (
        "; ".join(parts)
        + ". The same plan both ways (actions and reward bit for bit). No evaluation can go below "
        "the floor, so no change to the planner's evaluation alone can give the goal's factor: "
        "that needs fewer simulated episodes or a cheaper model."
    )


def performance_headline(bench: pd.DataFrame) -> str:
    """README's one line on speed: the compiled step against raw physics (to as many digits
    as keep it on its side of the 0.95 goal, :func:`share`) and against its own physics, and
    the batched arms against theirs."""
    b = bench.set_index("environment")
    r = b.loc["RehabArm-v0"]
    own = ""
    if "env_over_own_physics" in b:
        own = f" and {r.env_over_own_physics:.2f} of its own episodes' physics"
    row = bench.iloc[0]
    raw, batch = "env_over_raw", "batched64_compiled_over_twice_one_core"
    return (
        f"one compiled call per agent step (MuJoCo's `mj_step` called from C): RehabArm-v0 keeps "
        f"{share(r[raw], BENCH_GOALS[raw])} of raw MuJoCo's speed (goal {BENCH_GOALS[raw]:g}: "
        f"{_met(r[raw], BENCH_GOALS[raw])}){own}; 64 batched arms on two cores keep "
        f"{share(row[batch], BENCH_GOALS[batch])} of twice one core's physics (goal "
        f"{BENCH_GOALS[batch]:g}: {_met(row[batch], BENCH_GOALS[batch])})"
    )
