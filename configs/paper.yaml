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
                                 # never leaves the top corridor (an early probe: a 50,000-step
                                 # walk from the start never went below y = 4 m)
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
    # Exploration decides the options condition. With the probe's fixed epsilon 0.05 and
    # alpha 0.1 the options agent practically never reached the goal (0 of 1800 training
    # episodes; `sopta run configs/paper.yaml runs=6 episodes=300 agent.learner.alpha=0.1
    # agent.learner.epsilon=0.05 agent.learner.epsilon_decay=1.0 agent.learner.epsilon_min=0`):
    # every tried option has a positive return (Eq. 1), so the greedy policy settles into
    # self-loop options at the T junction (truncation reward ~400) and the right turn (3-4
    # tf-right options in a row) is never explored. An annealed epsilon (1.0 -> 0.02, x0.97
    # per episode, a GLIE schedule, Sutton & Barto 5.4) explores the option graph first, and
    # alpha 0.3 backs up the rare goal episodes faster. It is still not robust across seeds:
    # see docs/reproduction.md.
    alpha: 0.3
    gamma: 1.0
    lam: 0.9
    epsilon: 1.0
    epsilon_decay: 0.97
    epsilon_min: 0.02
    traces: replacing
conditions:
  primitive:
    agent.actions: {type: primitive}
  options: {}
