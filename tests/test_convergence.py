"""The convergence check of the optimum: twice the planner's budget on the card's cached
episodes, through the cache, set against the law's regret; the sentence follows its numbers."""

import json
from dataclasses import asdict

import pandas as pd
import pytest

from experiments.evaluation import convergence, optimum
from experiments.evaluation import scorecard as sc
from experiments.evaluation.suites import episodes
from experiments.io import read_meta

pytestmark = pytest.mark.xdist_group("convergence")

#: A small planner: one CEM iteration of 4, one refinement round on 3 knots.
SMALL = {"population": 4, "iterations": 1, "knots": 3, "refine_rounds": 1}


@pytest.fixture(scope="module")
def card(tmp_path_factory):
    """A one-episode card (a centre-out reach, 4.7 s at 10 Hz): its optimum planned and cached
    at SMALL's budget, and its runs with a law 0.01 below the optimum."""
    tmp = tmp_path_factory.mktemp("convergence")
    ep = episodes("centre_out", 1)[0]
    settings = sc.card_settings(SMALL)
    row = sc.plan_episode(ep, settings)
    sc.OptimumCache(tmp / sc.CACHE_DIR).add([row])
    who = {"suite": ep.suite, "unit": ep.unit}
    best = row["mean_reward"]
    pd.DataFrame(
        [{**who, "policy": "adaptive", "mean_reward": best - 0.01, "regret": 0.01},
         {**who, "policy": "optimum", "mean_reward": best, "regret": 0.0}]
    ).to_csv(tmp / convergence.RUNS, index=False)  # fmt: skip
    table = convergence.check(tmp / sc.CACHE_DIR, ["centre_out"], 1, ["eq8"], per_suite=1, workers=1,
                              out=tmp / "out", settings=SMALL)  # fmt: skip
    return tmp, ep, row, table


def test_the_check_plans_twice_the_budget_and_sets_the_change_against_the_laws_regret(card):
    tmp, ep, row, table = card
    r = table.iloc[0]
    assert len(table) == 1 and r.unit == ep.unit and r.reward == "eq8" and bool(r.same_optimum)
    assert r.optimum_reward == row["mean_reward"]
    doubled = optimum.PlannerSettings(**sc.card_settings(SMALL)).doubled()
    again = optimum.plan(ep.profile, ep.seed, ep.env(), **asdict(doubled))[1]
    assert r.doubled_reward == pytest.approx(again, abs=1e-12)  # the doubled plan, replayed
    assert r.change == pytest.approx(r.doubled_reward - r.optimum_reward, abs=1e-15)
    assert r.change_to_law_regret == pytest.approx(abs(r.change) / 0.01)
    assert r.doubled_episodes > r.episodes  # twice the search (an early stop may end it sooner)
    written = pd.read_csv(tmp / "out" / convergence.TABLE)
    assert list(written.columns) == convergence.COLUMNS
    meta = read_meta(tmp / "out" / convergence.TABLE)["config"]
    assert meta["doubled"] == asdict(doubled) and (doubled.iterations, doubled.refine_rounds) == (2, 2)
    assert doubled.restarts == 2 * sc.CARD_PLANNER.restarts
    assert json.dumps(meta["planner"], sort_keys=True) == json.dumps(sc.card_settings(SMALL), sort_keys=True)


def test_the_doubled_plan_is_cached_so_a_second_check_plans_nothing(card, monkeypatch):
    tmp, ep, _, table = card
    doubled = asdict(optimum.PlannerSettings(**sc.card_settings(SMALL)).doubled())
    assert sc.OptimumCache(tmp / sc.CACHE_DIR).get(sc.cache_key(ep, doubled)) is not None

    def no_planning(*args, **kwargs):
        raise AssertionError("planned again")

    monkeypatch.setattr(sc, "plan_episode", no_planning)
    again = convergence.check(tmp / sc.CACHE_DIR, ["centre_out"], 1, ["eq8"], per_suite=1, workers=1,
                              out=tmp / "again", settings=SMALL)  # fmt: skip
    pd.testing.assert_frame_equal(
        again.drop(columns=["doubled_wall_s"]), table.drop(columns=["doubled_wall_s"])
    )


def test_without_the_cards_runs_or_its_optimum_the_check_says_what_to_run(tmp_path):
    with pytest.raises(ValueError, match="run `rehab scorecard` first"):
        convergence.check(tmp_path / sc.CACHE_DIR, ["centre_out"], 1, ["eq8"], settings=SMALL)
    pd.DataFrame(columns=["suite", "unit", "policy", "mean_reward", "regret"]).to_csv(
        tmp_path / convergence.RUNS, index=False
    )
    with pytest.raises(ValueError, match="no optimum with its actions"):
        convergence.check(tmp_path / sc.CACHE_DIR, ["centre_out"], 1, ["eq8"], settings=SMALL)


def table(changes, regrets, suites=None):
    r = [convergence.ratio(c, x) for c, x in zip(changes, regrets, strict=True)]
    suites = suites or ["a"] * len(changes)
    return pd.DataFrame(
        {"suite": suites, "change": changes, "law_regret": regrets, "change_to_law_regret": r}
    )


def test_the_sentence_follows_the_numbers():
    met = convergence.convergence_sentence(table([0.0001, -0.0003], [0.1, 0.1]))
    assert "goal is met" in met and "2 of 2 episodes" in met and "0.3 %" in met and "median 0.2 %" in met
    missed = convergence.convergence_sentence(table([0.0001, 0.005], [0.1, 0.1], ["a", "b"]))
    assert "goal is not met" in missed and "1 of 2 episodes" in missed and "5 %" in missed
    assert "1 of 2 suites" in missed and "(over it: b)" in missed and "ended lower" not in missed
    assert "in 1 the doubled search ended lower" in met
    assert "not met" in convergence.convergence_sentence(
        table([0.001], [0.0])
    )  # a change where the law has none
    assert convergence.ratio(0.0, 0.0) == 0.0 and convergence.ratio(-0.002, 0.1) == pytest.approx(0.02)


def test_the_per_suite_table_reads_the_check(tmp_path):
    from experiments.reporting.scorecard import convergence_markdown

    t = table([0.0001, 0.005, -0.0002], [0.1, 0.1, 0.1], ["a", "b", "b"])
    t.to_csv(tmp_path / convergence.TABLE, index=False)
    md = convergence_markdown(tmp_path)
    assert "| a | 1 | 0.1 | 0.1 | yes |" in md and "| b | 2 | 5 | 2.6 | no |" in md
