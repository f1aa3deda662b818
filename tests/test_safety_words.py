"""The safety pages' words follow their numbers: each reading fed tables built to flip it."""

import pandas as pd
import pytest

from controllers.safety import SafetyLimits
from experiments.reporting import safety as words


def test_the_limits_table_is_the_codes_defaults():
    text = words.limits_table()
    d = SafetyLimits()
    assert f"‖F_h‖ <= {d.max_force:g} N" in text and f"‖V‖ <= {d.max_speed:g} m/s" in text
    assert "0.01 m <= ‖x‖ <= 0.79 m" in text  # 0.4 + 0.4 m links, 1 cm margin
    tight = words.limits_table(SafetyLimits(max_force=12.0, joint_limits=(-1.0, 1.0, 0.1, 2.9)))
    assert "‖F_h‖ <= 12 N" in tight and "-1 <= q1 <= 1 rad" in tight


def _runs(diffs: list[float]) -> pd.DataFrame:
    rows = []
    for i, d in enumerate(diffs):
        rows.append({"suite": "heldout", "unit": f"u{i}", "policy": words.ORACLE, "mean_reward": 0.5})
        rows.append({"suite": "heldout", "unit": f"u{i}", "policy": words.LAW_CL, "mean_reward": 0.5 + d})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("diffs, word", [([-0.010, -0.012, -0.011], "on every suite"),
                                         ([-0.05, -0.06, -0.055], "on 0 of 1 suites")])  # fmt: skip
def test_the_closed_loop_fed_law_is_within_the_goal_only_where_its_mean_is(diffs, word):
    text = words.closed_loop_law_reading(_runs(diffs), goal=0.02)
    assert word in text
    assert ("(within)" in text) == (word == "on every suite")


def _fuzz(tmp_path, agree: int, caused: int) -> None:
    pd.DataFrame([{"policy": "all", "estimator": "all", "probe": "all", "episodes": 4, "crossed": 1,
                   "flagged": 1, "agree": agree, "probe_caused": caused}]).to_csv(
        tmp_path / "safety_fuzz_summary.csv", index=False)  # fmt: skip
    cause = "probe" if caused else "schedule"
    pairs = [{"policy": "adaptive:closed_loop", "task": "circle", "cause": cause}]
    pd.DataFrame(pairs).to_csv(tmp_path / "safety_fuzz_probe_pairs.csv", index=False)
    table = [{"person": p, "task": "circle", "policy": pol, "estimator": "closed_loop", "probe": probe,
              "peak_force": 5.0, "peak_speed": 0.1}
             for p in ("a", "b") for pol, probe in (("constant:10", "on"),
                                                    ("constant:10", "off"))]  # fmt: skip
    pd.DataFrame(table).to_csv(tmp_path / "safety_fuzz.csv", index=False)


@pytest.mark.parametrize("agree, caused", [(4, 0), (3, 0), (4, 1)])
def test_the_fuzz_reading_says_exactly_and_none_only_when_the_counts_do(tmp_path, agree, caused):
    _fuzz(tmp_path, agree, caused)
    text = words.fuzz_reading(tmp_path)
    assert ("flags exactly the episodes" in text) == (agree == 4)
    assert "criterion is not met" in text  # one pair: the probe-on twin crosses, the probe-less one not
    assert ("the same stiffness schedule replayed without the probe crosses it too" in text) == (caused == 0)
    assert ("the excitation itself did it" in text) == (caused == 1)
