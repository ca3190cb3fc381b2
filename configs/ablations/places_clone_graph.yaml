# The topological level (issue 16; docs/places_clone_graph.md): sopta's agent (configs/sopta.yaml)
# with the learner's state being the raw winner (the paper's state), the built-in `history`
# place model, or the clone-structured cognitive graph `clone_graph` (George et al. 2021).
# High-level actions only: every row is a variant of sopta.yaml's `options` condition, over the
# same features per run. The clone graph's values were chosen on the tuning seed 100; the
# results are reported on seed 1. All rows at once (the features are learned once per run):
#   sopta run configs/ablations/places_clone_graph.yaml seed=1 runs=4 --out runs/places-s1
# or one row: --conditions clone_graph (the same numbers per run)
extends: ../sopta.yaml
name: places-clone-graph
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
  primitive: null                      # not a variant of the options: left out
  options: {}                          # the winner: configs/sopta.yaml as it is
  # a place per frequent (previous view, option, view), fitted on the same exploration
  history:
    agent.places: {type: history}
    agent.place_exploration_episodes: 200
  # 5 clones per view, EM only (Viterbi training lowered the held-out likelihood on seed 100)
  clone_graph:
    agent.places: {type: clone_graph, n_clones: 5, pseudocount: 0.01, viterbi_iterations: 0}
    agent.place_exploration_episodes: 200
  # 3 clones per view: fewer places for SARSA to learn values of
  clone_graph_3:
    agent.places: {type: clone_graph, n_clones: 3, pseudocount: 0.01, viterbi_iterations: 0}
    agent.place_exploration_episodes: 200
