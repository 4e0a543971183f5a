# The dynamic-map study, distributed world (docs/dynamic.md): denied patches, r_c = 0.5,
# static or redrawn from scratch every 1000 steps (the default dynamics.every).
# DC and DMMD x RB, CA-G and CA-Co, each with a GP that remembers (baseline) and with each
# way of forgetting: gp.max_age = 1000 steps and gp.time_scale = 400 steps (docs/dynamic.md
# says why). Figure 2's seeds. 3 x 2 x 2 x 3 = 36 cells, 720 runs.
#   swarmsim sweep scenarios/dynamic/study-distributed.yaml --out results/dynamic-distributed
description: "Dynamic maps, distributed: static vs redrawn every 1000 steps, with and without forgetting"
scenario: ../distributed.yaml
replicates: 20
seed: 2
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
axes:
  dynamics.kind: [static, redraw]
  decision.strategy: [dc, dmmd]
  planner.movement: [rb, cag, caco]
variants:
  gp.max_age: [1000]
  gp.time_scale: [400]
baseline: true
