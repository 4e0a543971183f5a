# The two readings of the paper that it leaves open, crossed (a 2 x 2 factorial) on the
# communication-aware cells of figure 2: what a robot that heard nobody records
# (radio.empty_observation: zero, the default, or skip) and what the E state rewards
# (planner.explore_reward: uncertainty, the default, or certainty, the formula as printed);
# DC, DMMD and MFDM x CA-G and CA-Co, both layouts, r_c = 0.5, r_f = 0.65, figure 2's seeds,
# 10 replicates (48 cells, 480 runs). RB does not use the map: its runs are figure 2's.
#   swarmsim sweep scenarios/paper/readings.yaml --out results/readings
#   swarmsim plot results/readings --out results/readings.png
description: "Readings: radio.empty_observation x planner.explore_reward, figure 2's CA cells"
scenario: ../continuous.yaml
replicates: 10
seed: 2   # figure 2's seeds: replicate i starts from the same maps and placement as there
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
axes:
  radio.empty_observation: [zero, skip]
  planner.explore_reward: [uncertainty, certainty]
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [cag, caco]
