"""Online identification of the hand's stiffness and damping from the robot's sensors.

Per Cartesian axis, eq. (9) of the paper: ``F = K (x_ref - x) - B x'``. The position
error ``e = x_ref - x`` and the force are passed through the SAME state-variable filter
(:class:`~controllers.estimation.StateVariableFilter`), which also yields the filtered
velocity; the regression ``F_f = K e_f - B x'_f`` is then consistent (both sides see the
same filter lag). The filtered velocity is ``x'_f = x_ref'_f - e'_f``, the filtered
acceleration ``x''_f = x_ref''_f - e''_f``.

``x_ref`` is what the person's spring pulls toward as far as the robot knows: the plan
X_d in the adaptive controller (eq. 9), the band's rest point in the elastic-band test.

Identification in closed loop (preset ``"closed_loop"``)
--------------------------------------------------------
The person's force at the handle is, per axis (eq. 5 with the handle's own mass)::

    F = K (X_d - x) - B x' - M x'' + d,      d = K (x_h - X_d) + f_effort

where ``x_h`` is the person's intended position and ``f_effort`` their effort, neither of
which the robot can measure. Least squares on ``[e, -x', (-x'')]`` treats ``d`` as noise, but
under admittance control ``e = X_d - x`` is the robot's response to ``F``, hence to ``d``:
the regressor is correlated with the "noise" and the estimate converges to the robot's
own compliance (K_hat ~ -K_r when the person pushes). A constant-force column removes a
constant ``d``, not one that follows the person's intent (one who leads the plan).

The ``closed_loop`` estimator removes the correlation instead of modelling ``d``:

1. the robot adds a known multisine ``p(t)`` to its reference (:mod:`controllers.probe`),
   in a band (0.6-1.4 Hz) above the movement and well below the arm's 2.7 Hz link mode,
   gated: scaled down near the shoulder and faded out (the estimator frozen meanwhile) when
   the handle is fast or the force high, so that it cannot drive the shoulder's servo into
   saturation (issue 22; the band was 0.8-2 Hz, ungated, before);
2. every signal of the regression (``F``, ``e``, ``x'``, ``x''``) and the probe's own
   ``[-p, -p', -p'']`` (the regressor a motion ``x = p`` would give) pass the same
   state-variable filter and the same high-pass ``H`` (2nd-order Butterworth, 0.4 Hz). A
   linear filter applied to both sides keeps the equation: ``H F = (H phi)^T theta + H d``;
3. ``theta = [K, B, M]`` by recursive instrumental variables with forgetting,
   ``z = H [-p, -p', -p'']`` the instrument
   (:func:`~controllers.estimation.iv_update`): ``theta = (sum z phi^T)^-1 sum z F``.

Why it is unbiased: ``sum z F = (sum z phi^T) theta + sum z Hd + sum z Hn`` (sums weighted
by the forgetting factor). The probe is drawn by the controller (seeded) and the person does
not react to it, so ``z`` is independent of the person's intent and effort ``d`` and of the
sensor noise ``n`` (which enters ``phi`` and ``F``: errors in variables, the other bias of
least squares here); the last two sums are zero in expectation, and ``theta_hat`` is
unbiased up to the prior. With forgetting it is a finite-memory estimator (about 2 s of
data): its variance does not vanish, it falls with the memory and the probe's power. The
probe moves the handle, so ``z`` is correlated with ``phi`` (``sum z phi^T`` is invertible)
whatever the person does. The high-pass does not remove the bias (the instrument does); it
removes the slow part of ``d`` (kN/m times cm of lead: tens of N) whose chance correlation
with ``z`` over a few seconds would otherwise dominate the variance.

Assumptions and limits: (a) the person's impedance is linear and time-invariant over the
memory time (2 s; slow fatigue is followed with a lag, a step within about that time);
(b) the person's intent, effort and reflexes are independent of the probe in its band (a
reflex that follows the probe is part of the impedance being measured); (c) the impedance is
diagonal in x, y: the two axes' probes are orthogonal over a full period (10 s), not over
the 2 s memory (over 2 s windows their correlation is about 0.2, up to 0.6), so a
cross-coupled stiffness leaks between axes: on rotated stiffness ellipses ``closed_loop``
misses the diagonal itself by tens of per cent (``results/closed_loop_identification_full*``);
``closed_loop_full`` (below) estimates the coupling; (d) the hand mass is in
the regressor: at the probe's frequencies ``M w^2`` is 20-120 N/m for M = 1.6 kg, so omitting
it biases K_hat by that much (docs/identification.md shows it with the sensor noise off); (e) in a band of
0.6-1.4 Hz the K and M columns are nearly collinear (``p`` and ``p''`` correlate at about
-0.9); they are told apart only by the spread of ``w^2`` across the band, and an error in
M_hat leaks into K_hat as about ``-w^2 dM``, which matters most for soft people (K_h of
30 N/m against ``M w^2`` of 100 N/m); (f) the prior: ``P(0) = diag(1e4, 1e2, 1)`` about
``theta = 0`` is scaled to the columns' magnitudes and keeps the recursion from blowing up
in the first second (an unscaled prior does, docs/identification.md), at the price of a pull toward zero
that fades as ``exp(-t / 2 s)`` relative to the data: strongest where the probe moves the
hand least (a stiff person, K_h = 1000 N/m, against a soft robot). The price of the whole
method is the probe itself: a few mm of deliberate tracking error and the power the
person's damping absorbs from it (reported beside every result).

The full 2x2 impedance (preset ``"closed_loop_full"``)
------------------------------------------------------
A person's end-point stiffness is a symmetric matrix (an ellipse: Mussa-Ivaldi, Hogan &
Bizzi 1985), not a pair of axis values. Per axis a (b the other)::

    F_a = K_aa e_a + K_ab e_b - B_aa x'_a - B_ab x'_b - M_a x''_a + d_a

``closed_loop_full`` is ``closed_loop`` with the other axis's ``[e_b, -x'_b]`` in the regressor
and the other axis's probe ``[-p_b, -p'_b]`` in the instrument (``coupled``), and one estimator
for both axes (``joint``): ``theta_j = [K_xx, B_xx, M_x, K_yy, B_yy, M_y, K_xy, B_xy]`` with the
off-diagonal shared, ``K_xy = K_yx`` and ``B_xy = B_yx`` (the person's K and B are symmetric).
Each sample is two scalar IV updates, axis x's equation with the forgetting factor and axis
y's with 1, so the sample is forgotten once (:meth:`HandImpedanceIdentifier.update`). Per
axis the estimate reads ``[K_aa, B_aa, M_a, K_ab, B_ab]`` (:attr:`HandImpedanceIdentifier.theta`):
columns 0 and 1 keep their meaning for the observation, the off-diagonal comes last, and
:func:`estimated_matrix` gives the symmetric matrices (the env's
``info["estimated_stiffness_matrix"]``). The argument of consistency is unchanged: both
axes' probes are the controller's, independent of ``d``, and each moves its own axis (the
robot's admittance is diagonal), so ``sum z phi^T`` stays invertible. What it costs: eight
parameters from the same 2 s of data instead of three per axis, so a larger variance (the
90th percentile over time and the worst seed show it), and the other axis's columns bring
the axes' 2 s-window probe correlation into each regression. A per-axis variant without the
shared off-diagonal (``joint`` off: K_xy and K_yx estimated apart, their mean reported) is a
setting of the identifier. The joint form was chosen on the probe-choice seeds (100-102,
disjoint from the table's): on the 48 rotated-ellipse cells it met 20 % of K's matrix norm as
often at the worst seed (36 of 48 both) and more often at the median seed on the worst axis
(35 against 32) and at the 90th percentile over time (8 against 1), the joint estimate using
both axes' equations for the shared entries.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.estimation import (
    Estimator,
    HighPassFilter,
    RecursiveLeastSquares,
    StateVariableFilter,
    hand_regressor,
    make_estimator,
)
from controllers.probe import ProbeConfig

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
    # eq. 9 plus the hand's inertia and a constant force (effort): the cheap fixes, no probe
    "FFRLS-mass-offset": {
        "kind": "robust",
        "memory_time": 1.0,
        "excitation_threshold": 1e-8,
        "trace_max": 1e5,
        "lower": (0.0, 0.0, 0.0, -np.inf),
        "upper": (5000.0, 500.0, 20.0, np.inf),
        "with_mass": True,
        "offset": True,
    },
    # consistent in closed loop: probe + high-pass + recursive IV on [K, B, M] (module docstring)
    "closed_loop": {
        "kind": "robust",
        "memory_time": 2.0,
        # P(0) scaled to the columns' magnitudes (e ~ mm, x' ~ cm/s, x'' ~ dm/s^2 at the probe);
        # its pull toward 0 fades as exp(-t / 2 s) (module docstring, (f))
        "p0": (1e4, 1e2, 1.0),
        "excitation_threshold": 1e-10,  # on |z|^2 (mixed units): gates only a probe that is off
        "trace_max": 1e5,
        "lower": (0.0, 0.0, 0.0),
        "upper": (5000.0, 500.0, 20.0),
        "with_mass": True,
        "instrument": "probe",
        "highpass_hz": 0.4,
        "probe": {"amplitude": 0.002, "f_low": 0.6, "f_high": 1.4, "gated": True},
    },
    # the full 2x2 K and B: closed_loop with the other axis's [e, -x'] columns and the other
    # axis's probe in the instrument (module docstring, "The full 2x2 impedance")
    "closed_loop_full": {
        "kind": "robust",
        "memory_time": 2.0,
        # the off-diagonal columns have the diagonal ones' magnitudes (e, x' of the other axis)
        "p0": (1e4, 1e2, 1.0, 1e4, 1e2),
        "excitation_threshold": 1e-10,
        "trace_max": 1e5,
        # K_aa, B_aa, M >= 0; the off-diagonal K_ab, B_ab of either sign, as large as the diagonal's bound
        "lower": (0.0, 0.0, 0.0, -5000.0, -500.0),
        "upper": (5000.0, 500.0, 20.0, 5000.0, 500.0),
        "with_mass": True,
        "coupled": True,
        "joint": True,
        "instrument": "probe",
        "highpass_hz": 0.4,
        "probe": {"amplitude": 0.002, "f_low": 0.6, "f_high": 1.4, "gated": True},
    },
}
#: Keys of an ESTIMATORS entry that configure the identifier rather than the estimator.
IDENTIFIER_KEYS = ("with_mass", "offset", "coupled", "joint", "instrument", "highpass_hz", "probe", "theta0")


def estimator_probe(estimator: str | dict) -> ProbeConfig:
    """The probe an estimator preset asks for (amplitude 0: none)."""
    if isinstance(estimator, str) and estimator not in ESTIMATORS:
        raise ValueError(f"estimator {estimator!r} is unknown; choose one of {sorted(ESTIMATORS)}")
    spec = ESTIMATORS[estimator] if isinstance(estimator, str) else estimator
    return ProbeConfig.from_dict(spec["probe"]) if "probe" in spec else ProbeConfig(amplitude=0.0)


class HandImpedanceIdentifier:
    """Filters the sensors and updates one estimator of ``theta = [K, B(, M)(, F0)(, K_ab, B_ab)]``
    per axis ``a`` (``b`` the other axis).

    Args:
        estimator: a name of :data:`ESTIMATORS` (``LS``, ``RLS``, ``FFRLS``,
            ``FFRLS-robust``, ``FFRLS-mass-offset``, ``closed_loop``, ``closed_loop_full``) or
            keyword arguments for :func:`~controllers.estimation.make_estimator` plus the
            identifier keys (``with_mass``, ``offset``, ``coupled``, ``joint``, ``instrument``,
            ``highpass_hz``, ``probe``).
        dt: sample period (s) of the identification (the control period).
        cutoff_hz: -3 dB cut-off of the state-variable filter (Hz).
        theta0: initial estimate (the preset's ``theta0``, else zeros), ``[K, B(, M)(, F0)]``;
            with ``p0`` it is the prior's mean.
        with_mass: also estimate the hand mass M (kg) from the filtered acceleration,
            ``F = K e - B x' - M x''`` (eq. 5 with its inertia term); None: the preset's.
        offset: also estimate a constant force F0 (N), e.g. an active effort; None: the preset's.
        coupled: also estimate the off-diagonal K_ab (N/m) and B_ab (N s/m) of the full 2x2
            impedance, from the other axis's ``[e_b, -x'_b]`` (the last two columns); None:
            the preset's. The preset key ``joint`` (with ``coupled``) estimates both axes with
            one estimator whose off-diagonal is shared, K_xy = K_yx and B_xy = B_yx
            (:attr:`joint_index`); each sample is then two scalar updates, x's with the
            forgetting factor, y's with 1.
        batch_shape: leading dimensions for N arms at once (signals of shape (..., 2)).

    A preset with ``instrument="probe"`` needs the probe p (m) that the robot added to its
    reference in every :meth:`update`; ``highpass_hz`` high-passes every signal of the
    regression (and the instrument) with :class:`~controllers.estimation.HighPassFilter`.
    """

    def __init__(
        self,
        estimator: str | dict,
        dt: float,
        cutoff_hz: float = 5.0,
        theta0: ArrayLike | None = None,
        with_mass: bool | None = None,
        offset: bool | None = None,
        batch_shape: tuple[int, ...] = (),
        coupled: bool | None = None,
    ) -> None:
        spec = dict(ESTIMATORS[estimator]) if isinstance(estimator, str) else dict(estimator)
        kind = spec.pop("kind")
        ident = {key: spec.pop(key) for key in IDENTIFIER_KEYS if key in spec}
        if spec.get("memory_time") is not None:
            spec["dt"] = dt
        self.with_mass = bool(ident.get("with_mass", False) if with_mass is None else with_mass)
        self.offset = bool(ident.get("offset", False) if offset is None else offset)
        self.coupled = bool(ident.get("coupled", False) if coupled is None else coupled)
        self.joint = bool(ident.get("joint", False))
        if self.joint and (not self.coupled or kind == "ls"):
            raise ValueError("joint=True shares the off-diagonal: it needs coupled=True and kind 'rls', "
                             "'ffrls' or 'robust'")  # fmt: skip
        self.instrumental = ident.get("instrument") is not None
        if ident.get("instrument") not in (None, "probe"):
            raise ValueError(f"instrument={ident['instrument']!r} is unknown; the only instrument is 'probe'")
        self.highpass_hz = ident.get("highpass_hz")
        if self.highpass_hz is not None and self.offset:
            raise ValueError(
                "a high-passed regression has no constant column: use offset=False with highpass_hz"
            )
        if self.instrumental and (self.offset or kind == "ls"):
            raise ValueError(
                "the probe instrument needs kind 'rls', 'ffrls' or 'robust' and no offset column"
            )
        # ident["probe"] configures the environment's probe (estimator_probe), not the identifier
        self.shape = tuple(batch_shape) + (2,)  # (..., axis)
        n = 2 + self.with_mass + self.offset + 2 * self.coupled
        self.n_params = n
        if isinstance(spec.get("p0"), list | tuple):
            spec["p0"] = tuple(spec["p0"])
        for bound in ("lower", "upper"):  # presets give bounds for [K, B]; extra columns are free
            if spec.get(bound) is not None and len(spec[bound]) < n:
                spec[bound] = tuple(spec[bound]) + ((-np.inf if bound == "lower" else np.inf),) * (
                    n - len(spec[bound])
                )
            elif spec.get(bound) is not None and len(spec[bound]) > n:
                names = ", ".join(self.parameter_names())
                raise ValueError(
                    f"{bound}={spec[bound]} has {len(spec[bound])} entries for {n} parameters "
                    f"[{names}]; give at most {n}"
                )
        self.dt = dt
        theta0 = ident.get("theta0") if theta0 is None else theta0
        self.theta0 = np.zeros(n) if theta0 is None else np.asarray(theta0, dtype=float)
        if self.theta0.shape != (n,):
            raise ValueError(f"theta0 must have {n} entries for this regressor, got {self.theta0.shape}")
        # joint: theta_j = [own x columns, own y columns, K_xy, B_xy]; axis a's column c is
        # theta_j[joint_index[a, c]]
        q = n - 2 * self.coupled  # each axis's own columns
        own = np.arange(q)
        self.joint_index = np.array([np.r_[a * q + own, 2 * q, 2 * q + 1] if self.joint else np.arange(n)
                                     for a in range(2)])  # fmt: skip
        self.n_estimated = 2 * q + 2 if self.joint else n
        for key in ("p0", "lower", "upper"):  # per-axis settings into the joint layout
            if self.joint and isinstance(spec.get(key), tuple):
                spec[key] = tuple(self._to_joint(np.asarray(spec[key], dtype=float)))
        self.estimator: Estimator = make_estimator(
            kind, self.n_estimated, theta0=self._theta_init(), batch_shape=self._estimator_shape(), **spec
        )
        self.error_filter = StateVariableFilter(cutoff_hz, dt, batch_shape=self.shape)
        self.ref_filter = StateVariableFilter(cutoff_hz, dt, batch_shape=self.shape)
        self.force_filter = StateVariableFilter(cutoff_hz, dt, batch_shape=self.shape)
        self.probe_filter = StateVariableFilter(cutoff_hz, dt, batch_shape=self.shape)
        # one high-pass per regression signal: [F, phi_0..phi_n-1, z_0..z_n-1]
        self.highpass = (
            None
            if self.highpass_hz is None
            else HighPassFilter(self.highpass_hz, dt, batch_shape=self.shape + (1 + 2 * n,))
        )
        self.velocity = np.zeros(self.shape)

    def parameter_names(self) -> tuple[str, ...]:
        """The columns of theta per axis a: ``K, B(, M)(, F0)(, K_ab, B_ab)``."""
        names = ("K", "B") + ("M",) * self.with_mass + ("F0",) * self.offset
        return names + ("K_ab", "B_ab") * self.coupled

    def _to_joint(self, per_axis: Array) -> Array:
        """A per-axis vector (n,) in the joint layout (n_estimated,): both axes the same."""
        out = np.empty(self.n_estimated)
        for a in range(2):
            out[self.joint_index[a]] = per_axis
        return out

    def _estimator_shape(self) -> tuple[int, ...]:
        """The estimator's batch shape: one per axis, or one for both axes when joint."""
        return self.shape[:-1] if self.joint else self.shape

    def _theta_init(self) -> Array:
        theta0 = self._to_joint(self.theta0) if self.joint else self.theta0
        return np.broadcast_to(theta0, self._estimator_shape() + theta0.shape).copy()

    def reset(self, x_ref: ArrayLike, x: ArrayLike, force: ArrayLike, probe: ArrayLike = 0.0) -> None:
        """Start the filters at rest on the current signals and the estimate at theta0."""
        x_ref, x = np.asarray(x_ref, dtype=float), np.asarray(x, dtype=float)
        force = np.asarray(force, dtype=float)
        p = np.broadcast_to(np.asarray(probe, dtype=float), self.shape)
        self.error_filter.reset(x_ref - x)
        self.ref_filter.reset(x_ref)
        self.force_filter.reset(force)
        self.probe_filter.reset(p)
        if self.highpass is not None:  # at rest: signals as the filters above hold them
            zero = np.zeros(self.shape)
            rest = [force, *self._columns(x_ref - x, zero, zero), *self._columns(-p, zero, zero)]
            self.highpass.reset(np.stack(rest, axis=-1))
        self.estimator.reset(self._theta_init())
        self.velocity = np.zeros(self.shape)

    def _columns(self, position_error: Array, velocity: Array, acceleration: Array) -> list[Array]:
        """The regressor's columns ``[e, -x'(, -x'')(, 1)(, e_b, -x'_b)]`` as a list (each of
        self.shape; ``e_b``, ``x'_b`` the other axis's, the last axis reversed)."""
        phi = hand_regressor(position_error, velocity, acceleration if self.with_mass else None, self.offset)
        cols = [phi[..., c] for c in range(phi.shape[-1])]
        if self.coupled:  # F_a = ... + K_ab e_b - B_ab x'_b: the other axis's columns
            cols += [phi[..., ::-1, 0], phi[..., ::-1, 1]]
        return cols

    def update(self, x_ref: ArrayLike, x: ArrayLike, force: ArrayLike, probe: ArrayLike = 0.0) -> Array:
        """Feed one sample (m, m, N per axis; ``probe``: the probe p the robot added to its
        reference for this sample, m); returns the estimate, shape (2 axes, n params).

        A non-finite or wrongly shaped sample raises ``ValueError`` before any filter or
        estimator state changes.
        """
        x_ref, x = np.asarray(x_ref, dtype=float), np.asarray(x, dtype=float)
        force = np.asarray(force, dtype=float)
        p = np.broadcast_to(np.asarray(probe, dtype=float), self.shape)
        for name, v in (("x_ref", x_ref), ("x", x), ("force", force), ("probe", p)):
            if v.shape != self.shape or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be finite with shape {self.shape}, got {v!r}; sample skipped")
        e_f, de_f, dde_f = self.error_filter.update(x_ref - x)
        _, dref_f, ddref_f = self.ref_filter.update(x_ref)
        f_f, _, _ = self.force_filter.update(force)
        p_f, dp_f, ddp_f = self.probe_filter.update(p)
        self.velocity = dref_f - de_f  # filtered handle velocity x'_f (m/s)
        accel = ddref_f - dde_f  # filtered acceleration x''_f (m/s^2)
        cols = self._columns(e_f, self.velocity, accel)  # [e_f, -x'_f(, -x''_f)(, 1)(, e_b,f, -x'_b,f)]
        inst = self._columns(
            -p_f, dp_f, ddp_f
        )  # [-p_f, -p'_f(, -p''_f)(, -p_b,f, -p'_b,f)]: the probe's regressor
        y = f_f
        if self.highpass is not None:  # the same high-pass on every signal of the regression
            out = self.highpass.update(np.stack([f_f, *cols, *inst], axis=-1))
            y, cols, inst = (
                out[..., 0],
                [out[..., 1 + c] for c in range(self.n_params)],
                [out[..., 1 + self.n_params + c] for c in range(self.n_params)],
            )
        phi = np.stack(cols, axis=-1)
        z = np.stack(inst, axis=-1) if self.instrumental else None
        if not self.joint:
            return self.estimator.update(phi, y, z)
        estimator = cast(RecursiveLeastSquares, self.estimator)  # joint excludes LS
        for a in range(2):  # axis x's equation (forgetting once per sample), then axis y's
            phi_j, z_j = np.zeros(self.shape[:-1] + (self.n_estimated,)), None
            phi_j[..., self.joint_index[a]] = phi[..., a, :]
            if z is not None:
                z_j = np.zeros_like(phi_j)
                z_j[..., self.joint_index[a]] = z[..., a, :]
            estimator.update(phi_j, y[..., a], z_j, lam=None if a == 0 else 1.0)
        return self.theta

    def estimator_settings(self) -> dict[str, Any]:
        """The estimator's settings as plain values (what the compiled chain needs): ``kind``
        (``ls``, ``rls`` for eq. 7 / IV, ``robust``), ``lam``, ``p0``, ``excitation_threshold``,
        ``trace_max``, ``lower``, ``upper`` (the last three per parameter, length n), ``theta0``,
        the estimator's own layout (n = n_estimated: both axes' parameters when joint)."""
        n = self.n_estimated
        theta0 = self._to_joint(self.theta0) if self.joint else self.theta0
        config = getattr(self.estimator, "config", None)
        if config is None:  # GrowingLeastSquares
            free = np.full(n, np.inf)
            return {"kind": "ls", "lam": 1.0, "p0": np.ones(n), "excitation_threshold": 0.0,
                    "trace_max": np.inf, "lower": -free, "upper": free, "theta0": theta0}  # fmt: skip
        return {
            "kind": "robust" if config.preset == "robust" else "rls",
            "lam": config.lam,
            "p0": np.broadcast_to(np.asarray(config.p0, dtype=float), (n,)).copy(),
            "excitation_threshold": config.excitation_threshold,
            "trace_max": config.trace_max,
            "lower": np.full(n, -np.inf) if config.lower is None else np.asarray(config.lower, dtype=float),
            "upper": np.full(n, np.inf) if config.upper is None else np.asarray(config.upper, dtype=float),
            "theta0": theta0,
        }

    @property
    def theta(self) -> Array:
        """Current estimate, shape (..., 2 axes, [K (N/m), B (N s/m)(, M (kg))(, F0 (N))(, K_ab
        (N/m), B_ab (N s/m))])."""
        theta = np.asarray(self.estimator.theta)
        return theta[..., self.joint_index] if self.joint else theta.copy()  # per axis, as a copy

    @property
    def coupling(self) -> Array:
        """The off-diagonal estimates ``[K_ab (N/m), B_ab (N s/m)]`` per axis a, shape (..., 2, 2);
        zeros for a diagonal identifier."""
        theta = self.theta
        return theta[..., -2:].copy() if self.coupled else np.zeros(theta.shape[:-1] + (2,))

    def matrices(self) -> tuple[Array, Array]:
        """The estimated K (N/m) and B (N s/m) as symmetric 2x2 matrices, (..., 2, 2) each
        (:func:`estimated_matrix`)."""
        theta, coupling = self.theta, self.coupling
        return estimated_matrix(theta[..., 0], coupling[..., 0]), estimated_matrix(
            theta[..., 1], coupling[..., 1]
        )


def estimated_matrix(diagonal: ArrayLike, off_diagonal: ArrayLike) -> Array:
    """A symmetric 2x2 estimate from the per-axis diagonal ``(X_xx, X_yy)`` and the per-axis
    off-diagonal ``(X_xy, X_yx)`` estimates, shapes (..., 2): ``[[X_xx, s], [s, X_yy]]`` with
    ``s = (X_xy + X_yx) / 2``, the symmetric matrix nearest the unsymmetrised estimate (in the
    Frobenius norm). The person's K and B are symmetric (a conservative force field), so the
    two axes' regressions estimate the same entry; their mean halves its variance."""
    d, o = np.asarray(diagonal, dtype=float), np.asarray(off_diagonal, dtype=float)
    s = 0.5 * (o[..., 0] + o[..., 1])
    return np.stack([np.stack([d[..., 0], s], axis=-1), np.stack([s, d[..., 1]], axis=-1)], axis=-2)
