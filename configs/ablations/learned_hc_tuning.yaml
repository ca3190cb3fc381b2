# Tuning of learned_hill_climbing (issue 11) on TUNING SEEDS 100 and 101 (runs 0-5 of each),
# never the reported seed 0. It chose the defaults of learned_hill_climbing (on_drop: stop,
# model.predicts: sensation); docs/learning.md, "Hill-climbing modes", has the table:
#   sopta run configs/ablations/learned_hc_tuning.yaml --conditions options,retry,undo,stop,value
#   sopta run configs/ablations/learned_hc_tuning.yaml seed=101 \
#       --conditions options,retry,stop,activation,value
# The agent is paper.yaml's (to be switched together with configs/ablations/noise.yaml).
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
    agent.actions.laws:
      - *tf
      - {type: learned_hill_climbing, on_drop: retry, model: {predicts: activation}}
  # hill climbing as reinforcement learning (predicts: value, fitted Q iteration)
  value:
    agent.actions.laws: [*tf, {type: learned_hill_climbing, model: {predicts: value}}]
