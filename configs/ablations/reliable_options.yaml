# Reliable high-level actions (docs/reproduction.md, "Reliable options"): the candidates of the
# diagnosis, alone and combined, over the paper's agent (configs/paper.yaml). High-level
# actions only: every row is a variant of paper.yaml's `options` condition. Chosen on the
# tuning seed 100 (`seed=100`); configs/sopta.yaml is the combination the numbers chose, and
# it is reported on seed 0. One row at a time:
#   sopta run configs/ablations/reliable_options.yaml seed=100 --conditions blocked --out runs/ro-blocked
extends: ../paper.yaml
name: reliable-options
conditions:
  primitive: null                      # not a variant of the options: left out
  options: {}                          # the paper's high-level actions and learner
  # initiation sets learned within the episode: an option that ended in the state it started
  # from is not offered there again until the robot reaches another state
  blocked: {agent.actions.block_self_loops: true}
  # a discount per primitive step below 1: time costs something, a loop is worth less
  discounted: {agent.learner.gamma: 0.999}
  blocked_discounted:
    agent.actions.block_self_loops: true
    agent.learner.gamma: 0.999
  # hill climbing never undoes what trajectory following did (no inverse primitive)
  forbid_inverse:
    agent.actions.block_self_loops: true
    agent.actions.laws: [{type: trajectory_following}, {type: hill_climbing, forbid_inverse: true}]
    agent.learner.gamma: 0.999
  # a cap on how often one option is taken from one state in an episode (ends cycles)
  max_repeats:
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 3
    agent.learner.gamma: 0.999
  # the step size decays per episode (the values settle once the task is learned)
  alpha_decay:
    agent.actions.block_self_loops: true
    agent.learner.gamma: 0.999
    agent.learner.alpha_decay: 0.995
    agent.learner.alpha_min: 0.05
  # all of them: configs/sopta.yaml's options condition
  combined:
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 3
    agent.actions.laws: [{type: trajectory_following}, {type: hill_climbing, forbid_inverse: true}]
    agent.learner.gamma: 0.999
    agent.learner.alpha_decay: 0.995
    agent.learner.alpha_min: 0.05
  # the combination less one change at a time
  combined_without_forbid_inverse:
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 3
    agent.learner.gamma: 0.999
    agent.learner.alpha_decay: 0.995
    agent.learner.alpha_min: 0.05
  combined_without_max_repeats:
    agent.actions.block_self_loops: true
    agent.actions.laws: [{type: trajectory_following}, {type: hill_climbing, forbid_inverse: true}]
    agent.learner.gamma: 0.999
    agent.learner.alpha_decay: 0.995
    agent.learner.alpha_min: 0.05
  combined_without_alpha_decay:
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 3
    agent.actions.laws: [{type: trajectory_following}, {type: hill_climbing, forbid_inverse: true}]
    agent.learner.gamma: 0.999
  combined_without_blocking:
    agent.actions.max_repeats: 3
    agent.actions.laws: [{type: trajectory_following}, {type: hill_climbing, forbid_inverse: true}]
    agent.learner.gamma: 0.999
    agent.learner.alpha_decay: 0.995
    agent.learner.alpha_min: 0.05
  combined_gamma_1:
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 3
    agent.actions.laws: [{type: trajectory_following}, {type: hill_climbing, forbid_inverse: true}]
    agent.learner.alpha_decay: 0.995
    agent.learner.alpha_min: 0.05
  # the paper's trade-off: fewer units, fewer (and longer) high-level actions
  combined_gng20: &combined_small
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 3
    agent.actions.laws: [{type: trajectory_following}, {type: hill_climbing, forbid_inverse: true}]
    agent.learner.gamma: 0.999
    agent.learner.alpha_decay: 0.995
    agent.learner.alpha_min: 0.05
    agent.feature_learner.max_nodes: 20
  combined_gng30:
    <<: *combined_small
    agent.feature_learner.max_nodes: 30
  # single changes over blocked_discounted that did not help
  blocked_discounted_max_repeats_2:
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 2
    agent.learner.gamma: 0.999
  blocked_discounted_max_repeats_4:
    agent.actions.block_self_loops: true
    agent.actions.max_repeats: 4
    agent.learner.gamma: 0.999
  blocked_discounted_lambda_097:
    agent.actions.block_self_loops: true
    agent.learner.gamma: 0.999
    agent.learner.lam: 0.97
  blocked_discounted_lambda_1:
    agent.actions.block_self_loops: true
    agent.learner.gamma: 0.999
    agent.learner.lam: 1.0
  blocked_gamma_0995:
    agent.actions.block_self_loops: true
    agent.learner.gamma: 0.995
  blocked_discounted_gng20:
    agent.actions.block_self_loops: true
    agent.learner.gamma: 0.999
    agent.feature_learner.max_nodes: 20
