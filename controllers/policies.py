"""Stiffness policies behind one interface (plain numpy, no Gymnasium import).

Every policy maps the environment's observation (:mod:`controllers.observation`) to an
action in [-1, 1]^2 that the environment maps linearly onto [k_min, k_max]:

    policy.reset(seed=None)
    action = policy.act(obs)                         # obs (19,) -> action (2,) float32
    actions, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)

``predict`` is stable-baselines3's ``PolicyPredictor`` signature and accepts batched
observations (n, 19), so ``stable_baselines3.common.evaluation.evaluate_policy`` takes any
of these policies as it takes a trained model.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.observation import OBS_FIELDS, OBS_SIZE
from controllers.stiffness import optimal_stiffness, paper_stiffness, stiffness_to_action

Action = NDArray[np.float32]


class Policy(Protocol):
    """What every stiffness policy provides."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, obs: ArrayLike) -> Action: ...

    def predict(
        self, observation: ArrayLike, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Action, Any]: ...


def env_attr(env: Any, name: str) -> Any:
    """Attribute ``name`` of the stiffness environment behind ``env``: a
    :class:`rehab_env.env.RehabArmEnv`, a Gymnasium wrapper of one, a Gymnasium ``VectorEnv``
    or a stable-baselines3 ``VecEnv`` (its first arm; the arms share these settings)."""
    base = getattr(env, "unwrapped", env)  # through Gymnasium's (vector) wrappers and VecNormalize
    if hasattr(base, "get_attr"):  # SB3 VecEnv (list) and Gymnasium VectorEnv (tuple)
        return base.get_attr(name)[0]
    return getattr(base, name)


class StiffnessPolicy:
    """Base class: stiffness in N/m -> action, batched ``predict``.

    Subclasses implement :meth:`stiffness` on observations of shape (..., 19).

    Args:
        k_min, k_max: the environment's stiffness range (N/m).
    """

    privileged = False  #: True if the policy reads ground truth the robot cannot measure

    def __init__(self, k_min: float = 10.0, k_max: float = 400.0) -> None:
        if not (np.isfinite(k_min) and np.isfinite(k_max) and 0 <= k_min < k_max):
            raise ValueError(f"need 0 <= k_min < k_max (N/m), got k_min={k_min!r}, k_max={k_max!r}")
        self.k_min, self.k_max = float(k_min), float(k_max)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (seed for stochastic policies)."""
        self.rng = np.random.default_rng(seed)

    def stiffness(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        """Robot stiffness K_r (N/m), shape (..., 2), for observations (..., 19)."""
        raise NotImplementedError

    def act(self, obs: ArrayLike) -> Action:
        """Action in [-1, 1] for one observation (19,) or a batch (n, 19)."""
        o = np.asarray(obs, dtype=float)
        if o.shape[-1] != OBS_SIZE:
            raise ValueError(
                f"observation must have {OBS_SIZE} entries in its last axis (RehabArm-v0's layout), got "
                f"shape {o.shape}; the analytic policies read v0's fields: run them in RehabArm-v0 or "
                "RehabArmEnv(observation='v0') (the physics is the same)"
            )
        k = np.clip(self.stiffness(o), self.k_min, self.k_max)
        return stiffness_to_action(k, self.k_min, self.k_max).astype(np.float32)

    def predict(
        self, observation: ArrayLike, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Action, Any]:
        """stable-baselines3's ``predict``: batched or single observations; no state."""
        return self.act(observation), state


class ConstantStiffness(StiffnessPolicy):
    """The paper's baseline: a constant K_r (N/m), scalar or per axis."""

    def __init__(self, k: ArrayLike = 100.0, k_min: float = 10.0, k_max: float = 400.0) -> None:
        super().__init__(k_min, k_max)
        self.k = np.broadcast_to(np.asarray(k, dtype=float), (2,)).copy()
        if np.any(~np.isfinite(self.k)) or np.any(self.k < self.k_min) or np.any(self.k > self.k_max):
            raise ValueError(
                f"constant stiffness {self.k} N/m must lie in [k_min, k_max] = [{self.k_min}, {self.k_max}]"
            )

    @classmethod
    def from_env(cls, env: Any, k: ArrayLike = 100.0) -> ConstantStiffness:
        """K_r = ``k`` (N/m) within the range of ``env`` (any form :func:`env_attr` reads)."""
        return cls(k, env_attr(env, "k_min"), env_attr(env, "k_max"))

    def stiffness(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.broadcast_to(self.k, obs.shape[:-1] + (2,)).copy()


class PaperAdaptive(StiffnessPolicy):
    """The paper's adaptive law: eq. 15 from the online estimates K_h_hat, B_h_hat and the
    robot's admittance damping B_r, clamped by eq. 16.

    Args:
        power_reward_weight, error_cost_weight: a1 (1/W) and a2 (1/m) of eq. 8.
        robot_damping: B_r (N s/m).
        k_min, k_max: clamp of eq. 16 (N/m).
        nonpositive: what an estimate K_h_hat <= 0 gives, see
            :func:`controllers.stiffness.optimal_stiffness` (``"literal"`` or ``"k_max"``).
        length_scale: the length unit eq. 8 and eq. 15 are read in, units per metre (1: SI,
            the paper's symbols as the env uses them; 1000: the millimetre reading).
    """

    def __init__(
        self,
        power_reward_weight: float = 10.0,
        error_cost_weight: float = 2.0,
        robot_damping: float = 50.0,
        k_min: float = 10.0,
        k_max: float = 400.0,
        nonpositive: str = "literal",
        length_scale: float = 1.0,
    ) -> None:
        super().__init__(k_min, k_max)
        self.power_reward_weight, self.error_cost_weight = (
            float(power_reward_weight),
            float(error_cost_weight),
        )
        self.robot_damping = float(robot_damping)
        self.nonpositive, self.length_scale = nonpositive, float(length_scale)
        optimal_stiffness(1.0, 1.0, 1.0, 1.0, 1.0, nonpositive, self.length_scale)  # validates both

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> PaperAdaptive:
        """Read eq. 8's weights, B_r, k_min, k_max from the environment (a RehabArmEnv, a
        wrapper of one, a Gymnasium VectorEnv or an SB3 VecEnv: :func:`env_attr`)."""
        names = ("power_reward_weight", "error_cost_weight", "admittance_damping", "k_min", "k_max")
        return cls(*(env_attr(env, name) for name in names), **kwargs)

    def law(self, k_h: NDArray[np.float64], b_h: NDArray[np.float64]) -> NDArray[np.float64]:
        """Eq. 15-16 for human stiffness ``k_h`` (N/m) and damping ``b_h`` (N s/m)."""
        return paper_stiffness(
            k_h,
            b_h,
            self.robot_damping,
            self.power_reward_weight,
            self.error_cost_weight,
            self.k_min,
            self.k_max,
            self.nonpositive,
            self.length_scale,
        )

    def stiffness(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.law(
            obs[..., OBS_FIELDS["estimated_stiffness"]], obs[..., OBS_FIELDS["estimated_damping"]]
        )


class Oracle(PaperAdaptive):
    """Eq. 15-16 from the TRUE K_h, B_h of the simulated person: privileged, an upper
    reference for the paper's law, not a controller a robot could run.

    Args:
        env: the environment, read each step: a single env or a wrapper of one
            (``env.unwrapped.true_impedance()``), a stable-baselines3 ``VecEnv``
            (``env_method``) or a Gymnasium ``VectorEnv`` (``call``), one row per arm.
    """

    privileged = True

    def __init__(self, env: Any, **kwargs: Any) -> None:
        base = PaperAdaptive.from_env(env)
        super().__init__(
            base.power_reward_weight,
            base.error_cost_weight,
            base.robot_damping,
            base.k_min,
            base.k_max,
            **kwargs,
        )
        self.env = env

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> Oracle:
        """The oracle of ``env``: the same as ``Oracle(env, **kwargs)`` (it reads the
        environment every step, so it keeps ``env``; the law's ``from_env`` would not)."""
        return cls(env, **kwargs)

    def _truth(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        base = getattr(self.env, "unwrapped", self.env)
        if hasattr(base, "env_method"):  # SB3 VecEnv: one row per arm
            pairs = base.env_method("true_impedance")
        elif hasattr(base, "call"):  # Gymnasium VectorEnv
            pairs = base.call("true_impedance")
        else:
            return base.true_impedance()
        return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])

    def stiffness(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        k = self.law(*self._truth())  # the true K_h > 0: the nonpositive rule never applies
        return np.broadcast_to(k, obs.shape[:-1] + (2,)).copy()


class IdentifyThenCommit(StiffnessPolicy):
    """Identify-then-commit: watch the person for the first ``watch`` seconds at one
    stiffness, decide whether they lead or lag, then hold one constant for the rest of the
    episode. Not privileged: it reads only the measured force, velocity, error and phase.

    The rule, per episode (every constant is this project's assumption, stated with its reason):

    1. Watch, 0 <= t < ``watch`` (t = phase x ``duration``, s): K_r = ``watch_stiffness``,
       by default the geometric mean (K_min K_max)^(1/2) (63 N/m for 10-400 N/m), the middle
       of the range on the log scale stiffness acts on (the quasi-static error of eq. 14 goes
       as 1 / (K_r + K_h)), so the watch costs about as much whichever way the decision goes.
       It adds no probe. Meanwhile it averages the person's measured power P = F_h . V (W;
       F_h the interaction force on the robot, V the handle velocity; positive when the person
       pushes the handle along its motion) and, as a diagnostic only, the tracking error along
       the plan's direction, e . v_d / |v_d| (m; positive when the handle is behind the plan).
    2. Commit at the first observation with t >= ``watch``, from the mean power P_bar:
       P_bar > 0 (the person leads: does net positive work) -> K_min; P_bar <= 0 (the person
       lags or resists: the robot does the work) -> K_max. The threshold is 0 W because the
       sign of the work is what tells a leading person from a carried one; it is not tuned.
       The reasoning is a clinician's reading of eq. 8, r = a1 F_h . V - ||a2 e||^2: for a
       person who does positive work, a soft robot lets their force move the handle and the a1
       term rewards it; for one who does not, a stiff robot keeps a2's error small. It is an
       intuition, not an optimum: measured (default env, seed 0), it picks the worse of K_min
       and K_max for both profile_from_participation(0.0) (K_max: mean reward -1.199 against
       K_min's -0.172) and (1.0) (K_min: +0.022 against K_max's +0.290), because eq. 8's a1
       term charges a carried person's damping (F_h . V < 0 grows with K_r) and pays an
       active one for pushing against a stiff robot.
    3. Hold that stiffness, on both axes, until the episode ends. ``reset()`` (or a phase that
       goes back, a new episode) clears the decision.

    Batched observations (n, 19) keep one decision per row (one per arm of a vector env);
    ``predict``'s ``episode_start`` clears the rows it marks. It does not yet carry a
    decision across the trials of a session (issue 24 allows it; not done).

    Args:
        duration: the task's duration T (s), to read t from the observation's phase t/T.
        watch: how long to watch (s), 0 < watch < duration; default 1.0 s ("the first
            second or so", issue 24).
        k_min, k_max: the environment's stiffness range (N/m).
        watch_stiffness: K_r while watching (N/m), in [k_min, k_max]; default (K_min K_max)^(1/2).
    """

    #: observations this close below ``watch`` (s) already count as past it: well above the
    #: float32 rounding of phase x T (~1e-6 s for T = 10 s), well below one action period.
    TIME_TOLERANCE = 1e-4

    def __init__(
        self,
        duration: float,
        watch: float = 1.0,
        k_min: float = 10.0,
        k_max: float = 400.0,
        watch_stiffness: float | None = None,
    ) -> None:
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"the task's duration must be > 0 s, got {duration!r}")
        if not (np.isfinite(watch) and 0 < watch < duration):
            raise ValueError(f"watch time must lie in (0, {duration}) s (the task's duration), got {watch!r}")
        self.duration, self.watch = float(duration), float(watch)
        k_watch = float(np.sqrt(k_min * k_max)) if watch_stiffness is None else float(watch_stiffness)
        if not (np.isfinite(k_watch) and k_min <= k_watch <= k_max):
            raise ValueError(
                f"watch stiffness {k_watch!r} N/m must lie in [k_min, k_max] = [{k_min}, {k_max}]"
            )
        self.watch_stiffness = k_watch
        self._rows: tuple[int, ...] | None = None
        super().__init__(k_min, k_max)  # calls reset()

    @classmethod
    def from_env(
        cls, env: Any, watch: float = 1.0, watch_stiffness: float | None = None
    ) -> IdentifyThenCommit:
        """The policy for ``env`` (any form :func:`env_attr` reads): its task's duration and range."""
        duration = env_attr(env, "task").total_time
        return cls(duration, watch, env_attr(env, "k_min"), env_attr(env, "k_max"), watch_stiffness)

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: forget the watch sums and the decision of every row."""
        super().reset(seed)
        self._rows = None

    def _start(self, shape: tuple[int, ...]) -> None:
        self._rows = shape
        self._power_sum = np.zeros(shape)  # sum of F_h . V over the watch samples (W)
        self._lag_sum = np.zeros(shape)  # sum of e . v_d / |v_d| (m)
        self._samples = np.zeros(shape)
        self._committed = np.full(shape, np.nan)  # N/m once decided, NaN while watching
        self._last_time = np.full(shape, -np.inf)

    def _clear(self, rows: NDArray[np.bool_]) -> None:
        for table in (self._power_sum, self._lag_sum, self._samples):
            table[rows] = 0.0
        self._committed[rows] = np.nan
        self._last_time[rows] = -np.inf

    @property
    def watch_power(self) -> NDArray[np.float64]:
        """Mean F_h . V over each row's watch so far (W); NaN before any sample."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self._power_sum / self._samples

    @property
    def watch_lag(self) -> NDArray[np.float64]:
        """Mean tracking error along the plan over each row's watch so far (m; > 0: behind)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self._lag_sum / self._samples

    @property
    def decision(self) -> NDArray[np.float64]:
        """Each row's committed stiffness (N/m), NaN while it still watches."""
        return self._committed.copy()

    def stiffness(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        shape = obs.shape[:-1]
        if self._rows != shape:
            self._start(shape)
        t = np.asarray(obs[..., OBS_FIELDS["phase"]][..., 0] * self.duration)  # s, shape (...)
        self._clear(t < self._last_time)  # the phase went back: a new episode on that row
        self._last_time = np.array(t, dtype=float)
        watching = np.isnan(self._committed) & (t < self.watch - self.TIME_TOLERANCE)
        force, velocity = obs[..., OBS_FIELDS["interaction_force"]], obs[..., OBS_FIELDS["velocity"]]
        v_d = obs[..., OBS_FIELDS["desired_velocity"]]
        speed = np.linalg.norm(v_d, axis=-1)
        along = np.einsum("...i,...i->...", obs[..., OBS_FIELDS["tracking_error"]], v_d)
        with np.errstate(invalid="ignore", divide="ignore"):
            lag = np.where(speed > 0, along / speed, 0.0)
        power = np.einsum("...i,...i->...", force, velocity)
        self._power_sum += np.where(watching, power, 0.0)
        self._lag_sum += np.where(watching, lag, 0.0)
        self._samples += watching
        deciding = np.isnan(self._committed) & ~watching
        leads = self.watch_power > 0.0  # NaN (no sample) compares False: K_max, the safe side
        chosen = np.where(leads, self.k_min, self.k_max)
        self._committed = np.asarray(np.where(deciding, chosen, self._committed))
        k = np.where(np.isnan(self._committed), self.watch_stiffness, self._committed)
        return np.repeat(k[..., None], 2, axis=-1)

    def predict(
        self, observation: ArrayLike, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Action, Any]:
        """stable-baselines3's ``predict``; the rows ``episode_start`` marks start afresh."""
        o = np.asarray(observation, dtype=float)
        if episode_start is not None and self._rows == o.shape[:-1]:
            self._clear(np.broadcast_to(np.asarray(episode_start, dtype=bool), o.shape[:-1]))
        return self.act(o), state
