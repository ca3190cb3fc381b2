# sopta's agent without the simulator's privileges (issue 16, item 4; docs/places.md): hill
# climbing that measures its gradients as a robot would (sampled: execute each primitive and
# its inverse; learned: predicted from the sensation), and an exploration walk without the
# random restarts that teleport the robot (restart_every: null: one plain walk from the start).
# `options` (inherited) is configs/sopta.yaml's agent: lookahead hill climbing (peek) and
# restarts. Tuning seeds: 100 and up. `sopta run configs/ablations/no_privileges.yaml`
extends: ../sopta.yaml
name: no_privileges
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
  options_walk:
    agent.explorer.restart_every: null
  sampled:
    agent.actions.laws:
      - &tf {type: trajectory_following}
      - &sampled {type: hill_climbing, mode: sampled, forbid_inverse: true}
  sampled_walk:
    agent.explorer.restart_every: null
    agent.actions.laws: [*tf, *sampled]
  learned:
    agent.actions.laws:
      - *tf
      - &learned {type: learned_hill_climbing, forbid_inverse: true}
  learned_walk:
    agent.explorer.restart_every: null
    agent.actions.laws: [*tf, *learned]
