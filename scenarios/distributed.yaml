# Many small 4x4 communication-denied patches covering half of the arena (r_c = 0.5).
comms:
  layout: distributed
  denied_ratio: 0.5
  patch_size: 4
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
