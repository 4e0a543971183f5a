# Ablation of the modelling choices SPEC.md fixes (docs/model.md): DMMD at r_c = 0.5,
# r_f = 0.65, both layouts, RB / CA-G / CA-Co, under the default ("baseline") and
# under each alternative of one choice at a time; 20 replicates per cell
# (8 variants x 2 layouts x 3 movements = 48 cells, 960 runs).
#   swarmsim sweep scenarios/paper/ablation.yaml --out results/ablation
#   swarmsim plot results/ablation --out results/ablation.png   # one panel per variant
description: "Ablation: DMMD, r_c = 0.5, r_f = 0.65, one modelling choice at a time"
scenario: ../continuous.yaml
replicates: 20
seed: 6
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
  decision.strategy: dmmd
axes:
  comms.layout: [continuous, distributed]
  planner.movement: [rb, cag, caco]
baseline: true
variants:
  planner.explore_reward: [uncertainty]   # default certainty
  planner.include_centre: [true]          # default false
  swarm.initial_phase: [zero]             # default random
  dmmd.tie: [one]                         # default keep
  radio.loss_model: [both]                # default sender
  robot.max_speed: [0.25, 1.0]            # default 0.5
