# SAC against PPO, passivity filter off and on, 10 seeds each: 40 training runs at the budgets of
# hyperparams/{sac,ppo}.yml (SAC 20000 steps on 8 batched arms, PPO 98304 steps on 64), each
# evaluated on 20 in-distribution held-out people beside the paper's law (same people, same
# seeds). The unit of the statistics is the run (rl_stats resamples whole runs): 10 per configuration.
#   rehab sweep experiments/sweeps/training.yaml                    # into results/sweeps/training
#   rehab sweep experiments/sweeps/training.yaml --backend ray --address auto
#   rehab sweep summarize results/sweeps/training                   # the RL statistics again
name: training
kind: training
grid:  # seed first: the runs go seed by seed, so a sweep stopped early is still balanced
  seed: [0, 1000, 2000, 3000, 4000, 5000, 6000, 7000, 8000, 9000]  # seeds >= 64 apart share no people (arm i: seed + i)
  algo: [sac, ppo]
  passivity_filter: [false, true]
fixed:
  human_distribution: train
  eval_freq: 5000        # the learning curve: evaluate every 5000 steps (all arms together) ...
  eval_episodes: 10      # ... on 10 people of the evaluation stream (seed + 10000), as rehab train
  eval_people: 20        # the final model: the first 20 in-distribution held-out people
