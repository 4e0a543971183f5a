# No denied cells (r_c = 0): q_c = 1 everywhere, the setting of Ebert et al. (paper fig. 4a).
comms:
  layout: uniform
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
