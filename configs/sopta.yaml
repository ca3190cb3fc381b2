# sopta's recommended agent for the paper's task: the paper's method (configs/paper.yaml) with
# the changes the measurements chose (docs/reproduction.md, "Reliable options"). The same two
# conditions, `primitive` and `options`, 20 runs x 500 episodes. `sopta run configs/sopta.yaml`.
#
# Every value below was chosen on the tuning seed 100 and is reported on seeds 1 and 0, which
# were not used while tuning. Nothing in it knows the map: no coordinates, no features made for
# the T-maze; the same file runs on every map (agent.world.map=maps/office.yaml, ...).
#
# It uses only what a robot has (docs/places.md, "No privileges"): its laser, its own
# motion commands and its odometry, on a motor with error. Hill climbing predicts its gradients from the sensation (learned on the
# exploration walk) instead of peeking at the simulator's lookahead, and the exploration is one
# plain walk from the start instead of restarts that teleport the robot to random poses.
extends: paper.yaml
name: sopta
description: >-
  Primitive actions vs TF-then-HC options that go from one distinctive state to another, over a
  40-unit Growing Neural Gas, learned with discounted SARSA(lambda) in the 10 m x 6 m T-maze.
agent:
  world:
    # a motor with error, as a wheeled robot's (issue 23): each primitive's real motion is its
    # command with Gaussian error of 3% of the distance and 5% of the turn, the magnitudes of
    # Stage 3's default odometry error (docs/world.md, "Motor noise and odometry"); the robot's
    # odometry integrates the commands and drifts
    motion_noise: {translation: 0.03, rotation: 0.05}
  explorer:
    restart_every: null     # no teleports: one walk of 50,000 steps from the start pose
  actions:
    type: options
    laws:
      - {type: trajectory_following}
      # hill climbing may not take the inverse of the option's primitive, so that it cannot
      # undo what trajectory following did and climb back to the state the option left
      # (learned: the gradients are predicted from the sensation, no peek)
      - {type: learned_hill_climbing, forbid_inverse: true}
    # initiation sets learned within the episode: an option that ended in the distinctive
    # state it started from is not offered there again until the robot reaches another state,
    # and no option is taken more than 3 times from one state in an episode (a memoryless
    # policy in a deterministic world repeats a cycle for ever once it enters it)
    block_self_loops: true
    max_repeats: 3
  learner:
    type: sarsa_lambda
    gamma: 0.999            # a discount per primitive step: time costs something
    alpha_decay: 0.995      # alpha 0.3 -> 0.05 over the first ~360 episodes: the values settle
    alpha_min: 0.05
