"""The simulated person: end-point impedance, intended motion and active effort.

The hand is a Cartesian mass-spring-damper (paper eq. 5) attached to the handle::

    M_h x'' = K_h (x_h(t) - x) - B_h x' + f_effort(t) + F_robot

with per-axis stiffness K_h (N/m) and damping B_h (N s/m), hand mass M_h (kg), the
person's intended hand position x_h(t) (m) and an active effort force f_effort (N)
along the task direction. The damper acts on the absolute hand velocity, the form of
the paper's eq. (9).

Intended motion. ``x_h(t) = start + intent_gain * (x_d(t + intent_lead) - start) + intent_offset``
where x_d is the robot's plan: ``intent_gain = 1`` follows the plan, ``0`` holds the
start posture (a passive limb that resists being moved), ``intent_lead > 0`` runs ahead
of the plan, ``< 0`` lags it; ``intent_offset`` deviates from it.

Schedules. Stiffness, damping and effort are a base value times a :class:`Schedule`
factor: constant, step, ramp (fatigue), sinusoid (the form of the paper's eq. 17) or
seeded random piecewise.

Participation. :func:`profile_from_participation` maps p in [0, 1] to a profile by
piecewise-linear interpolation of :data:`PARTICIPATION_TABLE`; its anchors come from
the end-point impedance literature summarised in DESIGN.md section 3:
p = 0 is a flaccid post-stroke limb (K 20-100 N/m, B 3-10 N s/m), p = 1 a relaxed,
actively moving healthy arm (K 50-300 N/m, Mussa-Ivaldi, Hogan & Bizzi 1985; Tsuji et
al. 1995), with B ~= 0.05 K (Selen, Franklin & Wolpert 2009), hand-plus-forearm mass
1.5 kg (Tsuji et al. 1995: 0.5-3 kg) and an active effort of 0-3 N (DESIGN.md: 1-5 N).
The paper only states the direction (high participation <-> high K_h).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.config import check_number, reject_unknown_keys
from controllers.trajectory import Task

Array = NDArray[np.float64]

SCHEDULE_KINDS = ("constant", "step", "ramp", "sinusoid", "random")


@dataclass(frozen=True)
class Schedule:
    """A dimensionless factor f(t) that multiplies a base value.

    Attributes:
        kind: ``constant`` (f = value), ``step`` (value, then end_value from t_start),
            ``ramp`` (value until t_start, linear to end_value at t_end: fatigue),
            ``sinusoid`` (value + amplitude sin(frequency t + phase), eq. 17's form),
            ``random`` (uniform in [low, high], redrawn every ``period`` s from the
            episode's seeded generator).
        value: constant value, value before the change, or sinusoid offset.
        end_value: value after a step or at the end of a ramp.
        t_start, t_end: change times (s).
        amplitude: sinusoid amplitude. frequency: rad/s. phase: rad.
        low, high: range of the random piecewise factor. period: its hold time (s).
    """

    kind: str = "constant"
    value: float = 1.0
    end_value: float = 1.0
    t_start: float = 0.0
    t_end: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    low: float = 1.0
    high: float = 1.0
    period: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULE_KINDS:
            raise ValueError(f"schedule kind {self.kind!r} is unknown; use one of {SCHEDULE_KINDS}")
        for f in fields(self):
            if f.name != "kind":
                check_number(f"schedule {f.name}", getattr(self, f.name))
        if self.kind == "ramp" and self.t_end <= self.t_start:
            raise ValueError(f"ramp needs t_end > t_start, got t_start={self.t_start}, t_end={self.t_end}")
        if self.kind == "random" and (self.period <= 0 or self.high < self.low):
            raise ValueError(f"random schedule needs period > 0 and high >= low, got {self}")

    def realize(self, rng: np.random.Generator, horizon: float) -> RealizedSchedule:
        """Fix the schedule's random draws for one episode of ``horizon`` s."""
        draws = np.empty(0)
        if self.kind == "random":
            draws = rng.uniform(self.low, self.high, size=int(math.ceil(horizon / self.period)) + 1)
        return RealizedSchedule(self, draws)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Schedule:
        reject_unknown_keys(cls, data, "schedule")
        return cls(**data)


@dataclass(frozen=True)
class RealizedSchedule:
    """A schedule with its random draws fixed; ``__call__(t)`` gives the factor."""

    schedule: Schedule
    draws: Array

    def __call__(self, t: float) -> float:
        s = self.schedule
        if s.kind == "constant":
            return s.value
        if s.kind == "step":
            return s.end_value if t >= s.t_start else s.value
        if s.kind == "ramp":
            w = min(max((t - s.t_start) / (s.t_end - s.t_start), 0.0), 1.0)
            return s.value + w * (s.end_value - s.value)
        if s.kind == "sinusoid":
            return s.value + s.amplitude * math.sin(s.frequency * t + s.phase)
        idx = min(max(int(t // s.period), 0), len(self.draws) - 1)
        return float(self.draws[idx])

    def values(self, t: ArrayLike) -> Array:
        """The factor at every time of ``t`` (s) at once, same shape as ``t``."""
        s, t = self.schedule, np.asarray(t, dtype=float)
        if s.kind == "constant":
            return np.full(t.shape, s.value)
        if s.kind == "step":
            return np.where(t >= s.t_start, s.end_value, s.value)
        if s.kind == "ramp":
            w = np.clip((t - s.t_start) / (s.t_end - s.t_start), 0.0, 1.0)
            return s.value + w * (s.end_value - s.value)
        if s.kind == "sinusoid":
            return s.value + s.amplitude * np.sin(s.frequency * t + s.phase)
        idx = np.clip(np.floor_divide(t, s.period), 0, len(self.draws) - 1).astype(int)
        return self.draws[idx]


def _pair(value: Any, name: str) -> tuple[float, float]:
    """Accept a scalar (isotropic) or an (x, y) pair."""
    arr = (
        np.broadcast_to(np.asarray(value, dtype=float), (2,))
        if np.ndim(value) == 0
        else np.asarray(value, dtype=float)
    )
    if arr.shape != (2,):
        raise ValueError(f"{name} must be a number or an (x, y) pair, got {value!r} (shape {arr.shape})")
    return float(arr[0]), float(arr[1])


def _schedules(value: Any) -> tuple[Schedule, Schedule]:
    """One schedule for both axes, or one per axis (dicts accepted)."""
    items = value if isinstance(value, list | tuple) else (value, value)
    if len(items) != 2:
        raise ValueError(f"give one schedule or an (x, y) pair of schedules, got {len(items)}")
    out = tuple(s if isinstance(s, Schedule) else Schedule.from_dict(s) for s in items)
    return out[0], out[1]


@dataclass(frozen=True)
class HumanProfile:
    """A simulated person as plain data (SI units, times in s).

    Attributes:
        stiffness: end-point stiffness K_h (N/m), scalar or (x, y).
        damping: end-point damping B_h (N s/m), scalar or (x, y).
        mass: hand-plus-forearm mass M_h (kg) coupled at the handle, scalar or (x, y).
        intent_gain: fraction of the planned displacement the person intends (1 follows
            the plan, 0 holds the start posture).
        intent_lead: time (s) by which the intent runs ahead of the plan (< 0 lags).
        intent_offset: constant deviation (m) of the intent from the plan, (x, y).
        effort: active force (N) along the task direction (start -> end).
        stiffness_schedule, damping_schedule: factor on K_h / B_h, one or per axis.
        effort_schedule: factor on the effort.
    """

    stiffness: tuple[float, float] = (300.0, 300.0)
    damping: tuple[float, float] = (15.0, 15.0)
    mass: float | tuple[float, float] = 1.5
    intent_gain: float = 1.0
    intent_lead: float = 0.0
    intent_offset: tuple[float, float] = (0.0, 0.0)
    effort: float = 0.0
    stiffness_schedule: tuple[Schedule, Schedule] = field(default=(Schedule(), Schedule()))
    damping_schedule: tuple[Schedule, Schedule] = field(default=(Schedule(), Schedule()))
    effort_schedule: Schedule = Schedule()

    if TYPE_CHECKING:
        # What the generated __init__ accepts: __post_init__ normalises scalars to (x, y) pairs,
        # one schedule to a pair and dicts to Schedules; the fields above are the stored types.
        def __init__(
            self,
            stiffness: float | Sequence[float] = ...,
            damping: float | Sequence[float] = ...,
            mass: float | Sequence[float] = ...,
            intent_gain: float = ...,
            intent_lead: float = ...,
            intent_offset: float | Sequence[float] = ...,
            effort: float = ...,
            stiffness_schedule: Schedule | dict[str, Any] | Sequence[Schedule | dict[str, Any]] = ...,
            damping_schedule: Schedule | dict[str, Any] | Sequence[Schedule | dict[str, Any]] = ...,
            effort_schedule: Schedule | dict[str, Any] = ...,
        ) -> None: ...

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping", "intent_offset"):
            object.__setattr__(self, name, _pair(getattr(self, name), name))
        for name in ("stiffness_schedule", "damping_schedule"):
            object.__setattr__(self, name, _schedules(getattr(self, name)))
        if isinstance(self.effort_schedule, dict):
            object.__setattr__(self, "effort_schedule", Schedule.from_dict(self.effort_schedule))
        for axis, k in zip("xy", self.stiffness, strict=True):
            check_number(f"stiffness[{axis}] (N/m)", k, 0.0)
        for axis, b in zip("xy", self.damping, strict=True):
            check_number(f"damping[{axis}] (N s/m)", b, 0.0)
        for o in self.intent_offset:
            check_number("intent_offset (m)", o)
        if isinstance(self.mass, list | tuple | np.ndarray):
            object.__setattr__(self, "mass", _pair(self.mass, "mass"))
            for axis, mm in zip("xy", self.mass, strict=True):
                check_number(f"mass[{axis}] (kg)", mm, 1e-3)
        else:
            check_number("mass (kg)", self.mass, 1e-3)
        check_number("intent_gain", self.intent_gain)
        check_number("intent_lead (s)", self.intent_lead)
        check_number("effort (N)", self.effort)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data; ``from_dict(to_dict())`` round-trips."""
        d = asdict(self)
        for name in ("stiffness", "damping", "intent_offset"):
            d[name] = list(d[name])
        if isinstance(self.mass, tuple):
            d["mass"] = list(self.mass)
        for name in ("stiffness_schedule", "damping_schedule"):
            d[name] = [dict(s) for s in d[name]]
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HumanProfile:
        """Build from plain data; unknown keys raise ``ValueError`` naming them."""
        if not isinstance(data, dict):
            raise ValueError(f"a human profile must be a dict, got {type(data).__name__}")
        data = dict(data)
        if "participation" in data:
            base = profile_from_participation(data.pop("participation"))
            reject_unknown_keys(cls, data, "human profile")
            return replace(base, **data)
        reject_unknown_keys(cls, data, "human profile")
        return cls(**data)


#: Participation p -> (K_h N/m, B_h N s/m, intent_gain, effort N); linear in between.
PARTICIPATION_TABLE: tuple[tuple[float, float, float, float, float], ...] = (
    # p     K_h    B_h   intent_gain  effort
    (0.00, 30.0, 3.0, 0.0, 0.0),  # flaccid: passive limb resisting the move
    (0.50, 120.0, 6.0, 0.6, 1.0),  # partly engaged
    (1.00, 300.0, 15.0, 1.0, 2.0),  # healthy, moving with the plan
)


def profile_from_participation(p: float, mass: float = 1.5) -> HumanProfile:
    """A :class:`HumanProfile` for participation ``p`` in [0, 1] (see module docstring)."""
    check_number("participation", p)
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"participation must be in [0, 1], got {p!r}")
    table = np.asarray(PARTICIPATION_TABLE)
    k, b, gain, effort = (float(np.interp(p, table[:, 0], table[:, i])) for i in range(1, 5))
    return HumanProfile(stiffness=(k, k), damping=(b, b), mass=mass, intent_gain=gain, effort=effort)


@dataclass(frozen=True)
class HumanState:
    """The person's parameters at one instant (what the plant is told)."""

    stiffness: Array  # (2,) N/m
    damping: Array  # (2,) N s/m
    intent: Array  # (2,) m
    effort: Array  # (2,) N, world frame


class Human:
    """A profile bound to a task and to one episode's random draws."""

    def __init__(self, profile: HumanProfile, task: Task, rng: np.random.Generator) -> None:
        self.profile, self.task = profile, task
        horizon = task.total_time
        self._k = [s.realize(rng, horizon) for s in profile.stiffness_schedule]
        self._b = [s.realize(rng, horizon) for s in profile.damping_schedule]
        self._e = profile.effort_schedule.realize(rng, horizon)
        direction = task.end - task.start
        self._direction = direction / max(float(np.linalg.norm(direction)), 1e-12)

    def state(self, t: float) -> HumanState:
        """Stiffness, damping, intended position and effort force at time ``t`` (s)."""
        p = self.profile
        k = np.array([p.stiffness[i] * self._k[i](t) for i in range(2)])
        b = np.array([p.damping[i] * self._b[i](t) for i in range(2)])
        planned = self.task.evaluate(t + p.intent_lead)[0]
        intent = self.task.start + p.intent_gain * (planned - self.task.start) + p.intent_offset
        effort = p.effort * self._e(t) * self._direction
        return HumanState(np.maximum(k, 0.0), np.maximum(b, 0.0), intent, effort)

    def trajectory(self, times: ArrayLike) -> HumanState:
        """:meth:`state` at every time of ``times`` (s, shape (n,)) at once: fields of
        shape (n, 2). The environment evaluates a whole episode this way at reset."""
        p, t = self.profile, np.asarray(times, dtype=float)
        k = np.stack([p.stiffness[i] * self._k[i].values(t) for i in range(2)], axis=-1)
        b = np.stack([p.damping[i] * self._b[i].values(t) for i in range(2)], axis=-1)
        planned = self.task.evaluate(t + p.intent_lead)[0]
        intent = self.task.start + p.intent_gain * (planned - self.task.start) + np.asarray(p.intent_offset)
        effort = p.effort * self._e.values(t)[:, None] * self._direction
        return HumanState(np.maximum(k, 0.0), np.maximum(b, 0.0), intent, effort)


#: Relative spread of a sampled person around the participation table (uniform, +-).
PERSON_SPREAD = {"stiffness": 0.3, "damping": 0.3, "effort": 0.5}
INTENT_LEAD_RANGE = (-0.3, 0.3)  # s


def sample_profile(rng: np.random.Generator, participation: float, mass: float = 1.5) -> HumanProfile:
    """A person drawn around :func:`profile_from_participation`: K_h and B_h scaled by
    U(0.7, 1.3) per axis, the effort by U(0.5, 1.5), an intent lead of U(-0.3, 0.3) s.

    Between-subject spread of end-point stiffness is of this order (Mussa-Ivaldi et al.
    1985; Tsuji et al. 1995 report 2-3x ranges across subjects and postures).
    """
    base = profile_from_participation(participation, mass)
    k = np.asarray(base.stiffness) * rng.uniform(
        1 - PERSON_SPREAD["stiffness"], 1 + PERSON_SPREAD["stiffness"], 2
    )
    b = np.asarray(base.damping) * rng.uniform(1 - PERSON_SPREAD["damping"], 1 + PERSON_SPREAD["damping"], 2)
    effort = base.effort * rng.uniform(1 - PERSON_SPREAD["effort"], 1 + PERSON_SPREAD["effort"])
    lead = rng.uniform(*INTENT_LEAD_RANGE)
    return replace(base, stiffness=tuple(k), damping=tuple(b), effort=float(effort), intent_lead=float(lead))


@dataclass(frozen=True)
class PersonDistribution:
    """A population of people to draw from at every episode (plain data).

    Attributes:
        participation: (low, high) of a uniform participation level.
        fatigue_probability: chance that the effort fades over the episode.
        fatigue_end: (low, high) of the effort factor reached at the episode's end.
        effort_drop_probability: chance of a sudden drop of effort mid-movement.
        effort_drop_time: (low, high) time (s) of that drop; effort_drop_to: factor after it.
    Each person is then drawn by :func:`sample_profile` around the participation table.
    """

    participation: tuple[float, float] = (0.2, 1.0)
    fatigue_probability: float = 0.3
    fatigue_end: tuple[float, float] = (0.4, 1.0)
    effort_drop_probability: float = 0.0
    effort_drop_time: tuple[float, float] = (3.0, 7.0)
    effort_drop_to: float = 0.0
    horizon: float = 10.0

    def sample(self, rng: np.random.Generator) -> HumanProfile:
        """One person; all draws from ``rng``."""
        prof = sample_profile(rng, float(rng.uniform(*self.participation)))
        if rng.uniform() < self.fatigue_probability:
            end = float(rng.uniform(*self.fatigue_end))
            prof = replace(
                prof,
                effort_schedule=Schedule("ramp", value=1.0, end_value=end, t_end=self.horizon),
                # one schedule for both axes (see HumanProfile.__init__); mypy types replace() by the fields
                stiffness_schedule=Schedule(  # type: ignore[arg-type]
                    "ramp", value=1.0, end_value=0.5 * (1 + end), t_end=self.horizon
                ),
            )
        if rng.uniform() < self.effort_drop_probability:
            t = float(rng.uniform(*self.effort_drop_time))
            prof = replace(
                prof, effort_schedule=Schedule("step", value=1.0, end_value=self.effort_drop_to, t_start=t)
            )
        return prof

    @classmethod
    def get(cls, spec: str | dict[str, Any]) -> PersonDistribution:
        """A preset name of :data:`DISTRIBUTIONS` or a dict of fields (unknown keys raise)."""
        if isinstance(spec, dict):
            reject_unknown_keys(cls, spec, "person distribution")
            kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()}
            return cls(**kwargs)
        if spec not in DISTRIBUTIONS:
            raise ValueError(f"unknown person distribution {spec!r}; presets are {sorted(DISTRIBUTIONS)}")
        return DISTRIBUTIONS[spec]


#: The training distribution, and out-of-distribution populations for held-out tests.
DISTRIBUTIONS: dict[str, PersonDistribution] = {
    "train": PersonDistribution(),
    "ood_low_participation": PersonDistribution(participation=(0.0, 0.15), fatigue_probability=0.0),
    "ood_fast_fatigue": PersonDistribution(fatigue_probability=1.0, fatigue_end=(0.0, 0.2)),
    "ood_effort_drop": PersonDistribution(fatigue_probability=0.0, effort_drop_probability=1.0),
}
