"""Markdown rendering of the result tables (for results/REPORT.md and README)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd


def _fmt(value: object, digits: int) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        if value != 0 and (abs(value) >= 1e5 or abs(value) < 10 ** (-digits)):
            return f"{value:.2e}"
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(
    df: pd.DataFrame,
    columns: Sequence[str] | None = None,
    digits: int = 3,
    headers: Sequence[str] | None = None,
) -> str:
    """A GitHub markdown table of ``df[columns]`` with floats to ``digits`` decimals."""
    columns = list(columns or df.columns)
    headers = list(headers or columns)
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(columns)]
    for _, row in df[columns].iterrows():
        lines.append("| " + " | ".join(_fmt(row[c], digits) for c in columns) + " |")
    return "\n".join(lines)


def with_ci(df: pd.DataFrame, col: str, digits: int = 3) -> pd.Series:
    """'mean [low, high]' strings from the ``col``, ``col_ci_low``, ``col_ci_high`` columns."""

    def one(row: pd.Series) -> str:
        m, lo, hi = row[col], row.get(f"{col}_ci_low", math.nan), row.get(f"{col}_ci_high", math.nan)
        if pd.isna(lo) or pd.isna(hi):
            return _fmt(float(m), digits)
        return f"{_fmt(float(m), digits)} [{_fmt(float(lo), digits)}, {_fmt(float(hi), digits)}]"

    return df.apply(one, axis=1)


def table2_markdown(summary: pd.DataFrame) -> str:
    """Table 2 (the paper scenario) with the paper's rows beside the simulation's."""
    df = summary[summary.scenario == "paper"].copy()
    df["rms"] = with_ci(df, "rms_error")
    df["max"] = with_ci(df, "max_error")
    df["t_conv"] = with_ci(df, "convergence_time", 2)
    return markdown_table(
        df,
        ["estimator", "source", "rms", "max", "t_conv"],
        headers=["estimator", "source", "RMS error (N/m)", "max error (N/m)", "convergence time (s)"],
    )


def scenarios_markdown(summary: pd.DataFrame) -> str:
    """Tracking RMS, bias and windup per scenario and estimator (simulation only)."""
    df = summary[summary.source == "simulation"].copy()
    df["tracking"] = with_ci(df, "tracking_rms", 2)
    df["bias_ci"] = with_ci(df, "bias", 2)
    return markdown_table(
        df,
        ["scenario", "estimator", "tracking", "bias_ci", "hold_max_error", "hold_max_trace_p"],
        digits=2,
        headers=[
            "scenario",
            "estimator",
            "tracking RMS (N/m)",
            "bias (N/m)",
            "hold: max error (N/m)",
            "hold: max trace(P)",
        ],
    )
