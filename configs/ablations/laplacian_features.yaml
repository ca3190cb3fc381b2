# Features whose maxima are places (issue 16, item 3; docs/features.md): the 40-unit GNG of
# configs/sopta.yaml learned on a graph-drawing (Laplacian) encoding of the scan instead of on
# the scan itself. The encoding is learned from the exploration walk so that distance in it
# follows how many primitive steps apart two scans were seen. `options` is sopta.yaml's agent
# as it was before it dropped its privileges (below) over the raw scan, `options_laplacian` the
# same agent over the encoding; everything else (GNG values, options, learner) is sopta.yaml's.
#   sopta run configs/ablations/laplacian_features.yaml seed=1
#   sopta inspect runs/laplacian-features --json     # place quality and task numbers
# The encoder's values are overridable from the command line (agent.feature_learner.dims=32).
extends: ../sopta.yaml
name: laplacian-features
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
  feature_learner:
    type: laplacian
    encoder_samples: 50000    # the whole walk (50,000 steps and its 100 start samples)
    dims: 16
    basis: 256
    bandwidth: 1.0
    window: 1
    quantizer: {type: gng, eps_b: 0.05, eps_n: 0.0006, insertion_interval: 200,
                max_edge_age: 100, max_nodes: 40}
conditions:
  options:                    # sopta.yaml's agent as it is: the GNG on the raw scan
    agent.feature_learner: {type: gng, eps_b: 0.05, eps_n: 0.0006, insertion_interval: 200,
                            max_edge_age: 100, max_nodes: 40}
  options_laplacian: {}
