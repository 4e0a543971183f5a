# The dynamic-map study, continuous world (docs/dynamic.md): one denied region, r_c = 0.5,
# static or drifting along x at 0.01 cells per step (the default dynamics.velocity; it
# crosses the arena once in 6400 steps, about once per run of up to 9000 steps), wrapping.
# DC and DMMD x RB, CA-G and CA-Co, each with a GP that remembers (baseline) and with each
# way of forgetting: gp.max_age = 1000 steps and gp.time_scale = 400 steps (docs/dynamic.md
# says why). Figure 2's seeds: replicate i starts from figure 2's maps and placement, so the
# static baseline cells are figure 2's DC and DMMD runs. 3 x 2 x 2 x 3 = 36 cells, 720 runs.
#   swarmsim sweep scenarios/dynamic/study-continuous.yaml --out results/dynamic-continuous
description: "Dynamic maps, continuous: static vs drifting, with and without forgetting"
scenario: ../continuous.yaml
replicates: 20
seed: 2
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
axes:
  dynamics.kind: [static, drift]
  decision.strategy: [dc, dmmd]
  planner.movement: [rb, cag, caco]
variants:
  gp.max_age: [1000]
  gp.time_scale: [400]
baseline: true
