"""Learned policies: training smoke runs, save/load, the shared interface, the passivity filter."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from agents.config import config_from_hyperparams, load_hyperparams
from agents.policy import SB3Policy
from agents.train import train
from controllers.observation import OBS_SIZE
from controllers.passivity import StiffnessRateLimiter
from experiments.evaluation import heldout
from rehab_env import ENV_ID
from rehab_env.env import RehabArmEnv
from rehab_env.human import DISTRIBUTIONS, HumanProfile, PersonDistribution


@pytest.fixture(scope="module", params=["sac", "ppo"])
def trained(request, tmp_path_factory):
    """A few hundred steps of real training, saved to disk."""
    algo = request.param
    cfg = config_from_hyperparams(algo, seed=0, n_timesteps=300)
    small = {"learning_starts": 100} if algo == "sac" else {"n_steps": 64, "batch_size": 64}
    cfg = dataclasses.replace(
        cfg,
        n_envs=min(cfg.n_envs, 2),
        eval_freq=150,
        eval_episodes=1,
        algo_kwargs={**cfg.algo_kwargs, **small},
    )
    out = tmp_path_factory.mktemp(algo)
    model_path = train(cfg, out, progress_bar=False)
    return algo, out, model_path


@pytest.mark.slow
@pytest.mark.xdist_group("trained")
def test_training_writes_model_config_logs_and_normalisation(trained):
    algo, out, model_path = trained
    assert model_path.exists() and (out / "config.json").exists() and (out / "evaluations.npz").exists()
    assert (out / "vecnormalize.pkl").exists()  # both YAMLs normalise observations
    assert any(out.glob("*.monitor.csv")) and any((out / "tb").rglob("events.out.tfevents*"))


@pytest.mark.slow
@pytest.mark.xdist_group("trained")
def test_save_then_load_gives_identical_deterministic_actions(trained):
    algo, out, _ = trained
    a, b = SB3Policy(out), SB3Policy(out)
    obs = np.random.default_rng(0).normal(size=(16, OBS_SIZE)).astype(np.float32)
    np.testing.assert_array_equal(a.act(obs), b.act(obs))


@pytest.mark.slow
@pytest.mark.xdist_group("trained")
def test_sb3_policy_normalises_exactly_as_stable_baselines3_does(trained):
    """Our wrapper against SB3's own load path: VecNormalize.load + model.predict."""
    from stable_baselines3.common.vec_env import VecNormalize

    algo, out, _ = trained
    venv = VecNormalize.load(str(out / "vecnormalize.pkl"), make_vec_env(RehabArmEnv, n_envs=1))
    venv.training = False
    model = {"sac": SAC, "ppo": PPO}[algo].load(out / "model.zip", device="cpu")
    obs = np.random.default_rng(1).normal(scale=0.3, size=(8, OBS_SIZE))
    expected = model.predict(venv.normalize_obs(obs), deterministic=True)[0]
    np.testing.assert_allclose(SB3Policy(out).act(obs), expected, rtol=1e-6, atol=1e-6)


@pytest.mark.slow
@pytest.mark.xdist_group("trained")
def test_sb3_policy_passes_the_shared_interface_and_evaluate_policy(trained):
    _, out, _ = trained
    pol = SB3Policy(out)
    pol.reset(seed=3)
    single = pol.act(np.zeros(OBS_SIZE))
    batch, state = pol.predict(np.zeros((4, OBS_SIZE)), state=None, episode_start=np.ones(4, bool))
    assert single.shape == (2,) and batch.shape == (4, 2) and state is None
    assert single.dtype == np.float32 and np.all(np.abs(batch) <= 1.0)
    with pytest.raises(ValueError, match="takes 19 entries in the last axis"):
        pol.act(np.zeros(5))
    venv = make_vec_env(RehabArmEnv, n_envs=2, seed=0)
    mean, std = evaluate_policy(pol, venv, n_eval_episodes=2)
    assert np.isfinite(mean)


def test_missing_model_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no trained model"):
        SB3Policy(tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_training_on_the_batched_arms_gives_the_model_of_single_envs(algo, tmp_path):
    """vec_env="batched" (BatchedRehabArm) and "dummy" (DummyVecEnv of RehabArmEnv) feed the
    algorithm the same numbers, so the trained weights are equal bit for bit."""
    import torch

    from agents.policy import ALGORITHMS

    small = {"n_steps": 64, "batch_size": 64} if algo == "ppo" else {"learning_starts": 100}
    weights = {}
    for vec_env in ("dummy", "batched"):
        cfg = config_from_hyperparams(algo, seed=0, n_timesteps=300, n_envs=2)
        cfg = dataclasses.replace(
            cfg, vec_env=vec_env, eval_freq=150, eval_episodes=2, algo_kwargs={**cfg.algo_kwargs, **small}
        )
        train(cfg, tmp_path / vec_env, progress_bar=False)
        model = ALGORITHMS[algo].load(tmp_path / vec_env / "model.zip", device="cpu")
        weights[vec_env] = model.policy.state_dict()
    assert weights["dummy"].keys() == weights["batched"].keys()
    for key, value in weights["dummy"].items():
        assert torch.equal(value, weights["batched"][key]), key
    evaluations = [np.load(tmp_path / v / "evaluations.npz")["results"] for v in ("dummy", "batched")]
    np.testing.assert_array_equal(*evaluations)


def test_train_config_rejects_bad_values():
    cfg = config_from_hyperparams("ppo")
    for field, value in [("vec_env", "subproc"), ("n_envs", 0), ("n_timesteps", -5), ("eval_freq", -1)]:
        with pytest.raises(ValueError, match=field):
            dataclasses.replace(cfg, **{field: value})


def test_hyperparameters_are_in_the_rl_zoo3_layout():
    for algo in ("sac", "ppo"):
        hp = load_hyperparams(algo)
        assert "n_timesteps" in hp and hp["env_kwargs"]["human_distribution"] == "train"
    with pytest.raises(ValueError, match="algo"):
        load_hyperparams("dqn")


@settings(deadline=None, max_examples=50)
@given(st.lists(st.floats(0.0, 500.0), min_size=2, max_size=60), st.floats(1e-3, 0.1))
def test_passivity_filter_bounds_rises_and_never_blocks_a_decrease(requests, dx):
    f = StiffnessRateLimiter(5.0, 50.0, 0.01)
    f.reset([10.0, 10.0])
    k_prev = np.array([10.0, 10.0])
    for r in requests:
        k = f(np.array([r, r]), [dx, dx], [0.0, 0.0])
        assert np.all(k <= k_prev * f.growth * (1 + 1e-12))  # never faster than exp(2 alpha dt)
        if r <= k_prev[0]:
            np.testing.assert_allclose(k, r)  # a decrease passes untouched
        assert f.tank >= -1e-12
        k_prev = k


def test_passivity_filter_keeps_a_decrease_on_one_axis_while_cutting_a_rise_on_the_other():
    f = StiffnessRateLimiter(5.0, 50.0, 0.01, tank_initial=0.0)
    f.reset([400.0, 10.0])
    k = f([10.0, 400.0], [0.05, 0.05], [0.0, 0.0])  # x falls, y would rise; the tank is empty
    assert k[0] == 10.0  # the decrease is never blocked
    assert k[1] == pytest.approx(10.0)  # the unpaid rise is cut


def test_passivity_filter_needs_positive_k_min():
    with pytest.raises(ValueError, match="k_min > 0"):
        RehabArmEnv(k_min=0.0, passivity_filter=True)


def test_passivity_bound_follows_kronander_billard():
    f = StiffnessRateLimiter(5.0, 50.0, 0.01, alpha_fraction=0.9, tank_initial=1e9, tank_max=1e9)
    assert f.alpha == pytest.approx(0.9 * 50.0 / 5.0)
    f.reset([10.0, 10.0])
    steps = 0
    while f.stiffness[0] < 400.0:
        f([400.0, 400.0], [0.0, 0.0], [0.0, 0.0])
        steps += 1
    # 10 -> 400 N/m needs ln(40) / (2 alpha dt) steps
    assert steps == int(np.ceil(np.log(40.0) / (2 * f.alpha * 0.01)))


def test_unfiltered_flipping_drains_the_energy_margin_and_the_filter_keeps_it():
    flips = [np.full(2, a, np.float32) for a in [-1.0, 1.0] * 50]
    margins = {}
    for filt in (False, True):
        env = RehabArmEnv(passivity_filter=filt, human={"participation": 0.0})
        env.reset(seed=0)
        margins[filt] = min(env.step(a)[4]["energy_margin"] for a in flips)
    assert margins[False] < 0.0 <= margins[True]


def test_heldout_people_are_data_and_disjoint_from_training_streams():
    people = heldout.load()
    held = {json.dumps(p["profile"], sort_keys=True) for p in people}
    env = RehabArmEnv(human_distribution="train")
    for seed in [
        *range(8),
        *range(10_000, 10_008),
        heldout.HELDOUT_SEED,
    ]:  # training, eval, and the bare seed
        env.reset(seed=seed)
        for _ in range(3):  # the first people of each stream
            assert json.dumps(env.profile.to_dict(), sort_keys=True) not in held
            env.reset()
    groups = {p["group"] for p in people}
    assert groups == set(heldout.GROUPS)
    assert len({p["id"] for p in people}) == len(people) == sum(n for _, n in heldout.GROUPS.values())
    assert all(p["seed"][0] == heldout.HELDOUT_SEED for p in people)
    assert heldout.generate() == people  # the committed file is what the code draws

    def mean_k(group):
        return np.mean(
            [HumanProfile.from_dict(p["profile"]).stiffness for p in people if p["group"] == group]
        )

    assert mean_k("ood_low_participation") < 0.6 * mean_k("in_distribution")  # below the training range
    drops = [
        HumanProfile.from_dict(p["profile"]).effort_schedule
        for p in people
        if p["group"] == "ood_effort_drop"
    ]
    assert all(
        s.kind == "step" and s.end_value == DISTRIBUTIONS["ood_effort_drop"].effort_drop_to for s in drops
    )


def test_person_distribution_is_seeded_and_rejects_unknown_keys():
    d = PersonDistribution.get("train")
    a = d.sample(np.random.default_rng(4))
    assert a == d.sample(np.random.default_rng(4)) and a != d.sample(np.random.default_rng(5))
    with pytest.raises(ValueError, match="unknown person distribution key"):
        PersonDistribution.get({"participation": [0, 1], "mood": 3})
    with pytest.raises(ValueError, match="unknown person distribution"):
        PersonDistribution.get("sleepy")
    env = RehabArmEnv(human_distribution="train")
    _, i1 = env.reset(seed=1)
    _, i2 = env.reset(seed=1)
    np.testing.assert_array_equal(i1["human_stiffness"], i2["human_stiffness"])
    assert ENV_ID == "rehab_env/RehabArm-v0"
