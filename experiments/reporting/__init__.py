"""Markdown from ``results/``: results/REPORT.md and the generated blocks of README and the docs.

Modules:
    pages      the pages with generated blocks, the environment page from its docstring, the results index
    markdown   table helpers: markdown tables with intervals, paired tables in wide form
    table3     blocks of Table 3: the table, its headline, variants, the a2 sweep, what decides it
    bench      blocks of the performance page: rehab bench's goals and readings
    report     results/REPORT.md, the paper's tables and readings, README's generated blocks
    prose      the paragraphs that read results: Table 2, Table 3, identification, §3.2, sensitivity, sweeps
    training   blocks on training and the comparison: the budget benchmark, the shipped models
    people     blocks on the reacting person: sessions, reactive rows, gallery
    optimum    blocks on the optimum: what it is, regret per policy, the planner's cost
    scorecard  blocks on the score card: every policy on every suite, the regret goal
    sweeps     blocks on the shipped training study
    safety     blocks on safety: the monitor's limits, the fuzz grid, the probe's safety and cost
"""
