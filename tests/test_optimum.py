"""The optimum planner: its reward is a plain env's, it is never worse than what it starts
from, it is seeded, and regret is optimum minus policy on the same episodes."""

import numpy as np
import pandas as pd
import pytest

from experiments.evaluation import compare, heldout, optimum
from experiments.evaluation.episodes import run_policy_episode
from experiments.paper import table3
from rehab_env.env import RehabArmEnv
from rehab_env.human import profile_from_participation

# the module-scoped person and plan are computed once, in one worker
pytestmark = pytest.mark.xdist_group("optimum")

SMALL = {"population": 6, "iterations": 2}


@pytest.fixture(scope="module")
def person():
    """A held-out person for whom the search beats every baseline (compare's seed: the index)."""
    people = heldout.load()
    return people[3]["profile"], 3


@pytest.fixture(scope="module")
def planned(person):
    profile, seed = person
    return optimum.plan(profile, seed, **SMALL)


def test_the_planned_reward_is_a_replay_of_its_actions_in_a_plain_env(person, planned):
    profile, seed = person
    actions, reward, info = planned
    assert info["source"] == "cem"  # the search's own schedule, not a baseline's
    assert actions.shape == (100, 2) and np.all(np.abs(actions) <= 1)
    assert optimum.replay(actions, profile, seed)["mean_reward"] == pytest.approx(reward, rel=0, abs=1e-12)


def test_the_batch_scores_any_schedule_as_a_plain_env_does(person):
    profile, seed = person
    evaluate = optimum.Evaluator(profile, seed, 2)
    seqs = np.random.default_rng(0).uniform(-1, 1, (3, evaluate.n_steps, 2))  # 3 > 2 arms: a padded chunk
    scores = evaluate(seqs).mean(axis=1)
    evaluate.close()
    for s, score in zip(seqs, scores, strict=True):
        assert optimum.replay(s, profile, seed)["mean_reward"] == pytest.approx(score, rel=0, abs=1e-12)


def test_the_batch_scores_each_step_as_a_plain_env_does_on_every_physics(person):
    """The planner's same answer on any arms: every step's reward is the plain env's, bit for
    bit, whether the arms run compiled (1 or 2 of numba's threads) or in a loop,
    and in a chunk shorter than the arms (only its arms are stepped)."""
    profile, seed = person
    seqs = np.random.default_rng(2).uniform(-1, 1, (3, 100, 2))
    plain = [run_policy_episode(RehabArmEnv(), optimum.Schedule(s), seed, {"human": profile}) for s in seqs]
    for physics, threads, n in (("compiled", 1, 2), ("compiled", 2, 4), ("loop", 1, 2)):
        evaluate = optimum.Evaluator(profile, seed, n, physics=physics, threads=threads)
        try:
            rewards = evaluate(seqs)
        finally:
            evaluate.close()
        for row, df in zip(rewards, plain, strict=True):
            np.testing.assert_array_equal(row, df.reward.to_numpy(), err_msg=f"{physics}, {threads} threads")


def test_a_stopped_arm_is_not_stepped_again_and_scores_as_in_the_loop():
    """An arm the safety monitor stops ends there (no reset, no more physics); the others run
    on, and every score is the loop physics' arms' (the Python reference of the batch). The next
    call starts every arm from the first call's reset, put back: the same scores, whichever
    arm a schedule runs on."""
    env_kwargs = {"safety": {"max_force": 5.0}}  # N: K_r = 400 N/m stops the passive limb, 10 N/m does not
    passive = profile_from_participation(0.0).to_dict()
    seqs = np.stack([np.ones((100, 2)), -np.ones((100, 2)), np.full((100, 2), 0.9)])
    scores = {}
    for physics in ("compiled", "loop"):
        evaluate = optimum.Evaluator(passive, 0, 3, env_kwargs, physics=physics)
        try:
            scores[physics] = evaluate(seqs)
            stopped, steps = evaluate.stopped, evaluate.vec.batch.elapsed_steps.copy()
            again = evaluate(seqs[::-1])
        finally:
            evaluate.close()
        assert stopped[0] and not stopped[1]
        assert steps[1] == 100 and steps[0] < 100  # the stopped arm ran to its stopping step only
        np.testing.assert_array_equal(again, scores[physics][::-1])
    np.testing.assert_array_equal(scores["compiled"], scores["loop"])


def test_the_constant_grid_on_the_arms_is_its_closed_loop_episode():
    """Open loop on the search's arms, each constant scores (mean reward, stop) what it scores
    closed loop in a plain env, bit for bit: one of them stopped by the monitor, one not."""
    env_kwargs = {"safety": {"max_force": 5.0}}
    passive = profile_from_participation(0.0).to_dict()
    evaluate = optimum.Evaluator(passive, 0, 4, env_kwargs)  # 5 constants: a chunk of 4, one of 1
    try:
        grid = optimum.constant_episodes(evaluate)
    finally:
        evaluate.close()
    assert list(grid) == [f"constant:{k:g}" for k in optimum.CONSTANT_GRID]
    for name, (actions, metrics) in grid.items():
        closed_actions, closed = optimum.policy_episode(name, passive, 0, env_kwargs)
        np.testing.assert_array_equal(actions, closed_actions, err_msg=name)
        assert metrics == {"mean_reward": closed["mean_reward"], "safety_stops": closed["safety_stops"]}, name
    assert grid["constant:400"][1]["safety_stops"] == 1.0 and grid["constant:10"][1]["safety_stops"] == 0.0


def test_the_plan_is_the_same_on_every_physics(person, planned):
    profile, seed = person
    actions, reward, info = optimum.plan(profile, seed, physics="loop", **SMALL)
    np.testing.assert_array_equal(actions, planned[0])
    assert reward == planned[1] and info["history"] == planned[2]["history"]


def test_the_optimum_is_never_worse_than_its_baselines(person, planned):
    _, reward, info = planned
    assert set(info["rewards"]) == {f"constant:{k:g}" for k in optimum.CONSTANT_GRID} | {"adaptive", "oracle"}
    assert reward >= max(info["rewards"].values())
    assert info["history"] == sorted(info["history"])  # the best so far never falls
    assert info["episodes"] == 7 + SMALL["population"] * SMALL["iterations"]


@pytest.mark.parametrize("which", ["heldout", "table3"])
def test_the_law_and_oracle_sequences_score_in_the_batch_what_they_scored_closed_loop(person, which):
    """The first population's recorded sequences are the policies' own episodes (at 10 Hz and
    at Table 3's 100 Hz)."""
    profile, seed, env = (*person, {}) if which == "heldout" else (table3.person(0), 0, table3.ENV_KWARGS)
    evaluate = optimum.Evaluator(profile, seed, 2, env)
    for name in (optimum.LAW, optimum.ORACLE):
        actions, metrics = optimum.policy_episode(name, profile, seed, env)
        score = evaluate(actions[None]).mean()
        assert score == pytest.approx(metrics["mean_reward"], rel=0, abs=1e-12), name
    evaluate.close()


def test_without_iterations_the_optimum_is_the_best_baseline(person):
    profile, seed = person
    actions, reward, info = optimum.plan(profile, seed, iterations=0)
    assert reward == max(info["rewards"].values())
    np.testing.assert_array_equal(actions, info["baseline_actions"][info["source"]])


def test_the_planner_is_seeded(person, planned):
    profile, seed = person
    again = optimum.plan(profile, seed, **SMALL)
    np.testing.assert_array_equal(again[0], planned[0])
    assert again[1] == planned[1]
    other = optimum.plan(profile, seed, rng_seed=1, **SMALL)
    assert not np.array_equal(other[0], planned[0])


def test_the_best_constant_is_a_direct_run_of_constant_stiffness(person, planned):
    profile, seed = person
    _, _, info = planned
    who = {"id": "p", "group": "g", "profile": profile}
    direct = compare.episode(f"constant K={info['best_constant']:g}", False, who, seed)
    assert info["best_constant_reward"] == direct["mean_reward"]
    assert info["best_constant_reward"] == max(
        info["rewards"][f"constant:{k:g}"] for k in optimum.CONSTANT_GRID
    )


def test_the_basis_interpolates_and_projects_back():
    for shape in ("linear", "constant"):
        b = optimum.basis(100, 11, shape)
        assert b.shape == (100, 11)
        np.testing.assert_allclose(b.sum(axis=1), 1.0)  # a convex combination: stays in [-1, 1]
        v = np.random.default_rng(1).uniform(-1, 1, (11, 2))
        np.testing.assert_allclose(optimum.project(b @ v, b), v, atol=1e-12)
    np.testing.assert_array_equal(optimum.basis(100, None, "constant"), np.eye(100))
    with pytest.raises(ValueError, match="knots"):
        optimum.basis(100, 101)


def test_settings_name_the_bad_value():
    with pytest.raises(ValueError, match="population"):
        optimum.PlannerSettings(population=1)
    with pytest.raises(ValueError, match="credit"):
        optimum.PlannerSettings(credit="cost")


def _tables(tmp_path, law_shift=0.0):
    opt = pd.DataFrame(
        {
            "set": "heldout",
            "person": ["a", "b"],
            "mean_reward": [1.0, 2.0],
            "best_constant": [10.0, 10.0],
            "best_constant_reward": [0.9, 1.5],
            "law_reward": [0.0, 1.0],
            "oracle_reward": [0.5, 1.5],
        }
    )
    policies = {
        "adaptive (paper)": [0.0 + law_shift, 1.0],
        "oracle (privileged)": [0.5, 1.5],
        "SAC": [0.95, 1.95],
        "PPO": [0.5, 1.0],
        "constant K=10": [0.9, 1.5],
    }
    rows = [
        {"policy": name, "person": p, "group": "in_distribution", "passivity_filter": False, "mean_reward": r}
        for name, rewards in policies.items()
        for p, r in zip("ab", rewards, strict=True)
    ]
    pd.DataFrame(rows).to_csv(tmp_path / "compare_runs.csv", index=False)
    opt.to_csv(tmp_path / "optimum_runs.csv", index=False)


def test_regret_is_optimum_minus_policy_and_the_goal_is_a_tenth_of_the_laws(tmp_path):
    _tables(tmp_path)
    summary = optimum.regret(tmp_path).set_index("policy")
    runs = pd.read_csv(tmp_path / "regret_runs.csv")
    sac = runs[runs.policy == "SAC"].regret.to_numpy()
    np.testing.assert_allclose(sac, [0.05, 0.05])
    assert summary.loc["adaptive (paper)", "mean_regret"] == pytest.approx(1.0)
    assert summary.loc["SAC", "ratio_to_law"] == pytest.approx(0.05)
    assert summary.loc["SAC", "goal_met"] and not summary.loc["PPO", "goal_met"]
    assert summary.loc["best constant (per person)", "mean_regret"] == pytest.approx(0.3)
    assert summary.consistent.all()


def test_regret_refuses_to_call_other_episodes_consistent(tmp_path):
    _tables(tmp_path, law_shift=1e-3)  # the policy table's law is not the planner's run of it
    assert not optimum.regret(tmp_path).consistent.any()


# --- restarts and the local refinement (issue 24: a converged optimum) ---------------------------


@pytest.fixture(scope="module")
def refined_plan(person):
    profile, seed = person
    return optimum.plan(profile, seed, **SMALL, restarts=2, refine_rounds=2, knots=4)


def test_restarts_and_the_refinement_never_lose_and_still_replay_exactly(person, planned, refined_plan):
    profile, seed = person
    actions, reward, info = refined_plan
    plain_4 = optimum.plan(profile, seed, **SMALL, knots=4)
    one_restart = optimum.plan(profile, seed, **SMALL, restarts=2, knots=4)
    assert one_restart[1] >= plain_4[1] and reward >= one_restart[1]  # each stage is monotone
    # restart 0 is the plain CEM's: its history is the plain plan's, then restart 1's follows
    assert one_restart[2]["history"][: SMALL["iterations"]] == plain_4[2]["history"]
    assert len(one_restart[2]["history"]) == 2 * SMALL["iterations"]
    assert 1 <= info["refine_rounds"] <= 2 and len(info["history"]) == 2 * SMALL["iterations"] + 1
    assert info["source"].startswith(("cem", "constant", "adaptive", "oracle"))
    assert (reward > one_restart[1]) == info["source"].endswith("+refined")
    assert optimum.replay(actions, profile, seed)["mean_reward"] == pytest.approx(reward, rel=0, abs=1e-12)
    assert info["episodes"] > one_restart[2]["episodes"]


class Quadratic:
    """A stand-in Evaluator with a known answer: each step's reward is -(a_x - 0.3)^2 - a_y^2."""

    n_steps = 12

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, seqs: np.ndarray) -> np.ndarray:
        self.calls += len(seqs)
        return -((seqs[..., 0] - 0.3) ** 2) - seqs[..., 1] ** 2


def test_the_refinement_climbs_to_the_known_optimum_then_stops_at_its_step_floor():
    """From 0 with step 0.1 the combined change of every knot reaches the constant 0.3 in three
    rounds (the hats sum to 1); then every round fails and halves the step, 0.1 -> 0.05 ->
    0.025 -> 0.0125 -> 0.00625 < 0.0125: four more rounds, seven in all, far below the cap."""
    evaluate = Quadratic()
    start = np.zeros((Quadratic.n_steps, 2))
    first = float(evaluate(start[None]).mean())
    actions, reward, rounds = optimum.refine_schedule(evaluate, start, first, 4, rounds=50)
    np.testing.assert_allclose(actions[:, 0], 0.3, atol=1e-12)
    np.testing.assert_array_equal(actions[:, 1], 0.0)
    assert reward == pytest.approx(0.0, abs=1e-24) and rounds == 7
    again = optimum.refine_schedule(Quadratic(), start, first, 4, rounds=50)
    assert np.array_equal(again[0], actions) and again[1:] == (reward, rounds)
    capped = optimum.refine_schedule(Quadratic(), start, first, 4, rounds=2)
    assert capped[2] == 2 and capped[1] == pytest.approx(-(0.1**2), rel=1e-12)  # two rounds: 0.2
    same, r0, n0 = optimum.refine_schedule(Quadratic(), start, first, 4, rounds=0)
    assert np.array_equal(same, start) and r0 == first and n0 == 0


def test_restarts_keep_the_best_of_independent_cem_runs(person):
    """Restart r is the plain CEM with rng_seed + r from the same start: two restarts give the
    better of the two single runs, exactly (without refinement)."""
    profile, seed = person
    both = optimum.plan(profile, seed, **SMALL, restarts=2, knots=4)
    runs = [optimum.plan(profile, seed, **SMALL, knots=4, rng_seed=r) for r in (0, 1)]
    assert both[1] == max(r[1] for r in runs)
    winner = runs[int(np.argmax([r[1] for r in runs]))]
    assert np.array_equal(both[0], winner[0])


def test_doubled_settings_double_the_search_and_bad_refinement_settings_are_named():
    cfg = optimum.PlannerSettings(restarts=2, refine_rounds=20)
    d = cfg.doubled()
    assert (d.iterations, d.restarts, d.refine_rounds) == (16, 4, 40)
    assert (d.population, d.knots, d.refine_step, d.rng_seed) == (cfg.population, cfg.knots, 0.1, 0)
    assert d.refine_min_step == cfg.refine_min_step / 2  # one more halving of the ascent's step
    with pytest.raises(ValueError, match="restarts >= 1"):
        optimum.PlannerSettings(restarts=0)
    with pytest.raises(ValueError, match="refine_min_step <= refine_step"):
        optimum.PlannerSettings(refine_min_step=0.5)
