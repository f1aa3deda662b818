"""RL-grade statistics (rliable's estimators, our bootstraps over whole runs and rliable's
stratified one) against closed forms on synthetic sweeps with known answers, the vectorised
bootstrap statistics against rliable's, and the intervals' coverage with a seed effect."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from experiments.sweeps import rl_stats

metrics, _ = rl_stats._rliable()

REPS = 50  # bootstrap resamples: enough for the laws below, quick on two cores


def final_table(scores: dict[str, np.ndarray], law: float = 0.1, wall_s: float = 60.0) -> pd.DataFrame:
    """A sweep's final table: per config a runs x people matrix of advantages over the law."""
    rows = []
    for c, (label, m) in enumerate(scores.items()):
        for seed, run in enumerate(np.atleast_2d(m)):
            for p, s in enumerate(run):
                rows.append(
                    {
                        "run_id": f"{label}/{seed}",
                        "config_label": label,
                        "algo": label.split(",")[0],
                        "seed": seed,
                        "passivity_filter": "on" in label,
                        "person": f"p{p:02d}",
                        "group": "g",
                        "mean_reward": law + s,
                        "law_mean_reward": law,
                        "wall_s": wall_s * (1 + c),
                    }
                )
    return pd.DataFrame(rows)


def curves_table(curves: dict[str, np.ndarray], steps=(1000, 2000, 3000), episodes: int = 2) -> pd.DataFrame:
    """Per config a runs x timesteps matrix of mean evaluation rewards, spread over episodes
    (offsets that sum to 0, so each run's episode mean is the matrix entry)."""
    rows = []
    for label, m in curves.items():
        for seed, run in enumerate(m):
            for t, v in zip(steps, run, strict=True):
                for e, off in enumerate(np.linspace(-0.5, 0.5, episodes)):
                    rows.append(
                        {
                            "run_id": f"{label}/{seed}",
                            "config_label": label,
                            "algo": "sac",
                            "seed": seed,
                            "passivity_filter": False,
                            "timesteps": t,
                            "episode": e,
                            "eval_reward": v + off,
                        }
                    )
    return pd.DataFrame(rows)


def test_score_matrix_is_runs_by_people_advantage_over_the_law():
    m = np.array([[0.1, -0.2, 0.3], [0.0, 0.4, -0.1]])
    df = final_table({"a": m}, law=0.25)
    np.testing.assert_allclose(rl_stats.score_matrices(df)["a"], m, atol=1e-12)
    np.testing.assert_allclose(rl_stats.score_matrices(df, "raw")["a"], m + 0.25, atol=1e-12)
    shuffled = df.sample(frac=1.0, random_state=1)  # row order does not matter
    np.testing.assert_allclose(rl_stats.score_matrices(shuffled)["a"], m, atol=1e-12)


def test_iqm_mean_median_are_the_closed_forms():
    x = np.random.default_rng(0).normal(size=(5, 8))
    agg = rl_stats.aggregates(final_table({"a": x}), reps=REPS).iloc[0]
    assert agg.iqm == pytest.approx(stats.trim_mean(x.ravel(), 0.25))
    assert agg["mean"] == pytest.approx(x.mean())
    assert agg["median"] == pytest.approx(np.median(x.mean(axis=0)))  # median of per-person means
    assert (agg.n_seeds, agg.n_people, agg.wall_s_mean, agg.wall_s_total) == (5, 8, 60.0, 300.0)


def test_optimality_gap_is_the_mean_shortfall_below_gamma():
    m = np.array([[-0.2, 0.1], [0.3, -0.4]])
    agg = rl_stats.aggregates(final_table({"a": m}), reps=REPS).iloc[0]
    assert agg.optimality_gap == pytest.approx((0.2 + 0.0 + 0.0 + 0.4) / 4)  # short of the law
    agg = rl_stats.aggregates(final_table({"a": m}), reps=REPS, gamma=0.2).iloc[0]
    assert agg.optimality_gap == pytest.approx((0.4 + 0.1 + 0.0 + 0.6) / 4)
    ahead = rl_stats.aggregates(final_table({"a": np.abs(m) + 0.01}), reps=REPS).iloc[0]
    assert (ahead.optimality_gap, ahead.optimality_gap_ci_high) == (0.0, 0.0)


def test_intervals_contain_the_estimate_and_shrink_with_more_seeds():
    few = np.random.default_rng(1).normal(size=(4, 3))
    many = np.tile(few, (16, 1))  # the same scores, 16 times the seeds
    agg = rl_stats.aggregates(final_table({"few": few, "many": many}), reps=REPS).set_index("config")
    for name in rl_stats.METRICS:
        assert (agg[f"{name}_ci_low"] <= agg[name]).all() and (agg[name] <= agg[f"{name}_ci_high"]).all()
        width = agg[f"{name}_ci_high"] - agg[f"{name}_ci_low"]
        assert agg.loc["many", name] == pytest.approx(agg.loc["few", name])
        assert 0 < width["many"] < 0.6 * width["few"], name  # about 1 / sqrt(16)


def test_probability_of_improvement_dominant_one_identical_half():
    rng = np.random.default_rng(2)
    low = rng.normal(size=(4, 3))
    high = low.max() + 1.0 + rng.random((3, 3))  # every run above every run of "low", 3 vs 4 runs
    df = final_table({"low": low, "high": high, "twin": low})
    poi = rl_stats.probability_of_improvement(
        df, pairs=[("high", "low"), ("low", "high"), ("low", "twin")], reps=30
    )
    poi = poi.set_index(["x", "y"])
    assert tuple(poi.loc[("high", "low"), ["probability", "ci_low", "ci_high"]]) == (1.0, 1.0, 1.0)
    assert tuple(poi.loc[("low", "high"), ["probability", "ci_low", "ci_high"]]) == (0.0, 0.0, 0.0)
    assert poi.loc[("low", "twin"), "probability"] == 0.5
    assert poi.loc[("high", "low"), "ci_excludes_half"] and poi.loc[("high", "low"), "n_runs_y"] == 4


def test_probability_of_improvement_default_pairs_put_the_higher_iqm_first():
    base = np.zeros((3, 2))
    df = final_table({"worst": base, "best": base + 2.0, "middle": base + 1.0})
    poi = rl_stats.probability_of_improvement(df, reps=10)
    assert list(zip(poi.x, poi.y, strict=True)) == [
        ("best", "middle"),
        ("best", "worst"),
        ("middle", "worst"),
    ]
    with pytest.raises(ValueError, match="no configuration 'nope'"):
        rl_stats.probability_of_improvement(df, pairs=[("best", "nope")], reps=10)


def test_performance_profile_is_the_empirical_fraction_and_non_increasing():
    m = np.random.default_rng(3).normal(size=(5, 4))
    taus = np.linspace(-3, 3, 25)
    prof = rl_stats.performance_profile(final_table({"a": m}), taus=taus, reps=REPS)
    np.testing.assert_allclose(prof.fraction, [(m > t).mean() for t in taus])
    assert (np.diff(prof.fraction) <= 0).all() and (np.diff(prof.ci_high) <= 0).all()
    assert (np.diff(prof.ci_low) <= 0).all()
    assert ((prof.ci_low <= prof.fraction) & (prof.fraction <= prof.ci_high)).all()
    default = rl_stats.performance_profile(final_table({"a": m}), reps=10)
    assert default.fraction.iloc[-1] == 0.0 and default.tau.iloc[0] == m.min()


def test_learning_curve_is_the_iqm_over_runs_of_each_runs_mean_reward():
    m = np.random.default_rng(4).normal(size=(5, 3)) + np.array([0.0, 1.0, 2.0])
    df = curves_table({"a": m})
    ragged = df[~((df.run_id == "a/0") & (df.timesteps == 3000))]  # one run stopped early
    curve = rl_stats.learning_curves(df, reps=REPS)
    np.testing.assert_allclose(curve.iqm, [stats.trim_mean(m[:, t], 0.25) for t in range(3)])
    assert ((curve.ci_low <= curve.iqm) & (curve.iqm <= curve.ci_high)).all()
    assert list(rl_stats.learning_curves(ragged, reps=10).timesteps) == [1000, 2000]


def test_same_inputs_and_seed_give_identical_tables_and_leave_numpy_alone():
    rng = np.random.default_rng(5)
    df = final_table({"a": rng.normal(size=(4, 3)), "b": rng.normal(size=(4, 3))})
    np.random.seed(123)  # noqa: NPY002 -- the caller's global state, which must survive
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    one, two = (rl_stats.aggregates(df, reps=REPS, seed=7) for _ in range(2))
    pd.testing.assert_frame_equal(one, two)
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    other = rl_stats.aggregates(df, reps=REPS, seed=8)
    assert not np.allclose(one.iqm_ci_low, other.iqm_ci_low)
    p1, p2 = (rl_stats.probability_of_improvement(df, reps=20, seed=7) for _ in range(2))
    pd.testing.assert_frame_equal(p1, p2)
    f1, f2 = (rl_stats.performance_profile(df, reps=20, seed=7) for _ in range(2))
    pd.testing.assert_frame_equal(f1, f2)
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002


def test_errors_name_the_bad_value():
    df = final_table({"a": np.zeros((2, 3))})
    with pytest.raises(ValueError, match="normalized='nope'"):
        rl_stats.score_matrices(df, "nope")  # type: ignore[arg-type]
    holed = df[~((df.run_id == "a/1") & (df.person == "p02"))]
    with pytest.raises(ValueError, match=r"run 'a/1' \(seed 1\) has no score for people \['p02'\]"):
        rl_stats.score_matrices(holed)
    with pytest.raises(ValueError, match="lacks columns \\['law_mean_reward'\\]"):
        rl_stats.score_matrices(df.drop(columns="law_mean_reward"))


def _sweep(best: str, other: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    rng = np.random.default_rng(6)
    low = rng.normal(0.0, 0.01, size=(3, 3))
    final = final_table({other: low, best: low + 0.1})
    curves = curves_table({best: np.ones((3, 3)), other: np.zeros((3, 3))})
    return final, curves


def test_summarize_training_writes_its_files_and_the_verdict_follows_the_data(tmp_path):
    final, curves = _sweep("sac, filter on", "ppo, filter off")
    res = rl_stats.summarize_training(tmp_path / "one", final, curves, reps=20)
    names = ["aggregates", "probability_of_improvement", "performance_profile", "learning_curves"]
    for name in names:
        assert (tmp_path / "one" / f"{name}.csv").exists() and (
            tmp_path / "one" / f"{name}.meta.json"
        ).exists()
        assert (tmp_path / "one" / f"{name}.png").stat().st_size > 0
    meta = json.loads((tmp_path / "one" / "aggregates.meta.json").read_text())
    assert meta["config"]["reps"] == 20 and meta["config"]["normalized"] == "law"
    prof = pd.read_csv(res["paths"]["performance_profile"])
    assert list(prof.columns) == ["tau", "config", "fraction", "ci_low", "ci_high", "ci_method"]
    curve = pd.read_csv(res["paths"]["learning_curves"])
    assert list(curve.columns)[:5] == ["config", "timesteps", "iqm", "ci_low", "ci_high"]
    assert (
        "P(sac, filter on > ppo, filter off) = 1 [1, 1]: sac, filter on is better than ppo, filter off"
        in res["text"]
    )
    assert "ahead of the paper's law" in res["text"] and "60 s per run (3 runs" in res["text"]
    assert (tmp_path / "one" / "summary.txt").read_text().strip() == res["text"]
    swapped, _ = _sweep("ppo, filter off", "sac, filter on")
    agg = rl_stats.aggregates(swapped, reps=20)
    text = rl_stats.summary_text(agg, rl_stats.probability_of_improvement(swapped, reps=20))
    assert "ppo, filter off is better than sac, filter on" in text


def test_summary_says_better_only_when_the_interval_excludes_half():
    rng = np.random.default_rng(7)
    df = final_table({"a": rng.normal(size=(4, 3)), "b": rng.normal(size=(4, 3))})
    agg = rl_stats.aggregates(df, reps=REPS)
    poi = rl_stats.probability_of_improvement(df, reps=20)
    assert poi.ci_low.iloc[0] < 0.5 < poi.ci_high.iloc[0]
    text = rl_stats.summary_text(agg, poi)
    assert "better" not in text and "do not separate them" in text
    flipped = poi.assign(
        x=poi.y, y=poi.x, probability=1 - poi.probability, ci_low=1 - poi.ci_high, ci_high=1 - poi.ci_low
    )
    assert rl_stats.summary_text(agg, flipped) == text  # the (y, x) row read as its complement


# --- the bootstraps and their vectorised statistics ------------------------------------------


def test_stratified_resample_keeps_each_task_within_its_column():
    rng = np.random.default_rng(8)
    runs, tasks = 4, 6
    m = 10.0 * np.arange(tasks) + rng.random((runs, tasks))  # task j's scores in [10 j, 10 j + 1)
    res = rl_stats.stratified_resample(m, 2000, np.random.default_rng(0))
    assert res.shape == (2000, runs, tasks)
    for j in range(tasks):  # every resampled score of task j is one of task j's runs
        assert np.isin(res[:, :, j], m[:, j]).all(), j
    # the runs are drawn uniformly with replacement, independently per task
    share = (res[:, :, 0][..., None] == m[:, 0]).mean(axis=(0, 1))
    np.testing.assert_allclose(share, 1 / runs, atol=0.02)
    assert not (res == m).all(axis=(1, 2)).all()
    run_of = [np.argmax(res[:, :, j][..., None] == m[:, j], axis=-1) for j in range(tasks)]
    assert not (run_of[0] == run_of[1]).all()  # each task draws its own runs, not whole runs
    # so a per-task statistic's interval stays inside that task's range (pooling would not)
    ci = rl_stats.bootstrap_interval(lambda s: s.max(axis=1), [m], reps=500, seed=1, method="stratified")
    assert ci.shape == (2, tasks)
    assert (m.min(axis=0) <= ci[0]).all() and (ci[1] <= m.max(axis=0)).all()


def test_stratified_bootstrap_is_the_percentile_interval_of_seeded_resamples():
    m = np.random.default_rng(9).normal(size=(4, 3))
    reps, seed = 200, 11  # one batch: the resamples are those of stratified_resample(m, reps, rng)
    res = rl_stats.stratified_resample(m, reps, np.random.default_rng(seed))
    iqm = [metrics.aggregate_iqm(r) for r in res]
    ci = rl_stats.bootstrap_interval(
        lambda s: rl_stats.batch_aggregates(s, 0.0)[:, 0], [m], reps=reps, seed=seed, method="stratified"
    )
    np.testing.assert_allclose(ci, np.percentile(iqm, [2.5, 97.5]), rtol=1e-12)
    mean = lambda s: s.mean(axis=(1, 2))  # noqa: E731
    again = rl_stats.bootstrap_interval(mean, [m], reps=2000, seed=seed, method="stratified")
    np.testing.assert_array_equal(
        again, rl_stats.bootstrap_interval(mean, [m], reps=2000, seed=seed, method="stratified")
    )
    with pytest.raises(ValueError, match="reps=0"):
        rl_stats.bootstrap_interval(mean, [m], reps=0, seed=seed)
    with pytest.raises(ValueError, match="method='cells'.*'runs'"):
        rl_stats.bootstrap_interval(mean, [m], reps=10, seed=seed, method="cells")


def test_vectorised_probability_of_improvement_equals_rliables():
    rng = np.random.default_rng(10)
    for nx, ny, tasks in [(5, 5, 20), (3, 7, 4), (1, 2, 1), (6, 4, 9)]:
        x = rng.integers(0, 4, size=(40, nx, tasks)).astype(float)  # few values: many ties
        y = rng.integers(0, 4, size=(40, ny, tasks)).astype(float)
        if nx == ny:
            y[:10, :, :2] = x[:10, :, :2]  # identical tasks, rliable's array_equal branch
            y[10:20] = x[10:20]
        got = rl_stats.batch_probability_of_improvement(x, y)
        want = [metrics.probability_of_improvement(a, b) for a, b in zip(x, y, strict=True)]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # and on stratified resamples of continuous scores (ties from repeated runs)
    a, b = rng.normal(size=(5, 20)), rng.normal(0.3, 1.0, size=(4, 20))
    ra = rl_stats.stratified_resample(a, 50, rng)
    rb = rl_stats.stratified_resample(b, 50, rng)
    want = [metrics.probability_of_improvement(p, q) for p, q in zip(ra, rb, strict=True)]
    np.testing.assert_allclose(rl_stats.batch_probability_of_improvement(ra, rb), want, atol=1e-12)


def test_vectorised_aggregates_equal_rliables():
    rng = np.random.default_rng(12)
    for shape in [(5, 20), (3, 7), (1, 1), (2, 3), (10, 9)]:
        for s in (rng.normal(size=(30, *shape)), rng.integers(-2, 3, size=(30, *shape)).astype(float)):
            for gamma in (0.0, 0.5, 1.0):
                want = np.array([rl_stats._aggregate_func(gamma)(r) for r in s])
                np.testing.assert_allclose(rl_stats.batch_aggregates(s, gamma), want, rtol=1e-12, atol=1e-12)


def test_vectorised_learning_curve_iqm_equals_rliables():
    rng = np.random.default_rng(13)
    for runs, steps in [(5, 10), (3, 4), (1, 2), (8, 1)]:
        s = np.round(rng.normal(size=(25, runs, steps)), 1)
        want = [[metrics.aggregate_iqm(r[:, t]) for t in range(steps)] for r in s]
        np.testing.assert_allclose(rl_stats.batch_iqm_per_column(s), want, rtol=1e-12, atol=1e-12)


def test_vectorised_profile_is_the_fraction_above_tau_of_each_resample():
    rng = np.random.default_rng(14)
    s = rng.integers(-3, 4, size=(20, 4, 5)).astype(float)  # taus on the scores themselves
    tau = np.arange(-4.0, 5.0, 0.5)
    want = [[(r > t).mean() for t in tau] for r in s]
    got = rl_stats.batch_profile(s, tau)
    np.testing.assert_array_equal(got, want)
    assert (np.diff(got, axis=1) <= 0).all()


def test_every_configuration_is_scored_against_the_published_law():
    """A filter-on run is paired with the law with the filter (law_mean_reward), but scored
    against the law as published (filter off) on the same person, as the filter-off runs
    are: equal rewards give equal scores whatever each row's own law."""
    import pandas as pd

    from experiments.sweeps.rl_stats import scores

    rows = pd.DataFrame(
        {
            "run_id": ["r0", "r0", "r1", "r1"],
            "config_label": ["off", "off", "on", "on"],
            "seed": [0, 0, 0, 0],
            "person": ["a", "b", "a", "b"],
            "passivity_filter": [False, False, True, True],
            "mean_reward": [-0.2, -0.3, -0.2, -0.3],
            "law_mean_reward": [-0.6, -0.5, -0.4, -0.45],
        }
    )
    s = scores(rows)
    assert s.tolist() == pytest.approx([0.4, 0.2, 0.4, 0.2])
    only_on = rows[rows.passivity_filter].reset_index(drop=True)  # one setting: its own law
    assert scores(only_on).tolist() == pytest.approx([0.2, 0.15])


# --- whole runs: the resample, the expanded interval, the coverage with a seed effect -----------


def test_run_resample_draws_whole_runs_each_with_its_every_person():
    rng = np.random.default_rng(20)
    m = rng.random((5, 7))
    res = rl_stats.run_resample(m, 3000, np.random.default_rng(1))
    assert res.shape == (3000, 5, 7)
    match = (res[:, :, None, :] == m[None, None]).all(axis=-1)  # b x rows x runs: row i is run j whole
    assert (match.sum(axis=-1) == 1).all()
    share = match.mean(axis=(0, 1))
    np.testing.assert_allclose(share, 1 / 5, atol=0.02)  # uniform, with replacement
    assert (match.sum(axis=1) > 1).any()


def test_the_runs_interval_is_the_expanded_percentile_of_seeded_whole_run_resamples():
    m = np.random.default_rng(21).normal(size=(10, 4))
    reps, seed = 300, 5  # one batch: the resamples are those of run_resample(m, reps, rng)
    res = rl_stats.run_resample(m, reps, np.random.default_rng(seed))
    mean = lambda s: s.mean(axis=(1, 2))  # noqa: E731
    ci = rl_stats.bootstrap_interval(mean, [m], reps=reps, seed=seed)
    a = rl_stats.expanded_alpha(10)
    np.testing.assert_allclose(ci, np.percentile(mean(res), [100 * a, 100 * (1 - a)]), rtol=1e-12)


def test_expanded_alpha_is_hesterbergs_and_tends_to_the_plain_tail():
    # Phi(-sqrt(n/(n-1)) t_{n-1, 0.975}): n = 10 gives 0.00855 (t_9 = 2.2622)
    assert rl_stats.expanded_alpha(10) == pytest.approx(stats.norm.cdf(-np.sqrt(10 / 9) * 2.262157), rel=1e-5)
    alphas = [rl_stats.expanded_alpha(n) for n in (2, 3, 5, 10, 30, 1000)]
    assert all(a < b for a, b in zip(alphas, alphas[1:], strict=False)) and alphas[-1] < 0.025
    assert rl_stats.expanded_alpha(100000) == pytest.approx(0.025, abs=1e-4)
    assert rl_stats.expanded_alpha(1) == pytest.approx(0.025, rel=1e-12)
    # for a mean of normal runs the expanded percentile interval is as wide as the t interval
    m = np.random.default_rng(22).normal(size=(10, 1))
    ci = rl_stats.bootstrap_interval(lambda s: s.mean(axis=(1, 2)), [m], reps=40000, seed=0)
    half = stats.t.ppf(0.975, 9) * m.std(ddof=1) / np.sqrt(10)
    assert (ci[1] - ci[0]) / 2 == pytest.approx(half, rel=0.08)


def test_the_seed_effect_models_truth_is_its_limit_of_many_runs():
    rng = np.random.default_rng(23)
    model = rl_stats.SeedEffectModel(rng.normal(0.0, 0.05, 12), 10, 0.03, 0.02)
    many = rl_stats.SeedEffectModel(model.person_means, 40000, 0.03, 0.02).draw(1, rng)
    for gamma in (0.0, 0.05):
        np.testing.assert_allclose(model.truth(gamma), rl_stats.batch_aggregates(many, gamma)[0], atol=1e-3)
    flat = rl_stats.SeedEffectModel(model.person_means, 10, 0.0, 0.0)
    np.testing.assert_allclose(flat.truth(), rl_stats.batch_aggregates(flat.draw(1, rng), 0.0)[0], atol=1e-12)


def test_variance_components_recover_the_seed_and_the_noise():
    rng = np.random.default_rng(24)
    mu = rng.normal(0.0, 0.1, 30)
    m = rl_stats.SeedEffectModel(mu, 400, 0.04, 0.01).draw(1, rng)[0]
    got = rl_stats.variance_components(m)
    assert got.seed_sd == pytest.approx(0.04, rel=0.1) and got.noise_sd == pytest.approx(0.01, rel=0.03)
    np.testing.assert_allclose(got.person_means, mu, atol=0.01)  # plus the runs' mean seed effect
    assert (got.n_runs, len(got.person_means)) == (400, 30)
    none = rl_stats.variance_components(rl_stats.SeedEffectModel(mu, 10, 0.0, 0.01).draw(1, rng)[0])
    assert none.seed_sd < 0.005
    with pytest.raises(ValueError, match="2 runs"):
        rl_stats.variance_components(m[:1])


def test_whole_run_intervals_cover_with_a_seed_effect_and_the_stratified_ones_do_not():
    """The issue's check: a seed effect shared by all of a run's people. Whole runs (expanded
    percentile) keep at least 90 % of a nominal 95 % (here >= 0.87 with 300 studies, about 3
    standard errors of slack); rliable's stratified bootstrap falls far short, and without a
    seed effect both cover."""
    mu = np.random.default_rng(25).normal(0.0, 0.05, 20)
    seeded = rl_stats.SeedEffectModel(mu, 10, 0.03, 0.01)
    runs = rl_stats.coverage(seeded, "runs", sims=300, reps=400, seed=1)
    strat = rl_stats.coverage(seeded, "stratified", sims=300, reps=400, seed=1)
    assert (runs >= 0.87).all(), runs
    assert (strat[:2] < 0.6).all(), strat  # IQM and mean: the cells are not independent
    plain = rl_stats.SeedEffectModel(mu, 10, 0.0, 0.01)
    for method in ("runs", "stratified"):
        assert (rl_stats.coverage(plain, method, sims=200, reps=400, seed=2)[:3] >= 0.87).all(), method


def test_summary_writes_the_coverage_table_and_says_it():
    rng = np.random.default_rng(26)
    luck = rng.normal(0.0, 2.0, size=(4, 1))  # every run's people share its luck
    df = final_table({"a": rng.normal(size=(4, 5)) + luck, "b": rng.normal(0.5, 1.0, size=(4, 5)) - luck})
    cov = rl_stats.coverage_table(df, sims=20, reps=40, scales=(0.0, 1.0))
    assert len(cov) == 2 * 2 * 2 + 2 and set(cov.ci_method) == set(rl_stats.BOOTSTRAPS.values())
    pairs = cov[cov.pair]
    assert set(pairs.config) == {"b > a"} and pairs.coverage_probability_of_improvement.between(0, 1).all()
    cov = cov[~cov.pair].drop(columns="coverage_probability_of_improvement")
    assert ((cov.filter(like="coverage_") >= 0) & (cov.filter(like="coverage_") <= 1)).all().all()
    assert (cov[cov.seed_scale == 0].seed_sd == 0).all() and (cov[cov.seed_scale == 1].seed_sd > 0).all()
    text = rl_stats.coverage_text(cov)
    assert "20 studies of 4 runs x 5 people" in text and rl_stats.BOOTSTRAPS["runs"] in text
    agg = rl_stats.aggregates(df, reps=20)
    assert set(agg.ci_method) == {rl_stats.BOOTSTRAPS["runs"]}
    assert rl_stats.BOOTSTRAPS["runs"] in rl_stats.summary_text(
        agg, rl_stats.probability_of_improvement(df, reps=20)
    )


def test_the_probability_of_improvements_truth_and_its_whole_run_interval_cover():
    rng = np.random.default_rng(27)
    mu = rng.normal(0.0, 0.05, 20)
    x = rl_stats.SeedEffectModel(mu + 0.02, 10, 0.03, 0.01)
    y = rl_stats.SeedEffectModel(mu, 10, 0.03, 0.01)
    many = [m.draw(1, rng)[0] for m in (rl_stats.SeedEffectModel(mu + 0.02, 3000, 0.03, 0.01),
                                        rl_stats.SeedEffectModel(mu, 3000, 0.03, 0.01))]  # fmt: skip
    # Monte Carlo of 3000 runs each (its error ~0.01); without the seed effect in sd the truth would be 0.92
    assert rl_stats.poi_truth(x, y) == pytest.approx(metrics.probability_of_improvement(*many), abs=0.03)
    assert rl_stats.poi_truth(y, y) == pytest.approx(0.5) and rl_stats.poi_truth(x, y) > 0.5
    assert rl_stats.poi_coverage(x, y, "runs", sims=200, reps=300, seed=3) >= 0.87
    assert rl_stats.poi_coverage(x, y, "stratified", sims=200, reps=300, seed=3) < 0.7
