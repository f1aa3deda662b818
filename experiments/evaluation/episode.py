"""One episode in pictures: a policy, a person, its per-step table, a figure and a video.

:func:`run` runs one episode of a policy named as in :mod:`agents.registry` (``constant:K``,
``adaptive[:ESTIMATOR]``, ``adaptive_kmax[:ESTIMATOR]``, ``oracle``, ``model:PATH``) with one
person and writes, into a directory:

* ``episode.csv``: :func:`~experiments.evaluation.episodes.run_policy_episode`'s table, one row per
  environment step, SI units (their list is in the ``episode.meta.json`` sidecar, key
  ``config.units``); ``time`` is the end of the step (s);
* ``episode.png``: over time (s), the robot stiffness K_r, the online estimate K_hat_h and the
  person's true K_h (N/m, x and y); the handle force (N); the tracking error X_d - x (mm); the
  two terms of eq. 8 and their sum, and the error term alone, enlarged;
* ``episode.mp4`` (``video=True``): the arm from the MJCF's ``top`` camera, one frame at reset
  and one after every step, played at ``render_fps`` = 1 / action period frames per second,
  so the video's time is the simulation's (frame k shows the arm at k action periods; the
  video lasts one frame longer than the episode). The person's force on the handle is a red
  arrow from the handle, ``force_scale`` m per N (default
  :data:`FORCE_SCALE`, 5 cm per N); a green dot marks the plan X_d.

The person (``human``) is ``None`` or ``"default"`` (the environment's default, participation
1.0), a held-out person's id from ``experiments/data/heldout_humans.json`` (e.g.
``in_distribution-00``, ``ood_effort_drop-03``) or its index in that file, ``participation:P``
(:func:`~rehab_env.human.profile_from_participation`, P in [0, 1]), the path of a JSON file
holding a profile dict (or a held-out entry with a ``profile`` key), or such a dict.

:func:`summary` turns the table into the one-row summary ``rehab episode`` prints.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import mujoco
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from agents.registry import parse_policy
from controllers.trajectory import Task
from experiments.evaluation import heldout
from experiments.evaluation.episodes import run_policy_episode, stop_limit
from experiments.io import label_time_axes, meta_path, save_figure, write_table
from rehab_env.env import DEFAULT_PARTICIPATION, RehabArmEnv
from rehab_env.human import HumanProfile, gallery, gallery_person, profile_from_participation

FORCE_SCALE = 0.05  # m of arrow per N of handle force: 5 cm per N (typical forces 0.5-9 N)
ARROW_WIDTH = 0.01  # m
ARROW_HEIGHT = 0.08  # m above the handle, so the arrow is drawn over the links
MARKER_RADIUS = 0.008  # m, the plan's marker
UNITS = {
    "time": "s",
    "reward": "1 (eq. 8, per step: reward_power + reward_error)",
    "reward_power": "1 (a1 F_h . V)",
    "reward_error": "1 (-||a2 e||^2)",
    "x": "m",
    "y": "m",
    "x_desired": "m",
    "y_desired": "m",
    "energy_margin": "J",
    "safety_stop": "the safety monitor's limit on the stopping row ('' elsewhere)",
    "stop_penalty": "1 (eq. 8 units: the stop penalty on the stopping row, in reward with a minus sign)",
    "human_stiffness": "N/m",
    "human_damping": "N s/m",
    "estimated_stiffness": "N/m",
    "estimated_damping": "N s/m",
    "robot_stiffness": "N/m",
    "tracking_error": "m (X_d - x)",
    "interaction_force": "N (the person's force on the handle)",
    "handle_velocity": "m/s",
}


# ------------------------------------------------------------------ the person
def people() -> dict[str, dict[str, Any]]:
    """The named people: the held-out people's ids -> their profile dicts."""
    return {p["id"]: p["profile"] for p in heldout.load()}


def _choices(names: list[str]) -> str:
    """The valid forms of ``human``, the held-out ids as one range per group."""
    groups: dict[str, list[str]] = {}
    for name in names:
        groups.setdefault(name.rsplit("-", 1)[0], []).append(name)
    ranges = ", ".join(f"{g[0]} ... {g[-1]}" if len(g) > 1 else g[0] for g in groups.values())
    return (
        f"'default', a held-out id ({ranges}), its index 0-{len(names) - 1}, 'participation:P' "
        "(P in [0, 1]), a JSON file of a profile dict, or a profile dict"
    )


def resolve_human(human: str | int | dict[str, Any] | HumanProfile | None) -> tuple[str, HumanProfile]:
    """``(label, profile)`` of a person named in any form of the module docstring;
    ``ValueError`` listing the valid names otherwise."""
    if human is None or human == "default":
        return f"default (participation {DEFAULT_PARTICIPATION})", profile_from_participation(
            DEFAULT_PARTICIPATION
        )
    if isinstance(human, HumanProfile):
        return "given profile", human
    if isinstance(human, dict):
        return str(human.get("id", "given profile")), _from_dict(human)
    named = people()
    names = list(named)
    if isinstance(human, int) or (isinstance(human, str) and human.isdigit()):
        i = int(human)
        if not 0 <= i < len(names):
            raise ValueError(f"human index {i} is out of range; use {_choices(names)}")
        return names[i], HumanProfile.from_dict(named[names[i]])
    if not isinstance(human, str):
        raise ValueError(f"human must be a name, a path or a dict, got {human!r}; use {_choices(names)}")
    if human in named:
        return human, HumanProfile.from_dict(named[human])

    if human.removeprefix("gallery:") in gallery():  # a gallery name, bare or as gallery:NAME
        return human, gallery_person(human.removeprefix("gallery:"))
    kind, _, arg = human.partition(":")
    if kind == "participation" and arg:
        try:
            p = float(arg)
        except ValueError:
            raise ValueError(f"human {human!r}: participation:P needs a number P in [0, 1]") from None
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"human {human!r}: participation P must lie in [0, 1]")
        return human, profile_from_participation(p)
    path = Path(human)
    if path.suffix == ".json" or path.is_file():
        if not path.is_file():
            raise ValueError(f"human {human!r}: no such JSON file")
        data = json.loads(path.read_text())
        if not isinstance(data, dict):
            raise ValueError(
                f"human {human!r}: the file must hold one profile dict, got {type(data).__name__}"
            )
        return str(path), _from_dict(data)
    raise ValueError(
        f"human {human!r} is unknown; use a gallery name ({', '.join(sorted(gallery()))}) "
        f"or {_choices(names)}"
    )


def _from_dict(data: dict[str, Any]) -> HumanProfile:
    """A profile dict, or a held-out entry (its ``profile``)."""
    return HumanProfile.from_dict(data["profile"] if "profile" in data else data)


# ------------------------------------------------------------------ the episode
def run(
    policy: str,
    human: str | int | dict[str, Any] | None,
    out: Path,
    seed: int = 0,
    video: bool = False,
    filtered: bool = False,
    *,
    task: str | dict[str, Any] | Task | None = None,
    width: int = 480,
    height: int = 480,
    force_scale: float = FORCE_SCALE,
) -> dict[str, Path]:
    """Run one episode of ``policy`` with ``human`` and write its table, figure and video.

    Args:
        policy: a policy name of :mod:`agents.registry`.
        human: the person, any form of the module docstring.
        out: the directory to write ``episode.csv`` (+ ``episode.meta.json``),
            ``episode.png`` and, with ``video``, ``episode.mp4`` into.
        seed: the episode's seed (person's random schedules, sensor noise, policy).
        video: also render ``episode.mp4`` (needs ``imageio`` with ``imageio-ffmpeg``, and an
            OpenGL backend: set ``MUJOCO_GL=egl`` headless).
        filtered: run with the passivity filter on K_r (``passivity_filter=True``).
        task: the environment's task (a preset name, dict or Task); None: a ``model:`` run's
            own, else ``reach_ac``.
        width, height: video size (px, even, at most 640).
        force_scale: length of the video's force arrow per newton (m/N).

    Returns:
        The paths written: ``{"csv": episode.csv, "meta": episode.meta.json, "png":
        episode.png}``, and ``"mp4": episode.mp4`` with ``video``. Prints nothing.
    """
    if video and (width % 2 or height % 2):
        raise ValueError(f"an H.264 video needs an even width and height (px), got {width} x {height}")
    label, profile = resolve_human(human)
    spec = parse_policy(policy)
    model = spec.build(None) if spec.kind == "model" else None  # SB3Policy: knows its env kwargs
    extra = dict(model.env_kwargs if model is not None else spec.env_kwargs)
    for key in ("human_distribution", "passivity_filter", "render_mode", "width", "height"):
        extra.pop(key, None)  # the person and the filter are this run's; rendering is below
    kwargs: dict[str, Any] = {"task": "reach_ac", **extra, "passivity_filter": bool(filtered)}
    if task is not None:
        kwargs["task"] = task
    render: dict[str, Any] = {"render_mode": "rgb_array", "width": width, "height": height} if video else {}
    env = RehabArmEnv(**kwargs, human=profile, **render)
    pol = model if model is not None else spec.build(env)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    try:
        if video:
            paths["mp4"] = out / "episode.mp4"
            df = _filmed_episode(env, pol, seed, paths["mp4"], force_scale)
        else:
            df = run_policy_episode(env, pol, seed)
    finally:
        env.close()
    config = {
        "policy": policy,
        "human": label,
        "profile": profile.to_dict(),
        "seed": seed,
        "filtered": bool(filtered),
        "env_kwargs": {k: v for k, v in kwargs.items() if k != "task"},
        "task": env.task.to_dict(),
        "action_period_s": env.action_dt,
        "render_fps": env.metadata["render_fps"],
        "force_arrow_m_per_N": force_scale,
        "units": UNITS,
    }
    paths["csv"] = write_table(df, out / "episode.csv", config)
    paths["meta"] = meta_path(paths["csv"])
    title = f"{policy}, person {label}, seed {seed}{', passivity filter' if filtered else ''}"
    paths["png"] = save_figure(plot(df, title), out / "episode.png")
    return paths


class _Filmed:
    """A RehabArmEnv that hands its frame to ``record`` after reset and after every step;
    everything else is the env's (duck-typed for :func:`run_policy_episode`)."""

    def __init__(self, env: RehabArmEnv, record: Callable[[np.ndarray], None]) -> None:
        self._env, self._record = env, record

    def reset(self, **kwargs: Any) -> Any:
        result = self._env.reset(**kwargs)
        self._record(self._env.render())
        return result

    def step(self, action: Any) -> Any:
        result = self._env.step(action)
        self._record(self._env.render())
        return result

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)


def _filmed_episode(env: RehabArmEnv, policy: Any, seed: int, path: Path, scale: float) -> pd.DataFrame:
    """:func:`run_policy_episode` while writing ``path`` (H.264), render_fps frames per second."""
    import imageio.v2 as imageio  # optional: only videos need it

    env.scene_callback = force_arrow(env, scale)
    writer = imageio.get_writer(
        str(path),
        format="FFMPEG",  # type: ignore[arg-type]
        mode="I",
        fps=env.metadata["render_fps"],
        codec="libx264",
        pixelformat="yuv420p",
        macro_block_size=2,
        ffmpeg_log_level="error",
    )
    try:
        return run_policy_episode(cast(RehabArmEnv, _Filmed(env, writer.append_data)), policy, seed)
    finally:
        writer.close()
        env.scene_callback = None


def force_arrow(env: RehabArmEnv, scale: float = FORCE_SCALE) -> Callable[[mujoco.MjvScene], None]:
    """A ``scene_callback`` for ``env``: the person's force on the handle as a red arrow from
    the handle, ``scale`` m per N (5 cm per N by default), drawn :data:`ARROW_HEIGHT` above
    it, and a green dot at the plan X_d. The force is the true one of the current step."""
    plant = env.plant
    site = plant.model.site("handle").id

    def draw(scene: mujoco.MjvScene) -> None:
        start = plant.data.site_xpos[site] + np.array([0.0, 0.0, ARROW_HEIGHT])
        force = np.append(plant.interaction_force(), 0.0)
        if np.linalg.norm(force) * scale > 1e-4:  # no arrow for a vanishing force
            add_geom(scene, mujoco.mjtGeom.mjGEOM_ARROW, (1.0, 0.1, 0.1, 1.0), start, start + scale * force)
        plan = np.append(env.plan[0], start[2])
        add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, (0.1, 0.8, 0.2, 1.0), plan)

    return draw


def add_geom(
    scene: mujoco.MjvScene,
    kind: int,
    rgba: tuple[float, float, float, float],
    start: np.ndarray,
    end: np.ndarray | None = None,
) -> None:
    """Append a user geom to ``scene`` (after ``update_scene``): a connector (arrow) from
    ``start`` to ``end`` (m), or a sphere at ``start``; nothing when the scene is full."""
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    size = np.array([MARKER_RADIUS, 0.0, 0.0])
    mujoco.mjv_initGeom(
        geom, kind, size, np.asarray(start, float), np.eye(3).ravel(), np.asarray(rgba, np.float32)
    )
    if end is not None:
        mujoco.mjv_connector(geom, kind, ARROW_WIDTH, np.asarray(start, float), np.asarray(end, float))
    scene.ngeom += 1


# ------------------------------------------------------------------ figure and summary
def load(path: Path) -> pd.DataFrame:
    """An ``episode.csv`` written by :func:`run`, as the table :func:`summary` and :func:`plot`
    take (``safety_stop``, empty on the rows the monitor did not stop, read back as "")."""
    df = pd.read_csv(path, dtype={"safety_stop": str})
    if "safety_stop" in df:
        df["safety_stop"] = df.safety_stop.fillna("")
    return df


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """One row: steps, simulated time (s), mean per-step reward and its two eq. 8 terms,
    their sum over the episode (return), tracking RMS (mm, of ||X_d - x||), peak handle
    force (N, of ||F_h||) and ``safety_stops`` (1 if the safety monitor stopped the episode,
    else 0), as in :func:`~experiments.evaluation.episodes.episode_metrics`; a stopped
    episode's reward and return include the stop penalty."""
    err = df[["tracking_error_x", "tracking_error_y"]].to_numpy()
    force = df[["interaction_force_x", "interaction_force_y"]].to_numpy()
    row = {
        "steps": len(df),
        "time_s": float(df.time.iloc[-1]),
        "mean_reward": float(df.reward.mean()),
        "mean_reward_power": float(df.reward_power.mean()),
        "mean_reward_error": float(df.reward_error.mean()),
        "episode_return": float(df.reward.sum()),
        "tracking_rms_mm": 1000.0 * float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
        "peak_force_N": float(np.max(np.linalg.norm(force, axis=1))),
        "safety_stops": float(bool(stop_limit(df))),
    }
    return pd.DataFrame([row])


def plot(df: pd.DataFrame, title: str = "one episode") -> Figure:
    """Stiffness (N/m), handle force (N), tracking error (mm) and eq. 8's reward terms over time."""
    fig = Figure(figsize=(8, 11), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True)
    t = df.time.to_numpy()
    ax = axes[0]
    for axis, style in (("x", "-"), ("y", "--")):
        ax.plot(t, df[f"robot_stiffness_{axis}"], style, color="C0", label=f"K_r {axis} (robot)")
        ax.plot(t, df[f"estimated_stiffness_{axis}"], style, color="C1", label=f"K_h estimate {axis}")
        ax.plot(t, df[f"human_stiffness_{axis}"], style, color="k", lw=1, label=f"K_h true {axis}")
    _clip_estimate(ax, df)
    ax = axes[1]
    fx, fy = df.interaction_force_x.to_numpy(), df.interaction_force_y.to_numpy()
    ax.plot(t, fx, label="F_x")
    ax.plot(t, fy, label="F_y")
    ax.plot(t, np.hypot(fx, fy), "k", lw=1, label="|F|")
    ax = axes[2]
    ex, ey = 1000.0 * df.tracking_error_x.to_numpy(), 1000.0 * df.tracking_error_y.to_numpy()
    ax.plot(t, ex, label="e_x")
    ax.plot(t, ey, label="e_y")
    ax.plot(t, np.hypot(ex, ey), "k", lw=1, label="|e|")
    ax = axes[3]
    ax.plot(t, df.reward_power, color="C2", lw=3, alpha=0.6, label="power term\na1 F_h.V")
    ax.plot(t, df.reward_error, color="C3", lw=2, label="error term\n-||a2 e||^2")
    ax.plot(t, df.reward, "k--", lw=1, label="reward (sum)")
    axes[4].plot(t, df.reward_error, color="C3", lw=2, label="error term\n-||a2 e||^2")
    labels = [
        "stiffness (N/m)",
        "force on handle (N)",
        "tracking error\nX_d - x (mm)",
        "eq. 8 reward\nper step",
        "error term\n(enlarged)",
    ]
    for ax in axes:
        ax.axhline(0.0, color="0.6", lw=0.5)
    if limit := stop_limit(df):  # the safety monitor stopped the episode: where and why
        for ax in axes:
            ax.axvline(t[-1], color="C3", ls=":", lw=1)
        axes[1].set_title(f"stopped by the safety monitor ({limit} limit) at {t[-1]:.2f} s",
                          fontsize=8, color="C3", loc="left")  # fmt: skip
        terms = (df.reward_power + df.reward_error).to_numpy()  # the penalty's step is off the scale
        lo, hi = float(terms.min()), float(terms.max())
        pad = 0.1 * (hi - lo) + 1e-9
        axes[3].set_ylim(lo - pad, hi + pad)
        axes[3].set_title(f"the last step's reward carries the stop penalty, "
                          f"-{float(df.stop_penalty.iloc[-1]):g} (off the scale)",
                          fontsize=8, color="C3", loc="left")  # fmt: skip
    label_time_axes(fig, axes, labels, title, legend_size=None)
    for ax in axes:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return fig


def _clip_estimate(ax: Any, df: pd.DataFrame) -> None:
    """Keep the stiffness panel's scale on K_r and K_h: an estimate far outside is cut off,
    with its range written in the panel."""
    cols = ["robot_stiffness_x", "robot_stiffness_y", "human_stiffness_x", "human_stiffness_y"]
    ref = df[cols].to_numpy()
    lo, hi = min(0.0, float(ref.min())), float(ref.max())
    span = max(hi - lo, 1.0)
    lo, hi = lo - 0.5 * span, hi + 0.5 * span
    est = df[["estimated_stiffness_x", "estimated_stiffness_y"]].to_numpy()
    est = est[np.isfinite(est)]
    if est.size and (est.min() < lo or est.max() > hi):
        ax.set_ylim(lo, hi)
        ax.set_title(
            f"K_h estimate cut off: it ranges from {est.min():.0f} to {est.max():.0f} N/m",
            fontsize=8,
            color="C1",
            loc="right",
        )
