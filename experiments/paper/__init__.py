"""The paper's experiments: each writes its tables and figures into ``results/``.

Modules:
    demo            a short simulated movement under position control
    table2          band stiffness identification (Table 2) and its scenarios
    identification  closed-loop identification of every estimator
    stability       the admittance (M_r, B_r) stability check
    table3          constant against adaptive stiffness (Table 3, Fig. 13) and its variants
    figures         Fig. 12 (participation) and Figs. 8-10 (variable impedance)
    sensitivity     where the adaptive law beats constant stiffness, over the person
    sessions        30-trial sessions of adapting people (slacking, learning, fatigue)
    probe_safety    why the old identification probe could destabilise, what the gated one costs
"""
