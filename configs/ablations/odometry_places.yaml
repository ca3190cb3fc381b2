# Places from views and odometry (issue 23, item 2; docs/places.md, "Places from views and
# odometry"): configs/sopta.yaml's agent (learned hill climbing, one plain walk, motion noise on)
# with the learner's state being the raw winner (`options`: sopta.yaml as it is) or a place of
# the `odometry` place model: a view together with the basin of the robot's re-anchored odometry
# where options that ended in that view ended. Fitted on the place exploration, and refitted
# every agent.places_refit_every episodes on the task's own executions. High-level actions only:
# every row is a variant of sopta.yaml's `options` condition, over the same features per run.
# Tuning seed: 100. `sopta run configs/ablations/odometry_places.yaml seed=100 runs=4`
extends: ../sopta.yaml
name: odometry-places
conditions:
  primitive: null
  options: {}
  odometry:
    agent.places: {type: odometry}
  odometry_refit:
    agent.places: {type: odometry}
    agent.places_refit_every: 50
