# Paper figure 3: the swarm's estimates of the dominant feature's
# ratio under DC with RB, CA-G and CA-Co movement, r_c = 0.5, r_f = 0.65, both
# layouts, against the ground truth; 20 replicates per cell.
#   swarmsim sweep scenarios/paper/fig3.yaml --out results/fig3
#   swarmsim plot results/fig3 --out results/fig3.png   # also writes fig3-estimates.png
# The paper's printed reading instead of the described one (the defaults):
#   swarmsim sweep scenarios/paper/fig3.yaml --out results/fig3-printed \
#     --set radio.empty_observation=skip --set planner.explore_reward=certainty --set mfdm.vote=belief
description: "Figure 3: DC estimates, r_c = 0.5, r_f = 0.65"
scenario: ../continuous.yaml
replicates: 20
seed: 2   # as fig2: these cells are exactly fig2's DC rows
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
  decision.strategy: dc
axes:
  comms.layout: [continuous, distributed]
  planner.movement: [rb, cag, caco]
