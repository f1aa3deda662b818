"""A known excitation of the robot's reference for identification in closed loop.

Under admittance control the deviation ``X_d - x`` is produced by the robot yielding to the
person's force, so it is correlated with what the person does and the regression of eq. 9
cannot tell the person's stiffness from the robot's own compliance (DESIGN.md section 5).
A probe breaks that correlation: a small multisine ``p(t)`` added to the robot's reference,
``X_r = X_d + dx + p``, which the controller knows and the person does not. The estimator of
:mod:`controllers.identification` (``"closed_loop"``) uses it as its instrument.

The probe, per axis::

    p(t) = w(t) * A * sqrt(2 / n) * sum_k sin(2 pi f_k t + phi_k)

with ``n`` frequencies ``f_k`` on a grid of ``resolution`` Hz in ``[f_low, f_high]``, the x
axis taking the even and the y axis the odd grid lines (so the two axes' probes are
orthogonal over a period ``1 / resolution``), seeded uniform phases ``phi_k`` and a
half-cosine fade-in ``w(t)`` over ``fade_in`` s (no step in X_r at t = 0). ``A`` is the RMS
per axis (m) once faded in; a random-phase multisine peaks at about 3 A. Plain numpy.

**A probe that cannot destabilise** (``gated``, docs/identification.md, "The probe and the
loop's safety"). The probe's own demand on the shoulder motor grows as 1 / r toward the
shoulder and as w^2 A with its frequency, and on top of a person's sudden push it can drive
the shoulder's 19 N m servo into saturation, from which the loop runs away. The gated
probe, per control step m, applies

    p_applied(t_m+1) = g_geo(m+1) * g_safe(m) * p(t_m+1)
    g_geo = min(1, |X_d(t_m+1)| / r_ref)                 (the plan's radius: exogenous)
    g_safe = min(ramp(|v_f|, v_lo, v_hi), ramp(|F|, f_lo, f_hi)),
    ramp(s, lo, hi) = clip((hi - s) / (hi - lo), 0, 1)

with v_f the chain's filtered handle velocity and F the measured force at step m. The
instrument of the closed-loop estimator is ``g_geo * p``, which the person cannot influence;
``g_safe`` acts only on the robot's reference. While g_safe < 1, and for ``freeze`` s after,
the estimator does not update either (its filters run).
:func:`gate_gains` is written once and compiled for the env (:mod:`rehab_env.hotpath`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.config import FromDict, check_number

Array = NDArray[np.float64]


#: The gated probe's speed fade as fractions of the safety monitor's max_speed, and its force
#: fade as fractions of max_force: it fades out well before the monitor would stop.
SPEED_FRACTIONS = (0.4, 0.6)
FORCE_FRACTIONS = (0.375, 0.625)


@dataclass(frozen=True)
class ProbeConfig(FromDict):
    """A multisine probe of the robot's reference.

    Attributes:
        amplitude: RMS per axis (m); 0 turns the probe off.
        f_low, f_high: band of the probe (Hz): above the movement (the 0.4 Hz high-pass of the
            closed-loop estimator sets the floor), low enough that the probe's demand on the
            shoulder motor (which grows as w^2 A) leaves a margin for the person's pushes;
            0.8-2 Hz, the band before issue 22, drove the servo into saturation (module
            docstring; docs/identification.md).
        resolution: spacing of the frequency grid (Hz); the probe repeats every
            ``1 / resolution`` s.
        fade_in: half-cosine fade-in time (s).
        gated: scale the probe with the plan's distance from the shoulder and fade it out
            when the handle is fast or the force high, freezing the estimator meanwhile
            (module docstring); False: the probe is added as it is.
        r_ref: the plan radius (m) from which the probe has its full amplitude.
        speed_gate: (v_lo, v_hi), the filtered handle speed (m/s) over which the probe fades
            out; None: :data:`SPEED_FRACTIONS` of the safety monitor's ``max_speed``
            (0.10-0.15 m/s at its default 0.25 m/s; :meth:`with_limits`).
        force_gate: (f_lo, f_hi), the measured force (N) over which it fades out; None:
            :data:`FORCE_FRACTIONS` of the monitor's ``max_force`` (15-25 N at 40 N).
        freeze: how long (s) the estimator stays frozen after the probe was last faded.
    """

    what: ClassVar[str] = "probe"

    amplitude: float = 0.002
    f_low: float = 0.6
    f_high: float = 1.4
    resolution: float = 0.1
    fade_in: float = 0.5
    gated: bool = True
    r_ref: float = 0.4
    speed_gate: tuple[float, float] | None = None
    force_gate: tuple[float, float] | None = None
    freeze: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.gated, bool):
            raise ValueError(f"probe gated must be True or False, got {self.gated!r}")
        check_number("probe r_ref (m)", self.r_ref, minimum=1e-6)
        check_number("probe freeze (s)", self.freeze, minimum=0.0)
        for name, unit in (("speed_gate", "m/s"), ("force_gate", "N")):
            pair = getattr(self, name)
            if pair is None:  # from the safety limits (with_limits)
                continue
            if not isinstance(pair, list | tuple) or len(pair) != 2:
                raise ValueError(f"probe {name} must be (low, high) in {unit}, got {pair!r}")
            check_number(f"probe {name} low ({unit})", pair[0], minimum=0.0)
            check_number(f"probe {name} high ({unit})", pair[1], minimum=0.0)
            if not pair[0] < pair[1]:
                raise ValueError(f"probe {name} needs low < high ({unit}), got {tuple(pair)!r}")
            object.__setattr__(self, name, (float(pair[0]), float(pair[1])))
        check_number("probe amplitude", self.amplitude, minimum=0.0)
        check_number("probe resolution", self.resolution, minimum=1e-3)
        check_number("probe fade_in", self.fade_in, minimum=0.0)
        check_number("probe f_low", self.f_low, minimum=self.resolution)
        check_number("probe f_high", self.f_high, minimum=0.0)
        if self.f_high < self.f_low + self.resolution:
            raise ValueError(
                f"probe band [{self.f_low}, {self.f_high}] Hz holds fewer than two frequencies "
                f"of the {self.resolution} Hz grid; widen it (f_high >= f_low + 2 * resolution)"
            )

    @property
    def enabled(self) -> bool:
        return self.amplitude > 0

    def with_limits(self, max_speed: float, max_force: float) -> ProbeConfig:
        """This probe with its fades set from the safety monitor's ``max_speed`` (m/s) and
        ``max_force`` (N) where they are None (:data:`SPEED_FRACTIONS`, :data:`FORCE_FRACTIONS`)."""
        lo, hi = SPEED_FRACTIONS
        speed = self.speed_gate or (lo * max_speed, hi * max_speed)
        lo, hi = FORCE_FRACTIONS
        force = self.force_gate or (lo * max_force, hi * max_force)
        return dataclasses.replace(self, speed_gate=speed, force_gate=force)

    def fades(self) -> tuple[float, float, float, float]:
        """(v_lo, v_hi) m/s and (f_lo, f_hi) N of the fades: (0, 0, 0, 0) for a probe that is
        off or not gated; a gated probe's once :meth:`with_limits` has set them."""
        if not (self.enabled and self.gated):
            return 0.0, 0.0, 0.0, 0.0
        if self.speed_gate is None or self.force_gate is None:
            raise ValueError(
                "the gated probe's fades come from the safety limits: build it with "
                "with_limits(max_speed, max_force), or give speed_gate and force_gate"
            )
        return (*self.speed_gate, *self.force_gate)

    def frequencies(self) -> tuple[Array, Array]:
        """The probe's frequencies (Hz) on the x and the y axis (interleaved grid lines)."""
        n = int(math.floor((self.f_high - self.f_low) / self.resolution + 1e-9)) + 1
        grid: Array = self.f_low + self.resolution * np.arange(n, dtype=np.float64)
        return grid[0::2], grid[1::2]


    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def probe_phases(config: ProbeConfig, rng: np.random.Generator) -> tuple[Array, Array]:
    """Seeded uniform phases (rad) for the x and y frequencies of ``config``."""
    fx, fy = config.frequencies()
    return cast(Array, rng.uniform(0.0, 2 * math.pi, len(fx))), cast(
        Array, rng.uniform(0.0, 2 * math.pi, len(fy))
    )


def probe_signal(config: ProbeConfig, phases: tuple[Array, Array], times: ArrayLike) -> Array:
    """The probe ``p(t)`` (m), shape (len(times), 2), for the given phases."""
    t = np.asarray(times, dtype=float)
    out = np.zeros((t.size, 2))
    if not config.enabled:
        return out
    if config.fade_in > 0:
        w = 0.5 - 0.5 * np.cos(math.pi * np.clip(t / config.fade_in, 0.0, 1.0))  # half-cosine fade-in
    else:
        w = np.ones_like(t)
    for axis, (freqs, phi) in enumerate(zip(config.frequencies(), phases, strict=True)):
        gain = config.amplitude * math.sqrt(2.0 / len(freqs))  # RMS A over the sum of n sines
        waves = np.sin(2 * math.pi * freqs[None, :] * t[:, None] + phi[None, :])
        out[:, axis] = w * gain * waves.sum(axis=1)
    return out


def gate_gains(
    plan_radius: float,
    speed: float,
    force: float,
    r_ref: float,
    v_lo: float,
    v_hi: float,
    f_lo: float,
    f_hi: float,
) -> tuple[float, float]:
    """The gated probe's gains (module docstring): ``g_geo`` from the plan's distance from the
    shoulder ``plan_radius`` (m) and ``g_safe`` from the filtered handle speed (m/s) and the
    measured force (N), each in [0, 1]. Plain scalar Python: compiled as it is by
    :mod:`rehab_env.hotpath`."""
    g_geo = min(1.0, plan_radius / r_ref)
    g_speed = min(max((v_hi - speed) / (v_hi - v_lo), 0.0), 1.0)
    g_force = min(max((f_hi - force) / (f_hi - f_lo), 0.0), 1.0)
    return g_geo, min(g_speed, g_force)
