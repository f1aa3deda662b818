# rl_zoo3 layout: hyperparameters keyed by env id. Used by `rehab train --algo ppo` and by
# `rl_zoo3 train --algo ppo --env rehab_env/RehabArm-v0 --gym-packages rehab_env --conf-file hyperparams/ppo.yml`.
# 64 arms (`rehab train` steps them as one BatchedRehabArm), a rollout of 32 x 64 = 2048 steps.
# gamma = gae_lambda = 0.9: a horizon of ~10 actions (1 s); eq. 8 pays each action within the
# action itself, and with 0.99 the same budget did not beat the paper's law
# (`python -m experiments.benchmarks.train_benchmark`, README "Budget").
rehab_env/RehabArm-v0:
  n_timesteps: !!float 98304
  policy: 'MlpPolicy'
  n_envs: 64
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  env_kwargs:
    human_distribution: train
  n_steps: 32
  batch_size: 512
  gae_lambda: 0.9
  gamma: 0.9
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 1e-3
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"
# RehabArm-v1 (a person with every feature and a task across the workspace drawn per episode,
# an observation relative to the handle): v0's settings, not tuned on v1, with twice the budget
# for the wider population (chosen before training, not iterated on any suite). The arms draw
# a task each, so `rehab train --env v1` steps single envs (DummyVecEnv).
rehab_env/RehabArm-v1:
  n_timesteps: !!float 196608
  policy: 'MlpPolicy'
  n_envs: 64
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  env_kwargs:
    observation: v1
    person_distribution: every_feature
    task_distribution: workspace
  n_steps: 32
  batch_size: 512
  gae_lambda: 0.9
  gamma: 0.9
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 1e-3
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"
