# Distributed denied patches that appear and vanish: the denied ratio follows a triangle
# wave from r_c = 0.3 up to 0.6, down to 0.1 and back, one cycle in 4000 steps.
comms:
  layout: distributed
  denied_ratio: 0.3
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
dynamics:
  kind: grow
  ratio_min: 0.1
  ratio_max: 0.6
  period: 4000
  update_every: 10
