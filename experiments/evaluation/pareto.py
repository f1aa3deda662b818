"""The Pareto figure: the person's power against the tracking error, for every policy that ran.

results/pareto.png is drawn from Table 3's variant runs (``table3_variants_runs.csv``, the
paper's protocol ``SI, p = 1``), and, when they are present, the held-out comparison
(``compare_runs.csv``) and the optimum (``optimum_runs.csv``); each of those experiments
redraws it when it has run, so the figure always shows what ``results/`` holds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.evaluation.suites import TABLE3_READINGS, table3_variant
from experiments.io import plt, save_figure
from experiments.stats import STOPS, mean_ci

#: The optimum planner's runs (:mod:`experiments.evaluation.optimum`: set, person, human_power,
#: tracking_rms, ...), drawn on each panel (its ``set``: table3, heldout) when present.
OPTIMUM_RUNS = "optimum_runs.csv"


def pareto_points(runs: pd.DataFrame) -> pd.DataFrame:
    """Per policy: mean person's power (W) and tracking RMS (mm) over the people, 95 % CIs,
    and ``safety_stops``: how many of its episodes the safety monitor stopped (their power and
    tracking cover only the steps they ran; 0 for runs written before the monitor)."""
    rows = []
    for name, g in runs.groupby("policy", sort=False):
        p, p_lo, p_hi = mean_ci(g.human_power.to_numpy())
        e, e_lo, e_hi = mean_ci(1000 * g.tracking_rms.to_numpy())
        stops = int(g[STOPS].fillna(0).sum()) if STOPS in g else 0
        rows.append({"policy": name, "power": p, "power_lo": p_lo, "power_hi": p_hi,
                     "error_mm": e, "error_lo": e_lo, "error_hi": e_hi, STOPS: stops})  # fmt: skip
    return pd.DataFrame(rows)


def write_pareto(results: Path) -> Path | None:
    """results/pareto.png from table3_variants_runs.csv (Table 3's people, p = 1) and, when
    present, compare_runs.csv (held-out people, in distribution, filter off) and the optimum
    hook (:data:`OPTIMUM_RUNS`)."""
    path = results / "table3_variants_runs.csv"
    if not path.exists():
        return None
    t3 = pd.read_csv(path)
    t3 = t3[t3.variant == table3_variant("SI", 1.0)]  # the paper's protocol
    opt = pd.read_csv(results / OPTIMUM_RUNS) if (results / OPTIMUM_RUNS).exists() else None
    if opt is not None:
        t3 = pd.concat([t3, opt[opt.set == "table3"].assign(policy="optimum")])
    panels = {"Table 3's people (p = 1, K_r at 100 Hz)": t3}
    if (results / "compare_runs.csv").exists():
        held = pd.read_csv(results / "compare_runs.csv")
        held = held[(held.group == "in_distribution") & ~held.passivity_filter.astype(bool)]
        if opt is not None:
            held = pd.concat([held, opt[opt.set == "heldout"].assign(policy="optimum")])
        panels["held-out people (in distribution, 10 Hz, filter off)"] = held
    return save_figure(plot_pareto(panels), results / "pareto.png")


#: One colour per policy in every panel (the constants are black squares).
PARETO_COLOURS = {
    "adaptive": "C0",
    "adaptive (paper)": "C0",
    "adaptive (K_hat<=0 -> k_max)": "C1",
    "adaptive (closed_loop)": "C2",
    "oracle (privileged)": "C3",
    "SAC": "C4",
    "PPO": "C5",
    "SAC (trained with filter)": "C6",
    "optimum": "C8",
}


def _draw_pareto(ax: Any, pts: pd.DataFrame, a1: float, a2: float) -> None:
    const = pts[pts.policy.str.startswith("constant K=")].copy()
    const["k"] = const.policy.str.split("=").str[1].astype(float)
    const = const.sort_values("k")
    ax.plot(const.error_mm, const.power, "k-", lw=0.8, zorder=1)
    for _, r in pts.iterrows():
        is_const = r.policy.startswith("constant K=")
        ax.errorbar(
            r.error_mm, r.power, xerr=[[r.error_mm - r.error_lo], [r.error_hi - r.error_mm]],
            yerr=[[r.power - r.power_lo], [r.power_hi - r.power]], fmt="s" if is_const else "o",
            color="k" if is_const else PARETO_COLOURS.get(r.policy, "C9"), ms=5, capsize=2, lw=0.8,
            label=None if is_const else r.policy + _stopped(r),
        )  # fmt: skip
        if is_const:
            ax.annotate(f"K={r.policy.split('=')[1]}{_stopped(r)}", (r.error_mm, r.power), fontsize=7,
                        textcoords="offset points", xytext=(4, -9))  # fmt: skip
    ref = pts.set_index("policy").loc["constant K=100"] if "constant K=100" in set(pts.policy) else None
    if ref is not None:  # iso-reward through K = 100: mean reward = s a1 P - s^2 a2^2 e_rms^2
        e = np.linspace(0, ax.get_xlim()[1], 100)
        for reading, s in TABLE3_READINGS.items():
            slope = s * a2**2 / a1 / 1e6  # W per mm^2
            ax.plot(e, ref.power + slope * (e**2 - ref.error_mm**2), ":" if s == 1 else "--", color="grey",
                    lw=1, label=f"equal eq. 8 reward as K=100, {reading} reading")  # fmt: skip


def _stopped(r: Any) -> str:
    """A point's note: ``" (k stopped)"`` where the safety monitor stopped k of its episodes."""
    k = int(r.get(STOPS, 0) or 0)
    return f" ({k} stopped by the safety monitor)" if k else ""


def plot_pareto(panels: dict[str, pd.DataFrame], a1: float = 10.0, a2: float = 2.0) -> plt.Figure:
    """The person's power against the tracking error, one panel per set of people, with the
    curves of equal eq. 8 reward through constant K = 100 in the SI and the mm reading (a
    policy above a curve beats K = 100 in that reading)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 5), squeeze=False)
    for ax, (title, runs) in zip(axes[0], panels.items(), strict=True):
        pts = pareto_points(runs)
        ax.set_xlim(0, 1.1 * float(np.nanmax(pts.error_hi.fillna(pts.error_mm))))
        _draw_pareto(ax, pts, a1, a2)
        lo = float(np.nanmin(pts.power_lo.fillna(pts.power)))
        hi = float(np.nanmax(pts.power_hi.fillna(pts.power)))
        ax.set_ylim(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
        ax.set(
            xlabel="tracking error RMS (mm)", ylabel="person's power F.V (W), mean and 95 % CI", title=title
        )
        ax.axhline(0, color="k", lw=0.4)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("Eq. 8's two terms: the person's power against tracking error (constants: squares)")
    return fig
