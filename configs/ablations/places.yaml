# The topological level on sopta's agent (issue 16, docs/places.md): the learner's state is the
# raw winner (a view, the paper's state) or a place of a place model fitted on random-option
# episodes before the task. Tuning seeds: 100 and up. `sopta run configs/ablations/places.yaml`
extends: ../sopta.yaml
name: places
# configs/sopta.yaml's agent as it was when these rows were measured: hill climbing by the
# simulator's lookahead (peek) and an exploration with restarts (teleports); configs/sopta.yaml
# itself now uses neither (docs/places.md, "No privileges")
agent:
  # measured before configs/sopta.yaml's learner saw odometry places (issue 23): the winner
  places: null
  places_refit_every: null
  # and before its motor erred (issue 23): the paper's exact motor, no odometry drift
  world: {motion_noise: {translation: 0.0, rotation: 0.0}}
  explorer: {restart_every: 500}
  actions:
    laws:
      - {type: trajectory_following}
      - {type: hill_climbing, forbid_inverse: true}
conditions:
  primitive: null
  options: null             # the same agent as `views`, under the name the paper uses
  views:
    agent.places: null
  history:
    agent.places: {type: history}
  scan_60:
    agent.places: {type: scan_clusters, places: 60}
  scan_120:
    agent.places: {type: scan_clusters, places: 120}
  scan_240:
    agent.places: {type: scan_clusters, places: 240}
