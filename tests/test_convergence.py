"""The convergence check of the optimum: the ascent starts where it is told, never loses, its
reward is a plain env's replay, and the check's sentence follows its numbers."""

import json
from dataclasses import asdict

import numpy as np
import pandas as pd
import pytest

from experiments.evaluation import convergence, optimum
from experiments.evaluation.scorecard import OptimumCache, cache_key
from experiments.evaluation.suites import episodes
from experiments.io import read_meta

pytestmark = pytest.mark.xdist_group("convergence")

SMALL = {"knots": 3, "rounds": 1, "population": 4}


@pytest.fixture(scope="module")
def episode():
    """A short episode (a centre-out reach, 4.7 s at 10 Hz) and a constant schedule on it."""
    ep = episodes("centre_out", 1)[0]
    n_steps = optimum.Evaluator(ep.profile, ep.seed, 1, ep.env()).n_steps
    return ep, np.full((n_steps, 2), -0.5)


@pytest.fixture(scope="module")
def refined(episode):
    ep, start = episode
    return convergence.refine(ep.profile, ep.seed, ep.env(), start, **SMALL)


def test_the_ascent_never_loses_and_its_reward_is_a_plain_env_replay(episode, refined):
    ep, start = episode
    actions, reward, first, n = refined
    assert first == pytest.approx(
        optimum.replay(start, ep.profile, ep.seed, ep.env())["mean_reward"], abs=1e-12
    )
    assert reward >= first
    assert reward == pytest.approx(
        optimum.replay(actions, ep.profile, ep.seed, ep.env())["mean_reward"], abs=1e-12
    )
    assert np.all(np.abs(actions) <= 1.0)
    # one round: the start, 3 knots x 2 axes x 2 signs, and at most one combination
    assert 1 + 12 <= n <= 1 + 12 + 1
    assert (reward > first) == (not np.array_equal(actions, start))


def test_the_ascent_is_deterministic(episode, refined):
    ep, start = episode
    again = convergence.refine(ep.profile, ep.seed, ep.env(), start, **SMALL)
    assert np.array_equal(again[0], refined[0]) and again[1:] == refined[1:]


def test_without_rounds_the_start_comes_back_exactly(episode):
    ep, start = episode
    actions, reward, first, n = convergence.refine(
        ep.profile, ep.seed, ep.env(), start, rounds=0, population=1
    )
    assert np.array_equal(actions, start) and reward == first and n == 1


def test_a_start_reward_the_simulator_does_not_give_is_refused(episode):
    ep, start = episode
    with pytest.raises(ValueError, match="plan it again"):
        convergence.refine(ep.profile, ep.seed, ep.env(), start, rounds=0, population=1, start_reward=1.0)


def test_changes_clipped_away_are_not_tried():
    hats = optimum.basis(5, 2, "linear")
    current = np.array([[1.0, 0.0]] * 5)
    seqs, where = convergence.candidates(current, hats, 0.5)
    assert len(seqs) == 2 * 3  # x: only -step per knot; y: both signs
    assert all(not np.array_equal(s, current) for s in seqs) and np.all(np.abs(seqs) <= 1)
    assert where.count((0, 0)) == 1 and where.count((0, 1)) == 2


def test_the_check_refines_the_cached_optimum_against_the_laws_regret(tmp_path, episode):
    ep, start = episode
    first = optimum.replay(start, ep.profile, ep.seed, ep.env())["mean_reward"]
    key = cache_key(ep, asdict(optimum.PlannerSettings()))
    OptimumCache(tmp_path / "optimum_cache").add(
        [{**ep.keys(), "key": key, "mean_reward": first, "actions": start.ravel().tolist()}]
    )
    who = {"suite": ep.suite, "unit": ep.unit}
    runs = pd.DataFrame(
        [{**who, "policy": "adaptive", "mean_reward": first - 0.01, "regret": 0.01},
         {**who, "policy": "optimum", "mean_reward": first, "regret": 0.0}]
    )  # fmt: skip
    runs.to_csv(tmp_path / "scorecard_runs.csv", index=False)
    table = convergence.check(tmp_path / "optimum_cache", ["centre_out"], 1, ["eq8"], per_suite=1, workers=1,
                              out=tmp_path / "out", **SMALL)  # fmt: skip
    row = table.iloc[0]
    assert len(table) == 1 and row.unit == ep.unit and row.reward == "eq8" and bool(row.same_optimum)
    assert row.optimum_reward == pytest.approx(first, abs=1e-12) and row.gain >= 0
    assert row.gain_to_law_regret == pytest.approx(row.gain / 0.01)
    written = pd.read_csv(tmp_path / "out" / convergence.TABLE)
    assert written.refined_reward.iloc[0] == pytest.approx(row.refined_reward)
    assert json.dumps(read_meta(tmp_path / "out" / convergence.TABLE)["config"]["refine"]) == json.dumps(
        SMALL
    )


def table(gains, regrets):
    r = [convergence.ratio(g, x) for g, x in zip(gains, regrets, strict=True)]
    return pd.DataFrame({"gain": gains, "law_regret": regrets, "gain_to_law_regret": r})


def test_the_sentence_follows_the_numbers():
    met = convergence.convergence_sentence(table([0.0001, 0.0003], [0.1, 0.1]))
    assert "goal is met" in met and "2 of 2" in met and "0.3 %" in met and "median 0.2 %" in met
    missed = convergence.convergence_sentence(table([0.0001, 0.005], [0.1, 0.1]))
    assert "goal is not met" in missed and "1 of 2" in missed and "5 %" in missed
    assert "not met" in convergence.convergence_sentence(
        table([0.001], [0.0])
    )  # a gain where the law has none
