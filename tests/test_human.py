"""The simulated person: profiles as data, schedules, participation, validation."""

import json
import math

import numpy as np
import pytest

from controllers.trajectory import TASKS
from rehab_env.human import (
    PARTICIPATION_TABLE,
    Human,
    HumanProfile,
    Schedule,
    profile_from_participation,
)

TASK = TASKS["reach_ac"]


def test_profile_round_trips_through_json():
    prof = HumanProfile(
        stiffness=(200.0, 150.0),
        damping=12.0,
        intent_lead=0.3,
        intent_offset=(0.0, 0.01),
        effort=2.0,
        stiffness_schedule=(
            Schedule("sinusoid", value=1, amplitude=0.5, frequency=2.0),
            Schedule("sinusoid", value=1, amplitude=0.5, frequency=2.0, phase=math.pi / 2),
        ),
        effort_schedule=Schedule("ramp", value=1.0, end_value=0.2, t_start=2.0, t_end=8.0),
    )
    again = HumanProfile.from_dict(json.loads(json.dumps(prof.to_dict())))
    assert again == prof
    assert again.damping == (12.0, 12.0)


@pytest.mark.parametrize(
    "data, match",
    [
        ({"stiffnes": 100}, "unknown human profile key.*stiffnes"),
        ({"stiffness": -5.0}, r"stiffness\[x\].*>= 0.*-5"),
        ({"damping": [1.0, float("nan")]}, r"damping\[y\].*finite"),
        ({"stiffness": [1.0, 2.0, 3.0]}, "pair"),
        ({"mass": 0.0}, "mass"),
        ({"effort_schedule": {"kind": "zigzag"}}, "zigzag"),
        ({"effort_schedule": {"kind": "ramp", "t_start": 3, "t_end": 1}}, "t_end > t_start"),
        ({"participation": 1.5}, r"participation.*\[0, 1\]"),
        ({"stiffness_schedule": {"kind": "step", "bogus": 1}}, "unknown schedule key.*bogus"),
    ],
)
def test_bad_profiles_raise_naming_the_value(data, match):
    with pytest.raises(ValueError, match=match):
        HumanProfile.from_dict(data)


def test_schedules_follow_their_closed_forms():
    rng = np.random.default_rng(0)
    step = Schedule("step", value=1.0, end_value=3.0, t_start=5.0).realize(rng, 10)
    assert step(4.999) == 1.0 and step(5.0) == 3.0
    ramp = Schedule("ramp", value=1.0, end_value=0.4, t_start=2.0, t_end=8.0).realize(rng, 10)
    assert ramp(0.0) == 1.0 and ramp(5.0) == pytest.approx(0.7) and ramp(9.0) == pytest.approx(0.4)
    # the paper's eq. 17: K(t) = 10 + 10 sin 2t
    sine = Schedule("sinusoid", value=10.0, amplitude=10.0, frequency=2.0).realize(rng, 10)
    for t in (0.0, 0.3, 1.7):
        assert sine(t) == pytest.approx(10 + 10 * math.sin(2 * t))


def test_random_schedule_is_seeded_piecewise_constant_and_in_range():
    sched = Schedule("random", low=0.5, high=1.5, period=2.0)
    a = sched.realize(np.random.default_rng(7), 10.0)
    b = sched.realize(np.random.default_rng(7), 10.0)
    c = sched.realize(np.random.default_rng(8), 10.0)
    ts = np.linspace(0, 10, 101)
    va, vb, vc = [np.array([r(t) for t in ts]) for r in (a, b, c)]
    np.testing.assert_array_equal(va, vb)
    assert not np.array_equal(va, vc)
    assert np.all((va >= 0.5) & (va <= 1.5))
    assert a(0.1) == a(1.9) and a(1.9) != a(2.1)


def test_participation_is_monotone_and_hits_the_table():
    ps = np.linspace(0, 1, 21)
    k = [profile_from_participation(p).stiffness[0] for p in ps]
    gain = [profile_from_participation(p).intent_gain for p in ps]
    assert np.all(np.diff(k) > 0) and np.all(np.diff(gain) > 0)
    for p, kk, bb, g, e in PARTICIPATION_TABLE:
        prof = profile_from_participation(p)
        assert prof.stiffness == (kk, kk) and prof.damping == (bb, bb)
        assert prof.intent_gain == g and prof.effort == e
    over = HumanProfile.from_dict({"participation": 0.5, "effort": 4.0})
    assert over.effort == 4.0 and over.stiffness == profile_from_participation(0.5).stiffness


def test_human_state_intent_and_effort():
    rng = np.random.default_rng(0)
    follow = Human(HumanProfile(intent_gain=1.0, effort=2.0), TASK, rng)
    s = follow.state(5.0)
    np.testing.assert_allclose(s.intent, TASK.evaluate(5.0)[0])
    np.testing.assert_allclose(s.effort, [-2.0, 0.0])  # along A -> C, i.e. -x
    passive = Human(HumanProfile(intent_gain=0.0), TASK, rng).state(5.0)
    np.testing.assert_allclose(passive.intent, TASK.start)
    lead = Human(HumanProfile(intent_lead=1.0, intent_offset=(0, 0.02)), TASK, rng).state(4.0)
    np.testing.assert_allclose(lead.intent, TASK.evaluate(5.0)[0] + [0, 0.02])


def test_fatigue_ramp_lowers_stiffness_over_the_episode():
    prof = HumanProfile(
        stiffness=300.0, stiffness_schedule=Schedule("ramp", value=1.0, end_value=0.5, t_end=10.0)
    )
    h = Human(prof, TASK, np.random.default_rng(0))
    np.testing.assert_allclose(h.state(0.0).stiffness, 300.0)
    np.testing.assert_allclose(h.state(10.0).stiffness, 150.0)


def test_vectorised_trajectory_equals_the_state_at_each_time():
    """The environment's person table (Human.trajectory) is Human.state, time by time,
    for every schedule kind, including the random one's draws."""
    task = TASKS["reach_ac"]
    profile = HumanProfile(
        stiffness=(200.0, 80.0),
        damping=(10.0, 4.0),
        intent_gain=0.6,
        intent_lead=-0.2,
        intent_offset=(0.01, -0.02),
        effort=2.0,
        stiffness_schedule=(
            Schedule("ramp", value=1.0, end_value=0.4, t_start=2.0, t_end=7.0),
            Schedule("random", low=0.5, high=1.5, period=0.7),
        ),
        damping_schedule=(
            Schedule("sinusoid", value=1.0, amplitude=0.3, frequency=2.0),
            Schedule("constant", value=0.8),
        ),
        effort_schedule=Schedule("step", value=1.0, end_value=0.0, t_start=4.0),
    )
    matrix = HumanProfile(
        stiffness={"magnitude": 250.0, "anisotropy": 3.0, "orientation": 40.0},
        damping=[[12.0, -3.0], [-3.0, 6.0]],
        intent_offset=(0.0, 0.03),
        intent_offset_schedule=Schedule("window", value=0.0, end_value=1.0, t_start=3.0, t_end=7.0),
        effort_vector=(0.5, -1.0),
        effort_vector_schedule=(Schedule("sinusoid", value=1.0, amplitude=0.5, frequency_hz=0.7), Schedule()),
        tremor={"amplitude": (0.3, 0.1), "frequency_hz": 6.0, "phase": 1.0,
                "schedule": Schedule("random", low=0.5, high=1.0, period=0.5)},
        stiffness_schedule=(Schedule("ramp", value=1.0, end_value=0.4, t_start=2.0, t_end=7.0),
                            Schedule("random", low=0.5, high=1.5, period=0.7)),
    )  # fmt: skip
    times = np.arange(1201) * 0.01  # past the task's end too
    for prof in (profile, matrix):
        human = Human(prof, task, np.random.default_rng(5))
        table = human.trajectory(times)
        for field in ("stiffness", "damping", "intent", "effort", "stiffness_xy", "damping_xy", "tremor"):
            expected = np.stack([getattr(human.state(t), field) for t in times])
            np.testing.assert_allclose(getattr(table, field), expected, rtol=1e-13, atol=1e-15, err_msg=field)
        assert len(np.unique(table.stiffness[:, 1])) > 10  # the random schedule was exercised
    assert len(np.unique(table.stiffness_xy)) > 10 and np.ptp(table.tremor[:, 0]) > 0.3


def test_a_person_with_every_feature_round_trips_through_json():
    from rehab_env.human import EVERY_PERSON_FEATURE

    prof = HumanProfile.from_dict(EVERY_PERSON_FEATURE)
    again = HumanProfile.from_dict(json.loads(json.dumps(prof.to_dict())))
    assert again == prof
    assert np.asarray(again.stiffness).shape == (2, 2)  # the ellipse is kept as its matrix
