"""Training budget benchmark: wall time of a training run and whether it beats the paper.

    python -m experiments.train_benchmark --algo sac [--timesteps N] [--people 30]

Trains from the YAML (as `rehab train`) into a temporary directory, timing it, then
evaluates the final model and the paper's adaptive law on the in-distribution held-out
people. Prints the wall time, steps per second and both rewards with 95 % CIs. Not a test:
run it on an otherwise idle machine and put the figures in README.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from agents.config import ALGOS, config_from_hyperparams
from agents.registry import make_policy
from agents.train import train
from experiments import heldout
from experiments.episodes import run_policy_episode
from experiments.stats import mean_ci
from rehab_env.env import RehabArmEnv


def evaluate(policy: str, people: list[dict]) -> tuple[float, float, float]:
    """Mean reward and 95 % CI of the registry's ``policy`` over ``people``."""
    env = RehabArmEnv()
    pol = make_policy(policy, env)
    rewards = [
        run_policy_episode(env, pol, i, {"human": p["profile"]}).reward.mean() for i, p in enumerate(people)
    ]
    return mean_ci(np.asarray(rewards))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--algo", choices=ALGOS, default="sac", help="the algorithm to train")
    parser.add_argument("--timesteps", type=int, default=None)
    parser.add_argument("--people", type=int, default=30)
    args = parser.parse_args(argv)
    config = config_from_hyperparams(args.algo, seed=0, n_timesteps=args.timesteps)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        train(config, Path(tmp), progress_bar=False)
        wall = time.perf_counter() - start
        people = [p for p in heldout.load() if p["group"] == "in_distribution"][: args.people]
        learned = evaluate(f"model:{tmp}", people)
    paper = evaluate("adaptive", people)
    rate = config.n_timesteps / wall
    print(f"{args.algo}: {config.n_timesteps} steps in {wall:.0f} s wall ({rate:.0f} steps/s)")
    print(
        f"held-out mean reward: {args.algo} {learned[0]:.4f} [{learned[1]:.4f}, {learned[2]:.4f}], "
        f"paper's adaptive law {paper[0]:.4f} [{paper[1]:.4f}, {paper[2]:.4f}]"
    )
    print("beats the paper's law (non-overlapping 95 % CIs):", learned[1] > paper[2])


if __name__ == "__main__":
    main()
