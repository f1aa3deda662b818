"""The gated probe (controllers.probe, issue 22 items 2-3): its gains in closed form, the
compiled chain equal to the numpy reference while the gate acts, and the unstable sidestep
of issue 22 kept inside the safety monitor's limits."""

import numpy as np
import pandas as pd
import pytest

from controllers.identification import ESTIMATORS
from controllers.probe import ProbeConfig, gate_gains
from experiments.paper import probe_safety
from experiments.reporting import safety as report_safety
from rehab_env import hotpath
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile
from rehab_env.reference import ReferenceEpisode

SOFT = np.full(2, -1.0, np.float32)  # K_r = k_min
SIDESTEP = {
    "intent_offset": [0, 0.03],
    "intent_offset_schedule": {"kind": "window", "value": 0, "end_value": 1, "t_start": 3, "t_end": 7},
}
GATE = (0.4, 0.10, 0.15, 15.0, 25.0)  # r_ref (m), speed ramp (m/s), force ramp (N)


def closed_loop(**probe):
    spec = dict(ESTIMATORS["closed_loop"])
    spec["probe"] = {**spec["probe"], **probe}
    return spec


@pytest.mark.parametrize(
    "radius, speed, force, want",
    [
        (0.5, 0.05, 5.0, (1.0, 1.0)),  # far from the shoulder, slow, light: the full probe
        (0.2, 0.05, 5.0, (0.5, 1.0)),  # half the reference radius: half the probe
        (0.5, 0.125, 5.0, (1.0, 0.5)),  # halfway up the speed ramp
        (0.5, 0.05, 20.0, (1.0, 0.5)),  # halfway up the force ramp
        (0.5, 0.2, 30.0, (1.0, 0.0)),  # past both: off
        (0.5, 0.14, 17.0, (1.0, 0.2)),  # the lower of the two ramps
    ],
)
def test_gains_in_closed_form(radius, speed, force, want):
    got = gate_gains(radius, speed, force, *GATE)
    assert got == pytest.approx(want)
    assert hotpath.probe_gains(radius, speed, force, *GATE) == pytest.approx(got, abs=0)


@pytest.mark.parametrize("seed", [1, 0])
def test_gated_episode_equals_the_numpy_reference_while_the_gate_acts(seed):
    env_kwargs = {"estimator": closed_loop(gated=True, force_gate=[3.0, 6.0]), "safety": False}
    person = HumanProfile.from_dict(SIDESTEP)
    env = RehabArmEnv(**env_kwargs)
    reference = ReferenceEpisode(env_kwargs, person, seed)
    env.reset(seed=seed, options={"human": SIDESTEP})
    frozen = faded = 0
    for k in range(env.n_steps):
        obs_ref, r_ref = reference.step(SOFT)
        obs, r, *_ = env.step(SOFT)
        np.testing.assert_allclose(obs, obs_ref, rtol=3e-7, atol=1e-9, err_msg=f"step {k}")
        assert r == pytest.approx(r_ref, rel=1e-8, abs=1e-12), k
        np.testing.assert_allclose(env.theta, reference.identifier.theta, rtol=1e-7, atol=1e-9 * 1e4)
        gate = env.chain_state.gate[0]
        assert gate[0] == pytest.approx(reference.g_geo, rel=1e-9, abs=1e-12)
        assert gate[1] == pytest.approx(reference.g_safe, rel=1e-9, abs=1e-12) and gate[2] == reference.hold
        frozen += gate[2] > 0
        faded += gate[1] < 1
    assert frozen > 10 and faded > 0  # the low force ramp (3-6 N) made the gate act


def test_an_ungated_probe_leaves_every_number_as_it_was():
    """gated=False is the probe as it was added before the gate, bit for bit: a gated probe
    whose gains stay 1 (an env with gated=False and another r_ref gives the same episode)."""
    a = RehabArmEnv(estimator="closed_loop")
    b = RehabArmEnv(estimator=closed_loop(gated=False, r_ref=0.1))
    for env in (a, b):
        env.reset(seed=3)
    for _ in range(30):
        oa, ra, *_ = a.step(SOFT)
        ob, rb, *_ = b.step(SOFT)
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    assert np.all(a.chain_state.gate[0, :3] == (1.0, 1.0, 0.0))


def test_the_old_probe_saturates_the_shoulder_and_the_gated_one_does_not():
    """The mechanism (experiments/paper/probe_safety.py): after the intent's release the old
    probe holds the shoulder's servo at its torque limit and the loop crosses the monitor's
    speed limit; the gated probe leaves the servo's margin, as no probe does."""
    old = probe_safety.sidestep_episode(probe_safety.BEFORE, 1)
    gated = probe_safety.sidestep_episode(probe_safety.GATED, 1)
    none = probe_safety.sidestep_episode(probe_safety.NONE, 1)
    assert old["crossed"] == "speed" and old["shoulder_saturated_after_release"] > 0.5
    for run in (gated, none):
        assert run["crossed"] == "" and run["shoulder_saturated_after_release"] < 0.1
        assert run["peak_force"] < 10.0


def _tables(cost_before: float, cost_gated: float) -> tuple[pd.DataFrame, pd.DataFrame]:
    side = pd.DataFrame(
        [{"probe": p, "offset": o, "seed": 0, "peak_force": 5.0, "peak_speed": 0.1, "min_radius": 0.2,
          "crossed": "", "crossed_at": np.nan, "shoulder_saturated_after_release": 0.0}
         for p, o in ((probe_safety.BEFORE, 0.03), (probe_safety.GATED, 0.03), (probe_safety.NONE, 0.03),
                      (probe_safety.NONE, 0.05))]  # fmt: skip
    )
    rows = []
    for person in ("a", "b"):
        for probe, reward in ((probe_safety.NONE, 0.0), (probe_safety.BEFORE, cost_before),
                              (probe_safety.GATED, cost_gated)):  # fmt: skip
            rows.append({"person": person, "robot_stiffness": 10.0, "probe": probe, "seed": 0,
                         "mean_reward": reward, "k_err_median": 0.1, "b_err_median": 0.05, "peak_force": 5.0,
                         "safety_stop": ""})  # fmt: skip
    return side, pd.DataFrame(rows)


@pytest.mark.parametrize("gated, word", [(-0.02, "meets"), (-0.03, "misses")])
def test_the_cost_goal_is_met_only_within_a_quarter_of_the_old_probes_cost(tmp_path, gated, word):
    side, cost = _tables(-0.1, gated)
    side.to_csv(tmp_path / "probe_safety.csv", index=False)
    cost.to_csv(tmp_path / "probe_cost.csv", index=False)
    text = report_safety.probe_reading(tmp_path)
    assert f"which {word} the goal of at most 25%" in text
    assert f"costs a median {gated:+.3f}" in text and "against -0.100 before" in text


def test_a_plan_faster_than_the_probes_speed_fade_is_warned_of():
    """The gated probe fades (and the estimator freezes) above 0.10 m/s of handle speed: a
    plan that fast would be identified only part of the time, so the env says so."""
    fast = {"waypoints": [[0.5, 0.0], [0.2, 0.0]], "durations": [3.0]}  # peaks at 0.19 m/s
    with pytest.warns(UserWarning, match=r"planned speed reaches 0\.188 m/s.*speed fade"):
        RehabArmEnv(estimator="closed_loop", task=fast)
    RehabArmEnv(estimator="closed_loop", task=fast, probe_amplitude=0.0)  # no probe: nothing to fade


def test_the_fades_follow_the_safety_limits_unless_given():
    """0.4-0.6 of max_speed and 0.375-0.625 of max_force: a tighter monitor fades sooner."""
    default = RehabArmEnv(estimator="closed_loop").probe_config
    assert default.speed_gate == (0.10, 0.15) and default.force_gate == (15.0, 25.0)
    tight = RehabArmEnv(estimator="closed_loop", safety={"max_force": 10.0, "max_speed": 0.2}).probe_config
    assert tight.force_gate == (3.75, 6.25) and tight.speed_gate == pytest.approx((0.08, 0.12))
    given = RehabArmEnv(estimator=closed_loop(force_gate=[5.0, 9.0]), safety={"max_force": 10.0}).probe_config
    assert given.force_gate == (5.0, 9.0)
    with pytest.raises(ValueError, match="with_limits"):
        ProbeConfig.from_dict(closed_loop()["probe"]).fades()
