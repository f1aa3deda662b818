"""The safety fuzz: does the monitor flag every episode that crosses a limit, and does the
probe ever make an episode cross one that its probe-less twin does not?

The grid (:func:`grid`): people (the gallery, people sampled from
:data:`rehab_env.human.DISTRIBUTIONS` on a stream of their own, and targeted people:
intent windows, strong tremor, spasticity at a threshold the task reaches, fast slacking)
x tasks (the paper's A -> C reach, a centre-out reach, the circle) x policies (constant
K_r = 10, 100, 400 N/m and the paper's law fed by the env's estimator: ``adaptive`` on
FFRLS, ``adaptive:closed_loop`` on ``closed_loop``) x estimators (FFRLS, ``closed_loop``)
x the probe on and off x episode seeds. The two probe settings of one cell are twins: the
same person, task, policy, estimator and seed. "On" is the estimator's own probe
(``closed_loop``: 2 mm RMS, 0.6-1.4 Hz, gated); FFRLS has none by default, so its "on" is the
default probe :class:`~controllers.probe.ProbeConfig` at the same amplitude (otherwise its
twins would be one episode twice). "Off" is ``probe_amplitude=0``.

Each episode runs twice (:func:`fuzz_episode`):

1. **monitored**: the env as users get it (10 Hz actions, the monitor on): flagged or not,
   which limit, its value and the time of the crossing (``info["safety"]``);
2. **measured**: its twin with the monitor off (``safety=False``) at ``action_rate =
   control_rate`` (100 Hz), each 10 Hz action held for 10 steps. With the same seed this is
   the same physics: the sensor noise is drawn in the same order (60 normals per 10 Hz step
   are 10 draws of 6), the tables are built at reset for the whole episode, and the chain's
   kernels do nothing per action period but average the reward. :func:`fuzz_episode`
   checks it on every episode: the observation, the true handle position and the true force
   after every 10 Hz action equal the 100 Hz twin's after every 10th step, bit for bit, up to
   the monitored run's end (``twin_identical``). After every control step the twin reads
   the plant's own signals (:class:`~rehab_env.plant.RehabPlant`'s ``interaction_force``,
   ``handle_velocity``, ``handle_position``, ``link_angles``; the tank from ``info``), and
   :func:`first_crossing` finds the first limit crossed, vectorised over the episode, in
   the monitor's order (:data:`controllers.safety.LIMITS`), without the monitor's code.

The check (``agree``): flagged iff crossed, and where both, the same first limit at the same
control step. The probe pairs (:func:`probe_pairs`): twins whose probe-on episode crosses a
limit (anywhere in its unmonitored episode) that the probe-off one never crosses.

:func:`run` writes ``safety_fuzz.csv`` (one row per episode), ``safety_fuzz_summary.csv``
(per policy x estimator x probe: episodes, crossed, flagged, agreement, the probe pairs) and
``safety_fuzz_probe_pairs.csv`` (the failing pairs), each with its metadata
(:func:`experiments.io.write_table`). ``rehab safety`` runs it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from agents.registry import make_policy
from controllers.identification import estimator_probe
from controllers.kinematics import reachable_annulus
from controllers.probe import ProbeConfig
from controllers.safety import LIMITS, SafetyLimits
from experiments.evaluation.heldout import HELDOUT_SEED
from experiments.io import write_table
from experiments.parallel import run_jobs
from rehab_env.env import RehabArmEnv
from rehab_env.human import DISTRIBUTIONS, gallery

Array = NDArray[np.float64]

#: The sampled people's stream: ``default_rng([HELDOUT_SEED, SAFETY_TAG + group, 1 + i])``
#: (held-out people use tags 1-4, the test people 11-13, training plain integer seeds).
SAFETY_TAG = 21
#: People drawn per distribution (group order = the dict's).
SAMPLED: dict[str, int] = {
    "train": 3,
    "ood_low_participation": 1,
    "ood_fast_fatigue": 1,
    "ood_effort_drop": 1,
}
_WINDOW = {"kind": "window", "value": 0.0, "end_value": 1.0, "t_start": 3.0, "t_end": 7.0}
#: Targeted people: what the probe could destabilise. ``sidestep`` is issue 22's person (the
#: default person, participation 1, whose intent leaves the line by 3 cm from 3 to 7 s).
TARGETED: dict[str, dict[str, Any]] = {
    "sidestep": {"participation": 1.0, "intent_offset": [0.0, 0.03], "intent_offset_schedule": _WINDOW},
    "sidestep_low": {"participation": 0.3, "intent_offset": [0.0, -0.03], "intent_offset_schedule": _WINDOW},
    "tremor_strong": {"participation": 0.8, "tremor": {"amplitude": [2.0, 2.0], "frequency_hz": 4.0}},
    "spastic_reached": {"participation": 0.3, "spasticity": {"damping": 60.0, "threshold": 0.03}},
    "slacker_fast": {"participation": 0.5, "slacking": {"gain": 0.5, "time_constant": 1.0}},
    "sidestep_spastic_tremor": {
        "participation": 0.8,
        "intent_offset": [0.0, 0.03],
        "intent_offset_schedule": _WINDOW,
        "tremor": {"amplitude": [1.0, 1.0], "frequency_hz": 5.0},
        "spasticity": {"damping": 30.0, "threshold": 0.02},
    },
}
#: The paper's reach (peak 0.056 m/s), a diagonal centre-out reach, the circle (0.094 m/s).
TASKS: tuple[str, ...] = ("reach_ac", "centre_out_1", "circle")
ESTIMATORS: tuple[str, ...] = ("FFRLS", "closed_loop")
CONSTANTS: tuple[float, ...] = (10.0, 100.0, 400.0)  # N/m
PROBE = ("on", "off")
#: The env's default control rate (Hz), the twin's action rate, and the control steps per
#: default 10 Hz action (the twin holds each action this long).
CONTROL_RATE = 100.0
HOLD = 10
#: The monitor's defaults (:mod:`controllers.safety`): the limits the grid checks.
DEFAULT_LIMITS = SafetyLimits()


# ---------------------------------------------------------------------- the grid
def sampled_people(counts: Mapping[str, int] = SAMPLED) -> dict[str, dict[str, Any]]:
    """``counts[d]`` people of each distribution ``d`` of :data:`DISTRIBUTIONS`, named
    ``d-00``, ``d-01``, ...: profile dicts drawn from their own seeded generators."""
    people = {}
    for g, (dist, n) in enumerate(counts.items()):
        for i in range(n):
            rng = np.random.default_rng([HELDOUT_SEED, SAFETY_TAG + g, 1 + i])
            people[f"{dist}-{i:02d}"] = DISTRIBUTIONS[dist].sample(rng).to_dict()
    return people


def grid_people(counts: Mapping[str, int] = SAMPLED) -> dict[str, dict[str, Any]]:
    """Name -> profile dict: the gallery's people, :func:`sampled_people`, :data:`TARGETED`."""
    people = {name: entry["profile"] for name, entry in gallery().items()}
    for more in (sampled_people(counts), TARGETED):
        clash = set(people) & set(more)
        if clash:
            raise ValueError(f"person names {sorted(clash)} are taken twice; rename one")
        people.update(more)
    return people


def policies(estimator: str, constants: Sequence[float] = CONSTANTS) -> tuple[str, ...]:
    """The policy names (:mod:`agents.registry`) run on an env with ``estimator``: the
    constants (N/m) and the paper's law fed by that estimator."""
    law = "adaptive" if estimator == "FFRLS" else f"adaptive:{estimator}"
    return (*(f"constant:{k:g}" for k in constants), law)


@dataclass(frozen=True)
class Case:
    """One episode of the grid.

    Attributes:
        person: the person's name (:func:`grid_people`).
        task: a task preset (:data:`controllers.trajectory.TASKS`).
        policy: a policy name (:func:`agents.registry.make_policy`).
        estimator: the env's estimator preset.
        probe: "on" (the estimator's probe, else the default one) or "off" (amplitude 0).
        seed: the episode seed (sensor noise, the person's random schedules, the probe's phases).
    """

    person: str
    task: str
    policy: str
    estimator: str
    probe: str
    seed: int

    @property
    def probe_amplitude(self) -> float:
        """RMS of the probe (m): the estimator's, else :class:`ProbeConfig`'s default; 0 off."""
        if self.probe == "off":
            return 0.0
        own = estimator_probe(self.estimator).amplitude
        return own if own > 0 else ProbeConfig().amplitude

    def env_kwargs(self) -> dict[str, Any]:
        """The env's arguments (the defaults otherwise: 10 Hz actions, the monitor on)."""
        return {"task": self.task, "estimator": self.estimator, "probe_amplitude": self.probe_amplitude}

    @property
    def pair(self) -> str:
        """The twins' key: the same for the probe on and off."""
        return f"{self.person}/{self.task}/{self.policy}/{self.estimator}/{self.seed}"


def grid(
    seeds: Sequence[int],
    people: Sequence[str],
    tasks: Sequence[str] = TASKS,
    estimators: Sequence[str] = ESTIMATORS,
    constants: Sequence[float] = CONSTANTS,
) -> list[Case]:
    """Every :class:`Case` of people x tasks x (estimator, its policies) x probe x seeds."""
    return [
        Case(person, task, policy, estimator, probe, int(seed))
        for person in people
        for task in tasks
        for estimator in estimators
        for policy in policies(estimator, constants)
        for seed in seeds
        for probe in PROBE
    ]


# ---------------------------------------------------------------------- one episode
@dataclass(frozen=True)
class Trace:
    """What a run shows after each 10 Hz action: observations (n, 19), the true handle
    position (n, 2) m and the true force on the handle (n, 2) N."""

    obs: NDArray[np.float32]
    position: Array
    force: Array

    def same_as(self, other: Trace) -> bool:
        """Bit for bit equal over this trace's length (``other`` may be longer)."""
        n = len(self.obs)
        return len(other.obs) >= n and all(
            np.array_equal(a, b[:n])
            for a, b in ((self.obs, other.obs), (self.position, other.position), (self.force, other.force))
        )


def _trace(rows: list[tuple[Any, Array, Array]]) -> Trace:
    obs, pos, force = zip(*rows, strict=True) if rows else ((), (), ())
    return Trace(np.array(obs, np.float32).reshape(-1, 19), np.array(pos).reshape(-1, 2),
                 np.array(force).reshape(-1, 2))  # fmt: skip


def monitored_run(
    case: Case, profile: dict[str, Any], limits: SafetyLimits = DEFAULT_LIMITS
) -> tuple[dict[str, Any], Trace]:
    """The episode as users get it (10 Hz, the monitor on with ``limits``): ``flagged``, ``limit``,
    ``stop_value`` (SI), ``stop_time`` (s, the crossing's control step), ``steps`` run,
    ``mean_reward`` (the env's reward per step, stop penalty included), ``mean_reward_eq8``
    (eq. 8 alone over the steps run), and its :class:`Trace`."""
    env = RehabArmEnv(**case.env_kwargs(), safety=limits)
    policy = make_policy(case.policy, env)
    obs, _ = env.reset(seed=case.seed, options={"human": profile})
    policy.reset(seed=case.seed)
    rewards, eq8, rows, stop, done = [], [], [], None, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        rewards.append(reward)
        eq8.append(info["reward_power"] + info["reward_error"])
        rows.append((obs, env.plant.handle_position(), env.plant.interaction_force()))
        stop = info.get("safety", stop)
        done = terminated or truncated
    env.close()
    result = {
        "flagged": stop is not None,
        "limit": stop["limit"] if stop else "",
        "stop_value": stop["value"] if stop else math.nan,
        "stop_time": stop["time"] if stop else math.nan,
        "steps": len(rewards),
        "mean_reward": float(np.mean(rewards)),
        "mean_reward_eq8": float(np.mean(eq8)),
    }
    return result, _trace(rows)


@dataclass(frozen=True)
class Signals:
    """The plant's true signals at the reset and after every control step, SI units: time
    (n,) s, force (n, 2) N, velocity (n, 2) m/s, position (n, 2) m from the shoulder, link
    angles (n, 2) rad, tank energy (n,) J."""

    time: Array
    force: Array
    velocity: Array
    position: Array
    angles: Array
    tank: Array


def control_rate_run(
    case: Case,
    profile: dict[str, Any],
    hold: int = HOLD,
    actions: Sequence[Array] | None = None,
    limits: SafetyLimits = DEFAULT_LIMITS,
) -> tuple[Signals, Trace, float, RehabArmEnv, list[Array]]:
    """The twin: the monitor off, ``action_rate`` = the control rate, each action of the
    policy (or of ``actions``, a replay) held for ``hold`` control steps; the plant's
    :class:`Signals` at the reset and after every control step (the monitor checks both),
    its :class:`Trace` every ``hold`` steps, eq. 8's mean per control step, the env (closed;
    for its geometry) and the actions taken. The monitor is off, with ``limits``' values (the
    gated probe's fades follow them, so the twin's physics is the monitored run's)."""
    off = replace(limits, enabled=False)
    env = RehabArmEnv(**case.env_kwargs(), safety=off, action_rate=CONTROL_RATE)
    policy = make_policy(case.policy, env)
    obs, info = env.reset(seed=case.seed, options={"human": profile})
    policy.reset(seed=case.seed)
    plant = env.plant
    cols, rows, eq8, taken = [_reading(plant, info)], [], [], []
    for k in range(env.n_steps):
        if k % hold == 0:
            action = policy.act(obs) if actions is None else np.asarray(actions[k // hold], np.float32)
            taken.append(np.array(action))
        obs, reward, terminated, truncated, info = env.step(action)
        eq8.append(reward)
        cols.append(_reading(plant, info))
        if k % hold == hold - 1:
            rows.append((obs, cols[-1][3], cols[-1][1]))
        if terminated or truncated:
            break
    env.close()
    t, f, v, x, q, e = (np.array(c) for c in zip(*cols, strict=True))
    return Signals(t, f, v, x, q, e), _trace(rows), float(np.mean(eq8)), env, taken


def _reading(plant: Any, info: dict[str, Any]) -> tuple[float, Array, Array, Array, Array, float]:
    """The plant's true signals now (:class:`Signals`' fields, one row); the time and the
    tank from the env's ``info``."""
    return (info["time"], plant.interaction_force(), plant.handle_velocity(), plant.handle_position(),
            plant.link_angles(), info["energy_margin"])  # fmt: skip


def crossings(
    signals: Signals, limits: SafetyLimits, r_min: float, r_max: float, tank: bool
) -> NDArray[np.bool_]:
    """(n, len(LIMITS)) whether each limit of :data:`LIMITS` is crossed after each control
    step; the workspace is ``[r_min, r_max]`` (m); the tank only where ``tank`` (the
    passivity filter on)."""
    q1_min, q1_max, q2_min, q2_max = limits.joint_bounds()
    radius = np.hypot(*signals.position.T)
    q1, q2 = signals.angles.T
    columns = {
        "force": np.hypot(*signals.force.T) > limits.max_force,
        "speed": np.hypot(*signals.velocity.T) > limits.max_speed,
        "workspace": (radius < r_min) | (radius > r_max),
        "joint_1": (q1 < q1_min) | (q1 > q1_max),
        "joint_2": (q2 < q2_min) | (q2 > q2_max),
        "energy": (signals.tank < limits.min_energy) & tank,
    }
    return np.stack([columns[name] for name, _ in LIMITS], axis=1)


def signal_values(signals: Signals) -> Array:
    """(n, len(LIMITS)) each limit's quantity after each control step (N, m/s, m, rad, J)."""
    values = {
        "force": np.hypot(*signals.force.T),
        "speed": np.hypot(*signals.velocity.T),
        "workspace": np.hypot(*signals.position.T),
        "joint_1": signals.angles[:, 0],
        "joint_2": signals.angles[:, 1],
        "energy": signals.tank,
    }
    return np.stack([values[name] for name, _ in LIMITS], axis=1)


def first_crossing(crossed: NDArray[np.bool_]) -> tuple[int, int] | None:
    """(control-step row, limit index) of the first crossing in ``crossed``
    (:func:`crossings`), the first limit in :data:`LIMITS`'s order at that row; None if none."""
    rows = np.flatnonzero(crossed.any(axis=1))
    if rows.size == 0:
        return None
    return int(rows[0]), int(np.argmax(crossed[rows[0]]))


def measured_peaks(
    case: Case,
    profile: dict[str, Any],
    limits: SafetyLimits = DEFAULT_LIMITS,
    actions: Sequence[Array] | None = None,
) -> tuple[dict[str, Any], Trace, list[Array]]:
    """The twin's (:func:`control_rate_run`) peaks over the whole episode, at the control
    rate, and its crossings of ``limits``: ``peak_force`` (N), ``peak_speed`` (m/s),
    ``min_radius`` and ``max_radius`` (m from the shoulder), ``crossed`` (any limit), the
    first crossing's ``crossed_limit``, ``crossed_time`` (s) and ``crossed_value`` (SI), every
    limit crossed anywhere (``crossed_limits``, ";"-joined in :data:`LIMITS`'s order) and
    eq. 8's mean ``mean_reward_unmonitored``; the twin's :class:`Trace` and its actions
    (``actions``: replay these instead of running the policy)."""
    signals, trace, mean_eq8, env, taken = control_rate_run(case, profile, actions=actions, limits=limits)
    r_in, r_out = reachable_annulus(*env.plant.link_lengths)
    margin = limits.workspace_margin
    crossed = crossings(signals, limits, r_in + margin, r_out - margin, env.passivity_filter)
    values, first = signal_values(signals), first_crossing(crossed)
    radius, anywhere = values[:, 2], np.any(crossed, axis=0).tolist()
    result = {
        "peak_force": float(values[:, 0].max()),
        "peak_speed": float(values[:, 1].max()),
        "min_radius": float(radius.min()),
        "max_radius": float(radius.max()),
        "crossed": first is not None,
        "crossed_limit": LIMITS[first[1]][0] if first else "",
        "crossed_time": float(signals.time[first[0]]) if first else math.nan,
        "crossed_value": float(values[first]) if first else math.nan,
        "crossed_limits": ";".join(name for (name, _), hit in zip(LIMITS, anywhere, strict=True) if hit),
        "mean_reward_unmonitored": mean_eq8,
    }
    return result, trace, taken


def fuzz_episode(
    case: Case, profile: dict[str, Any], limits: SafetyLimits = DEFAULT_LIMITS
) -> dict[str, Any]:
    """One row of the fuzz table: the case, :func:`measured_peaks`, :func:`monitored_run`,
    ``agree`` (flagged iff crossed; where both, the same limit at the same time) and
    ``twin_identical`` (the twin's trace equals the monitored run's, bit for bit), both
    under ``limits``."""
    measured, twin, actions = measured_peaks(case, profile, limits)
    monitored, trace = monitored_run(case, profile, limits)
    replay = {"replay_crossed_limits": "", "replay_peak_force": math.nan, "replay_peak_speed": math.nan}
    if case.probe == "on" and not case.policy.startswith("constant:"):
        # the same stiffness schedule without the probe: the probe's own share of a crossing
        again, _, _ = measured_peaks(replace(case, probe="off"), profile, limits, actions)
        replay = {"replay_crossed_limits": again["crossed_limits"], "replay_peak_force": again["peak_force"],
                  "replay_peak_speed": again["peak_speed"]}  # fmt: skip
    agree = monitored["flagged"] == measured["crossed"] and (
        not monitored["flagged"]
        or (
            monitored["limit"] == measured["crossed_limit"]
            and monitored["stop_time"] == measured["crossed_time"]
        )
    )
    row = {**asdict(case), "probe_amplitude": case.probe_amplitude, **measured, **monitored, **replay}
    return {**row, "agree": bool(agree), "twin_identical": trace.same_as(twin)}


# ---------------------------------------------------------------------- the tables
PAIR_KEYS = ["person", "task", "policy", "estimator", "seed"]


def _limit_set(text: Any) -> set[str]:
    """The limits of a ``crossed_limits`` cell ("" or NaN: none)."""
    return set(text.split(";")) if isinstance(text, str) and text else set()


def probe_pairs(table: pd.DataFrame) -> pd.DataFrame:
    """The twins (one row per pair, keys :data:`PAIR_KEYS`) whose probe-on episode crosses a
    limit that the probe-off episode never crosses: ``probe_only`` (those limits), the two
    ``crossed_limits``, peak force (N) and speed (m/s) of each, the probe-on episode's first
    crossing (limit, time in s), and ``cause``: "probe" where the probe-on episode's own
    stiffness schedule replayed without the probe crosses none of those limits (so the
    excitation did it), "schedule" where the replay crosses them too (a policy that reads
    the estimate ran another schedule without the probe: the difference is the policy's,
    not the excitation's). For constant policies the replay is the probe-off twin. A pair
    missing a twin raises."""
    on = table[table.probe == "on"].set_index(PAIR_KEYS)
    off = table[table.probe == "off"].set_index(PAIR_KEYS)
    if set(on.index) != set(off.index) or on.index.has_duplicates:
        raise ValueError("every pair needs exactly one probe-on and one probe-off episode")
    off = off.loc[on.index]
    only = [
        ";".join(name for name, _ in LIMITS if name in _limit_set(a) - _limit_set(b))
        for a, b in zip(on.crossed_limits, off.crossed_limits, strict=True)
    ]
    pairs = pd.DataFrame({
        "probe_only": only,
        "limits_on": on.crossed_limits.fillna("").to_numpy(),
        "limits_off": off.crossed_limits.fillna("").to_numpy(),
        "peak_force_on": on.peak_force.to_numpy(), "peak_force_off": off.peak_force.to_numpy(),
        "peak_speed_on": on.peak_speed.to_numpy(), "peak_speed_off": off.peak_speed.to_numpy(),
        "first_limit_on": on.crossed_limit.fillna("").to_numpy(), "first_time_on": on.crossed_time.to_numpy(),
    }, index=on.index)  # fmt: skip
    replayed = on.get("replay_crossed_limits", pd.Series("", index=on.index)).fillna("")
    constant = on.index.get_level_values("policy").str.startswith("constant:")
    pairs["limits_replay"] = np.where(constant, pairs.limits_off, replayed.to_numpy())
    pairs["cause"] = [
        "probe" if set(only.split(";")) - _limit_set(rep) else "schedule"
        for only, rep in zip(only, pairs.limits_replay, strict=True)
    ]
    return pairs[pairs.probe_only != ""].reset_index()


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per policy x estimator x probe (and an ``all`` row): ``episodes``, ``crossed``,
    ``flagged``, flagged per limit (``flagged_<limit>``), ``agree`` (episodes where flagged
    iff crossed, same limit and time), ``twin_identical``, and ``probe_pairs``: on the
    probe-on rows the pairs whose probe-on episode crosses a limit its twin does not
    (:func:`probe_pairs`), on the probe-off rows the reverse; ``probe_caused``: those of the
    probe-on pairs whose cause is the probe (the schedule replayed without it stays inside)."""
    groups = ["policy", "estimator", "probe"]
    pairs_on = probe_pairs(table)
    forward = pairs_on.groupby(["policy", "estimator"]).size()
    caused = pairs_on[pairs_on.cause == "probe"].groupby(["policy", "estimator"]).size()
    swapped = table.assign(probe=table.probe.map({"on": "off", "off": "on"}))
    backward = probe_pairs(swapped).groupby(["policy", "estimator"]).size()
    rows = []
    for key, g in table.groupby(groups, sort=False):
        policy, estimator, probe = key
        pairs = (forward if probe == "on" else backward).get((policy, estimator), 0)
        by_probe = caused.get((policy, estimator), 0) if probe == "on" else 0
        rows.append({**dict(zip(groups, key, strict=True)), **_counts(g), "probe_pairs": int(pairs),
                     "probe_caused": int(by_probe)})  # fmt: skip
    everything: dict[str, Any] = dict.fromkeys(groups, "all")
    totals = {"probe_pairs": int(forward.sum()), "probe_caused": int(caused.sum())}
    rows.append({**everything, **_counts(table), **totals})
    return pd.DataFrame(rows)


def _counts(g: pd.DataFrame) -> dict[str, int]:
    """Episode counts of one group of the fuzz table."""
    counts = {"episodes": len(g), "crossed": int(g.crossed.sum()), "flagged": int(g.flagged.sum())}
    for name, _ in LIMITS:
        counts[f"flagged_{name}"] = int((g.limit == name).sum())
    counts["agree"], counts["twin_identical"] = int(g.agree.sum()), int(g.twin_identical.sum())
    return counts


def run_grid(
    cases: Sequence[Case], people: Mapping[str, dict[str, Any]], workers: int | None = None
) -> pd.DataFrame:
    """:func:`fuzz_episode` of every case (profiles from ``people``) on ``workers``
    processes (:func:`experiments.parallel.run_jobs`), one row per case in order."""
    jobs = [(case, people[case.person]) for case in cases]
    return pd.DataFrame(run_jobs(fuzz_episode, jobs, "safety fuzz", workers))


def run(
    out: Path,
    seeds: Sequence[int] = (0,),
    workers: int | None = None,
    sampled: Mapping[str, int] = SAMPLED,
) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The full grid (:func:`grid` over :func:`grid_people`) for the episode ``seeds``:
    writes ``safety_fuzz.csv``, ``safety_fuzz_summary.csv`` and
    ``safety_fuzz_probe_pairs.csv`` into ``out``; returns (table, summary, pairs)."""
    people = grid_people(sampled)
    cases = grid(seeds, list(people))
    table = run_grid(cases, people, workers)
    pairs, totals = probe_pairs(table), summary(table)
    config = {
        "seeds": [int(s) for s in seeds], "people": people, "tasks": list(TASKS),
        "estimators": list(ESTIMATORS), "constants": list(CONSTANTS), "sampled": dict(sampled),
        "sample_stream": [HELDOUT_SEED, f"{SAFETY_TAG} + group", "1 + i"],
        "limits": asdict(SafetyLimits()), "episodes": len(table),
    }  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    write_table(table, out / "safety_fuzz.csv", config)
    write_table(totals, out / "safety_fuzz_summary.csv", {**config, "probe_pairs": pairs.probe_only.size})
    write_table(pairs, out / "safety_fuzz_probe_pairs.csv", config)
    return table, totals, pairs


def summary_text(totals: pd.DataFrame, pairs: pd.DataFrame) -> str:
    """The summary as printed by ``rehab safety``: the counts table and the failing pairs."""
    total = totals[totals.policy == "all"].iloc[0]
    lines = [
        f"{total.episodes} episodes: {total.crossed} cross a limit (at 100 Hz, monitor off), "
        f"{total.flagged} flagged by the monitor, {total.agree} agree (flagged iff crossed, same "
        f"limit and time), {total.twin_identical} twins bit-identical with the 10 Hz env",
        totals.to_string(index=False),
        f"{len(pairs)} probe pairs where the probe-on twin crosses a limit the probe-off twin does not, "
        f"{int((pairs.cause == 'probe').sum()) if len(pairs) else 0} of them caused by the probe (its "
        "stiffness schedule replayed without it stays inside)" + (":" if len(pairs) else ""),
    ]
    if len(pairs):
        lines.append(pairs.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return "\n".join(lines)
