# Hill climbing under laser noise (issue 11): the agent with its hill-climbing law measured
# three ways -- lookahead (the simulator's free peek, counted), sampled (execute each primitive
# and its inverse, as a robot would: the steps count) and learned (gradients predicted from the
# sensation by a ridge model fitted on the exploration walk: no peek) -- at laser noise_std
# 0, 0.02 and 0.05 m. See docs/learning.md, "Hill-climbing modes".
#
# Over the paper's agent (configs/paper.yaml); configs/ablations/noise.yaml is the same over
# sopta's agent (configs/sopta.yaml).
extends: ../paper.yaml
name: noise-paper
conditions:
  # `options` (inherited): lookahead hill climbing at noise 0. `primitive` (inherited) is
  # the primitive-action baseline at noise 0 (skip it with --conditions).
  sampled:
    agent.actions.laws:
      - &tf {type: trajectory_following}
      - {type: hill_climbing, mode: sampled}
  learned:
    agent.actions.laws:
      - *tf
      - &learned {type: learned_hill_climbing}
  lookahead_n02:
    agent.world.laser.noise_std: 0.02
  sampled_n02:
    agent.world.laser.noise_std: 0.02
    agent.actions.laws: [*tf, {type: hill_climbing, mode: sampled}]
  learned_n02:
    agent.world.laser.noise_std: 0.02
    agent.actions.laws: [*tf, *learned]
  lookahead_n05:
    agent.world.laser.noise_std: 0.05
  sampled_n05:
    agent.world.laser.noise_std: 0.05
    agent.actions.laws: [*tf, {type: hill_climbing, mode: sampled}]
  learned_n05:
    agent.world.laser.noise_std: 0.05
    agent.actions.laws: [*tf, *learned]
