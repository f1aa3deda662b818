"""The optimum as a baseline: a privileged planner that searches K_r through the simulator.

Eq. 15 fed the true impedance (the "oracle") is not an optimum; this module gives one to
measure every policy against. For one person and one episode seed the planner knows the
person (their profile) and the sensor-noise realisation (the seed), and searches the whole
episode's stiffness schedule, open loop, through the simulator itself:

* **Evaluation.** ``population`` copies of the arm step together
  (:class:`~rehab_env.vector.BatchedArms` on compiled physics: one compiled call per action
  for every arm; bit-identical to as many single :class:`~rehab_env.env.RehabArmEnv` s),
  every copy given the same person and the same seed, so they share the noise and differ
  only by their actions: each candidate schedule is scored exactly on the episode a policy
  would face (tests: every step's reward is a plain env's bit for bit, on every batch
  physics; the optimum's actions replayed in a plain ``RehabArmEnv`` give its reward).
* **Baselines, first.** The paper's law (``adaptive``) and the oracle run as themselves
  (closed loop, in a plain env), and the constant grid (:data:`CONSTANT_GRID`,
  ``ConstantStiffness``, whose action ignores what it observes) open loop on the search's
  arms, the plain env's numbers bit for bit (a test); their action sequences are recorded.
  The best constant is a reported baseline, and every baseline's sequence is a candidate,
  so the optimum is never worse than any of them.
* **Search: the cross-entropy method** (Rubinstein 1999) over the schedule in action
  space [-1, 1] (``action_to_stiffness`` maps it to [k_min, k_max]), both axes. The
  schedule is ``knots`` values per axis at equal times, linearly interpolated (11 knots:
  one a second; ``shape="constant"``: equal segments, each held; ``knots=None``: one value
  per action, the full rate). The Gaussian's mean starts at the best constant, its
  deviation at ``sigma``; the first population also holds the law's and the oracle's
  sequences (their least-squares knots enter the update when they are elites). Each
  knot's elites are the ``elite_fraction`` best *for that knot*: ranked by the reward over
  the steps the knot acts on (``credit="window"``), so that a sample's harmful change at
  9 s does not count against its good change at 1 s (an episode-wide ranking found half
  the gain for the same cost, and a reward-to-go ranking, PI^2's, three quarters); the
  last elites compete again (``keep_elites``). Mean and deviation move to the elites'
  (``smoothing``: the weight of the new values), the deviation never below ``min_sigma``.
  The result is the best schedule ever evaluated, by its whole episode's reward.
* **What it is.** On one episode (a known person, a known noise realisation, deterministic
  physics) every policy, whatever it observes, produces one action sequence, so the best
  open-loop schedule bounds every policy's reward on that episode from above; closed loop
  and receding horizon add nothing here. The search may miss the best schedule: the
  optimum found is a lower bound of that bound, so the regrets are lower bounds of the
  true regrets (a negative regret says the planner missed; ``beats_optimum`` counts them).
  Its privilege is the future: a policy that does not know the noise and the person cannot
  be expected to reach it exactly.
* **Cost, capped**: ``population x iterations`` episodes (16 x 8 by default) plus the 7
  baselines and one replay per person; each person's wall seconds and episodes are in
  ``optimum_runs.csv``. The physics is nearly all of it: ``python -m
  experiments.benchmarks.planner_bench`` measures a planned episode's CPU against its
  ``mj_step`` count at MuJoCo's own speed.
* **Safety stops: the planner sees the penalty.** A schedule the safety monitor stops
  (:mod:`controllers.safety`) scores what a plain env gives it: the episode ends at the
  stopping step, whose reward carries the stop penalty (10 per action step left), and its
  episode-mean reward is over the steps it ran (:class:`Evaluator` scores the steps after an
  arm's stop with that mean, so their mean is the env's and the window credit charges every
  knot from the stop on). Such a schedule therefore loses to every baseline that runs to its
  end, and the optimum is stopped only where every candidate was; ``optimum_runs.csv`` says
  whether it was (``safety_stops``, ``stop_time``) and whether each baseline was
  (``law_safety_stops``, ``oracle_safety_stops``, ``best_constant_safety_stops``).

:func:`run` plans for Table 3's people (:func:`experiments.evaluation.suites.table3_person`, seeds 0-9,
p = 1, K_r at 100 Hz: 1000 actions, a knot parameterisation is needed) and the 30
in-distribution held-out people (:mod:`experiments.evaluation.heldout`, the default env at 10 Hz, as
:mod:`experiments.evaluation.compare` runs them: seed = the person's index), writes
``optimum_runs.csv`` (one row per person: the optimum's metrics, the best constant, the
law's and oracle's rewards, the planner's wall seconds and episodes), then :func:`regret`
and the Pareto figure. :func:`regret` reads ``table3_runs.csv`` and ``compare_runs.csv``
(when present) and writes ``regret_runs.csv`` (per person and policy: optimum minus the
policy's mean reward) and ``regret.csv`` (per set of people and policy: mean and median
regret, the ratio to the paper's law's regret, the goal "regret <= 10 % of the law's", never
met by a policy the safety monitor stopped, and ``safety_stops``: the policy's stopped episodes).
A policy's runs are only compared with an optimum planned on the same episodes: the law's
reward in the policy table must equal the planner's own run of the law (``consistent``).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agents.registry import parse_policy
from controllers.observation import OBS_SIZE
from controllers.policies import Policy
from controllers.stiffness import action_to_stiffness
from experiments import REPO
from experiments.evaluation import heldout
from experiments.evaluation.episodes import episode_metrics, run_policy_episode
from experiments.evaluation.pareto import write_pareto
from experiments.evaluation.suites import TABLE3_ENV_KWARGS, table3_person
from experiments.io import plt, save_figure, write_table
from experiments.parallel import run_jobs
from experiments.stats import STOPS, mean_ci
from rehab_env.env import RehabArmEnv
from rehab_env.vector import BatchedArms, BatchSnapshot, RehabArmVectorEnv

#: The constant stiffnesses tried first (N/m); the best of them starts the search.
CONSTANT_GRID = (10.0, 30.0, 100.0, 200.0, 400.0)
#: The closed-loop policies whose recorded action sequences join the first population.
LAW, ORACLE = "adaptive", "oracle"
CREDITS, SHAPES = ("window", "to_go", "episode"), ("linear", "constant")


@dataclass(frozen=True)
class PlannerSettings:
    """The cross-entropy method's settings; the defaults keep :func:`run` on 40 people to
    about 3 min on 2 cores (16 x 8 = 128 episodes per person, plus 7 baselines).

    Attributes:
        population: schedules per iteration (arms simulated together).
        iterations: CEM iterations (0: the best baseline).
        knots: values per axis over the episode (None: one per action, the full rate).
        shape: ``"linear"`` (knots at equal times, linearly interpolated) or
            ``"constant"`` (equal segments, each held).
        elite_fraction: the fraction of a population that moves the distribution.
        sigma: the first standard deviation, action units (1 = (k_max - k_min) / 2).
        min_sigma: the floor of the standard deviation.
        smoothing: the weight of the elites' mean and deviation in each update.
        credit: how each knot's elites are chosen: ``"window"`` by the reward over the
            steps the knot acts on; ``"to_go"`` by the reward from its first step to the
            end (it cannot change what came before; PI^2's cost-to-go, Theodorou, Buchli
            & Schaal 2010); ``"episode"``: by the episode's reward (plain CEM).
        keep_elites: the last iteration's elites compete again with the new population.
        rng_seed: seed of the sampler's generator (restart r draws from ``rng_seed + r``).
        restarts: independent CEM runs, each from the best constant with its own generator;
            the best schedule of all of them is refined.
        refine_rounds: the most rounds of the local refinement that follows (0: none), a
            coordinate ascent on the knots (:func:`refine_schedule`).
        refine_step: its first change per knot, action units.
        refine_min_step: the refinement ends when a round without gain has halved its step
            below this (converged at that resolution), or after ``refine_rounds`` rounds.
    """

    population: int = 16
    iterations: int = 8
    knots: int | None = 11
    shape: str = "linear"
    elite_fraction: float = 0.25
    sigma: float = 0.7
    min_sigma: float = 0.05
    smoothing: float = 0.8
    credit: str = "window"
    keep_elites: bool = True
    rng_seed: int = 0
    restarts: int = 1
    refine_rounds: int = 0
    refine_step: float = 0.1
    refine_min_step: float = 0.0125

    def __post_init__(self) -> None:
        if self.population < 2 or self.iterations < 0:
            raise ValueError(
                f"need population >= 2 and iterations >= 0, got {self.population}, {self.iterations}"
            )
        if not 0 < self.elite_fraction <= 1 or not 0 < self.smoothing <= 1:
            raise ValueError(
                f"elite_fraction and smoothing must be in (0, 1], got {self.elite_fraction}, {self.smoothing}"
            )
        if not 0 <= self.min_sigma <= self.sigma:
            raise ValueError(f"need 0 <= min_sigma <= sigma, got {self.min_sigma}, {self.sigma}")
        if self.restarts < 1 or self.refine_rounds < 0 or not 0 < self.refine_min_step <= self.refine_step:
            raise ValueError(
                f"need restarts >= 1, refine_rounds >= 0 and 0 < refine_min_step <= refine_step, got "
                f"{self.restarts}, {self.refine_rounds}, {self.refine_min_step}, {self.refine_step}"
            )
        if self.credit not in CREDITS or self.shape not in SHAPES:
            raise ValueError(f"credit must be one of {CREDITS} and shape one of {SHAPES}, got "
                             f"{self.credit!r}, {self.shape!r}")  # fmt: skip

    @property
    def n_elite(self) -> int:
        return max(1, int(round(self.elite_fraction * self.population)))

    def doubled(self) -> PlannerSettings:
        """Twice the search (the convergence check, :mod:`experiments.evaluation.convergence`):
        twice the CEM iterations and restarts, and twice the refinement, in rounds and in
        resolution (half ``refine_min_step``: an ascent that ended at its step floor gets one
        more halving, not only rounds it would not use)."""
        return replace(self, iterations=2 * self.iterations, restarts=2 * self.restarts,
                       refine_rounds=2 * self.refine_rounds,
                       refine_min_step=self.refine_min_step / 2)  # fmt: skip


class Schedule:
    """A policy that plays a fixed action sequence, one row per step (``Policy`` interface)."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions = np.asarray(actions, dtype=float)
        self.k = 0

    def reset(self, seed: int | None = None) -> None:
        self.k = 0

    def act(self, obs: Any) -> Any:
        if self.k >= len(self.actions):
            raise IndexError(f"the schedule has {len(self.actions)} actions; the episode asked for more")
        self.k += 1
        return self.actions[self.k - 1]

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:  # fmt: skip
        return self.act(observation), state


class Recorder(Schedule):
    """Wraps a policy and records every action it returns (as float64, exactly)."""

    def __init__(self, policy: Policy) -> None:
        super().__init__(np.zeros((0, 2)))
        self.policy: Policy = policy
        self.recorded: list[np.ndarray] = []

    def reset(self, seed: int | None = None) -> None:
        self.recorded = []
        self.policy.reset(seed=seed)

    def act(self, obs: Any) -> Any:
        a = np.asarray(self.policy.act(obs), dtype=float)
        self.recorded.append(a)
        return a


def policy_episode(
    name: str, profile: dict, seed: int, env_kwargs: dict[str, Any] | None = None
) -> tuple[np.ndarray, dict[str, float]]:
    """One closed-loop episode of registry policy ``name`` (``constant:K``, ``adaptive``,
    ``oracle``...) with the person ``profile`` and episode ``seed``: its action sequence
    (n_steps, 2) and :func:`~experiments.evaluation.episodes.episode_metrics`. An episode the
    safety monitor stopped is padded with its last action to n_steps: played open loop (the
    same actions, the same seed) it stops at the same step, with the same reward."""
    spec = parse_policy(name)
    env = RehabArmEnv(**{**(env_kwargs or {}), **spec.env_kwargs})
    rec = Recorder(spec.build(env))
    df = run_policy_episode(env, rec, seed, {"human": profile})
    actions = np.array(rec.recorded)
    pad = np.repeat(actions[-1:], env.n_steps - len(actions), axis=0)
    return np.concatenate([actions, pad]), episode_metrics(df, env.k_min, env.k_max)


def replay(
    actions: np.ndarray, profile: dict, seed: int, env_kwargs: dict[str, Any] | None = None
) -> dict[str, float]:
    """The metrics of ``actions`` played open loop in a plain ``RehabArmEnv`` (the check
    of a planned reward)."""
    env = RehabArmEnv(**(env_kwargs or {}))
    df = run_policy_episode(env, Schedule(actions), seed, {"human": profile})
    return episode_metrics(df, env.k_min, env.k_max)


class Evaluator:
    """Scores action sequences on one episode: ``n`` arms with the same person and seed.

    ``evaluator(actions)`` with ``actions`` (m, n_steps, 2) in [-1, 1] returns the per-step
    rewards (m, n_steps) of eq. 8 (float64, as the single env returns them); ``m`` may be
    any number (chunks of ``n`` arms; a last, shorter chunk steps only its arms). Where the
    safety monitor stopped an arm (or its simulation diverged: ``terminated``), its stopping
    step carries the stop penalty as the env gives it and every later step scores that
    episode's mean over the steps it ran, so a row's mean is the plain env's episode-mean
    reward, penalty included. After each call ``steps`` (m,): the steps each row ran
    (``n_steps`` to its end), ``stopped`` (m,): which rows were stopped.

    The arms are :class:`~rehab_env.vector.BatchedArms` (``physics="compiled"``: every arm's
    whole action in one compiled call, :mod:`rehab_env.hotpath`; ``"loop"`` gives the same
    numbers bit for bit), ``threads`` of them at once (1: the planner's jobs
    already fill the cores). The arms are reset once, for the first episode; every later one
    starts from that reset put back (:meth:`BatchedArms.snapshot`: every arm has the same person and
    seed, so every episode starts there). Each step advances only the arms still running
    (:func:`advance`): an arm stopped, or a chunk's unused arm, costs no physics, and no arm
    is reset at its episode's end."""

    def __init__(
        self,
        profile: dict,
        seed: int,
        n: int,
        env_kwargs: dict[str, Any] | None = None,
        physics: str = "compiled",
        threads: int = 1,
    ) -> None:
        self.vec = RehabArmVectorEnv(n, physics=physics, threads=threads, **(env_kwargs or {}))
        self.profile, self.seed, self.n = profile, int(seed), int(n)
        self.n_steps = int(self.vec.batch.n_steps)
        self.episodes = 0
        self.stopped = np.zeros(0, dtype=bool)
        self.steps = np.zeros(0, dtype=int)
        self._start: BatchSnapshot | None = None

    def __call__(self, actions: np.ndarray) -> np.ndarray:
        actions = np.asarray(actions, dtype=float)
        if actions.ndim != 3 or actions.shape[1:] != (self.n_steps, 2):
            raise ValueError(f"actions must be (m, {self.n_steps}, 2), got shape {actions.shape}")
        out = np.empty(actions.shape[:2])
        self.steps = np.zeros(len(actions), dtype=int)
        for lo in range(0, len(actions), self.n):
            chunk = actions[lo : lo + self.n]
            rewards, self.steps[lo : lo + len(chunk)] = self._episode(chunk)
            out[lo : lo + len(chunk)] = rewards
            self.episodes += len(chunk)
        self.stopped = self.steps < self.n_steps
        return out

    def _episode(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The per-step rewards of the first ``len(actions)`` arms (the steps after an arm's
        stop: its mean) and the steps each ran before it ended (``n_steps`` for one that ran
        to its end)."""
        m, n = len(actions), self.n
        if self._start is None:  # the first episode: every arm reset, then remembered
            self.vec.reset(seed=[self.seed] * n, options={"human": self.profile})
            self._start = self.vec.batch.snapshot()
        else:  # the same reset again: the arms put back as it left them
            self.vec.batch.restore(self._start)
        batch, rewards = self.vec.batch, np.empty((m, self.n_steps))
        steps = np.full(m, self.n_steps)
        step_actions = np.zeros((n, 2))  # the arms past the chunk's are not stepped
        live = np.arange(m)
        for k in range(self.n_steps):
            step_actions[:m] = actions[:, k]
            reward, terminated = advance(batch, step_actions, None if len(live) == n else live)
            rewards[live, k] = reward
            if terminated.any():  # stopped by the monitor (or diverged) here: not stepped again
                steps[live[terminated]] = k + 1
                live = live[~terminated]
                if not live.size:
                    break
        for i in np.flatnonzero(steps < self.n_steps):
            rewards[i, steps[i] :] = rewards[i, : steps[i]].mean()  # the env's mean, over the steps run
        return rewards, steps

    def close(self) -> None:
        self.vec.close()


def advance(
    batch: BatchedArms, actions: np.ndarray, rows: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """One action of the arms ``rows`` of ``batch`` (sorted; every arm when None), the
    others untouched, none reset: their rewards (float64, the stop penalty included) and
    whether each ended by termination (``actions``: one row per arm of the batch). The
    batch's own step without its autoreset (``RehabArmVectorEnv``'s ``NEXT_STEP`` step of
    some arms runs the same)."""
    _, reward, terminated, _, _ = batch._advance(actions, rows)
    return reward, terminated


def basis(n_steps: int, knots: int | None, shape: str = "constant") -> np.ndarray:
    """The schedule's basis (n_steps, n_knots): ``actions = basis @ knot_values``.

    ``shape="constant"``: ``knots`` equal segments, each held (``knots=None``: one value per
    action, the full rate); ``"linear"``: ``knots`` values at equal times from the first to
    the last action, linearly interpolated between them."""
    n = n_steps if knots is None else int(knots)
    if not 1 <= n <= n_steps:
        raise ValueError(f"knots must be in [1, {n_steps}] (the episode's actions) or None, got {knots!r}")
    if shape == "constant":
        return np.eye(n)[np.arange(n_steps) * n // n_steps]
    if shape == "linear":
        if n < 2:
            raise ValueError("a linear schedule needs knots >= 2")
        t = np.arange(n_steps) * (n - 1) / (n_steps - 1)
        return np.maximum(0.0, 1.0 - np.abs(t[:, None] - np.arange(n)[None, :]))
    raise ValueError(f"shape must be 'constant' or 'linear', got {shape!r}")


def project(actions: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The knot values (n_knots, 2) whose schedule is nearest (least squares) to ``actions``
    (n_steps, 2), clipped to [-1, 1]."""
    return np.clip(np.linalg.lstsq(b, actions, rcond=None)[0], -1.0, 1.0)


def baselines(
    profile: dict, seed: int, env_kwargs: dict[str, Any] | None, evaluate: Evaluator
) -> dict[str, tuple[np.ndarray, dict[str, float]]]:
    """Name -> (action sequence, metrics) of the constant grid, the law and the oracle. The law
    and the oracle run closed loop in plain envs (:func:`policy_episode`: every metric); a
    constant acts the same whatever it observes, so the grid runs open loop on ``evaluate``'s
    arms (:func:`constant_episodes`: ``mean_reward`` and ``safety_stops``, the plain env's)."""
    return {**constant_episodes(evaluate),
            **{name: policy_episode(name, profile, seed, env_kwargs) for name in (LAW, ORACLE)}}  # fmt: skip


def constant_episodes(evaluate: Evaluator) -> dict[str, tuple[np.ndarray, dict[str, float]]]:
    """``constant:K`` of :data:`CONSTANT_GRID` -> (its action sequence, ``{"mean_reward",
    "safety_stops"}``), scored on ``evaluate``'s arms: the action is the policy's own (float32,
    as it acts in a plain env), the mean is over the steps run (a stopped episode's: its
    penalty included), as :func:`policy_episode` gives them, bit for bit (a test)."""
    env = evaluate.vec.batch.envs[0]
    names = [f"constant:{k:g}" for k in CONSTANT_GRID]
    obs = np.zeros(OBS_SIZE, dtype=np.float32)  # a constant ignores it
    acts = [np.asarray(parse_policy(name).build(env).act(obs), dtype=float) for name in names]
    seqs = np.stack([np.repeat(a[None], evaluate.n_steps, axis=0) for a in acts])
    rewards = evaluate(seqs)
    return {
        name: (seq, {"mean_reward": float(r[:steps].mean()), "safety_stops": float(stopped)})
        for name, seq, r, steps, stopped in zip(
            names, seqs, rewards, evaluate.steps, evaluate.stopped, strict=True
        )
    }


def plan(
    person_profile: dict,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    population: int = PlannerSettings.population,
    iterations: int = PlannerSettings.iterations,
    knots: int | None = PlannerSettings.knots,
    rng_seed: int = PlannerSettings.rng_seed,
    *,
    physics: str = "compiled",
    threads: int = 1,
    **settings: Any,
) -> tuple[np.ndarray, float, dict[str, Any]]:
    """The best stiffness schedule found for one person and episode seed.

    ``settings``: the other fields of :class:`PlannerSettings`; ``physics`` and ``threads``:
    the :class:`Evaluator`'s arms (every physics gives the same result bit for bit). Returns
    ``(actions, reward, info)``: the action sequence (n_steps, 2) in [-1, 1]; its episode-mean reward
    (eq. 8: what a plain ``RehabArmEnv`` gives for it with ``seed`` and the person); and
    ``info``: ``best_constant`` (N/m) and ``best_constant_reward``, every baseline's reward
    (``rewards``, registry names), whether the safety monitor stopped it (``safety_stops``, 1 or
    0) and its action sequence (``baseline_actions``), ``source``
    (the winner: ``"cem"``, ``"cem:R"`` for restart R, or a baseline's name, with ``"+refined"``
    where the refinement improved it), ``history`` (the best reward after each iteration of
    each restart, then after the refinement), ``refine_rounds`` (the rounds it ran),
    ``episodes`` simulated (baselines included), ``wall_s`` and ``settings``.
    Same arguments, same result."""
    cfg = PlannerSettings(population, iterations, knots, rng_seed=rng_seed, **settings)
    start = time.perf_counter()
    evaluate = Evaluator(person_profile, seed, cfg.population, env_kwargs, physics, threads)
    try:
        base = baselines(person_profile, seed, env_kwargs, evaluate)
        searched = -evaluate.episodes  # the episodes of the search alone
        rewards = {name: m["mean_reward"] for name, (_, m) in base.items()}
        stops = {name: m["safety_stops"] for name, (_, m) in base.items()}
        k_best = max((n for n in base if n.startswith("constant:")), key=lambda n: rewards[n])
        winner = max([k_best, LAW, ORACLE], key=lambda n: rewards[n])  # the first of equals
        best = Best(base[winner][0], rewards[winner], winner)
        history = []
        for r in range(cfg.restarts):  # restart r: its own generator; restart 0 is the plain CEM's
            run = replace(cfg, rng_seed=cfg.rng_seed + r)
            history += search(evaluate, run, base[k_best][0][0], [base[LAW][0], base[ORACLE][0]], best,
                              "cem" if r == 0 else f"cem:{r}")  # fmt: skip
        refined = 0
        if cfg.refine_rounds:
            actions, reward, refined = refine_schedule(
                evaluate, best.actions, best.reward, cfg.knots, cfg.refine_rounds, cfg.refine_step,
                cfg.refine_min_step,
            )  # fmt: skip
            best.offer(actions[None], np.array([reward]), f"{best.source}+refined")
            history.append(best.reward)
        searched += evaluate.episodes
    finally:
        evaluate.close()
    info = {
        "best_constant": float(k_best.split(":")[1]),
        "best_constant_reward": rewards[k_best],
        "rewards": rewards,
        "safety_stops": stops,
        "baseline_actions": {name: a for name, (a, _) in base.items()},
        "source": best.source,
        "history": history,
        "refine_rounds": refined,
        "episodes": len(base) + searched,
        "wall_s": time.perf_counter() - start,
        "settings": asdict(cfg),
    }
    return best.actions, best.reward, info


@dataclass
class Best:
    """The best schedule evaluated so far: its actions, reward and where it came from."""

    actions: np.ndarray
    reward: float
    source: str

    def offer(self, seqs: np.ndarray, scores: np.ndarray, source: str) -> None:
        top = int(np.argmax(scores))
        if scores[top] > self.reward:
            self.actions, self.reward, self.source = seqs[top].copy(), float(scores[top]), source


def search(
    evaluate: Evaluator,
    cfg: PlannerSettings,
    start: np.ndarray,
    seeded: list[np.ndarray],
    best: Best,
    source: str = "cem",
) -> list[float]:
    """The cross-entropy method from a constant action ``start`` (2,), with the sequences
    ``seeded`` in the first population; updates ``best`` (naming ``source``); the best reward
    per iteration."""
    b = basis(evaluate.n_steps, cfg.knots, cfg.shape)
    rng = np.random.default_rng(cfg.rng_seed)
    mean = np.broadcast_to(start, (b.shape[1], 2)).astype(float)
    std = np.full_like(mean, cfg.sigma)
    kept: tuple[np.ndarray, np.ndarray] | None = None
    history = []
    for it in range(cfg.iterations):
        knot_values = np.clip(mean + std * rng.standard_normal((cfg.population, *mean.shape)), -1.0, 1.0)
        seqs = np.einsum("sk,pka->psa", b, knot_values)
        if it == 0:  # the law's and the oracle's own sequences (their knots: a projection)
            for i, s in enumerate(seeded[: cfg.population]):
                seqs[i], knot_values[i] = s, project(s, b)
        step_rewards = evaluate(seqs)
        best.offer(seqs, step_rewards.mean(axis=1), source)
        kept = elites(knot_values, knot_scores(step_rewards, b, cfg.credit), cfg, kept)
        mean = cfg.smoothing * kept[0].mean(axis=0) + (1 - cfg.smoothing) * mean
        std = np.maximum(cfg.smoothing * kept[0].std(axis=0) + (1 - cfg.smoothing) * std, cfg.min_sigma)
        history.append(best.reward)
    return history


# ------------------------------------------------------------------ the local refinement
def candidates(
    current: np.ndarray, hats: np.ndarray, step: float
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Every change of one refinement round (c, n_steps, 2): ``current`` plus ``+-step`` times
    each knot's hat (``hats``: (n_steps, n_knots)) on each axis, clipped to [-1, 1], those
    that change nothing (clipped away) dropped; and each one's (knot, axis)."""
    seqs, where = [], []
    for j in range(hats.shape[1]):
        for axis in range(current.shape[1]):
            for sign in (1.0, -1.0):
                c = current.copy()
                c[:, axis] = np.clip(c[:, axis] + sign * step * hats[:, j], -1.0, 1.0)
                if not np.array_equal(c, current):
                    seqs.append(c)
                    where.append((j, axis))
    return np.array(seqs).reshape(-1, *current.shape), where


def combine(current: np.ndarray, seqs: np.ndarray, scores: np.ndarray, where: list[tuple[int, int]],
            reward: float) -> np.ndarray | None:  # fmt: skip
    """The best improving change of every (knot, axis) applied together to ``current`` (their
    differences summed, clipped to [-1, 1]); None where fewer than two improve."""
    best: dict[tuple[int, int], int] = {}
    for i, key in enumerate(where):
        if scores[i] > reward and (key not in best or scores[i] > scores[best[key]]):
            best[key] = i
    if len(best) < 2:
        return None
    return np.clip(current + sum(seqs[i] - current for i in best.values()), -1.0, 1.0)


def ascend(
    evaluate: Evaluator, current: np.ndarray, reward: float, hats: np.ndarray, step: float
) -> tuple[np.ndarray, float]:
    """One round: the accepted actions and their reward (``current``, ``reward`` without gain).

    Every candidate of :func:`candidates` is scored on ``evaluate`` (the exact episode); of
    each (knot, axis) the better of its two changes where it improves; all of those together
    (:func:`combine`) form one more candidate; the round keeps that combination where it beats
    the single best change, else the single best change, so a round never loses."""
    seqs, where = candidates(current, hats, step)
    if not len(seqs):
        return current, reward
    scores = evaluate(seqs).mean(axis=1)
    top = int(np.argmax(scores))
    both = combine(current, seqs, scores, where, reward)
    if both is not None:
        together = float(evaluate(both[None]).mean())
        if together > max(float(scores[top]), reward):
            return both, together
    if scores[top] > reward:
        return seqs[top].copy(), float(scores[top])
    return current, reward


def refine_schedule(
    evaluate: Evaluator,
    actions: np.ndarray,
    reward: float,
    knots: int | None,
    rounds: int,
    step: float = PlannerSettings.refine_step,
    min_step: float = PlannerSettings.refine_min_step,
) -> tuple[np.ndarray, float, int]:
    """The planner's local refinement: a deterministic coordinate ascent from ``actions``
    (n_steps, 2), whose episode-mean reward is ``reward``, on the hats of a ``knots``-knot
    linear schedule (:func:`basis`; 11 where ``knots`` is None: the full-rate schedule has too
    many coordinates), ``step`` action units per change (:func:`ascend`). A round without
    gain halves the step; the ascent ends when the step falls below ``min_step`` or after
    ``rounds`` rounds. Returns (actions, reward, rounds run): monotone, never below the start."""
    hats = basis(evaluate.n_steps, knots if knots is not None and knots >= 2 else 11, "linear")
    current = np.array(actions, dtype=float)
    done = 0
    while done < rounds and step >= min_step:
        current, gained = ascend(evaluate, current, reward, hats, step)
        step = step if gained > reward else step / 2
        reward, done = gained, done + 1
    return current, reward, done


def knot_scores(step_rewards: np.ndarray, b: np.ndarray, credit: str) -> np.ndarray:
    """Each candidate's score for each knot (pop, n_knots): its reward over the steps the
    knot acts on (``window``), from the knot's first step to the end (``to_go``), or over
    the whole episode (``episode``)."""
    n_steps, n_knots = b.shape
    acts = b > 0
    first = np.argmax(acts, axis=0)
    if credit == "episode":
        return np.repeat(step_rewards.sum(axis=1, keepdims=True), n_knots, axis=1)
    last = np.full(n_knots, n_steps) if credit == "to_go" else n_steps - np.argmax(acts[::-1], axis=0)
    cum = np.concatenate([np.zeros((len(step_rewards), 1)), np.cumsum(step_rewards, axis=1)], axis=1)
    return cum[:, last] - cum[:, first]


def elites(
    values: np.ndarray, scores: np.ndarray, cfg: PlannerSettings, kept: tuple[np.ndarray, np.ndarray] | None
) -> tuple[np.ndarray, np.ndarray]:
    """The ``n_elite`` best values of each knot (n_elite, n_knots, 2) and their scores,
    from this population and (``keep_elites``) the last elites."""
    if cfg.keep_elites and kept is not None:
        values, scores = np.concatenate([values, kept[0]]), np.concatenate([scores, kept[1]])
    order = np.argsort(-scores, axis=0, kind="stable")[: cfg.n_elite]
    return np.take_along_axis(values, order[:, :, None], axis=0), np.take_along_axis(scores, order, axis=0)


# ------------------------------------------------------------------------- the people
#: The sets of people planned for: Table 3's (seeds 0-9, p = 1, K_r at 100 Hz) and the
#: in-distribution held-out people (the default env, 10 Hz, as compare runs them).
SETS = ("table3", "heldout")
SET_TITLES = {"table3": "Table 3's people (100 Hz)", "heldout": "held-out people (10 Hz)"}
TABLE3_SEEDS = 10
HELDOUT_GROUP = "in_distribution"


def planned_people(n: int | None = None) -> list[tuple[str, str, dict, int, dict[str, Any]]]:
    """(set, person id, profile, episode seed, env kwargs) of every person planned for:
    Table 3's people first (their episodes are the longest: 1000 actions), then the
    held-out people (``n``: at most that many of each set)."""
    t3 = [("table3", f"seed-{s}", table3_person(s), s, dict(TABLE3_ENV_KWARGS)) for s in range(TABLE3_SEEDS)]
    held: list[tuple[str, str, dict, int, dict[str, Any]]] = [  # the seed is compare's: the index
        ("heldout", p["id"], p["profile"], i, {})
        for i, p in enumerate(heldout.load())
        if p["group"] == HELDOUT_GROUP
    ]
    return t3[:n] + held[:n] if n is not None else t3 + held


def plan_person(
    group: str, person: str, profile: dict, seed: int, env_kwargs: dict[str, Any], settings: dict[str, Any]
) -> tuple[dict[str, Any], np.ndarray]:
    """Plan for one person (a picklable job): the row of ``optimum_runs.csv`` (the
    optimum's metrics from a replay in a plain env, the baselines, the cost) and the actions."""
    actions, reward, info = plan(profile, seed, env_kwargs, **settings)
    metrics = replay(actions, profile, seed, env_kwargs)
    row = {"set": group, "person": person, "seed": seed, "policy": "optimum", **metrics,
           "planned_reward": reward, "replay_difference": metrics["mean_reward"] - reward,
           "best_constant": info["best_constant"], "best_constant_reward": info["best_constant_reward"],
           "law_reward": info["rewards"][LAW], "oracle_reward": info["rewards"][ORACLE],
           **stop_columns(info),
           "source": info["source"], "wall_s": info["wall_s"], "episodes": info["episodes"] + 1,
           "action_rate": 1.0 / RehabArmEnv(**env_kwargs).action_dt}  # fmt: skip
    return row, actions


def stop_columns(info: dict[str, Any]) -> dict[str, float]:
    """Whether the safety monitor stopped the planner's baselines: the law's, the oracle's and
    the best constant's episodes (``*_safety_stops``, 1 or 0), from :func:`plan`'s ``info``."""
    stops = info["safety_stops"]
    best = f"constant:{info['best_constant']:g}"
    return {
        f"law_{STOPS}": stops[LAW],
        f"oracle_{STOPS}": stops[ORACLE],
        f"best_constant_{STOPS}": stops[best],
    }


def schedule_rows(row: dict[str, Any], actions: np.ndarray, env_kwargs: dict[str, Any]) -> pd.DataFrame:
    """The optimum's stiffness schedule (N/m) per action of one person."""
    env = RehabArmEnv(**env_kwargs)
    k = action_to_stiffness(actions, env.k_min, env.k_max)
    step = np.arange(len(k))
    return pd.DataFrame({"set": row["set"], "person": row["person"], "step": step,
                         "time": step * env.action_dt, "k_x": k[:, 0], "k_y": k[:, 1]})  # fmt: skip


def run(out: Path, people: int | None = None, workers: int | None = None, **settings: Any) -> pd.DataFrame:
    """Plan for Table 3's people and the in-distribution held-out people (``people``: at
    most that many of each); write optimum_runs.csv, optimum_schedules.csv, then
    :func:`regret` and the Pareto figure. ``settings``: :class:`PlannerSettings` fields."""
    cfg = PlannerSettings(**settings)
    jobs = [(*job, asdict(cfg)) for job in planned_people(people)]
    results = run_jobs(plan_person, jobs, "optimum", workers, unit="person")
    runs = pd.DataFrame([r for r, _ in results])
    schedules = pd.concat([schedule_rows(r, a, j[4]) for (r, a), j in zip(results, jobs, strict=True)])
    config = {"planner": asdict(cfg), "constant_grid": CONSTANT_GRID, "baselines": [LAW, ORACLE],
              "table3_seeds": TABLE3_SEEDS, "heldout_group": HELDOUT_GROUP, "people": people}  # fmt: skip
    write_table(runs, out / "optimum_runs.csv", config)
    write_table(schedules, out / "optimum_schedules.csv", config)
    regret(out)
    write_pareto(out)
    return runs


# ------------------------------------------------------------------------- regret
#: Per set: the policy table, and the names of the paper's law and the oracle in it.
POLICY_TABLES = {
    "table3": ("table3_runs.csv", "adaptive", "oracle (privileged)"),
    "heldout": ("compare_runs.csv", "adaptive (paper)", "oracle (privileged)"),
}
#: The learned policies (compare's rows), whose goal is regret <= GOAL x the law's.
LEARNED = ("SAC", "PPO", "SAC (trained with filter)")
GOAL = 0.10
BEST_CONSTANT = "best constant (per person)"


def policy_rewards(results: Path, group: str) -> pd.DataFrame | None:
    """(person, policy, reward, safety_stops) of every policy run on the set's people, None if
    its table is missing: Table 3's runs and its constant grid (person ``seed-<s>``), compare's
    in-distribution held-out people with the passivity filter off (the optimum is planned
    without it); ``safety_stops`` 0 for a table written before the safety monitor."""
    path = results / POLICY_TABLES[group][0]
    if not path.exists():
        return None
    runs = pd.read_csv(path)
    if group == "table3":
        runs = pd.concat([runs, _table3_constants(results, set(runs.policy))], ignore_index=True)
        runs = runs.assign(person=[f"seed-{s}" for s in runs.seed])
    else:
        runs = runs[(runs.group == HELDOUT_GROUP) & ~runs.passivity_filter.astype(bool)]
    runs = runs.assign(**{STOPS: runs[STOPS].fillna(0) if STOPS in runs else 0.0})
    return runs[["person", "policy", "mean_reward", STOPS]].rename(columns={"mean_reward": "reward"})


def _table3_constants(results: Path, have: set[str]) -> pd.DataFrame:
    """The constant grid on Table 3's own episodes (table3_variants_runs.csv, SI, p = 1),
    the constants table3_runs.csv does not have; empty without that table."""
    path = results / "table3_variants_runs.csv"
    if not path.exists():
        return pd.DataFrame(columns=["policy", "seed", "mean_reward", STOPS])
    v = pd.read_csv(path)
    v = v[(v.reading == "SI") & (v.participation == 1.0) & v.policy.str.startswith("constant K=")]
    v = v.assign(**{STOPS: v[STOPS].fillna(0) if STOPS in v else 0.0})
    return v[~v.policy.isin(have)][["policy", "seed", "mean_reward", STOPS]]


def regret_runs(opt: pd.DataFrame, results: Path) -> pd.DataFrame:
    """One row per set, person and policy: the policy's reward, the optimum's, the regret
    (optimum - policy), ``consistent`` (the policy table's law and oracle rewards are the
    planner's own runs of them, to 1e-9: the same episodes) and ``safety_stops`` (1 where the
    safety monitor stopped the policy's episode)."""
    parts = []
    for group, g in opt.groupby("set", sort=False):
        runs = policy_rewards(results, str(group))
        best_stops = g[f"best_constant_{STOPS}"] if f"best_constant_{STOPS}" in g else 0.0
        best = g.assign(policy=BEST_CONSTANT, reward=g.best_constant_reward, **{STOPS: best_stops})
        best = best[["person", "policy", "reward", STOPS]]
        runs = best if runs is None else pd.concat([runs, best], ignore_index=True)
        m = runs.merge(g[["person", "mean_reward", "law_reward", "oracle_reward", "best_constant",
                          "best_constant_reward"]], on="person")  # fmt: skip
        m = m.rename(columns={"mean_reward": "optimum_reward"})
        m["regret"] = m.optimum_reward - m.reward
        parts.append(m.assign(set=group, consistent=_consistent(m, str(group))))
    cols = ["set", "person", "policy", "reward", "optimum_reward", "regret", "consistent", STOPS]
    return pd.concat(parts, ignore_index=True)[cols]


def _consistent(m: pd.DataFrame, group: str) -> bool:
    """Whether the table's law and oracle (and the best constant, where the table has that
    constant) score what the planner's own runs of them scored, on every person."""
    _, law, oracle = POLICY_TABLES[group]
    ok = True
    for name, col in ((law, "law_reward"), (oracle, "oracle_reward")):
        rows = m[m.policy == name]
        ok &= len(rows) > 0 and bool(np.allclose(rows.reward, rows[col], rtol=1e-9, atol=1e-12))
    best = m[m.policy == [f"constant K={k:g}" for k in m.best_constant]]
    return ok and bool(np.allclose(best.reward, best.best_constant_reward, rtol=1e-9, atol=1e-12))


def summarize_regret(runs: pd.DataFrame) -> pd.DataFrame:
    """Per set and policy: mean regret (95 % CI), median, how many people the policy beat
    the planner on, the paper's law's mean and median regret, the ratios to them, for
    the learned policies the goal ``ratio_to_law <= GOAL`` (mean regrets; never met where the
    safety monitor stopped any of the policy's episodes, whose regret carries the stop
    penalty), and ``safety_stops``: how many of its episodes the monitor stopped."""
    rows = []
    for (group, name), g in runs.groupby(["set", "policy"], sort=False):
        law = runs[(runs.set == group) & (runs.policy == POLICY_TABLES[str(group)][1])].regret
        m, lo, hi = mean_ci(g.regret.to_numpy())
        law_mean, law_median = float(law.mean()), float(law.median())
        ratio = m / law_mean if law_mean > 0 else math.nan
        stops = int(g[STOPS].fillna(0).sum()) if STOPS in g else 0
        rows.append({"set": group, "policy": name, "n_people": len(g), "mean_reward": g.reward.mean(),
                     "optimum_reward": g.optimum_reward.mean(), "mean_regret": m, "mean_regret_ci_low": lo,
                     "mean_regret_ci_high": hi, "median_regret": g.regret.median(),
                     "beats_optimum": int((g.regret < 0).sum()), "law_mean_regret": law_mean,
                     "law_median_regret": law_median, "ratio_to_law": ratio,
                     "median_ratio_to_law": g.regret.median() / law_median if law_median > 0 else math.nan,
                     "learned": name in LEARNED,
                     "goal_met": bool(ratio <= GOAL and stops == 0) if name in LEARNED else None,
                     "consistent": bool(g.consistent.all()), STOPS: stops})  # fmt: skip
    return pd.DataFrame(rows)


def regret(results: Path) -> pd.DataFrame | None:
    """regret_runs.csv and regret.csv from optimum_runs.csv and the policies' tables
    (table3_runs.csv, compare_runs.csv, those present); None without optimum_runs.csv.
    Cheap: rerun it after rerunning Table 3 or compare."""
    path = results / "optimum_runs.csv"
    if not path.exists():
        return None
    runs = regret_runs(pd.read_csv(path), results)
    summary = summarize_regret(runs)
    config = {"optimum": str(path.name), "policy_tables": POLICY_TABLES, "goal": GOAL, "learned": LEARNED}
    write_table(runs, results / "regret_runs.csv", config)
    write_table(summary, results / "regret.csv", config)
    sched = results / "optimum_schedules.csv"
    save_figure(plot(runs, pd.read_csv(sched) if sched.exists() else None), results / "optimum.png")
    return summary


def plot(runs: pd.DataFrame, schedules: pd.DataFrame | None) -> Any:
    """The optimum's K_r,x schedules (one line per person), and per set each policy's
    regret per person (dots) and mean (bar), on a symmetric log axis."""

    sets = [s for s in SETS if s in set(runs.set)]
    fig, axes = plt.subplots(1, 1 + len(sets), figsize=(5 + 5.5 * len(sets), 5.5), squeeze=False)
    ax = axes[0][0]
    for (group, _), g in [] if schedules is None else schedules.groupby(["set", "person"], sort=False):
        ax.plot(g.time, g.k_x, color="C0" if group == "table3" else "C1", lw=0.7, alpha=0.6)
    for group, colour in (("table3", "C0"), ("heldout", "C1")):
        ax.plot([], [], color=colour, label=SET_TITLES[group])
    ax.set(xlabel="time (s)", ylabel="optimum's K_r,x (N/m)", title="the optimum's schedules (x axis)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for ax, group in zip(axes[0][1:], sets, strict=True):
        _plot_regret(ax, runs[runs.set == group], str(group))
    fig.tight_layout()
    return fig


def _plot_regret(ax: Any, runs: pd.DataFrame, group: str) -> None:
    names = list(dict.fromkeys(runs.policy))
    for i, name in enumerate(names):
        r = runs[runs.policy == name].regret
        ax.scatter(r, np.full(len(r), i) + np.linspace(-0.25, 0.25, len(r)), s=8, color="C0", alpha=0.6)
        ax.plot([r.mean()] * 2, [i - 0.35, i + 0.35], color="k", lw=2)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xscale("symlog", linthresh=1e-3)
    low = float(runs.regret.min())
    ax.set_xlim(left=1.5 * low if low < 0 else -5e-4)
    ax.axvline(0, color="k", lw=0.5)
    ax.set(xlabel="regret: optimum - policy (eq. 8 mean reward; symmetric log axis)",
           title=f"{SET_TITLES[group]}: regret per person (bar: mean)")  # fmt: skip
    ax.grid(alpha=0.3, axis="x")


# ------------------------------------------------------------ what each choice buys
#: The planner's variants compared by :func:`ablation`: name -> settings changed from
#: the defaults; the full rate is one value per action (100 at 10 Hz, 1000 at 100 Hz).
VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    "full rate": {"knots": None, "shape": "constant"},
    "11 held knots": {"shape": "constant"},
    "credit to_go": {"credit": "to_go"},
    "credit episode": {"credit": "episode"},
}
#: The budgets: the default and 4x the episodes (the default and the full rate only).
BUDGETS: dict[str, dict[str, Any]] = {"default": {}, "4x": {"population": 32, "iterations": 16}}
ABLATION = [(v, "default") for v in VARIANTS] + [("default", "4x"), ("full rate", "4x")]


def ablation_job(
    group: str, person: str, profile: dict, seed: int, env_kwargs: dict[str, Any], variant: str, budget: str
) -> dict[str, Any]:
    """One planner run of :func:`ablation` (a picklable job)."""
    _, reward, info = plan(profile, seed, env_kwargs, **{**VARIANTS[variant], **BUDGETS[budget]})
    return {"set": group, "person": person, "variant": variant, "budget": budget,
            "knots": info["settings"]["knots"] or len(info["baseline_actions"][LAW]),
            "reward": reward, "best_constant_reward": info["best_constant_reward"],
            "gain": reward - info["best_constant_reward"], "episodes": info["episodes"],
            "wall_s": info["wall_s"]}  # fmt: skip


def ablation(out: Path, people: int = 3, workers: int | None = None) -> pd.DataFrame:
    """Each of :data:`ABLATION` (variant, budget) on the first ``people`` of each set: the
    gain over the best constant; optimum_ablation.csv. Among them the gap between the
    knots and the full rate, and how far the default budget is from 4x."""
    jobs = [(*p, v, b) for p in planned_people(people) for v, b in ABLATION]
    runs = pd.DataFrame(run_jobs(ablation_job, jobs, "optimum ablation", workers, unit="plan"))
    config = {
        "people": people,
        "variants": VARIANTS,
        "budgets": BUDGETS,
        "planner": asdict(PlannerSettings()),
    }
    write_table(runs, out / "optimum_ablation.csv", config)
    return runs


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="the optimum planner, its regret table, its ablation")
    parser.add_argument("what", choices=["run", "regret", "ablation"])
    parser.add_argument("--out", default=str(REPO / "results"))
    parser.add_argument("--people", type=int, default=None)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    out = Path(args.out)
    if args.what == "run":
        run(out, args.people, args.workers)
    elif args.what == "regret":
        regret(out)
    else:
        ablation(out, args.people or 3, args.workers)
