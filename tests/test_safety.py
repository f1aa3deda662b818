"""The safety monitor: each limit stops an episode as Gymnasium means it, reports what
crossed it, changes nothing while no limit is crossed, and the batched arms, the vector env,
the compiled kernel and the numpy reference agree on it."""

import math

import numpy as np
import pytest

from agents.vec_env import BatchedRehabArm
from controllers.identification import ESTIMATORS
from controllers.safety import LIMITS, SafetyLimits, first_violation
from rehab_env import hotpath
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile
from rehab_env.reference import ReferenceEpisode
from rehab_env.vector import RehabArmVectorEnv

SOFT = np.full(2, -1.0, np.float32)  # K_r = k_min
#: issue 22's unstable case: the probe against K_r = k_min, a person whose intent leaves
#: the line sideways by 3 cm between t = 3 and 7 s
SIDESTEP = {
    "intent_offset": [0, 0.03],
    "intent_offset_schedule": {"kind": "window", "value": 0, "end_value": 1, "t_start": 3, "t_end": 7},
}
#: the probe before issue 22's fix: 0.8-2 Hz, not gated (controllers.probe)
UNGATED = {
    **ESTIMATORS["closed_loop"],
    "probe": {"amplitude": 0.002, "f_low": 0.8, "f_high": 2.0, "gated": False},
}
#: (max_force, max_speed, r_min, r_max, q1_min, q1_max, q2_min, q2_max, min_energy)
LOOSE = (40.0, 0.25, 0.01, 0.79, -3.0, 3.0, -3.0, 3.0, 0.0)


def run(env, options=None, seed=1, action=SOFT):
    env.reset(seed=seed, options=options)
    out = []
    while True:
        obs, r, term, trunc, info = env.step(action)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            return out


def check(signals, limits=LOOSE, energy=False):
    f, v, x, q, tank = signals
    return first_violation(*limits, energy, f[0], f[1], v[0], v[1], x[0], x[1], q[0], q[1], tank)


# ------------------------------------------------------------------ the check itself
QUIET = ((1.0, 0.0), (0.05, 0.0), (0.4, 0.0), (0.3, 1.5), 0.05)


@pytest.mark.parametrize(
    "change, code, value",
    [
        ({0: (30.0, 40.0)}, 1, 50.0),  # |F| = 50 N > 40 N
        ({1: (0.2, 0.2)}, 2, math.hypot(0.2, 0.2)),  # 0.283 m/s > 0.25 m/s
        ({2: (0.005, 0.0)}, 3, 0.005),  # beside the shoulder
        ({2: (0.0, 0.795)}, 3, 0.795),  # stretched out
        ({3: (3.2, 1.5)}, 4, 3.2),
        ({3: (0.3, -3.1)}, 5, -3.1),
        ({0: (30.0, 40.0), 1: (1.0, 0.0)}, 1, 50.0),  # force is checked first
    ],
)
def test_each_limit_is_crossed_by_its_own_signal(change, code, value):
    signals = [*QUIET]
    for k, v in change.items():
        signals[k] = v
    assert check(QUIET) == (0, 0.0)
    got = check(signals)
    assert got[0] == code and got[1] == pytest.approx(value)
    assert hotpath.check_safety(*LOOSE, False, *[c for s in signals[:4] for c in s], signals[4]) == got


def test_the_tank_is_a_limit_only_where_the_passivity_filter_is_on():
    empty = (*QUIET[:4], -1e-3)
    assert check(empty, energy=False) == (0, 0.0)
    assert check(empty, energy=True) == (6, -1e-3)


def test_random_signals_give_the_same_verdict_compiled_and_in_python():
    rng = np.random.default_rng(0)
    for _ in range(300):
        f, v = rng.normal(0, 30, 2), rng.normal(0, 0.2, 2)
        x, q = rng.uniform(-0.8, 0.8, 2), rng.uniform(-3.3, 3.3, 2)
        tank = rng.normal(0.0, 0.1)
        flat = (*f, *v, *x, *q, tank)
        assert hotpath.check_safety(*LOOSE, True, *flat) == first_violation(*LOOSE, True, *flat)


# ------------------------------------------------------------------ in the environment
def test_the_unstable_sidestep_is_stopped_and_says_why():
    """Issue 22's episode: the ungated probe against K_min and a sidestepping person."""
    stopped = run(RehabArmEnv(estimator=UNGATED), {"human": SIDESTEP})
    free = run(RehabArmEnv(estimator=UNGATED, safety=False), {"human": SIDESTEP})
    *_, term, trunc, info = stopped[-1]
    assert term and not trunc and len(stopped) < len(free) == 100
    stop = info["safety"]
    assert stop["limit"] in {name for name, _ in LIMITS} and stop["unit"] == dict(LIMITS)[stop["limit"]]
    assert stop["value"] > stop["threshold"] or stop["value"] < stop["threshold"]  # crossed, either way
    assert stop["time"] <= info["time"] < stop["time"] + 0.1 + 1e-9  # at the end of its action period
    assert stop["penalty"] == pytest.approx(10.0 * (100 - len(stopped)))
    # the same episode without the monitor: identical up to the stop, and then it does cross
    for (o1, r1, *_), (o2, r2, *_) in zip(stopped[:-1], free, strict=False):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
    assert stopped[-1][1] == pytest.approx(free[len(stopped) - 1][1] - stop["penalty"], abs=1e-12)
    peak = max(np.linalg.norm(i["interaction_force"]) for *_, i in free)
    speed = max(np.linalg.norm(i["handle_velocity"]) for *_, i in free)
    assert peak > 40.0 or speed > 0.25  # sampled at the action rate, the unmonitored run goes past


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_same_episode_without_the_probe_or_with_the_gated_one_is_not_stopped(seed):
    without = RehabArmEnv(estimator="closed_loop", probe_amplitude=0.0)
    gated = RehabArmEnv(estimator="closed_loop")
    for env in (without, gated):
        out = run(env, {"human": SIDESTEP}, seed=seed)
        assert len(out) == 100 and "safety" not in out[-1][4] and not out[-1][2]


@pytest.mark.parametrize("action", [-1.0, 0.0, 1.0])
def test_an_ordinary_episode_is_not_stopped_and_the_monitor_changes_nothing(action):
    a = np.full(2, action, np.float32)
    on, off = run(RehabArmEnv(), seed=0, action=a), run(RehabArmEnv(safety=False), seed=0, action=a)
    assert len(on) == len(off) == 100 and not any(step[2] for step in on)
    for (o1, r1, *_, i1), (o2, r2, *_) in zip(on, off, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and "safety" not in i1


@pytest.mark.parametrize(
    "limits, name",
    [
        ({"max_force": 0.5}, "force"),
        ({"max_speed": 0.02}, "speed"),
        ({"workspace_margin": 0.31}, "workspace"),  # the annulus 0.31-0.49 m: A at 0.5 m is outside
        ({"joint_limits": [-0.5, 0.5, -3.2, 3.2]}, "joint_1"),
        ({"min_energy": 1.0}, "energy"),
    ],
)
def test_each_limit_is_configurable_and_reported(limits, name):
    kwargs = {"passivity_filter": name == "energy"}
    if name == "speed":  # a plan slower than the limit would be refused: the person speeds it up
        kwargs["task"] = {"waypoints": [[0.5, 0.0], [0.2, 0.0]], "durations": [40.0]}
    options = {"human": {"effort": 8.0}} if name == "speed" else None
    out = run(RehabArmEnv(safety=limits, **kwargs), options, seed=0)
    *_, term, _, info = out[-1]
    assert term and info["safety"]["limit"] == name
    stop = info["safety"]
    assert stop["value"] != stop["threshold"] and stop["unit"] == dict(LIMITS)[name]
    if name == "workspace":
        assert len(out) == 1 and stop["threshold"] == pytest.approx(0.49) and stop["value"] > 0.49
    if name == "energy":  # the filter keeps the tank >= 0, so only a floor above it trips
        out = run(RehabArmEnv(safety={"min_energy": 1.0}), seed=0)
        assert "safety" not in out[-1][4]


def test_bad_limits_and_plans_faster_than_the_limit_are_refused():
    with pytest.raises(ValueError, match="max_force"):
        RehabArmEnv(safety={"max_force": -1.0})
    with pytest.raises(ValueError, match="did you mean 'max_speed'"):
        RehabArmEnv(safety={"max_sped": 1.0})
    with pytest.raises(ValueError, match="joint_limits"):
        SafetyLimits(joint_limits=(1.0, 0.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="safety must be"):
        RehabArmEnv(safety="strict")
    with pytest.raises(ValueError, match=r"planned speed reaches 0\.5\d+ m/s.*max_speed 0\.250"):
        RehabArmEnv(task={"waypoints": [[0.5, 0.0], [0.2, 0.0]], "durations": [1.0]})
    RehabArmEnv(task={"waypoints": [[0.5, 0.0], [0.2, 0.0]], "durations": [1.0]}, safety=False)


# ------------------------------------------------------------------ the twins agree
def test_the_numpy_reference_stops_where_the_compiled_chain_does():
    env_kwargs = {"safety": {"max_force": 1.0}}
    person = HumanProfile(effort=2.0)
    env = RehabArmEnv(**env_kwargs)
    reference = ReferenceEpisode(env_kwargs, person, 4)
    env.reset(seed=4, options={"human": person.to_dict()})
    for k in range(env.n_steps):
        obs_ref, r_ref = reference.step(SOFT)
        obs, r, term, *_ = env.step(SOFT)
        np.testing.assert_allclose(obs, obs_ref, rtol=3e-7, atol=1e-9, err_msg=f"step {k}")
        assert r == pytest.approx(r_ref, rel=1e-8, abs=1e-9), k
        np.testing.assert_allclose(env.chain_state.safety[0], reference.safety, rtol=1e-9)
        if term:
            break
    assert term and reference.safety[0] == 1  # the force stopped both


@pytest.mark.parametrize("physics", ["compiled", "loop"])
def test_batched_arms_stop_each_arm_as_its_single_env(physics):
    kwargs = {"human_distribution": "train", "safety": {"max_force": 3.0}}
    n = 4
    singles = [RehabArmEnv(**kwargs) for _ in range(n)]
    for i, e in enumerate(singles):
        e.reset(seed=20 + i)
    venv = BatchedRehabArm(n, physics=physics, **kwargs)
    venv.seed(20)
    venv.reset()
    actions = np.random.default_rng(1).uniform(-1, 1, (100, n, 2)).astype(np.float32)
    done_single = np.zeros(n, bool)
    stops = 0
    for a in actions:
        _, r, d, infos = venv.step(a)
        for i, e in enumerate(singles):
            if done_single[i]:
                continue
            _, ri, term, trunc, info = e.step(a[i])
            assert np.float32(ri) == r[i] and bool(term or trunc) == bool(d[i])
            assert info.get("safety") == infos[i].get("safety")
            done_single[i] = term or trunc
            stops += "safety" in info
        if done_single.all():
            break
    venv.close()
    assert stops >= 1  # some arm was stopped, and each where its single env was


def test_the_gymnasium_vector_env_reports_the_stop():
    vec = RehabArmVectorEnv(2, safety={"max_force": 3.0}, human_distribution="train")
    vec.reset(seed=[30, 31])
    single = RehabArmEnv(safety={"max_force": 3.0}, human_distribution="train")
    single.reset(seed=30)
    for _ in range(100):
        _, r, term, trunc, info = vec.step(np.zeros((2, 2), np.float32))
        _, rs, ts, trs, infos = single.step(np.zeros(2, np.float32))
        assert term[0] == ts and np.float64(r[0]) == pytest.approx(rs, abs=0)
        if ts or trs:
            break
    assert ts and "safety" in info and info["_safety"][0]
    stop = info["safety"]  # Gymnasium's vector info: a dict of per-arm arrays
    assert {key: stop[key][0] for key in infos["safety"]} == infos["safety"] and stop["_limit"][0]
    vec.close()


def test_an_arm_stopped_and_autoreset_starts_its_next_episode_unstopped():
    """The monitor's row is part of each arm's state: SB3's autoreset clears it, so the
    next episode is not stopped by the last one's violation."""
    n = 3
    venv = BatchedRehabArm(n, human_distribution="train", safety={"max_force": 3.0})
    venv.seed(40)
    venv.reset()
    a = np.zeros((n, 2), np.float32)
    stopped_at = None
    for k in range(100):
        _, _, dones, infos = venv.step(a)
        hit = [i for i in range(n) if dones[i] and "safety" in infos[i]]
        if hit:
            stopped_at, arm = k, hit[0]
            break
    assert stopped_at is not None, "no arm was stopped: the limit is too loose for this test"
    assert venv.state.safety[arm, 0] == 0 and venv.elapsed_steps[arm] == 0  # reset with the others going on
    _, _, dones, infos = venv.step(a)
    assert not dones[arm] and "safety" not in infos[arm]
    venv.close()
