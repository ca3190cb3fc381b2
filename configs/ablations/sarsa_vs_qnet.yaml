# A torch Q-network over the GNG activations instead of tabular SARSA(lambda), in both
# conditions. `primitive` and `options` (SARSA) are inherited from paper.yaml.
extends: ../paper.yaml
name: sarsa-vs-qnet
conditions:
  primitive_qnet:
    agent.actions: {type: primitive}
    agent.learner: {type: qnet}
  options_qnet:
    agent.learner: {type: qnet}
