# Distributed denied patches (r_c = 0.5) redrawn from scratch every 1000 steps: the
# study's redrawn world (docs/dynamic.md).
comms:
  layout: distributed
  denied_ratio: 0.5
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
dynamics:
  kind: redraw
  every: 1000
