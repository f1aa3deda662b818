"""Kinematics of the two-link planar arm (paper eqs. 1-4).

Angles in rad, lengths and positions in m. Every function broadcasts over leading
dimensions, so the same code serves one arm or a batch of arms: ``q`` has shape
``(..., 2)`` and a position ``p`` has shape ``(..., 2)``.

``q = (q1, q2)``: q1 is the shoulder angle from the x-axis, q2 the elbow angle
relative to link 1. ``elbow=+1`` selects q2 > 0 (elbow "down" for a right-handed
frame with the arm reaching along +x), ``elbow=-1`` selects q2 < 0.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def forward_kinematics(q: ArrayLike, l1: float, l2: float) -> Array:
    """Handle position (m) for joint angles ``q`` (rad), eqs. (1)-(2)."""
    q = np.asarray(q, dtype=float)
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    x = l1 * np.cos(q1) + l2 * np.cos(q12)  # eq. (1)
    y = l1 * np.sin(q1) + l2 * np.sin(q12)  # eq. (2)
    return np.stack([x, y], axis=-1)


def jacobian(q: ArrayLike, l1: float, l2: float) -> Array:
    """Jacobian d(x, y)/d(q1, q2) in m/rad, shape ``(..., 2, 2)``."""
    q = np.asarray(q, dtype=float)
    s1, c1 = np.sin(q[..., 0]), np.cos(q[..., 0])
    s12, c12 = np.sin(q[..., 0] + q[..., 1]), np.cos(q[..., 0] + q[..., 1])
    row_x = np.stack([-l1 * s1 - l2 * s12, -l2 * s12], axis=-1)
    row_y = np.stack([l1 * c1 + l2 * c12, l2 * c12], axis=-1)
    return np.stack([row_x, row_y], axis=-2)


def reachable_annulus(l1: float, l2: float) -> tuple[float, float]:
    """Inner and outer radius (m) of the workspace of the arm."""
    return abs(l1 - l2), l1 + l2


def clamp_to_annulus(p: ArrayLike, r_min: float, r_max: float) -> Array:
    """Scale each point (m), shape (..., 2), radially into r_min <= |p| <= r_max.

    Points already inside are returned unchanged (their scale is exactly r / r = 1).
    """
    p = np.asarray(p, dtype=float)
    r = np.hypot(p[..., 0], p[..., 1])
    return p * (np.clip(r, r_min, r_max) / np.maximum(r, 1e-12))[..., None]


def inverse_kinematics(p: ArrayLike, l1: float, l2: float, elbow: int = 1) -> Array:
    """Joint angles (rad) that put the handle at ``p`` (m), eqs. (3)-(4).

    Args:
        p: target position(s), shape ``(..., 2)``.
        l1, l2: link lengths (m).
        elbow: +1 for the q2 >= 0 branch, -1 for q2 <= 0 (the sign in eq. 4).

    Raises:
        ValueError: if any target lies outside the reachable annulus
            ``|l1 - l2| <= |p| <= l1 + l2``, naming the point and the annulus.
    """
    if elbow not in (1, -1):
        raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    p = np.asarray(p, dtype=float)
    _check_reachable(p, l1, l2)
    x, y = p[..., 0], p[..., 1]
    c2 = (x**2 + y**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    q2 = elbow * np.arccos(np.clip(c2, -1.0, 1.0))  # eq. (4), law of cosines
    s2, c2 = np.sin(q2), np.cos(q2)
    k1, k2 = l1 + l2 * c2, l2 * s2
    q1 = np.arctan2(-k2 * x + k1 * y, k1 * x + k2 * y)  # eq. (3)
    return np.stack([q1, q2], axis=-1)


def _check_reachable(p: Array, l1: float, l2: float, tol: float = 1e-12) -> None:
    """Raise ``ValueError`` naming the first unreachable or non-finite target."""
    r_in, r_out = reachable_annulus(l1, l2)
    r = np.hypot(p[..., 0], p[..., 1])
    bad = ~np.isfinite(r) | (r > r_out + tol) | (r < r_in - tol)
    if np.any(bad):
        first = np.unravel_index(int(np.argmax(bad)), bad.shape) if bad.ndim else ()
        point, radius = p[first], float(r[first])
        raise ValueError(
            f"target {np.round(point, 6).tolist()} m (radius {radius:.4f} m) is not reachable: "
            f"the arm reaches radii in [{r_in:.4f}, {r_out:.4f}] m; "
            "move the target into that annulus"
        )
