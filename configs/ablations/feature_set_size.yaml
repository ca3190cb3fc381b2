# The paper's trade-off: a smaller or larger feature set than the 40-unit GNG of paper.yaml
# (whose `primitive` and `options` conditions are inherited). More units cover more of the
# sensory space but lengthen the task in high-level actions.
extends: ../paper.yaml
name: feature-set-size
conditions:
  primitive_20: {agent.actions: {type: primitive}, agent.feature_learner.max_nodes: 20}
  options_20: {agent.feature_learner.max_nodes: 20}
  primitive_80: {agent.actions: {type: primitive}, agent.feature_learner.max_nodes: 80}
  options_80: {agent.feature_learner.max_nodes: 80}
