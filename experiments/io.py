"""Writing results: tidy tables with their metadata, and figures.

Figures are drawn with the ``plt`` of this module: matplotlib's pyplot on the headless
``Agg`` backend (figures go to files), unless the user chose a backend first
(``MPLBACKEND``, or pyplot imported before this module, as in a notebook). Every plotting
module takes ``plt`` from here (``from experiments.io import plt``), so the backend is set
in one place.

Each table ``results/NAME.csv`` gets a sidecar ``results/NAME.meta.json`` with the
configuration, the git SHA and package versions, so a number can be traced to the
code and settings that produced it.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pandas as pd

if "matplotlib.pyplot" not in sys.modules and "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

PACKAGES = ("numpy", "mujoco", "gymnasium", "pandas", "stable-baselines3", "torch")


def git_sha() -> str:
    """The repository's HEAD commit, with ``-dirty`` when tracked code differs from it
    (changes under ``results/``, which the experiments themselves write, do not count), or
    ``"unknown"`` outside a git checkout."""
    cwd = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, cwd=cwd
        ).stdout.strip()
        if not head:
            return "unknown"
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ":/", ":(exclude,top)results"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=cwd,
        ).stdout.strip()
        return head + ("-dirty" if status else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def versions() -> dict[str, str]:
    """Versions of Python and the packages that shape the numbers."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def write_table(df: pd.DataFrame, path: Path, config: dict[str, Any], exact: bool = False) -> Path:
    """Write ``df`` as CSV (floats to 10 significant digits; ``exact``: every float's shortest
    round-trip form, so reading it back gives the same bits) with a metadata sidecar."""
    atomic_write_text(path, df.to_csv(index=False, float_format=None if exact else "%.10g"))
    meta = {"config": config, "git_sha": git_sha(), "versions": versions(), "rows": len(df)}
    atomic_write_text(meta_path(path), json.dumps(meta, indent=2, default=str) + "\n")
    return path


def meta_path(table: Path) -> Path:
    """The metadata sidecar of the table ``table`` (``NAME.csv`` -> ``NAME.meta.json``)."""
    return table.with_suffix(".meta.json")


def read_meta(table: Path) -> dict[str, Any]:
    """The metadata :func:`write_table` wrote beside ``table`` (``config``, ``git_sha``,
    ``versions``, ``rows``); an empty dict when the table has none."""
    path = meta_path(table)
    return json.loads(path.read_text()) if path.exists() else {}


def save_figure(fig: Any, path: Path) -> Path:
    """Save a matplotlib figure as PNG and close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight", metadata={"Software": None})

    plt.close(fig)
    return path


def label_time_axes(fig: Any, axes: Any, labels: list[str], title: str, legend_size: int | None = 8) -> Any:
    """Y labels and grids for a column of time-series panels, time on the last x axis."""
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if legend_size:
            ax.legend(fontsize=legend_size)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


#: Printed units of the metric columns the experiments write: name -> (unit, factor from
#: the column's SI value). Lengths print in mm; eq. 8's reward is per agent step.
UNITS: dict[str, tuple[str, float]] = {
    "mean_reward": ("eq. 8 per step", 1.0),
    "max_reward": ("eq. 8 per step", 1.0),
    "mean_reward_power": ("eq. 8 power term", 1.0),
    "mean_reward_error": ("eq. 8 error term", 1.0),
    "tracking_rms": ("mm", 1e3),
    "tracking_rms_mm": ("mm", 1.0),
    "human_power": ("W", 1.0),
    "peak_force": ("N", 1.0),
    "peak_force_N": ("N", 1.0),
    "switching_rate": ("1/s", 1.0),
    "sparc": ("dimensionless", 1.0),
    "ldlj": ("dimensionless", 1.0),
    "force_rms": ("N", 1.0),
    "task_completion": ("fraction of the path", 1.0),
    "min_energy_margin": ("J", 1.0),
    "at_k_min": ("fraction of time", 1.0),
    "at_k_max": ("fraction of time", 1.0),
    "mean_robot_stiffness": ("N/m", 1.0),
    "person_work": ("J", 1.0),
    "robot_work": ("J", 1.0),
    "person_work_fraction": ("fraction", 1.0),
    "mean_voluntary_effort": ("N", 1.0),
    "rms_error": ("N/m", 1.0),
    "max_error": ("N/m", 1.0),
    "bias": ("N/m", 1.0),
    "convergence_time": ("s", 1.0),
    "k_err_median": ("% of K_h", 100.0),
    "b_err_median": ("% of B_h", 100.0),
    "force_oscillation": ("N", 1.0),
    "steady_state_max_abs_error_rad": ("rad", 1.0),
    "paper_error_bound": ("rad", 1.0),
    "max_abs_torque_nm": ("N m", 1.0),
    "safety_stops": ("episodes stopped by the safety monitor", 1.0),
    "stop_time": ("s", 1.0),
    "mean_stop_penalty": ("reward per step", 1.0),
}


#: Printed units whose tables store the SI value instead: (printed unit, factor) -> stored unit.
_STORED = {("mm", 1e3): "m", ("% of K_h", 100.0): "fraction of K_h", ("% of B_h", 100.0): "fraction of B_h"}
#: Units of the derived metrics of the score card and the sweeps.
_DERIVED = {"regret": "eq. 8 per step", "regret_ratio": "ratio to the law's regret"}


def stored_unit(metric: str) -> str:
    """The unit of ``metric`` as the tables store it (SI: tracking in m), for the ``unit``
    column of tidy tables; :data:`UNITS` says how it prints. ``""`` for an unknown metric."""
    if metric in _DERIVED:
        return _DERIVED[metric]
    unit, factor = UNITS.get(metric, ("", 1.0))
    return _STORED.get((unit, factor), unit)


# ---------------------------------------------------------------------- results across machines
#: How far a regenerated result may be from the committed one, relative to the largest
#: magnitude in its column (:func:`table_difference`). On one machine with the versions the
#: results were made with (each ``.meta.json`` lists them; MuJoCo 4.0.1 for the paper's) the
#: results are the committed ones bit for bit. Across CPUs, float64 results (MuJoCo, the
#: analytic laws, numpy/scipy statistics) agree to about the CSV's 10th significant digit
#: (measured: 26 CSVs from a fresh clone on another CPU; the score card's analytic and optimum
#: rows, 2e-14); 1e-6 leaves a margin of 10^4 and still catches a real change (MuJoCo 4.2.0
#: instead of 4.0.1 moves Table 3's runs by up to 5e-4 of a column).
RESULTS_RTOL = 1e-6


#: The same for rows of learned policies: their networks run in float32 (torch), whose
#: kernels round differently per CPU, and the closed loop carries the difference through the
#: episode. Measured: the shipped score card's SAC and PPO rows rerun on an AMD EPYC, up to
#: 3e-4 of a column (the regret; 1e-4 for the rewards); another model (SAC against PPO or the
#: SAC trained with the filter) moves them by 0.1 to 3 of a column.
LEARNED_RTOL = 1e-2


def table_difference(fresh: pd.DataFrame, committed: pd.DataFrame) -> float:
    """The largest ``|fresh - committed|`` over the numeric cells, each relative to the largest
    magnitude of the committed column (0: identical numbers; ``inf`` when the tables differ in
    their columns, rows, text or where their NaNs are). The tolerance's measure
    (:data:`RESULTS_RTOL`): relative to the column, so that a difference or a p-value near 0
    is judged on the scale of the numbers it comes from."""
    if list(fresh.columns) != list(committed.columns) or len(fresh) != len(committed):
        return math.inf
    worst = 0.0
    for col in committed.columns:
        a, b = fresh[col], committed[col]
        if not (pd.api.types.is_numeric_dtype(a) and pd.api.types.is_numeric_dtype(b)):
            if not (a.astype(str).to_numpy() == b.astype(str).to_numpy()).all():
                return math.inf
            continue
        x, y = a.to_numpy(float), b.to_numpy(float)
        if (np.isnan(x) != np.isnan(y)).any() or (np.isinf(y) & (x != y)).any():
            return math.inf
        finite = np.isfinite(y)
        diff = np.abs(x[finite] - y[finite])
        if diff.size and diff.max() > 0:
            worst = max(worst, float(diff.max() / np.abs(y[finite]).max()))
    return worst


def console_table(df: pd.DataFrame, keys: list[str], metrics: list[str]) -> str:
    """``df``'s ``keys`` columns and ``metrics`` as text for the terminal: each metric
    headed with its unit (``UNITS``) and shown as ``mean [ci_low, ci_high]`` where the
    table has ``<metric>_ci_low``/``_ci_high`` columns."""
    view = df[keys].copy()
    for m in metrics:
        unit, factor = UNITS.get(m, ("", 1.0))
        head = f"{m} ({unit})" if unit else m
        value = df[m].astype(float) * factor
        if f"{m}_ci_low" in df and f"{m}_ci_high" in df:
            lo, hi = df[f"{m}_ci_low"].astype(float) * factor, df[f"{m}_ci_high"].astype(float) * factor
            view[head] = [
                f"{v:.4g}" if pd.isna(a) else f"{v:.4g} [{a:.4g}, {b:.4g}]"
                for v, a, b in zip(value, lo, hi, strict=True)
            ]
        else:
            view[head] = [f"{v:.4g}" for v in value]
    return view.to_string(index=False)


def written_since(out: Path, before: dict[Path, int]) -> list[Path]:
    """Files under ``out`` created or rewritten since ``before`` (from :func:`snapshot`)."""
    now = snapshot(out)
    return sorted(p for p, t in now.items() if before.get(p) != t)


def snapshot(out: Path) -> dict[Path, int]:
    """Every file under ``out`` (recursively) with its modification time (ns)."""
    if not out.exists():
        return {}
    return {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
