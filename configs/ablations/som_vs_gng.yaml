# Kohonen SOM (6 x 7 = 42 units) instead of the 40-unit GNG, in both conditions. The
# paper's `primitive` and `options` conditions (GNG) are inherited from paper.yaml.
extends: ../paper.yaml
name: som-vs-gng
conditions:
  primitive_som:
    agent.actions: {type: primitive}
    agent.feature_learner: {type: som, rows: 6, cols: 7}
  options_som:
    agent.feature_learner: {type: som, rows: 6, cols: 7}
