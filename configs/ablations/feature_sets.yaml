# The paper's claim about feature sets: "for all feature sets, the primitive actions gave about
# the same performance, but the amount of performance increase for the high-level actions
# varied, although, in all cases the agent using high-level actions performed at least as well
# as the one using primitive actions". Five feature sets per feature learner, each shared by
# four task runs (feature_sets: 5 of 20 runs), for GNGs of 20, 40 and 80 units and a 6 x 7
# Kohonen SOM, both conditions, over the paper's agent (configs/paper.yaml). summary.json and
# `sopta compare` give every feature set's row. `sopta run configs/ablations/feature_sets.yaml`
extends: ../paper.yaml
name: feature-sets
feature_sets: 5
conditions:
  primitive: {agent.actions: {type: primitive}}          # GNG, 40 units (the paper's)
  options: {}
  primitive_gng20: {agent.actions: {type: primitive}, agent.feature_learner.max_nodes: 20}
  options_gng20: {agent.feature_learner.max_nodes: 20}
  primitive_gng80: {agent.actions: {type: primitive}, agent.feature_learner.max_nodes: 80}
  options_gng80: {agent.feature_learner.max_nodes: 80}
  primitive_som:
    agent.actions: {type: primitive}
    agent.feature_learner: {type: som, rows: 6, cols: 7}
  options_som:
    agent.feature_learner: {type: som, rows: 6, cols: 7}
