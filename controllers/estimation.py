"""Online identification of the human hand impedance (Zhang et al. 2024, section 2.2.1).

Pure update functions (``rls_update``, ``robust_rls_update``) plus thin stateful classes
(``RecursiveLeastSquares``, ``GrowingLeastSquares``), the hand regressor of eq. 5 and a
state-variable filter that gives consistent filtered position, velocity, acceleration and force.
Plain numpy only. Every array function broadcasts over leading batch dimensions ``...``.

Sign convention (eq. 5 rewritten per axis): ``F = K (x_ref - x) - B xdot - M xddot`` [N], so
``y = F = phi^T theta`` with ``phi = [dx, -xdot(, -xddot)(, 1)]`` and ``theta = [K, B(, M)(, F0)]``
in [N/m, N s/m, kg, N].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.config import FromDict

FloatArray = NDArray[np.float64]
PRESETS = ("paper", "robust")


def forgetting_factor(dt: float, memory_time: float) -> float:
    """Forgetting factor for a sample period ``dt`` [s] and a memory time ``memory_time`` [s].

    Data ``memory_time`` old weigh ``exp(-1)`` (DESIGN.md section 2).
    """
    for name, value in (("dt", dt), ("memory_time", memory_time)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}={value!r} must be finite and > 0 (seconds); pass e.g. 1e-3")
    return math.exp(-dt / memory_time)  # lambda = exp(-dt / T_mem)


def _mv(P: FloatArray, v: FloatArray) -> FloatArray:
    """Batched matrix-vector product ``P v``."""
    return np.einsum("...ij,...j->...i", P, v)


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Batched inner product ``a^T b``."""
    return np.einsum("...i,...i->...", a, b)


def iv_update(
    theta: ArrayLike, P: ArrayLike, phi: ArrayLike, z: ArrayLike, y: ArrayLike, lam: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """One step of recursive instrumental variables with forgetting (Soderstrom & Stoica
    1989, ch. 8; Ljung 1999, eq. 10.52): the recursion of eq. 7 with the instrument ``z`` in
    place of ``phi`` where the gain is formed. ``z = phi`` is eq. 7 (RLS) exactly.

    It solves ``theta(k) = R(k)^-1 r(k)`` with ``R(k) = lam R(k-1) + z phi^T`` and
    ``r(k) = lam r(k-1) + z y`` (``P = R^-1``, not symmetric for ``z != phi``).
    Shapes: theta, phi, z (..., n), P (..., n, n), y (...), lam scalar or (...).
    Returns new ``(theta, P)``; inputs are not modified.
    """
    theta, P, phi, z = (np.asarray(a, dtype=float) for a in (theta, P, phi, z))
    y, lam = np.asarray(y, dtype=float), np.asarray(lam, dtype=float)
    P_z = _mv(P, z)  # P(k-1) z(k)
    K = P_z / (lam + _dot(phi, P_z))[..., None]  # K = P z / (lam + phi^T P z)
    err = y - _dot(phi, theta)  # y(k) - phi^T theta(k-1)
    theta_new = theta + K * err[..., None]  # theta(k) = theta(k-1) + K err
    phi_P = np.einsum("...i,...ij->...j", phi, P)  # phi^T P(k-1)
    KphiP = K[..., :, None] * phi_P[..., None, :]  # K phi^T P(k-1)
    P_new = (P - KphiP) / lam[..., None, None]  # P(k) = (I - K phi^T) P(k-1) / lam
    return theta_new, P_new


def rls_update(
    theta: ArrayLike, P: ArrayLike, phi: ArrayLike, y: ArrayLike, lam: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """One step of (forgetting-factor) RLS, eq. 7 of the paper, exactly:
    ``K = P phi / (lam + phi^T P phi)``, ``theta += K (y - phi^T theta)``,
    ``P = (I - K phi^T) P / lam`` (:func:`iv_update` with ``z = phi``).

    Shapes: theta (..., n), P (..., n, n), phi (..., n), y (...), lam scalar or (...).
    Returns new ``(theta, P)``; inputs are not modified.
    """
    return iv_update(theta, P, phi, phi, y, lam)


def robust_rls_update(
    theta: ArrayLike,
    P: ArrayLike,
    phi: ArrayLike,
    y: ArrayLike,
    lam: ArrayLike,
    *,
    excitation_threshold: float,
    trace_max: float,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    instrument: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Eq. 7 with the safeguards of DESIGN.md section 5 (same shapes as ``rls_update``).

    1. Excitation gate: where ``|phi|^2 < excitation_threshold`` (units of phi squared) theta
       AND P are frozen for that batch element (no update, no 1/lam inflation).
    2. Symmetrise: ``P <- (P + P^T) / 2``.
    3. Trace bound: where ``trace(P) > trace_max``, ``P <- P * trace_max / trace(P)``.
    4. Projection: ``theta <- clip(theta, lower, upper)`` elementwise (None = unbounded).

    With an ``instrument`` z (same shape as phi) the update is :func:`iv_update`, the gate
    reads ``|z|^2`` and step 2 is skipped (P of instrumental variables is not symmetric).
    """
    theta, P, phi = (np.asarray(a, dtype=float) for a in (theta, P, phi))
    z = phi if instrument is None else np.asarray(instrument, dtype=float)
    theta_new, P_new = iv_update(theta, P, phi, z, y, lam)
    if instrument is None:
        P_new = 0.5 * (P_new + np.swapaxes(P_new, -1, -2))  # P = (P + P^T) / 2
    tr = np.trace(P_new, axis1=-2, axis2=-1)  # tr(P)
    scale = np.where(tr > trace_max, trace_max / np.where(tr > 0, tr, 1.0), 1.0)
    P_new = P_new * scale[..., None, None]  # P <- P trace_max / tr(P) if tr(P) > trace_max
    excited = _dot(z, z) >= excitation_threshold  # gate on |phi|^2 (|z|^2 for IV)
    theta_new = np.where(excited[..., None], theta_new, theta)  # frozen where not excited
    P_new = np.where(excited[..., None, None], P_new, P)
    lo = -np.inf if lower is None else np.asarray(lower, dtype=float)
    hi = np.inf if upper is None else np.asarray(upper, dtype=float)
    return np.clip(theta_new, lo, hi), P_new  # theta in [lower, upper]


@dataclass(frozen=True)
class RLSConfig(FromDict):
    """Configuration of ``RecursiveLeastSquares``.

    Attributes:
        lam: forgetting factor lambda in (0, 1] [-]; 1 is plain RLS. Prefer ``from_memory_time``.
        p0: initial covariance ``P(0) = p0 I`` [units of theta^2 / y^2]; large = weak prior.
            A tuple (one per parameter) gives ``P(0) = diag(p0)``: a prior scaled to columns
            of different magnitude.
        preset: ``"paper"`` (eq. 7 exactly) or ``"robust"`` (safeguards of ``robust_rls_update``).
        excitation_threshold: robust gate on ``|phi|^2`` [units of phi^2]; set a few times the
            noise variance of phi (1e-8 ~ (0.1 mm)^2 for the hand regressor in m, m/s).
        trace_max: robust bound on ``trace(P)`` [units of p0]; should be >= n * p0.
        lower, upper: robust elementwise bounds on theta (one per parameter), or None.
    """

    what: ClassVar[str] = "RLSConfig"

    lam: float = 1.0
    p0: float | tuple[float, ...] = 1e4
    preset: str = "paper"
    excitation_threshold: float = 1e-8
    trace_max: float = 1e6
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (0.0 < self.lam <= 1.0):
            raise ValueError(f"lam={self.lam!r} must be in (0, 1]; use forgetting_factor(dt, T)")
        if isinstance(self.p0, list | tuple):
            object.__setattr__(self, "p0", tuple(float(v) for v in self.p0))
        for v in self.p0 if isinstance(self.p0, tuple) else (self.p0,):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"p0={self.p0!r} must be finite and > 0; e.g. 1e4")
        if self.preset not in PRESETS:
            raise ValueError(f"preset={self.preset!r} is unknown; choose one of {PRESETS}")
        if not (self.trace_max > 0 and self.excitation_threshold >= 0):
            raise ValueError(
                f"trace_max={self.trace_max!r} must be > 0 and "
                f"excitation_threshold={self.excitation_threshold!r} must be >= 0"
            )
        for name in ("lower", "upper"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, tuple(float(v) for v in value))

    @classmethod
    def from_memory_time(
        cls, memory_time: float, dt: float, preset: str = "paper", **kwargs: Any
    ) -> RLSConfig:
        """Config with ``lam = exp(-dt / memory_time)`` (both in seconds)."""
        return cls(lam=forgetting_factor(dt, memory_time), preset=preset, **kwargs)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (tuples become lists, JSON-friendly)."""
        out = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}


class Estimator(Protocol):
    """Common interface of the online estimators, so an experiment can swap them."""

    theta: FloatArray
    n_updates: int

    def update(self, phi: ArrayLike, y: ArrayLike, instrument: ArrayLike | None = None) -> FloatArray: ...

    def reset(self, theta0: ArrayLike | None = None) -> None: ...


def _check_sample(
    phi: ArrayLike, y: ArrayLike, batch_shape: tuple[int, ...], n: int
) -> tuple[FloatArray, FloatArray]:
    """Validate one sample; raise ValueError (naming shapes or values) before any mutation."""
    phi_a, y_a = np.asarray(phi, dtype=float), np.asarray(y, dtype=float)
    if phi_a.shape != (*batch_shape, n) or y_a.shape != batch_shape:
        raise ValueError(
            f"phi has shape {phi_a.shape} and y has shape {y_a.shape}; expected phi "
            f"{(*batch_shape, n)} and y {batch_shape} (batch_shape + (n_params,) and batch_shape)"
        )
    if not (np.all(np.isfinite(phi_a)) and np.all(np.isfinite(y_a))):
        raise ValueError(f"non-finite sample phi={phi_a!r}, y={y_a!r}; drop or repair it first")
    return phi_a, y_a


def _initial_theta(theta0: ArrayLike | None, batch_shape: tuple[int, ...], n: int) -> FloatArray:
    """``theta0`` broadcast to ``batch_shape + (n,)`` (zeros when None), as a fresh array."""
    value = np.zeros(n) if theta0 is None else np.asarray(theta0, dtype=float)
    try:
        return np.broadcast_to(value, (*batch_shape, n)).copy()
    except ValueError:
        raise ValueError(
            f"theta0 has shape {value.shape}; expected one broadcastable to {(*batch_shape, n)}"
        ) from None


class RecursiveLeastSquares:
    """Stateful (FF)RLS over ``rls_update`` / ``robust_rls_update``; FFRLS is ``lam < 1``.

    Attributes: ``theta`` (*batch_shape, n), ``P`` (*batch_shape, n, n), ``n_updates`` (number
    of accepted ``update`` calls, gated ones included).
    """

    def __init__(
        self,
        n_params: int,
        config: RLSConfig = RLSConfig(),
        theta0: ArrayLike | None = None,
        batch_shape: tuple[int, ...] = (),
    ) -> None:
        if int(n_params) != n_params or n_params < 1:
            raise ValueError(f"n_params={n_params!r} must be a positive integer")
        for name in ("lower", "upper"):
            bound = getattr(config, name)
            if bound is not None and len(bound) != n_params:
                raise ValueError(f"config.{name}={bound} must have n_params={n_params} entries")
        if isinstance(config.p0, tuple) and len(config.p0) != n_params:
            raise ValueError(f"config.p0={config.p0} must have n_params={n_params} entries")
        self.n_params, self.config, self.batch_shape = int(n_params), config, tuple(batch_shape)
        self.reset(theta0)

    def reset(self, theta0: ArrayLike | None = None) -> None:
        """Restart from ``theta0`` (zeros if None) with ``P = p0 I`` and ``n_updates = 0``."""
        self.theta = _initial_theta(theta0, self.batch_shape, self.n_params)
        eye = np.diag(np.broadcast_to(self.config.p0, (self.n_params,)))  # P(0) = p0 I or diag(p0)
        self.P = np.broadcast_to(eye, (*self.batch_shape, self.n_params, self.n_params)).copy()
        self.n_updates = 0

    def update(
        self, phi: ArrayLike, y: ArrayLike, instrument: ArrayLike | None = None, lam: float | None = None
    ) -> FloatArray:
        """Fold in one sample ``y = phi^T theta`` and return a copy of the new theta.

        With an ``instrument`` z (shape of phi) the step is recursive instrumental
        variables (:func:`iv_update`) instead of least squares. ``lam`` overrides the
        forgetting factor for this sample (a vector observation as scalar updates: the
        first with ``config.lam``, the others with 1, forgets once per sample).
        """
        phi_a, y_a = _check_sample(phi, y, self.batch_shape, self.n_params)
        z = None if instrument is None else _check_sample(instrument, y, self.batch_shape, self.n_params)[0]
        c = self.config
        lam = c.lam if lam is None else lam
        if not 0.0 < lam <= 1.0:
            raise ValueError(f"lam={lam!r} must be in (0, 1]")
        if c.preset == "robust":
            self.theta, self.P = robust_rls_update(
                self.theta,
                self.P,
                phi_a,
                y_a,
                lam,
                excitation_threshold=c.excitation_threshold,
                trace_max=c.trace_max,
                lower=c.lower,
                upper=c.upper,
                instrument=z,
            )
        elif z is None:
            self.theta, self.P = rls_update(self.theta, self.P, phi_a, y_a, lam)
        else:
            self.theta, self.P = iv_update(self.theta, self.P, phi_a, z, y_a, lam)
        self.n_updates += 1
        return self.theta.copy()


def batch_instrumental_variables(
    Phi: ArrayLike,
    Z: ArrayLike,
    Y: ArrayLike,
    lam: float = 1.0,
    p0: float | ArrayLike | None = None,
    theta0: ArrayLike | None = None,
) -> FloatArray:
    """Exponentially weighted IV solution over samples (L, n): ``theta = R^-1 r`` with
    ``R = sum lam^(L-i) z_i phi_i^T (+ lam^L I / p0)`` and ``r = sum lam^(L-i) z_i y_i
    (+ lam^L theta0 / p0)``; what :func:`iv_update` computes recursively from
    ``P(0) = p0 I``, ``theta(0) = theta0`` (``p0=None``: no prior)."""
    Phi, Z, Y = (np.asarray(a, dtype=float) for a in (Phi, Z, Y))
    L, n = Phi.shape
    w = lam ** np.arange(L - 1, -1, -1.0)  # lam^(L-i)
    R = (Z * w[:, None]).T @ Phi
    r = (Z * w[:, None]).T @ Y
    if p0 is not None:
        t0 = np.zeros(n) if theta0 is None else np.asarray(theta0, dtype=float)
        prior = np.diag(1.0 / np.broadcast_to(np.asarray(p0, dtype=float), (n,)))  # P(0)^-1
        R = R + lam**L * prior
        r = r + lam**L * prior @ t0
    return np.linalg.solve(R, r)


def batch_least_squares(Phi: ArrayLike, Y: ArrayLike) -> FloatArray:
    """Ordinary least squares ``argmin |Y - Phi theta|^2`` (minimum-norm), Phi (L, n), Y (L,)."""
    return np.linalg.lstsq(np.asarray(Phi, float), np.asarray(Y, float), rcond=None)[0]


class GrowingLeastSquares:
    """The paper's "LS" as an online method: the OLS solution over ALL samples seen so far.

    Accumulates ``A = sum phi phi^T`` and ``b = sum phi y`` (O(n^2) per step) and returns the
    minimum-norm solution ``theta = pinv(A) b``, which equals ``lstsq`` on the stacked data
    (also while rank deficient). Before the first sample ``theta = theta0``.
    """

    def __init__(
        self, n_params: int, theta0: ArrayLike | None = None, batch_shape: tuple[int, ...] = ()
    ) -> None:
        if int(n_params) != n_params or n_params < 1:
            raise ValueError(f"n_params={n_params!r} must be a positive integer")
        self.n_params, self.batch_shape = int(n_params), tuple(batch_shape)
        self.reset(theta0)

    def reset(self, theta0: ArrayLike | None = None) -> None:
        """Forget all data; ``theta = theta0`` (zeros if None), ``n_updates = 0``."""
        self.theta = _initial_theta(theta0, self.batch_shape, self.n_params)
        self.A = np.zeros((*self.batch_shape, self.n_params, self.n_params))
        self.b = np.zeros((*self.batch_shape, self.n_params))
        self.n_updates = 0

    def update(self, phi: ArrayLike, y: ArrayLike, instrument: ArrayLike | None = None) -> FloatArray:
        """Fold in one sample and return a copy of the least-squares theta."""
        if instrument is not None:
            raise ValueError("GrowingLeastSquares takes no instrument; use kind='rls' or 'robust' for IV")
        phi_a, y_a = _check_sample(phi, y, self.batch_shape, self.n_params)
        self.A = self.A + phi_a[..., :, None] * phi_a[..., None, :]  # A += phi phi^T
        self.b = self.b + phi_a * y_a[..., None]  # b += phi y
        pinv = cast(FloatArray, np.linalg.pinv(self.A, hermitian=True))
        self.theta = _mv(pinv, self.b)  # theta = A^+ b
        self.n_updates += 1
        return self.theta.copy()


def make_estimator(
    kind: str,
    n_params: int,
    *,
    lam: float | None = None,
    memory_time: float | None = None,
    dt: float | None = None,
    theta0: ArrayLike | None = None,
    batch_shape: tuple[int, ...] = (),
    **config_kwargs: Any,
) -> Estimator:
    """Build ``"ls"`` | ``"rls"`` (lam = 1) | ``"ffrls"`` | ``"robust"`` (FFRLS + safeguards).

    For ``"ffrls"``/``"robust"`` give ``lam`` or ``memory_time`` and ``dt`` [s];
    ``config_kwargs`` go to ``RLSConfig`` (p0, excitation_threshold, trace_max, lower, upper).
    """
    if kind == "ls":
        return GrowingLeastSquares(n_params, theta0, batch_shape)
    if kind not in ("rls", "ffrls", "robust"):
        raise ValueError(f"kind={kind!r} is unknown; choose 'ls', 'rls', 'ffrls' or 'robust'")
    if kind == "rls":
        lam = 1.0
    elif memory_time is not None and dt is not None:
        lam = forgetting_factor(dt, memory_time)
    elif lam is None:
        raise ValueError(f"kind={kind!r} needs lam=... or memory_time=... and dt=... (seconds)")
    preset = "robust" if kind == "robust" else "paper"
    config = RLSConfig(lam=lam, preset=preset, **config_kwargs)
    return RecursiveLeastSquares(n_params, config, theta0, batch_shape)


def hand_regressor(
    position_error: ArrayLike,
    velocity: ArrayLike,
    acceleration: ArrayLike | None = None,
    offset: bool = False,
) -> FloatArray:
    """Regressor of eq. 5, ``F = K dx - B xdot - M xddot (+ F0)`` with ``dx = x_ref - x``.

    Inputs [m], [m/s], [m/s^2] broadcast together to shape (...); returns phi (..., n) with
    ``phi = [dx, -xdot(, -xddot)(, 1)]`` so that ``F = phi^T [K, B(, M)(, F0)]``.
    """
    cols = [np.asarray(position_error, float), -np.asarray(velocity, float)]
    if acceleration is not None:
        cols.append(-np.asarray(acceleration, float))
    cols = list(np.broadcast_arrays(*cols))
    if offset:
        cols.append(np.ones_like(cols[0]))
    return np.stack(cols, axis=-1)


def _expm(M: FloatArray) -> FloatArray:
    """Matrix exponential of a small matrix: scaling and squaring with a 20-term Taylor series."""
    norm = float(np.linalg.norm(M, 1))
    s = max(0, int(np.ceil(np.log2(max(norm, 1e-300) / 0.5))))
    A = M / 2.0**s
    E, term = np.eye(len(M)), np.eye(len(M))
    for k in range(1, 21):
        term = term @ A / k  # A^k / k!
        E = E + term
    for _ in range(s):
        E = E @ E  # e^M = (e^(M / 2^s))^(2^s)
    return E


class StateVariableFilter:
    """Causal critically damped 3rd-order state-variable filter ``H(s) = w^3 / (s + w)^3``.

    States ``z = [u_f, du_f, ddu_f]`` (filtered signal and its first two derivatives, in units
    of u, u/s, u/s^2). ``cutoff_hz`` is the -3 dB frequency of H, so the pole frequency is
    ``w = 2 pi cutoff_hz / sqrt(2^(1/3) - 1)``. Discretised exactly for an input that is linear
    between samples (first-order hold): ``z(k+1) = Ad z(k) + G0 u(k) + G1 (u(k+1) - u(k)) / dt``,
    from ``expm`` of the augmented continuous system. Hence unit DC gain, exact ramp slope
    in steady state, and samples equal to the continuous filter's for piecewise linear input.
    Apply the SAME filter (same cutoff, dt) to position and force for a consistent regression.
    """

    def __init__(self, cutoff_hz: float, dt: float, batch_shape: tuple[int, ...] = ()) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt={dt!r} must be finite and > 0 (seconds)")
        if not (0 < cutoff_hz < 0.5 / dt):
            raise ValueError(f"cutoff_hz={cutoff_hz!r} must be in (0, Nyquist={0.5 / dt} Hz)")
        self.cutoff_hz, self.dt, self.batch_shape = cutoff_hz, dt, tuple(batch_shape)
        w = 2 * math.pi * cutoff_hz / math.sqrt(2 ** (1 / 3) - 1)  # pole frequency [rad/s]
        M = np.zeros((5, 5))  # augmented state [z, u, du/dt]
        M[0, 1] = M[1, 2] = 1.0  # d(u_f)/dt = du_f, d(du_f)/dt = ddu_f
        # d(ddu_f)/dt = w^3 (u - u_f) - 3 w^2 du_f - 3 w ddu_f
        M[2, :4] = [-(w**3), -3 * w**2, -3 * w, w**3]
        M[3, 4] = 1.0  # du/dt = constant slope over the sample (first-order hold)
        E = _expm(M * dt)
        self.Ad, self.G0, self.G1 = E[:3, :3], E[:3, 3], E[:3, 4]
        self.z: FloatArray | None = None
        self.u_prev: FloatArray | None = None

    def reset(self, u0: ArrayLike = 0.0) -> None:
        """Start at rest at ``u0`` (broadcast to batch_shape): ``z = [u0, 0, 0]``, no transient."""
        u = np.broadcast_to(np.asarray(u0, dtype=float), self.batch_shape).copy()
        self.z = np.stack([u, np.zeros_like(u), np.zeros_like(u)], axis=-1)
        self.u_prev = u

    def update(self, u: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Feed the new sample ``u`` (batch_shape); return ``(u_f, du_f, ddu_f)``.

        The first call after construction (without ``reset``) starts at rest at ``u``.
        """
        u_a = np.asarray(u, dtype=float)
        if u_a.shape != self.batch_shape:
            raise ValueError(f"u has shape {u_a.shape}; expected batch_shape {self.batch_shape}")
        if self.z is None or self.u_prev is None:
            self.reset(u_a)
        assert self.z is not None and self.u_prev is not None
        slope = (u_a - self.u_prev) / self.dt  # first-order hold slope [u/s]
        z = _mv(self.Ad, self.z) + self.u_prev[..., None] * self.G0 + slope[..., None] * self.G1
        self.z, self.u_prev = z, u_a.copy()
        return z[..., 0].copy(), z[..., 1].copy(), z[..., 2].copy()


def highpass_coefficients(cutoff_hz: float, dt: float) -> tuple[float, float, float, float, float]:
    """2nd-order Butterworth high-pass by the bilinear transform with pre-warping:
    ``(b0, b1, b2, a1, a2)`` of ``y = b0 u + b1 u(-1) + b2 u(-2) - a1 y(-1) - a2 y(-2)``."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r} must be finite and > 0 (seconds)")
    if not (0 < cutoff_hz < 0.5 / dt):
        raise ValueError(f"highpass cutoff_hz={cutoff_hz!r} must be in (0, Nyquist={0.5 / dt} Hz)")
    c = 1.0 / math.tan(math.pi * cutoff_hz * dt)  # pre-warped bilinear constant
    r2 = math.sqrt(2.0)  # Butterworth: s^2 + sqrt(2) s + 1
    norm = c * c + r2 * c + 1.0
    b0 = c * c / norm
    return b0, -2.0 * b0, b0, 2.0 * (1.0 - c * c) / norm, (c * c - r2 * c + 1.0) / norm


class HighPassFilter:
    """Causal 2nd-order Butterworth high-pass (:func:`highpass_coefficients`), transposed
    direct form II, batched over ``batch_shape``. Unit gain above the cut-off, zero at DC:
    it removes what is slow (the movement, the person's intent and effort) from a signal."""

    def __init__(self, cutoff_hz: float, dt: float, batch_shape: tuple[int, ...] = ()) -> None:
        self.coefficients = highpass_coefficients(cutoff_hz, dt)
        self.cutoff_hz, self.dt, self.batch_shape = cutoff_hz, dt, tuple(batch_shape)
        self.s = np.zeros((*self.batch_shape, 2))

    def reset(self, u0: ArrayLike = 0.0) -> None:
        """At rest on a constant input ``u0``: the output is 0 and stays 0 while u = u0."""
        b0, b1, b2, a1, a2 = self.coefficients
        u = np.broadcast_to(np.asarray(u0, dtype=float), self.batch_shape)
        self.s = np.stack([(b1 + b2) * u, b2 * u], axis=-1)  # s1 = (b1 + b2) u0, s2 = b2 u0

    def update(self, u: ArrayLike) -> FloatArray:
        """Feed ``u`` (batch_shape); return the high-passed sample."""
        b0, b1, b2, a1, a2 = self.coefficients
        u_a = np.asarray(u, dtype=float)
        y = b0 * u_a + self.s[..., 0]  # y = b0 u + s1
        s1 = b1 * u_a - a1 * y + self.s[..., 1]  # s1 = b1 u - a1 y + s2
        s2 = b2 * u_a - a2 * y  # s2 = b2 u - a2 y
        self.s = np.stack([s1, s2], axis=-1)
        return y
