# Places from views and odometry (issue 23, item 2; docs/places.md, "Places from views and
# odometry"): configs/sopta.yaml's agent (learned hill climbing, one plain walk, motion noise on)
# with the learner's state being the raw winner (`options`: configs/sopta.yaml before its
# learner saw places) or a place of the `odometry` place model: a view together with the basin
# of the robot's odometry where options that ended in that view ended. Fitted on the place
# exploration, and (`*_refit`) refitted every agent.places_refit_every episodes on the task's
# own executions. High-level actions only: every row is a variant of the `options` condition,
# over the same features per run. Tuning seed: 100; reported on seed 1. One row at a time gives
# the same numbers per run as all at once:
#   sopta run configs/ablations/odometry_places.yaml seed=100 runs=4 episodes=300 --conditions odometry_free_refit
extends: ../sopta.yaml
name: odometry-places
agent:
  places: null              # `options`: the winner, configs/sopta.yaml before issue 23
  places_refit_every: null
conditions:
  primitive: null
  options: {}
  # as first written: 4 basins of radius 1 m per view, re-anchoring at 0.75 m with gain 1
  odometry:
    agent.places: {type: odometry}
  odometry_refit:
    agent.places: {type: odometry}
    agent.places_refit_every: 50
  # 8 basins of 0.5 m, no re-anchoring (tools/odometry_places_diag.py on seed 100: at this
  # motor error the raw odometry drifts a median 0.08 m, less than a basin's own width, so
  # snapping it to a basin's centre adds error)
  odometry_free:
    agent.places: {type: odometry, max_basins: 8, radius: 0.5, anchor_gain: 0.0}
  # configs/sopta.yaml's agent now
  odometry_free_refit:
    agent.places: {type: odometry, max_basins: 8, radius: 0.5, anchor_gain: 0.0}
    agent.places_refit_every: 50
