"""Writing results: tidy tables with their metadata, and figures.

Each table ``results/NAME.csv`` gets a sidecar ``results/NAME.meta.json`` with the
configuration, the git SHA and package versions, so a number can be traced to the
code and settings that produced it.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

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


def write_table(df: pd.DataFrame, path: Path, config: dict[str, Any]) -> Path:
    """Write ``df`` as CSV (floats to 10 significant digits) with a metadata sidecar."""
    atomic_write_text(path, df.to_csv(index=False, float_format="%.10g"))
    meta = {"config": config, "git_sha": git_sha(), "versions": versions(), "rows": len(df)}
    atomic_write_text(path.with_suffix(".meta.json"), json.dumps(meta, indent=2, default=str) + "\n")
    return path


def save_figure(fig: Any, path: Path) -> Path:
    """Save a matplotlib figure as PNG and close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight", metadata={"Software": None})
    import matplotlib.pyplot as plt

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
