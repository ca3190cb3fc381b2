# Exploration that finds far goals (issue 24, docs/exploration.md): sopta's agent
# (configs/sopta.yaml's options condition) with its epsilon-greedy SARSA(lambda) against three
# exploring learners over the same states and options. Nothing here knows a map: the same file
# runs on every one (`agent.world.map=maps/umaze.yaml`, serpentine, office, spiral, tmaze).
# Every value below was chosen on the tuning seed 100 (docs/exploration.md, "Tuning");
# reported on seeds 1 and 0. `sopta run configs/ablations/exploration.yaml`
extends: ../sopta.yaml
name: exploration
runs: 6
conditions:
  primitive: null
  # `options`, inherited: configs/sopta.yaml's options condition, epsilon-greedy SARSA(lambda)
  # MBIE-EB: beta / sqrt(n(s, o)) on the reward SARSA(lambda) learns from, the same SARSA
  count_bonus:
    agent.learner:
      type: count_bonus
      beta: 20.0
      inner:
        type: sarsa_lambda
        alpha: 0.3
        gamma: 0.999
        lam: 0.9
        epsilon: 1.0
        epsilon_decay: 0.97
        epsilon_min: 0.02
        traces: replacing
        alpha_decay: 0.995
        alpha_min: 0.05
  # prioritized sweeping over the learner's own option model, with the bonus and R-max's
  # optimism on the values it explores by; the task's values carry neither
  option_sweep:
    agent.learner:
      type: option_sweep
      gamma: 0.999
      epsilon: 1.0
      epsilon_decay: 0.97
      epsilon_min: 0.02
      beta: 20.0
      untried_value: 500.0
  # Go-Explore style: plan over the counts to the least-tried state, explore from there; task
  # values by the same sweeps
  frontier:
    agent.learner:
      type: frontier
      gamma: 0.999
      explore: 1.0
      explore_decay: 0.99
      epsilon: 0.02
