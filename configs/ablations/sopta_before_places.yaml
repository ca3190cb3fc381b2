# configs/sopta.yaml's agent as it was before issue 23 (commit 48b7501): the winner as the
# learner's state (no place model), and a motor without error. Learned hill climbing, no
# peeks, no teleports: the agent whose numbers README.md, docs/envs.md and docs/places.md
# quote as "sopta's earlier agent". `sopta run configs/ablations/sopta_before_places.yaml`.
extends: ../sopta.yaml
name: sopta_before_places
agent:
  places: null
  places_refit_every: null
  world: {motion_noise: {translation: 0.0, rotation: 0.0}}
