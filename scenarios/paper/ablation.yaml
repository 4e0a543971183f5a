# Ablation of the modelling choices docs/model.md makes, around the defaults (the paper's
# described reading): DMMD and MFDM at r_c = 0.5, r_f = 0.65, both layouts, RB / CA-G /
# CA-Co, under the defaults ("baseline") and under each alternative of one choice at a time;
# 10 replicates per cell (10 variants x 2 layouts x 2 strategies x 3 movements = 120 cells,
# 1200 runs). RB does not use the GP map, so its cells under the radio.empty_observation and
# planner.explore_reward variants repeat the baseline's runs exactly (a built-in check), and
# mfdm.vote changes only the MFDM cells.
#   swarmsim sweep scenarios/paper/ablation.yaml --out results/ablation
#   swarmsim plot results/ablation --out results/ablation.png   # one panel per variant
description: "Ablation: DMMD and MFDM, r_c = 0.5, r_f = 0.65, one modelling choice at a time"
scenario: ../continuous.yaml
replicates: 10
seed: 6
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
axes:
  comms.layout: [continuous, distributed]
  decision.strategy: [dmmd, mfdm]
  planner.movement: [rb, cag, caco]
baseline: true
variants:
  radio.empty_observation: [skip]         # default zero
  planner.explore_reward: [certainty]     # default uncertainty
  mfdm.vote: [belief]                     # default estimate
  dmmd.tie: [one]                         # default keep
  planner.include_centre: [true]          # default false
  swarm.initial_phase: [zero]             # default random
  radio.loss_model: [both]                # default sender
  robot.max_speed: [0.25, 1.0]            # default 0.5
