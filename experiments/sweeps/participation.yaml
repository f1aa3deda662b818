# Does the paper's adaptive law, or a learned policy, pay off at some participation level?
# Reward (eq. 8) against participation for every policy, 3 seeds per condition.
#   rehab sweep experiments/sweeps/participation.yaml           # into results/sweeps/participation
#   rehab sweep experiments/sweeps/participation.yaml --backend ray --address auto
name: participation
grid:
  policy: [constant:100, adaptive, oracle, model:agents/models/sac, model:agents/models/ppo]
  participation: [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
  seed: [0, 1, 2]
fixed:
  action_rate: 10.0
