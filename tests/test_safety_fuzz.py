"""The safety fuzz (experiments/evaluation/safety.py): the monitor flags an episode exactly
when the plant, read at the control rate with the monitor off, crosses a limit (the same
first limit at the same control step); the 100 Hz twin is the 10 Hz env's physics bit for
bit; the probe-pair reading is right on a table built by hand and on a real pair; and no
episode with the gated probe under a constant K_r crosses a limit that its probe-less twin
does not (the law's pairs, where the schedule differs, are in the replay test)."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from controllers.safety import LIMITS, SafetyLimits
from experiments.cli import build_parser
from experiments.evaluation import heldout, suites
from experiments.evaluation import safety as fuzz
from rehab_env.human import DISTRIBUTIONS, gallery

PEOPLE = fuzz.grid_people()


def run_cases(cases: list[fuzz.Case], limits: SafetyLimits = fuzz.DEFAULT_LIMITS) -> pd.DataFrame:
    return pd.DataFrame([fuzz.fuzz_episode(c, PEOPLE[c.person], limits) for c in cases])


def assert_flagged_iff_crossed(table: pd.DataFrame) -> None:
    """Every episode: flagged iff crossed, the same first limit at the same control step (s),
    the same value to rounding, and the twin identical with the 10 Hz env."""
    assert table.twin_identical.all(), table[~table.twin_identical][fuzz.PAIR_KEYS + ["probe"]]
    assert (table.flagged == table.crossed).all()
    both = table[table.flagged]
    assert (both.limit == both.crossed_limit).all()
    assert (both.stop_time == both.crossed_time).all()
    np.testing.assert_allclose(both.stop_value, both.crossed_value, rtol=1e-12)
    assert table.agree.all()
    # a stopped episode ends at the end of the action period of its crossing (10 Hz steps)
    assert (both.steps == np.ceil(np.round(both.stop_time * 10, 9)).astype(int)).all()
    assert (table[~table.flagged].steps == 100).all()


def test_the_default_grid_has_over_1000_episodes_of_every_kind():
    cases = fuzz.grid([0], list(PEOPLE))
    assert len(cases) >= 1000
    assert set(gallery()) | set(fuzz.TARGETED) <= set(PEOPLE)
    assert {name.rsplit("-", 1)[0] for name in PEOPLE} >= set(fuzz.SAMPLED) and set(fuzz.SAMPLED) <= set(
        DISTRIBUTIONS
    )
    assert {c.task for c in cases} == set(fuzz.TASKS)
    assert {(c.policy, c.estimator) for c in cases} == {
        ("constant:10", "FFRLS"), ("constant:100", "FFRLS"), ("constant:400", "FFRLS"), ("adaptive", "FFRLS"),
        ("constant:10", "closed_loop"), ("constant:100", "closed_loop"), ("constant:400", "closed_loop"),
        ("adaptive:closed_loop", "closed_loop"),
    }  # fmt: skip
    pairs = pd.Series([c.pair for c in cases]).value_counts()
    assert (pairs == 2).all()  # each pair: its probe-on and probe-off twin
    assert all((c.probe_amplitude > 0) == (c.probe == "on") for c in cases)  # FFRLS's "on" probes too


def test_sampled_people_are_reproducible_and_not_the_held_out_or_test_people():
    assert fuzz.sampled_people() == fuzz.sampled_people()
    reserved = [p["profile"] for p in heldout.load() + suites.load_test_people()]
    for name, profile in fuzz.sampled_people().items():
        assert profile not in reserved, name


def test_crossings_and_the_first_limit_in_the_monitors_order():
    """Built signals: the force and the speed cross at the same step (force is first in the
    order), the workspace earlier; strict inequalities, as the monitor's."""
    n, limits = 6, SafetyLimits(max_force=40.0, max_speed=0.25, joint_limits=(-1.0, 1.0, 0.0, 2.0))
    position = np.tile([0.3, 0.0], (n, 1))
    signals = fuzz.Signals(
        time=0.01 * np.arange(1, n + 1), force=np.zeros((n, 2)), velocity=np.zeros((n, 2)),
        position=position, angles=np.tile([0.0, 1.0], (n, 1)), tank=np.ones(n),
    )  # fmt: skip
    signals.force[4] = (40.0, 0.0)  # at the limit: not crossed
    signals.force[5] = (30.0, 30.0)  # 42.4 N
    signals.velocity[5] = (0.0, 0.3)
    crossed = fuzz.crossings(signals, limits, 0.01, 0.79, tank=False)
    names = [name for name, _ in LIMITS]
    assert crossed.shape == (n, len(LIMITS)) and not crossed[4].any()
    assert fuzz.first_crossing(crossed) == (5, names.index("force"))
    signals.position[3] = (0.795, 0.0)
    signals.angles[2] = (0.0, 2.1)
    crossed = fuzz.crossings(signals, limits, 0.01, 0.79, tank=False)
    assert fuzz.first_crossing(crossed) == (2, names.index("joint_2"))
    assert crossed[3, names.index("workspace")]
    signals.tank[0] = -1e-9
    assert fuzz.first_crossing(fuzz.crossings(signals, limits, 0.01, 0.79, tank=False))[0] == 2
    assert fuzz.first_crossing(fuzz.crossings(signals, limits, 0.01, 0.79, tank=True)) == (
        0, names.index("energy"),
    )  # fmt: skip
    assert fuzz.first_crossing(np.zeros((3, len(LIMITS)), bool)) is None


def test_the_monitor_flags_exactly_the_episodes_that_cross_a_limit():
    """A small grid at the default limits: issue 22's sidestep person and a strong tremor,
    K_r = 10 and the law, both estimators. At these limits little or nothing crosses now that
    the probe is gated (before, the sidestep under K_r = 10 did), so the tests below tighten
    the limits to make every kind of crossing happen."""
    cases = fuzz.grid([0], ["sidestep", "tremor_strong"], tasks=["reach_ac"], constants=(10.0,))
    assert_flagged_iff_crossed(run_cases(cases))


@pytest.mark.parametrize(
    "limits, limit",
    [
        (SafetyLimits(max_force=6.0, max_speed=0.1), {"force", "speed"}),
        (SafetyLimits(max_force=1e3, max_speed=10.0, joint_limits=(-3.2, 3.2, 0.0, 2.5)), {"joint_2"}),
        (SafetyLimits(max_force=1e3, max_speed=10.0, workspace_margin=0.205), {"workspace"}),
    ],
    ids=["force-speed", "joint", "workspace"],
)
def test_the_monitor_flags_exactly_the_crossings_of_tighter_limits(limits, limit):
    cases = fuzz.grid(
        [0], ["sidestep", "flaccid"], tasks=["reach_ac"], estimators=["closed_loop"], constants=(10.0,)
    )
    table = run_cases(cases, limits)
    assert_flagged_iff_crossed(table)
    assert set(table.limit[table.flagged]) == limit
    assert 0 < table.flagged.sum() < len(table)


def constructed_table() -> pd.DataFrame:
    """Four pairs: the probe adds the force limit; the same limits on both; only the probe-off
    twin crosses; the probe adds the workspace to a speed crossing both share."""
    pairs = [
        ("a", "force;speed", ""),
        ("b", "speed", "speed"),
        ("c", "", "force"),
        ("d", "speed;workspace", "speed"),
    ]
    keys = {"task": "reach_ac", "policy": "constant:10", "estimator": "closed_loop", "seed": 0}
    rows = []
    for person, on, off in pairs:
        for probe, limits in (("on", on), ("off", off)):
            first = limits.split(";")[0]
            rows.append({"person": person, **keys, "probe": probe, "crossed_limits": limits,
                         "crossed": bool(limits), "flagged": bool(limits), "limit": first, "agree": True,
                         "twin_identical": True, "peak_force": 1.0, "peak_speed": 0.1, "crossed_limit": first,
                         "crossed_time": 1.0 if limits else np.nan})  # fmt: skip
    return pd.DataFrame(rows)


def test_probe_pairs_on_a_constructed_table():
    table = constructed_table()
    pairs = fuzz.probe_pairs(table)
    assert pairs.person.tolist() == ["a", "d"]
    assert pairs.probe_only.tolist() == ["force;speed", "workspace"]
    # read back from the CSV (empty cells are NaN), the same pairs
    assert fuzz.probe_pairs(table.replace({"crossed_limits": {"": np.nan}})).person.tolist() == ["a", "d"]
    totals = fuzz.summary(table).set_index("probe")
    assert totals.loc["on", "probe_pairs"] == 2 and totals.loc["off", "probe_pairs"] == 1  # c, the reverse
    assert totals.loc["all", "probe_pairs"] == 2 and totals.loc["all", "episodes"] == 8
    assert totals.loc["on", "flagged"] == 3 and totals.loc["off", "flagged_force"] == 1
    with pytest.raises(ValueError, match="exactly one probe-on and one probe-off"):
        fuzz.probe_pairs(table.iloc[1:])


def test_rehab_safety_takes_counts_as_the_yamls_write_them():
    args = build_parser().parse_args(["safety", "--seeds", "1e0", "--workers", "2.0", "--out", "x"])
    assert (args.seeds, args.workers, args.out) == (1, 2, "x")


#: The probe's people: intent windows (issue 22's sidestep at participation 1 and 0.3),
#: tremor, spasticity at a threshold the reach reaches, and all of them at once.
PROBE_PEOPLE = [
    "sidestep",
    "sidestep_low",
    "tremor_strong",
    "spastic",
    "spastic_reached",
    "sidestep_spastic_tremor",
]


def test_the_probe_never_crosses_a_limit_its_probe_less_twin_does_not():
    """Issue 22 item 2: over people x K_r x probe settings (the closed-loop estimator's gated
    probe on and off, seed 0): the twins' limits crossed at the control rate, monitor off.
    Before the gate (0.8-2 Hz, ungated) the sidestep person crossed the speed limit under
    K_r = 10 and 100 N/m (0.30 and 0.29 m/s; 0.13 m/s without the probe)."""
    cases = fuzz.grid([0], PROBE_PEOPLE, tasks=["reach_ac"], estimators=["closed_loop"])
    cases = [c for c in cases if c.policy.startswith("constant:")]
    rows = [{**c.__dict__, **fuzz.measured_peaks(c, PEOPLE[c.person])[0]} for c in cases]
    pairs = fuzz.probe_pairs(pd.DataFrame(rows))
    assert pairs.empty, pairs[["person", "policy", "probe_only", "peak_speed_on", "peak_speed_off"]]


def test_a_crossing_the_replayed_schedule_also_makes_is_the_schedules_not_the_probes():
    """probe_pairs' cause: the law's probe-on episode crosses the speed limit; its probe-off
    twin ran another schedule (no estimate: K_max) and does not; the same schedule replayed
    without the probe crosses it too: "schedule". Without that replay crossing: "probe"."""
    base = {"person": "p", "task": "circle", "policy": "adaptive:closed_loop", "estimator": "closed_loop",
            "seed": 0, "peak_force": 5.0, "peak_speed": 0.3, "crossed_limit": "speed",
            "crossed_time": 6.0}  # fmt: skip
    on = {**base, "probe": "on", "crossed_limits": "speed", "replay_crossed_limits": "speed"}
    off = {**base, "probe": "off", "crossed_limits": "", "replay_crossed_limits": "", "peak_speed": 0.09}
    pairs = fuzz.probe_pairs(pd.DataFrame([on, off]))
    assert pairs.cause.tolist() == ["schedule"] and pairs.probe_only.tolist() == ["speed"]
    pairs = fuzz.probe_pairs(pd.DataFrame([{**on, "replay_crossed_limits": ""}, off]))
    assert pairs.cause.tolist() == ["probe"]


@pytest.mark.slow
@pytest.mark.parametrize("tight", [False, True], ids=["default-limits", "tight-limits"])
def test_the_monitor_flags_exactly_the_crossings_over_every_person(tight):
    """Every person of the grid on the reach under both estimators, K_r = 10 and the law
    (168 episodes), at the default limits and at tighter ones (6 N, 0.1 m/s) that many cross."""
    limits = SafetyLimits(max_force=6.0, max_speed=0.1) if tight else fuzz.DEFAULT_LIMITS
    cases = fuzz.grid([0], list(PEOPLE), tasks=["reach_ac"], constants=(10.0,))
    table = run_cases(cases, limits)
    assert_flagged_iff_crossed(table)
    assert table.flagged.any() or not tight


def test_the_replay_twin_runs_the_probe_on_schedule_not_the_policy():
    """A real pair of the grid: the law fed the closed-loop estimate on the circle. With the
    probe it switches K_r and crosses the speed limit; its probe-off twin (no estimate) does
    not; the probe-on schedule replayed without the probe crosses it again."""
    case = fuzz.Case("slacker", "circle", "adaptive:closed_loop", "closed_loop", "on", 0)
    row = fuzz.fuzz_episode(case, PEOPLE["slacker"])
    off, _, _ = fuzz.measured_peaks(dataclasses.replace(case, probe="off"), PEOPLE["slacker"])
    assert "speed" in row["crossed_limits"] and "speed" in row["replay_crossed_limits"]
    assert off["crossed_limits"] == "" and row["replay_peak_speed"] > off["peak_speed"]
