# Control laws whose climbs end at places (issue 16, docs/places_control.md): sopta's agent
# (configs/sopta.yaml) with its hill climbing replaced by compound hill climbing (the
# place_climbing plugin), which goes on over short sequences of primitives where no single
# primitive raises the activation. Lookahead conditions use the simulator's peek (a privilege,
# counted in peeks); sampled ones move as a robot would. Tuning seeds: 100 and up.
#   sopta run configs/ablations/places_control.yaml seed=100 runs=4 --conditions ...
extends: ../sopta.yaml
name: places_control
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
  options: {}               # sopta's agent: hill_climbing, lookahead, forbid_inverse
  hc_sampled:               # the same climb, sampled: the baseline of the sampled candidates
    agent.actions.laws:
      - {type: trajectory_following}
      - {type: hill_climbing, forbid_inverse: true, mode: sampled}
  pairs:                    # every pair of primitives but (action, inverse), where none climbs
    agent.actions.laws:
      - {type: trajectory_following}
      - {type: compound_hill_climbing, forbid_inverse: true}
  jumps:                    # 10 cm and 18-degree jumps, 10 cm sidesteps, turn-and-go pairs
    agent.actions.laws:
      - {type: trajectory_following}
      - type: compound_hill_climbing
        forbid_inverse: true
        moves: [ahead*4, back*4, left*2, right*2, left*10-ahead*4-right*10,
                right*10-ahead*4-left*10, left-ahead, right-ahead, left-back, right-back]
  jumps_sampled:            # the same moves, sampled: no peek
    agent.actions.laws:
      - {type: trajectory_following}
      - type: compound_hill_climbing
        forbid_inverse: true
        mode: sampled
        moves: [ahead*4, back*4, left*2, right*2, left*10-ahead*4-right*10,
                right*10-ahead*4-left*10, left-ahead, right-ahead, left-back, right-back]
  multiscale:               # the jumps and three times longer ones: 30 cm, 45 degrees, 30 cm sidesteps
    agent.actions.laws:
      - {type: trajectory_following}
      - type: compound_hill_climbing
        forbid_inverse: true
        moves: [ahead*4, back*4, left*2, right*2, left*10-ahead*4-right*10,
                right*10-ahead*4-left*10, left-ahead, right-ahead, left-back, right-back,
                ahead*12, back*12, left*5, right*5, left*10-ahead*12-right*10,
                right*10-ahead*12-left*10]
