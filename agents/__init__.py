"""Learned stiffness policies trained with stable-baselines3, and the one policy registry.

Modules:
    config    training configuration from the rl_zoo3-layout YAML in hyperparams/
    policy    SB3Policy: a trained run directory behind the shared policy interface; ALGORITHMS
    registry  policy names (constant:K, adaptive[:ESTIMATOR], oracle, model:PATH) -> policies
    train     training with Monitor, EvalCallback, VecNormalize and TensorBoard logs
"""
