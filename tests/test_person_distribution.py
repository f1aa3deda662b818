"""PersonDistribution's features (issue 24 item 5) and the ``every_feature`` preset.

The older presets must keep their people bit for bit (a feature at probability 0 draws
nothing from the generator): checked against the committed held-out and test people, and
against digests of 50 people (and the generator's state after each) of every older preset,
recorded before the features were added. The new preset's features appear at their
probabilities (a binomial bound), its people round-trip through their dicts, stay inside
their documented ranges and run in the environment.
"""

import hashlib
import json
import math
from dataclasses import fields

import numpy as np
import pytest

from controllers.trajectory import peak_speed
from experiments.evaluation import heldout, suites
from rehab_env.env import RehabArmEnv
from rehab_env.human import (
    DISTRIBUTION_RANGES,
    DISTRIBUTIONS,
    FEATURE_PROBABILITIES,
    Fatigue,
    HumanProfile,
    Learning,
    PersonDistribution,
    Slacking,
    Spasticity,
    Tremor,
    impedance_matrix,
)

OLDER = ("train", "ood_low_participation", "ood_fast_fatigue", "ood_effort_drop")
#: sha256 over seeds 0-49 of json(profile.to_dict()) + json(generator state after the draw),
#: recorded with the code before the features existed (/tmp/pd_fingerprint.py of the change).
BEFORE = {
    "train": "b69b54d8e7ab2a117d4e306576b9ccd437582fd09decd3fffde0ff1a87899148",
    "ood_low_participation": "7dc778ab1da34136652b80f25dff467cc4a463a4063b5ba0f2acf9044e481f6c",
    "ood_fast_fatigue": "710c24187f365e834711b6cc855bc6a2d3cabeaa2c76fee50b4517b8b546b467",
    "ood_effort_drop": "d484772b9ca9dbccdfb9c311e041ad3c1b91856b9a59ef3e8f700585afc1db05",
}
N = 200
EVERY = DISTRIBUTIONS["every_feature"]


def digest(name: str) -> str:
    h = hashlib.sha256()
    for s in range(50):
        rng = np.random.default_rng(s)
        h.update(json.dumps(DISTRIBUTIONS[name].sample(rng).to_dict(), sort_keys=True).encode())
        h.update(json.dumps(rng.bit_generator.state, sort_keys=True).encode())
    return h.hexdigest()


def features(p: HumanProfile) -> dict[str, bool]:
    """Which of the new features a person has (the defaults are off)."""
    return {
        "ellipse_probability": np.ndim(p.stiffness) == 2,
        "tremor_probability": p.tremor != Tremor(),
        "spasticity_probability": p.spasticity != Spasticity(),
        "slacking_probability": p.slacking != Slacking(),
        "fatigue_model_probability": p.fatigue != Fatigue(),
        "learning_probability": p.learning != Learning(),
        "intent_window_probability": p.intent_offset != (0.0, 0.0),
    }


@pytest.fixture(scope="module")
def people() -> list[HumanProfile]:
    return [EVERY.sample(np.random.default_rng(s)) for s in range(N)]


@pytest.mark.parametrize("name", OLDER)
def test_older_presets_draw_the_same_people_and_leave_the_generator_where_they_did(name):
    assert digest(name) == BEFORE[name]
    d = DISTRIBUTIONS[name]
    assert all(getattr(d, f) == 0.0 for f in FEATURE_PROBABILITIES[2:])


def test_committed_held_out_and_test_people_are_drawn_again():
    for p in heldout.load() + suites.load_test_people():
        drawn = DISTRIBUTIONS[p["distribution"]].sample(np.random.default_rng(p["seed"]))
        assert drawn == HumanProfile.from_dict(p["profile"]), p["id"]


def test_a_feature_at_probability_zero_draws_nothing_and_above_zero_it_does():
    """The digest test's mechanism: probability 0 leaves the stream, any other moves it."""
    for f in FEATURE_PROBABILITIES[2:]:
        off, on = np.random.default_rng(1), np.random.default_rng(1)
        DISTRIBUTIONS["train"].sample(off)
        PersonDistribution(**{f: 1e-12}).sample(on)  # never on, but its coin is tossed
        assert off.random() != on.random(), f


def test_same_seed_same_person_and_seeds_differ(people):
    again = [EVERY.sample(np.random.default_rng(s)) for s in range(20)]
    assert again == people[:20]
    assert len({json.dumps(p.to_dict(), sort_keys=True) for p in people}) == N


def test_every_feature_appears_at_its_probability(people):
    """Each count within 4 binomial standard deviations of N p (a false alarm < 1e-4 per feature)."""
    seen = [features(p) for p in people]
    for name in features(people[0]):
        p = getattr(EVERY, name)
        count = sum(s[name] for s in seen)
        assert p > 0 and abs(count - N * p) <= 4 * math.sqrt(N * p * (1 - p)), (name, count)
    # independent draws: some people have none, some several at once
    on = [sum(s.values()) for s in seen]
    assert min(on) == 0 and max(on) >= 4


def test_sampled_people_round_trip_and_stay_in_their_ranges(people):
    d = EVERY
    for p in people:
        assert HumanProfile.from_dict(json.loads(json.dumps(p.to_dict()))) == p
        has = features(p)
        if has["ellipse_probability"]:
            for value in (p.stiffness, p.damping):
                eig = np.linalg.eigvalsh(impedance_matrix(value))
                assert d.ellipse_anisotropy[0] - 1e-9 <= eig[1] / eig[0] <= d.ellipse_anisotropy[1] + 1e-9
            k = impedance_matrix(p.stiffness)
            b = impedance_matrix(p.damping)
            scale = np.abs(k).max() * np.abs(b).max()
            np.testing.assert_allclose(k @ b, b @ k, atol=1e-9 * scale)  # K and B share their axes
        if has["tremor_probability"]:
            assert p.tremor.amplitude[0] == p.tremor.amplitude[1]
            assert d.tremor_amplitude[0] <= p.tremor.amplitude[0] <= d.tremor_amplitude[1]
            assert 4.0 <= p.tremor.frequency_hz <= 12.0  # the physiological band (DESIGN.md section 3)
        if has["spasticity_probability"]:
            assert 20.0 <= p.spasticity.damping <= 50.0  # DESIGN.md: + 20-50 N s/m
            assert d.spasticity_threshold[0] <= p.spasticity.threshold <= d.spasticity_threshold[1]
        if has["intent_window_probability"]:
            (sx, sy), offset = p.intent_offset_schedule, p.intent_offset
            assert sx == sy and sx.kind == "window" and offset[0] == 0.0
            assert d.intent_window_offset[0] <= abs(offset[1]) <= d.intent_window_offset[1]
    sides = {np.sign(p.intent_offset[1]) for p in people if features(p)["intent_window_probability"]}
    assert sides == {-1.0, 1.0}


def test_every_sampled_reflex_fires_on_the_papers_task():
    """The threshold range sits below the default task's peak speed (0.056 m/s), so a
    spastic person's reflex acts during the reach (not DESIGN.md's ~0.1 m/s, see the docstring)."""
    assert EVERY.spasticity_threshold[1] < peak_speed(RehabArmEnv().task)[0]


def test_sampled_people_run_in_the_environment(people):
    """A few steps of each of the first people with several features on (finite everything)."""
    several = [p for p in people if sum(features(p).values()) >= 3][:6]
    assert several
    env = RehabArmEnv(human=several[0])
    for i, p in enumerate(several):
        obs, _ = env.reset(seed=i, options={"human": p})
        for _ in range(5):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert np.all(np.isfinite(obs)) and math.isfinite(reward)
            assert not terminated
    env.close()


def test_the_env_draws_from_the_preset_by_name():
    env = RehabArmEnv(human_distribution="every_feature")
    env.reset(seed=3)
    assert env.profile == EVERY.sample(np.random.default_rng(3))
    env.close()


def test_unknown_keys_raise_naming_the_key():
    with pytest.raises(ValueError, match="tremor_amplitud") as err:
        PersonDistribution.get({"tremor_amplitud": [0.1, 0.2]})
    assert "did you mean 'tremor_amplitude'" in str(err.value)


@pytest.mark.parametrize("name", sorted(DISTRIBUTION_RANGES))
def test_an_inverted_range_raises_naming_the_field(name):
    low, high = getattr(DISTRIBUTIONS["every_feature"], name)
    if low == high:
        pytest.skip("a point range cannot be inverted")
    with pytest.raises(ValueError, match=rf"person distribution {name} must have low <= high"):
        PersonDistribution.get({name: [high, low]})


def test_bad_probabilities_and_ranges_raise():
    with pytest.raises(ValueError, match="tremor_probability"):
        PersonDistribution(tremor_probability=1.5)
    with pytest.raises(ValueError, match=r"ellipse_anisotropy\[0\] must be >= 1"):
        PersonDistribution(ellipse_anisotropy=(0.5, 2.0))
    with pytest.raises(ValueError, match="learning_retention.*pair"):
        PersonDistribution.get({"learning_retention": 0.9})


def test_every_range_field_is_checked():
    """DISTRIBUTION_RANGES names every (low, high) field and nothing else."""
    ranges = {f.name for f in fields(PersonDistribution) if isinstance(getattr(EVERY, f.name), tuple)}
    assert ranges == set(DISTRIBUTION_RANGES)


def test_a_person_drawn_for_a_task_is_fitted_to_it() -> None:
    from controllers.trajectory import TASKS, Task

    dist = DISTRIBUTIONS["every_feature"]
    up = Task(waypoints=((0.35, -0.1), (0.35, 0.1)), durations=(5.0,))  # along +y, 5 s
    fitted = plain = None
    for seed in range(200):  # a person with a sideways window and an effort drop
        fitted = dist.sample(np.random.default_rng(seed), up)
        plain = dist.sample(np.random.default_rng(seed))
        if fitted.intent_offset != (0.0, 0.0) and fitted.effort_schedule.kind == "step":
            break
    assert fitted is not None and plain is not None
    # the same draws: only what the task changes differs
    assert fitted.stiffness == plain.stiffness and fitted.tremor == plain.tremor
    # sideways to a +y reach is along -x (its left), not along y
    assert fitted.intent_offset[1] == pytest.approx(0.0, abs=1e-12)
    assert fitted.intent_offset[0] == pytest.approx(-plain.intent_offset[1])
    # the times scale with the task's 5 s against the paper's 10 s reach
    assert fitted.effort_schedule.t_start == pytest.approx(0.5 * plain.effort_schedule.t_start)
    w_fit, w_plain = fitted.intent_offset_schedule[0], plain.intent_offset_schedule[0]
    assert (w_fit.t_start, w_fit.t_end) == pytest.approx((0.5 * w_plain.t_start, 0.5 * w_plain.t_end))
    # on the paper's own 10 s reach (along -x) the times are the plain person's and the window
    # leaves the line along y, on the mirrored side (left of the motion)
    for seed in range(20):
        a = dist.sample(np.random.default_rng(seed), TASKS["reach_ac"])
        b = dist.sample(np.random.default_rng(seed))
        assert a.effort_schedule == b.effort_schedule and a.intent_offset_schedule == b.intent_offset_schedule
        assert a.intent_offset[0] == pytest.approx(0.0, abs=1e-12)
        assert a.intent_offset[1] == pytest.approx(-b.intent_offset[1], abs=1e-15)
