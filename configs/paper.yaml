# The paper's experiment (Provost, Kuipers & Miikkulainen): primitive actions vs high-level
# actions (TF-then-HC options) in the T-maze, the same learned feature set for both conditions
# within a run, 20 runs x 500 episodes each. `sopta run configs/paper.yaml`.
name: paper
description: >-
  Primitive actions vs trajectory-following + hill-climbing options over a 40-unit Growing
  Neural Gas, learned with tabular SARSA(lambda) in the 10 m x 6 m T-maze.
seed: 0
runs: 20
episodes: 500
runner: {type: local}            # every core; `--runner ray` for Ray
evaluation:
  final_window: 50               # final return = mean of each run's last 50 episodes
  greedy: true                   # one greedy episode per run, trajectory kept (Figure 5)
agent:
  world:
    type: laser_maze
    map: tmaze                   # configs/maps/tmaze.yaml: 10 m x 6 m, 2 m corridors
  explorer:
    type: random_walk
    steps: 50000
    max_hold: 40                 # each primitive held for 1..40 steps
    restart_every: 500           # restarts from random free poses: without them the walk
                                 # never leaves the top corridor (shared/notes probe, fact 1)
  feature_learner:
    type: gng                    # the paper's GNG; values from the reproduction probe
    eps_b: 0.05
    eps_n: 0.0006
    insertion_interval: 200
    max_edge_age: 100
    max_nodes: 40
  actions:
    type: options                # tf-<action>-then-hillclimb for each primitive
    laws:
      - {type: trajectory_following}
      - {type: hill_climbing}
  learner:
    type: sarsa_lambda
    alpha: 0.1
    gamma: 1.0
    lam: 0.9
    epsilon: 0.05
    traces: replacing
conditions:
  primitive:
    agent.actions: {type: primitive}
  options: {}
