"""The score card's baselines, rewards, statistics and cache (experiments.evaluation.scorecard):
the per-person best constant is the argmax of the person's seed mean over its grid (ties to the
softest) and its rows are the chosen constant's bit for bit; the person is the unit of every
mean and paired difference; a suite under the assist-as-needed cost is ``<suite>@aan`` while
eq. 8's episodes keep their cache keys; a stale cached optimum is replayed from its actions,
or planned again without them; the clinical measures of every episode; and the words on what
adapting can pay follow the signs of the tables."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as scipy_stats

from agents.registry import parse_policy
from experiments.evaluation import clinical, suites
from experiments.evaluation import scorecard as sc
from experiments.evaluation.compare import METRICS
from experiments.evaluation.episodes import episode_metrics, run_policy_episode, task_path_length
from experiments.evaluation.optimum import replay
from experiments.reporting import scorecard as report
from rehab_env.env import RehabArmEnv

#: the planner's budget here: 4 x 1 + the baselines (the card's restarts and refinement off)
TINY = {"population": 4, "iterations": 1, "restarts": 1, "refine_rounds": 0}
CLINICAL = ("sparc", "ldlj", "force_rms", "task_completion")


# ------------------------------------------------------------------ the best constant
def _runs(rows: list[tuple[str, str, int, str, float]]) -> pd.DataFrame:
    """A runs table from (person, task, seed, policy, mean_reward) rows, suite ``s``."""
    df = pd.DataFrame(rows, columns=["person", "task", "seed", "policy", "mean_reward"])
    return df.assign(
        suite="s", unit=[f"{p}/{t}/{s}" for p, t, s in zip(df.person, df.task, df.seed, strict=True)]
    )


GRID = ["constant:10", "constant:20", "constant:400"]


def test_best_constant_is_the_argmax_of_the_seed_mean_ties_to_the_softest():
    rows = [
        # ann on reach: seed 0 alone would pick 10, the seed mean picks 20 (-0.5, 0.25, 0.0)
        ("ann", "reach", 0, "constant:10", 1.0), ("ann", "reach", 0, "constant:20", 0.0),
        ("ann", "reach", 0, "constant:400", 0.0), ("ann", "reach", 1, "constant:10", -2.0),
        ("ann", "reach", 1, "constant:20", 0.5), ("ann", "reach", 1, "constant:400", 0.0),
        # ann on another task: her own choice per task (400)
        ("ann", "circle", 0, "constant:10", -1.0), ("ann", "circle", 0, "constant:20", -1.0),
        ("ann", "circle", 0, "constant:400", 2.0),
        # bob: 20 and 400 tie at the top: the softest, 20
        ("bob", "reach", 0, "constant:10", -3.0), ("bob", "reach", 0, "constant:20", 1.5),
        ("bob", "reach", 0, "constant:400", 1.5),
        # off the grid: kept as it is
        ("ann", "reach", 0, "adaptive", 9.0), ("bob", "reach", 0, "adaptive", 9.0),
    ]  # fmt: skip
    runs = _runs(rows)
    grids = {(s, u): GRID for s, u in zip(runs.suite, runs.unit, strict=True)}
    keep = {sc.K_MIN_POLICY, sc.K_MAX_POLICY, "adaptive", sc.BEST_CONSTANT}
    out = sc.with_best_constant(runs, grids, keep)
    best = out[out.policy == sc.BEST_CONSTANT]
    chosen = best.groupby(["person", "task"]).best_constant_k.agg(["min", "max", "size"])
    assert chosen.to_dict("index") == {("ann", "circle"): {"min": 400.0, "max": 400.0, "size": 1},
                                       ("ann", "reach"): {"min": 20.0, "max": 20.0, "size": 2},
                                       ("bob", "reach"): {"min": 20.0, "max": 20.0, "size": 1}}  # fmt: skip
    # its rows are the chosen constant's, seed by seed
    for _, r in best.iterrows():
        src = runs[(runs.unit == r.unit) & (runs.policy == f"constant:{r.best_constant_k:g}")]
        assert src.mean_reward.tolist() == [r.mean_reward]
    # the grid's constant not kept is gone; K_min, K_max and the off-grid rows stay, every one
    assert "constant:20" not in set(out.policy)
    for name in (sc.K_MIN_POLICY, sc.K_MAX_POLICY, "adaptive"):
        assert len(out[out.policy == name]) == len(runs[runs.policy == name]), name
    assert len(out) == len(runs) - (runs.policy == "constant:20").sum() + len(best)
    # kept: nothing dropped
    everything = sc.with_best_constant(runs, grids, {*keep, "constant:20"})
    assert len(everything) == len(runs) + len(best)


def test_best_constant_flips_when_the_seed_mean_flips():
    """The choice follows the numbers: raise one seed of 10 until its mean tops 20's."""
    rows = [("ann", "reach", 0, "constant:10", 1.0), ("ann", "reach", 0, "constant:20", 0.0),
            ("ann", "reach", 0, "constant:400", 0.0), ("ann", "reach", 1, "constant:10", -2.0),
            ("ann", "reach", 1, "constant:20", 0.5), ("ann", "reach", 1, "constant:400", 0.0)]  # fmt: skip
    runs = _runs(rows)
    grids = {(s, u): GRID for s, u in zip(runs.suite, runs.unit, strict=True)}
    pick = sc.with_best_constant(runs, grids, set()).query("policy == 'best_constant'")
    assert set(pick.best_constant_k) == {20.0}
    runs.loc[(runs.seed == 1) & (runs.policy == "constant:10"), "mean_reward"] = 0.0  # 10: 0.5 > 0.25
    pick = sc.with_best_constant(runs, grids, set()).query("policy == 'best_constant'")
    assert set(pick.best_constant_k) == {10.0}


def test_constant_grid_is_the_planners_so_the_optimum_is_never_below_it():
    from experiments.evaluation.optimum import CONSTANT_GRID

    grid = sc.constant_grid({})
    ks = [float(n.split(":")[1]) for n in grid]
    assert ks == list(CONSTANT_GRID)  # the constants the planner scores on every episode
    assert grid[0] == sc.K_MIN_POLICY and grid[-1] == sc.K_MAX_POLICY
    assert ks == sorted(ks)  # softest first: the first of equals is the softest
    assert sc.constant_grid({"k_min": 20.0, "k_max": 150.0}) == ["constant:30", "constant:100"]


def test_best_constant_on_a_real_run_is_the_chosen_constants_episode_bit_for_bit():
    """Two held-out people: the best constant's row is the grid point with the highest reward
    (every grid point run again here), its metrics equal to that constant's own run."""
    eps = suites.episodes("heldout", 2)
    runs, _ = sc.collect([sc.BEST_CONSTANT, sc.K_MIN_POLICY, sc.K_MAX_POLICY], eps, workers=1, optimum=False)
    assert list(dict.fromkeys(runs.policy)) == [
        sc.BEST_CONSTANT,
        sc.K_MIN_POLICY,
        sc.K_MAX_POLICY,
        "adaptive",
    ]
    assert len(runs) == 4 * len(eps)  # the grid's other points ran but are not on the card
    for ep in eps:
        grid = sc.constant_grid(ep.env())
        fresh = {k: sc.run_episode(k, ep) for k in grid}
        rewards = [fresh[k]["mean_reward"] for k in grid]
        want = grid[int(np.argmax(rewards))]  # one seed per person: the episode's own best
        row = runs[(runs.unit == ep.unit) & (runs.policy == sc.BEST_CONSTANT)].iloc[0]
        assert row.best_constant_k == float(want.split(":")[1])
        got, ref = row[list(METRICS)].astype(float).to_numpy(), np.array([fresh[want][m] for m in METRICS])
        assert np.array_equal(got, ref, equal_nan=True)
        for name in (sc.K_MIN_POLICY, sc.K_MAX_POLICY):  # the ends of the range, as run on their own
            mine = runs[(runs.unit == ep.unit) & (runs.policy == name)].iloc[0]
            assert mine.mean_reward == fresh[name]["mean_reward"]


# ------------------------------------------------------------------ the person is the unit
def _person_table() -> pd.DataFrame:
    """ann: 3 seeds, bob: 1; the law and constant:100 on each, every metric the reward."""
    law = {("ann", 0): 1.0, ("ann", 1): 2.0, ("ann", 2): 3.0, ("bob", 0): 10.0}
    diff = {("ann", 0): 0.0, ("ann", 1): 0.0, ("ann", 2): 3.0, ("bob", 0): 5.0}
    law_regret = {("ann", 0): 1.0, ("ann", 1): 1.0, ("ann", 2): 1.0, ("bob", 0): 5.0}
    pol_regret = {("ann", 0): 0.0, ("ann", 1): 0.0, ("ann", 2): 3.0, ("bob", 0): 1.0}
    rows = []
    for (person, seed), r in law.items():
        sides = (("adaptive", r, law_regret[person, seed]),
                 ("constant:100", r + diff[person, seed], pol_regret[person, seed]))  # fmt: skip
        for name, value, regret in sides:
            rows.append({"suite": "heldout", "person": person, "task": "reach_ac", "seed": seed,
                         "unit": f"{person}/reach_ac/{seed}", "policy": name, "safety_stops": 0.0,
                         **dict.fromkeys(METRICS, value), "regret": regret})  # fmt: skip
    return pd.DataFrame(rows)


def test_summarize_averages_each_person_first():
    runs = _person_table()
    s = sc.summarize(runs).set_index(["policy", "metric"])
    law = s.loc[("adaptive", "mean_reward")]
    assert law["mean"] == pytest.approx((2.0 + 10.0) / 2)  # the people's means: 2 and 10
    assert law["mean"] != pytest.approx(runs[runs.policy == "adaptive"].mean_reward.mean())  # not 4
    assert (law.n, law.episodes) == (2, 4)
    # Student t over the 2 people's means: 6 +- t(0.975, 1) * 4 / sqrt(2)
    half = scipy_stats.t.ppf(0.975, 1) * np.std([2.0, 10.0], ddof=1) / np.sqrt(2)
    assert (law.ci_low, law.ci_high) == pytest.approx((6.0 - half, 6.0 + half))
    assert (s.n == 2).all() and (s.episodes == 4).all()
    # the regret ratio over people: (1 + 1) / 2 over (1 + 5) / 2 (episodes would say 1 / 2)
    ratio = s.loc[("constant:100", "regret_ratio")]
    assert ratio["mean"] == pytest.approx(1 / 3) and ratio.n == 2
    assert np.isnan(ratio.ci_low) and np.isnan(ratio.ci_high)  # fewer than RATIO_MIN_PEOPLE: no interval
    assert ratio.ci_method == sc.CI_METHODS["ratio_bootstrap"]
    assert set(s.drop(index="regret_ratio", level="metric").ci_method) == {sc.CI_METHODS["t"]}
    assert sc.person_values(runs[runs.policy == "adaptive"], "mean_reward").to_dict() == {
        "ann": 2.0,
        "bob": 10.0,
    }


def test_paired_pairs_people_not_episodes():
    p = sc.paired(_person_table()).set_index("metric").loc["mean_reward"]
    assert (p.policy, p.baseline) == ("constant:100", "adaptive")
    assert p.n == 2  # people
    assert p.mean_diff == pytest.approx((1.0 + 5.0) / 2)  # ann's mean difference 1, bob's 5 (episodes: 2)
    assert (p.episodes, p.baseline_episodes) == (4, 4)
    assert p.wins == 2 and p.ci_method == sc.CI_METHODS["paired_t"]


def test_paired_has_every_present_baseline():
    runs = _person_table()
    extra = [runs[runs.policy == "constant:100"].assign(policy=n) for n in (*sc.BASELINES, sc.OPTIMUM)]
    p = sc.paired(pd.concat([runs, *extra], ignore_index=True))
    assert list(dict.fromkeys(p.baseline)) == ["adaptive", *sc.BASELINES, sc.OPTIMUM]
    assert (p.n == 2).all()


# ------------------------------------------------------------------ rewards
def test_reward_suite_names_round_trip_and_bad_names_are_errors():
    for suite in suites.SUITES:
        for reward in sc.REWARD_TAGS:
            assert sc.split_suite(sc.reward_suite(suite, reward)) == (suite, reward)
    assert sc.reward_suite("heldout", "eq8") == "heldout"
    assert sc.reward_suite("heldout", "assist_as_needed") == "heldout@aan"
    with pytest.raises(ValueError, match="'nope'"):
        sc.reward_suite("heldout", "nope")
    with pytest.raises(ValueError, match="'xyz'.*'heldout@xyz'"):
        sc.split_suite("heldout@xyz")
    with pytest.raises(ValueError, match="'nope'"):
        sc.suite_episodes(["heldout"], 1, ["eq8", "nope"])


def test_eq8_episodes_keep_their_cache_keys_and_aan_has_its_own():
    ep = suites.episodes("heldout", 1)[0]
    same = sc.under_reward(ep, "eq8")
    assert same == ep and sc.cache_key(same, TINY) == sc.cache_key(ep, TINY)
    aan = sc.under_reward(ep, "assist_as_needed")
    assert (aan.suite, aan.unit, aan.env()["reward"]) == ("heldout@aan", ep.unit, "assist_as_needed")
    assert sc.cache_key(aan, TINY) != sc.cache_key(ep, TINY)
    both = sc.suite_episodes(["heldout"], 2, sc.DEFAULT_REWARDS)
    plain = sc.suite_episodes(["heldout"], 2)
    assert both[:2] == plain and [e.suite for e in both[2:]] == ["heldout@aan"] * 2
    assert [sc.cache_key(e, TINY) for e in both[:2]] == [sc.cache_key(e, TINY) for e in plain]


def test_an_aan_episode_is_scored_under_its_reward():
    """The same person, seed and schedule: the AAN suite's reward is the AAN cost's, not eq. 8's."""
    ep = suites.episodes("heldout", 1)[0]
    eq8, aan = (sc.run_episode(sc.K_MAX_POLICY, sc.under_reward(ep, r)) for r in sc.DEFAULT_REWARDS)
    assert aan["suite"] == "heldout@aan" and '"reward": "assist_as_needed"' in aan["env"]
    assert aan["tracking_rms"] == eq8["tracking_rms"]  # the same physics
    assert aan["mean_reward"] != eq8["mean_reward"]


# ------------------------------------------------------------------ the optimum's cache
@pytest.fixture(scope="module")
def planned(tmp_path_factory) -> dict:
    """One held-out episode planned with a tiny budget into a fresh cache."""
    cache_dir = tmp_path_factory.mktemp("cache")
    ep = suites.episodes("heldout", 1)[0]
    rows, cost = sc.optimum_rows([ep], TINY, sc.OptimumCache(cache_dir), workers=1)
    return {"ep": ep, "row": rows[0], "cost": cost, "table": pd.read_parquet(cache_dir / "heldout.parquet")}


def _old_cache(table: pd.DataFrame, folder, drop: list[str]) -> sc.OptimumCache:
    """The cache as older code wrote it: ``drop``'s columns absent."""
    folder.mkdir()
    table.drop(columns=drop).to_parquet(folder / "heldout.parquet", index=False)
    return sc.OptimumCache(folder)


def test_the_cache_keeps_the_actions_but_the_runs_do_not(planned):
    assert planned["cost"]["planned"] == 1
    assert "actions" not in planned["row"]
    n_steps = RehabArmEnv(**planned["ep"].env()).n_steps
    assert len(planned["table"].actions.iloc[0]) == 2 * n_steps
    assert not sc.stale(planned["row"])


def test_a_stale_cached_row_with_actions_is_replayed_not_planned(planned, tmp_path, monkeypatch):
    def no_planning(*args, **kwargs):
        raise AssertionError("planned again although the actions were cached")

    cache = _old_cache(planned["table"], tmp_path / "old", list(CLINICAL))
    ep = planned["ep"]
    assert sc.stale(cache.get(sc.cache_key(ep, TINY)))
    monkeypatch.setattr(sc, "plan_episode", no_planning)
    rows, cost = sc.optimum_rows([ep], TINY, cache, workers=1)
    assert (cost["planned"], cost["reused"]) == (0, 1) and rows[0]["cached"]
    actions = np.asarray(planned["table"].actions.iloc[0], dtype=float).reshape(-1, 2)
    fresh = replay(actions, ep.profile, ep.seed, ep.env())
    assert all(rows[0][m] == fresh[m] for m in METRICS if math.isfinite(fresh[m]))
    assert rows[0]["planned_reward"] == planned["row"]["planned_reward"]  # the plan kept
    assert "actions" not in rows[0]
    again = sc.OptimumCache(tmp_path / "old")  # written back: not stale the next time
    assert not sc.stale(again.get(sc.cache_key(ep, TINY)))


def test_a_stale_cached_row_without_actions_is_planned_again(planned, tmp_path):
    cache = _old_cache(planned["table"], tmp_path / "old", [*CLINICAL, "actions"])
    rows, cost = sc.optimum_rows([planned["ep"]], TINY, cache, workers=1)
    assert (cost["planned"], cost["reused"]) == (1, 0) and not rows[0]["cached"]
    assert all(m in rows[0] for m in METRICS)
    assert rows[0]["mean_reward"] == planned["row"]["mean_reward"]  # the same plan (seeded sampler)
    stored = pd.read_parquet(tmp_path / "old" / "heldout.parquet")
    assert len(stored) == 1 and len(stored.actions.iloc[0]) > 0


def test_a_current_cached_row_is_neither_replayed_nor_planned(planned, tmp_path, monkeypatch):
    cache = _old_cache(planned["table"], tmp_path / "same", [])

    def nothing(*args, **kwargs):
        raise AssertionError("a current row was recomputed")

    monkeypatch.setattr(sc, "plan_episode", nothing)
    monkeypatch.setattr(sc, "refill_episode", nothing)
    rows, cost = sc.optimum_rows([planned["ep"]], TINY, cache, workers=1)
    assert cost["planned"] == 0 and rows[0]["mean_reward"] == planned["row"]["mean_reward"]


def test_collect_with_the_optimum_writes_no_actions(planned, tmp_path):
    runs, _ = sc.collect([sc.K_MIN_POLICY], [planned["ep"]], workers=1, settings=TINY,
                         cache=sc.OptimumCache(tmp_path / "c"))  # fmt: skip
    assert "actions" not in runs.columns and set(runs.policy) == {sc.K_MIN_POLICY, "adaptive", sc.OPTIMUM}
    assert (runs.regret[runs.policy != sc.OPTIMUM] >= -1e-12).all()


# ------------------------------------------------------------------ clinical measures
@pytest.fixture(scope="module")
def reach() -> dict:
    ep = suites.episodes("heldout", 1)[0]
    env = RehabArmEnv(**ep.env())
    pol = parse_policy(sc.K_MAX_POLICY, check_files=False).build(env)
    df = run_policy_episode(env, pol, ep.seed, {"human": ep.profile})
    return {"env": env, "df": df}


def test_task_path_length_is_the_whole_plans_length_on_every_row(reach):
    env, df = reach["env"], reach["df"]
    assert df.task_path_length.nunique() == 1
    x_d, _, _ = env.task.evaluate(np.arange(1, env.n_steps + 1) * env.action_dt)  # the rows' times
    total = clinical.path_length(x_d)
    assert df.task_path_length.iloc[0] == total == task_path_length(env)
    rows = clinical.path_length(df[["x_desired", "y_desired"]].to_numpy())  # the table's own plan
    assert rows == pytest.approx(total, abs=1e-12)
    # a handle exactly on the plan completes the task: 1, not short by the first step
    on_plan = df.assign(x=df.x_desired, y=df.y_desired)
    assert episode_metrics(on_plan, env.k_min, env.k_max)["task_completion"] == pytest.approx(1.0, abs=1e-12)


def test_clinical_measures_exist_and_a_short_episode_completes_less(reach):
    env, df = reach["env"], reach["df"]
    full = episode_metrics(df, env.k_min, env.k_max)
    assert set(CLINICAL) <= set(full) and set(CLINICAL) <= set(METRICS)
    assert all(math.isfinite(full[m]) for m in CLINICAL)
    assert full["sparc"] <= 0 and full["force_rms"] <= full["peak_force"] and 0 < full["task_completion"] <= 1
    half = df.iloc[: len(df) // 2]  # as an episode stopped half-way: the whole task still to do
    short = episode_metrics(half, env.k_min, env.k_max)
    travelled = (
        clinical.path_length(half[["x_desired", "y_desired"]].to_numpy()) / half.task_path_length.iloc[0]
    )
    assert short["task_completion"] < 1 and short["task_completion"] <= travelled + 1e-12
    assert short["task_completion"] < full["task_completion"]
    older = episode_metrics(df.drop(columns="task_path_length"), env.k_min, env.k_max)
    assert math.isnan(older["task_completion"])  # a table written before the column


# ------------------------------------------------------------------ what adapting can pay, in words
SAC = "model:agents/models/sac"


def _summary(regrets: dict[str, dict[str, float]]) -> pd.DataFrame:
    rows = [{"suite": s, "policy": n, "metric": "regret", "mean": v, "ci_low": v - 0.01, "ci_high": v + 0.01}
            for s, by in regrets.items() for n, v in by.items()]  # fmt: skip
    return pd.DataFrame(rows)


def _pair(suite: str, policy: str, baseline: str, m: float, lo: float, hi: float) -> dict:
    return {"suite": suite, "policy": policy, "baseline": baseline, "metric": "mean_reward", "n": 4,
            "mean_diff": m, "ci_low": lo, "ci_high": hi, "wins": 2, "losses": 2, "ties": 0}  # fmt: skip


REGRETS = {"heldout": {"constant:10": 0.05, "constant:400": 0.02, "identify_commit": 0.03, "adaptive": 0.04},
           "test": {"constant:10": 0.01, "constant:400": 0.02, "identify_commit": 0.03, "adaptive": 0.04},
           "heldout@aan": {"constant:10": 0.05, "constant:400": 0.02, "identify_commit": 0.01,
                           "adaptive": 0.04}}  # fmt: skip


def _pairs(sac_heldout: tuple[float, float, float]) -> pd.DataFrame:
    near = {s: min(by, key=lambda n: by[n]) for s, by in REGRETS.items()}
    rows = [_pair(s, sc.BEST_CONSTANT, sc.OPTIMUM, -pay, -pay - 0.001, -pay + 0.001)
            for s, pay in (("heldout", 0.02), ("test", 0.03), ("heldout@aan", 0.05))]  # fmt: skip
    rows += [_pair("heldout", SAC, near["heldout"], *sac_heldout),
             _pair("test", SAC, near["test"], -0.01, -0.02, -0.005),
             _pair("heldout@aan", SAC, near["heldout@aan"], 0.001, -0.002, 0.004)]  # fmt: skip
    return pd.DataFrame(rows)


def test_nearest_baseline_is_the_smallest_regret_and_follows_it():
    summary = _summary(REGRETS)
    assert report.nearest_baseline(summary, "heldout") == "constant:400"
    assert report.nearest_baseline(summary, "test") == "constant:10"
    assert report.nearest_baseline(summary, "heldout@aan") == "identify_commit"
    moved = _summary({"heldout": {**REGRETS["heldout"], "adaptive": 0.001}})
    assert report.nearest_baseline(moved, "heldout") == "adaptive"
    assert report.nearest_baseline(summary, "circle") is None  # no optimum there


def test_adaptation_reading_counts_ahead_and_behind_and_flips_with_the_sign():
    summary = _summary(REGRETS)
    ahead = report.adaptation_reading(summary, _pairs((0.02, 0.01, 0.03)))
    assert ahead is not None
    eq8, aan = ahead.split(" Under ")
    assert eq8.startswith("Under eq. 8") and aan.startswith("the assist-as-needed cost")
    assert "is +0.0200 to +0.0300 per step above the per-person best constant" in eq8
    assert "excludes 0 on 2 of 2 suites (heldout and test)" in eq8  # the pay's intervals: +-0.001
    assert "the non-privileged baseline nearest the optimum is constant K_max = 400 on 1 of 2 suites" in eq8
    assert "SAC is ahead of it on 1, behind on 1 and not distinguishable on 0 of 2" in eq8
    assert "is +0.0500 to +0.0500 per step" in aan and "identify-then-commit on 1 of 1 suites" in aan
    assert "SAC is ahead of it on 0, behind on 0 and not distinguishable on 1 of 1" in aan
    behind = report.adaptation_reading(summary, _pairs((-0.02, -0.03, -0.01)))
    assert (
        behind is not None
        and "SAC is ahead of it on 0, behind on 2 and not distinguishable on 0 of 2" in behind
    )
    table = report.adaptation_markdown(summary, _pairs((0.02, 0.01, 0.03)))
    assert "| heldout | eq8 | +0.020 [+0.019, +0.021] | constant K_max = 400 |" in table
    assert "| heldout@aan | assist_as_needed | +0.050 [+0.049, +0.051] | identify-then-commit |" in table
    assert "+0.020 [+0.010, +0.030] (ahead of it)" in table
    flipped = report.adaptation_markdown(summary, _pairs((-0.02, -0.03, -0.01)))
    assert "-0.020 [-0.030, -0.010] (behind it)" in flipped and "(ahead of it)" not in flipped
    assert (
        report.adaptation_reading(summary, _pairs((0.02, 0.01, 0.03)).query("policy != 'best_constant'"))
        is None
    )


def test_baseline_sentence_says_met_only_with_a_verdict():
    def sentence(lo: float, hi: float, stops: int = 0) -> str:
        row = {**_pair("test", SAC, "identify_commit", (lo + hi) / 2, lo, hi), "stops": stops, "episodes": 4,
               "baseline_stops": 0, "baseline_episodes": 4}  # fmt: skip
        out = sc.baseline_sentence(pd.DataFrame([row]), "test", SAC)
        assert out is not None
        return out

    assert sentence(0.01, 0.02).endswith("the goal (no worse) is met")
    assert sentence(-0.01, 0.02).endswith("the goal (no worse) is met")  # not behind
    assert sentence(-0.02, -0.01).endswith("the goal (no worse) is not met")
    assert sentence(-0.02, -0.01, stops=1).endswith("no verdict on the goal")
    assert sentence(math.nan, math.nan).endswith("no verdict on the goal")
    assert sc.baseline_sentence(pd.DataFrame([_pair("test", SAC, "adaptive", 0, 0, 0)]), "test", SAC) is None


def test_the_cards_t_interval_over_few_people_keeps_its_level():
    # the score card's small suites have 2-4 people: the interval it uses must cover ~95 % there
    from experiments.stats import t_ci

    rng = np.random.default_rng(0)
    for n in (2, 3, 4):
        hits = 0
        for _ in range(2000):
            _, lo, hi = t_ci(rng.normal(1.0, 2.0, size=n))
            hits += lo <= 1.0 <= hi
        assert abs(hits / 2000 - 0.95) < 0.015, (n, hits / 2000)


def test_the_v1_goal_words_follow_the_numbers():
    suites = ("heldout", "circle")
    rows, pairs = [], []
    for s in suites:
        for name, ratio, k in (("model:agents/models/sac_v1", 0.05, 50.0), ("best_constant", 0.0, 10.0)):
            rows += [{"suite": s, "policy": name, "metric": "regret_ratio", "n": 8, "mean": ratio,
                      "ci_low": ratio, "ci_high": ratio, "safety_stops": 0},
                     {"suite": s, "policy": name, "metric": "mean_robot_stiffness", "n": 8, "mean": k,
                      "ci_low": k, "ci_high": k, "safety_stops": 0}]  # fmt: skip
        pairs.append({"suite": s, "policy": "model:agents/models/sac_v1", "baseline": "identify_commit",
                      "metric": "mean_reward", "n": 8, "mean_diff": 0.1, "ci_low": 0.05, "ci_high": 0.15,
                      "wins": 6, "losses": 2, "stops": 0, "baseline_stops": 0})  # fmt: skip
    summary, paired = pd.DataFrame(rows), pd.DataFrame(pairs)
    met = report.v1_goal_reading(summary, paired)
    assert met is not None and "are met on every suite" in met and "on 2 of 2 suites" in met
    summary.loc[(summary.suite == "circle") & (summary.metric == "regret_ratio"), "mean"] = 0.5
    missed = report.v1_goal_reading(summary, paired)
    assert missed is not None and "are not met" in missed
    assert "missed on circle (mean K_r 50 N/m, the best constant's 10)" in missed
    paired.loc[0, ["mean_diff", "ci_low", "ci_high"]] = [-0.1, -0.15, -0.05]
    behind = report.v1_goal_reading(summary, paired)
    assert behind is not None and "behind identify-then-commit (paired per person) on 1 (heldout)" in behind
