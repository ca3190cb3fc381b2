# The feature learner ablation as a grid: GNG at 20, 40 and 80 units and a 6 x 7 SOM (42
# units), each in the paper's `primitive` and `options` conditions (inherited from paper.yaml
# and crossed with the grid). max_nodes is no field of the SOM and rows/cols none of the GNG: a
# key applies only to the points whose feature learner has it, so the grid is four points per
# condition, `primitive-gng_max_nodes-20`, ..., `options-som_rows-6_cols-7`, not twelve.
# `sopta compare runs/feature-grid` shows the grid as a table (docs/configs.md, "Grids").
extends: ../paper.yaml
name: feature-grid
sweep:
  agent.feature_learner.type: [gng, som]
  agent.feature_learner.max_nodes: [20, 40, 80]
  agent.feature_learner.rows: [6]
  agent.feature_learner.cols: [7]
