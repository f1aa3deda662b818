"""`rehab headline` (`make demo`): the tolerance it judges files by, the files it writes, and
that those files are what the code gives, file by file.

The headline reruns Table 3 (with its variants and paired reading), the closed-loop
identification grid, three quick figures and a small score card whose optimum comes from the
shipped cache. Running it whole takes minutes of two cores, so the slow test here rebuilds
each of its CSVs from its parts: the quick figures whole, a sample of each runs file's rows
through the same episode functions, and every summary from the committed rows it summarizes.
"""

import json
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd
import pytest

from experiments import cli
from experiments.evaluation import scorecard as sc
from experiments.io import LEARNED_RTOL, RESULTS_RTOL, table_difference

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def test_table_difference_judges_each_number_on_its_column():
    committed = pd.DataFrame(
        {"policy": ["a", "b", "c"], "reward": [1.0, -0.5, 1e-6], "p": [0.5, np.nan, 0.01]}
    )
    assert table_difference(committed.copy(), committed) == 0
    # a number near 0 is judged on its column's scale (1.0), not on itself
    near_zero = committed.assign(reward=[1.0, -0.5, 1e-6 + 5e-7])
    assert table_difference(near_zero, committed) == pytest.approx(5e-7) and 5e-7 <= RESULTS_RTOL
    moved = committed.assign(reward=committed.reward * (1 + 1e-5))  # a real change: 1e-5 of the column
    assert table_difference(moved, committed) == pytest.approx(1e-5) and 1e-5 > RESULTS_RTOL
    for broken in (
        committed.assign(p=[0.5, 0.3, 0.01]),  # a NaN that moved
        committed.assign(policy=["a", "b", "d"]),  # text
        committed[["reward", "policy", "p"]],  # column order
        committed.iloc[:2],  # rows
    ):
        assert table_difference(broken, committed) == float("inf")
    assert RESULTS_RTOL < LEARNED_RTOL < 0.1  # a different model moves a learned row by >= 0.1


def _recipe(target: str) -> list[str]:
    """The commands of a Makefile target (its tab-indented lines)."""
    lines = (ROOT / "Makefile").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"{target}:"))
    body = []
    for line in lines[start + 1 :]:
        if not line.startswith("\t"):
            break
        body.append(line.strip())
    return body


def test_make_demo_runs_the_headline_and_make_reproduce_everything():
    assert _recipe("demo") == ["$(VENV)/bin/rehab headline --out results"]
    assert _recipe("reproduce") == ["$(VENV)/bin/rehab reproduce --out results"]
    args = cli.build_parser().parse_args(["headline"])
    assert args.func is cli._headline and args.out == "results"


def test_the_headline_score_card_plans_nothing():
    """Every episode of the headline's score card has its optimum in the shipped cache, and
    its policies are the shipped card's: the card is read, never planned, and every row has a
    shipped row to meet."""
    people = {s: sc.SCORECARD_PEOPLE[s] for s in cli.HEADLINE_SUITES}
    episodes = sc.suite_episodes(cli.HEADLINE_SUITES, people)
    cache, settings = sc.OptimumCache(cli.SHIPPED_CARD / sc.CACHE_DIR), sc.card_settings()
    assert episodes and all(cache.get(sc.cache_key(ep, settings)) is not None for ep in episodes)
    shipped = pd.read_csv(cli.SHIPPED_CARD / "scorecard_runs.csv")
    assert {ep.unit for ep in episodes} <= set(shipped.unit)
    assert set(sc.DEFAULT_POLICIES) <= set(shipped.policy)


def test_the_headline_names_a_package_whose_version_differs(tmp_path):
    from experiments.io import versions

    table = tmp_path / "table3_runs.csv"
    table.with_suffix(".meta.json").write_text(json.dumps({"versions": versions()}))
    assert cli.version_warning(table) is None
    table.with_suffix(".meta.json").write_text(json.dumps({"versions": {**versions(), "mujoco": "0.1"}}))
    assert f"mujoco 0.1 (now {mujoco.__version__})" in str(cli.version_warning(table))


def _same_versions(table: str) -> None:
    """The results are bit for bit on the versions they were made with: name them if not."""
    made = json.loads((RESULTS / table).with_suffix(".meta.json").read_text())["versions"]["mujoco"]
    assert mujoco.__version__ == made, (
        f"results/{table} was made with MuJoCo {made}, this is {mujoco.__version__}: the numbers differ by "
        "more than the tolerance across CPUs; install the pinned version (constraints.txt)"
    )


def _rows(table: str, **where: object) -> pd.DataFrame:
    df = pd.read_csv(RESULTS / table)
    for col, value in where.items():
        df = df[df[col] == value]
    return df.reset_index(drop=True)


@pytest.mark.slow
def test_the_headline_regenerates_its_committed_csvs(tmp_path):
    from experiments.paper import figures, identification, table3

    _same_versions("table3_runs.csv")
    # the quick figures, whole (demo_movement.csv: tests/test_results.py)
    figures.participation(tmp_path, seed=0)
    figures.variable_impedance(tmp_path, seed=0)
    for name in ("participation.csv", "variable_impedance.csv", "variable_impedance_check.csv",
                 "variable_impedance_series.csv"):  # fmt: skip
        assert table_difference(pd.read_csv(tmp_path / name), pd.read_csv(RESULTS / name)) <= RESULTS_RTOL, (
            name
        )

    # Table 3: every policy on the first person and on the fifth, where the law's stiffness
    # meets its K_min clamp (the row a change of MuJoCo moves most), then the summary
    runs = pd.concat([_rows("table3_runs.csv", seed=seed) for seed in (0, 4)], ignore_index=True)
    fresh = pd.DataFrame([{"policy": r.policy, "seed": r.seed, **table3.episode(r.policy, r.seed)[0]}
                          for r in runs.itertuples()])  # fmt: skip
    assert table_difference(fresh, runs) <= RESULTS_RTOL
    all_runs = pd.read_csv(RESULTS / "table3_runs.csv")
    assert table_difference(table3.summarize(all_runs), pd.read_csv(RESULTS / "table3.csv")) <= RESULTS_RTOL

    # the variants: the first person at p = 0.8, every policy in both readings
    variants = _rows("table3_variants_runs.csv", seed=0, participation=0.8)
    jobs = [job for job in table3._variant_jobs(1, 0, a2=False) if job[2] == 0.8]
    again, _ = table3._variant_rows(jobs, [table3.scored_episode(*job) for job in jobs])
    order = {name: i for i, name in enumerate(table3.variant_policies())}
    again = again.sort_values(["reading", "policy"], key=table3._policy_key(order), ignore_index=True)
    assert table_difference(again, variants) <= RESULTS_RTOL
    all_variants = pd.read_csv(RESULTS / "table3_variants_runs.csv")
    for name, fn in (
        ("table3_variants.csv", table3.summarize_variants),
        ("table3_paired.csv", table3.paired_variants),
    ):
        assert table_difference(fn(all_variants), pd.read_csv(RESULTS / name)) <= RESULTS_RTOL, name

    # identification: a leader at 300 N/m under K_r = 100 and the law, every estimator
    cells = _rows("closed_loop_identification.csv", behaviour="leads", k_h=300.0, seed=0)
    cells = cells[cells.robot.astype(str).isin(["100", "adaptive"])].reset_index(drop=True)
    fresh = pd.DataFrame([identification.episode(r.behaviour, r.k_h, str(r.robot), r.estimator, 0)
                          for r in cells.itertuples()])  # fmt: skip
    for table in (fresh, cells):  # no stop: "" in the episode's row, an empty cell in the CSV
        table["safety_stop"] = table["safety_stop"].fillna("")
    assert (
        len(fresh) == 8
        and table_difference(fresh.astype({"robot": str}), cells.astype({"robot": str})) <= RESULTS_RTOL
    )
    grid = pd.read_csv(RESULTS / "closed_loop_identification.csv", dtype={"robot": str})
    summary = pd.read_csv(RESULTS / "closed_loop_identification_summary.csv", dtype={"robot": str})
    again = identification.summarize(grid)
    for table in (again, summary):  # no stop: "" from the code, an empty cell in the CSV
        table["stop_limits"] = table["stop_limits"].fillna("")
    assert table_difference(again, summary) <= RESULTS_RTOL

    # the score card: the first held-out episode under an analytic and a learned policy
    shipped = pd.read_csv(cli.SHIPPED_CARD / "scorecard_runs.csv")
    ep = sc.suite_episodes(["heldout"], 1)[0]
    for name, rtol in (("oracle", RESULTS_RTOL), ("model:agents/models/ppo", LEARNED_RTOL)):
        row = shipped[(shipped.suite == ep.suite) & (shipped.unit == ep.unit) & (shipped.policy == name)]
        row = row.reset_index(drop=True)
        got = pd.DataFrame([sc.run_episode(name, ep)])
        cols = [c for c in got.columns if c in row.columns]
        assert len(row) == 1 and len(cols) > 10
        assert table_difference(got[cols], row[cols]) <= rtol, name
