# Paper figure 2: time to consensus of DC, DMMD and MFDM under
# RB, CA-G and CA-Co movement, r_c = 0.5, r_f = 0.65, continuous (blue) and
# distributed (red) communication-denied layouts; 20 replicates per cell.
#   swarmsim sweep scenarios/paper/fig2.yaml --out results/fig2
#   swarmsim plot results/fig2 --out results/fig2.png
# The paper's printed reading instead of the described one (the defaults):
#   swarmsim sweep scenarios/paper/fig2.yaml --out results/fig2-printed \
#     --set radio.empty_observation=skip --set planner.explore_reward=certainty --set mfdm.vote=belief
description: "Figure 2: r_c = 0.5, r_f = 0.65"
scenario: ../continuous.yaml
replicates: 20
seed: 2
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
axes:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
