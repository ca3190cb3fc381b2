# Places from views and odometry without re-anchoring (issue 23; docs/places.md, "Places from
# views and odometry"): the `odometry` place model with 8 basins per view of radius 0.5 m and
# anchor_gain 0 (tools/odometry_places_diag.py on seed 100 run 0: at this motion noise the
# raw odometry drifts a median 0.08 m, less than a basin's own spread, so snapping it to a
# basin's centre adds error). Tuning seed: 100.
extends: ../sopta.yaml
name: odometry-places-free
conditions:
  primitive: null
  options: {}
  odometry_free:
    agent.places: {type: odometry, max_basins: 8, radius: 0.5, anchor_gain: 0.0}
  odometry_free_refit:
    agent.places: {type: odometry, max_basins: 8, radius: 0.5, anchor_gain: 0.0}
    agent.places_refit_every: 50
