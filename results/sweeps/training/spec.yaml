name: training
kind: training
grid:
  seed:
  - 0
  - 1000
  - 2000
  - 3000
  - 4000
  - 5000
  - 6000
  - 7000
  - 8000
  - 9000
  algo:
  - sac
  - ppo
  passivity_filter:
  - false
  - true
fixed:
  human_distribution: train
  eval_freq: 5000
  eval_episodes: 10
  eval_people: 20
