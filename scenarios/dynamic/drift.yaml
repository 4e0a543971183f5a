# One continuous denied region (r_c = 0.5) drifting along x at 0.01 cells per step and
# wrapping at the walls: it crosses the 64-unit arena once in 6400 steps. The study's
# drifting world (docs/dynamic.md); docs/model.md, "Dynamic maps", defines every key.
#   swarmsim run scenarios/dynamic/drift.yaml --trace out/drift.csv   # + out/drift.maps.npz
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
  kind: drift
  velocity: [0.01, 0.0]
  edges: wrap
