# rl_zoo3 layout: hyperparameters keyed by env id. Used by `rehab train --algo ppo` and by
# `rl_zoo3 train --algo ppo --env rehab_env/RehabArm-v0 --gym-packages rehab_env --conf-file hyperparams/ppo.yml`.
rehab_env/RehabArm-v0:
  n_timesteps: !!float 80000
  policy: 'MlpPolicy'
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  env_kwargs:
    human_distribution: train
  n_steps: 256
  batch_size: 128
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"
