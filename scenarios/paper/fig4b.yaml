# Paper figure 4b: the harder task, r_f = 0.53, r_c = 0.5, both
# layouts; DC, DMMD, MFDM x RB, CA-G, CA-Co; 20 replicates per cell.
#   swarmsim sweep scenarios/paper/fig4b.yaml --out results/fig4b
# The paper's printed reading instead of the described one (the defaults):
#   swarmsim sweep scenarios/paper/fig4b.yaml --out results/fig4b-printed \
#     --set radio.empty_observation=skip --set planner.explore_reward=certainty --set mfdm.vote=belief
description: "Figure 4b: r_c = 0.5, r_f = 0.53"
scenario: ../continuous.yaml
replicates: 20
seed: 5
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.53
axes:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
