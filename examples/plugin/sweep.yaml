description: the weighted voter's exponent (0 = the plain voter model) against the denied ratio
scenario: scenario.yaml
replicates: 10
seed: 1
axes:
  weighted_voter.exponent: [0.0, 1.0, 4.0]
  comms.denied_ratio: [0.2, 0.5]
