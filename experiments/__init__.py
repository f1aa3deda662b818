"""Experiments that reproduce the paper's tables and figures; the ``rehab`` CLI.

Modules:
    cli               the ``rehab`` command line (``python -m experiments``)
    demo              a short simulated movement under position control
    table2            band stiffness identification (Table 2) and its scenarios
    identification    closed-loop identification of every estimator
    stability         the admittance (M_r, B_r) stability check
    table3            constant against adaptive stiffness (Table 3, Fig. 13)
    paper_figures     Fig. 12 (participation) and Figs. 8-10 (variable impedance)
    sensitivity       where the adaptive law beats constant stiffness, over the person
    sessions          30-trial sessions of adapting people (slacking, learning, fatigue)
    compare           learned against analytic policies on the held-out people
    optimum           the optimum (CEM through the simulator, privileged) and every policy's regret
    heldout           the held-out people (experiments/data/heldout_humans.json)
    suites            named benchmark suites of episodes; the test people (experiments/data/test_people.json)
    scorecard         a policy's score card on the suites, paired against the law and the optimum
    sweep             batch sweeps on a local pool or Ray
    train_sweep       training sweeps: algorithm x seed x settings, trained, evaluated, resumable
    rl_stats          RL-grade statistics over a training sweep (after rliable): IQM, P(improvement)
    sweep_bench       the sweeps' parallel efficiency
    bench             speed against raw MuJoCo and Reacher-v5
    train_benchmark   wall time of a training run and whether it beats the paper's law
    report            results/REPORT.md and README's generated tables
    report_training   README's blocks on training: the budget benchmark, the shipped models
    report_people     README's blocks on the reacting person: sessions, reactive rows, gallery
    report_optimum    README's blocks on the optimum: regret per policy, the planner's cost
    report_scorecard  README's blocks on the score card: every policy on every suite, the regret goal
    report_sweeps     README's blocks on the shipped training study
    episodes          one policy episode as a tidy table, and its metrics
    episode           one episode of a policy as a plot, a table and a video (`rehab episode`)
    io                tables with metadata, figures, printed tables with units
    parallel          seeded jobs on all cores
    stats             confidence intervals (Student t, bootstrap), paired tests, interval and verdict words
"""
