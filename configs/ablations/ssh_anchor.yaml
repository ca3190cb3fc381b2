# The Spatial Semantic Hierarchy's hand-made distinctive states as the anchor of issue 23 (item 3,
# docs/places.md, "The SSH anchor"): the options are "follow the path leaving in direction d"
# (plugins/sopta_plugins/ssh_anchor: turn to face d, follow the corridor's midline until the local
# topology of free space changes, hill-climb on a distinctiveness measure to an isolated point),
# and the learner's state is the local topology there (which ways are open), told apart by the
# robot's odometry. Nothing reads the simulator's pose but the place-quality measure.
# Tuning seed: 100. `sopta run configs/ablations/ssh_anchor.yaml seed=1`
extends: ../sopta.yaml
name: ssh_anchor
agent:
  # the anchor's state does not use the feature learner's views; they are kept (a smaller map of
  # a shorter walk) only for the view log-likelihood of the place-quality measure
  explorer: {steps: 5000}
  feature_learner: {max_nodes: 20}
  actions:
    laws:
      - {type: ssh_path}
  places: {type: ssh_places}
  place_exploration_episodes: 5
conditions:
  primitive: null
  options: null
  anchor: {}
