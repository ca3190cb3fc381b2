# configs/sopta.yaml as it was before it dropped its privileges (commit 98838b8^), with both of
# its conditions: hill climbing by the simulator's lookahead (peek), an exploration with random
# restarts (teleports), the winner as the learner's state and an exact motor. The numbers that
# docs/causal_map.md and docs/reproduction.md quote as "sopta's previous agent" were measured
# with it. `sopta run configs/ablations/sopta_privileged.yaml`
extends: no_privileges.yaml
name: sopta_privileged
conditions:
  primitive:
    agent.actions: {type: primitive}
  options_walk: null
  sampled: null
  sampled_walk: null
  learned: null
  learned_walk: null
