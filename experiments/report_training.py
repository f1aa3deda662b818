"""README's generated blocks about training: the budget benchmark and the shipped models.

Read from ``results/train_benchmark_<algo>.csv`` (``python -m experiments.train_benchmark
--algo ALGO --out results/train_benchmark_<algo>.csv``) and the ``config.json`` of the
shipped runs in ``agents/models/``; :func:`training_blocks` is merged into
:func:`experiments.report.readme_blocks`.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

MODELS = Path(__file__).resolve().parents[1] / "agents" / "models"
#: The wall-time goals of the issue on training speed (s): beat the paper's law within them.
GOALS = {"ppo": 30.0, "sac": 90.0}


def _interval(m: float, lo: float, hi: float, digits: int = 3, sign: bool = False) -> str:
    f = f"{{:{'+' if sign else ''}.{digits}f}}"
    return f"{f.format(m)} [{f.format(lo)}, {f.format(hi)}]"


def budget_markdown(table: pd.DataFrame) -> str:
    """One row per training run of the benchmark: time, where it went, held-out reward."""
    head = (
        "| algo | arms N | seed | steps | wall (s) | arms / evaluation / algorithm (s) | steps/s | "
        "held-out reward | paper's law | paired difference | ahead for | Wilcoxon p | beats the law |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    rows = [
        f"| {r.algo.upper()} | {r.n_envs} | {r.seed} | {r.timesteps} | {r.wall_s:.1f} | "
        f"{r.env_s:.1f} / {r.eval_s:.1f} / {r.learning_s:.1f} | {r.steps_per_s:.0f} | "
        f"{_interval(r.reward, r.reward_ci_low, r.reward_ci_high)} | "
        f"{_interval(r.law_reward, r.law_ci_low, r.law_ci_high)} | "
        f"{_interval(r.paired_difference, r.paired_ci_low, r.paired_ci_high, sign=True)} | "
        f"{r.wins} of {r.people} | {r.wilcoxon_p:.2g} | {'yes' if r.beats_law else 'no'} |"
        for r in table.itertuples()
    ]
    return "\n".join([head, *rows])


def budget_sentence(table: pd.DataFrame) -> str:
    """Whether each algorithm met its wall-time goal, from the benchmark's rows."""
    parts = []
    for algo, goal in GOALS.items():
        runs = table[table.algo == algo]
        if runs.empty:
            continue
        ok = runs[runs.beats_law.astype(bool) & (runs.wall_s <= goal)]
        name = algo.upper()
        if ok.empty:
            best = runs.loc[runs.wall_s.idxmin()]
            parts.append(
                f"{name} does not beat the paper's law within {goal:.0f} s in these runs (fastest run: "
                f"{best.wall_s:.1f} s on {best.n_envs} arms, "
                f"{'beating' if best.beats_law else 'not beating'} it)"
            )
        else:
            fast = ok.loc[ok.wall_s.idxmin()]
            parts.append(
                f"{name} beats the paper's law (paired difference "
                f"{fast.paired_difference:+.3f} [{fast.paired_ci_low:+.3f}, {fast.paired_ci_high:+.3f}], "
                f"ahead for {fast.wins} of {fast.people}) in {fast.wall_s:.1f} s of wall time on "
                f"{fast.n_envs} arms, within the {goal:.0f} s goal; {len(ok)} of {len(runs)} runs meet it"
            )
    return "; ".join(parts) + "." if parts else ""


def shipped_markdown(models: Path = MODELS) -> str:
    """How the shipped models were made: from each run's own ``config.json``."""
    head = (
        "| model | algo | arms | steps | passivity filter | wall (s) | steps/s |\n"
        "|---|---|---|---|---|---|---|"
    )
    rows = []
    for run in sorted(p.parent for p in models.glob("*/config.json")):
        meta = json.loads((run / "config.json").read_text())
        c = meta["config"]
        filt = bool(c.get("env_kwargs", {}).get("passivity_filter", False))
        rows.append(
            f"| `agents/models/{run.name}` | {c['algo'].upper()} | {c['n_envs']} "
            f"({c.get('vec_env', 'dummy')}) | {c['n_timesteps']} | {'on' if filt else 'off'} | "
            f"{meta['wall_seconds']:.0f} | {meta['steps_per_second']:.0f} |"
        )
    return "\n".join([head, *rows])


def training_blocks(results: Path, models: Path = MODELS) -> dict[str, str]:
    """The blocks ``budget``, ``budget_reading`` and ``shipped_models`` (when their inputs exist)."""
    out: dict[str, str] = {}
    tables = [pd.read_csv(p) for p in sorted(results.glob("train_benchmark_*.csv"))]
    if tables:
        table = pd.concat(tables, ignore_index=True)
        out["budget"] = budget_markdown(table)
        out["budget_reading"] = budget_sentence(table)
    if any(models.glob("*/config.json")):
        out["shipped_models"] = shipped_markdown(models)
    return out
