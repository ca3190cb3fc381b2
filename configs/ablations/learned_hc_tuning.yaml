# Tuning of learned_hill_climbing (issue 11) on TUNING SEEDS: seed 100 (runs 0-5), never
# the reported seed 0. Chose the defaults of learned_hill_climbing; see docs/learning.md,
# "Hill-climbing modes". `sopta run configs/ablations/learned_hc_tuning.yaml --conditions ...`
# The agent is paper.yaml's (to be switched with configs/ablations/noise.yaml).
extends: ../paper.yaml
name: learned-hc-tuning
seed: 100
runs: 6
episodes: 300
conditions:
  # `options` (inherited): lookahead hill climbing; `primitive` (inherited): not needed here
  retry:
    agent.actions.laws: [&tf {type: trajectory_following}, {type: learned_hill_climbing, on_drop: retry}]
  undo:
    agent.actions.laws: [*tf, {type: learned_hill_climbing, on_drop: undo}]
  stop:
    agent.actions.laws: [*tf, {type: learned_hill_climbing, on_drop: stop}]
  activation:
    agent.actions.laws: [*tf, {type: learned_hill_climbing, model: {predicts: activation}}]
  ridge_1e-2:
    agent.actions.laws: [*tf, {type: learned_hill_climbing, model: {ridge: 0.01}}]
  sampled:
    agent.actions.laws: [*tf, {type: hill_climbing, mode: sampled}]
  retry_n05:
    agent.world.laser.noise_std: 0.05
    agent.actions.laws: [*tf, {type: learned_hill_climbing, on_drop: retry}]
  undo_n05:
    agent.world.laser.noise_std: 0.05
    agent.actions.laws: [*tf, {type: learned_hill_climbing, on_drop: undo}]
  lookahead_n05:
    agent.world.laser.noise_std: 0.05
