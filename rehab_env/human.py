"""The simulated person: end-point impedance, intended motion, effort, and how they react.

The hand is a Cartesian mass-spring-damper (paper eq. 5) attached to the handle::

    M_h x'' = K_h (x_h(t) - x) - (B_h + b_s(t) I) x' + f_tremor(t) + f_vol(t) + F_robot

with a symmetric positive-definite 2x2 stiffness K_h (N/m) and damping B_h (N s/m)
(a diagonal pair per axis, or a full matrix, or an ellipse: :class:`ImpedanceEllipse`),
hand mass M_h (kg), the person's intended hand position x_h(t) (m), an involuntary tremor
force f_tremor (N), the voluntary force f_vol (N) and a spastic extra damping b_s (N s/m).
The damper acts on the absolute hand velocity, the form of the paper's eq. (9).

Intended motion. ``x_h(t) = start + intent_gain * (x_d(t + intent_lead) - start) +
intent_offset * g(t)`` where x_d is the robot's plan and g(t) the per-axis
``intent_offset_schedule``: ``intent_gain = 1`` follows the plan, ``0`` holds the start
posture (a passive limb that resists being moved), ``intent_lead > 0`` runs ahead of the
plan, ``< 0`` lags it; ``intent_offset`` deviates from it (a ``window`` schedule makes a
deviation between two times).

Schedules (time, precomputed per episode). Stiffness, damping, effort, the effort vector
and the tremor are a base value times a :class:`Schedule` factor: constant, step, ramp
(fatigue), sinusoid (the form of the paper's eq. 17), window or seeded random piecewise.
A factor on a magnitude must stay >= 0 (checked when the profile is built); an offset
schedule may be signed. On a matrix, per-axis factors f_x, f_y act by congruence,
``K(t) = S K S`` with ``S = diag(sqrt f_x, sqrt f_y)``: the diagonal entries are scaled by
f_x and f_y (exactly the per-axis product of a diagonal person), the off-diagonal by
sqrt(f_x f_y), so K(t) stays symmetric positive (semi-)definite; one schedule for both
axes scales the whole matrix.

The voluntary force. ``f_des(t) = effort * g_e(t) * d(t) + effort_vector * g_v(t)`` (d(t)
the task's unit direction of motion at t, :meth:`controllers.trajectory.Task.direction`:
the active segment's start -> end for waypoints, constant for the paper's one-segment
tasks, the path's tangent for a :class:`~controllers.trajectory.Circle`; ``effort_vector``
in the world frame), plus the carried ``learned_command`` u along d(t); the person applies
``f_vol = (1 - phi) s (f_des + u d)`` with the slack factor s and the fatigued fraction
phi below. The intent spring and the tremor are not voluntary: slack and fatigue leave
them alone. Everything "along the task" below (the assistance of slacking, the error of
learning and of the participation integral) is along the same d(t) at the sample's time.

Reactive behaviour (a per-arm state updated every control step, :class:`PersonDynamics`;
the compiled twins are ``rehab_env.hotpath.person_command`` / ``person_observe``):

* Spasticity (Lance 1980: a velocity-dependent increase of the tonic stretch reflex):
  extra isotropic damping ``b_s = B_s max(0, 1 - v_th / |v|)`` from the hand speed |v| at
  the start of each control period, so the reflex force is ``-B_s (|v| - v_th) v / |v|``
  above the threshold and zero below; MuJoCo integrates it as a damper within the period.
* Slacking: ``tau ds/dt = s*(a) - s``, ``s* = clip(1 - gain a, 0, 1)``, with
  a = max(0, -F_h . d) the robot's assistive force on the hand along the task direction
  (F_h the person's force on the handle, the env's ``interaction_force``). This equation is
  **the project's own model**, not a published one: it takes the slacking hypothesis of
  Emken, Benitez & Reinkensmeyer (JNER 4:8, 2007: the motor system trades error against
  effort, so it lets a helping robot do the work; their model is the trial-to-trial
  ``u' = f u + g e`` of :class:`Learning`) and the first-order decay of the robot's force
  in Wolbrecht et al.'s assist-as-needed controller (IEEE TNSRE 16(3):286, 2008, a robot
  law, here turned round onto the person's effort). Its gain and time constant are
  assumptions, not fitted values.
* Fatigue (Liu, Brown & Yue, Biophys. J. 82:2344, 2002, two-parameter fatigue/recovery of
  the motor-unit pool; Xia & Frey Law 2008 extend it to three compartments, not done
  here): ``dphi/dt = F u - R phi``, ``u = |f_vol| / mvc``, capacity ``1 - phi`` on the
  voluntary force (so u <= 1 - phi while the demand stays below mvc). It is driven by the
  person's own voluntary force alone, so **it does not depend on the robot**: under every
  stiffness policy the same person fatigues the same, unless slacking is on too (then the
  robot's assistance lowers f_vol, and fatigue with it). Assist-as-needed's premise, that
  assistance spares the person's effort, is therefore not in this model.

Discretisation (control period dt, inputs held over the period, so both updates are the
exact solution of their linear ODE for the held input: no step-size condition on tau, R):
``s <- s* + (s - s*) exp(-dt / tau)`` with a sampled at the end of the period (the latest
force reading), ``phi <- phi exp(-R dt) + F u (1 - exp(-R dt)) / R`` (``F u dt`` for R = 0)
with u of the force applied during the period, phi clipped to [0, 1].

Participation outcome (accumulated per control period, right-end rectangle rule on the
sensor samples the reward uses): the person's active work ``W_a = int f_active . v dt``
with ``f_active = f_vol + K (x_h(t) - x_h(0))``: the voluntary force plus the
equilibrium-point shift (Feldman's lambda model, Bizzi's equilibrium-point hypothesis: the
person moves the limb by moving the spring's rest point; ``K (x_h(0) - x)`` is what a
passive limb held at its start posture would exert and does no active work), the robot's
work on the hand ``W_r = int (-F_h) . v dt`` (minus the reward's power signal, without
a1), their positive parts, the person's share ``W_a+ / (W_a+ + W_r+)`` (0 when both are
0), the mean |f_vol| (N) and the integral of the tracking error along d (m s).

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

import json
import math
import numbers
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from importlib import resources
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.config import FromDict, as_dict, reject_unknown_keys
from controllers.trajectory import AnyTask

Array = NDArray[np.float64]
Pair = tuple[float, float]
Matrix = tuple[tuple[float, float], tuple[float, float]]

SCHEDULE_KINDS = ("constant", "step", "ramp", "sinusoid", "random", "window")
#: Relative asymmetry |b - c| / max|entry| up to which a 2x2 matrix counts as symmetric.
SYMMETRY_TOLERANCE = 1e-9


# ---------------------------------------------------------------- checks
def _is_number(value: Any) -> bool:
    """A real number that is not a bool (nor a string, None, a list ...)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _number(
    name: str, value: Any, low: float | None = None, high: float | None = None, *, open_low: bool = False
) -> float:
    """``value`` (a Python int or float as given, another real number as a float), or a
    ``ValueError`` naming ``name``, the value and the allowed range [low, high] (``(low,
    high]`` with ``open_low``)."""
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    allowed = f"{'(' if open_low or low is None else '['}{lo}, {hi}{']' if high is not None else ')'}"
    if not _is_number(value):
        raise ValueError(
            f"{name} must be a finite number in {allowed}, got {value!r} ({type(value).__name__})"
        )
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number in {allowed}, got {value!r}")
    below = low is not None and (v < low or (open_low and v == low))
    if below or (high is not None and v > high):
        bound = f"{'>' if open_low else '>='} {lo}" if below else f"<= {hi}"
        raise ValueError(f"{name} must be {bound} (allowed: {allowed}), got {value!r}")
    return value if isinstance(value, int | float) else v  # as given (to_dict writes it back), or a float


def _numeric_array(value: Any, name: str) -> Array:
    """``value`` (a number, a nested list / tuple of numbers or a numeric array) as floats;
    strings, bools, None and other objects raise ``ValueError`` naming ``name``."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ValueError(f"{name} must hold numbers, got {value!r} (dtype {value.dtype})")
        return value.astype(float)
    if isinstance(value, list | tuple):
        return np.array([_numeric_array(v, name) for v in value], dtype=float) if value else np.zeros(0)
    if not _is_number(value):
        raise ValueError(
            f"{name} must be a number or a list of numbers, got {value!r} ({type(value).__name__})"
        )
    return np.asarray(float(value))


# ---------------------------------------------------------------- schedules
@dataclass(frozen=True)
class Schedule(FromDict):
    """A dimensionless factor f(t) that multiplies a base value.

    Attributes:
        kind: ``constant`` (f = value), ``step`` (value, then end_value from t_start),
            ``ramp`` (value until t_start, linear to end_value at t_end: fatigue),
            ``sinusoid`` (value + amplitude sin(omega t + phase), eq. 17's form),
            ``window`` (end_value for t in [t_start, t_end), value outside),
            ``random`` (uniform in [low, high], redrawn every ``period`` s from the
            episode's seeded generator).
        value: constant value, value before the change (outside the window), or sinusoid offset.
        end_value: value after a step, at the end of a ramp, or inside the window.
        t_start, t_end: change times (s).
        amplitude: sinusoid amplitude. frequency: rad/s. phase: rad.
        frequency_hz: the sinusoid's frequency in Hz instead (omega = 2 pi frequency_hz);
            give one of ``frequency`` and ``frequency_hz``.
        low, high: range of the random piecewise factor. period: its hold time (s).
    """

    what: ClassVar[str] = "schedule"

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
    frequency_hz: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in SCHEDULE_KINDS:
            raise ValueError(f"schedule kind {self.kind!r} is unknown; use one of {SCHEDULE_KINDS}")
        for f in fields(self):
            if f.name not in ("kind", "frequency_hz"):
                object.__setattr__(self, f.name, _number(f"schedule {f.name}", getattr(self, f.name)))
        if self.frequency_hz is not None:
            object.__setattr__(self, "frequency_hz", _number("schedule frequency_hz (Hz)", self.frequency_hz))
            if self.frequency != 0.0:
                raise ValueError(
                    f"give the schedule's frequency in rad/s (frequency={self.frequency!r}) or in Hz "
                    f"(frequency_hz={self.frequency_hz!r}), not both"
                )
        if self.kind in ("ramp", "window") and self.t_end <= self.t_start:
            raise ValueError(
                f"{self.kind} needs t_end > t_start, got t_start={self.t_start}, t_end={self.t_end}"
            )
        if self.kind == "random" and (self.period <= 0 or self.high < self.low):
            raise ValueError(f"random schedule needs period > 0 and high >= low, got {self}")

    @property
    def angular_frequency(self) -> float:
        """The sinusoid's omega (rad/s), from ``frequency`` or ``frequency_hz``."""
        return self.frequency if self.frequency_hz is None else 2.0 * math.pi * self.frequency_hz

    def bounds(self) -> tuple[float, float, str]:
        """(lowest, highest) factor over all times, and which parameters give the lowest."""
        if self.kind == "constant":
            return self.value, self.value, "value"
        if self.kind == "sinusoid":
            a = abs(self.amplitude)
            return self.value - a, self.value + a, "value - |amplitude|"
        if self.kind == "random":
            return self.low, self.high, "low"
        lo, hi = sorted((self.value, self.end_value))
        return lo, hi, "min(value, end_value)"

    def check_factor(self, name: str) -> None:
        """Raise unless the factor stays >= 0 at all times (a factor on a magnitude)."""
        lo, _, which = self.bounds()
        if lo < 0:
            raise ValueError(
                f"{name} multiplies a magnitude and must stay in [0, inf) at all times, but its "
                f"{which} is {lo!r}; change the schedule so that it never goes below 0"
            )

    def realize(self, rng: np.random.Generator, horizon: float) -> RealizedSchedule:
        """Fix the schedule's random draws for one episode of ``horizon`` s."""
        draws = np.empty(0)
        if self.kind == "random":
            draws = rng.uniform(self.low, self.high, size=int(math.ceil(horizon / self.period)) + 1)
        return RealizedSchedule(self, draws)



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
        if s.kind == "window":
            return s.end_value if s.t_start <= t < s.t_end else s.value
        if s.kind == "ramp":
            w = min(max((t - s.t_start) / (s.t_end - s.t_start), 0.0), 1.0)
            return s.value + w * (s.end_value - s.value)
        if s.kind == "sinusoid":
            return s.value + s.amplitude * math.sin(s.angular_frequency * t + s.phase)
        idx = min(max(int(t // s.period), 0), len(self.draws) - 1)
        return float(self.draws[idx])

    def values(self, t: ArrayLike) -> Array:
        """The factor at every time of ``t`` (s) at once, same shape as ``t``."""
        s, t = self.schedule, np.asarray(t, dtype=float)
        if s.kind == "constant":
            return np.full(t.shape, s.value)
        if s.kind == "step":
            return np.where(t >= s.t_start, s.end_value, s.value)
        if s.kind == "window":
            return np.where((t >= s.t_start) & (t < s.t_end), s.end_value, s.value)
        if s.kind == "ramp":
            w = np.clip((t - s.t_start) / (s.t_end - s.t_start), 0.0, 1.0)
            return s.value + w * (s.end_value - s.value)
        if s.kind == "sinusoid":
            return s.value + s.amplitude * np.sin(s.angular_frequency * t + s.phase)
        idx = np.clip(np.floor_divide(t, s.period), 0, len(self.draws) - 1).astype(int)
        return self.draws[idx]


def _schedule(value: Any, name: str) -> Schedule:
    if isinstance(value, Schedule):
        return value
    return Schedule.from_dict(as_dict(value, f"{name} (a Schedule or its dict)"))


def _schedules(value: Any, name: str = "schedule") -> tuple[Schedule, Schedule]:
    """One schedule for both axes, or one per axis (dicts accepted)."""
    items = value if isinstance(value, list | tuple) else (value, value)
    if len(items) != 2:
        raise ValueError(f"{name}: give one schedule or an (x, y) pair of schedules, got {len(items)}")
    return _schedule(items[0], f"{name}[x]"), _schedule(items[1], f"{name}[y]")


# ---------------------------------------------------------------- impedance forms
def _pair(value: Any, name: str) -> Pair:
    """Accept a scalar (isotropic) or an (x, y) pair of numbers."""
    arr = _numeric_array(value, name)
    if arr.ndim == 0:
        arr = np.broadcast_to(arr, (2,))
    if arr.shape != (2,):
        raise ValueError(f"{name} must be a number or an (x, y) pair, got {value!r} (shape {arr.shape})")
    return float(arr[0]), float(arr[1])


@dataclass(frozen=True)
class ImpedanceEllipse:
    """A stiffness (or damping) ellipse (Mussa-Ivaldi, Hogan & Bizzi 1985).

    Attributes:
        magnitude: geometric mean of the two eigenvalues, sqrt(det K) (N/m; N s/m for damping).
        anisotropy: ratio of the major to the minor eigenvalue, >= 1 (typically 2-4).
        orientation: angle of the major axis from +x (deg).
    """

    magnitude: float
    anisotropy: float = 1.0
    orientation: float = 0.0

    def __post_init__(self) -> None:  # the checks of from_dict, also for direct construction
        put = object.__setattr__
        put(self, "magnitude", _number("ellipse magnitude", self.magnitude, 0.0))
        put(self, "anisotropy", _number("ellipse anisotropy (major / minor)", self.anisotropy, 1.0))
        put(self, "orientation", _number("ellipse orientation (deg)", self.orientation))

    def matrix(self) -> Array:
        """K = R diag(major, minor) R^T, major = m sqrt(r), minor = m / sqrt(r)."""
        root = math.sqrt(self.anisotropy)
        major, minor = self.magnitude * root, self.magnitude / root
        c, s = math.cos(math.radians(self.orientation)), math.sin(math.radians(self.orientation))
        a, d, b = minor + (major - minor) * c * c, minor + (major - minor) * s * s, (major - minor) * c * s
        return np.array([[a, b], [b, d]])

    @classmethod
    def from_dict(cls, data: dict[str, Any], name: str, definite: bool) -> ImpedanceEllipse:
        reject_unknown_keys(cls, data, f"{name} ellipse")
        if "magnitude" not in data:
            raise ValueError(f"{name} ellipse needs a magnitude (the geometric mean of its eigenvalues)")
        unit = "N/m" if name == "stiffness" else "N s/m"
        return cls(
            _number(f"{name} ellipse magnitude ({unit})", data["magnitude"], 0.0, open_low=definite),
            _number(f"{name} ellipse anisotropy (major / minor)", data.get("anisotropy", 1.0), 1.0),
            _number(f"{name} ellipse orientation (deg)", data.get("orientation", 0.0)),
        )


def check_impedance_matrix(k: Array, name: str, definite: bool) -> Matrix:
    """A symmetric (within :data:`SYMMETRY_TOLERANCE`), positive definite (``definite``) or
    semi-definite, finite 2x2 matrix as a nested tuple (the mean of the off-diagonals)."""
    unit = "N/m" if name == "stiffness" else "N s/m"
    if k.shape != (2, 2):
        raise ValueError(f"{name} matrix must be 2x2, got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ValueError(f"{name} matrix must be finite, got {k.tolist()}")
    scale = float(np.abs(k).max())
    if abs(k[0, 1] - k[1, 0]) > SYMMETRY_TOLERANCE * scale:
        raise ValueError(
            f"{name} matrix must be symmetric (|K_xy - K_yx| <= {SYMMETRY_TOLERANCE:g} max|K|), "
            f"got {k.tolist()}"
        )
    a, b, d = float(k[0, 0]), 0.5 * float(k[0, 1] + k[1, 0]), float(k[1, 1])
    half, mean = 0.5 * (a - d), 0.5 * (a + d)
    low = mean - math.hypot(half, b)
    if (low <= 0.0) if definite else (low < -SYMMETRY_TOLERANCE * scale):
        kind = (
            "positive definite (both eigenvalues > 0)"
            if definite
            else "positive semi-definite (eigenvalues >= 0)"
        )
        raise ValueError(
            f"{name} matrix must be {kind}, got {k.tolist()} with eigenvalues "
            f"{low:.6g} and {mean + math.hypot(half, b):.6g} {unit}"
        )
    return (a, b), (b, d)


def _impedance(value: Any, name: str, definite: bool) -> Pair | Matrix:
    """A per-axis pair (a number for both), a 2x2 matrix or an ellipse dict."""
    if isinstance(value, ImpedanceEllipse):
        return check_impedance_matrix(value.matrix(), name, definite)
    if isinstance(value, dict):
        return check_impedance_matrix(
            ImpedanceEllipse.from_dict(value, name, definite).matrix(), name, definite
        )
    arr = _numeric_array(value, name)
    if arr.ndim == 2:
        return check_impedance_matrix(arr, name, definite)
    pair = _pair(value, name)
    unit = "N/m" if name == "stiffness" else "N s/m"
    for axis, v in zip("xy", pair, strict=True):
        _number(f"{name}[{axis}] ({unit})", v, 0.0)
    return pair


def impedance_matrix(value: Pair | Matrix) -> Array:
    """The 2x2 matrix of a stored stiffness or damping (a pair is its diagonal)."""
    arr = np.asarray(value, dtype=float)
    return np.diag(arr) if arr.ndim == 1 else arr


# ---------------------------------------------------------------- the person's extras
@dataclass(frozen=True)
class Tremor(FromDict):
    """An involuntary sinusoidal force (essential tremor 4-12 Hz, parkinsonian 4-6 Hz).

    ``f(t) = amplitude * g(t) * sin(2 pi frequency_hz t + phase)`` (N, world frame), g the
    ``schedule`` factor (>= 0). Not voluntary: slacking and fatigue leave it alone.
    """

    what: ClassVar[str] = "tremor"

    amplitude: Pair = (0.0, 0.0)
    frequency_hz: float = 0.0
    phase: float = 0.0
    schedule: Schedule = Schedule()

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _pair(self.amplitude, "tremor amplitude (N)"))
        for axis, v in zip("xy", self.amplitude, strict=True):
            _number(f"tremor amplitude[{axis}] (N)", v)
        object.__setattr__(self, "frequency_hz", _number("tremor frequency_hz (Hz)", self.frequency_hz, 0.0))
        object.__setattr__(self, "phase", _number("tremor phase (rad)", self.phase))
        object.__setattr__(self, "schedule", _schedule(self.schedule, "tremor schedule"))
        self.schedule.check_factor("tremor schedule")



#: The default hand-speed threshold of the stretch reflex (m/s), the one value of the code,
#: the gallery's spastic person and the docs. The project's assumption: the paper's A -> C
#: reach peaks at 0.056 m/s (1.875 x 0.3 m / 10 s) and the centre-out reaches at the same,
#: so a reflex from 0.01 m/s acts through most of the movement; a threshold of ~0.1 m/s, the
#: order quoted for fast passive stretches, would never fire on the paper's slow tasks.
SPASTIC_THRESHOLD = 0.01


@dataclass(frozen=True)
class Spasticity(FromDict):
    """Velocity-dependent reflex damping (Lance 1980): ``damping`` (N s/m) times
    ``max(0, 1 - threshold / |v|)`` on top of B_h; ``threshold`` (m/s) the hand speed above
    which the reflex acts, :data:`SPASTIC_THRESHOLD` by default."""

    what: ClassVar[str] = "spasticity"

    damping: float = 0.0
    threshold: float = SPASTIC_THRESHOLD

    def __post_init__(self) -> None:
        object.__setattr__(self, "damping", _number("spasticity damping (N s/m)", self.damping, 0.0))
        object.__setattr__(self, "threshold", _number("spasticity threshold (m/s)", self.threshold, 0.0))



@dataclass(frozen=True)
class Slacking(FromDict):
    """Effort that relaxes when the robot assists (the project's own model, after the slacking
    hypothesis of Emken et al. 2007 and Wolbrecht et al. 2008's force decay; module docstring):
    ``tau ds/dt = clip(1 - gain a, 0, 1) - s``; ``gain`` (1/N, 0 = off), ``time_constant`` tau (s)."""

    what: ClassVar[str] = "slacking"

    gain: float = 0.0
    time_constant: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _number("slacking gain (1/N)", self.gain, 0.0))
        object.__setattr__(
            self,
            "time_constant",
            _number("slacking time_constant (s)", self.time_constant, 0.0, open_low=True),
        )



@dataclass(frozen=True)
class Fatigue(FromDict):
    """Fatigue from effort (Liu, Brown & Yue 2002): ``dphi/dt = rate u - recovery phi``,
    u = |f_vol| / mvc; ``rate`` F and ``recovery`` R (1/s, 0 = off), ``mvc`` the maximum
    voluntary force (N; healthy planar arm forces are tens of N, lower after stroke)."""

    what: ClassVar[str] = "fatigue"

    rate: float = 0.0
    recovery: float = 0.0
    mvc: float = 100.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", _number("fatigue rate (1/s)", self.rate, 0.0))
        object.__setattr__(self, "recovery", _number("fatigue recovery (1/s)", self.recovery, 0.0))
        object.__setattr__(self, "mvc", _number("fatigue mvc (N)", self.mvc, 0.0, open_low=True))



@dataclass(frozen=True)
class Learning(FromDict):
    """Trial-to-trial learning of the voluntary command with forgetting (Emken, Benitez,
    Sideris, Bobrow & Reinkensmeyer 2007, J. Neurophysiol. 97:3997): between the trials of a
    session, ``u_{i+1} = retention u_i + gain e_i`` with u the learned command (N, along the
    task direction) and e_i trial i's mean tracking error along the task (m; > 0 when the hand
    lags the plan). ``retention`` f in [0, 1] (< 1 forgets: the slacking of a person whose
    errors the robot removes), ``gain`` g (N/m, >= 0), ``initial`` u_0 (N, the command a
    session starts from); the default (1, 0, 0) keeps u = 0."""

    what: ClassVar[str] = "learning"

    retention: float = 1.0
    gain: float = 0.0
    initial: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "retention", _number("learning retention", self.retention, 0.0, 1.0))
        object.__setattr__(self, "gain", _number("learning gain (N/m)", self.gain, 0.0))
        object.__setattr__(self, "initial", _number("learning initial (N)", self.initial))

    def next_command(self, command: float, mean_error: float, limit: float) -> float:
        """u of the next trial (N), kept within +-``limit`` (the maximum voluntary force)."""
        return min(max(self.retention * command + self.gain * mean_error, -limit), limit)



def _part(value: Any, cls: Any) -> Any:
    return value if isinstance(value, cls) else cls.from_dict(value)


# ---------------------------------------------------------------- the profile
@dataclass(frozen=True)
class HumanProfile:
    """A simulated person as plain data (SI units, times in s).

    Attributes:
        stiffness: end-point stiffness K_h (N/m): a number, an (x, y) pair (the diagonal,
            each >= 0), a symmetric positive-definite 2x2 matrix ``[[a, b], [b, d]]`` or an
            ellipse dict ``{"magnitude", "anisotropy", "orientation"}`` (:class:`ImpedanceEllipse`).
        damping: end-point damping B_h (N s/m), the same forms (a matrix may be semi-definite).
        mass: hand-plus-forearm mass M_h (kg) coupled at the handle, scalar or (x, y).
        intent_gain: fraction of the planned displacement the person intends (1 follows
            the plan, 0 holds the start posture).
        intent_lead: time (s) by which the intent runs ahead of the plan (< 0 lags).
        intent_offset: deviation (m) of the intent from the plan, (x, y), times
            ``intent_offset_schedule`` (one or per axis; may be signed).
        effort: active force (N) along the task's direction of motion d(t) (start -> end
            of a one-segment task).
        effort_vector: active force (N) in the world frame, (x, y), times ``effort_vector_schedule``.
        tremor: involuntary sinusoidal force (:class:`Tremor`).
        spasticity, slacking, fatigue: the reactive behaviours (:class:`Spasticity`,
            :class:`Slacking`, :class:`Fatigue`); all off by default.
        learning: trial-to-trial learning of the command across a session's trials
            (:class:`Learning`; off by default).
        stiffness_schedule, damping_schedule: factor on K_h / B_h, one or per axis (>= 0).
        effort_schedule: factor on the effort (>= 0).

    A partial profile (``HumanProfile(stiffness=...)``, or a dict with some of the fields)
    takes the defaults below for the rest: the p = 1 row of the participation table (K_h
    300 N/m, B_h 15 N s/m, 1.5 kg, intent gain 1) but with **no effort (0 N)**, where the
    environment's default person (``human=None``: participation 1) pushes with 2 N along
    the task. To fill the missing fields from the participation table instead, give the
    level: ``{"participation": 1.0, "stiffness": 200.0}`` is the p = 1 person with K_h
    200 N/m and 2 N of effort (:meth:`from_dict`).
    """

    stiffness: Pair | Matrix = (300.0, 300.0)
    damping: Pair | Matrix = (15.0, 15.0)
    mass: float | Pair = 1.5
    intent_gain: float = 1.0
    intent_lead: float = 0.0
    intent_offset: Pair = (0.0, 0.0)
    effort: float = 0.0
    stiffness_schedule: tuple[Schedule, Schedule] = field(default=(Schedule(), Schedule()))
    damping_schedule: tuple[Schedule, Schedule] = field(default=(Schedule(), Schedule()))
    effort_schedule: Schedule = Schedule()
    intent_offset_schedule: tuple[Schedule, Schedule] = field(default=(Schedule(), Schedule()))
    effort_vector: Pair = (0.0, 0.0)
    effort_vector_schedule: tuple[Schedule, Schedule] = field(default=(Schedule(), Schedule()))
    tremor: Tremor = Tremor()
    spasticity: Spasticity = Spasticity()
    slacking: Slacking = Slacking()
    fatigue: Fatigue = Fatigue()
    learning: Learning = Learning()

    if TYPE_CHECKING:
        # What the generated __init__ accepts: __post_init__ normalises scalars to (x, y) pairs,
        # matrices and ellipses to nested tuples, one schedule to a pair and dicts to their
        # dataclasses; the fields above are the stored types.
        def __init__(
            self,
            stiffness: float | Sequence[float] | Sequence[Sequence[float]] | dict[str, float] = ...,
            damping: float | Sequence[float] | Sequence[Sequence[float]] | dict[str, float] = ...,
            mass: float | Sequence[float] = ...,
            intent_gain: float = ...,
            intent_lead: float = ...,
            intent_offset: float | Sequence[float] = ...,
            effort: float = ...,
            stiffness_schedule: Schedule | dict[str, Any] | Sequence[Schedule | dict[str, Any]] = ...,
            damping_schedule: Schedule | dict[str, Any] | Sequence[Schedule | dict[str, Any]] = ...,
            effort_schedule: Schedule | dict[str, Any] = ...,
            intent_offset_schedule: Schedule | dict[str, Any] | Sequence[Schedule | dict[str, Any]] = ...,
            effort_vector: float | Sequence[float] = ...,
            effort_vector_schedule: Schedule | dict[str, Any] | Sequence[Schedule | dict[str, Any]] = ...,
            tremor: Tremor | dict[str, Any] = ...,
            spasticity: Spasticity | dict[str, Any] = ...,
            slacking: Slacking | dict[str, Any] = ...,
            fatigue: Fatigue | dict[str, Any] = ...,
            learning: Learning | dict[str, Any] = ...,
        ) -> None: ...

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "stiffness", _impedance(self.stiffness, "stiffness", definite=True))
        put(self, "damping", _impedance(self.damping, "damping", definite=False))
        for name in ("intent_offset", "effort_vector"):
            put(self, name, _pair(getattr(self, name), name))
        for name in (
            "stiffness_schedule",
            "damping_schedule",
            "intent_offset_schedule",
            "effort_vector_schedule",
        ):
            put(self, name, _schedules(getattr(self, name), name))
        put(self, "effort_schedule", _schedule(self.effort_schedule, "effort_schedule"))
        for name, cls in (("tremor", Tremor), ("spasticity", Spasticity), ("slacking", Slacking),
                          ("fatigue", Fatigue), ("learning", Learning)):  # fmt: skip
            put(self, name, _part(getattr(self, name), cls))
        for axis, o in zip("xy", self.intent_offset, strict=True):
            _number(f"intent_offset[{axis}] (m)", o)
        for axis, f in zip("xy", self.effort_vector, strict=True):
            _number(f"effort_vector[{axis}] (N)", f)
        if isinstance(self.mass, list | tuple | np.ndarray):
            put(self, "mass", _pair(self.mass, "mass"))
            for axis, mm in zip("xy", self.mass, strict=True):
                _number(f"mass[{axis}] (kg)", mm, 1e-3)
        else:
            put(self, "mass", _number("mass (kg)", self.mass, 1e-3))
        put(self, "intent_gain", _number("intent_gain", self.intent_gain))
        put(self, "intent_lead", _number("intent_lead (s)", self.intent_lead))
        put(self, "effort", _number("effort (N)", self.effort))
        for name in ("stiffness_schedule", "damping_schedule", "effort_vector_schedule"):
            for axis, s in zip("xy", getattr(self, name), strict=True):
                s.check_factor(f"{name}[{axis}]")
        self.effort_schedule.check_factor("effort_schedule")

    @property
    def stiffness_matrix(self) -> Array:
        """K_h as a 2x2 matrix (N/m), before its schedules."""
        return impedance_matrix(self.stiffness)

    @property
    def damping_matrix(self) -> Array:
        """B_h as a 2x2 matrix (N s/m), before its schedules."""
        return impedance_matrix(self.damping)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data; ``from_dict(to_dict())`` round-trips (an ellipse as its
        matrix). The fields of :data:`LATER_FIELDS` are written only where they differ from
        their defaults, so a person without them writes the dict (and JSON) it wrote before."""
        d = asdict(self)
        for name in ("stiffness", "damping"):
            d[name] = np.asarray(getattr(self, name)).tolist()
        for name in ("intent_offset", "effort_vector"):
            d[name] = list(d[name])
        if isinstance(self.mass, tuple):
            d["mass"] = list(self.mass)
        schedules = (
            "stiffness_schedule",
            "damping_schedule",
            "intent_offset_schedule",
            "effort_vector_schedule",
        )
        for name in schedules:
            d[name] = [_schedule_dict(s) for s in getattr(self, name)]
        d["effort_schedule"] = _schedule_dict(self.effort_schedule)
        d["tremor"] = {**d["tremor"], "amplitude": list(self.tremor.amplitude),
                       "schedule": _schedule_dict(self.tremor.schedule)}  # fmt: skip
        defaults = {f.name: f.default for f in fields(self)}
        return {k: v for k, v in d.items() if k not in LATER_FIELDS or getattr(self, k) != defaults[k]}

    def initial_state(self) -> PersonState:
        """The person's adaptive state at the start of an episode (or a session): motivated
        (slack 1), rested (fatigue 0), the learned command at ``learning.initial``."""
        return PersonState(learned_command=self.learning.initial)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HumanProfile:
        """Build from plain data; unknown keys (also inside the nested dicts) and bad values
        raise ``ValueError`` naming the field, the value and the allowed range. Missing fields
        take the dataclass defaults (effort 0 N), or, with ``"participation": p``, the
        participation table's person of that level (:func:`profile_from_participation`)."""
        data = dict(as_dict(data, "a human profile"))
        reject_unknown_keys(cls, data, "human profile", also=("participation",))
        if "participation" in data:
            base = profile_from_participation(data.pop("participation"))
            return replace(base, **data)
        return cls(**data)


#: Fields added with the reactive person (issue 12): ``to_dict`` leaves them out at their defaults.
LATER_FIELDS = ("intent_offset_schedule", "effort_vector", "effort_vector_schedule", "tremor", "spasticity",
                "slacking", "fatigue", "learning")  # fmt: skip


def _schedule_dict(s: Schedule) -> dict[str, Any]:
    """A schedule's fields; ``frequency_hz`` only where it is given."""
    d = asdict(s)
    if s.frequency_hz is None:
        del d["frequency_hz"]
    return d


#: Participation p -> (K_h N/m, B_h N s/m, intent_gain, effort N); linear in between.
PARTICIPATION_TABLE: tuple[tuple[float, float, float, float, float], ...] = (
    # p     K_h    B_h   intent_gain  effort
    (0.00, 30.0, 3.0, 0.0, 0.0),  # flaccid: passive limb resisting the move
    (0.50, 120.0, 6.0, 0.6, 1.0),  # partly engaged
    (1.00, 300.0, 15.0, 1.0, 2.0),  # healthy, moving with the plan
)


def profile_from_participation(p: float, mass: float = 1.5) -> HumanProfile:
    """A :class:`HumanProfile` for participation ``p`` in [0, 1] (see module docstring)."""
    p = _number("participation", p, 0.0, 1.0)
    table = np.asarray(PARTICIPATION_TABLE)
    k, b, gain, effort = (float(np.interp(p, table[:, 0], table[:, i])) for i in range(1, 5))
    return HumanProfile(stiffness=(k, k), damping=(b, b), mass=mass, intent_gain=gain, effort=effort)


#: A person with every feature on (anisotropic stiffness and damping, a lateral intent
#: deviation, effort along the task and sideways, tremor, spasticity, slacking, fatigue):
#: what ``rehab bench`` times against raw physics (``RehabArmEnv(human=EVERY_PERSON_FEATURE)``).
EVERY_PERSON_FEATURE: dict[str, Any] = {
    "stiffness": {"magnitude": 250.0, "anisotropy": 3.0, "orientation": 30.0},
    "damping": [[14.0, 3.0], [3.0, 9.0]],
    "mass": [1.5, 1.2],
    "intent_gain": 0.8,
    "intent_lead": -0.1,
    "intent_offset": [0.0, 0.02],
    "intent_offset_schedule": {
        "kind": "window",
        "value": 0.0,
        "end_value": 1.0,
        "t_start": 3.0,
        "t_end": 7.0,
    },
    "effort": 2.0,
    "effort_schedule": {"kind": "ramp", "value": 1.0, "end_value": 0.6, "t_start": 2.0, "t_end": 9.0},
    "effort_vector": [0.0, 0.5],
    "effort_vector_schedule": {"kind": "sinusoid", "value": 1.0, "amplitude": 0.5, "frequency_hz": 0.5},
    "stiffness_schedule": {"kind": "ramp", "value": 1.0, "end_value": 0.8, "t_start": 0.0, "t_end": 10.0},
    "tremor": {"amplitude": [0.3, 0.3], "frequency_hz": 6.0, "phase": 0.0},
    "spasticity": {"damping": 30.0, "threshold": 0.05},
    "slacking": {"gain": 0.2, "time_constant": 2.0},
    "fatigue": {"rate": 0.05, "recovery": 0.01, "mvc": 40.0},
}


# ---------------------------------------------------------------- the person over time
@dataclass(frozen=True)
class HumanState:
    """The person's time-scheduled parameters at one instant (or at n instants: a leading
    axis on every field). The reactive part (slack, fatigue, spasticity) is
    :class:`PersonDynamics`'.

    Attributes:
        stiffness, damping: diagonal entries (K_xx, K_yy) N/m and (B_xx, B_yy) N s/m.
        intent: intended hand position x_h (m). effort: the voluntary force f_des the
            person means to apply (N, world frame), before slack and fatigue.
        stiffness_xy, damping_xy: the off-diagonal entries (N/m, N s/m).
        tremor: the involuntary tremor force (N, world frame).
    """

    stiffness: Array
    damping: Array
    intent: Array
    effort: Array
    stiffness_xy: Array | float = 0.0
    damping_xy: Array | float = 0.0
    tremor: Array = field(default_factory=lambda: np.zeros(2))

    @property
    def stiffness_matrix(self) -> Array:
        """K_h (N/m), shape (..., 2, 2)."""
        return _symmetric(self.stiffness, self.stiffness_xy)

    @property
    def damping_matrix(self) -> Array:
        """B_h (N s/m), shape (..., 2, 2)."""
        return _symmetric(self.damping, self.damping_xy)


def _symmetric(diag: Array, off: Array | float) -> Array:
    diag = np.asarray(diag, dtype=float)
    off = np.broadcast_to(np.asarray(off, dtype=float), diag.shape[:-1])
    out = np.empty((*diag.shape[:-1], 2, 2))
    out[..., 0, 0], out[..., 1, 1] = diag[..., 0], diag[..., 1]
    out[..., 0, 1] = out[..., 1, 0] = off
    return out


def _scheduled(base: Pair | Matrix, f: Sequence[Any]) -> tuple[Array, Array]:
    """Diagonal and off-diagonal of ``S K S`` for the per-axis factors ``f`` (arrays or
    floats): a pair multiplies per axis (as before matrices), a matrix by congruence."""
    if np.ndim(base) == 1:
        diag = np.stack([base[0] * f[0], base[1] * f[1]], axis=-1)  # type: ignore[operator]
        return np.maximum(diag, 0.0), np.zeros(diag.shape[:-1])
    (a, b), (_, d) = base  # type: ignore[misc]
    diag = np.stack([a * f[0], d * f[1]], axis=-1)
    return np.maximum(diag, 0.0), b * np.sqrt(np.maximum(f[0], 0.0) * np.maximum(f[1], 0.0))


class Human:
    """A profile bound to a task and to one episode's random draws.

    Forces and errors "along the task" are along the task's unit direction of motion d(t)
    (:meth:`direction`); a task that does not move at all has none, and refuses a person
    who needs it.
    """

    def __init__(self, profile: HumanProfile, task: AnyTask, rng: np.random.Generator) -> None:
        self.profile, self.task = profile, task
        horizon = task.total_time
        self._k = [s.realize(rng, horizon) for s in profile.stiffness_schedule]
        self._b = [s.realize(rng, horizon) for s in profile.damping_schedule]
        self._e = profile.effort_schedule.realize(rng, horizon)
        # the newer schedules draw after the original three, so those keep their numbers
        self._o = [s.realize(rng, horizon) for s in profile.intent_offset_schedule]
        self._v = [s.realize(rng, horizon) for s in profile.effort_vector_schedule]
        self._t = profile.tremor.schedule.realize(rng, horizon)
        along = {
            "effort (N along the task)": profile.effort != 0.0,
            "slacking (assistance along the task)": profile.slacking.gain > 0.0,
            "learning (error along the task)": profile.learning.gain > 0.0 or profile.learning.initial != 0.0,
        }
        if not task.moves and any(along.values()):
            used = [name for name, on in along.items() if on]
            raise ValueError(
                f"the task does not move, so it has no direction for {', '.join(used)}; "
                "give the person's force as effort_vector (x, y) N instead, or use a task that moves"
            )

    def direction(self, t: ArrayLike) -> Array:
        """The task's unit direction of motion d(t) at time(s) ``t`` (s), shape
        ``t.shape + (2,)`` (:meth:`controllers.trajectory.Task.direction`)."""
        return self.task.direction(t)

    def state(self, t: float) -> HumanState:
        """Stiffness, damping, intended position, voluntary effort and tremor at ``t`` (s)."""
        p, tr = self.profile, self.profile.tremor
        k, k_xy = _scheduled(p.stiffness, [self._k[i](t) for i in range(2)])
        b, b_xy = _scheduled(p.damping, [self._b[i](t) for i in range(2)])
        planned = self.task.evaluate(t + p.intent_lead)[0]
        offset = np.array([p.intent_offset[i] * self._o[i](t) for i in range(2)])
        intent = self.task.start + p.intent_gain * (planned - self.task.start) + offset
        vector = np.array([p.effort_vector[i] * self._v[i](t) for i in range(2)])
        effort = p.effort * self._e(t) * self.task.direction(t) + vector
        wave = self._t(t) * math.sin(2.0 * math.pi * tr.frequency_hz * t + tr.phase)
        tremor = np.array([tr.amplitude[0] * wave, tr.amplitude[1] * wave])
        return HumanState(k, b, intent, effort, float(k_xy), float(b_xy), tremor)

    def trajectory(self, times: ArrayLike) -> HumanState:
        """:meth:`state` at every time of ``times`` (s, shape (n,)) at once: fields of
        shape (n, 2) (off-diagonals (n,)). The environment evaluates a whole episode this
        way at reset."""
        p, tr, t = self.profile, self.profile.tremor, np.asarray(times, dtype=float)
        k, k_xy = _scheduled(p.stiffness, [self._k[i].values(t) for i in range(2)])
        b, b_xy = _scheduled(p.damping, [self._b[i].values(t) for i in range(2)])
        planned = self.task.evaluate(t + p.intent_lead)[0]
        offset = np.stack([p.intent_offset[i] * self._o[i].values(t) for i in range(2)], axis=-1)
        intent = self.task.start + p.intent_gain * (planned - self.task.start) + offset
        vector = np.stack([p.effort_vector[i] * self._v[i].values(t) for i in range(2)], axis=-1)
        effort = p.effort * self._e.values(t)[:, None] * self.task.direction(t) + vector
        wave = self._t.values(t) * np.sin(2.0 * math.pi * tr.frequency_hz * t + tr.phase)
        tremor = np.stack([tr.amplitude[0] * wave, tr.amplitude[1] * wave], axis=-1)
        return HumanState(k, b, intent, effort, k_xy, b_xy, tremor)


# ---------------------------------------------------------------- the reactive person
@dataclass(frozen=True)
class PersonState(FromDict):
    """The person's adaptive state carried between episodes (a session's trials).

    Attributes:
        slack: slack factor s in [0, 1] on the voluntary force (1 = motivated).
        fatigue: fatigued fraction phi in [0, 1] of the capacity.
        learned_command: extra voluntary force u (N) along the task direction d(t), subject to
            slack and fatigue like the effort (the trial-to-trial command of Emken et al. 2007).
    """

    what: ClassVar[str] = "person_state"

    slack: float = 1.0
    fatigue: float = 0.0
    learned_command: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "slack", _number("person_state slack", self.slack, 0.0, 1.0))
        object.__setattr__(self, "fatigue", _number("person_state fatigue", self.fatigue, 0.0, 1.0))
        object.__setattr__(
            self, "learned_command", _number("person_state learned_command (N)", self.learned_command)
        )

    def to_dict(self) -> dict[str, float]:
        return asdict(self)



def voluntary_force(desired: Array, learned: float, direction: Array, slack: float, fatigue: float) -> Array:
    """The voluntary force applied (N): ``f_vol = (1 - phi) s (f_des + u d)``."""
    return (1.0 - fatigue) * slack * (desired + learned * direction)


def spastic_damping(speed: float, damping: float, threshold: float) -> float:
    """Extra reflex damping (N s/m) at hand speed |v| (m/s): ``B_s max(0, 1 - v_th / |v|)``."""
    return damping * (1.0 - threshold / speed) if speed > threshold else 0.0


def slack_step(slack: float, assistance: float, gain: float, decay: float) -> float:
    """s after one control period with assistance a (N) held: ``s* + (s - s*) exp(-dt / tau)``,
    ``s* = clip(1 - gain a, 0, 1)``; ``decay`` = exp(-dt / tau)."""
    target = min(max(1.0 - gain * assistance, 0.0), 1.0)
    return min(max(target + (slack - target) * decay, 0.0), 1.0)  # in [0, 1] through rounding too


def fatigue_step(fatigue: float, use: float, rate: float, decay: float, gain: float) -> float:
    """phi after one control period with u held: ``phi e^{-R dt} + F u (1 - e^{-R dt}) / R``
    (``decay`` = e^{-R dt}, ``gain`` = (1 - e^{-R dt}) / R, dt for R = 0), in [0, 1]."""
    return min(max(fatigue * decay + rate * use * gain, 0.0), 1.0)


def work_fraction(person_positive: float, robot_positive: float) -> float:
    """The person's share of the movement's positive work, W_a+ / (W_a+ + W_r+); 0 when
    neither did positive work."""
    total = person_positive + robot_positive
    return person_positive / total if total > 0.0 else 0.0


#: What :class:`PersonDynamics` accumulates (J, J, J, J, N s, m s, s): its attribute names.
ACCUMULATORS = ("work_person", "work_robot", "work_person_positive", "work_robot_positive",
                "effort_integral", "error_integral", "duration")  # fmt: skip


class PersonDynamics:
    """The person's reactive state over one episode, in numpy (the reference of the compiled
    ``rehab_env.hotpath.person_command`` and ``person_observe``).

    Call :meth:`command` at the start of each control period with the scheduled f_des and
    the equilibrium-point shift K (x_h - x_h(0)) of that instant (it returns f_vol, held
    over the period), and :meth:`observe` with the true sensor signals at its end; give
    each the task's direction d(t) at its instant (:meth:`Human.direction`; the compiled
    twins read it from the plan table's ``dir_x``, ``dir_y`` columns).

    Args:
        profile: the person. direction: the unit task direction d used where
            :meth:`command` or :meth:`observe` is given none (a constant-direction task).
        dt: control period (s).
        state: the carried :class:`PersonState` (or its dict); None: the profile's
            :meth:`HumanProfile.initial_state` (s = 1, phi = 0, u = ``learning.initial``).
    """

    def __init__(self, profile: HumanProfile, direction: ArrayLike, dt: float,
                 state: PersonState | dict[str, Any] | None = None) -> None:  # fmt: skip
        sp, sl, fa = profile.spasticity, profile.slacking, profile.fatigue
        self.direction, self.dt = np.asarray(direction, dtype=float), float(dt)
        self.spastic_damping, self.spastic_threshold = sp.damping, sp.threshold
        self.slack_gain, self.slack_decay = sl.gain, math.exp(-dt / sl.time_constant)
        self.fatigue_rate, self.mvc = fa.rate, fa.mvc
        self.fatigue_decay = math.exp(-fa.recovery * dt)
        self.fatigue_gain = -math.expm1(-fa.recovery * dt) / fa.recovery if fa.recovery > 0 else dt
        if state is None:
            start = profile.initial_state()
        else:
            start = state if isinstance(state, PersonState) else PersonState.from_dict(state)
        self.slack, self.fatigue, self.learned_command = start.slack, start.fatigue, start.learned_command
        self.force, self.active, self.extra_damping = np.zeros(2), np.zeros(2), 0.0
        # the participation integrals (ACCUMULATORS): J, J, J, J, N s, m s, s
        self.work_person = self.work_robot = self.work_person_positive = self.work_robot_positive = 0.0
        self.effort_integral = self.error_integral = self.duration = 0.0

    def command(self, desired: Array, shift: Array, direction: Array | None = None) -> Array:
        """f_vol (N) for the coming control period, from f_des and K (x_h - x_h(0)) (N) and
        the task direction d at the period's start (None: the constructor's)."""
        d = self.direction if direction is None else direction
        self.force = voluntary_force(desired, self.learned_command, d, self.slack, self.fatigue)
        self.active = self.force + shift  # f_active = f_vol + K (x_h(t) - x_h(0))
        return self.force

    def observe(
        self,
        force: Array,
        velocity: Array,
        error: Array,
        advance: bool = True,
        direction: Array | None = None,
    ) -> None:
        """The period's end: the person's force on the handle F_h (N), the velocity v (m/s),
        the tracking error X_d - x (m) and the task direction d there (None: the
        constructor's). With ``advance`` (not at reset) the work and effort integrals,
        fatigue and slack move on; the spastic damping of the next period follows |v|."""
        if advance:
            dt, d = self.dt, self.direction if direction is None else direction
            person = float(self.active[0] * velocity[0] + self.active[1] * velocity[1])  # f_active . v
            robot = -float(force[0] * velocity[0] + force[1] * velocity[1])  # (-F_h) . v
            magnitude = math.hypot(self.force[0], self.force[1])
            self.work_person += person * dt
            self.work_robot += robot * dt
            self.work_person_positive += max(person, 0.0) * dt
            self.work_robot_positive += max(robot, 0.0) * dt
            self.effort_integral += magnitude * dt
            self.error_integral += float(error[0] * d[0] + error[1] * d[1]) * dt
            self.duration += dt
            self.fatigue = fatigue_step(
                self.fatigue, magnitude / self.mvc, self.fatigue_rate, self.fatigue_decay, self.fatigue_gain
            )
            assistance = max(0.0, -float(force[0] * d[0] + force[1] * d[1]))  # max(0, -F_h . d)
            self.slack = slack_step(self.slack, assistance, self.slack_gain, self.slack_decay)
        speed = math.hypot(velocity[0], velocity[1])
        self.extra_damping = spastic_damping(speed, self.spastic_damping, self.spastic_threshold)

    @property
    def state(self) -> PersonState:
        """The carried state now."""
        return PersonState(self.slack, self.fatigue, self.learned_command)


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


Range = tuple[float, float]


def _chance(rng: np.random.Generator, probability: float) -> bool:
    """True with ``probability``; at 0 nothing is drawn from ``rng``, so a preset without the
    feature keeps the stream (and the people) it had before the feature existed."""
    return probability > 0.0 and bool(rng.uniform() < probability)


#: Allowed values of each (low, high) range of :class:`PersonDistribution` (None: unbounded).
DISTRIBUTION_RANGES: dict[str, tuple[float | None, float | None]] = {
    "participation": (0.0, 1.0),
    "fatigue_end": (0.0, None),
    "effort_drop_time": (0.0, None),
    "ellipse_anisotropy": (1.0, None),
    "ellipse_orientation": (None, None),
    "tremor_amplitude": (0.0, None),
    "tremor_frequency_hz": (0.0, None),
    "spasticity_damping": (0.0, None),
    "spasticity_threshold": (0.0, None),
    "slacking_gain": (0.0, None),
    "slacking_time_constant": (1e-6, None),
    "fatigue_rate": (0.0, None),
    "fatigue_recovery": (0.0, None),
    "fatigue_mvc": (1e-6, None),
    "learning_retention": (0.0, 1.0),
    "learning_gain": (0.0, None),
    "learning_initial": (None, None),
    "intent_window_offset": (0.0, None),
    "intent_window_start": (0.0, None),
    "intent_window_duration": (1e-6, None),
}
#: The chance of each feature, in the order :meth:`PersonDistribution.sample` draws them.
FEATURE_PROBABILITIES = ("fatigue_probability", "effort_drop_probability", "ellipse_probability",
                         "tremor_probability", "spasticity_probability", "slacking_probability",
                         "fatigue_model_probability", "learning_probability",
                         "intent_window_probability")  # fmt: skip


@dataclass(frozen=True)
class PersonDistribution:
    """A population of people to draw from at every episode (plain data).

    Each person is drawn by :func:`sample_profile` around the participation table, then
    each feature below independently with its probability, in this order, all from the one
    generator given to :meth:`sample` (same seed, same person). A feature whose probability
    is 0 draws nothing, so the presets from before the features existed keep their people
    bit for bit (``tests/test_person_distribution.py``). Every range is (low, high) of a
    uniform draw; low > high raises ``ValueError`` naming the field.

    Attributes:
        participation: (low, high) of a uniform participation level.
        fatigue_probability: chance that the effort fades over the episode (a ramp of the
            effort to ``fatigue_end`` and of the stiffness to half-way there, over ``horizon``).
        fatigue_end: (low, high) of the effort factor reached at the episode's end.
        effort_drop_probability: chance of a sudden drop of effort mid-movement.
        effort_drop_time: (low, high) time (s) of that drop; effort_drop_to: factor after it.
        horizon: the episode's length (s) the ramp spans.

    The person model's other features (the anchor of each range in brackets; the gallery is
    ``experiments/data/people_gallery.json``, DESIGN is ``/work/shared/DESIGN.md`` section 3;
    where the gallery's value is itself our assumption, the range is half to twice it):

        ellipse_probability: stiffness *and* damping become ellipses (:class:`ImpedanceEllipse`)
            of the drawn person's magnitudes (the geometric mean of its two axes), with one
            ``ellipse_anisotropy`` (major / minor; [2, 4]: DESIGN, Mussa-Ivaldi, Hogan & Bizzi
            1985; the gallery's ``anisotropic`` has 3) and ``ellipse_orientation`` of the
            major axis (deg from +x; [0, 180): every orientation, an ellipse's axis repeats
            after 180 deg; the gallery has 45).
        tremor_probability: a tremor (:class:`Tremor`) of ``tremor_amplitude`` N on both axes
            (the gallery's form; [0.25, 1]: half to twice the gallery's 0.5 N, no amplitude in
            DESIGN), ``tremor_frequency_hz`` ([4, 12] Hz: essential 4-12 Hz, parkinsonian
            4-6 Hz, DESIGN and Deuschl, Bain & Brin 1998; the gallery has 5 Hz) and a phase
            uniform in [0, 2 pi) rad (the tremor does not start with the reach).
        spasticity_probability: a stretch reflex (:class:`Spasticity`, Lance 1980) of
            ``spasticity_damping`` N s/m ([20, 50]: DESIGN's "+ 20-50 N s/m"; the gallery has
            30) above ``spasticity_threshold`` m/s ([0.005, 0.02]: half to twice
            :data:`SPASTIC_THRESHOLD` = 0.01 m/s, the gallery's and docs/person.md's value;
            DESIGN's "~0.1 m/s" for fast passive stretches is not used because the paper's
            reach peaks at 0.056 m/s, so a person drawn near it would have a reflex that never
            fires, a spastic person in name only).
        slacking_probability: slacking (:class:`Slacking`) with ``slacking_gain`` 1/N
            ([0.05, 0.2]) and ``slacking_time_constant`` s ([1, 4]): half to twice the
            gallery's ``slacker`` (0.1 per N, 2 s), themselves assumptions (docs/person.md).
        fatigue_model_probability: fatigue of the motor-unit pool (:class:`Fatigue`, Liu,
            Brown & Yue 2002) with ``fatigue_rate`` F 1/s ([0.25, 1]) and
            ``fatigue_recovery`` R 1/s ([0.01, 0.04]), half to twice the gallery's
            ``fatigues`` (0.5/s, 0.02/s), and ``fatigue_mvc`` N ([4, 16]: from the gallery's
            4 N, a weak post-stroke arm, towards the tens of N of a healthy planar arm
            (:class:`Fatigue`); below 4 N the sampled efforts of up to 3 N would exceed it).
            Independent of the effort ramp ``fatigue_probability`` (both may be on).
        learning_probability: trial-to-trial learning (:class:`Learning`, Emken et al. 2007)
            with ``learning_retention`` ([0.8, 0.95]), ``learning_gain`` N/m ([50, 100]) and
            ``learning_initial`` N ([0, 3]): the span of the gallery's ``slacker`` (0.8, 50,
            3 N) and ``learner`` (0.95, 100, 0 N).
        intent_window_probability: an intended path that leaves the line sideways (y, across
            the paper's x-axis reach) by ``intent_window_offset`` m ([0.015, 0.06]: half to
            twice the gallery's ``lateral_deviation``, 3 cm; Cirstea & Levin 2000), to either
            side with equal chance, in a ``window`` schedule from ``intent_window_start`` s
            ([1, 5]) for ``intent_window_duration`` s ([2, 6]): around the gallery's 3-7 s.
    """

    participation: Range = (0.2, 1.0)
    fatigue_probability: float = 0.3
    fatigue_end: Range = (0.4, 1.0)
    effort_drop_probability: float = 0.0
    effort_drop_time: Range = (3.0, 7.0)
    effort_drop_to: float = 0.0
    horizon: float = 10.0
    ellipse_probability: float = 0.0
    ellipse_anisotropy: Range = (2.0, 4.0)
    ellipse_orientation: Range = (0.0, 180.0)
    tremor_probability: float = 0.0
    tremor_amplitude: Range = (0.25, 1.0)
    tremor_frequency_hz: Range = (4.0, 12.0)
    spasticity_probability: float = 0.0
    spasticity_damping: Range = (20.0, 50.0)
    spasticity_threshold: Range = (0.5 * SPASTIC_THRESHOLD, 2.0 * SPASTIC_THRESHOLD)
    slacking_probability: float = 0.0
    slacking_gain: Range = (0.05, 0.2)
    slacking_time_constant: Range = (1.0, 4.0)
    fatigue_model_probability: float = 0.0
    fatigue_rate: Range = (0.25, 1.0)
    fatigue_recovery: Range = (0.01, 0.04)
    fatigue_mvc: Range = (4.0, 16.0)
    learning_probability: float = 0.0
    learning_retention: Range = (0.8, 0.95)
    learning_gain: Range = (50.0, 100.0)
    learning_initial: Range = (0.0, 3.0)
    intent_window_probability: float = 0.0
    intent_window_offset: Range = (0.015, 0.06)
    intent_window_start: Range = (1.0, 5.0)
    intent_window_duration: Range = (2.0, 6.0)

    def __post_init__(self) -> None:
        for name in FEATURE_PROBABILITIES:
            _number(f"person distribution {name}", getattr(self, name), 0.0, 1.0)
        _number("person distribution effort_drop_to", self.effort_drop_to, 0.0)
        _number("person distribution horizon (s)", self.horizon, 0.0, open_low=True)
        for name, (low, high) in DISTRIBUTION_RANGES.items():
            checked = _range(getattr(self, name), f"person distribution {name}", low, high)
            object.__setattr__(self, name, checked)

    def sample(self, rng: np.random.Generator, task: Any = None) -> HumanProfile:
        """One person; all draws from ``rng``, in the order of :data:`FEATURE_PROBABILITIES`.

        ``task`` (a task drawn for the episode, RehabArm-v1): the person is fitted to it with
        the same draws: the fatigue ramp spans the task's duration T instead of ``horizon``,
        and the effort drop's and the intent window's times, given for the paper's 10 s reach,
        are scaled by T / 10 s; the intent window leaves the path sideways, perpendicular to
        the task's direction at its start, instead of along world y. Without it (v0, every
        preset before v1) the person is what it always was."""
        scale = 1.0 if task is None else float(task.total_time) / REFERENCE_DURATION
        horizon = self.horizon if task is None else float(task.total_time)
        prof = sample_profile(rng, float(rng.uniform(*self.participation)))
        if rng.uniform() < self.fatigue_probability:
            end = float(rng.uniform(*self.fatigue_end))
            prof = replace(
                prof,
                effort_schedule=Schedule("ramp", value=1.0, end_value=end, t_end=horizon),
                # one schedule for both axes (see HumanProfile.__init__); mypy types replace() by the fields
                stiffness_schedule=Schedule(  # type: ignore[arg-type]
                    "ramp", value=1.0, end_value=0.5 * (1 + end), t_end=horizon
                ),
            )
        if rng.uniform() < self.effort_drop_probability:
            t = float(rng.uniform(*self.effort_drop_time)) * scale
            prof = replace(
                prof, effort_schedule=Schedule("step", value=1.0, end_value=self.effort_drop_to, t_start=t)
            )
        side = (0.0, 1.0) if task is None else _sideways(task)
        return self._features(rng, prof, scale, side)

    def _features(
        self,
        rng: np.random.Generator,
        prof: HumanProfile,
        scale: float = 1.0,
        side: tuple[float, float] = (0.0, 1.0),
    ) -> HumanProfile:
        """The person model's features, each on with its probability (nothing drawn at 0)."""
        u = rng.uniform
        if _chance(rng, self.ellipse_probability):
            shape = {"anisotropy": float(u(*self.ellipse_anisotropy)),
                     "orientation": float(u(*self.ellipse_orientation))}  # fmt: skip
            prof = replace(
                prof,
                stiffness=_ellipse_of(prof.stiffness, shape),  # type: ignore[arg-type]
                damping=_ellipse_of(prof.damping, shape),  # type: ignore[arg-type]
            )
        if _chance(rng, self.tremor_probability):
            a, hz = float(u(*self.tremor_amplitude)), float(u(*self.tremor_frequency_hz))
            tremor = Tremor(amplitude=(a, a), frequency_hz=hz, phase=float(u(0.0, 2.0 * math.pi)))
            prof = replace(prof, tremor=tremor)
        if _chance(rng, self.spasticity_probability):
            damping, threshold = float(u(*self.spasticity_damping)), float(u(*self.spasticity_threshold))
            prof = replace(prof, spasticity=Spasticity(damping=damping, threshold=threshold))
        if _chance(rng, self.slacking_probability):
            gain, tau = float(u(*self.slacking_gain)), float(u(*self.slacking_time_constant))
            prof = replace(prof, slacking=Slacking(gain=gain, time_constant=tau))
        if _chance(rng, self.fatigue_model_probability):
            rate, recovery = float(u(*self.fatigue_rate)), float(u(*self.fatigue_recovery))
            fatigue = Fatigue(rate=rate, recovery=recovery, mvc=float(u(*self.fatigue_mvc)))
            prof = replace(prof, fatigue=fatigue)
        if _chance(rng, self.learning_probability):
            f, g = float(u(*self.learning_retention)), float(u(*self.learning_gain))
            learning = Learning(retention=f, gain=g, initial=float(u(*self.learning_initial)))
            prof = replace(prof, learning=learning)
        if _chance(rng, self.intent_window_probability):
            sign = 1.0 if u() < 0.5 else -1.0
            offset = sign * float(u(*self.intent_window_offset))
            start = float(u(*self.intent_window_start)) * scale
            end = start + float(u(*self.intent_window_duration)) * scale
            window = Schedule("window", value=0.0, end_value=1.0, t_start=start, t_end=end)
            # world y exactly without a task (no -0.0 from 0 x a negative offset)
            shift = (0.0, offset) if side == (0.0, 1.0) else (offset * side[0], offset * side[1])
            prof = replace(prof, intent_offset=shift, intent_offset_schedule=(window, window))
        return prof

    @classmethod
    def get(cls, spec: str | dict[str, Any]) -> PersonDistribution | PeopleList:
        """A preset name of :data:`DISTRIBUTIONS`, a dict of fields (unknown keys raise), or
        ``{"people": [profile dict, ...]}``: a population of your own (:class:`PeopleList`)."""
        if isinstance(spec, dict) and "people" in spec:
            return PeopleList.get(spec)
        if isinstance(spec, dict):
            reject_unknown_keys(cls, spec, "person distribution")
            kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()}
            return cls(**kwargs)
        if spec not in DISTRIBUTIONS:
            raise ValueError(f"unknown person distribution {spec!r}; presets are {sorted(DISTRIBUTIONS)}")
        return DISTRIBUTIONS[spec]


@dataclass(frozen=True)
class PeopleList:
    """A training population of your own: each episode draws one of ``people`` (profile dicts,
    :meth:`HumanProfile.from_dict`, each validated when the list is built) uniformly with the
    env's generator (same seed, same person). ``RehabArmEnv(person_distribution={"people":
    [...]})``; ``rehab train --people FILE.json`` reads the file as ``rehab evaluate --people``
    does. The people are as given: a task drawn for the episode changes nothing in them."""

    people: tuple[dict[str, Any], ...]

    def __post_init__(self) -> None:
        if not self.people:
            raise ValueError("a people list needs at least one person (a profile dict)")
        for i, p in enumerate(self.people):
            try:
                HumanProfile.from_dict(p)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"people list entry {i}: {exc}") from None

    def sample(self, rng: np.random.Generator, task: Any = None) -> HumanProfile:
        """One of the people, uniformly; one draw from ``rng``."""
        return HumanProfile.from_dict(self.people[int(rng.integers(len(self.people)))])

    @classmethod
    def get(cls, spec: dict[str, Any]) -> PeopleList:
        """From ``{"people": [profile dict, ...]}`` (other keys raise, named)."""
        reject_unknown_keys(cls, spec, "people list")
        people = spec["people"]
        if not isinstance(people, list | tuple):
            got = type(people).__name__
            raise ValueError(f"a people list's 'people' is a list of profile dicts, got {got}")
        return cls(tuple(dict(p) for p in people))


#: The duration (s) the distributions' times are given for: the paper's A -> C reach.
REFERENCE_DURATION = 10.0


def _sideways(task: Any) -> tuple[float, float]:
    """The unit vector perpendicular to ``task``'s direction at its start (to its left)."""
    d = np.asarray(task.direction(np.array([0.0])), dtype=float).reshape(-1)[:2]
    n = float(np.hypot(d[0], d[1]))
    return (0.0, 1.0) if n == 0.0 else (float(-d[1] / n), float(d[0] / n))


def _range(value: Any, name: str, low: float | None, high: float | None) -> Range:
    """A (low, high) pair of numbers within [low, high] with its low <= its high, or a
    ``ValueError`` naming ``name``."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(f"{name} must be a (low, high) pair of numbers, got {value!r}")
    lo, hi = (_number(f"{name}[{i}]", v, low, high) for i, v in enumerate(value))
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got low {lo!r} > high {hi!r}; swap them")
    return lo, hi


def _ellipse_of(value: Pair | Matrix, shape: dict[str, float]) -> ImpedanceEllipse:
    """An ellipse of ``shape`` (anisotropy, orientation deg) whose magnitude is sqrt(det) of
    ``value`` (the geometric mean of a pair's two axes)."""
    magnitude = math.sqrt(max(float(np.linalg.det(impedance_matrix(value))), 0.0))
    return ImpedanceEllipse(magnitude, **shape)


#: The training distribution, out-of-distribution populations for held-out tests, and
#: ``every_feature``: the training population of ``RehabArm-v1`` (issue 24), the "train"
#: participation range and effort ramp plus every feature of the person model, each on in
#: 30 % of the people, independently. Why 0.3: the chance the "train" preset already gives
#: its one feature (the effort ramp); the effort drop (the ``ood_effort_drop`` group's
#: feature) and seven more features at 0.3: a person has 2.4 of the seven on average, 0.7^7 =
#: 8 % have none of them (the "train" kind of person stays in the population), and every
#: pair of features meets in 9 % of the people, so their interactions are trained on. Not
#: chosen from any policy's results.
DISTRIBUTIONS: dict[str, PersonDistribution] = {
    "train": PersonDistribution(),
    "ood_low_participation": PersonDistribution(participation=(0.0, 0.15), fatigue_probability=0.0),
    "ood_fast_fatigue": PersonDistribution(fatigue_probability=1.0, fatigue_end=(0.0, 0.2)),
    "ood_effort_drop": PersonDistribution(fatigue_probability=0.0, effort_drop_probability=1.0),
    "every_feature": PersonDistribution(
        effort_drop_probability=0.3,
        ellipse_probability=0.3,
        tremor_probability=0.3,
        spasticity_probability=0.3,
        slacking_probability=0.3,
        fatigue_model_probability=0.3,
        learning_probability=0.3,
        intent_window_probability=0.3,
    ),
}


# ---------------------------------------------------------------- the gallery of people
def gallery() -> dict[str, dict[str, Any]]:
    """The named people of ``experiments/data/people_gallery.json``: name -> {"description",
    "anchor" (the literature the profile rests on), "profile" (a :meth:`HumanProfile.from_dict`
    dict)}. ``RehabArmEnv(human="spastic")`` and ``reset(options={"human": "spastic"})`` take
    a name."""

    text = resources.files("experiments").joinpath("data", "people_gallery.json").read_text()
    return dict(json.loads(text))


def gallery_person(name: str) -> HumanProfile:
    """The gallery's person ``name`` as a profile; an unknown name lists the known ones."""
    people = gallery()
    if name not in people:
        raise ValueError(f"no person {name!r} in the gallery; the gallery's people are {sorted(people)}")
    return HumanProfile.from_dict(people[name]["profile"])
