"""Safe stiffness changes for the admittance filter (plain numpy).

A policy that flips K_r between 10 and 400 N/m can inject energy: raising the stiffness
of a displaced virtual spring adds 1/2 dK dx^2 of potential energy from nowhere.

:class:`StiffnessRateLimiter` applies the bound of Kronander & Billard (IEEE T-RO 32(5):1298,
2016): for M dx'' + B dx' + K dx = 0 with D = B/M, the system is stable if K > 0,
alpha < lambda_min(D) and K' + alpha D' - 2 alpha K <= 0 (with constant D). Lowering K is
always allowed; raising it is bounded by K_{k+1} <= K_k exp(2 alpha dt).

It also keeps an energy tank (Ferraguti, Secchi & Fantuzzi, ICRA 2013) as a diagnostic
and a second guard: the tank is filled by the energy the admittance damping B_r dissipates
(B_r |dx'|^2 dt) and drained by the energy a stiffness rise injects (1/2 dK dx^2, per
axis); a rise the tank cannot pay for is cut to what it can. The tank level (J) is the
*energy margin* the environment reports in ``info["energy_margin"]``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class StiffnessRateLimiter:
    """Rate-bound and energy-tank filter on a commanded stiffness (N/m).

    Args:
        mass: M_r (kg) of the admittance.
        damping: B_r (N s/m) of the admittance.
        dt: control period (s).
        alpha_fraction: alpha as a fraction of B_r / M_r (must be < 1 for the strict bound).
        tank_initial: initial tank energy (J).
        tank_max: tank capacity (J); dissipated energy beyond it is not stored.
    """

    def __init__(
        self,
        mass: float,
        damping: float,
        dt: float,
        alpha_fraction: float = 0.9,
        tank_initial: float = 0.05,
        tank_max: float = 0.5,
    ) -> None:
        if not (0 < alpha_fraction < 1):
            raise ValueError(f"alpha_fraction must be in (0, 1), got {alpha_fraction!r}")
        if not (mass > 0 and damping >= 0 and dt > 0):
            raise ValueError(f"need mass > 0, damping >= 0, dt > 0; got {mass}, {damping}, {dt}")
        self.alpha = alpha_fraction * damping / mass  # alpha < lambda_min(D) = B_r / M_r (1/s)
        self.growth = math.exp(2.0 * self.alpha * dt)  # K_{k+1} <= K_k exp(2 alpha dt)
        self.damping, self.dt = float(damping), float(dt)
        self.tank_initial, self.tank_max = float(tank_initial), float(tank_max)
        self.reset(np.zeros(2))

    def reset(self, stiffness: ArrayLike) -> None:
        """Start from the stiffness in force, shape (..., 2), and a tank at its initial level."""
        self.stiffness = np.array(stiffness, dtype=float)
        self.tank = np.full(self.stiffness.shape[:-1], self.tank_initial)

    def __call__(
        self, requested: ArrayLike, dx: ArrayLike, dv: ArrayLike, passivity_filter: bool = True
    ) -> Array:
        """The stiffness (N/m) to apply this control step, given the request and the
        admittance state dx (m), dv (m/s) before the step; all of shape (..., 2) for a batch.

        With ``passivity_filter=False`` the request passes unchanged and the tank only keeps
        account: it goes negative when the stiffness changes inject more energy than the
        damping has dissipated (the margin a policy without the filter used up).
        """
        req = np.asarray(requested, dtype=float)
        dx2 = np.asarray(dx, dtype=float) ** 2
        dv2 = np.asarray(dv, dtype=float) ** 2
        # fill: energy dissipated by the admittance damping, B_r |dx'|^2 dt
        self.tank = np.minimum(
            self.tank + self.damping * (dv2[..., 0] + dv2[..., 1]) * self.dt, self.tank_max
        )
        # rate bound; decreases pass
        k = np.minimum(req, self.stiffness * self.growth) if passivity_filter else req
        rise = np.maximum(k - self.stiffness, 0.0)
        cost = 0.5 * rise * dx2  # drain: 1/2 dK dx^2 injected by each rise
        total = cost[..., 0] + cost[..., 1]
        if passivity_filter:  # pay what the tank can, scaling the rises
            budget = np.maximum(self.tank, 0.0)
            short = total > budget
            if np.any(short):
                scale = np.where(short, budget / np.where(short, total, 1.0), 1.0)
                # cut the rises only; an axis whose request falls keeps its decrease
                k = np.where(short[..., None], np.minimum(k, self.stiffness) + rise * scale[..., None], k)
                total = np.where(short, budget, total)
        self.tank = self.tank - total
        self.stiffness = np.array(k, dtype=float)
        return self.stiffness.copy()
