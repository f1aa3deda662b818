"""The words of the reports come from the numbers.

Two halves. First, every verdict word a report function prints ("reproduced", "confirmed",
"beats", "ahead", "behind", "holds", "met", "discriminates", "Fig. 12's direction", ...)
flips when the numbers it reads flip: each test feeds a function a table (a committed one
for its shape, or one built in the test) with the deciding numbers set one way and the
other, and asserts the word appears only where the claim holds.

The paragraphs of README and the docs pages that read ``results/`` are generated blocks
(``experiments/reporting/prose.py`` and the topical modules): tests/test_results.py checks
that every block on every page equals what the code gives from ``results/``, and the tests
here feed their functions tables built to flip each comparison word.

Second, what is still typed by hand outside the blocks: a constant of the method or a design
parameter (the gallery's size, the passivity bound, the regret goal, the probe's M ω², the
benchmark goals). Each such paragraph, found by its first words on whichever page holds it,
has its numbers compared with the code's constants.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

from controllers.identification import ESTIMATORS
from experiments.reporting import bench as report_bench
from experiments.reporting import optimum as report_optimum
from experiments.reporting import pages as report_pages
from experiments.reporting import people as report_people
from experiments.reporting import prose as report_prose
from experiments.reporting import report
from experiments.reporting import table3 as report_table3
from experiments.reporting import training as report_training
from experiments.stats import interval, number, paired_cell, paired_said, side

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def csv(name: str) -> pd.DataFrame:
    return pd.read_csv(RESULTS / name)


# ------------------------------------------------------------------ the shared helpers
def test_one_reading_of_a_paired_interval_and_one_format():
    assert [side(0.1, 0.2), side(-0.2, -0.1), side(-0.1, 0.1), side(math.nan, math.nan)] == [
        "ahead",
        "behind",
        "undecided",
        "undecided",
    ]
    assert number(0.1234) == "0.123" and number(-5.56e-4) == "-5.56e-04" and number(math.nan) == "–"
    assert number(0.5, 3, sign=True) == "+0.500" and number(2e5, 1) == "2.00e+05"
    assert interval(0.1, -0.2, 0.3, sign=True) == "+0.100 [-0.200, +0.300]"
    assert interval(0.1, math.nan, math.nan) == "0.100"
    ties = SimpleNamespace(mean_diff=0.0, ci_low=0.0, ci_high=0.0, wins=0, n=30, ties=30, wilcoxon_p=math.nan)
    assert paired_cell(ties) == "0.000 [0.000, 0.000], 0/30 (30 ties)"
    row = SimpleNamespace(mean_diff=0.1, ci_low=0.05, ci_high=0.15, wins=9, n=10, ties=0, wilcoxon_p=0.0039)
    assert paired_cell(row) == "0.100 [0.050, 0.150], 9/10, p = 0.0039"
    assert paired_said(row) == "+0.100 [+0.050, +0.150] (ahead for 9 of 10, Wilcoxon p = 0.0039)"
    assert paired_cell(None) == "–"


# ------------------------------------------------------- verdict words flip with the data
# Each test starts from a committed table (for its shape) and sets the numbers that decide
# the word both ways, so it does not depend on what the committed run happened to give.
def _t2_with(rms: dict[str, float], scenario: str = "paper", column: str = "rms_error") -> pd.DataFrame:
    t2 = csv("table2.csv")
    for est, v in rms.items():
        row = (t2.scenario == scenario) & (t2.source == "simulation") & (t2.estimator == est)
        t2.loc[row, column] = v
    return t2


def test_table2_reproduced_only_when_the_simulated_ranking_is_the_papers():
    assert "is reproduced" in report._sentence_table2(_t2_with({"FFRLS": 1.0, "RLS": 1.5, "LS": 2.0}))
    lost = report._sentence_table2(_t2_with({"FFRLS": 3.0, "RLS": 2.0, "LS": 1.0}))
    assert "is not reproduced" in lost and "LS is best, as expected" in lost and "is reproduced" not in lost
    best_only = report._sentence_table2(_t2_with({"FFRLS": 1.0, "RLS": 3.0, "LS": 2.0}))
    assert "as in the paper, but" in best_only and "is not reproduced" in best_only
    wins = _t2_with({"FFRLS": 1.0, "LS": 2.0, "RLS": 3.0}, "ramp", "tracking_rms")
    assert "with a ramp the best tracker is FFRLS (1.0 N/m) and FFRLS beats" in report._sentence_table2(wins)
    loses = _t2_with({"FFRLS": 9.0, "LS": 2.0, "RLS": 3.0}, "ramp", "tracking_rms")
    assert "FFRLS does not beat LS and RLS (9.0 against 2.0 / 3.0)" in report._sentence_table2(loses)


def _with(
    paired: pd.DataFrame, ci: tuple[float, float], variant: str, policy: str = "adaptive"
) -> pd.DataFrame:
    row = (paired.variant == variant) & (paired.policy == policy) & (paired.baseline == "constant K=100")
    row &= paired.metric == "mean_reward"
    out = paired.copy()
    out.loc[row, ["ci_low", "ci_high", "mean_diff"]] = (ci[0], ci[1], sum(ci) / 2)
    return out


def _law_paired(ci: tuple[float, float], variant: str = "SI, p = 1") -> pd.DataFrame:
    """table3_paired.csv with the law's paired interval (minus constant K = 100) set."""
    return _with(csv("table3_paired.csv"), ci, variant)


def test_table3_verdicts_follow_the_paired_interval():
    t3 = csv("table3.csv")
    assert report.table3_headline(t3, _law_paired((0.01, 0.2))).startswith("reproduced: ")
    assert report.table3_headline(t3, _law_paired((-0.2, -0.01))).startswith("not reproduced: ")
    assert report.table3_headline(t3, _law_paired((-0.1, 0.1))).startswith("not reproduced: ")
    assert "confirms the paper's direction" in report._sentence_table3(t3, _law_paired((0.01, 0.2)))
    assert "constant stiffness is ahead" in report._sentence_table3(t3, _law_paired((-0.2, -0.01)))
    assert "cannot tell them apart" in report._sentence_table3(t3, _law_paired((-0.1, 0.1)))


def _t3_at_k_min(oracle: float, law: float) -> pd.DataFrame:
    t3 = csv("table3.csv")
    t3.loc[(t3.source == "simulation") & (t3.policy == "oracle (privileged)"), "at_k_min"] = oracle
    t3.loc[(t3.source == "simulation") & (t3.policy == "adaptive"), "at_k_min"] = law
    return t3


def test_the_oracle_asks_for_the_softest_robot_only_when_it_sits_at_k_min():
    text = report._sentence_table3(_t3_at_k_min(1.0, 0.5))
    assert "itself asks for the softest robot" in text and "what moves it off K_min is the estimate" in text
    assert "what moves it off" not in report._sentence_table3(_t3_at_k_min(1.0, 1.0))
    text = report._sentence_table3(_t3_at_k_min(0.5, 0.5))
    assert "does not always ask for the softest robot" in text and "itself asks" not in text
    assert "what moves it off K_min" not in text


def test_closed_loop_law_does_what_eq15_asks_only_when_it_follows_the_oracle():
    sim = csv("table3.csv").query("source == 'simulation'").set_index("policy")
    sim.loc["oracle (privileged)", "at_k_min"] = 1.0
    sim.loc["adaptive (closed_loop)", "at_k_min"] = 0.95
    assert "does what eq. 15 asks" in report._sentence_table3_closed_loop(sim)
    sim.loc["adaptive (closed_loop)", "at_k_min"] = 0.5
    text = report._sentence_table3_closed_loop(sim)
    assert "does not follow the oracle" in text and "does what eq. 15 asks" not in text


def _oracle_at_k_min(above: float, below: float) -> pd.DataFrame:
    sens = csv("sensitivity.csv")
    oracle = sens.policy == "oracle (privileged)"
    threshold = report.env_defaults()["threshold"]
    sens.loc[oracle & (sens.human_stiffness > threshold), "at_k_min"] = above
    sens.loc[oracle & (sens.human_stiffness < threshold), "at_k_min"] = below
    return sens


def test_k_min_prediction_confirmed_only_when_the_oracle_sits_there():
    t3, eq15 = _t3_at_k_min(1.0, 0.5), report.env_defaults()
    assert report.kmin_sentence(t3, _oracle_at_k_min(1.0, 0.0), eq15).endswith(": confirmed.")
    off = _oracle_at_k_min(1.0, 0.0)
    cell = (off.policy == "oracle (privileged)") & (off.behaviour == "passive") & (off.human_stiffness == 300)
    off.loc[cell, "at_k_min"] = 0.4  # one cell above the threshold off K_min
    assert report.kmin_sentence(t3, off, eq15).endswith(": not confirmed.")
    assert report.kmin_sentence(t3, _oracle_at_k_min(1.0, 1.0), eq15).endswith(": not confirmed.")
    assert report.kmin_sentence(_t3_at_k_min(0.5, 0.5), _oracle_at_k_min(1.0, 0.0), eq15).endswith(
        ": not confirmed."
    )
    wide = {**eq15, "threshold": 40.0}  # outside DESIGN.md's band of a few N/m
    assert report.kmin_sentence(t3, _oracle_at_k_min(1.0, 0.0), wide).endswith(": not confirmed.")


def _participation(k: dict[tuple[str, str], float]) -> pd.DataFrame:
    """A synthetic Fig. 12 run: constant robot stiffness per (estimator, participation),
    K_min after 3 s; the person's K_h 300 and an estimate of 250 N/m."""
    t = np.arange(0.0, 10.0, 0.01)
    rows = []
    for (estimator, level), value in k.items():
        kr = np.where(t < 3.0, value, 10.0)
        rows.append(
            pd.DataFrame(
                {"time": t, "robot_stiffness_x": kr, "robot_stiffness_y": kr, "estimated_stiffness_x": 250.0,
                 "human_stiffness_x": 300.0, "participation": level, "estimator": estimator}
            )
        )  # fmt: skip
    return pd.concat(rows, ignore_index=True)


def test_fig12_direction_follows_the_mean_stiffness():
    paper = _participation({("FFRLS", "high"): 20.0, ("FFRLS", "low"): 80.0})
    text = report._sentence_participation(paper)
    assert "Fig. 12's direction" in text and "not Fig. 12's direction" not in text
    assert "so the difference is made in the first 3 s" in text  # both at K_min after 3 s
    reverse = report._sentence_participation(
        _participation({("FFRLS", "high"): 80.0, ("FFRLS", "low"): 20.0})
    )
    assert "not Fig. 12's direction" in reverse


def test_paper_bound_no_check_only_when_wrong_stiffnesses_meet_it_too():
    vi = csv("variable_impedance.csv").assign(paper_error_bound=0.06)
    met = vi.assign(steady_state_max_abs_error_rad=0.01, wrong_stiffness_max_abs_error_rad=0.02)
    assert "so the bound is no check of the stiffness" in report._sentence_variable(met)
    wrong = met.assign(wrong_stiffness_max_abs_error_rad=0.1)
    text = report._sentence_variable(wrong)
    assert "meets the paper's bound" in text and "no check" not in text and "exceeds it" in text
    over = met.assign(steady_state_max_abs_error_rad=0.1)
    assert "above the paper's" in report._sentence_variable(over)


def test_impedance_check_discriminates_and_the_bound_cannot_fail_only_when_the_rows_say_so():
    check = csv("variable_impedance_check.csv").assign(within_paper_bound=True)
    light = check.admittance == "light B_r"
    both = check.assign(discriminates=True)
    text = report.variable_check_sentence(both)
    assert text.count("the check discriminates") == 2 and "cannot tell a wrong stiffness" in text
    neither = check.assign(discriminates=False)
    assert "the check discriminates" not in report.variable_check_sentence(neither)
    one = check.assign(discriminates=light)
    assert report.variable_check_sentence(one).count("the check discriminates") == 1
    failing = both.copy()
    failing.loc[failing.index[0], "within_paper_bound"] = False
    assert "cannot tell" not in report.variable_check_sentence(failing)


def _decides_inputs() -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    si = csv("table3_variants.csv")
    return si[si.variant == "SI, p = 1"].set_index("policy"), csv("table3_paired.csv"), csv("table3_a2.csv")


def test_what_decides_table3_names_only_the_causes_the_numbers_show():
    si, paired, ranking = _decides_inputs()
    power = si.assign(human_power=si.mean_reward)  # the power orders the policies as the reward does
    shuffled = si.assign(human_power=-si.mean_reward)
    changed, unchanged = ranking.assign(ranking_changed=True), ranking.assign(ranking_changed=False)
    same = _with(
        _with(paired, (-0.2, -0.1), "SI, p = 1"), (-0.3, -0.1), "SI, p = 1", "adaptive (closed_loop)"
    )
    fixed = _with(same, (0.05, 0.2), "SI, p = 1", "adaptive (closed_loop)")
    text = report_table3._decides_verdict(power, same, changed)
    assert (
        "the person's power" in text
        and "the reading of eq. 8" in text
        and "not by the identification" in text
    )
    assert "the reading of eq. 8" not in report_table3._decides_verdict(power, same, unchanged)
    assert "the person's power" not in report_table3._decides_verdict(shuffled, same, changed)
    text = report_table3._decides_verdict(power, fixed, changed)
    assert "not by the identification" not in text and "working identification changes" in text
    assert "ranks the policies by the person's power alone" in report_table3._decides_si(power)
    assert "is not the order by the person's mean power" in report_table3._decides_si(shuffled)


def test_table3_paired_reading_depends_on_participation_only_when_the_signs_differ():
    si, paired, _ = _decides_inputs()
    si = si.copy()
    si.loc["adaptive", ["mean_reward_ci_low", "mean_reward_ci_high"]] = (0.0, 0.2)
    si.loc["constant K=100", ["mean_reward_ci_low", "mean_reward_ci_high"]] = (0.1, 0.3)  # they overlap
    differ = _with(_with(paired, (-0.2, -0.1), "SI, p = 1"), (0.05, 0.2), "SI, p = 0.8")
    text = report_table3._decides_paired(differ, si)
    assert "depends on the person's participation" in text and "hide a consistent difference" in text
    agree = _with(differ, (-0.2, -0.01), "SI, p = 0.8")
    assert "depends on" not in report_table3._decides_paired(agree, si)
    undecided = _with(differ, (-0.1, 0.1), "SI, p = 1")
    assert "hide a consistent difference" not in report_table3._decides_paired(undecided, si)
    apart = si.copy()
    apart.loc["constant K=100", ["mean_reward_ci_low", "mean_reward_ci_high"]] = (0.3, 0.4)
    assert "hide a consistent difference" not in report_table3._decides_paired(differ, apart)


def test_mm_reading_leaves_k_min_and_follows_fig12_only_when_the_oracle_does():
    variants = csv("table3_variants.csv")
    eq15 = report.env_defaults()
    oracle = (variants.reading == "mm") & (variants.policy == "oracle (privileged)")

    def mm(at_k_min: tuple[float, float], k_r: tuple[float, float]) -> str:
        v = variants.copy()
        for p, a, k in zip((1.0, 0.8), at_k_min, k_r, strict=True):
            v.loc[oracle & (v.participation == p), ["at_k_min", "mean_robot_stiffness"]] = (a, k)
        mm_rows = v[v.reading == "mm"].set_index(["participation", "policy"])
        return report_table3._decides_mm(mm_rows, eq15, 0.0152)

    text = mm((0.9, 0.4), (12.0, 50.0))
    assert "the oracle leaves K_min part of the time" in text and "Fig. 12's direction" in text
    assert "not Fig. 12's" not in text
    text = mm((1.0, 1.0), (10.0, 10.0))
    assert "still sits at K_min" in text and "not Fig. 12's direction" in text


def test_a2_sweep_says_no_change_when_none():
    ranking = csv("table3_a2.csv").assign(ranking_changed=False)
    assert "changes no ranking" in report_table3._decides_a2(ranking, 2.0)
    a2s = sorted(set(ranking.a2))
    ranking.loc[ranking.a2 == a2s[2], "ranking_changed"] = True
    assert f"changes the ranking between a2 = {a2s[1]:.4g} and {a2s[2]:.4g} (" in report_table3._decides_a2(
        ranking, 2.0
    )


def _ident_cell(behaviour: str, k_h: int, robot: str, estimator: str, ok: bool, err: float) -> dict:
    return {
        "behaviour": behaviour, "k_h": k_h, "robot": robot, "estimator": estimator, "meets_goal": ok,
        "k_err_counted": err, "b_err_counted": 0.1 if ok else 0.4, "k_err_median_late": err / 2,
        "k_drift_memory": 0.0, "k_h_min": float(k_h), "tracking_rms_mm": 10.0,
        "probe_tracking_cost_mm": 1.0, "probe_reward_cost": -0.05,
    }  # fmt: skip


def test_identification_reading_blames_the_law_only_where_a_constant_robot_identifies_the_person():
    cells = [
        _ident_cell("pushes", 100, "10", "closed_loop", True, 0.06),
        _ident_cell("pushes", 100, "adaptive", "closed_loop", False, 3.0),
        _ident_cell("passive", 30, "10", "closed_loop", False, 0.4),
        _ident_cell("passive", 30, "adaptive", "closed_loop", False, 0.4),
        _ident_cell("pushes", 100, "10", "FFRLS", False, 1.5),
    ]
    ident = pd.DataFrame(cells)
    text = report.identification_sentence(ident)
    pushes = text.split("pushes, K_h = 100 N/m, K_r = adaptive")[1].split(");")[0]
    assert "the law moves K_r while the estimate converges" in pushes
    passive = text.split("passive, K_h = 30 N/m, K_r = adaptive")[1].split(")")[0]
    assert "missed too" in passive and "the law moves" not in passive
    assert text.endswith("the probe lowers the reward in every cell.")
    ident.loc[0, "probe_reward_cost"] = 0.01
    assert "in every cell" not in report.identification_sentence(ident)


#: The closed_loop preset's probe band, as the probe-choice table names its default rows.
BAND = "{f_low:g}-{f_high:g} Hz".format(**ESTIMATORS["closed_loop"]["probe"])


def test_probe_choice_comparisons_follow_the_rows():
    t = csv("closed_loop_probe_choice.csv").set_index("variant")

    def sentence(big: float, quiet_bias: float, weak_worst: float) -> str:
        u = t.copy()
        u.loc[f"2 mm, {BAND}", ["k_err_median", "k_err_worst_cell"]] = (0.1, 0.3)
        u.loc[f"4 mm, {BAND}", "k_err_median"] = big
        u.loc["2 mm, no mass column", "k_bias_follower_300"] = -150.0
        u.loc["2 mm, no mass column, noise off", "k_bias_follower_300"] = quiet_bias
        u.loc["2 mm, prior P(0) x 10", ["k_err_median", "k_err_worst_cell"]] = (0.05, weak_worst)
        return report.probe_choice_sentence(u.reset_index())

    text = sentence(0.05, -148.0, 0.8)
    assert (
        "to 4 mm lowers the median error" in text and "not the noise's" in text and "The prior trades" in text
    )
    text = sentence(0.5, -10.0, 0.1)
    assert "to 4 mm raises the median error" in text and "most of the bias is the noise's" in text
    assert "The prior trades" not in text


def _bench() -> pd.DataFrame:
    """bench.csv's shape with issue 23's columns: the committed run's, plus (where that run
    predates them) the row of the Python path and the compiled-physics columns, set here to
    meet every goal; each test then sets the deciding numbers."""
    bench = csv("bench.csv")
    if report_bench.PYTHON_ROW not in set(bench.environment):
        python = bench[bench.environment == "RehabArm-v0"].assign(environment=report_bench.PYTHON_ROW)
        bench = pd.concat([bench, python], ignore_index=True)
    filled = {
        "env_over_compiled": 0.9,
        "batched64_compiled_over_twice_one_core": 0.95,
        "one_core_compiled_sim_s_per_wall_s": 200.0,
        "twice_one_core_compiled_sim_s_per_wall_s": 400.0,
        "batched64_compiled_sim_s_per_wall_s": 380.0,
        "load_before": 0.1,
        "load_after": 1.0,
    }
    for column in ("env_over_raw", "env_over_compiled", "batched64_compiled_over_twice_one_core"):
        filled |= {f"{column}_min": 0.8, f"{column}_max": 1.0}
    return bench.assign(**{k: v for k, v in filled.items() if k not in bench}, env_over_raw=0.97)


def test_bench_goals_met_only_when_the_numbers_reach_them():
    bench = _bench()
    goals = report_bench.BENCH_GOALS
    met = bench.assign(env_over_raw=goals["env_over_raw"], env_over_compiled=goals["env_over_compiled"])
    assert "the goals are met for every compiled RehabArm-v0 row." in report.bench_sentence(met)
    # Reacher-v5 and the Python path are shown, not judged by issue 23's goals
    others = ~bench.environment.isin(report_bench.goal_rows(bench))
    assert set(bench.environment[others]) == {"Reacher-v5", report_bench.PYTHON_ROW}
    low = met.assign(env_over_raw=np.where(others, 0.2, met.env_over_raw))
    assert "the goals are met for every compiled RehabArm-v0 row." in report.bench_sentence(low)
    closed = bench.environment == "RehabArm-v0, estimator closed_loop"
    slow_c = met.assign(env_over_compiled=np.where(closed, 0.84, met.env_over_compiled))
    text = report.bench_sentence(slow_c)
    assert "not met for RehabArm-v0, estimator closed_loop (C)." in text
    assert "0.84 of the compiled C limit (goal ≥ 0.85: not met)" in text
    default = bench.environment == "RehabArm-v0"
    slow_py = met.assign(env_over_raw=np.where(default, 0.94, met.env_over_raw))
    text = report.bench_sentence(slow_py)
    assert "not met for RehabArm-v0 (Python)." in text
    assert "0.94 of Python raw physics (goal ≥ 0.95: not met)" in text
    python = bench.environment == report_bench.PYTHON_ROW
    for value, word in ((0.65, "met"), (0.55, "not met")):
        text = report.bench_sentence(met.assign(env_over_raw=np.where(python, value, met.env_over_raw)))
        assert f"{value:.2f} of Python raw physics (issue 22's floor ≥ 0.6: {word})" in text
    text = report.bench_sentence(met.assign(load_before=0.25, load_after=1.5))
    assert "1-minute load average was 0.25 before the run and 1.50 after it" in text


def test_bench_batched_goals_met_only_when_the_numbers_reach_them():
    bench = _bench()
    for compiled in (0.92, 0.85):
        text = report.bench_batched_sentence(bench.assign(batched64_compiled_over_twice_one_core=compiled))
        part = text.split('`physics="compiled"`')[1].split(")")[0]
        ok = compiled >= 0.9
        assert part.endswith(": met in this run" if ok else ": not met in this run"), text
        assert "rollout" not in text  # the batch's rollout physics is gone
    text = report.bench_batched_sentence(bench.assign(load_before=2.5, load_after=3.0))
    assert "1-minute load average was 2.50 before the run and 3.00 after it" in text


def test_bench_e2e_goal_met_only_when_the_numbers_reach_it():
    bench = _bench()
    assert "(goal ≤ 2 s: met)" in report.bench_e2e_sentence(bench.assign(table3_two_policies_one_seed_s=1.0))
    assert "(goal ≤ 2 s: not met)" in report.bench_e2e_sentence(
        bench.assign(table3_two_policies_one_seed_s=3.0)
    )


def _gallery_constant(ci: dict[str, tuple[float, float]]) -> pd.DataFrame:
    """compare_paired.csv with the gallery's 'constant K = 100 minus the law' intervals set."""
    paired = csv("compare_paired.csv")
    for person, (lo, hi) in ci.items():
        row = (paired.group == f"gallery:{person}") & (paired.policy == "constant K=100")
        row &= (paired.baseline == "adaptive (paper)") & (paired.metric == "mean_reward")
        paired.loc[row & ~paired.passivity_filter.astype(bool), ["ci_low", "ci_high"]] = (lo, hi)
    return paired


def test_people_verdicts_follow_the_paired_intervals():
    people = ["healthy", "flaccid", "spastic", "slacker", "learner", "fatigues", "tremor", "anisotropic"]
    ci = {p: (-0.2, -0.1) for p in people} | {"lateral_deviation": (0.1, 0.2)}  # the law ahead of all but one
    text = report_people.gallery_sentence(_gallery_constant(ci))
    assert (
        f"holds for {', '.join(people)}; the law is behind for lateral_deviation; undecided for none" in text
    )
    text = report_people.gallery_sentence(
        _gallery_constant({p: (-0.1, 0.1) for p in [*people, "lateral_deviation"]})
    )
    assert "holds for none; the law is behind for none" in text
    sens = csv("sensitivity_paired.csv").assign(stops=0, baseline_stops=0)  # the run's stops cleared
    law = (sens.policy == "adaptive") & (sens.metric == "mean_reward")
    ahead = sens.assign(ci_low=np.where(law, 1.0, sens.ci_low))
    assert "in 56, behind in 0 and undecided in 0" in report_people.sensitivity_counts_sentence(ahead)
    behind = sens.assign(ci_low=np.where(law, -2.0, sens.ci_low), ci_high=np.where(law, -1.0, sens.ci_high))
    assert "in 0, behind in 56 and undecided in 0" in report_people.sensitivity_counts_sentence(behind)


def test_sweep_and_session_words_follow_the_numbers():
    sweep = RESULTS / "sweeps" / "participation"
    summary, paired = pd.read_csv(sweep / "summary.csv"), pd.read_csv(sweep / "summary_paired.csv")
    law = paired.policy == "adaptive"
    up = paired.assign(ci_low=np.where(law, 0.1, paired.ci_low), ci_high=np.where(law, 0.2, paired.ci_high))
    assert "adaptive is ahead at p = 0, 0.2, 0.4, 0.6, 0.8, 1;" in report_people.sweep_sentence(summary, up)
    down = paired.assign(
        ci_low=np.where(law, -0.2, paired.ci_low), ci_high=np.where(law, -0.1, paired.ci_high)
    )
    assert "adaptive is behind at p = 0, 0.2, 0.4, 0.6, 0.8, 1;" in report_people.sweep_sentence(
        summary, down
    )
    sessions = csv("sessions_summary.csv")
    falls = sessions.assign(mean_voluntary_effort_change=-0.3)
    assert "slacker person's effort falls by 0.30 N under" in report_people.sessions_sentence(falls)
    rises = sessions.assign(mean_voluntary_effort_change=0.3)
    assert "slacker person's effort rises by 0.30 N under" in report_people.sessions_sentence(rises)
    stays = sessions.assign(mean_voluntary_effort_change=0.01)
    assert "falls" not in report_people.sessions_sentence(stays)


def _learned_ci(paired: pd.DataFrame, policy: str, baseline: str, ci: tuple[float, float]) -> pd.DataFrame:
    row = (paired.policy == policy) & (paired.baseline == baseline)
    out = paired.copy()
    out.loc[row, ["ci_low", "ci_high", "mean_diff"]] = (ci[0], ci[1], sum(ci) / 2)
    return out


def test_learned_policies_beat_only_where_the_paired_interval_is_above_zero():
    paired, summary = csv("compare_paired.csv"), csv("compare.csv")
    ahead = _learned_ci(paired, "SAC", "adaptive (paper)", (0.1, 0.5))
    ahead = _learned_ci(ahead, "SAC", "oracle (privileged)", (-0.01, 0.02))
    plain = report_training.learned_plainly(ahead)
    assert "SAC beats the paper's law in distribution (ahead for" in plain
    assert "SAC beats the paper's law in distribution" in report_training.learned_sentence(summary, ahead)
    assert "does not beat (the interval spans zero) the oracle" in plain
    behind = _learned_ci(ahead, "SAC", "adaptive (paper)", (-0.5, -0.1))
    plain = report_training.learned_plainly(behind)
    assert "SAC beats the paper's law" not in plain and "SAC is behind the paper's law" in plain
    assert "SAC is behind the paper's law in distribution" in report_training.learned_sentence(
        summary, behind
    )
    carried = ahead.assign(
        wins=np.where(ahead.mean_diff > 0, 1, ahead.n), losses=np.where(ahead.mean_diff > 0, 29, 0)
    )
    assert "a few people carry the mean" in report_training.learned_plainly(carried)
    agree = ahead.assign(
        wins=np.where(ahead.mean_diff > 0, ahead.n, 0), losses=np.where(ahead.mean_diff > 0, 0, ahead.n)
    )
    assert "a few people carry the mean" not in report_training.learned_plainly(agree)


def test_budget_beats_the_law_only_within_the_goal_and_with_the_intervals_apart():
    table = pd.concat([csv("train_benchmark_ppo.csv"), csv("train_benchmark_sac.csv")], ignore_index=True)
    good = table.assign(
        wall_s=10.0, paired_ci_low=0.1, paired_ci_high=0.3, reward_ci_low=-0.2, law_ci_high=-0.4
    )  # fmt: skip
    text = report_training.budget_sentence(good)
    assert (
        "PPO beats the paper's law" in text
        and "within the 30 s goal" in text
        and "| yes |" in (report_training.budget_markdown(good))
    )
    slow = good.assign(wall_s=100.0)
    assert "PPO does not beat the paper's law within 30 s" in report_training.budget_sentence(slow)
    paired_zero = good.assign(paired_ci_low=-0.01)
    assert "beats the paper's law (" not in report_training.budget_sentence(paired_zero)
    overlap = good.assign(reward_ci_low=-0.5)
    assert "not beating" in report_training.budget_sentence(overlap)
    assert "| yes |" not in report_training.budget_markdown(overlap)


def test_regret_goal_met_only_as_the_table_says():
    runs, summary = csv("optimum_runs.csv"), csv("regret.csv")
    sac = summary.policy == "SAC"
    met, missed = summary.assign(goal_met=np.where(sac, True, False)), summary.assign(goal_met=False)
    assert re.search(
        r"SAC [\d.]+ \([\d.]+ % of the law's [\d.]+: met\)", report_optimum.outcome_sentence(runs, met)
    )
    assert re.search(
        r"SAC [\d.]+ \([\d.]+ % of the law's [\d.]+: not met\)", report_optimum.outcome_sentence(runs, missed)
    )
    assert re.search(r"\| SAC \|.*\| met \|", report_optimum.regret_markdown(met))
    assert not re.search(r"\| SAC \|.*\| met \|", report_optimum.regret_markdown(missed))
    none = summary.assign(beats_optimum=0)
    assert "No policy scored above" in report_optimum.outcome_sentence(runs, none)
    above = summary.assign(beats_optimum=np.where(sac, 2, 0))
    assert "A policy scored above the planner's optimum for: SAC (2 of" in report_optimum.outcome_sentence(
        runs, above
    )


# ------------------------------ the paragraphs that were typed by hand, now generated
# README's findings and the pages' protocols and readings (experiments/reporting/prose.py and
# the topical modules): tests/test_results.py checks that every block equals what these
# functions give from results/; here each comparison word flips with the numbers it reads.
def test_table2_finding_words_follow_the_numbers():
    committed = report_prose.table2_finding(csv("table2.csv"))
    assert committed.startswith("errors of the paper's order (1-4 N/m on a 50 N/m band)")
    ls_first = report_prose.table2_finding(_t2_with({"FFRLS": 3.0, "RLS": 2.0, "LS": 1.0}))
    ffrls_first = report_prose.table2_finding(_t2_with({"FFRLS": 1.0, "RLS": 2.0, "LS": 3.0}))
    assert "but for a constant stiffness LS beats FFRLS" in ls_first and "FFRLS beats LS" in ffrls_first
    assert "LS beats FFRLS" not in ffrls_first
    far = report_prose.table2_finding(_t2_with({"FFRLS": 40.0, "RLS": 2.0, "LS": 1.0}))
    assert far.startswith("errors not of the paper's order (1-40 N/m")  # beyond 10x the paper's 2.07
    steps = _t2_with({"FFRLS": 1.0, "LS": 2.0, "RLS": 3.0}, "step", "tracking_rms")
    both = _t2_with({"FFRLS": 1.0, "LS": 2.0, "RLS": 3.0}, "ramp", "tracking_rms")
    both.loc[:, "tracking_rms"] = np.where(
        (both.scenario == "step") & (both.estimator == "FFRLS"), 0.5, both.tracking_rms
    )
    assert "FFRLS wins when the stiffness steps, not when it ramps" in report_prose.table2_finding(steps)
    assert "FFRLS wins when the stiffness steps and when it ramps" in report_prose.table2_finding(both)
    never = _t2_with({"FFRLS": 99.0}, "step", "tracking_rms")
    assert "FFRLS wins neither when the stiffness steps nor" in report_prose.table2_finding(never)
    still = _t2_with({"FFRLS": 10.0}, "hold", "hold_max_trace_p")  # trace(P) below 100 P(0)
    assert report_prose.table2_finding(still).endswith("eq. 7 does not wind up when the limb is still.")
    assert committed.endswith("eq. 7 winds up when the limb is still.")


def test_table2_agreement_words_follow_the_numbers():
    lost = report_prose.table2_agrees(_t2_with({"FFRLS": 3.0, "RLS": 1.5, "LS": 1.0}))
    assert "is **not** reproduced" in lost and "LS and RLS average more data and are 2-3× more" in lost
    assert "That is what estimation theory predicts" in lost
    one = report_prose.table2_agrees(_t2_with({"FFRLS": 3.0, "RLS": 4.0, "LS": 1.0}))
    assert "LS averages more data and is 3× more accurate" in one
    kept = report_prose.table2_agrees(_t2_with({"FFRLS": 1.0, "RLS": 1.5, "LS": 2.0}))
    assert "(FFRLS best) is reproduced" in kept and "**not**" not in kept and "theory" not in kept
    early = _t2_with({"FFRLS": 1.0, "LS": 2.0, "RLS": 2.0}, column="convergence_time")
    assert "which converges (1.0 s against 2.0 s)" in report_prose.table2_agrees(early)
    late = _t2_with({"FFRLS": 6.0, "LS": 2.0, "RLS": 3.0}, column="convergence_time")
    assert "which also converges later (6.0 s against 2.0 s)" in report_prose.table2_agrees(late)
    quiet = report_prose.table2_agrees(_t2_with({"FFRLS-20ms": 4.0}))
    assert "mostly noise" not in quiet and "RMS error is 4.0 N/m" in quiet
    assert "mostly noise" in report_prose.table2_agrees(_t2_with({"FFRLS-20ms": 100.0}))


def test_admittance_choice_names_what_oscillates_and_what_is_steadiest():
    stab = csv("admittance_stability.csv")
    light = (stab.admittance_mass == 2) & (stab.admittance_damping == 20)
    text = report_prose.stability_choice(stab.assign(force_oscillation=np.where(light, 5.0, 0.1)))
    assert "With M_r = 2 kg, B_r = 20 N s/m the admittance loop" in text and "oscillates;" in text
    calm = report_prose.stability_choice(stab.assign(force_oscillation=np.where(light, 0.2, 0.1)))
    assert "oscillate" not in calm  # no admittance ten times worse than every other
    mid = (stab.admittance_mass == 2) & (stab.admittance_damping == 50)
    other = report_prose.stability_choice(stab.assign(force_oscillation=np.where(mid, 0.1, 0.3)))
    assert "M_r = 2 kg, B_r = 50 N s/m has the smallest" in other
    assert "These are the defaults" not in other and "The defaults are M_r = 5 kg, B_r = 50 N s/m" in other
    steady = report_prose.stability_choice(
        stab.assign(force_oscillation=np.where(stab.admittance_mass == 5, 0.1, 0.3))
    )
    assert "M_r = 5 kg, B_r = 50 N s/m has the smallest" in steady and "These are the defaults" in steady


def test_table3_reading_says_reproduced_only_with_the_headline():
    t3 = csv("table3.csv")
    ahead = report_prose.table3_reading(t3, _law_paired((0.01, 0.2)))
    assert "(0.85 against 0.015) is reproduced" in ahead
    for ci in ((-0.2, -0.01), (-0.1, 0.1)):
        assert "(0.85 against 0.015) is not reproduced" in report_prose.table3_reading(t3, _law_paired(ci))


def test_the_kmax_row_scores_highest_only_when_it_does():
    t3 = csv("table3.csv")
    assert "the second scores highest of its rows" in report_prose.table3_kmax_row(t3)
    row = (t3.source == "simulation") & (t3.policy == "constant K=100")
    beaten = report_prose.table3_kmax_row(t3.assign(mean_reward=np.where(row, 9.0, t3.mean_reward)))
    assert "highest" not in beaten and "below constant K=100 (9.00)" in beaten


def test_k_min_finding_only_where_the_prediction_is_confirmed():
    t3, eq15 = _t3_at_k_min(1.0, 0.5), report.env_defaults()
    holds = report.kmin_facts(t3, _oracle_at_k_min(1.0, 0.0), eq15)["holds"]
    fails = report.kmin_facts(t3, _oracle_at_k_min(1.0, 1.0), eq15)["holds"]
    assert holds and not fails
    assert (
        report_prose.kmin_finding(holds, 3.07)
        == "Eq. 15 in SI units asks for K_min for every K_h above 3.07 N/m"
    )
    assert report_prose.kmin_finding(fails, 3.07).endswith("is not confirmed by the oracle's runs")


def _closed_loop_inputs() -> tuple[pd.DataFrame, pd.DataFrame, dict[str, float]]:
    sim = csv("table3.csv").query("source == 'simulation'").set_index("policy")
    return (
        csv("closed_loop_identification_summary.csv"),
        sim,
        {"amplitude": 0.002, "f_low": 0.8, "f_high": 2.0},
    )


def test_closed_loop_finding_follows_the_cells_and_the_oracle():
    ident, sim, probe = _closed_loop_inputs()
    sim.loc["oracle (privileged)", "at_k_min"] = 1.0
    sim.loc["adaptive (closed_loop)", "at_k_min"] = 0.95
    text = report_prose.closed_loop_finding(ident, "HEADLINE", sim, probe)
    assert text.startswith("A small known probe of the robot's reference (2 mm RMS, 0.8-2 Hz)")
    assert "instrumental variables fix that: HEADLINE." in text and text.endswith("at K_min.")
    sim.loc["adaptive (closed_loop)", "at_k_min"] = 0.5
    text = report_prose.closed_loop_finding(ident, "HEADLINE", sim, probe)
    assert "does not sit where eq. 15 puts it (at K_min 50% of the time" in text
    missed = ident.assign(k_err_counted=np.where(ident.estimator == "closed_loop", 1.0, ident.k_err_counted))
    assert "do not fix that" in report_prose.closed_loop_finding(missed, "HEADLINE", sim, probe)


def test_probe_choice_words_follow_the_rows():
    choice, config = (
        csv("closed_loop_probe_choice.csv"),
        {"people": [["follower", 30.0]], "robot": ["10"], "seeds": 2},
    )
    probe = {"amplitude": 0.002, "f_low": 0.8, "f_high": 2.0}
    t = choice.set_index("variant")

    def text(median: float, worst: float, reward: float, tracking: float) -> str:
        u = t.copy()
        u.loc["2 mm, 0.8-2 Hz", ["k_err_median", "k_err_worst_cell", "mean_reward", "tracking_rms_mm"]] = (
            0.1, 0.3, 0.0, 5.0
        )  # fmt: skip
        u.loc["2 mm, 1-2.2 Hz", ["k_err_median", "k_err_worst_cell", "mean_reward", "tracking_rms_mm"]] = (
            median, worst, reward, tracking
        )  # fmt: skip
        return report_prose.probe_choice_protocol(u.reset_index(), config, probe)

    better = text(0.05, 0.2, -0.1, 6.0)
    assert "1-2.2 Hz identifies somewhat better than the default (median and worst cell)" in better
    assert "at a larger probe cost" in better and "chosen for the loop's safety" in better
    assert "on the median, not on the worst cell" in text(0.05, 0.4, -0.1, 6.0)
    worse = text(0.2, 0.4, 0.1, 4.0)
    assert "does not identify better" in worse and "at no larger probe cost" in worse
    assert "at a larger probe cost" not in worse


def test_shipped_training_time_in_words():
    assert report_training.training_time([78.5, 107.7]) == "in one to two minutes"
    assert report_training.training_time([130.0, 170.0]) == "in two to three minutes"
    assert report_training.training_time([20.0, 50.0]) == "in under one minute"


def test_the_paper_bound_cannot_fail_only_when_every_run_meets_it():
    check = csv("variable_impedance_check.csv").assign(within_paper_bound=True)
    assert "cannot fail here: it is met by every run below" in report_prose.variable_check_protocol(check)
    failing = check.copy()
    failing.loc[failing.index[0], "within_paper_bound"] = False
    text = report_prose.variable_check_protocol(failing)
    assert "cannot fail" not in text and "is met by 9 of 10 runs below" in text


def test_the_check_confirms_stiff_impedances_only_where_the_right_prediction_fits():
    check = csv("variable_impedance_check.csv")
    right = check.expected.astype(bool)
    stiff = right & (check.simulated_stiffness == "constant 400 N/m")
    both = check.assign(fits=np.where(right, True, check.fits))
    text = report_prose.variable_check_right(both)
    assert (
        "and the right prediction fits there too: the check confirms compliant impedances and stiff ones."
        in text
    )
    misses = check.assign(fits=np.where(stiff, False, np.where(right, True, check.fits)))
    text = report_prose.variable_check_right(misses)
    assert "so even the right prediction misses the tolerance there" in text and text.endswith(
        ", not stiff ones."
    )
    compliant = right & ~stiff & (check.admittance == "light B_r")
    none = misses.assign(fits=np.where(compliant, False, misses.fits))
    assert "the check confirms not every compliant impedance" in report_prose.variable_check_right(none)


def _advantage_set(sens: pd.DataFrame, behaviour: str, values: dict[float, float]) -> pd.DataFrame:
    """sensitivity.csv with the law's reward in ``behaviour``'s cells set to constant K = 100's
    plus ``values[K_h]`` (so the map's mean difference there is that value)."""
    out = sens.copy()
    base = (
        out[(out.behaviour == behaviour) & (out.policy == "constant K=100")]
        .set_index(["human_stiffness", "seed"])
        .mean_reward
    )
    law = (out.behaviour == behaviour) & (out.policy == "adaptive")
    keys = list(zip(out.loc[law, "human_stiffness"], out.loc[law, "seed"], strict=True))
    out.loc[law, "mean_reward"] = [base[k] + values[k[0]] for k in keys]
    return out


def test_sensitivity_reading_follows_the_signs_of_the_map():
    sens = csv("sensitivity.csv").assign(safety_stops=0.0)  # the committed run's stops cleared
    ks = sorted(set(sens.human_stiffness))
    text = report_prose.sensitivity_behaviours(sens)
    assert "where the person lags the plan (K_h ≥ 3 N/m, up to +0.5)" in text
    assert "with a soft passive limb (K_h ≤ 30 N/m)" in text and "with a person who pushes." in text
    assert "the differences are small (< 0.03)" in text and "the oracle is best in every cell" in text
    late = _advantage_set(sens, "lagging", {k: (0.2 if k >= 100 else -0.1) for k in ks})
    assert (
        "where the person lags the plan (K_h ≥ 100 N/m, up to +0.2)"
        in report_prose.sensitivity_behaviours(late)
    )
    mixed = report_prose.sensitivity_behaviours(
        _advantage_set(sens, "lagging", {k: (-1) ** i for i, k in enumerate(ks)})
    )
    assert "lags the plan" not in mixed and "for lagging it ranges from −1.00 to +1.00" in mixed
    helps = report_prose.sensitivity_behaviours(_advantage_set(sens, "effort", dict.fromkeys(ks, 0.1)))
    assert (
        "is positive where the person lags the plan (K_h ≥ 3 N/m, up to +0.5), with a soft passive limb"
        in helps
    )
    assert (
        helps.count("with a person who pushes") == 1
        and re.search(r"and with a stiffer passive limb \(down to −\d+\.\d\)\.", helps) is not None
    )
    spread = report_prose.sensitivity_behaviours(_advantage_set(sens, "follower", dict.fromkeys(ks, 0.2)))
    assert "small" not in spread and "For a follower the differences reach 0.20" in spread
    follower = (sens.behaviour == "follower") & (sens.policy == "constant K=100")
    beaten = report_prose.sensitivity_behaviours(
        sens.assign(mean_reward=np.where(follower, 9.0, sens.mean_reward))
    )
    assert "the oracle is best in 0 of 7 cells" in beaten


def test_comparison_says_level_with_the_oracle_only_when_the_oracle_sits_at_k_min():
    runs, config = csv("compare_runs.csv"), {"best_constant": 10.0, "training_people": 20}
    both = report_training.compare_oracle_sentence(runs, config, 10.0)
    assert (
        both.startswith("In this simulation the oracle sits at K_min = 10 N/m (")
        and '"close to K_min' in both
    )
    other = report_training.compare_oracle_sentence(runs, config | {"best_constant": 30.0}, 10.0)
    assert "the best constant on the training people is K = 30 N/m." in other and "close to" not in other
    oracle = runs.policy == "oracle (privileged)"
    off = report_training.compare_oracle_sentence(
        runs.assign(at_k_min=np.where(oracle, 0.5, 1.0)), config, 10.0
    )
    assert "sits at K_min = 10 N/m only 50% of the time" in off and "close to" not in off


def test_optimum_says_a_fraction_only_where_the_ablation_shows_it():
    runs, config, ablation = (
        csv("optimum_runs.csv"),
        json.loads((RESULTS / "optimum_runs.meta.json").read_text())["config"],
        csv("optimum_ablation.csv"),
    )
    assert "the search finds a fraction of the gain" in report_optimum.optimum_protocol(
        runs, config, ablation
    )
    episode = (ablation.variant == "credit episode") & (ablation.budget == "default")
    more = ablation.assign(gain=np.where(episode, 9.0, ablation.gain))
    text = report_optimum.optimum_protocol(runs, config, more)
    assert "the search does not find less of the gain" in text and "a fraction" not in text


def test_bench_says_more_of_its_physics_only_when_it_keeps_more():
    bench = csv("bench.csv")
    reacher = bench.environment == "Reacher-v5"
    assert "keeps more of its physics" in report_bench.bench_versus_reacher(
        bench.assign(env_over_raw=np.where(reacher, 0.1, 0.7))
    )
    assert "keeps less of its physics" in report_bench.bench_versus_reacher(
        bench.assign(env_over_raw=np.where(reacher, 0.9, 0.7))
    )


# ---------------------------------- constants typed in hand-written paragraphs
# What stays typed by hand is a constant of the method or a design parameter; each test
# compares the paragraph's number with the code's constant it names. Readings of results/
# are generated blocks instead (above, and tests/test_results.py).
# (lazy: an empty block, its markers on consecutive lines, ends at its own closing marker, not at
# the same name's in a later page)
BLOCK = re.compile(r"<!-- (\w+) -->\n(?:.*?\n)??[ \t]*<!-- /\1 -->", re.S)
FENCE = re.compile(r"^[ \t]*```.*?^[ \t]*```", re.S | re.M)  # fenced code, fences at line starts
CODE = re.compile(r"`[^`]*`")
#: References that hold digits but are no numbers: equations, figures, tables, sections.
REF = re.compile(r"(?:[Ee]qs?\.|Figs?\.|Table|§|section)\s?\d+(?:\.\d+)*(?:[-–]\d+)?")
#: Citations: an author (or et al.) and a year.
YEAR = re.compile(r"(?:[A-Z][a-z]+|et al\.)(?:,| (?:&|and) [A-Z][a-z]+)*,? (?:19|20)\d\d\b")
TOKEN = re.compile(r"(?<![\w.])\d+\.\d+\.\d+|(?<![\w.])[+−-]?\d+(?:\.\d+)?(?:e[+−-]?\d+)?(?:-\d+(?:\.\d+)?)?")


def _prose() -> str:
    """README and the docs pages without their code blocks, each generated block replaced by
    ``<name>``."""
    text = "\n\n".join(FENCE.sub("\n\n", page.read_text()) for page in report_pages.block_pages(ROOT))
    return BLOCK.sub(lambda m: f"<{m.group(1)}>", text)


def paragraph(start: str) -> str:
    """The paragraph (or list item) of README or a docs page that begins with ``start``, on
    one line."""
    text = _prose()
    assert text.count(start) == 1, f"the pages have {text.count(start)} paragraphs starting {start!r}"
    rest = text[text.index(start) :]
    end = re.search(r"\n(?:[ \t]*\n|[ \t]*- |[ \t]*\d+\. )", rest)
    return re.sub(r"\s+", " ", rest[: end.start() if end else None]).strip()


def numbers(text: str) -> list[str]:
    """Every number of a paragraph, in order (a range such as 1-4 is one), without code,
    citations, references and generated blocks; the minus sign normalised to '-'."""
    for pattern in (CODE, YEAR, REF, re.compile(r"<\w+>")):
        text = pattern.sub(" ", text)
    return [m.group(0).replace("−", "-") for m in TOKEN.finditer(text)]


def f(x: float, digits: int = 1, sign: bool = False) -> str:
    return f"{x:{'+' if sign else ''}.{digits}f}"


def sci(x: float) -> str:
    """1.7e7 as README writes it."""
    mantissa, exponent = f"{x:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def test_the_number_extractor_reads_what_a_reader_reads():
    assert numbers("errors (1-4 N/m on a 50 N/m band) of eq. 7 and Table 2, §3.2 (Tsuji et al. 1995)") == [
        "1-4",
        "50",
    ]
    assert numbers("−0.49, +0.5, 1.7e7 and `code 3` MuJoCo 4.0.1; a1 = 10") == [
        "-0.49",
        "+0.5",
        "1.7e7",
        "4.0.1",
        "10",
    ]
    assert numbers("K_min above <kmin_finding> and 3 N") == ["3"]  # a generated block is no typed number


def test_the_site_renders_a_block_inside_its_paragraph():
    page = (
        "- a bullet:\n  <!-- x -->\n  generated\n  <!-- /x -->, and more\n\n<!-- t -->\n| a |\n<!-- /t -->\n"
    )
    assert report_pages.without_markers(page) == "- a bullet:\n  generated, and more\n\n| a |\n"
    filled = report_pages.fill_blocks(page, {"x": "new\ntwo", "t": "| b |"})
    assert filled.startswith("- a bullet:\n  <!-- x -->\n  new\n  two\n  <!-- /x -->, and more")
    assert report_pages.page_blocks(filled) == {"x": ["new\ntwo"], "t": ["| b |"]}


def _table2() -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    t2 = csv("table2.csv")
    sim = t2[t2.source == "simulation"]
    paper = sim[sim.scenario == "paper"].set_index("estimator")
    return t2, sim, paper


def _scenario_bullets(t2: pd.DataFrame) -> dict[str, str]:
    """The generated bullets of the Table 2 page, by scenario name (``*Step*`` -> ``Step``)."""
    lines = report_pages.table2_scenarios_bullets(t2).splitlines()
    return {line.split("*")[1]: line for line in lines}


def test_table2_scenario_bullets_number_what_the_csv_holds():
    t2, sim, _ = _table2()
    s = {k: g.set_index("estimator") for k, g in sim.groupby("scenario")}
    step, ramp, hold = s["step"].tracking_rms, s["ramp"].tracking_rms, s["hold"]
    bullets = _scenario_bullets(t2)
    assert numbers(bullets["Step"]) == [
        f(step["FFRLS"]),
        f(step["LS"]),
        f(step["RLS"]),
        "1",
        f(step["FFRLS-robust"]),
    ]  # 1 s: the robust preset's memory
    text = bullets["Ramp"]
    assert numbers(text) == [
        "0.2",
        f(s["ramp"].bias["FFRLS"], sign=True),
        "3",
        f(ramp["FFRLS"]),
        f(ramp["LS"]),
        f(ramp["RLS"]),
        "20",
        f(ramp["FFRLS-robust"]),
    ]  # 0.2 s memory, t >= 3 s window, 20 samples of memory
    text = bullets["Hold"]
    trace = hold.hold_max_trace_p
    assert numbers(text) == [
        sci(trace["FFRLS"]),
        "5",
        sci(trace["FFRLS-20ms"]),
        sci(trace["FFRLS-robust"]),
        "1e5",
        "5",
        "1",
    ]  # 5 s hold, the robust preset's trace bound 1e5
    bias = {k: s[k].bias for k in ("closed_loop_k10", "closed_loop_k400")}
    pairs = [f(bias[k][e]) for e in ("LS", "RLS", "FFRLS") for k in bias]
    assert numbers(bullets["Closed loop"]) == ["10", "400", "1", *pairs]


def test_table2_scenario_words_follow_the_numbers():
    committed = _scenario_bullets(csv("table2.csv"))
    assert "FFRLS tracks" in committed["Step"] and "expectation fails" in committed["Ramp"]
    assert "winds up:" in committed["Hold"] and "stays under its bound" in committed["Hold"]
    assert "errors < 1 N/m" in committed["Hold"] and "within about 1 N/m" in committed["Closed loop"]
    slow = _t2_with({"FFRLS": 30.0, "LS": 20.0, "RLS": 25.0}, "step", "tracking_rms")
    step = _scenario_bullets(slow)["Step"]
    assert "does not track better" in step and "FFRLS tracks" not in step
    ramp = _t2_with({"FFRLS": 1.0, "LS": 11.0, "RLS": 10.0, "FFRLS-robust": 3.0}, "ramp", "tracking_rms")
    text = _scenario_bullets(ramp)["Ramp"]
    assert "expectation holds" in text and "collinear" not in text and "worse than" not in text
    assert "The best tracker is FFRLS (1.0 N/m)" in text and "robust preset tracks best" not in text
    calm = _t2_with({"FFRLS": 50.0, "FFRLS-robust": 2e5}, "hold", "hold_max_trace_p")
    calm = calm.assign(hold_max_error=np.where(calm.scenario == "hold", 2.5, calm.hold_max_error))
    text = _scenario_bullets(calm)["Hold"]
    assert "does not wind up" in text and "exceeds its bound" in text and "errors up to 2.5 N/m" in text
    apart = _t2_with({"LS": 3.0}, "closed_loop_k400", "bias")
    text = _scenario_bullets(apart)["Closed loop"]
    _, sim, _ = _table2()
    k10 = sim[(sim.scenario == "closed_loop_k10") & (sim.estimator == "LS")].bias.item()
    assert "the bias depends" in text and f"by up to {3.0 - k10:.1f} N/m" in text  # LS's spread
    assert "within about" not in text


def test_readme_gallery_count():
    from rehab_env.human import gallery

    assert "a gallery of nine named people" in paragraph("- The person reacts:") and len(gallery()) == 9


def test_held_out_people_counts_are_the_shipped_set():
    people = json.loads((ROOT / "experiments" / "data" / "heldout_humans.json").read_text())
    groups = pd.Series([p["group"] for p in people]).value_counts()
    text = paragraph("**Held-out people**")
    assert numbers(text)[:2] == [str(groups["in_distribution"]), str(groups.drop("in_distribution").iloc[0])]
    assert groups.drop("in_distribution").nunique() == 1 and len(groups) == 4  # "three ... groups of 10"


def test_readme_passivity_constants():
    from rehab_env.env import RehabArmEnv

    env = RehabArmEnv(passivity_filter=True)
    alpha = 0.9 * env.chain_config.admittance_damping / env.chain_config.admittance_mass
    steps = math.ceil(math.log(env.k_max / env.k_min) / (2 * alpha * env.control_dt))
    env.close()
    text = paragraph("**Safe stiffness changes**")
    assert numbers(text)[2:7] == [
        "0.9",
        f"{alpha:g}",
        f"{env.k_min:g}",
        f"{env.k_max:g}",
        f"{steps * env.control_dt:.2f}",
    ]


def test_regret_goal_is_the_codes():
    from experiments.evaluation.optimum import GOAL

    assert numbers(paragraph("The goal set for the learned policies")) == [f"{GOAL * 100:g}"]


def test_probe_mass_term_is_the_probes_band():
    from controllers.probe import ProbeConfig
    from experiments.paper.identification import MASS

    probe = ProbeConfig()
    low, high = (MASS * (2 * math.pi * f) ** 2 for f in (probe.f_low, probe.f_high))
    assert f"M ω² is {low:.0f}-{high:.0f} N/m" in paragraph("3. **Recursive instrumental variables")


def test_bench_goals_are_the_codes():
    goals = report_bench.BENCH_GOALS
    single = paragraph("**Single environment.**")
    assert f"at least {goals['env_over_raw']:g} of the Python raw-physics figure" in single
    assert f"{goals['env_over_compiled']:g} of the compiled C limit" in single
    assert f"floor of {goals['env_over_raw_floor']:g}" in single
    batched = paragraph("**Batched arms.**")
    assert f"keep at least {goals['batched64_compiled_over_twice_one_core']:g} of twice" in batched
    assert "batched64_rollout_over_raw" not in goals


def test_bench_shares_are_never_rounded_onto_the_other_side_of_their_goal():
    for value, goal in ((0.7996, 0.8), (0.8, 0.8), (0.94999, 0.95), (0.8512, 0.85), (0.5, 0.6)):
        assert (float(report_bench.share(value, goal)) >= goal) == (value >= goal)
    assert report_bench.share(0.8512, 0.85) == "0.85"  # two decimals where they are on the right side
    text = report.bench_batched_sentence(_bench().assign(batched64_compiled_over_twice_one_core=0.8996))
    assert "0.8996 of twice the single-core compiled limit" in text and "0.9: not met in this run" in text
