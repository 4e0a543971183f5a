# The paper's open parameters (docs/tuning.md): is there any setting of what Kelly et al. leave
# unstated under which communication awareness is >= 3x faster than RB for every strategy and
# layout, and which of those parameters matter? Everything the paper states stays fixed
# (64 x 64, 36 robots, CR 5, E 60, D up to 120, l = 10, n = 9, store 100, r_c 0.5, r_f 0.65,
# 9000 steps, the described reading).
#   swarmsim tune scenarios/tune/paper.yaml --out results/tune-paper          # hours; resumable
#   swarmsim tune --validate results/tune-paper --replicates 20               # held-out seeds
#   swarmsim plot results/tune-paper
description: "The paper's open parameters: worst CA speed-up over RB, and reliability"
scenario: ../continuous.yaml
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
cells:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
search:
  robot.max_speed: {low: 0.2, high: 1.2, log: true}
  comms.patch_size: {low: 2, high: 14}
  comms.patch_shape: {choices: [square, disc]}
  comms.edge_quality: {low: 0.0, high: 0.8}
  comms.falloff: {low: 1.0, high: 20.0, log: true}
  gp.length_scale: {low: 1.0, high: 16.0, log: true}
  gp.nu: {choices: [0.5, 1.5, 2.5]}
  planner.samples: {low: 1, high: 8}
  planner.replan_after: {low: 10, high: 120, log: true}
  planner.include_centre: {choices: [false, true]}
  dmmd.tie: {choices: [keep, one]}
  radio.loss_model: {choices: [sender, both]}
  swarm.initial_phase: {choices: [random, zero]}
objectives:
  # the worst speed-up of CA-G and CA-Co over RB across the six strategy-layout pairs
  - {maximize: speedup, baseline: {planner.movement: rb}, aggregate: min}
  # reliability: the communication-aware cells' mean correct fraction
  - {maximize: correct_fraction, aggregate: mean, cells: {planner.movement: [cag, caco]}}
replicates: 6
trials: 100
seed: 22
race: {block: 2, margin: 0.25, warmup: 10}
