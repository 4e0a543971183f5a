# A continuous denied region that grows and shrinks at its frontier: the denied ratio
# follows a triangle wave from r_c = 0.5 up to 0.75, down to 0.25 and back, one cycle in
# 6000 steps, updated every 10 steps.
comms:
  layout: continuous
  denied_ratio: 0.5
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
dynamics:
  kind: grow
  ratio_min: 0.25
  ratio_max: 0.75
  period: 6000
  update_every: 10
