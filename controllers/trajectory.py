"""Quintic (minimum-jerk) trajectories, the circle, and the task presets.

A point-to-point quintic with zero velocity and acceleration at both ends is the
minimum-jerk profile (Flash & Hogan, J Neurosci 5(7):1688, 1985)::

    x(t) = x0 + h (10 s^3 - 15 s^4 + 6 s^5),  s = t / T,  h = xf - x0

with peak speed 1.875 h / T at s = 0.5. Positions in m, times in s.
A :class:`Task` chains such segments through waypoints, optionally with holds; a
:class:`Circle` runs once round a circle with the same profile on its angle; a
:class:`SampledPath` runs along any curve given as sampled points, with the same profile on
its arc length. All give the plan (:meth:`Task.evaluate`) and the local direction of motion
(:meth:`Task.direction`, the unit vector the simulated person's effort, assistance and
error are taken along).

Presets (:data:`TASKS`): the paper's two tasks, the eight centre-out reaches of the
MIT-Manus protocol (:data:`CENTRE_OUT`) and a circle (see :data:`CENTRE_OUT_CENTRE` and
:data:`CIRCLE` for the constants and why). A :class:`TaskDistribution` (presets
:data:`TASK_DISTRIBUTIONS`) draws a task per episode from a seeded generator: random reaches
across the workspace at the paper's speed, the centre-out reaches, random circles and A -> C.
"""

from __future__ import annotations

import bisect
import math
import numbers
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from functools import cached_property
from typing import Any, TypeAlias, TypedDict, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.config import reject_unknown_keys
from controllers.safety import SafetyLimits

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
        try:
            wp = np.asarray(self.waypoints, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"waypoints must be >= 2 points (x, y) of numbers in m, got {self.waypoints!r}; "
                "give e.g. [[0.5, 0.0], [0.2, 0.0]]"
            ) from None
        if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 2:
            raise ValueError(f"waypoints must be >= 2 points (x, y) in m, got {self.waypoints!r}")
        if not np.all(np.isfinite(wp)):
            raise ValueError(f"waypoints must be finite, got {self.waypoints!r}")
        if isinstance(self.durations, str | bytes) or not isinstance(self.durations, Iterable):
            raise ValueError(f"durations must be a list of segment times in s, got {self.durations!r}")
        if len(self.durations) != wp.shape[0] - 1:
            raise ValueError(
                f"durations needs {wp.shape[0] - 1} entries (one per segment), "
                f"got {len(self.durations)}: {self.durations!r}"
            )
        for name, value in [("duration", d) for d in self.durations] + [
            ("hold_start", self.hold_start),
            ("hold_end", self.hold_end),
        ]:
            if not _finite(value) or value < 0 or (name == "duration" and value == 0):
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

    @property
    def moves(self) -> bool:
        """Whether any segment moves (a task of one repeated point has no direction)."""
        return bool(np.any(self._directions != 0.0))

    def segment_directions(self) -> Array:
        """Unit direction (end - start) / |end - start| of each segment, (n_segments, 2).

        A segment that does not move (a repeated waypoint: a hold) takes the direction of
        the last moving segment before it, else of the first one after it; all rows are
        zero when no segment moves.
        """
        return self._directions.copy()

    @cached_property
    def _directions(self) -> Array:  # segment_directions, computed once (a frozen task)
        wp = np.asarray(self.waypoints)
        rows: list[Array | None] = []
        for k in range(len(self.durations)):
            h = wp[k + 1] - wp[k]
            length = float(np.linalg.norm(h))
            rows.append(h / max(length, 1e-12) if length >= 1e-9 else None)
        moving = [r for r in rows if r is not None]
        last = moving[0] if moving else np.zeros(2)
        out = np.zeros((len(rows), 2))
        for k, r in enumerate(rows):
            last = r if r is not None else last
            out[k] = last
        return out

    def direction(self, t: ArrayLike) -> Array:
        """The unit direction of motion at time(s) ``t`` (s), shape ``t.shape + (2,)``: that
        of the segment active at t (:meth:`segment_directions`), the first segment's before
        it starts, the last one's after the end. Constant for a single-segment task:
        (end - start) / |end - start|."""
        dirs, starts = self._directions, self._segment_starts
        if np.ndim(t) == 0:
            k = 0
            while k < len(starts) and float(t) >= starts[k]:  # type: ignore[arg-type]
                k += 1
            return dirs[k].copy()
        return dirs[np.searchsorted(starts, np.asarray(t, dtype=float), side="right")]

    @cached_property
    def _segment_starts(self) -> Array:
        """The start times (s) of segments 1, 2, ..., accumulated as :meth:`evaluate` does."""
        starts, t0 = [], self.hold_start
        for duration in self.durations[:-1]:
            t0 += duration
            starts.append(t0)
        return np.array(starts)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["waypoints"] = [list(w) for w in self.waypoints]
        d["durations"] = list(self.durations)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Task:
        """Build a task from plain data; unknown keys raise ``ValueError``. An optional
        ``"kind": "waypoints"`` (what :func:`get_task` dispatches on) is accepted."""
        data = _without_kind(data, "waypoints")
        reject_unknown_keys(cls, data, "task")
        d = {"waypoints": (), "durations": (), **data}  # __post_init__ checks and normalises them
        return cls(**d)


def _without_kind(data: dict[str, Any], kind: str) -> dict[str, Any]:
    """``data`` without its ``"kind"`` key, which must be ``kind`` if present."""
    if not isinstance(data, dict):
        raise ValueError(f"a task must be a preset name, a dict or a task object, got {data!r}")
    if "kind" not in data:
        return data
    if data["kind"] != kind:
        raise ValueError(f"a {kind!r} task dict has kind {data['kind']!r}; use kind {kind!r}")
    return {k: v for k, v in data.items() if k != "kind"}


def _finite(value: Any) -> bool:
    """A finite real number (not a bool)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _time(name: str, value: Any, positive: bool, what: str = "circle") -> float:
    """A finite time (s), > 0 with ``positive`` else >= 0, or a ValueError naming ``what``."""
    if not _finite(value) or value < 0 or (positive and value == 0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"{what} {name} must be a finite time in s, {bound}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Circle:
    """Once round a circle: ``x(t) = centre + radius (cos phi, sin phi)`` with the angle
    ``phi(t) = phi_0 +- 2 pi p(s)``, p the minimum-jerk profile of :func:`quintic_profile`
    and s = (t - hold_start) / duration, so the handle starts and ends at rest on the same
    point (velocity and acceleration zero) and the path is the circle at every t.

    The same interface as :class:`Task` (``total_time``, ``start``, ``end``, ``evaluate``,
    ``direction``, ``to_dict`` / ``from_dict``); its dict carries ``"kind": "circle"``,
    which :func:`get_task` dispatches on.

    Attributes:
        centre: the circle's centre (x, y) in m.
        radius: its radius (m, > 0).
        duration: time (s, > 0) for the full turn.
        start_angle: angle (deg) of the start point about the centre, from +x.
        clockwise: run clockwise (default anticlockwise, the angle increasing).
        hold_start, hold_end: time (s) at rest on the start point before and after the turn.
    """

    centre: tuple[float, float]
    radius: float
    duration: float
    start_angle: float = 0.0
    clockwise: bool = False
    hold_start: float = 0.0
    hold_end: float = 0.0

    def __post_init__(self) -> None:
        try:
            c = np.asarray(self.centre, dtype=float)
        except (TypeError, ValueError):
            c = np.full(0, np.nan)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(
                f"circle centre must be a finite point (x, y) in m, got {self.centre!r}; "
                "give e.g. (0.35, 0.0)"
            )
        r = self.radius
        if not (_finite(r) and r > 0):
            raise ValueError(
                f"circle radius must be a positive, finite length in m, got {r!r}; give e.g. 0.08"
            )
        angle = self.start_angle
        if not _finite(angle):
            raise ValueError(f"circle start_angle must be a finite angle in deg, got {angle!r}")
        if not isinstance(self.clockwise, bool | np.bool_):
            raise ValueError(f"circle clockwise must be True or False, got {self.clockwise!r}")
        put = object.__setattr__
        put(self, "duration", _time("duration", self.duration, positive=True))
        put(self, "hold_start", _time("hold_start", self.hold_start, positive=False))
        put(self, "hold_end", _time("hold_end", self.hold_end, positive=False))
        put(self, "centre", (float(c[0]), float(c[1])))
        put(self, "radius", float(r))
        put(self, "start_angle", float(angle))
        put(self, "clockwise", bool(self.clockwise))

    @property
    def total_time(self) -> float:
        """Total task time (s), holds included."""
        return self.hold_start + self.duration + self.hold_end

    @property
    def turn(self) -> float:
        """The signed angle of the full turn (rad): 2 pi anticlockwise, -2 pi clockwise."""
        return -2.0 * math.pi if self.clockwise else 2.0 * math.pi

    def _point(self, phi: float) -> Array:
        return np.array([self.centre[0] + self.radius * math.cos(phi),
                         self.centre[1] + self.radius * math.sin(phi)])  # fmt: skip

    @property
    def start(self) -> Array:
        return self._point(math.radians(self.start_angle))

    @property
    def end(self) -> Array:
        """The end point: the start point, up to rounding (cos and sin of phi_0 + 2 pi)."""
        return self._point(math.radians(self.start_angle) + self.turn)

    def angle(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """phi (rad), phi' (rad/s) and phi'' (rad/s^2) at time(s) ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        p, v, a = quintic_profile((t - self.hold_start) / self.duration)
        turn, T = self.turn, self.duration
        return math.radians(self.start_angle) + turn * p, turn * v / T, turn * a / (T * T)

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Desired position, velocity and acceleration at time(s) ``t`` (s), shape
        ``t.shape + (2,)``; a scalar ``t`` takes a fast path of plain float arithmetic."""
        if np.ndim(t) == 0:
            return self._evaluate_scalar(float(t))  # type: ignore[arg-type]
        phi, w, dw = self.angle(t)
        c, s = np.cos(phi), np.sin(phi)
        radial = np.stack([c, s], axis=-1)
        tangent = np.stack([-s, c], axis=-1)
        r = self.radius
        pos = np.asarray(self.centre) + r * radial
        vel = (r * w)[..., None] * tangent
        acc = (r * dw)[..., None] * tangent - (r * w * w)[..., None] * radial
        return pos, vel, acc

    def _evaluate_scalar(self, t: float) -> tuple[Array, Array, Array]:
        """:meth:`evaluate` for one time (s) without array machinery."""
        s = min(max((t - self.hold_start) / self.duration, 0.0), 1.0)
        s2 = s * s
        turn, T, r = self.turn, self.duration, self.radius
        phi = math.radians(self.start_angle) + turn * (s2 * s * (10.0 - 15.0 * s + 6.0 * s2))
        w = turn * 30.0 * s2 * (1.0 - 2.0 * s + s2) / T
        dw = turn * 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (T * T)
        c, sn = math.cos(phi), math.sin(phi)
        return (
            np.array([self.centre[0] + r * c, self.centre[1] + r * sn]),
            np.array([-r * w * sn, r * w * c]),
            np.array([-r * dw * sn - r * w * w * c, r * dw * c - r * w * w * sn]),
        )

    def direction(self, t: ArrayLike) -> Array:
        """The unit tangent of the path in the direction of travel at time(s) ``t`` (s),
        shape ``t.shape + (2,)``; defined at rest too (the tangent at the resting angle)."""
        phi = self.angle(t)[0]
        sign = -1.0 if self.clockwise else 1.0
        return np.stack([-sign * np.sin(phi), sign * np.cos(phi)], axis=-1)

    @property
    def moves(self) -> bool:
        return True

    def to_dict(self) -> dict[str, Any]:
        """Plain data with ``"kind": "circle"`` (:func:`get_task` reads it back)."""
        return {"kind": "circle", **asdict(self), "centre": list(self.centre)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Circle:
        """Build a circle from plain data (``kind`` optional, must be ``"circle"``); unknown
        keys raise ``ValueError``."""
        data = _without_kind(data, "circle")
        reject_unknown_keys(cls, data, "circle task")
        for key in ("centre", "radius", "duration"):
            if key not in data:
                raise ValueError(f"a circle task needs {key!r} (centre (x, y) m, radius m, duration s)")
        return cls(**{**data, "centre": tuple(data["centre"])})


#: The timing laws of a :class:`SampledPath`: the arc length travelled s(t) = L p(t / T).
PATH_TIMINGS = ("minimum_jerk",)


@dataclass(frozen=True)
class SampledPath:
    """A general path: the polyline through sampled ``points`` (m), travelled with the
    minimum-jerk profile on its arc length (a path and its time scaling, Lynch & Park,
    *Modern Robotics*, 2017, ch. 9)::

        s(t) = L p(u),  u = (t - hold_start) / duration,  p(u) = 10 u^3 - 15 u^4 + 6 u^5

    with L the polyline's length (m): the handle rests on the first point, moves off and
    arrives on the last point with zero speed and acceleration, reaches arc length L / 2 at
    u = 1/2 and its peak speed 15/8 L / duration there. Position x(s) is the point at arc
    length s along the polyline, velocity s' t_k and acceleration s'' t_k, t_k the unit
    direction of the segment the handle is on (the polyline's corners turn it at once: sample
    a smooth curve densely; consecutive repeated points are dropped). Two points give the
    straight quintic of a one-segment :class:`Task`.

    The same interface as :class:`Task`; its dict carries ``"kind": "path"``, e.g.
    ``get_task({"kind": "path", "points": [[0.45, 0], [0.35, 0.1], [0.25, 0]], "duration": 8})``.
    The environment checks at construction that every point and the whole path lie in the
    arm's workspace (:func:`check_in_workspace`) and, with the safety monitor on, that the
    planned speed stays below its limit (:func:`check_speed`).

    Attributes:
        points: at least two points (x, y) in m along the curve, in the order travelled.
        duration: time (s, > 0) from the first point to the last.
        timing: the timing law on the arc length: ``"minimum_jerk"`` (the quintic above).
        hold_start, hold_end: time (s) at rest on the first and on the last point.
    """

    points: tuple[tuple[float, float], ...]
    duration: float
    timing: str = "minimum_jerk"
    hold_start: float = 0.0
    hold_end: float = 0.0

    def __post_init__(self) -> None:
        try:
            pts = np.asarray(self.points, dtype=float)
        except (TypeError, ValueError):
            pts = np.full((0, 0), np.nan)
        if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            raise ValueError(
                f"path points must be >= 2 finite points (x, y) in m, got {self.points!r}; "
                "give e.g. [[0.45, 0.0], [0.35, 0.1], [0.25, 0.0]]"
            )
        if self.timing not in PATH_TIMINGS:
            raise ValueError(f"path timing {self.timing!r} is unknown; timings are {list(PATH_TIMINGS)}")
        if not np.any(pts != pts[0]):
            raise ValueError(f"path points must not all be the same point, got {self.points!r}")
        put = object.__setattr__
        for name, positive in (("duration", True), ("hold_start", False), ("hold_end", False)):
            put(self, name, _time(name, getattr(self, name), positive, "path"))
        put(self, "points", tuple((float(x), float(y)) for x, y in pts))

    @cached_property
    def _vertices(self) -> Array:
        """The points without consecutive repeats (every segment has a length)."""
        pts = np.asarray(self.points)
        return pts[np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0.0, axis=1)])]

    @cached_property
    def _segments(self) -> tuple[Array, Array, Array]:
        """(segment start points (n, 2), unit directions (n, 2), arc length at each start (n,))."""
        h = np.diff(self._vertices, axis=0)
        lengths = np.hypot(h[:, 0], h[:, 1])
        return self._vertices[:-1], h / lengths[:, None], np.concatenate([[0.0], np.cumsum(lengths)[:-1]])

    @cached_property
    def length(self) -> float:
        """The polyline's length L (m)."""
        h = np.diff(self._vertices, axis=0)
        return float(np.sum(np.hypot(h[:, 0], h[:, 1])))

    @property
    def total_time(self) -> float:
        """Total task time (s), holds included."""
        return self.hold_start + self.duration + self.hold_end

    @property
    def start(self) -> Array:
        return np.asarray(self.points[0])

    @property
    def end(self) -> Array:
        return np.asarray(self.points[-1])

    @property
    def moves(self) -> bool:
        return True

    def arc_length(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """s (m), s' (m/s) and s'' (m/s^2) of the timing law at time(s) ``t`` (s)."""
        p, v, a = quintic_profile((np.asarray(t, dtype=float) - self.hold_start) / self.duration)
        L, T = self.length, self.duration
        return L * p, L * v / T, L * a / (T * T)

    def _segment(self, s: Array) -> NDArray[np.intp]:
        """The segment each arc length ``s`` (m) lies on (the last one at the end)."""
        starts = self._segments[2]
        return np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(starts) - 1)

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Desired position, velocity and acceleration at time(s) ``t`` (s), shape
        ``t.shape + (2,)``; a scalar ``t`` takes a fast path of plain float arithmetic."""
        if np.ndim(t) == 0:
            return self._evaluate_scalar(float(t))  # type: ignore[arg-type]
        s, ds, dds = self.arc_length(t)
        origin, unit, s0 = self._segments
        k = self._segment(s)
        pos = origin[k] + (s - s0[k])[..., None] * unit[k]
        return pos, ds[..., None] * unit[k], dds[..., None] * unit[k]

    def _evaluate_scalar(self, t: float) -> tuple[Array, Array, Array]:
        """:meth:`evaluate` for one time (s) without array machinery."""
        u = min(max((t - self.hold_start) / self.duration, 0.0), 1.0)
        u2, L, T = u * u, self.length, self.duration
        s = L * u2 * u * (10.0 - 15.0 * u + 6.0 * u2)
        ds = L * 30.0 * u2 * (1.0 - 2.0 * u + u2) / T
        dds = L * 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2) / (T * T)
        origin, unit, s0 = self._segments
        k = min(max(bisect.bisect_right(s0.tolist(), s) - 1, 0), len(s0) - 1)
        (x0, y0), (ux, uy), along = origin[k], unit[k], s - s0[k]
        return (
            np.array([x0 + along * ux, y0 + along * uy]),
            np.array([ds * ux, ds * uy]),
            np.array([dds * ux, dds * uy]),
        )

    def direction(self, t: ArrayLike) -> Array:
        """The unit direction of the segment the handle is on at time(s) ``t`` (s), shape
        ``t.shape + (2,)``: the first segment's before the move, the last one's after it."""
        return self._segments[1][self._segment(self.arc_length(t)[0])].copy()

    def to_dict(self) -> dict[str, Any]:
        """Plain data with ``"kind": "path"`` (:func:`get_task` reads it back)."""
        return {"kind": "path", **asdict(self), "points": [list(p) for p in self.points]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SampledPath:
        """Build a path from plain data (``kind`` optional, must be ``"path"``); unknown keys
        and a missing ``points`` or ``duration`` raise ``ValueError``."""
        data = _without_kind(data, "path")
        reject_unknown_keys(cls, data, "path task")
        for key in ("points", "duration"):
            if key not in data:
                raise ValueError(
                    f"a path task needs {key!r} (points [[x, y], ...] in m along the curve, duration s)"
                )
        return cls(**data)


#: Any task of :data:`TASKS`: what :func:`get_task` returns and the environment runs.
AnyTask: TypeAlias = Task | Circle | SampledPath
#: The dict forms :func:`get_task` reads, by their ``"kind"`` (absent: ``"waypoints"``).
TASK_KINDS: dict[str, type[Task] | type[Circle] | type[SampledPath]] = {
    "waypoints": Task,
    "circle": Circle,
    "path": SampledPath,
}

#: The centre-out task (MIT-Manus: Krebs, Hogan, Aisen & Volpe, IEEE Trans. Rehabil. Eng.
#: 6(1):75, 1998, eight targets 45 deg apart on a 14 cm circle). The centre (0.35, 0) m is
#: the middle of the paper's A -> C reach (0.5, 0) -> (0.2, 0); the 14 cm radius keeps every
#: target within 0.21-0.49 m of the shoulder (the radii of the paper's task, far inside the
#: clamped workspace 0.02-0.78 m, elbow +1 at 104-150 deg). The duration gives the paper's
#: peak speed: 1.875 h / T = 1.875 x 0.14 / 4.7 = 0.056 m/s against 1.875 x 0.3 / 10 =
#: 0.056 m/s for A -> C (4.7 s: a whole number of 0.1 s actions).
CENTRE_OUT_CENTRE = (0.35, 0.0)
CENTRE_OUT_RADIUS = 0.14  # m
CENTRE_OUT_DURATION = 4.7  # s
CENTRE_OUT_TARGETS = 8


def centre_out_task(k: int) -> Task:
    """The centre-out reach to target ``k`` (0-7): one quintic from the centre to the point
    at angle k x 45 deg (k = 0 along +x, anticlockwise) on the target circle."""
    if not (isinstance(k, int) and 0 <= k < CENTRE_OUT_TARGETS):
        raise ValueError(f"centre-out target must be an integer in [0, {CENTRE_OUT_TARGETS - 1}], got {k!r}")
    angle = 2.0 * math.pi * k / CENTRE_OUT_TARGETS
    cx, cy = CENTRE_OUT_CENTRE
    # rounded to 1e-12 m, so that cos 90 deg gives 0 and not 6e-17
    target = (
        round(cx + CENTRE_OUT_RADIUS * math.cos(angle), 12),
        round(cy + CENTRE_OUT_RADIUS * math.sin(angle), 12),
    )
    return Task(waypoints=(CENTRE_OUT_CENTRE, target), durations=(CENTRE_OUT_DURATION,))


#: The names of the eight centre-out presets, target k at angle k x 45 deg.
CENTRE_OUT: tuple[str, ...] = tuple(f"centre_out_{k}" for k in range(CENTRE_OUT_TARGETS))

#: The circle preset: the centre-out centre, radius 8 cm (the path stays within 0.27-0.43 m of
#: the shoulder), once round anticlockwise from angle 0 in the paper's 10 s (the default
#: episode's 100 actions); peak speed 2 pi x 1.875 r / T = 0.094 m/s.
CIRCLE = Circle(centre=CENTRE_OUT_CENTRE, radius=0.08, duration=10.0)


def figure_eight(
    centre: tuple[float, float] = CENTRE_OUT_CENTRE, half_width: float = 0.1, samples: int = 241
) -> tuple[tuple[float, float], ...]:
    """A figure eight (the lemniscate of Gerono, x = c + w (sin u, sin u cos u), u in [0, 2 pi])
    about ``centre`` (m), ``half_width`` (m) along x and half that along y, sampled densely:
    a closed curve that crosses itself, of a shape no training distribution draws."""
    u = np.linspace(0.0, 2.0 * math.pi, samples)
    x, y = centre[0] + half_width * np.sin(u), centre[1] + half_width * np.sin(u) * np.cos(u)
    pts = np.stack([x, y], axis=1)
    return tuple((float(x), float(y)) for x, y in pts)


#: A figure eight through the centre-out centre, at the circle preset's peak speed
#: (15/8 L / T with L its 0.61 m length: T = 12 s gives 0.096 m/s); the benchmark's task that
#: no training distribution (v0's A -> C, v1's ``workspace``) contains.
FIGURE_EIGHT = SampledPath(points=figure_eight(), duration=12.0)


class Presets(TypedDict):
    """The presets of :data:`TASKS`, typed per name: the paper's tasks and the centre-out
    reaches are :class:`Task`, ``circle`` a :class:`Circle` (so ``TASKS["reach_ac"]`` is a
    Task to the type checker, as code written for the paper's tasks expects)."""

    identification: Task
    reach_ac: Task
    centre_out_0: Task
    centre_out_1: Task
    centre_out_2: Task
    centre_out_3: Task
    centre_out_4: Task
    centre_out_5: Task
    centre_out_6: Task
    centre_out_7: Task
    circle: Circle
    figure_eight: SampledPath


#: The paper's two tasks. Durations: §3.3 states 10 s; §3.1 states no duration,
#: so the identification move uses the same 10 s (an assumption, see docs/environment/plant.md).
#: Then the benchmark's centre-out reaches (:data:`CENTRE_OUT`) and circle (:data:`CIRCLE`).
TASKS: Presets = {
    "identification": Task(waypoints=((0.4, 0.0), (0.3, 0.0)), durations=(10.0,)),
    "reach_ac": Task(waypoints=((0.5, 0.0), (0.2, 0.0)), durations=(10.0,)),
    "centre_out_0": centre_out_task(0),
    "centre_out_1": centre_out_task(1),
    "centre_out_2": centre_out_task(2),
    "centre_out_3": centre_out_task(3),
    "centre_out_4": centre_out_task(4),
    "centre_out_5": centre_out_task(5),
    "centre_out_6": centre_out_task(6),
    "centre_out_7": centre_out_task(7),
    "circle": CIRCLE,
    "figure_eight": FIGURE_EIGHT,
}


def get_task(task: str | AnyTask | dict[str, Any]) -> AnyTask:
    """Resolve a preset name, a plain dict or a task object into a task.

    A dict is a :class:`Task`'s (``waypoints``, ``durations``, ...) unless its ``"kind"``
    names another of :data:`TASK_KINDS`: ``{"kind": "circle", "centre": [0.35, 0],
    "radius": 0.08, "duration": 10}`` is a :class:`Circle` (what ``Circle.to_dict`` writes),
    ``{"kind": "path", "points": [[x, y], ...], "duration": 10}`` a :class:`SampledPath`.
    """
    if isinstance(task, Task | Circle | SampledPath):
        return task
    if isinstance(task, dict):
        kind = task.get("kind", "waypoints")
        if kind not in TASK_KINDS:
            raise ValueError(f"unknown task kind {kind!r}; kinds are {sorted(TASK_KINDS)}")
        return TASK_KINDS[kind].from_dict(task)
    presets = cast("dict[str, AnyTask]", TASKS)
    if task not in presets:
        raise ValueError(f"unknown task preset {task!r}; presets are {sorted(presets)}")
    return presets[task]


def peak_speed(task: AnyTask, samples: int = 2001) -> tuple[float, float]:
    """(the planned peak speed of ``task`` (m/s), its time (s)), sampled at ``samples`` times."""
    times = np.linspace(0.0, task.total_time, samples)
    vel = task.evaluate(times)[1]
    speed = np.hypot(vel[:, 0], vel[:, 1])
    i = int(np.argmax(speed))
    return float(speed[i]), float(times[i])


def check_speed(task: AnyTask, max_speed: float, samples: int = 2001) -> None:
    """Raise ``ValueError`` if the planned speed of ``task`` exceeds ``max_speed`` (m/s)
    anywhere (a plan the safety monitor would stop by itself), naming the time, the speed
    and the fixes. Sampled at ``samples`` times over the task."""
    top, when = peak_speed(task, samples)
    if top > max_speed:
        raise ValueError(
            f"the task's planned speed reaches {top:.3f} m/s at t = {when:.2f} s, above the "
            f"safety monitor's max_speed {max_speed:.3f} m/s; give the task more time (total_time) "
            "or raise safety={'max_speed': ...} if your device allows it"
        )


def check_in_workspace(task: AnyTask, r_min: float, r_max: float, samples: int = 2001) -> None:
    """Raise ``ValueError`` unless the whole path of ``task`` lies within ``r_min <= |x| <=
    r_max`` (m) of the shoulder (the origin), naming the first point outside, its time and the
    workspace. A :class:`SampledPath`'s own points are checked first, each named by its index;
    then the path is sampled at ``samples`` times over the task (a straight segment between
    two reachable points can pass close to the shoulder)."""
    workspace = (
        f"and the handle can follow paths {r_min:.3f}-{r_max:.3f} m from it (the reachable annulus "
        "less the workspace margin)"
    )
    if isinstance(task, SampledPath):
        i, radius = _first_outside(np.asarray(task.points), r_min, r_max)
        if i is not None:
            raise ValueError(
                f"the path leaves the arm's workspace: its point {i}, {list(task.points[i])} m, is "
                f"{radius:.4f} m from the shoulder, {workspace}; move the point inside"
            )
    times = np.linspace(0.0, task.total_time, samples)
    pos = task.evaluate(times)[0]
    i, radius = _first_outside(pos, r_min, r_max)
    if i is not None:
        raise ValueError(
            f"the task leaves the arm's workspace: at t = {times[i]:.2f} s its path is at "
            f"{np.round(pos[i], 4).tolist()} m, {radius:.4f} m from the shoulder, {workspace}; "
            "move the waypoints (the circle, the path's points) inside"
        )


def _first_outside(points: NDArray[Any], r_min: float, r_max: float) -> tuple[int | None, float]:
    """The index of the first of ``points`` (n, 2) (m) outside ``r_min <= |x| <= r_max`` and
    its distance from the origin (m); (None, nan) when every point is inside."""
    radius = np.hypot(points[:, 0], points[:, 1])
    outside = (radius < r_min) | (radius > r_max)
    if not np.any(outside):
        return None, math.nan
    i = int(np.argmax(outside))
    return i, float(radius[i])


# ---------------------------------------------------------------- tasks drawn per episode
#: The average speed (m/s) of the paper's A -> C reach, 0.3 m in 10 s (§3.3): a sampled reach
#: keeps it, so its peak speed is the paper's 1.875 x 0.03 = 0.056 m/s whatever its length.
REACH_SPEED = float(np.linalg.norm(TASKS["reach_ac"].end - TASKS["reach_ac"].start)) / sum(
    TASKS["reach_ac"].durations
)
#: The average tangential speed (m/s) of the circle preset, 2 pi x 0.08 m in 10 s: a sampled
#: circle keeps it, so its peak speed is the preset's 1.875 x 0.050 = 0.094 m/s.
CIRCLE_SPEED = 2.0 * math.pi * CIRCLE.radius / CIRCLE.duration
#: The kinds a :class:`TaskDistribution` draws from, in the order its draws use.
DISTRIBUTION_KINDS = ("reach", "centre_out", "circle", "reach_ac")
#: The peak speed (m/s) of each kind, closed form (1.875 x the average speed of a quintic).
_KIND_PEAK_SPEED = {
    "reach": 1.875 * REACH_SPEED,
    "circle": 1.875 * CIRCLE_SPEED,
    "centre_out": max(peak_speed(get_task(name))[0] for name in CENTRE_OUT),
    "reach_ac": peak_speed(TASKS["reach_ac"])[0],
}


def _default_weights() -> dict[str, float]:
    return {"reach": 0.4, "centre_out": 0.2, "circle": 0.2, "reach_ac": 0.2}


@dataclass(frozen=True)
class TaskDistribution:
    """Tasks to draw from at every episode (plain data): :meth:`sample` picks a kind by
    ``weights``, then draws its task from the given generator.

    Kinds (:data:`DISTRIBUTION_KINDS`):

    - ``"reach"``: one quintic from a point drawn uniformly (by area) in the workspace, in a
      direction drawn uniformly, over a length in ``reach_length``, the whole segment inside
      the workspace (redrawn, at most ``max_tries`` times, until it is). Its duration is a
      whole number of ``duration_step`` and its length :data:`REACH_SPEED` x duration: the
      paper's average speed, so its peak speed is the paper's (0.056 m/s).
    - ``"centre_out"``: one of the eight :data:`CENTRE_OUT` presets, uniformly.
    - ``"circle"``: one turn, clockwise or not (even odds) from a uniform start angle, of a
      radius in ``circle_radius`` about a centre drawn uniformly (by area) where the whole
      circle lies in the workspace; its duration a whole number of ``duration_step`` and its
      circumference :data:`CIRCLE_SPEED` x duration, the preset circle's speed (peak 0.094 m/s).
    - ``"reach_ac"``: the paper's A -> C reach.

    The workspace is the arm's reachable annulus |l1 - l2| <= |x| <= l1 + l2 less
    ``workspace_margin`` (what :class:`~rehab_env.env.RehabArmEnv` checks a task against), or
    ``radius_range`` inside it. Every task drawn passes the environment's checks,
    :func:`check_in_workspace` with that annulus and :func:`check_speed` with ``max_speed``.

    Attributes:
        weights: kind -> relative weight (>= 0, not all zero); kinds left out are not drawn.
        reach_length: (low, high) length (m) of a reach.
        circle_radius: (low, high) radius (m) of a circle.
        max_angle: every point drawn lies within this angle (deg, in (0, 90]) of +x about the
            shoulder: a frontal sector, in front of the person (None: all the way round).
        radius_range: (low, high) distance (m) from the shoulder of every point drawn; None:
            the reachable annulus less ``workspace_margin``.
        link_lengths: the arm's links l1, l2 (m); the defaults are the MJCF's.
        workspace_margin: the environment's margin inside the reachable annulus (m).
        max_speed: the safety monitor's speed limit (m/s) every task must stay below.
        duration_step: a drawn duration is a whole number of these (s): the default action
            period, so an episode ends with its task.
        max_tries: draws of a reach before giving up (a RuntimeError).
    """

    weights: dict[str, float] = field(default_factory=_default_weights)
    reach_length: tuple[float, float] = (0.1, 0.3)
    circle_radius: tuple[float, float] = (0.04, 0.12)
    radius_range: tuple[float, float] | None = None
    max_angle: float | None = None
    link_lengths: tuple[float, float] = (0.4, 0.4)
    workspace_margin: float = 0.02
    max_speed: float = SafetyLimits().max_speed
    duration_step: float = 0.1
    max_tries: int = 100

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", _check_weights(self.weights))
        put = object.__setattr__
        for name in ("reach_length", "circle_radius", "link_lengths"):
            put(self, name, _range(name, getattr(self, name), ordered=name != "link_lengths"))
        if self.radius_range is not None:
            put(self, "radius_range", _range("radius_range", self.radius_range, ordered=True))
        if self.max_angle is not None and not (_finite(self.max_angle) and 0.0 < self.max_angle <= 90.0):
            raise ValueError(
                f"task distribution max_angle must be an angle in (0, 90] deg or None, got {self.max_angle!r}"
            )
        for name in ("workspace_margin", "max_speed", "duration_step"):
            value = getattr(self, name)
            if not _finite(value) or value < 0 or (name != "workspace_margin" and value == 0):
                raise ValueError(f"task distribution {name} must be a finite number > 0, got {value!r}")
            put(self, name, float(value))
        if not (
            isinstance(self.max_tries, int) and not isinstance(self.max_tries, bool) and self.max_tries >= 1
        ):
            raise ValueError(f"task distribution max_tries must be an integer >= 1, got {self.max_tries!r}")
        self._check_feasible()

    @property
    def workspace(self) -> tuple[float, float]:
        """The radii (m) the environment lets a task reach: the annulus less the margin."""
        r_in, r_out = abs(self.link_lengths[0] - self.link_lengths[1]), sum(self.link_lengths)
        return r_in + self.workspace_margin, r_out - self.workspace_margin

    @property
    def region(self) -> tuple[float, float]:
        """The radii (m) every drawn point lies within: ``radius_range`` or :attr:`workspace`."""
        return self.radius_range or self.workspace

    def _steps(self, span: tuple[float, float], speed: float) -> tuple[int, int]:
        """The whole numbers of ``duration_step`` whose paths, at ``speed`` (m/s), are ``span`` (m) long."""
        per_step = speed * self.duration_step
        return math.ceil(span[0] / per_step - 1e-9), math.floor(span[1] / per_step + 1e-9)

    def _check_feasible(self) -> None:
        """Raise ``ValueError`` where a kind with weight could never be drawn inside the limits."""
        (lo, hi), (w_lo, w_hi) = self.region, self.workspace
        if lo < w_lo - 1e-12 or hi > w_hi + 1e-12 or lo >= hi:
            raise ValueError(
                f"task distribution radius_range {self.radius_range!r} must lie in the workspace "
                f"{w_lo:.3f}-{w_hi:.3f} m (the reachable annulus less workspace_margin), low below high"
            )
        for kind, weight in self.weights.items():
            if weight > 0 and _KIND_PEAK_SPEED[kind] > self.max_speed:
                raise ValueError(
                    f"task distribution kind {kind!r} peaks at {_KIND_PEAK_SPEED[kind]:.3f} m/s, above "
                    f"max_speed {self.max_speed:g} m/s; give it weight 0 or raise max_speed"
                )
        checks = (
            ("reach", "reach_length", REACH_SPEED, 1.0),
            ("circle", "circle_radius", CIRCLE_SPEED, 2 * math.pi),
        )
        for kind, name, speed, per_unit in checks:
            span = getattr(self, name)
            n_lo, n_hi = self._steps((span[0] * per_unit, span[1] * per_unit), speed)
            if self.weights.get(kind, 0.0) > 0 and n_lo > n_hi:
                raise ValueError(
                    f"task distribution {name} {span!r} m holds no duration of whole "
                    f"{self.duration_step:g} s steps at {speed:.4f} m/s; widen it"
                )
        longest_chord = 2.0 * math.sqrt(hi * hi - lo * lo)  # the chord tangent to the inner circle
        if self.weights.get("reach", 0.0) > 0 and self.reach_length[0] > longest_chord:
            raise ValueError(
                f"task distribution reach_length {self.reach_length!r} m: no segment that long fits in "
                f"radii {lo:.3f}-{hi:.3f} m (longest {longest_chord:.3f} m); shorten it or widen radius_range"
            )
        if self.weights.get("circle", 0.0) > 0 and 2.0 * self.circle_radius[1] > hi - lo:
            raise ValueError(
                f"task distribution circle_radius {self.circle_radius!r} m: a circle that wide does not "
                f"fit in radii {lo:.3f}-{hi:.3f} m; shrink it or widen radius_range"
            )

    def draw(self, rng: np.random.Generator) -> tuple[str, AnyTask]:
        """(the kind drawn, its task); all draws from ``rng``."""
        kinds = [k for k in DISTRIBUTION_KINDS if k in self.weights]
        w = np.array([self.weights[k] for k in kinds])
        kind = kinds[int(rng.choice(len(kinds), p=w / w.sum()))]
        if kind == "reach":
            return kind, self._reach(rng)
        if kind == "circle":
            return kind, self._circle(rng)
        if kind == "centre_out":
            return kind, get_task(CENTRE_OUT[int(rng.integers(len(CENTRE_OUT)))])
        return kind, TASKS["reach_ac"]

    def sample(self, rng: np.random.Generator) -> AnyTask:
        """One task (:meth:`draw` without its kind); all draws from ``rng``."""
        return self.draw(rng)[1]

    def _duration(self, rng: np.random.Generator, span: tuple[float, float], speed: float) -> float:
        """A duration (s), a whole number of ``duration_step``, for a path of ``span`` (m) at ``speed``."""
        n_lo, n_hi = self._steps(span, speed)
        return round(int(rng.integers(n_lo, n_hi + 1)) * self.duration_step, 9)

    def _in_sector(self, points: Array) -> bool:
        """Whether every point (M, 2) lies within :attr:`max_angle` of +x (True without one)."""
        if self.max_angle is None:
            return True
        angles = np.degrees(np.arctan2(points[:, 1], points[:, 0]))
        return bool(np.all(np.abs(angles) <= self.max_angle))

    def _reach(self, rng: np.random.Generator) -> Task:
        lo, hi = self.region
        for _ in range(self.max_tries):
            duration = self._duration(rng, self.reach_length, REACH_SPEED)
            start = _point_in_annulus(rng, lo, hi)
            heading = rng.uniform(0.0, 2.0 * math.pi)
            end = start + REACH_SPEED * duration * np.array([math.cos(heading), math.sin(heading)])
            task = Task(waypoints=(tuple(start), tuple(end)), durations=(duration,))
            # the sector is convex (max_angle <= 90 deg): a segment whose ends are in it is in it
            inside = _segment_within(start, end, lo, hi) and self._in_sector(np.array([start, end]))
            if inside and self._passes(task):
                return task
        raise RuntimeError(
            f"no reach of {self.reach_length} m inside radii {lo:.3f}-{hi:.3f} m in {self.max_tries} "
            "draws; widen radius_range, shorten reach_length or raise max_tries"
        )

    def _circle(self, rng: np.random.Generator) -> Circle:
        lo, hi = self.region
        span = (2.0 * math.pi * self.circle_radius[0], 2.0 * math.pi * self.circle_radius[1])
        duration = self._duration(rng, span, CIRCLE_SPEED)
        radius = CIRCLE_SPEED * duration / (2.0 * math.pi)
        ring = np.linspace(0.0, 2.0 * math.pi, 73)
        for _ in range(self.max_tries):
            centre = _point_in_annulus(rng, lo + radius, hi - radius)  # so |x| stays in [lo, hi]
            rim = centre + radius * np.stack([np.cos(ring), np.sin(ring)], axis=1)
            if self._in_sector(rim):
                break
        else:
            raise RuntimeError(
                f"no circle of radius {radius:.3f} m inside the {self.max_angle} deg sector in "
                f"{self.max_tries} draws; widen max_angle or shrink circle_radius"
            )
        circle = Circle(
            centre=(float(centre[0]), float(centre[1])),
            radius=radius,
            duration=duration,
            start_angle=float(rng.uniform(0.0, 360.0)),
            clockwise=bool(rng.random() < 0.5),
        )
        if not self._passes(circle):  # cannot happen by construction; a guard against a slip
            raise RuntimeError(f"a drawn circle fails the environment's checks: {circle.to_dict()}")
        return circle

    def _passes(self, task: AnyTask) -> bool:
        """Whether ``task`` passes the environment's checks (workspace and speed)."""
        try:
            check_in_workspace(task, *self.workspace)
            check_speed(task, self.max_speed)
        except ValueError:
            return False
        return True

    def to_dict(self) -> dict[str, Any]:
        """Plain data (:meth:`get` reads it back)."""
        return {**asdict(self), "weights": dict(self.weights)}

    @classmethod
    def get(cls, spec: str | dict[str, Any] | TaskDistribution | TaskList) -> TaskDistribution | TaskList:
        """A preset name of :data:`TASK_DISTRIBUTIONS`, a dict of fields (unknown keys raise
        ``ValueError`` naming them), ``{"tasks": [task, ...]}`` (:class:`TaskList`: tasks of
        your own) or a distribution."""
        if isinstance(spec, TaskDistribution | TaskList):
            return spec
        if isinstance(spec, dict) and "tasks" in spec:
            return TaskList.get(spec)
        if isinstance(spec, dict):
            reject_unknown_keys(cls, spec, "task distribution")
            kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()}
            return cls(**kwargs)
        if spec not in TASK_DISTRIBUTIONS:
            raise ValueError(f"unknown task distribution {spec!r}; presets are {sorted(TASK_DISTRIBUTIONS)}")
        return TASK_DISTRIBUTIONS[spec]


@dataclass(frozen=True)
class TaskList:
    """Training tasks of your own: each episode draws one of ``tasks`` (preset names or task
    dicts, :func:`get_task`, each validated when the list is built) uniformly with the env's
    generator. ``RehabArmEnv(task_distribution={"tasks": [...]})`` (the env checks every task
    against the arm's workspace and the safety monitor's speed when it is built);
    ``rehab train --tasks FILE.json`` reads a JSON list of them."""

    tasks: tuple[str | dict[str, Any], ...]

    def __post_init__(self) -> None:
        if not self.tasks:
            raise ValueError("a task list needs at least one task (a preset name or a task dict)")
        for i, t in enumerate(self.tasks):
            try:
                get_task(t)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"task list entry {i}: {exc}") from None

    def all(self) -> list[AnyTask]:
        """Every task of the list, resolved."""
        return [get_task(t) for t in self.tasks]

    def sample(self, rng: np.random.Generator) -> AnyTask:
        """One of the tasks, uniformly; one draw from ``rng``."""
        return get_task(self.tasks[int(rng.integers(len(self.tasks)))])

    @classmethod
    def get(cls, spec: dict[str, Any]) -> TaskList:
        """From ``{"tasks": [task, ...]}`` (other keys raise, named)."""
        reject_unknown_keys(cls, spec, "task list")
        tasks = spec["tasks"]
        if not isinstance(tasks, list | tuple):
            got = type(tasks).__name__
            raise ValueError(f"a task list's 'tasks' is a list of presets or task dicts, got {got}")
        return cls(tuple(t if isinstance(t, str) else dict(t) for t in tasks))


def _check_weights(weights: Any) -> dict[str, float]:
    """``weights`` as a dict of kind -> float, or a ``ValueError`` naming the bad kind or value."""
    if not isinstance(weights, dict) or not weights:
        raise ValueError(
            f"task distribution weights must be a dict of kind -> weight, got {weights!r}; "
            f"e.g. {_default_weights()}"
        )
    for kind, weight in weights.items():
        if kind not in DISTRIBUTION_KINDS:
            raise ValueError(f"unknown task distribution kind {kind!r}; kinds are {list(DISTRIBUTION_KINDS)}")
        if not _finite(weight) or weight < 0:
            raise ValueError(
                f"task distribution weight of {kind!r} must be a finite number >= 0, got {weight!r}"
            )
    if sum(weights.values()) <= 0:
        raise ValueError(f"task distribution weights must not all be zero, got {weights!r}")
    return {kind: float(w) for kind, w in weights.items()}


def _range(name: str, value: Any, ordered: bool) -> tuple[float, float]:
    """A pair of positive finite numbers (m) (low <= high with ``ordered``), or a ValueError."""
    ok = isinstance(value, tuple | list) and len(value) == 2 and all(_finite(v) and v > 0 for v in value)
    if not ok or (ordered and value[0] > value[1]):
        order = " (low, high), low <= high" if ordered else ""
        raise ValueError(f"task distribution {name} must be two positive lengths in m{order}, got {value!r}")
    return float(value[0]), float(value[1])


def _point_in_annulus(rng: np.random.Generator, r_min: float, r_max: float) -> Array:
    """A point (m) uniform by area in ``r_min <= |x| <= r_max``: r = sqrt(U(r_min^2, r_max^2))."""
    radius = math.sqrt(rng.uniform(r_min * r_min, r_max * r_max))
    angle = rng.uniform(-math.pi, math.pi)
    return np.array([radius * math.cos(angle), radius * math.sin(angle)])


def _segment_within(a: Array, b: Array, r_min: float, r_max: float) -> bool:
    """Whether the whole segment a-b (m) lies in ``r_min <= |x| <= r_max`` (closed form: the
    farthest point is an end, the nearest the foot of the perpendicular from the origin, clipped)."""
    h = b - a
    u = min(max(-float(a @ h) / max(float(h @ h), 1e-300), 0.0), 1.0)
    nearest = float(np.hypot(*(a + u * h)))
    return nearest >= r_min and max(float(np.hypot(*a)), float(np.hypot(*b))) <= r_max


#: Presets. ``workspace``: what RehabArm-v1 trains on. Weights: the random reaches, the
#: broadest family (any place, direction and length in the annulus), get 0.4 so that most
#: of the experience is of tasks never seen twice; the paper's A -> C reach (the task the
#: paper's results are on), the eight centre-out reaches and circles (the benchmark's two
#: other families) each 0.2, so that every evaluated task is met in training about once in
#: five episodes. Speeds are the paper's (see :data:`REACH_SPEED`, :data:`CIRCLE_SPEED`).
#: The region is a frontal sector, within 60 deg of +x and 0.15-0.75 m from the shoulder:
#: in front of the person, where every task of the paper and of the planar rehabilitation
#: robots' protocols lies (the MIT-Manus workspace is a horizontal plane before the seated
#: patient; DESIGN.md), not behind the shoulder or at the arm's singular reach; an assumption
#: of this project, not a cited bound.
TASK_DISTRIBUTIONS: dict[str, TaskDistribution] = {
    "workspace": TaskDistribution(radius_range=(0.15, 0.75), max_angle=60.0),
}
