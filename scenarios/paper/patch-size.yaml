# How small is "many, small"? The distributed layout's patch size as an axis of figure 2:
# comms.patch_size 2, 4 (the default), 8, 12 and 16 x DC, DMMD, MFDM x RB, CA-G, CA-Co,
# r_c = 0.5, r_f = 0.65, figure 2's seeds, 20 replicates (45 cells, 900 runs).
#   swarmsim sweep scenarios/paper/patch-size.yaml --out results/patch-size
#   swarmsim plot results/patch-size --against comms.patch_size --out results/patch-size.png
description: "Patch size of the distributed layout: r_c = 0.5, r_f = 0.65"
scenario: ../distributed.yaml
replicates: 20
seed: 2   # figure 2's seeds
set:
  comms.layout: distributed
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
axes:
  comms.patch_size: [2, 4, 8, 12, 16]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
