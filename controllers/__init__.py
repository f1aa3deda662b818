"""Plain-numpy control maths for the rehabilitation robot (no MuJoCo, no Gymnasium).

Modules:
    kinematics  forward / inverse kinematics and Jacobian of the 2-link planar arm (eqs. 1-4)
    trajectory  quintic (minimum-jerk) point-to-point plans and the paper's task presets
    estimation  LS, RLS and FFRLS identification of the person's impedance (eqs. 5-7)
"""
