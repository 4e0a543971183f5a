# The paper's main setting: one large connected communication-denied region
# covering half of the 64x64 arena (r_c = 0.5), r_f = 0.65, 36 robots.
# Every key not given here takes its default; see docs/model.md.
comms:
  layout: continuous
  denied_ratio: 0.5
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
