"""The pages that carry generated blocks (README.md and docs/**/*.md) and the blocks that come
from the code rather than from ``results/``.

A generated block is the text between ``<!-- name -->`` and ``<!-- /name -->``, the opening
marker on a line of its own (indented inside a list item: the content and the closing marker
are then indented alike); :func:`experiments.reporting.report.readme_blocks` renders every block by
name, :func:`fill_blocks` writes them into a page, and ``rehab report`` (through
:func:`experiments.reporting.report.update_readme`) rewrites every page that carries one.

The environment's page is generated the way Gymnasium generates its environment pages: from
the class docstring of :class:`rehab_env.env.RehabArmEnv` (:func:`env_reference`).
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from controllers.identification import ESTIMATORS
from experiments.io import read_meta
from experiments.paper.table2 import CONTROL_RATE, SCENARIOS, WINDOW_START
from rehab_env.env import RehabArmEnv

#: The estimators' initial covariance, P(0) = 1e4 I: a trace a hundred times its entry is wound up.
P0 = 1e4

#: ``<!-- name -->`` ... ``<!-- /name -->``: a generated block, its name and the indentation of
#: its opening marker (a block inside a list item is indented as the item's text is).
BLOCK = re.compile(
    r"^(?P<indent>[ \t]*)<!-- (?P<name>\w+) -->\n(?:(?P<body>.*?)\n)?[ \t]*<!-- /(?P=name) -->", re.S | re.M
)

#: Sphinx roles of the docstrings (``:class:`~a.b.C```), written as code in Markdown.
_ROLE = re.compile(r":(?:mod|class|func|meth|attr|data|obj):`~?([^`]+)`")


def block_pages(root: Path) -> list[Path]:
    """README.md and every Markdown page under ``root / "docs"``, in a stable order."""
    readme = root / "README.md"
    pages = sorted((root / "docs").rglob("*.md")) if (root / "docs").is_dir() else []
    return ([readme] if readme.exists() else []) + pages


def _indented(content: str, indent: str) -> str:
    """``content`` with ``indent`` before each of its non-empty lines."""
    return "\n".join(indent + line if line else line for line in content.split("\n"))


def _dedented(body: str, indent: str) -> str:
    """A block's ``body`` as written on the page, less its marker's ``indent`` on each line."""
    return "\n".join(line.removeprefix(indent) for line in body.split("\n"))


def fill_blocks(text: str, blocks: Mapping[str, str]) -> str:
    """``text`` with every block whose name is in ``blocks`` replaced by its content; a page may
    carry a block more than once (each copy is filled), and unknown names are left alone. The
    content and the closing marker take the opening marker's indentation, so a block inside a
    list item stays in the item."""

    def fill(match: re.Match[str]) -> str:
        name, indent = match.group("name"), match.group("indent")
        if name not in blocks:
            return match.group(0)
        return f"{indent}<!-- {name} -->\n{_indented(blocks[name], indent)}\n{indent}<!-- /{name} -->"

    return BLOCK.sub(fill, text)


def page_blocks(text: str) -> dict[str, list[str]]:
    """The blocks a page carries: name -> the content of each copy, in order (less the
    indentation of its opening marker)."""
    found: dict[str, list[str]] = {}
    for match in BLOCK.finditer(text):
        body = _dedented(match.group("body") or "", match.group("indent"))
        found.setdefault(match.group("name"), []).append(body)
    return found


_OPENING = re.compile(r"^[ \t]*<!-- \w+ -->[ \t]*$")
_CLOSING = re.compile(r"^[ \t]*<!-- /\w+ -->(?P<rest>.*)$")


def without_markers(text: str) -> str:
    """``text`` as the documentation site renders it: the blocks' markers taken out, the text
    after a closing marker joined to the block's last line (``...10 people\n<!-- /x -->.``
    reads ``...10 people.``), so a block inside a paragraph or a list item stays in it
    (Markdown would end the paragraph at an HTML comment that starts a line)."""
    lines: list[str] = []
    for line in text.split("\n"):
        if _OPENING.match(line):
            continue
        if closing := _CLOSING.match(line):
            rest = closing.group("rest")
            if rest.strip() and lines:
                lines[-1] += rest
            elif rest.strip():
                lines.append(rest)
            continue
        lines.append(line)
    return "\n".join(lines)


def update_pages(root: Path, blocks: Mapping[str, str]) -> list[Path]:
    """Rewrite the blocks of every page of :func:`block_pages`; returns the pages that changed."""
    changed = []
    for page in block_pages(root):
        old = page.read_text()
        new = fill_blocks(old, blocks)
        if new != old:
            page.write_text(new)
            changed.append(page)
    return changed


def docstring_markdown(doc: str, level: int = 2) -> str:
    """A numpy-layout docstring as Markdown: dedented, Sphinx roles as code, its ``## ``
    headings moved to ``level`` (the page's own title is level 1), each followed by a blank
    line (so a table right under a heading stays a table)."""
    text = _ROLE.sub(lambda m: f"`{m.group(1)}`", inspect.cleandoc(doc))
    text = re.sub(r"^## (.*)\n(?!\n)", "#" * level + r" \1\n\n", text, flags=re.M)
    return text.strip()


def env_reference() -> str:
    """The page of ``rehab_env/RehabArm-v0``: the class docstring of ``RehabArmEnv``, its first
    line as the summary, its sections (action and observation spaces, rewards, starting
    state, episode end, arguments, info) as the page's sections."""
    doc = RehabArmEnv.__doc__
    if not doc:
        raise ValueError("rehab_env.env.RehabArmEnv has no docstring: its page is generated from it")
    return docstring_markdown(doc)


def code_blocks() -> dict[str, str]:
    """The generated blocks that come from the code, not from ``results/``."""
    return {"rehab_arm_v0_docstring": env_reference()}


def results_index(results: Path) -> str:
    """Every table of ``results/`` (its rows and the commit that wrote it, from its
    ``.meta.json``) and every figure, as a Markdown table: the index of the reproduction."""
    rows = ["| file | rows | written at commit |", "|---|---|---|"]
    for table in sorted(results.rglob("*.csv")):
        meta = read_meta(table)
        name = table.relative_to(results).as_posix()
        if meta:
            sha = str(meta.get("git_sha", "–"))
            commit = sha[:10] + ("-dirty" if sha.endswith("-dirty") else "")
            rows.append(f"| `{name}` | {meta.get('rows', '–')} | `{commit}` |")
        else:
            rows.append(f"| `{name}` | – | – |")
    figures = ", ".join(f"`{p.relative_to(results).as_posix()}`" for p in sorted(results.rglob("*.png")))
    return "\n".join(rows) + f"\n\nFigures: {figures}."


# ------------------------------------------------ readings that were typed by hand
def _sci(x: float, digits: int = 1) -> str:
    """1.7e7 (``digits`` decimals of mantissa; 1e5 with none), the exponent unpadded."""
    mantissa, exponent = f"{x:.{digits}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _signed(x: float) -> str:
    """-0.2 with the typographic minus sign."""
    return f"{x:.1f}".replace("-", "−")


def table2_scenarios_bullets(t2: pd.DataFrame) -> str:
    """What the step, ramp, hold and closed-loop scenarios of ``table2.csv`` show, one bullet
    each; every number and every comparison word ("tracks", "worse than", "best", "stays
    under", "within about 1 N/m") is read from the simulated rows (N/m unless stated)."""
    sim = t2[t2.source == "simulation"]
    s = {name: g.set_index("estimator") for name, g in sim.groupby("scenario", sort=False)}
    memory = 1.0 / (1.0 - ESTIMATORS["FFRLS"]["lam"])  # samples
    robust = ESTIMATORS["FFRLS-robust"]

    step = s["step"].tracking_rms
    lead = "tracks" if step["FFRLS"] < step[["LS", "RLS"]].min() else "does not track better"
    lag = "where LS and RLS lag" if lead == "tracks" else "than LS and RLS"
    bullets = [
        f"- *Step*: FFRLS {lead} ({step['FFRLS']:.1f} N/m RMS) {lag} ({step['LS']:.1f} / "
        f"{step['RLS']:.1f} N/m); the robust preset, with its {robust['memory_time']:g} s memory, "
        f"tracks at {step['FFRLS-robust']:.1f} N/m."
    ]

    ramp, bias = s["ramp"].tracking_rms, s["ramp"].bias["FFRLS"]
    fails = ramp["FFRLS"] > ramp[["LS", "RLS"]].min()
    shoots = "over-shoots" if bias > 0 else "under-shoots"
    than = "worse than" if ramp["FFRLS"] > ramp[["LS", "RLS"]].max() else "against"
    best = ramp.idxmin()
    bullets.append(
        f"- *Ramp*: the issue's expectation {'fails' if fails else 'holds'} for FFRLS: with "
        f"{memory / CONTROL_RATE:g} s of memory it {shoots} the ramp (a mean error of {bias:+.1f} N/m "
        f"over t ≥ {WINDOW_START:g} s, {ramp['FFRLS']:.1f} N/m RMS), {than} LS and RLS "
        f"({ramp['LS']:.1f} / {ramp['RLS']:.1f})"
        + (
            f": over {memory:g} samples of a smooth move the stiffness and damping columns "
            "(position error and velocity) are nearly collinear and trade off against each other."
            if fails
            else "."
        )
        + (
            f" The robust preset tracks best ({ramp[best]:.1f} N/m)."
            if best == "FFRLS-robust"
            else f" The best tracker is {best} ({ramp[best]:.1f} N/m)."
        )
    )

    hold, seconds = s["hold"], SCENARIOS["hold"].hold_end
    trace, bound, worst = hold.hold_max_trace_p, robust["trace_max"], hold.hold_max_error.max()
    still = "errors < 1 N/m" if worst < 1.0 else f"errors up to {worst:.1f} N/m"
    bullets.append(
        f"- *Hold*: eq. 7 {'winds up' if trace['FFRLS'] > 100 * P0 else 'does not wind up'}: "
        f"trace(P) of FFRLS reaches {_sci(trace['FFRLS'])} in {seconds:g} s "
        f"({_sci(trace['FFRLS-20ms'])} for `FFRLS-20ms`); the robust preset "
        f"{'stays under' if trace['FFRLS-robust'] <= bound else 'exceeds'} its bound "
        f"({_sci(trace['FFRLS-robust'])} {'≤' if trace['FFRLS-robust'] <= bound else '>'} {_sci(bound, 0)}). "
        f"Over {seconds:g} s the wound-up estimates have not yet jumped ({still}), but any "
        "disturbance would now move them by P φ e."
    )

    loops = [name for name in s if name.startswith("closed_loop")]
    k_r = [SCENARIOS[name].robot_stiffness for name in loops]
    biases = {e: [s[name].bias[e] for name in loops] for e in ("LS", "RLS", "FFRLS")}
    spread = max(max(b) - min(b) for b in biases.values())
    same = spread < 1.0
    pairs = ", ".join(f"{e} " + " / ".join(_signed(b) for b in values) for e, values in biases.items())
    bullets.append(
        f"- *Closed loop*: the bias {'does not depend' if same else 'depends'} on the robot's "
        f"compliance here: each estimator's bias is "
        + (
            f"the same at K_r = {' and '.join(f'{k:g}' for k in k_r)} N/m within about 1 N/m"
            if same
            else f"different at K_r = {' and '.join(f'{k:g}' for k in k_r)} N/m, by up to {spread:.1f} N/m"
        )
        + f" ({pairs} N/m). A band is a spring toward a fixed point, so the regression is well "
        "posed; with a person whose force is not a spring toward the plan it is not ([Table 3](table3.md))."
    )
    return "\n".join(bullets)


def table2_blocks(results: Path) -> dict[str, str]:
    """The readings of the Table 2 page that read ``results/table2.csv``."""
    return {"table2_scenarios_bullets": table2_scenarios_bullets(pd.read_csv(results / "table2.csv"))}
