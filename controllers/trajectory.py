"""Quintic (minimum-jerk) trajectories and the paper's task presets.

A point-to-point quintic with zero velocity and acceleration at both ends is the
minimum-jerk profile (Flash & Hogan, J Neurosci 5(7):1688, 1985)::

    x(t) = x0 + h (10 s^3 - 15 s^4 + 6 s^5),  s = t / T,  h = xf - x0

with peak speed 1.875 h / T at s = 0.5. Positions in m, times in s.
A :class:`Task` chains such segments through waypoints, optionally with holds.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.config import reject_unknown_keys

Array = NDArray[np.float64]


def quintic_profile(s: ArrayLike) -> tuple[Array, Array, Array]:
    """Normalised minimum-jerk profile and its first two derivatives in s.

    ``s`` is clipped to [0, 1], so the profile holds its end values outside.
    """
    x: Array = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    s2, s3 = x * x, x * x * x
    pos = s3 * (10.0 - 15.0 * x + 6.0 * s2)
    vel = 30.0 * s2 * (1.0 - 2.0 * x + s2)
    acc = 60.0 * x * (1.0 - 3.0 * x + 2.0 * s2)
    return pos, vel, acc


def quintic(t: ArrayLike, start: ArrayLike, end: ArrayLike, duration: float) -> tuple[Array, Array, Array]:
    """Position (m), velocity (m/s) and acceleration (m/s^2) of a quintic move.

    ``t`` (s) may be a scalar or an array; the outputs have shape
    ``t.shape + start.shape``. Before t=0 and after ``duration`` the plan rests.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    t = np.asarray(t, dtype=float)
    p, v, a = quintic_profile(t / duration)
    h = end - start
    expand = (...,) + (None,) * start.ndim
    return (
        start + h * p[expand],
        h * v[expand] / duration,
        h * a[expand] / duration**2,
    )


@dataclass(frozen=True)
class Task:
    """A reaching task: quintic segments through ``waypoints`` (m).

    Attributes:
        waypoints: handle positions (m), at least two, e.g. ``((0.5, 0.0), (0.2, 0.0))``.
        durations: duration (s) of each segment, one fewer than waypoints.
        hold_start: time (s) at rest on the first waypoint before moving.
        hold_end: time (s) at rest on the last waypoint after moving.
    """

    waypoints: tuple[tuple[float, float], ...]
    durations: tuple[float, ...]
    hold_start: float = 0.0
    hold_end: float = 0.0

    def __post_init__(self) -> None:
        wp = np.asarray(self.waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 2:
            raise ValueError(f"waypoints must be >= 2 points (x, y) in m, got {self.waypoints!r}")
        if not np.all(np.isfinite(wp)):
            raise ValueError(f"waypoints must be finite, got {self.waypoints!r}")
        if len(self.durations) != wp.shape[0] - 1:
            raise ValueError(
                f"durations needs {wp.shape[0] - 1} entries (one per segment), "
                f"got {len(self.durations)}: {self.durations!r}"
            )
        for name, value in [("duration", d) for d in self.durations] + [
            ("hold_start", self.hold_start),
            ("hold_end", self.hold_end),
        ]:
            if not np.isfinite(value) or value < 0 or (name == "duration" and value == 0):
                raise ValueError(f"{name} must be a finite time in s (> 0 for a segment), got {value!r}")
        # Normalise to tuples of floats so equality and hashing are by value.
        object.__setattr__(self, "waypoints", tuple((float(x), float(y)) for x, y in wp))
        object.__setattr__(self, "durations", tuple(float(d) for d in self.durations))

    @property
    def total_time(self) -> float:
        """Total task time (s), holds included."""
        return self.hold_start + sum(self.durations) + self.hold_end

    @property
    def start(self) -> Array:
        return np.asarray(self.waypoints[0])

    @property
    def end(self) -> Array:
        return np.asarray(self.waypoints[-1])

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Desired position, velocity and acceleration at time(s) ``t`` (s).

        Outputs have shape ``t.shape + (2,)``. A scalar ``t`` takes a fast path of plain
        float arithmetic (the control loop calls this every step).
        """
        if np.ndim(t) == 0:
            return self._evaluate_scalar(float(t))  # type: ignore[arg-type]
        t = np.asarray(t, dtype=float)
        wp = np.asarray(self.waypoints)
        pos = np.broadcast_to(wp[0], t.shape + (2,)).copy()
        vel = np.zeros(t.shape + (2,))
        acc = np.zeros(t.shape + (2,))
        t0 = self.hold_start
        for k, duration in enumerate(self.durations):
            p, v, a = quintic(t - t0, wp[k], wp[k + 1], duration)
            active = ((t >= t0) & (t < t0 + duration))[..., None]
            after = (t >= t0 + duration)[..., None]
            pos = np.where(active | after, p, pos)
            vel = np.where(active, v, vel)
            acc = np.where(active, a, acc)
            t0 += duration
        return pos, vel, acc

    def _evaluate_scalar(self, t: float) -> tuple[Array, Array, Array]:
        """:meth:`evaluate` for one time (s), same numbers without array machinery."""
        wp, t0 = self.waypoints, self.hold_start
        for k, duration in enumerate(self.durations):
            if t0 <= t < t0 + duration:
                s = (t - t0) / duration
                s2 = s * s
                p = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
                v = 30.0 * s2 * (1.0 - 2.0 * s + s2) / duration
                a = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (duration * duration)
                (x0, y0), (x1, y1) = wp[k], wp[k + 1]
                hx, hy = x1 - x0, y1 - y0
                return (
                    np.array([x0 + hx * p, y0 + hy * p]),
                    np.array([hx * v, hy * v]),
                    np.array([hx * a, hy * a]),
                )
            t0 += duration
        rest = wp[0] if t < self.hold_start else wp[-1]
        return np.array(rest, dtype=float), np.zeros(2), np.zeros(2)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["waypoints"] = [list(w) for w in self.waypoints]
        d["durations"] = list(self.durations)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Task:
        """Build a task from plain data; unknown keys raise ``ValueError``."""
        reject_unknown_keys(cls, data, "task")
        d = dict(data)
        d["waypoints"] = tuple(tuple(w) for w in d.get("waypoints", ()))
        d["durations"] = tuple(d.get("durations", ()))
        return cls(**d)


#: The paper's two tasks. Durations: §3.3 states 10 s; §3.1 states no duration,
#: so the identification move uses the same 10 s (an assumption, see README).
TASKS: dict[str, Task] = {
    "identification": Task(waypoints=((0.4, 0.0), (0.3, 0.0)), durations=(10.0,)),
    "reach_ac": Task(waypoints=((0.5, 0.0), (0.2, 0.0)), durations=(10.0,)),
}


def get_task(task: str | Task | dict[str, Any]) -> Task:
    """Resolve a preset name, a plain dict or a :class:`Task` into a Task."""
    if isinstance(task, Task):
        return task
    if isinstance(task, dict):
        return Task.from_dict(task)
    if task not in TASKS:
        raise ValueError(f"unknown task preset {task!r}; presets are {sorted(TASKS)}")
    return TASKS[task]
