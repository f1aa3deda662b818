"""The robot's impedance (admittance) filter of the paper's Fig. 3 (plain numpy).

    M_r dx'' + B_r dx' + K_r dx = F_h,    X_r = X_d + dx

per Cartesian axis, with M_r (kg), B_r (N s/m), K_r (N/m), F_h (N, the person's force on
the handle) and dx (m) the correction of the reference trajectory. Discretised by
implicit Euler at the control period dt::

    v' = (M v + dt (F - K x)) / (M + B dt + K dt^2),   x' = x + dt v'

which is unconditionally stable and never adds energy for any K_r >= 0, B_r >= 0, so a
stiffness that jumps between k_min and k_max cannot make the filter itself unstable
(the physical loop is another matter: see issue 5's passivity filter). Broadcasts over
leading batch dimensions: states have shape (..., 2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def admittance_step(
    dx: Array,
    dv: Array,
    force: ArrayLike,
    stiffness: ArrayLike,
    mass: ArrayLike,
    damping: ArrayLike,
    dt: float,
) -> tuple[Array, Array]:
    """One implicit-Euler step of M dv/dt + B v + K x = F; returns new ``(dx, dv)``."""
    f, k = np.asarray(force, dtype=float), np.asarray(stiffness, dtype=float)
    m, b = np.asarray(mass, dtype=float), np.asarray(damping, dtype=float)
    dv_new = (m * dv + dt * (f - k * dx)) / (m + b * dt + k * dt * dt)
    return dx + dt * dv_new, dv_new


class AdmittanceFilter:
    """Stateful admittance filter; ``step(force, stiffness)`` returns the correction dx (m).

    Args:
        mass: M_r per axis (kg), > 0.
        damping: B_r per axis (N s/m), >= 0.
        dt: control period (s).
        batch_shape: leading dimensions for N arms at once.
    """

    def __init__(
        self, mass: ArrayLike, damping: ArrayLike, dt: float, batch_shape: tuple[int, ...] = ()
    ) -> None:
        self.mass = np.broadcast_to(np.asarray(mass, dtype=float), (2,)).copy()
        self.damping = np.broadcast_to(np.asarray(damping, dtype=float), (2,)).copy()
        if not np.all(np.isfinite(self.mass)) or np.any(self.mass <= 0):
            raise ValueError(f"admittance mass M_r must be > 0 kg, got {self.mass}")
        if not np.all(np.isfinite(self.damping)) or np.any(self.damping < 0):
            raise ValueError(f"admittance damping B_r must be >= 0 N s/m, got {self.damping}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.dt, self.batch_shape = float(dt), tuple(batch_shape)
        self.reset()

    def reset(self) -> None:
        """Zero correction and rate."""
        self.dx = np.zeros(self.batch_shape + (2,))
        self.dv = np.zeros(self.batch_shape + (2,))

    def step(self, force: ArrayLike, stiffness: ArrayLike) -> Array:
        """Advance one control period under ``force`` (N) with robot stiffness K_r (N/m)."""
        k = np.asarray(stiffness, dtype=float)
        if not np.all(np.isfinite(k)) or np.any(k < 0):
            raise ValueError(f"robot stiffness K_r must be finite and >= 0 N/m, got {k}")
        self.dx, self.dv = admittance_step(self.dx, self.dv, force, k, self.mass, self.damping, self.dt)
        return self.dx.copy()
