# Hill climbing under laser noise (issue 11): the agent with its hill-climbing law measured
# three ways -- lookahead (the simulator's free peek, counted), sampled (execute each primitive
# and its inverse, as a robot would: the steps count) and learned (gradients predicted from the
# sensation by a ridge model fitted on the exploration walk: no peek) -- at laser noise_std
# 0, 0.02 and 0.05 m. See docs/learning.md, "Hill-climbing modes".
#
# Over sopta's agent (configs/sopta.yaml), whose hill climbing never takes the inverse of the
# option's primitive (forbid_inverse): every mode below keeps that, so that the three differ
# only in how the gradients are measured. configs/ablations/noise_paper.yaml is the same over
# the paper's agent.
extends: ../sopta.yaml
name: noise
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
  # `options` (inherited): lookahead hill climbing at noise 0. `primitive` (inherited) is
  # the primitive-action baseline at noise 0 (skip it with --conditions).
  sampled:
    agent.actions.laws:
      - &tf {type: trajectory_following}
      - {type: hill_climbing, mode: sampled, forbid_inverse: true}
  learned:
    agent.actions.laws:
      - *tf
      - &learned {type: learned_hill_climbing, forbid_inverse: true}
  lookahead_n02:
    agent.world.laser.noise_std: 0.02
  sampled_n02:
    agent.world.laser.noise_std: 0.02
    agent.actions.laws: [*tf, {type: hill_climbing, mode: sampled, forbid_inverse: true}]
  learned_n02:
    agent.world.laser.noise_std: 0.02
    agent.actions.laws: [*tf, *learned]
  lookahead_n05:
    agent.world.laser.noise_std: 0.05
  sampled_n05:
    agent.world.laser.noise_std: 0.05
    agent.actions.laws: [*tf, {type: hill_climbing, mode: sampled, forbid_inverse: true}]
  learned_n05:
    agent.world.laser.noise_std: 0.05
    agent.actions.laws: [*tf, *learned]
