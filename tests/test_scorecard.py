"""The benchmark suites and the score card: deterministic suites of the stated sizes, every
file with its columns, paired statistics that vanish where they must, the optimum never
behind the law it starts from, its cache reused, every kind of policy loaded, errors that
name the bad value, and README sentences that follow the numbers."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments import cli
from experiments.evaluation import scorecard as sc
from experiments.evaluation import suites
from experiments.evaluation.compare import METRICS
from experiments.io import LEARNED_RTOL, RESULTS_RTOL, table_difference
from experiments.reporting.scorecard import scorecard_blocks
from experiments.stats import CI_METHODS, PAIRED_COLUMNS, STOP_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
#: the planner's budget here: 2 x 1 + the baselines (the card's restarts and refinement off)
TINY = {"population": 2, "iterations": 1, "restarts": 1, "refine_rounds": 0}


@pytest.fixture(scope="module")
def card(tmp_path_factory) -> dict:
    """constant:100 on the first 2 held-out people, with the law and a tiny optimum."""
    base = tmp_path_factory.mktemp("card")
    out, cache = base / "constant", base / "cache"
    summary = sc.evaluate("constant:100", ["heldout"], 2, out, workers=1, settings=TINY, cache=cache)
    return {"out": out, "cache": cache, "summary": summary, "runs": pd.read_csv(out / "scorecard_runs.csv")}


def _sizes(name: str, people: int | None) -> int:
    return len(suites.episodes(name, people))


def test_suites_are_deterministic_and_of_the_stated_sizes():
    stated = {"heldout": (30, 2), "ood": (30, 6), "gallery": (27, 6), "test": (20, 6),
              "centre_out": (32, 16), "circle": (8, 2), "figure_eight": (4, 2),
              "changing": (20, 10)}  # fmt: skip
    assert set(stated) == set(suites.SUITES)
    for name, (full, two) in stated.items():
        eps = suites.episodes(name)
        assert (len(eps), _sizes(name, 2)) == (full, two), name
        assert eps == suites.episodes(name), name  # deterministic
        assert len({e.unit for e in eps}) == len(eps), name  # every episode its own pairing unit
        assert suites.SUITES[name].description
    assert {e.task for e in suites.episodes("centre_out")} == {f"centre_out_{j}" for j in range(8)}
    held = suites.episodes("heldout")
    assert [e.seed for e in held] == list(range(30))  # compare's and optimum's seeds: the index
    assert held[0].person == "in_distribution-00" and held[0].env() == {"task": "reach_ac"}


def test_the_changing_people_each_have_their_one_change_and_it_acts_during_the_reach():
    """Issue 24 item 3: each group's people carry only their kind of change, drawn from the
    distribution's own ranges, timed inside the 10 s reach (the reflex below its speed)."""
    from rehab_env.human import HumanProfile

    plain = HumanProfile()
    peak_speed = 15 / 8 * 0.3 / 10  # a minimum-jerk 0.3 m reach in 10 s peaks at 1.875 L / T m/s
    eps = suites.episodes("changing")
    assert {e.group for e in eps} == set(suites.CHANGING_GROUPS) and {e.task for e in eps} == {"reach_ac"}
    assert [e.seed for e in eps] == list(range(20))
    for e in eps:
        p = HumanProfile.from_dict(e.profile)
        on = {"effort_drop": p.effort_schedule.kind == "step",
              "fatigue": p.fatigue.rate > 0,
              "slacking": p.slacking.gain > 0,
              "intent_window": p.intent_offset != plain.intent_offset,
              "spasticity": p.spasticity.damping > 0}  # fmt: skip
        assert [g for g, v in on.items() if v] == [e.group], e.person
        if e.group == "effort_drop":
            assert 3.0 <= p.effort_schedule.t_start <= 7.0 and p.effort_schedule.end_value == 0.0
        if e.group == "spasticity":
            assert p.spasticity.threshold < peak_speed  # the reflex fires at the task's speed
        if e.group == "slacking":
            assert 1.0 <= p.slacking.time_constant <= 4.0  # within the trial
    assert len({json.dumps(e.profile, sort_keys=True) for e in eps}) == 20


def test_the_optimum_planned_for_results_is_on_the_same_episodes():
    """results/optimum_runs.csv's held-out rows were planned on the heldout suite's episodes:
    the planner's run of the law there is the law's run here."""
    path = ROOT / "results" / "optimum_runs.csv"
    if not path.exists():
        pytest.skip("results/optimum_runs.csv has not been generated")
    row = pd.read_csv(path).query("set == 'heldout'").iloc[0]
    ep = next(e for e in suites.episodes("heldout") if e.person == row.person)
    assert ep.seed == row.seed
    assert sc.run_episode("adaptive", ep)["mean_reward"] == pytest.approx(row.law_reward, rel=1e-9)


@pytest.mark.xdist_group("scorecard_card")
def test_evaluate_writes_every_file_with_the_expected_columns(card):
    out = card["out"]
    for name in (
        "scorecard_runs.csv",
        "scorecard.csv",
        "scorecard_paired.csv",
        "scorecard.md",
        "scorecard.png",
    ):
        assert (out / name).is_file(), name
    assert (out / "scorecard.meta.json").is_file()
    runs = card["runs"]
    assert {"suite", "person", "task", "seed", "unit", "policy", "regret", *METRICS} <= set(runs.columns)
    assert list(dict.fromkeys(runs.policy)) == ["constant:100", "adaptive", "optimum"]
    assert len(runs) == 3 * 2
    summary = pd.read_csv(out / "scorecard.csv")
    assert list(summary.columns) == ["suite", "policy", "metric", "si_unit", "n", "episodes", "mean",
                                     "ci_low", "ci_high", "ci_method", "safety_stops"]  # fmt: skip
    assert {*METRICS, "regret", "regret_ratio"} <= set(summary.metric)
    # the person is the unit: 2 held-out people, one episode each
    assert (summary.n == 2).all() and (summary.episodes == 2).all()
    assert set(summary.ci_method) == {CI_METHODS["t"], CI_METHODS["ratio_bootstrap"]}
    assert (summary[summary.metric == "regret_ratio"].ci_method == CI_METHODS["ratio_bootstrap"]).all()
    stops = runs.groupby("policy").safety_stops.sum()  # the summary's count is the runs' own
    assert (summary.safety_stops == summary.policy.map(stops)).all()
    paired = pd.read_csv(out / "scorecard_paired.csv")
    assert list(paired.columns) == ["suite", "policy", "baseline", "metric", *PAIRED_COLUMNS, *STOP_COLUMNS,
                                    "ci_method"]  # fmt: skip
    assert {"adaptive", "optimum"} == set(paired.baseline)
    assert (paired.n == 2).all() and (paired.ci_method == CI_METHODS["paired_t"]).all()
    assert "actions" not in runs.columns  # the optimum's schedule stays in its cache
    md = (out / "scorecard.md").read_text()
    assert "## heldout: 2 episodes" in md and "`constant:100`" in md
    # the words name the methods the tables used
    assert f"a mean's 95 % CI is the {CI_METHODS['t']}" in md and CI_METHODS["bootstrap"] not in md
    assert f"a paired difference's the {CI_METHODS['paired_t']}" in md
    meta = json.loads((out / "scorecard.meta.json").read_text())["config"]
    assert meta["planner"]["population"] == 2 and meta["planner_cost"]["planned"] == 2


@pytest.mark.xdist_group("scorecard_card")
def test_the_law_against_itself_is_exactly_zero_with_n_ties(card):
    """The law's episodes paired with themselves (the pairing goes by episode, not by row
    order: the copy is reversed) differ by exactly 0 on every metric, every pair a tie; and
    the law run again is the same episode (to the CSV's 10 digits)."""
    runs = card["runs"]
    law = runs[runs.policy == "adaptive"]
    both = pd.concat([law, law.iloc[::-1].assign(policy="adaptive again")], ignore_index=True)
    p = sc.paired(both, "adaptive")
    assert set(p.policy) == {"adaptive again"} and len(p) == len(sc.PAIRED_METRICS)
    assert (p.mean_diff == 0).all() and (p.ties == 2).all() and (p.wins == 0).all() and (p.losses == 0).all()
    assert p.wilcoxon_p.isna().all()  # no non-zero difference: no test
    again = sc.run_episode("adaptive", suites.episodes("heldout", 1)[0])
    assert again["mean_reward"] == pytest.approx(law.mean_reward.iloc[0], rel=1e-9)


@pytest.mark.xdist_group("scorecard_card")
def test_the_optimum_is_never_behind_the_law(card):
    """The planner starts from the law's own actions, so its regret is >= 0 on every episode."""
    runs = card["runs"]
    law = runs[runs.policy == "adaptive"]
    assert (law.regret >= -1e-12).all() and len(law) == 2
    opt = runs[runs.policy == "optimum"].set_index("unit")
    assert np.array_equal(opt.planner_law_reward.to_numpy(), law.set_index("unit").mean_reward.to_numpy())


@pytest.mark.xdist_group("scorecard_card")
def test_optimum_as_the_policy_has_no_regret_and_the_cache_plans_nothing(card, tmp_path, monkeypatch):
    def no_planning(*args, **kwargs):
        raise AssertionError("the optimum was planned again instead of read from the cache")

    monkeypatch.setattr(sc, "plan_episode", no_planning)
    summary = sc.evaluate("optimum", ["heldout"], 2, tmp_path, workers=1, settings=TINY, cache=card["cache"])
    runs = pd.read_csv(tmp_path / "scorecard_runs.csv")
    assert (runs[runs.policy == "optimum"].regret == 0).all()
    ratio = summary[(summary.policy == "optimum") & (summary.metric == "regret_ratio")].iloc[0]
    assert ratio["mean"] == 0
    cost = json.loads((tmp_path / "scorecard.meta.json").read_text())["config"]["planner_cost"]
    assert (cost["planned"], cost["reused"], cost["planner_episodes"]) == (0, 2, 0)
    same = runs[runs.policy == "optimum"].mean_reward.to_numpy()
    assert np.array_equal(same, card["runs"].query("policy == 'optimum'").mean_reward.to_numpy())


def _zoo_copy(run: Path, folder: Path) -> Path:
    """The shipped SAC run in rl_zoo3's layout (logs/sac/rehab_env-RehabArm-v0_1)."""
    name = "rehab_env-RehabArm-v0"
    (folder / name).mkdir(parents=True)
    shutil.copy(run / "model.zip", folder / f"{name}.zip")
    shutil.copy(run / "vecnormalize.pkl", folder / name / "vecnormalize.pkl")
    (folder / name / "args.yml").write_text("algo: sac\nenv: rehab_env/RehabArm-v0\nenv_kwargs: null\n")
    (folder / name / "config.yml").write_text("env_kwargs:\n  human_distribution: train\nnormalize: true\n")
    return folder


@pytest.mark.xdist_group("scorecard_card")
def test_a_run_directory_and_an_rl_zoo3_folder_both_load(card, tmp_path):
    run = ROOT / "agents" / "models" / "sac"
    zoo = _zoo_copy(run, tmp_path / "logs" / "sac" / "rehab_env-RehabArm-v0_1")
    bare = sc.resolve_policy(str(run))
    assert bare == "model:agents/models/sac" and sc.resolve_policy(str(zoo)) == f"model:{zoo.resolve()}"
    sc.scorecard(
        [str(run), str(zoo)], ["heldout"], 1, tmp_path / "out", 1, settings=TINY, cache=card["cache"]
    )
    runs = pd.read_csv(tmp_path / "out" / "scorecard_runs.csv")
    a, b = (runs[runs.policy == n].iloc[0] for n in (bare, f"model:{zoo.resolve()}"))
    assert a.mean_reward == b.mean_reward and math.isfinite(a.mean_reward)  # one model, two layouts
    assert json.loads(a.env) == {"task": "reach_ac"}  # the training env less its person distribution


@pytest.mark.parametrize(
    ("policy", "named"),
    [("constant:abc", "constant:abc"), ("magic", "magic"), ("/no/such/run", "/no/such/run"),
     ("model:/no/such/run", "/no/such/run"), ("adaptive:nope", "nope")],
)  # fmt: skip
def test_a_bad_policy_is_an_error_naming_it(policy, named, capsys):
    with pytest.raises(ValueError, match="policy") as err:
        sc.resolve_policy(policy)
    assert named in str(err.value)
    assert cli.main(["evaluate", policy, "--no-optimum"]) == 2
    assert named in capsys.readouterr().err


def test_an_unknown_suite_or_too_many_people_is_an_error_naming_it(capsys):
    with pytest.raises(ValueError, match="'nope'.*heldout, ood, gallery, centre_out, circle, test"):
        sc.evaluate("constant:100", ["nope"], out=Path("unused"))
    assert cli.main(["evaluate", "constant:100", "--suite", "nope"]) == 2
    err = capsys.readouterr().err
    assert "'nope'" in err and "heldout" in err
    with pytest.raises(ValueError, match="'ood' takes 1 to 10 people per group, got 11"):
        suites.episodes("ood", 11)
    assert not Path("unused").exists()  # refused before anything ran


def test_rehab_evaluate_prints_units_and_the_files_it_wrote(tmp_path, capsys):
    argv = ["evaluate", "--model-dir", "agents/models/ppo", "--people", "1", "--no-optimum"]
    assert cli.main([*argv, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("tracking_rms"))
    assert line.rstrip().endswith("mm")
    assert "model:agents/models/ppo" in out and "wrote" in out and str(tmp_path / "scorecard.md") in out


def test_rehab_scorecard_writes_every_policy(tmp_path, capsys):
    argv = ["scorecard", "--policies", "constant:100", "oracle", "--suites", "heldout", "--people", "1"]
    assert cli.main([*argv, "--no-optimum", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "behind the law" in out or "ahead of the law" in out or "too few episodes" in out
    runs = pd.read_csv(tmp_path / "scorecard_runs.csv")
    assert list(dict.fromkeys(runs.policy)) == ["constant:100", "oracle", "adaptive"]
    assert runs.regret.isna().all()  # no optimum, no regret
    assert str(tmp_path / "scorecard.png") in out


def _card(tmp_path: Path, sac: tuple[float, float, float], ratio: float) -> Path:
    """A made-up score card: SAC's paired difference to the law and its regret ratio on 'test'."""
    base = tmp_path / "scorecard"
    base.mkdir(parents=True)
    rows = [("test", p, m, 10, v, v - 0.1, v + 0.1) for p in ("adaptive", "model:agents/models/sac")
            for m, v in (("mean_reward", 0.2), ("regret", 0.1))]  # fmt: skip
    rows.append(("test", "model:agents/models/sac", "regret_ratio", 10, ratio, ratio - 0.02, ratio + 0.02))
    pd.DataFrame(rows, columns=["suite", "policy", "metric", "n", "mean", "ci_low", "ci_high"]).to_csv(
        base / "scorecard.csv", index=False
    )
    m, lo, hi = sac
    paired = [("test", "model:agents/models/sac", "adaptive", "mean_reward", 10, m, lo, hi, 7, 3, 0, 0.04)]
    pd.DataFrame(paired, columns=["suite", "policy", "baseline", "metric", *PAIRED_COLUMNS]).to_csv(
        base / "scorecard_paired.csv", index=False
    )
    return tmp_path


def test_readme_words_follow_the_numbers(tmp_path):
    ahead = scorecard_blocks(_card(tmp_path / "a", (0.1, 0.05, 0.15), 0.05))
    assert set(ahead) == {"scorecard", "scorecard_reading", "adaptation_table", "adaptation_reading",
                          "optimum_convergence", "optimum_convergence_table", "v1_goals"}  # fmt: skip
    assert "has not been checked" in ahead["optimum_convergence_table"]
    assert "no reading" in ahead["adaptation_reading"]  # no best constant nor optimum on this card
    assert "SAC is ahead of the paper's law (paired 95 % CI above 0) on test" in ahead["scorecard_reading"]
    assert "within the 10 % goal" in ahead["scorecard_reading"]
    assert "| test | SAC |" in ahead["scorecard"]
    undecided = scorecard_blocks(_card(tmp_path / "b", (0.1, -0.05, 0.25), 0.5))["scorecard_reading"]
    assert "on no suite" in undecided and "not distinguishable from it on test" in undecided
    assert "beyond the 10 % goal" in undecided and "within the 10 % goal" not in undecided
    few = scorecard_blocks(_card(tmp_path / "c", (0.1, math.nan, math.nan), 0.05))
    assert "too few episodes" in few["scorecard"] and "ahead of the law" not in few["scorecard"]
    assert "too few episodes for an interval on test" in few["scorecard_reading"]
    assert scorecard_blocks(tmp_path / "missing") == {}


def test_the_committed_score_card_is_what_the_code_gives():
    """results/scorecard/ is regenerated by `rehab scorecard`: its summary is the summary of
    its own per-episode rows, and one episode per suite (the law and SAC; the circle, the
    centre-out reach, the test people, under eq. 8 and the test people under the
    assist-as-needed cost) recomputes to the committed row, every metric within
    the tolerance across CPUs of its column (experiments.io: RESULTS_RTOL for the law,
    LEARNED_RTOL for SAC's float32 network, whose rounding differs per CPU)."""
    base = ROOT / "results" / "scorecard"
    runs = pd.read_csv(base / "scorecard_runs.csv")
    committed = pd.read_csv(base / "scorecard.csv")
    again = sc.summarize(runs)
    # the means of the committed rows (the BCa bounds, resampled from the CSV's rounded
    # values, are not compared: ties move their quantiles)
    assert "ci_method" in committed and "episodes" in committed, (
        "results/scorecard/ predates the person unit (no ci_method, episodes columns): regenerate it "
        "with `rehab scorecard`"
    )
    keys = ["suite", "policy", "metric", "n", "episodes"]
    assert again[keys].shape == committed[keys].shape
    assert (again[keys].values == committed[keys].values).all()
    assert table_difference(again[["mean"]], committed[["mean"]]) <= RESULTS_RTOL
    eps = sc.suite_episodes(list(suites.SUITES), sc.SCORECARD_PEOPLE, sc.DEFAULT_REWARDS)
    episodes = {(ep.suite, ep.unit): ep for ep in eps}  # a unit is in a suite and in its @aan twin
    cols = list(METRICS)
    for suite in ("centre_out", "circle", "test", "test@aan"):
        first = runs[runs.suite == suite].unit.iloc[0]
        for name, rtol in (("adaptive", RESULTS_RTOL), ("model:agents/models/sac", LEARNED_RTOL)):
            mine = runs[(runs.suite == suite) & (runs.unit == first) & (runs.policy == name)]
            row = mine.iloc[0][cols].astype(float)
            got = pd.Series(sc.run_episode(name, episodes[(suite, first)]))[cols].astype(float)
            scale = runs.loc[runs.policy == name, cols].abs().max()  # the column's magnitude
            off = (got - row).abs() / scale
            assert (off <= rtol).all(), (suite, name, off[off > rtol].to_dict())
