"""Online identification of the hand's stiffness and damping from the robot's sensors.

Per Cartesian axis, eq. (9) of the paper: ``F = K (x_ref - x) - B x'``. The position
error ``e = x_ref - x`` and the force are passed through the SAME state-variable filter
(:class:`~controllers.estimation.StateVariableFilter`), which also yields the filtered
velocity; the regression ``F_f = K e_f - B x'_f`` is then consistent (both sides see the
same filter lag). The filtered velocity is ``x'_f = x_ref'_f - e'_f``.

``x_ref`` is what the person's spring pulls toward as far as the robot knows: the plan
X_d in the adaptive controller (eq. 9), the band's rest point in the elastic-band test.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.estimation import (
    Estimator,
    StateVariableFilter,
    hand_regressor,
    make_estimator,
)

Array = NDArray[np.float64]

#: Estimator names used throughout the experiments, with their constructor arguments.
ESTIMATORS: dict[str, dict] = {
    "LS": {"kind": "ls"},
    "RLS": {"kind": "rls"},
    "FFRLS": {"kind": "ffrls", "lam": 0.95},
    # lambda = 0.95 per 1 ms sample (memory 19.5 ms), run at any rate via its memory time:
    # what the paper's lambda would mean if its samples came at 1 kHz (DESIGN.md section 2).
    "FFRLS-20ms": {"kind": "ffrls", "memory_time": -1e-3 / math.log(0.95)},
    "FFRLS-robust": {
        "kind": "robust",
        "memory_time": 1.0,
        "excitation_threshold": 1e-8,
        "trace_max": 1e5,
        "lower": (0.0, 0.0),
        "upper": (5000.0, 500.0),
    },
}


class HandImpedanceIdentifier:
    """Filters the sensors and updates one estimator of ``theta = [K, B]`` per axis.

    Args:
        estimator: a name of :data:`ESTIMATORS` (``LS``, ``RLS``, ``FFRLS``,
            ``FFRLS-robust``) or keyword arguments for
            :func:`~controllers.estimation.make_estimator`.
        dt: sample period (s) of the identification (the control period).
        cutoff_hz: -3 dB cut-off of the state-variable filter (Hz).
        theta0: initial estimate (zeros by default), ``[K, B(, M)(, F0)]``.
        with_mass: also estimate the hand mass M (kg) from the filtered acceleration,
            ``F = K e - B x' - M x''`` (eq. 5 with its inertia term).
        offset: also estimate a constant force F0 (N), e.g. an active effort.
        batch_shape: leading dimensions for N arms at once (signals of shape (..., 2)).
    """

    def __init__(
        self,
        estimator: str | dict,
        dt: float,
        cutoff_hz: float = 5.0,
        theta0: ArrayLike | None = None,
        with_mass: bool = False,
        offset: bool = False,
        batch_shape: tuple[int, ...] = (),
    ) -> None:
        spec = dict(ESTIMATORS[estimator]) if isinstance(estimator, str) else dict(estimator)
        kind = spec.pop("kind")
        if spec.get("memory_time") is not None:
            spec["dt"] = dt
        self.with_mass, self.offset = bool(with_mass), bool(offset)
        self.shape = tuple(batch_shape) + (2,)  # (..., axis)
        n = 2 + self.with_mass + self.offset
        for bound in ("lower", "upper"):  # presets give bounds for [K, B]; extra columns are free
            if spec.get(bound) is not None and len(spec[bound]) < n:
                spec[bound] = tuple(spec[bound]) + ((-np.inf if bound == "lower" else np.inf),) * (
                    n - len(spec[bound])
                )
        self.dt = dt
        self.theta0 = np.zeros(n) if theta0 is None else np.asarray(theta0, dtype=float)
        if self.theta0.shape != (n,):
            raise ValueError(f"theta0 must have {n} entries for this regressor, got {self.theta0.shape}")
        self.estimator: Estimator = make_estimator(
            kind, n, theta0=self._theta_init(), batch_shape=self.shape, **spec
        )
        self.error_filter = StateVariableFilter(cutoff_hz, dt, batch_shape=self.shape)
        self.ref_filter = StateVariableFilter(cutoff_hz, dt, batch_shape=self.shape)
        self.force_filter = StateVariableFilter(cutoff_hz, dt, batch_shape=self.shape)
        self.velocity = np.zeros(self.shape)

    def _theta_init(self) -> Array:
        return np.broadcast_to(self.theta0, self.shape + self.theta0.shape).copy()

    def reset(self, x_ref: ArrayLike, x: ArrayLike, force: ArrayLike) -> None:
        """Start the filters at rest on the current signals and the estimate at theta0."""
        x_ref, x = np.asarray(x_ref, dtype=float), np.asarray(x, dtype=float)
        self.error_filter.reset(x_ref - x)
        self.ref_filter.reset(x_ref)
        self.force_filter.reset(np.asarray(force, dtype=float))
        self.estimator.reset(self._theta_init())
        self.velocity = np.zeros(self.shape)

    def update(self, x_ref: ArrayLike, x: ArrayLike, force: ArrayLike) -> Array:
        """Feed one sample (m, m, N per axis); returns the estimate, shape (2 axes, [K, B]).

        A non-finite or wrongly shaped sample raises ``ValueError`` before any filter or
        estimator state changes.
        """
        x_ref, x = np.asarray(x_ref, dtype=float), np.asarray(x, dtype=float)
        force = np.asarray(force, dtype=float)
        for name, v in (("x_ref", x_ref), ("x", x), ("force", force)):
            if v.shape != self.shape or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be finite with shape {self.shape}, got {v!r}; sample skipped")
        e_f, de_f, dde_f = self.error_filter.update(x_ref - x)
        _, dref_f, ddref_f = self.ref_filter.update(x_ref)
        f_f, _, _ = self.force_filter.update(force)
        self.velocity = dref_f - de_f  # filtered handle velocity x'_f (m/s)
        accel = ddref_f - dde_f if self.with_mass else None  # filtered acceleration x''_f (m/s^2)
        phi = hand_regressor(e_f, self.velocity, accel, offset=self.offset)  # [e_f, -x'_f(, -x''_f)(, 1)]
        return self.estimator.update(phi, f_f)

    @property
    def theta(self) -> Array:
        """Current estimate, shape (2 axes, [K (N/m), B (N s/m)(, M (kg))(, F0 (N))])."""
        return np.asarray(self.estimator.theta).copy()
