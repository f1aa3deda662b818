# rl_zoo3 layout: hyperparameters keyed by env id. Used by `rehab train --algo sac` and by
# `rl_zoo3 train --algo sac --env rehab_env/RehabArm-v0 --gym-packages rehab_env --conf-file hyperparams/sac.yml`.
# 8 arms (`rehab train` steps them as one BatchedRehabArm), 4 gradient steps per step of the
# 8 arms: 0.5 gradient steps per transition, half the time of one per transition at the same
# held-out reward (`python -m experiments.benchmarks.train_benchmark --algo sac`, README "Budget").
rehab_env/RehabArm-v0:
  n_timesteps: !!float 20000
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    human_distribution: train
  learning_rate: !!float 1e-3
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"
# RehabArm-v1 (a person with every feature and a task across the workspace drawn per episode,
# an observation relative to the handle): v0's settings, not tuned on v1, with three times the
# budget for the wider population (chosen before training, not iterated on any suite). The
# arms draw a task each, so `rehab train --env v1` steps single envs (DummyVecEnv).
rehab_env/RehabArm-v1:
  n_timesteps: !!float 60000
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    observation: v1
    person_distribution: every_feature
    task_distribution: workspace
  learning_rate: !!float 1e-3
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[64, 64])"
