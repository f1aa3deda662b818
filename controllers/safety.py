"""A safety monitor for the handle: limits the robot must not let the person's arm cross.

Every control step the monitor reads the simulation's true signals (what the person
experiences, not what the noisy sensors report: a ground-truth criterion, which no device
can measure exactly) and compares them with five limits; the
first crossed limit stops the episode (:class:`~rehab_env.env.RehabArmEnv` ends it as
``terminated``: the device halts, a terminal state of the task, not a time limit).

Each limit, its default and the default's source:

- ``max_force``, the person's force on the handle ‖F_h‖: 40 N. An assumption: about 0.3 of
  ISO/TS 15066:2016 Table A.2's quasi-static limit for the hand (140 N, the onset of pain
  in healthy adults), for an impaired limb; about 3x the highest peak of ordinary episodes
  here (docs/environment/safety.md).
- ``max_speed``, the handle's speed ‖V‖: 0.25 m/s, ISO 10218-1:2011 5.6's "reduced speed"
  (250 mm/s) of an industrial robot under manual control beside its operator; taking it for
  a rehabilitation handle is this project's assumption. The paper's task peaks at 0.056 m/s.
- ``workspace_margin``: the handle's distance from the shoulder stays in the reachable
  annulus shrunk by 0.01 m. An assumption: the chain keeps its reference 0.02 m inside
  (``rehab_env.chain.WORKSPACE_MARGIN``), which leaves 1 cm for the compliance.
- ``joint_limits``, the link angles (q1, q2): none by default, the model has no
  mechanical stops; give a device's range of motion (rad).
- ``min_energy``, the passivity filter's energy tank where the filter is on: 0 J.
  Ferraguti, Secchi & Fantuzzi, ICRA 2013: passivity holds while the tank is not empty; the
  filter keeps it >= 0 by construction, so the limit trips only on a fault or on a positive
  floor a user sets.

:func:`first_violation` is written once, in plain scalar Python: the numpy reference
(:mod:`rehab_env.reference`) calls it as it is and :mod:`rehab_env.hotpath` compiles it
with numba for every arm's control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from controllers.config import FromDict, check_number

#: The limits in the monitor's order (code = index + 1; 0 = no violation) and their units.
LIMITS: tuple[tuple[str, str], ...] = (
    ("force", "N"),
    ("speed", "m/s"),
    ("workspace", "m"),
    ("joint_1", "rad"),
    ("joint_2", "rad"),
    ("energy", "J"),
)
NO_VIOLATION = 0
#: Each limit's field of :class:`SafetyLimits` and where its default comes from (the module
#: docstring says why); the docs' table is generated from this and the defaults.
SOURCES: tuple[tuple[str, str, str], ...] = (
    ("force", "max_force", "assumption: about 0.3 of ISO/TS 15066:2016 Table A.2's 140 N for the hand"),
    ("speed", "max_speed", "assumption: ISO 10218-1:2011 5.6's reduced speed (250 mm/s) of manual mode"),
    ("workspace", "workspace_margin", "assumption: 1 cm of compliance beyond the chain's 2 cm margin"),
    ("joint_1", "joint_limits", "none by default: the model has no mechanical stops"),
    ("joint_2", "joint_limits", "none by default: the model has no mechanical stops"),
    ("energy", "min_energy", "Ferraguti, Secchi & Fantuzzi, ICRA 2013: an empty tank ends passivity"),
)


@dataclass(frozen=True)
class SafetyLimits(FromDict):
    """The monitor's limits (SI units); the module docstring gives each default's source.

    Attributes:
        enabled: False turns the monitor off (nothing is checked or stopped).
        max_force: highest ‖F_h‖, the person's force on the handle (N).
        max_speed: highest handle speed ‖V‖ (m/s).
        workspace_margin: the handle's distance from the shoulder stays in the reachable
            annulus [|l1 - l2|, l1 + l2] shrunk by this much on both sides (m).
        joint_limits: (q1_min, q1_max, q2_min, q2_max) of the link angles (rad); None: none.
        min_energy: lowest energy in the passivity filter's tank (J), checked only where the
            filter is on (without it the tank is an account, not a guarantee).
        stop_penalty: added to the reward of the stopping step, per action step the episode
            had left, as ``-stop_penalty * steps_left``, so that stopping early never pays
            (an assumption of this project: eq. 8 has no terminal term, and is unbounded
            below, so stopping still pays where the rest of an episode would average below
            -stop_penalty per step; 0 turns it off).
    """

    what: ClassVar[str] = "safety"

    enabled: bool = True
    max_force: float = 40.0
    max_speed: float = 0.25
    workspace_margin: float = 0.01
    joint_limits: tuple[float, float, float, float] | None = field(default=None)
    min_energy: float = 0.0
    stop_penalty: float = 10.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"safety enabled must be True or False, got {self.enabled!r}")
        check_number("safety max_force (N)", self.max_force, minimum=1e-9)
        check_number("safety max_speed (m/s)", self.max_speed, minimum=1e-9)
        check_number("safety workspace_margin (m)", self.workspace_margin, minimum=0.0)
        check_number("safety min_energy (J)", self.min_energy, minimum=0.0)
        check_number("safety stop_penalty (reward per step left)", self.stop_penalty, minimum=0.0)
        if self.joint_limits is not None:
            q = self.joint_limits
            if not isinstance(q, list | tuple) or len(q) != 4:
                raise ValueError(
                    f"safety joint_limits must be (q1_min, q1_max, q2_min, q2_max) in rad, got {q!r}"
                )
            for name, value in zip(("q1_min", "q1_max", "q2_min", "q2_max"), q, strict=True):
                check_number(f"safety joint_limits {name} (rad)", value)
            if not (q[0] < q[1] and q[2] < q[3]):
                raise ValueError(f"safety joint_limits need each min below its max, got {tuple(q)!r}")
            object.__setattr__(self, "joint_limits", tuple(float(v) for v in q))

    @classmethod
    def get(cls, value: SafetyLimits | dict[str, Any] | bool | None) -> SafetyLimits:
        """The limits from an env argument: None or True the defaults, False off, a dict its
        fields over the defaults."""
        if isinstance(value, SafetyLimits):
            return value
        if value is None or value is True:
            return cls()
        if value is False:
            return cls(enabled=False)
        if isinstance(value, dict):
            return cls.from_dict(value)
        raise ValueError(
            f"safety must be None, True, False, a dict of SafetyLimits fields or SafetyLimits, got {value!r}"
        )

    def joint_bounds(self) -> tuple[float, float, float, float]:
        """(q1_min, q1_max, q2_min, q2_max) (rad), infinite where there are none."""
        return self.joint_limits or (-math.inf, math.inf, -math.inf, math.inf)

    def threshold(self, code: int, value: float, r_min: float, r_max: float) -> float:
        """The bound that ``value`` crossed under code ``code`` (:func:`first_violation`);
        ``r_min``, ``r_max``: the workspace's radii (m)."""
        name = LIMITS[code - 1][0]
        q = self.joint_bounds()
        if name == "force":
            return self.max_force
        if name == "speed":
            return self.max_speed
        if name == "workspace":
            return r_min if value < r_min else r_max
        if name == "joint_1":
            return q[0] if value < q[0] else q[1]
        if name == "joint_2":
            return q[2] if value < q[2] else q[3]
        return self.min_energy


def first_violation(
    max_force: float,
    max_speed: float,
    r_min: float,
    r_max: float,
    q1_min: float,
    q1_max: float,
    q2_min: float,
    q2_max: float,
    min_energy: float,
    check_energy: bool,
    fx: float,
    fy: float,
    vx: float,
    vy: float,
    px: float,
    py: float,
    q1: float,
    q2: float,
    tank: float,
) -> tuple[int, float]:
    """The first limit crossed (its code, 1 + its index in :data:`LIMITS`) and the value that
    crossed it (force N, speed m/s, radius m, angle rad, energy J); ``(0, 0.0)`` if none.

    Limits (N, m/s, m, rad, J) first, then the true force F_h (N), handle velocity (m/s),
    handle position (m, shoulder at the origin), link angles (rad) and the tank's energy (J).
    """
    force = math.sqrt(fx * fx + fy * fy)
    if force > max_force:
        return 1, force
    speed = math.sqrt(vx * vx + vy * vy)
    if speed > max_speed:
        return 2, speed
    radius = math.sqrt(px * px + py * py)
    if radius < r_min or radius > r_max:
        return 3, radius
    if q1 < q1_min or q1 > q1_max:
        return 4, q1
    if q2 < q2_min or q2 > q2_max:
        return 5, q2
    if check_energy and tank < min_energy:
        return 6, tank
    return NO_VIOLATION, 0.0
