"""The paragraphs of README and the reproduction pages that read results and were typed by
hand: Table 2's finding and protocol, Table 3's protocol and reading, the admittance choice,
the closed-loop identification's protocol and probe choice, the §3.2 check, the sensitivity
map's protocol and reading, the deflection compensation, the participation sweep.

Each function writes the paragraph's words with its numbers read from the tables of
``results/`` (and their ``.meta.json``), and each comparison word ("beats", "wins",
"winds up", "is not reproduced", "cannot fail", "oscillates", ...) from the numbers it
compares; :func:`prose_blocks` gives them by block name to
:func:`experiments.reporting.report.readme_blocks`. The constants of the method (the paper's
band, λ, the control rate, eq. 17's frequency) are imported from the code that uses them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from controllers.identification import ESTIMATORS
from controllers.trajectory import TASKS
from experiments.io import read_meta
from experiments.paper.figures import ADMITTANCES, SETTLE_TIME, TRUE_STIFFNESS
from experiments.paper.identification import ANISOTROPY, GOAL_B, GOAL_K, MASS
from experiments.paper.sensitivity import DAMPING_RATIO, SESSION_TRIALS, advantage
from experiments.paper.table2 import BAND_STIFFNESS, CONTROL_RATE
from experiments.reporting.pages import P0
from experiments.reporting.table3 import AT_K_MIN, _law_vs_constant, table3_headline
from experiments.stats import wilcoxon_p

#: Small counts as words, as the pages write them.
WORDS = dict(enumerate(["no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten"]))
#: Fractions as words (a fatigue ramp "to half").
FRACTIONS = {0.5: "half", 0.25: "a quarter", 0.2: "a fifth", 0.1: "a tenth"}
#: The frequency of eq. 17's stiffness K_d(t) = 10 + 10 sin 2t (rad/s).
EQ17_OMEGA = 2.0
#: The probe band the identification page offers besides the default (its code block).
OTHER_BAND = "2 mm, 1-2.2 Hz"


def word(n: int) -> str:
    """3 -> 'three' (up to ten; larger counts as digits)."""
    return WORDS.get(int(n), str(int(n)))


def fraction(x: float) -> str:
    """0.5 -> 'half', 0.2 -> 'a fifth'; otherwise 0.3 of it."""
    return FRACTIONS.get(round(float(x), 6), f"{x:g} of it")


def minus(text: str) -> str:
    """-0.49 with the typographic minus sign."""
    return text.replace("-", "−")


def listing(items: Sequence[str], last: str = "and") -> str:
    """a, b and c."""
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + f" {last} " + items[-1]


def values(xs: Sequence[float], unit: str = "", last: str = ", ") -> str:
    """30, 100, 300, 1000 N/m (``last`` joins the last two: ', ' or ' and ')."""
    texts = [f"{float(x):g}" for x in xs]
    body = texts[0] if len(texts) == 1 else ", ".join(texts[:-1]) + last + texts[-1]
    return body + (f" {unit}" if unit else "")


def span(lo: float, hi: float, digits: int = 0) -> str:
    """A range as the pages write it, rounded: 2-3, 1.8-3.5 (one value when both round alike)."""
    a, b = (f"{lo:.{digits}f}", f"{hi:.{digits}f}") if digits else (str(round(lo)), str(round(hi)))
    return a if a == b else f"{a}-{b}"


# ------------------------------------------------------------------------ Table 2
def _paper_table2(t2: pd.DataFrame) -> tuple[pd.DataFrame, pd.Series, pd.Series]:
    """The simulated rows by scenario, the simulated and the paper's RMS errors (paper scenario)."""
    sim = t2[t2.source == "simulation"]
    paper = t2[(t2.scenario == "paper") & (t2.source != "simulation")].set_index("estimator").rms_error
    rms = sim[sim.scenario == "paper"].set_index("estimator").rms_error
    return sim, rms, paper


def _errors_phrase(rms: pd.Series, paper: pd.Series) -> str:
    """'of the paper's order (1-4 N/m on a 50 N/m band)': the paper's three estimators, the
    range rounded outward; of the paper's order when within a factor 10 of the paper's."""
    three = rms.loc[["LS", "RLS", "FFRLS"]]
    lo, hi = math.floor(three.min()), math.ceil(three.max())
    order = three.min() >= paper.min() / 10 and three.max() <= paper.max() * 10
    return f"{'of' if order else 'not of'} the paper's order ({lo}-{hi} N/m on a {BAND_STIFFNESS:g} N/m band)"


def _memory_s() -> float:
    """The memory of FFRLS with the paper's λ at the control rate, 1 / (1 - λ) samples (s)."""
    return 1.0 / (1.0 - ESTIMATORS["FFRLS"]["lam"]) / CONTROL_RATE


def table2_finding(t2: pd.DataFrame) -> str:
    """README's finding on Table 2: the errors' order, LS against FFRLS for a constant
    stiffness, which scenarios FFRLS tracks best (step, ramp), and eq. 7's windup."""
    sim, rms, paper = _paper_table2(t2)
    lam = ESTIMATORS["FFRLS"]["lam"]
    ls_first = rms["LS"] < rms["FFRLS"]
    constant = (
        f"but for a constant stiffness LS beats FFRLS (λ = {lam:g} at {CONTROL_RATE:g} Hz)"
        if ls_first
        else f"and for a constant stiffness FFRLS beats LS (λ = {lam:g} at {CONTROL_RATE:g} Hz)"
    )
    best = {
        s: sim[sim.scenario == s].set_index("estimator").tracking_rms.loc[["LS", "RLS", "FFRLS"]].idxmin()
        == "FFRLS"
        for s in ("step", "ramp")
    }
    wins = {
        (True, False): "FFRLS wins when the stiffness steps, not when it ramps",
        (True, True): "FFRLS wins when the stiffness steps and when it ramps",
        (False, True): "FFRLS wins when the stiffness ramps, not when it steps",
        (False, False): "FFRLS wins neither when the stiffness steps nor when it ramps",
    }[(best["step"], best["ramp"])]
    trace = sim[sim.scenario == "hold"].set_index("estimator").hold_max_trace_p["FFRLS"]
    windup = "winds up" if trace > 100 * P0 else "does not wind up"
    return f"errors {_errors_phrase(rms, paper)}, {constant}; {wins}; eq. 7 {windup} when the limb is still."


def table2_seeds(t2: pd.DataFrame) -> str:
    """The protocol's seeds: '10 noise seeds, mean and 95 % CI.'"""
    seeds = t2[t2.source == "simulation"].n_seeds.unique()
    return f"{int(seeds.item())} noise seeds, mean and 95 % CI."


def table2_agrees(t2: pd.DataFrame) -> str:
    """What agrees with the paper's Table 2 and what does not: the errors' order, the ranking
    for a constant stiffness (FFRLS best in the paper) with the accuracy ratio and the
    convergence times, and what λ = 0.95 per millisecond does."""
    _, rms, paper = _paper_table2(t2)
    conv = t2[(t2.scenario == "paper") & (t2.source == "simulation")].set_index("estimator").convergence_time
    lam, memory = ESTIMATORS["FFRLS"]["lam"], _memory_s()
    better = [e for e in ("LS", "RLS") if rms[e] < rms["FFRLS"]]
    ratio = rms["FFRLS"] / rms[better] if better else pd.Series(dtype=float)
    if len(better) == 2:
        ranking = (
            "But the paper's ranking (FFRLS best) is **not** reproduced for a constant stiffness: LS and "
            f"RLS average more data and are {span(ratio.min(), ratio.max())}× more accurate than FFRLS"
        )
    elif better:
        ranking = (
            "But the paper's ranking (FFRLS best) is **not** reproduced for a constant stiffness: "
            f"{better[0]} averages more data and is {span(ratio.min(), ratio.max())}× more accurate than "
            "FFRLS"
        )
    else:
        ranking = (
            "The paper's ranking (FFRLS best) is reproduced for a constant stiffness: FFRLS beats LS and RLS"
        )
    later = conv["FFRLS"] > conv[["LS", "RLS"]].max()
    converges = "which also converges later" if later else "which converges"
    theory = " That is what estimation theory predicts for a constant parameter." if better else ""
    noisy = rms["FFRLS-20ms"] > 5 * rms.loc[["LS", "RLS", "FFRLS"]].max()
    noise = (
        "the estimate is mostly noise: the sample rate matters."
        if noisy
        else f"the estimate's RMS error is {rms['FFRLS-20ms']:.1f} N/m."
    )
    return (
        f"**What agrees and what does not.** The errors are {_errors_phrase(rms, paper)}, and LS and RLS "
        "are divergent during the first seconds of the move, when the band is hardly stretched, as the "
        f"paper reports. {ranking} with a {memory:g} s memory, {converges} ({conv['FFRLS']:.1f} s against "
        f"{conv['LS']:.1f} s).{theory} With λ = {lam:g} per millisecond (`FFRLS-20ms`) {noise}"
    )


# ------------------------------------------------------------------------ Table 3
def stability_choice(stab: pd.DataFrame, default: Mapping[str, float] = ADMITTANCES["paper B_r"]) -> str:
    """Why the chain's admittance is what it is: the admittances of the grid whose worst
    force oscillation is ten times every other's oscillate; the one with the smallest worst
    case among those the safety monitor never stopped is the choice, and whether it is the
    chain's default; the admittances with a stopped episode are named."""
    by = stab.groupby(["admittance_mass", "admittance_damping"], sort=False)
    worst = by.force_oscillation.max()
    stops = by.safety_stops.sum() if "safety_stops" in stab else worst * 0

    def name(a: tuple[float, float]) -> str:
        return f"M_r = {a[0]:g} kg, B_r = {a[1]:g} N s/m"

    ringing = [a for a in worst.index if worst[a] > 10 * worst.drop(a).max()]
    safe = worst[stops == 0]
    best = safe.idxmin() if len(safe) else worst.idxmin()
    text = "The paper gives no M_r, B_r. "
    if (stops > 0).any():
        text += (
            "The safety monitor stopped "
            + "; ".join(
                f"{int(stops[a])} of {int(by.size()[a])} episodes with {name(a)}"
                for a in worst.index
                if stops[a] > 0
            )  # fmt: skip
            + " (not a choice). "
        )
    if ringing:
        text += (
            f"With {' and with '.join(name(a) for a in ringing)} the admittance loop, closed through the "
            "2.7 Hz joint springs and the person's stiffness, "
            f"{'oscillates' if len(ringing) == 1 else 'oscillate'}; "
        )
    text += (
        f"{name(best)} has the smallest worst-case force oscillation of the "
        f"{'admittances never stopped' if (stops > 0).any() else 'grid'} (the table below) for K_h = "
        f"{stab.human_stiffness.min():g}-{stab.human_stiffness.max():g} N/m "
        f"at K_r = {values(sorted(set(stab.robot_stiffness)), 'N/m', ' and ')}. "
    )
    chosen = (float(default["admittance_mass"]), float(default["admittance_damping"])) == tuple(
        map(float, best)
    )
    text += (
        "These are the defaults"
        if chosen
        else f"The defaults are {name((default['admittance_mass'], default['admittance_damping']))}"
    )
    return text + (
        "; the choice is by stability only, not by reward (`rehab stability`, worst case over the grid; "
        "force oscillation = std of the force minus its 0.25 s moving average):"
    )


def table3_protocol(runs: pd.DataFrame, config: Mapping[str, Any]) -> str:
    """Table 3's protocol: the task, how many people, their participation, the action rate."""
    n = runs.seed.nunique()
    p, rate = float(config["participation"]), float(config["env"]["action_rate"])
    task = TASKS["reach_ac"].total_time
    step = "every control step" if rate == CONTROL_RATE else "every action"
    return (
        f"Task A → C in {task:g} s; {n} people of {'high ' if p >= 0.8 else ''}participation (p = {p:g}, "
        "drawn per seed around the participation table: K_h, B_h × U(0.7, 1.3), effort × U(0.5, 1.5), intent "
        f"lead U(−0.3, 0.3) s); the stiffness chosen {step} ({rate:g} Hz) as the paper's law runs in its "
        "loop. "
        f"Mean and 95 % CI over the {n} people; reward mean and maximum over each episode's "
        f'{round(task * CONTROL_RATE)} control steps; "mean K_r" and "time at K_min" average both axes.'
    )


def table3_reading(t3: pd.DataFrame, paired: pd.DataFrame) -> str:
    """The reading under Table 3: whether the paper's advantage of its law is reproduced
    (:func:`experiments.reporting.table3.table3_headline`), and how the policies are paired."""
    paper = t3[t3.source != "simulation"].set_index("policy").mean_reward
    held = table3_headline(t3, paired).startswith("reproduced")
    large = "large " if paper["adaptive"] > 10 * abs(paper["constant K=100"]) else ""
    return (
        f"**Reading.** The paper's {large}advantage of the adaptive law ({paper['adaptive']:.2f} against "
        f"{paper['constant K=100']:.3f}) is {'' if held else 'not '}reproduced. The two policies meet the "
        "same "
        f"{int(_law_vs_constant(paired).n)} people, so they are compared paired: each person's difference, "
        "its 95 % CI, how many people each policy wins, and a Wilcoxon signed-rank test "
        "(`results/table3_paired.csv`; `experiments.stats.paired_table`). Against constant K = 100 N/m "
        '(difference [95 % CI], wins/n, Wilcoxon p; "mm": eq. 8 and eq. 15 read with lengths in millimetres):'
    )


def table3_kmax_row(t3: pd.DataFrame) -> str:
    """The row that reads a negative estimate as minimal participation (K_max): whether it
    scores highest of the simulated rows."""
    sim = t3[t3.source == "simulation"].set_index("policy").mean_reward
    row = "adaptive (K_hat<=0 -> k_max)"
    if sim.idxmax() == row:
        return (
            f"Both rows are in the table: the second scores highest of its rows ({sim[row]:.2f}), for a "
            "reason that has nothing to do with the person's stiffness."
        )
    return (
        f"Both rows are in the table: the second scores {sim[row]:.2f}, below {sim.idxmax()} "
        f"({sim.max():.2f})."
    )


def kmin_finding(holds: bool, threshold: float) -> str:
    """README's clause on eq. 15's K_min: said as a finding only where the oracle's runs
    confirm the closed form (:func:`experiments.reporting.table3.kmin_facts`)."""
    if holds:
        return f"Eq. 15 in SI units asks for K_min for every K_h above {threshold:.2f} N/m"
    return (
        f"That eq. 15 in SI units asks for K_min for every K_h above {threshold:.2f} N/m (its closed form) "
        "is not confirmed by the oracle's runs"
    )


def follows_oracle(sim: pd.DataFrame, law: str = "adaptive (closed_loop)") -> bool:
    """The law fed by ``law``'s estimates sits at K_min as the oracle does: the oracle sits
    there (:data:`AT_K_MIN`) and the law's time there is within 0.1 of the oracle's."""
    o = sim.loc["oracle (privileged)", "at_k_min"]
    return bool(o >= AT_K_MIN and abs(sim.loc[law, "at_k_min"] - o) <= 0.1)


# ------------------------------------------------------------------ identification
def closed_loop_finding(
    ident: pd.DataFrame, headline: str, sim: pd.DataFrame, probe: Mapping[str, float]
) -> str:
    """README's finding on closed-loop identification: the probe (``probe``: amplitude in m,
    band in Hz, as the run's configuration says), whether it and instrumental variables fix
    the bias (``closed_loop`` meets the goal, K within 20 % and B within 30 %, in more than
    half of the cells and in more than any other estimator), the cell counts (``headline``)
    and whether the law fed by it sits where eq. 15 puts it (Table 3's simulated rows ``sim``)."""
    ok = (
        ident.assign(ok=(ident.k_err_counted <= GOAL_K) & (ident.b_err_counted <= GOAL_B))
        .groupby("estimator")
        .ok
    )
    counts = ok.sum()
    fixed = ok.mean()["closed_loop"] > 0.5 and counts["closed_loop"] > counts.drop("closed_loop").max()
    law = (
        "With right estimates the paper's law sits where eq. 15 puts it, at K_min."
        if follows_oracle(sim)
        else (
            "Even with these estimates the paper's law does not sit where eq. 15 puts it (at K_min "
            f"{sim.loc['adaptive (closed_loop)', 'at_k_min']:.0%} of the time, the oracle "
            f"{sim.loc['oracle (privileged)', 'at_k_min']:.0%})."
        )
    )
    return (
        f"A small known probe of the robot's reference ({probe['amplitude'] * 1000:g} mm RMS, "
        f"{probe['f_low']:g}-{probe['f_high']:g} Hz{', gated' if probe.get('gated') else ''}) and "
        "instrumental variables "
        f"{'fix' if fixed else 'do not fix'} that: {headline}. {law}"
    )


def identification_protocol(ident: pd.DataFrame, config: Mapping[str, Any]) -> str:
    """The measurement of the closed-loop identification page: the behaviours, stiffnesses,
    robots, estimators and seeds of ``config`` (the summary's ``.meta.json``), the window and
    the counted axes."""
    b = config["behaviours"]
    ramp = b["fatigue"]
    k, damping, effort = ramp["stiffness_schedule"], ramp["damping_schedule"], ramp["effort_schedule"]
    if k["end_value"] != damping["end_value"] or (k["t_start"], k["t_end"]) != (
        effort["t_start"],
        effort["t_end"],
    ):
        raise ValueError(
            "the fatigue ramp's K_h and B_h differ, or its times: say so in identification_protocol"
        )
    robot = [r for r in config["robot"] if r != "adaptive"]
    law = " and the paper's law fed by the estimator itself" if "adaptive" in config["robot"] else ""
    cells = ident.groupby(["behaviour", "estimator"]).size().unique().item()
    return (
        "**The measurement** (`results/closed_loop_identification.csv`, one row per episode; its "
        f"`_summary.csv` per cell): {word(len(b))} behaviours (follower; pushes {b['pushes']['effort']:g} N; "
        f"leads and lags the plan by {b['leads']['intent_lead']:g} s; passive at the start posture; a "
        "fatigue "
        f"ramp of K_h, B_h to {fraction(k['end_value'])} and the effort to {fraction(effort['end_value'])} "
        "over "
        f"{k['t_start']:g}-{k['t_end']:g} s; anisotropic K_y = K_x / {ANISOTROPY:g}) × K_h of "
        f"{values(config['stiffnesses'], 'N/m')} (B_h = 0.05 K_h, M_h = {MASS:g} kg) × K_r of "
        f"{values([float(r) for r in robot], 'N/m')}{law} × {word(len(config['estimators']))} estimators × "
        f"{config['seeds']} seeds; errors relative to the person's K_h(t) over t ≥ "
        f"{config['settle_time']:g} s, "
        "judged per axis: a cell's error is that of its worse axis among those with K_h ≥ 30 N/m (the task "
        f"moves along x, so y is the easier axis). Median over each behaviour's {cells} cells of that "
        "per-cell error:"
    )


def probe_choice_protocol(choice: pd.DataFrame, config: Mapping[str, Any], probe: Mapping[str, float]) -> str:
    """How the probe was chosen: the cells of ``config`` (the choice table's ``.meta.json``),
    and whether the other band (:data:`OTHER_BAND`) identifies better than the default
    (``probe``) and at what cost, read from the table's rows."""
    people = pd.DataFrame(config["people"], columns=["behaviour", "k_h"])
    band = f"{probe['f_low']:g}-{probe['f_high']:g} Hz"
    t = choice.set_index("variant")
    d, alt = t.loc[f"{probe['amplitude'] * 1000:g} mm, {band}"], t.loc[OTHER_BAND]
    median, worst = alt.k_err_median < d.k_err_median, alt.k_err_worst_cell < d.k_err_worst_cell
    better = {
        (True, True): "identifies somewhat better than the default (median and worst cell)",
        (True, False): "identifies better than the default on the median, not on the worst cell",
        (False, True): "identifies better than the default on the worst cell, not on the median",
        (False, False): "does not identify better than the default (median and worst cell)",
    }[(bool(median), bool(worst))]
    costlier = alt.mean_reward < d.mean_reward and alt.tracking_rms_mm > d.tracking_rms_mm
    return (
        "**How the probe was chosen** (`results/closed_loop_probe_choice.csv`; "
        f"{word(people.behaviour.nunique())} behaviours × K_h of {values(sorted(set(people.k_h)), 'N/m')} × "
        "K_r "
        f"of {values([float(r) for r in config['robot']], 'N/m', ' and ')} × {config['seeds']} seeds of its "
        "own "
        "per variant; median over those cells). The default band, the gated "
        f"{band}, was chosen for the loop's safety (the last section of this page), not from this table; "
        "the prior was first picked on a run of this table on the grid's own seeds. The committed table "
        "reruns it on seeds the grid does not use, where "
        f"{OTHER_BAND.split(', ')[1].removesuffix(' Hz')} Hz {better} "
        + (
            "at a larger probe cost (its reward and tracking columns). "
            if costlier
            else "at no larger probe cost (its reward and tracking columns). "
        )
        + "A user who prefers accuracy, and whose robot stays stiff enough, passes a spec dict with "
        "another band:"
    )


# ------------------------------------------------------------ §3.2, Figs. 8-10
def _wrong_stiffnesses(check: pd.DataFrame) -> str:
    """'K_d = 0, 2 K_d(t), constant 10 and 400 N/m': the stiffnesses commanded besides eq. 17's."""
    names = [n for n in dict.fromkeys(check.simulated_stiffness) if n != TRUE_STIFFNESS]
    constant = [n.removeprefix("constant ").removesuffix(" N/m") for n in names if n.startswith("constant ")]
    others = [n for n in names if not n.startswith("constant ")]
    return ", ".join(others + ([f"constant {' and '.join(constant)} N/m"] if constant else []))


def variable_check_protocol(check: pd.DataFrame) -> str:
    """The paper's §3.2 bound (met by every run whatever it commands, or not) and the check
    that replaces it: its tolerance, its two admittances, the stiffnesses commanded."""
    runs = check.drop_duplicates(["admittance", "simulated_stiffness"])
    met = runs.within_paper_bound.astype(bool)
    bound = runs.paper_error_bound.max()
    paper = check[check.admittance == "paper B_r"].iloc[0]
    light = check[check.admittance == "light B_r"].iloc[0]
    if met.all():
        verdict = (
            "cannot fail here: it is met by every run below, whatever stiffness the robot commands, because "
            "at "
            f"eq. 17's {EQ17_OMEGA:g} rad/s the admittance damping (B_r w = "
            f"{paper.admittance_damping * EQ17_OMEGA:g} "
            "N/m) swamps K_d in [0, 20] N/m and the joint error only measures the inner position loop"
        )
    else:
        verdict = f"is met by {int(met.sum())} of {len(runs)} runs below"
    return (
        f"The paper's check of §3.2, a steady-state joint error under {bound:g}, {verdict} "
        "(`results/variable_impedance.csv`: the eq. 17 run's joint errors with the worst of the "
        "wrong-stiffness runs beside). The check that replaces it predicts the handle's deviation from X_d "
        "by "
        "integrating the commanded admittance M_r dx'' + B_r dx' + K(t) dx = F (the measured force, the "
        "chain's own discretisation) and compares it with the simulated deviation (normalised RMS error over "
        f"t >= {SETTLE_TIME:g} s; it fits when <= {check.tolerance.max():g}). It is run at the paper's B_r "
        "and "
        f"at a light admittance where K_d matters (M_r = {light.admittance_mass:g} kg, B_r = "
        f"{light.admittance_damping:g} N s/m: B_r w = {light.admittance_damping * EQ17_OMEGA:g} N/m), for "
        "the "
        f"robot commanding eq. 17's K_d(t) and wrong stiffnesses ({_wrong_stiffnesses(check)}), each "
        "predicted "
        "with every assumed stiffness (`results/variable_impedance_check.csv`; a test fails if it stops "
        "telling "
        "the right stiffness from a wrong one):"
    )


def variable_check_right(check: pd.DataFrame) -> str:
    """What the right prediction misses (the position loop, mm) and whether the check can
    confirm the stiffest impedance commanded."""
    right = check[check.expected.astype(bool)]
    loop_mm = right.prediction_nrmse * right.deviation_rms_m * 1000
    constants = [n for n in dict.fromkeys(right.simulated_stiffness) if n.startswith("constant ")]
    stiffest = max(constants, key=lambda n: float(n.split()[1]))
    stiff = right[right.simulated_stiffness == stiffest]
    dev = stiff.deviation_rms_m * 1000
    misses = not stiff.fits.astype(bool).any()
    compliant = right[right.simulated_stiffness != stiffest].fits.astype(bool).all()
    return (
        "A prediction's error for the right stiffness is what the position loop adds "
        f"({span(loop_mm.min(), loop_mm.max(), 1)} mm RMS); for K = {stiffest.split()[1]} N/m the deviation "
        f"is itself {span(dev.min(), dev.max(), 1)} mm RMS, "
        + (
            "so even the right prediction misses the tolerance there"
            if misses
            else "and the right prediction fits there too"
        )
        + ": the check confirms "
        + ("compliant impedances" if compliant else "not every compliant impedance")
        + (", not stiff ones." if misses else " and stiff ones.")
    )


def compensation_reading(comp: pd.DataFrame, chosen: float = 1.0, short: float = 0.2) -> str:
    """The deflection compensation on the passive-limb move: a short time constant, none and
    the chosen one (``compensation_time_constant`` in s; errors in mm, force in N)."""
    c = comp.set_index("compensation_time_constant")
    return (
        f"T = {short:.1f} s rings ({c.loc[short, 'max_error_mm']:.1f} mm), no compensation sags "
        f"({c.loc[0.0, 'max_error_mm']:.1f} mm), T = {chosen:.1f} s tracks within "
        f"{c.loc[chosen, 'max_error_mm']:.1f} mm under {c.loc[chosen, 'max_force_n']:.0f} N."
    )


# --------------------------------------------------------------- sensitivity map
def _seeds(sens: pd.DataFrame) -> int:
    """The seeds per cell of the sensitivity map (one count for every cell)."""
    n = sens.groupby(["behaviour", "human_stiffness", "policy"]).seed.nunique().unique()
    return int(n.item())


def smallest_p(n: int) -> float:
    """The smallest two-sided Wilcoxon signed-rank p that ``n`` pairs can give (all of one sign)."""
    return wilcoxon_p(np.arange(1.0, n + 1))


def sensitivity_protocol(sens: pd.DataFrame, behaviours: Mapping[str, Mapping[str, Any]]) -> str:
    """The map's protocol: seeds per cell, B_h, and the five explicit behaviour models of
    ``behaviours`` (the run's configuration)."""
    explicit = ("follower", "effort", "leading", "lagging", "passive")
    return (
        f"Mean reward of the adaptive law minus that of constant K = 100 N/m ({_seeds(sens)} seeds per cell) "
        f"over the person's stiffness (B_h = {DAMPING_RATIO:g} K_h) and {word(len(explicit))} explicit "
        "behaviour "
        "models (`follower`: intent on the plan, no effort, where eq. 9 holds exactly; `effort`: plus "
        f"{behaviours['effort']['effort']:g} N along the task; `leading` / `lagging`: intent "
        f"{behaviours['leading']['intent_lead']:g} s ahead / behind the plan; `passive`: intent at the start "
        "posture):"
    )


def sensitivity_paired_protocol(sens: pd.DataFrame) -> str:
    """The paired table's legend: seeds per cell and the smallest Wilcoxon p they allow."""
    n = _seeds(sens)
    p = smallest_p(n)
    return (
        f"Paired over each cell's {n} seeds (wins/seeds; * where the paired 95 % CI excludes zero; with "
        f"{word(n)} seeds the smallest two-sided Wilcoxon p is {p:g}"
        + (", so only the CI can decide" if p > 0.05 else "")
        + (
            "; † instead where the safety monitor stopped an episode of either policy: no verdict"
            if "safety_stops" in sens and sens.safety_stops.fillna(0).any()
            else ""
        )
        + "; the power and error terms per cell are in `results/sensitivity_paired.csv`):"
    )


def _from(mask: pd.Series) -> float | None:
    """The K_h from which ``mask`` holds and below which it does not (None if no such K_h)."""
    on = mask[mask].index
    return float(on.min()) if len(on) and (mask.index >= on.min()).tolist() == mask.tolist() else None


def _upto(mask: pd.Series) -> float | None:
    """The K_h up to which ``mask`` holds and above which it does not (None if no such K_h)."""
    on = mask[mask].index
    return float(on.max()) if len(on) and (mask.index <= on.max()).tolist() == mask.tolist() else None


def sensitivity_behaviours(sens: pd.DataFrame) -> str:
    """Where the law's mean advantage over constant K = 100 is positive and negative among
    the five explicit behaviours, each bound read from the map (the K_h where the sign
    changes, the extremes), the follower's spread and whether the oracle is best there."""
    adv = advantage(sens)
    positive, negative, other = [], [], []
    lag, lead, passive, effort = (adv.loc[b] for b in ("lagging", "leading", "passive", "effort"))
    if (k := _from(lag > 0)) is not None:
        positive.append(f"where the person lags the plan (K_h ≥ {k:g} N/m, up to {lag.max():+.1f})")
    else:
        other.append("lagging")
    k = _upto(passive > 0)
    if k is not None and (passive[passive.index > k] < 0).all() and (passive.index > k).any():
        positive.append(f"with a soft passive limb (K_h ≤ {k:g} N/m)")
        stiffer = passive[passive.index > k].min()
    else:
        other.append("passive")
    if (k := _from(lead < 0)) is not None:
        negative.append(
            f"with a person who leads the plan (K_h ≥ {k:g} N/m, down to {minus(f'{lead.min():.2f}')})"
        )
    else:
        other.append("leading")
    if "passive" not in other:
        negative.append(f"with a stiffer passive limb (down to {minus(f'{stiffer:.1f}')})")
    if (effort < 0).all():
        negative.append("with a person who pushes")
    elif (effort > 0).all():
        positive.append("with a person who pushes")
    else:
        other.append("effort")
    parts = []
    if positive:
        parts.append(f"is positive {listing(positive)}")
    if negative:
        parts.append(f"{'it ' if positive else ''}is negative {listing(negative)}")
    parts += [
        f"for {b} it ranges from {minus(f'{adv.loc[b].min():.2f}')} to {adv.loc[b].max():+.2f}" for b in other
    ]
    follower = adv.loc["follower"].abs().max()
    follower_runs = sens[sens.behaviour == "follower"]
    cells = follower_runs.groupby(["human_stiffness", "policy"]).mean_reward.mean().unstack()
    stopped = _stopped_cells(follower_runs, ["human_stiffness"]).reindex(cells.index, fill_value=False)
    judged = cells[~stopped]  # no "best" where the safety monitor stopped an episode
    best = int((judged.idxmax(axis=1) == "oracle (privileged)").sum())
    small = (
        f"For a follower the differences are small (< {(math.floor(follower * 100) + 1) / 100:g}) because "
        "nothing "
        "excites the identification"
        if follower < 0.05
        else f"For a follower the differences reach {follower:.2f}"
    )
    oracle = "in every cell" if best == len(cells) else f"in {best} of {len(cells)} cells"
    if stopped.any():
        oracle += f" ({int(stopped.sum())} with an episode the safety monitor stopped not judged)"
    every = _stopped_cells(sens)
    stops = (
        f" In {int(every.sum())} of the map's {len(every)} cells the safety monitor stopped an episode, "
        "whose reward carries the stop penalty (no verdict there)."
        if every.any()
        else ""
    )
    return (
        "Among the first five behaviours the mean difference (the map above) "
        + "; ".join(parts)
        + f". {small}; there the oracle is best {oracle}. Which policy is better is decided by the behaviour "
        "model, as DESIGN.md §3 warns; all are reported." + stops
    )


def _stopped_cells(sens: pd.DataFrame, keys: Sequence[str] = ("behaviour", "human_stiffness")) -> pd.Series:
    """Per cell (``keys`` of the sensitivity runs): whether the safety monitor stopped any of its
    episodes (none for runs written before it)."""
    groups = sens.groupby(list(keys))
    if "safety_stops" not in sens:
        return groups.size() < 0
    return groups.safety_stops.sum() > 0


def sensitivity_reactive_protocol(sens: pd.DataFrame, behaviours: Mapping[str, Mapping[str, Any]]) -> str:
    """The reacting behaviours' protocol: their efforts and intent, the session's trials, seeds."""
    return (
        f"The reacting behaviours (`slacker`: {behaviours['slacker']['effort']:g} N of effort that slacks "
        "with "
        f"the robot's assistance; `fatigues`: {behaviours['fatigues']['effort']:g} N that tires with use; "
        f"`learner`: {fraction(behaviours['learner']['intent_gain'])} the plan's intent and a command "
        "learned "
        f"from its errors, the cell being the last trial of a {SESSION_TRIALS['learner']}-trial session "
        "under "
        f"the policy), the law minus constant K = 100 paired over the cell's {_seeds(sens)} seeds:"
    )


# ---------------------------------------------------------- the participation sweep
def _sweep_seeds(summary: pd.DataFrame) -> int:
    return int(summary.n_seeds.unique().item())


def sweep_protocol(summary: pd.DataFrame) -> str:
    """The shipped sweep: how many runs (policies × participation levels × seeds)."""
    n = _sweep_seeds(summary)
    runs = summary.policy.nunique() * summary.participation.nunique() * n
    return (
        'The shipped example answers "at which participation does each policy pay off?" '
        f"(`results/sweeps/participation/`, {runs} runs, {n} seeds each; regenerate with `rehab sweep "
        "experiments/sweeps/participation.yaml`, it is not part of `make demo`; the benchmarks `rehab "
        "bench`, "
        "`python -m experiments.benchmarks.sweep_bench` and `python -m "
        "experiments.benchmarks.train_benchmark` "
        "are not either):"
    )


def sweep_means(summary: pd.DataFrame) -> str:
    return (
        f"These are means of {_sweep_seeds(summary)} seeds; the paired table says which differences the "
        "seeds "
        "support."
    )


def sweep_paired_protocol(summary: pd.DataFrame) -> str:
    n = _sweep_seeds(summary)
    return (
        f"Paired over the {n} seeds against constant K = 100 (`summary_paired.csv`, written by `rehab sweep "
        "summarize` beside `summary.csv` for any sweep with a policy axis; baseline `constant:100` when the "
        f"sweep ran it; differences [95 % CI], wins/seeds, Wilcoxon p, whose smallest value with {n} seeds "
        "is "
        f"{smallest_p(n):g}):"
    )


def sweep_bench_protocol(config: Mapping[str, Any]) -> str:
    return (
        "**Parallel efficiency** on this 2-core machine (`python -m experiments.benchmarks.sweep_bench`, "
        f"{config['runs']} runs of one episode each, from scratch: pool or Ray start-up included; "
        "`results/sweep_bench.csv`):"
    )


# ------------------------------------------------------------------------- blocks
def prose_blocks(results: Path) -> dict[str, str]:
    """The blocks of this module whose tables exist, by name."""
    out: dict[str, str] = {}
    t2 = pd.read_csv(results / "table2.csv")
    out |= {
        "table2_finding": table2_finding(t2),
        "table2_seeds": table2_seeds(t2),
        "table2_agrees": table2_agrees(t2),
    }
    out["stability_choice"] = stability_choice(pd.read_csv(results / "admittance_stability.csv"))
    t3 = pd.read_csv(results / "table3.csv")
    out["table3_kmax_row"] = table3_kmax_row(t3)
    if (results / "table3_runs.csv").exists():
        out["table3_protocol"] = table3_protocol(
            pd.read_csv(results / "table3_runs.csv"), read_meta(results / "table3_runs.csv")["config"]
        )
    if (results / "table3_paired.csv").exists():
        out["table3_reading"] = table3_reading(t3, pd.read_csv(results / "table3_paired.csv"))
    summary = results / "closed_loop_identification_summary.csv"
    if summary.exists():
        config = read_meta(summary)["config"]
        out["identification_protocol"] = identification_protocol(pd.read_csv(summary), config)
        choice = results / "closed_loop_probe_choice.csv"
        out["probe_choice_protocol"] = probe_choice_protocol(
            pd.read_csv(choice), read_meta(choice)["config"], config["estimators"]["closed_loop"]["probe"]
        )
    if (results / "variable_impedance_check.csv").exists():
        check = pd.read_csv(results / "variable_impedance_check.csv")
        out["variable_check_protocol"] = variable_check_protocol(check)
        out["variable_check_right"] = variable_check_right(check)
    out["compensation_reading"] = compensation_reading(pd.read_csv(results / "deflection_compensation.csv"))
    sens = pd.read_csv(results / "sensitivity.csv")
    behaviours = read_meta(results / "sensitivity.csv")["config"]["behaviours"]
    out["sensitivity_protocol"] = sensitivity_protocol(sens, behaviours)
    out["sensitivity_paired_protocol"] = sensitivity_paired_protocol(sens)
    out["sensitivity_behaviours"] = sensitivity_behaviours(sens)
    out["sensitivity_reactive_protocol"] = sensitivity_reactive_protocol(sens, behaviours)
    sweep = results / "sweeps" / "participation" / "summary.csv"
    if sweep.exists():
        s = pd.read_csv(sweep)
        out |= {"sweep_protocol": sweep_protocol(s), "sweep_means": sweep_means(s)}
        out["sweep_paired_protocol"] = sweep_paired_protocol(s)
    if (results / "sweep_bench.csv").exists():
        out["sweep_bench_protocol"] = sweep_bench_protocol(read_meta(results / "sweep_bench.csv")["config"])
    return out
