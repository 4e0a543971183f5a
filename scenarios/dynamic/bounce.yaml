# A small continuous denied region (r_c = 0.15) moving diagonally and bouncing off the
# walls as a rigid body (edges: reflect), updated every 5 steps.
comms:
  layout: continuous
  denied_ratio: 0.15
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
dynamics:
  kind: drift
  velocity: [0.02, 0.013]
  edges: reflect
  update_every: 5
