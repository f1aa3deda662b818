"""Safety stops in the experiments' tables and words (issue 22, item 1, "Reporting").

An episode the safety monitor stops names its limit on its last row and counts as a stop in
its metrics; every table built from episodes counts the stops per policy (the paired tables
per side); the optimum's planner scores a stopped schedule as a plain env does, penalty
included; and every verdict word that calls a policy ahead of another ("ahead", "beats",
"better", "reproduced", "holds", "met", "best") flips to "stopped by the safety monitor in k
of n episodes" when a stopped episode enters the comparison, the interval left as it was
(the verdicts read one function, :func:`experiments.stats.reading`).

The stopped episodes are real ones: the passive limb (participation 0) resists being moved,
so its force on the handle grows over the reach; under a stiff robot (K_r = 400 N/m) it
passes 5 N late in the episode, under a soft one (10 N/m) it stays near 3.3 N. A force limit
of 5 N (``safety={"max_force": 5.0}``) stops the first and not the second.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
import pytest

from agents.registry import make_policy
from experiments.evaluation import compare, episode, optimum
from experiments.evaluation import scorecard as sc
from experiments.evaluation.compare import METRICS
from experiments.evaluation.episodes import episode_metrics, run_policy_episode, stop_limit
from experiments.io import plt
from experiments.reporting import optimum as report_optimum
from experiments.reporting import people as report_people
from experiments.reporting import prose as report_prose
from experiments.reporting import report
from experiments.reporting import scorecard as report_scorecard
from experiments.reporting import sweeps as report_sweeps
from experiments.reporting import table3 as report_table3
from experiments.reporting import training as report_training
from experiments.stats import (
    READINGS,
    STOP_COLUMNS,
    paired_cell,
    paired_said,
    paired_table,
    reading,
    row_reading,
    stopped_said,
)
from experiments.sweeps import parameters, rl_stats
from experiments.sweeps import training as train_sweep
from rehab_env.env import RehabArmEnv
from rehab_env.human import profile_from_participation

RESULTS = Path(__file__).resolve().parents[1] / "results"
PASSIVE = profile_from_participation(0.0).to_dict()
TIGHT = {"max_force": 5.0}  # N: the passive limb passes it under K_r = 400 N/m, not under 10 N/m
STOPPED = "stopped by the safety monitor"
PRAISE = ("ahead", "beats", "better", "reproduced", "confirms")


def csv(name: str) -> pd.DataFrame:
    """A committed result table (for its shape: the tests set the deciding numbers)."""
    return pd.read_csv(RESULTS / name)


def episode_of(policy: str, safety: dict | None = TIGHT) -> tuple[pd.DataFrame, RehabArmEnv]:
    env = RehabArmEnv(safety=safety)
    return run_policy_episode(env, make_policy(policy, env), 0, {"human": PASSIVE}), env


# ------------------------------------------------------------------ the episode's table
def test_the_stopping_row_names_the_limit_and_the_metrics_count_the_stop(tmp_path):
    df, env = episode_of("constant:400")
    assert 1 < len(df) < env.n_steps  # stopped late in the reach, before its end
    assert df.safety_stop.iloc[-1] == "force" and (df.safety_stop.iloc[:-1] == "").all()
    left = env.n_steps - len(df)  # the penalty: per action step the episode had left
    assert df.stop_penalty.iloc[-1] == pytest.approx(env.safety.stop_penalty * left)
    assert (df.stop_penalty.iloc[:-1] == 0).all()
    np.testing.assert_allclose(df.reward, df.reward_power + df.reward_error - df.stop_penalty, atol=1e-12)
    m = episode_metrics(df, env.k_min, env.k_max)
    assert m["safety_stops"] == 1.0 and m["stop_time"] == df.time.iloc[-1]
    assert m["mean_reward"] == pytest.approx(
        m["mean_reward_power"] + m["mean_reward_error"] - m["mean_stop_penalty"], abs=1e-12
    )
    path = tmp_path / "episode.csv"
    df.to_csv(path, index=False)
    back = episode.load(path)  # "" survives the CSV
    assert back.safety_stop.tolist() == df.safety_stop.tolist() and stop_limit(back) == "force"
    assert episode.summary(back).safety_stops[0] == 1.0
    fig = episode.plot(back)
    try:
        assert any(STOPPED in ax.get_title(loc="left") for ax in fig.axes)
    finally:
        plt.close(fig)


def test_an_episode_the_monitor_does_not_stop_counts_none_and_is_unchanged():
    df, env = episode_of("constant:10")
    free, _ = episode_of("constant:10", safety=False)
    assert len(df) == env.n_steps and (df.safety_stop == "").all() and (df.stop_penalty == 0).all()
    m = episode_metrics(df, env.k_min, env.k_max)
    assert m["safety_stops"] == 0.0 and math.isnan(m["stop_time"]) and m["mean_stop_penalty"] == 0.0
    assert m == pytest.approx(episode_metrics(free, env.k_min, env.k_max), nan_ok=True)
    old = episode_metrics(df.drop(columns=["safety_stop", "stop_penalty"]), env.k_min, env.k_max)
    assert old["safety_stops"] == 0.0  # a table written before the monitor counts no stop


# ------------------------------------------------------------------ the one reading
def test_a_stop_on_either_side_replaces_every_verdict_and_says_how_many():
    assert [reading(0.1, 0.2), reading(-0.2, -0.1), reading(-0.1, 0.1)] == list(READINGS[:3])
    assert {reading(0.1, 0.2, stops=1), reading(-0.2, -0.1, baseline_stops=2)} == {"stopped"}
    assert reading(0.1, 0.2, stops=math.nan) == "ahead"  # a missing count is no stop
    assert stopped_said(0, 8) == "" and stopped_said(2, 8) == f"{STOPPED} in 2 of 8 episodes"
    both = stopped_said(1, 8, 3, 8, "SAC", "the law")
    assert both == f"SAC was {STOPPED} in 1 of 8 episodes; the law was {STOPPED} in 3 of 8 episodes"
    row = SimpleNamespace(mean_diff=0.1, ci_low=0.05, ci_high=0.15, wins=9, n=10, ties=0, wilcoxon_p=0.004)
    assert row_reading(row) == "ahead" and "stopped" not in paired_cell(row) + paired_said(row)
    row.stops, row.episodes = 1, 10
    assert row_reading(row) == "stopped"
    assert paired_cell(row).endswith("; stopped 1/10") and f"{STOPPED} in 1 of 10" in paired_said(row)


def test_the_paired_table_counts_each_sides_stops_over_the_paired_units():
    long = pd.DataFrame(
        {
            "seed": [0, 1, 2, 3] * 2,
            "policy": ["a"] * 4 + ["b"] * 4,
            "r": [1.0, 2.0, 3.0, 4.0, 0.0, 1.0, 2.0, np.nan],
            "safety_stops": [0, 1, 0, 1, 0, 0, 1, 0],
        }
    )
    row = paired_table(long, "seed", "policy", "r", "b").iloc[0]
    # seed 3 is not paired (b has no value there): a's stop there does not count
    assert (row.n, row.episodes, row.stops, row.baseline_episodes, row.baseline_stops) == (3, 3, 1, 3, 1)
    plain = paired_table(long.drop(columns="safety_stops"), "seed", "policy", "r", "b").iloc[0]
    assert [plain[c] for c in STOP_COLUMNS] == [3, 0, 3, 0] and plain.mean_diff == row.mean_diff


# ------------------------------------------------------------------ the planner sees the penalty
@pytest.mark.xdist_group("optimum")
def test_the_planner_scores_a_stopped_schedule_as_a_plain_env_does():
    env_kwargs = {"safety": TIGHT}
    evaluate = optimum.Evaluator(PASSIVE, 0, 2, env_kwargs)
    n = evaluate.n_steps
    seqs = np.stack([np.ones((n, 2)), -np.ones((n, 2))])  # K_max (stopped), K_min (runs to its end)
    try:
        scores = evaluate(seqs).mean(axis=1)
    finally:
        evaluate.close()
    assert evaluate.stopped.tolist() == [True, False]
    for s, score in zip(seqs, scores, strict=True):
        assert optimum.replay(s, PASSIVE, 0, env_kwargs)["mean_reward"] == pytest.approx(
            score, rel=0, abs=1e-9
        )
    actions, metrics = optimum.policy_episode("constant:400", PASSIVE, 0, env_kwargs)
    assert len(actions) == n and metrics["safety_stops"] == 1.0  # padded: replayed, it stops as it did
    assert optimum.replay(actions, PASSIVE, 0, env_kwargs) == pytest.approx(metrics, nan_ok=True)
    actions, reward, info = optimum.plan(PASSIVE, 0, env_kwargs, population=4, iterations=1)
    assert info["safety_stops"]["constant:400"] == 1.0 and info["safety_stops"]["constant:10"] == 0.0
    assert reward > info["rewards"]["constant:400"]  # the penalty keeps the stopped schedule out
    assert optimum.replay(actions, PASSIVE, 0, env_kwargs)["safety_stops"] == 0.0
    row = optimum.stop_columns(info)
    assert row["best_constant_safety_stops"] == 0.0


def test_a_stopped_learned_policy_never_meets_the_regret_goal():
    runs = pd.DataFrame(
        {
            "set": "heldout",
            "person": ["a", "b"] * 3,
            "policy": ["adaptive (paper)"] * 2 + ["SAC"] * 2 + ["PPO"] * 2,
            "reward": 0.0,
            "optimum_reward": 1.0,
            "regret": [1.0, 1.0, 0.05, 0.05, 0.05, 0.05],
            "consistent": True,
            "safety_stops": [0, 0, 0, 0, 0, 1],
        }
    )
    summary = optimum.summarize_regret(runs).set_index("policy")
    assert summary.loc["SAC", "goal_met"] and not summary.loc["PPO", "goal_met"]
    assert summary.loc["PPO", "safety_stops"] == 1
    assert report_optimum._goal_word(summary.loc["SAC"]) == "met"
    assert f"{STOPPED} in 1 of 2" in report_optimum._goal_word(summary.loc["PPO"])


# ------------------------------------------------------------------ the score card
def _card_runs(stops: dict[str, int]) -> pd.DataFrame:
    """Eight episodes of the law, of a policy 0.1 ahead of it on every one (paired CI above 0)
    and of the optimum; ``stops``: policy -> how many of its episodes the monitor stopped."""
    rng = np.random.default_rng(0)
    rows = []
    for unit in range(8):
        law = float(rng.normal(0.2, 0.05))
        for name, reward in (
            ("sac", law + 0.1 + 0.01 * rng.normal()),
            ("adaptive", law),
            ("optimum", law + 0.2 + 0.01 * rng.normal()),
        ):
            row: dict[str, Any] = {m: float(rng.uniform(0.1, 1.0)) for m in METRICS}
            row |= {"suite": "heldout", "unit": f"u{unit}", "person": f"p{unit}", "policy": name,
                    "mean_reward": reward}
            rows.append(row | {"safety_stops": float(unit < stops.get(name, 0))})
    return sc.with_regret(pd.DataFrame(rows), optimum=True)


@pytest.mark.parametrize("who", ["sac", "adaptive"])
def test_the_score_cards_verdict_flips_to_the_stop_count(who):
    clean = _card_runs({})
    pairs = sc.paired(clean)
    law_row = sc._pair(pairs, "heldout", "sac", "adaptive")
    assert sc.verdict(law_row) == "ahead of the law"
    summary = sc.summarize(clean)
    assert "stopped by the safety monitor |" not in sc.suite_markdown(summary, pairs, "heldout", "adaptive")
    runs = _card_runs({who: 2})
    summary, pairs = sc.summarize(runs), sc.paired(runs)
    assert summary.groupby("policy").safety_stops.first()[who] == 2  # counted per suite and policy
    row = sc._pair(pairs, "heldout", "sac", "adaptive")
    assert row.ci_low > 0  # the interval is as it was: only the word changes
    word = sc.verdict(row)
    assert "ahead" not in word and word.endswith(f"{STOPPED} in 2 of 8 episodes")
    assert word.startswith("the law was ") == (who == "adaptive")
    md = sc.suite_markdown(summary, pairs, "heldout", "adaptive")
    line = next(x for x in md.splitlines() if x.startswith(f"| `{who}` |"))
    assert "| stopped by the safety monitor |" in md and line.startswith(f"| `{who}` | 2 of 8 |")
    assert "ahead of the law" not in next(x for x in md.splitlines() if x.startswith("| `sac` |"))
    text = sc.summary_text(summary, pairs)
    assert "ahead of the law" not in text and STOPPED in text
    fig = sc.plot(runs, summary)
    try:
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert STOPPED in labels
    finally:
        plt.close(fig)


def test_the_goal_sentence_gives_no_verdict_for_a_stopped_policy():
    for stops, word in ((0, "the goal"), (1, "no verdict on the goal")):
        runs = _card_runs({"sac": stops})
        text = sc.goal_sentence(sc.summarize(runs), "heldout", "sac")
        assert word in text and (("is met" in text or "is not met" in text) == (stops == 0))


def _readme_card(tmp_path, stops: int, baseline_stops: int = 0):
    """A made-up score card (tests/test_scorecard.py's shape): SAC 0.1 ahead of the law on
    'test', the CI above 0, with ``stops`` of its 10 episodes stopped."""
    base = tmp_path / "scorecard"
    base.mkdir(parents=True)
    rows = [
        ("test", p, m, 10, v, v - 0.1, v + 0.1, stops if p != "adaptive" else baseline_stops)
        for p in ("adaptive", "model:agents/models/sac")
        for m, v in (("mean_reward", 0.2), ("regret", 0.1))
    ]
    rows.append(("test", "model:agents/models/sac", "regret_ratio", 10, 0.05, 0.03, 0.07, stops))
    cols = ["suite", "policy", "metric", "n", "mean", "ci_low", "ci_high", "safety_stops"]
    pd.DataFrame(rows, columns=cols).to_csv(base / "scorecard.csv", index=False)
    paired = [
        (
            "test",
            "model:agents/models/sac",
            "adaptive",
            "mean_reward",
            10,
            0.1,
            0.05,
            0.15,
            7,
            3,
            0,
            0.04,
            10,
            stops,
            10,
            baseline_stops,
        )
    ]
    cols = [
        "suite",
        "policy",
        "baseline",
        "metric",
        "n",
        "mean_diff",
        "ci_low",
        "ci_high",
        "wins",
        "losses",
        "ties",
        "wilcoxon_p",
        *STOP_COLUMNS,
    ]
    pd.DataFrame(paired, columns=cols).to_csv(base / "scorecard_paired.csv", index=False)
    return report_scorecard.scorecard_blocks(tmp_path)


def test_the_readme_score_card_words_flip_to_the_stop_count(tmp_path):
    ahead = _readme_card(tmp_path / "a", 0)
    assert "SAC is ahead of the paper's law (paired 95 % CI above 0) on test" in ahead["scorecard_reading"]
    assert "| ahead of the law |" in ahead["scorecard"]
    for name, (stops, law_stops) in {"b": (1, 0), "c": (0, 2)}.items():
        blocks = _readme_card(tmp_path / name, stops, law_stops)
        text = blocks["scorecard_reading"]
        assert "ahead of the paper's law (paired 95 % CI above 0) on no suite" in text
        assert "no verdict on test" in text and "is not compared with the law" in text
        assert "ahead of the law" not in blocks["scorecard"] and STOPPED in blocks["scorecard"]
        assert (f"the law was {STOPPED}" in text) == bool(law_stops)


# ------------------------------------------------------------------ compare and training
def _compare_runs(sac_stops: int = 0) -> pd.DataFrame:
    """Six held-out people: the law, the oracle 0.05 behind it and SAC 0.1 ahead of both."""
    rng = np.random.default_rng(1)
    rows = []
    for p in range(6):
        law = float(rng.normal(0.2, 0.05))
        for name, r in (("adaptive (paper)", law), ("oracle (privileged)", law - 0.05), ("SAC", law + 0.1)):
            row: dict[str, Any] = {m: float(rng.uniform(0.1, 1.0)) for m in METRICS}
            row |= {
                "policy": name,
                "person": f"p{p}",
                "group": "in_distribution",
                "passivity_filter": False,
                "mean_reward": r + 0.01 * rng.normal(),
                "best_constant_on_training": False,
                "safety_stops": float(name == "SAC" and p < sac_stops),
            }
            rows.append(row)
    return pd.DataFrame(rows)


def test_compares_verdict_and_the_learned_sentences_flip_to_the_stop_count():
    clean = compare.paired(_compare_runs())
    said = compare.verdict(clean, "in_distribution")["SAC"]
    assert said.startswith("beats adaptive (paper)") and "beats oracle (privileged)" in said
    assert "SAC beats the paper's law in distribution" in report_training.learned_sentence(
        compare.summarize(_compare_runs()), clean
    )
    assert "SAC beats the paper's law in distribution" in report_training.learned_plainly(clean)
    runs = _compare_runs(sac_stops=1)
    stopped = compare.paired(runs)
    assert compare.summarize(runs).set_index("policy").safety_stops["SAC"] == 1
    said = compare.verdict(stopped, "in_distribution")["SAC"]
    assert "beats" not in said and f"it was {STOPPED} in 1 of 6 episodes" in said
    for text in (
        report_training.learned_sentence(compare.summarize(runs), stopped),
        report_training.learned_plainly(stopped),
    ):
        assert "SAC beats" not in text and "SAC is not compared with the paper's law" in text
        assert f"{STOPPED} in 1 of 6 episodes" in text


def test_the_budget_benchmark_beats_the_law_only_without_stops():
    row = SimpleNamespace(paired_ci_low=0.01, paired_ci_high=0.1, reward_ci_low=0.5, law_ci_high=0.4)
    assert report_training.beats_law(row)
    row.stops = 1
    assert not report_training.beats_law(row)
    row.stops, row.law_stops = 0, 1
    assert not report_training.beats_law(row)


# ------------------------------------------------------------------ the people and the sweeps
def _cells(stops: int) -> pd.DataFrame:
    """Three sensitivity cells where the law is ahead of constant K = 100; ``stops`` of them
    with a stopped episode."""
    return pd.DataFrame(
        {
            "behaviour": "slacker",
            "human_stiffness": [10.0, 100.0, 1000.0],
            "policy": "adaptive",
            "baseline": "constant K=100",
            "metric": "mean_reward",
            "n": 3,
            "mean_diff": 0.2,
            "ci_low": 0.1,
            "ci_high": 0.3,
            "wins": 3,
            "losses": 0,
            "ties": 0,
            "wilcoxon_p": 0.25,
            "episodes": 3,
            "stops": [1, 1, 1][:stops] + [0] * (3 - stops),
            "baseline_episodes": 3,
            "baseline_stops": 0,
        }
    )


def test_the_sensitivity_counts_flip_to_the_stop_count():
    assert "ahead of constant K = 100 with a paired 95 % CI above zero in 3," in (
        report_people.sensitivity_counts_sentence(_cells(0))
    )
    text = report_people.sensitivity_counts_sentence(_cells(2))
    assert (
        "above zero in 1," in text and "no verdict in 2 (the safety monitor stopped episodes there)" in text
    )
    assert "in 1," in report_people.sensitivity_reactive_sentence(_cells(2))
    assert f"(policy was {STOPPED} in 1 of 3 episodes)" in report_people.sensitivity_reactive_markdown(
        _cells(2)
    )


def test_the_sensitivity_map_marks_a_stopped_cell_instead_of_a_star():
    sens = csv("sensitivity.csv").assign(safety_stops=0.0)  # the committed run's stops cleared
    cell = (sens.behaviour == "follower") & (sens.human_stiffness == 1000.0) & (sens.policy == "adaptive")
    ahead = sens.copy()
    ahead.loc[cell, "mean_reward"] = ahead.loc[
        (sens.behaviour == "follower") & (sens.human_stiffness == 1000.0) & (sens.policy == "constant K=100"),
        "mean_reward",
    ].to_numpy() + [0.10, 0.11, 0.12]  # the law ahead on every seed, the CI above 0: a star
    row = lambda md: next(x for x in md.splitlines() if x.startswith("| follower"))  # noqa: E731
    assert row(report.sensitivity_paired_markdown(ahead)).endswith("(3/3)* |")
    stopped = ahead.assign(safety_stops=0.0)
    stopped.loc[cell & (sens.seed == sens.seed.min()), "safety_stops"] = 1.0
    assert row(report.sensitivity_paired_markdown(stopped)).endswith("(3/3)† |")
    assert "†" in report_prose.sensitivity_paired_protocol(stopped)
    assert "†" not in report_prose.sensitivity_paired_protocol(ahead)
    assert "the safety monitor stopped an episode" in report_prose.sensitivity_behaviours(stopped)


def test_the_gallerys_ordering_and_the_sweep_sentence_flip_to_the_stop_count():
    gallery = pd.DataFrame(
        {
            "group": "gallery:slacker",
            "passivity_filter": False,
            "metric": "mean_reward",
            "baseline": "adaptive (paper)",
            "policy": "constant K=100",
            "n": 3,
            "mean_diff": -0.2,
            "ci_low": -0.3,
            "ci_high": -0.1,
            "stops": 0,
            "episodes": 3,
            "baseline_stops": [0],
            "baseline_episodes": 3,
        }
    )
    assert "holds for slacker;" in report_people.gallery_sentence(gallery)
    text = report_people.gallery_sentence(gallery.assign(baseline_stops=1))  # the law itself stopped
    assert "holds for none;" in text and "no verdict for slacker" in text
    paired = pd.DataFrame(
        {
            "participation": [0.5, 1.0],
            "policy": "adaptive",
            "baseline": "constant:100",
            "metric": "mean_reward",
            "ci_low": 0.1,
            "ci_high": 0.2,
            "stops": [0, 1],
            "episodes": 3,
        }
    )
    summary = pd.DataFrame(
        {
            "participation": [0.5, 0.5, 1.0, 1.0],
            "policy": ["adaptive", "constant:100"] * 2,
            "metric": "mean_reward",
            "mean": [0.3, 0.2, 0.3, 0.2],
            "n_seeds": 3,
            "safety_stops": [0, 0, 1, 0],
        }
    )
    text = report_people.sweep_sentence(summary, paired)
    assert (
        "ahead at p = 0.5;" in text and "not compared (the safety monitor stopped episodes) at p = 1" in text
    )
    assert f"adaptive (0.300, {STOPPED} in 1 of 3 seeds)" in text


def test_the_sessions_table_counts_stopped_trials_only_where_there_are_any():
    summary = csv("sessions_summary.csv")
    assert "stopped" not in report_people.sessions_markdown(summary.assign(safety_stops=0))
    lines = report_people.sessions_markdown(summary.assign(safety_stops=[2] + [0] * (len(summary) - 1)))
    assert "trials stopped by the safety monitor |" in lines and lines.splitlines()[2].endswith("| 2 |")


def test_parameter_sweeps_count_stops_per_configuration(tmp_path):
    """summary.csv's ``safety_stops`` and summary_paired.csv's per-side counts, from a sweep's
    long rows (the stops are counted, not paired as a metric)."""
    rows = []
    for policy, stopped in (("constant:100", (0, 0, 0)), ("adaptive", (0, 1, 1))):
        for seed, stop in enumerate(stopped):
            for metric, value in (
                ("mean_reward", 0.1 * seed + (policy == "adaptive")),
                ("safety_stops", stop),
                ("stop_time", 4.0 if stop else np.nan),
            ):
                rows.append(
                    {
                        "run_id": f"{policy}-{seed}",
                        "policy": policy,
                        "participation": 1.0,
                        "seed": seed,
                        "status": "ok",
                        "error": "",
                        "metric": metric,
                        "value": float(value),
                    }
                )
    (tmp_path / "runs").mkdir()
    pd.DataFrame(rows).to_parquet(tmp_path / "runs" / "all.parquet")
    summary = parameters.summarize(tmp_path)
    assert {p: set(g) for p, g in summary.groupby("policy").safety_stops} == {
        "adaptive": {2},
        "constant:100": {0},
    }
    paired = pd.read_csv(tmp_path / "summary_paired.csv")
    assert set(paired.metric) == {"mean_reward"}  # the monitor's record is not a paired metric
    row = paired.iloc[0]
    assert (row.stops, row.episodes, row.baseline_stops) == (2, 3, 0) and row_reading(row) == "stopped"


def _training(stops: int) -> pd.DataFrame:
    """Two configurations, 3 runs x 4 people each, the first far ahead of the second and of
    the law; ``stops`` of the first's evaluation episodes stopped by the monitor."""
    rows = []
    for c, (label, offset) in enumerate((("sac", 1.0), ("ppo", -1.0))):
        for seed in range(3):
            for p in range(4):
                rows.append(
                    {
                        "run_id": f"{label}{seed}",
                        "config_label": label,
                        "seed": seed,
                        "person": f"p{p}",
                        "mean_reward": offset + 0.01 * (seed + p),
                        "law_mean_reward": 0.0,
                        "wall_s": 10.0,
                        "safety_stops": float(c == 0 and seed * 4 + p < stops),
                        "law_safety_stops": 0.0,
                    }
                )
    return pd.DataFrame(rows)


def test_training_sweeps_count_stops_per_configuration_and_say_better_only_without():
    pytest.importorskip("rliable")
    texts = {}
    for stops in (0, 2):
        final = _training(stops)
        table = train_sweep.summary_table(final)
        assert table.safety_stops.to_dict() == {"sac": stops, "ppo": 0}
        agg = rl_stats.aggregates(final, reps=50)
        assert agg.set_index("config").safety_stops.to_dict() == {"sac": stops, "ppo": 0}
        assert agg.set_index("config").episodes.to_dict() == {"sac": 12, "ppo": 12}
        poi = rl_stats.probability_of_improvement(final, reps=50)
        texts[stops] = rl_stats.summary_text(agg, poi)
        md = report_sweeps.aggregates_markdown(agg)
        assert ("stopped by the safety monitor (model / law) |" in md) == bool(stops)
    assert "sac is better than ppo" in texts[0] and "ahead of the paper's law" in texts[0]
    assert "better" not in texts[2] and "ahead of the paper's law" not in texts[2]
    assert f"no verdict: sac was {STOPPED} in 2 of 12 episodes" in texts[2]
    assert f"not compared with the paper's law (sac was {STOPPED} in 2 of 12 episodes)" in texts[2]
    old = _training(0).drop(columns=["safety_stops", "law_safety_stops"])  # runs made before the monitor
    assert train_sweep.summary_table(old).safety_stops.to_dict() == {"sac": 0, "ppo": 0}


# ------------------------------------------------------------------ Table 3 and the admittances
def _table3_paired(stops: int, baseline_stops: int = 0) -> pd.DataFrame:
    """table3_paired.csv with the law 0.01-0.2 ahead of constant K = 100 (SI, p = 1)."""
    paired = csv("table3_paired.csv")
    row = (
        (paired.variant == "SI, p = 1")
        & (paired.policy == "adaptive")
        & (paired.baseline == "constant K=100")
    )
    paired.loc[row, ["ci_low", "ci_high", "mean_diff"]] = (0.01, 0.2, 0.1)
    paired["episodes"], paired["baseline_episodes"] = paired.n, paired.n
    paired["stops"], paired["baseline_stops"] = 0, 0
    paired.loc[row, ["stops", "baseline_stops"]] = (stops, baseline_stops)
    return paired


@pytest.mark.parametrize("stops", [(1, 0), (0, 1)])
def test_table3_is_reproduced_only_without_stops(stops):
    t3 = csv("table3.csv")
    assert report_table3.table3_headline(t3, _table3_paired(0)).startswith("reproduced: ")
    assert "confirms the paper's direction" in report_table3._sentence_table3(t3, _table3_paired(0))
    head = report_table3.table3_headline(t3, _table3_paired(*stops))
    assert head.startswith("not reproduced (") and STOPPED in head
    text = report_table3._sentence_table3(t3, _table3_paired(*stops))
    assert "confirms" not in text and "gives no verdict (the safety monitor stopped episodes)" in text
    assert "stopped by the safety monitor |" not in report_table3.table3_markdown(t3.assign(safety_stops=0))
    t3 = t3.assign(safety_stops=[1] + [0] * (len(t3) - 1))
    assert "| stopped by the safety monitor |" in report_table3.table3_markdown(t3)


def test_an_admittance_the_monitor_stopped_is_never_the_choice():
    stab = csv("admittance_stability.csv").assign(safety_stops=0.0)
    worst = stab.groupby(["admittance_mass", "admittance_damping"], sort=False).force_oscillation.max()
    best = worst.idxmin()
    mine = (stab.admittance_mass == best[0]) & (stab.admittance_damping == best[1])
    name = f"M_r = {best[0]:g} kg, B_r = {best[1]:g} N s/m has the smallest"
    assert name in report_prose.stability_choice(stab)
    stab.loc[stab.index[mine][0], "safety_stops"] = 1.0
    text = report_prose.stability_choice(stab)
    assert name not in text and "The safety monitor stopped 1 of" in text and "never stopped" in text


def test_the_comparison_table_counts_stops_only_where_there_are_any():
    def both(stops: int) -> pd.DataFrame:
        runs = _compare_runs(stops)
        ood = runs.assign(group="ood_low_participation", person=runs.person + "-ood")
        return compare.summarize(pd.concat([runs, ood], ignore_index=True))

    assert STOPPED not in report.compare_markdown(both(0))
    line = next(x for x in report.compare_markdown(both(1)).splitlines() if x.startswith("| SAC"))
    assert line.endswith("| 1 of 6 / 1 of 6 |")
