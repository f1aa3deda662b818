"""The score card's figure: a legend and a labelled diagonal on every panel; no regret row
(a blank half) when the optimum did not run."""

from pathlib import Path

import pandas as pd
import pytest

from experiments.evaluation import scorecard as sc
from experiments.io import plt

CARD = Path(__file__).resolve().parents[1] / "results" / "scorecard"


@pytest.mark.parametrize("with_optimum", [True, False])
def test_every_panel_has_a_legend_and_the_regret_row_needs_the_optimum(with_optimum):
    runs, summary = pd.read_csv(CARD / "scorecard_runs.csv"), pd.read_csv(CARD / "scorecard.csv")
    if not with_optimum:
        summary = summary[summary.metric != "regret"]
    fig = sc.plot(runs, summary)
    try:
        rows = {round(ax.get_position().y0, 3) for ax in fig.axes}
        rewards = {sc.split_suite(s)[1] for s in runs.suite}  # a row (pair) per reward
        assert len(rows) == (2 if with_optimum else 1) * len(rewards)
        scatter = [ax for ax in fig.axes if ax.get_title().endswith("per episode")]
        assert len(scatter) == runs.suite.nunique()
        for ax in scatter:
            legend = ax.get_legend()
            assert legend is not None, ax.get_title()
            labels = [t.get_text() for t in legend.get_texts()]
            assert "equal to the law" in labels
            suite = ax.get_title().removesuffix(": per episode")
            stopped = "safety_stops" in runs and runs[runs.suite == suite].safety_stops.fillna(0).any()
            assert ("stopped by the safety monitor" in labels) == bool(stopped)
            assert len(labels) == runs.policy.nunique() + bool(stopped)  # the law: the x axis
            notes = {t.get_text() for t in ax.texts}
            assert {"ahead of the law", "behind the law"} <= notes
        assert all(ax.get_title() for ax in fig.axes)  # every panel says what it shows
    finally:
        plt.close(fig)


def test_a_suite_without_the_optimum_says_so_instead_of_a_blank_panel():
    runs, summary = pd.read_csv(CARD / "scorecard_runs.csv"), pd.read_csv(CARD / "scorecard.csv")
    first = runs.suite.iloc[0]
    summary = summary[(summary.metric != "regret") | (summary.suite != first)]  # no optimum there
    fig = sc.plot(runs, summary)
    try:
        panel = next(ax for ax in fig.axes if ax.get_title() == f"{first}: regret (optimum - policy)")
        assert any("no optimum" in t.get_text() for t in panel.texts)
    finally:
        plt.close(fig)


def test_the_printed_header_says_how_much_of_each_suite_ran():
    full = len(sc.suites_mod.episodes("heldout", sc.suites_mod.get_suite("heldout").largest()))
    assert sc.what_ran("heldout", 4) == f"the first 4 of its {full} episodes"
    assert sc.what_ran("heldout", full) == f"all {full} episodes"
    assert sc.what_ran("ood", 2).endswith("(the first of each group)")
