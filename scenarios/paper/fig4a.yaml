# Paper figure 4a: time to consensus without communication-denied
# areas (r_c = 0, q_c = 1 everywhere, the task of Ebert et al.), r_f = 0.65;
# DC, DMMD, MFDM x RB, CA-G, CA-Co; 20 replicates per cell.
#   swarmsim sweep scenarios/paper/fig4a.yaml --out results/fig4a
# The paper's printed reading instead of the described one (the defaults):
#   swarmsim sweep scenarios/paper/fig4a.yaml --out results/fig4a-printed \
#     --set radio.empty_observation=skip --set planner.explore_reward=certainty --set mfdm.vote=belief
description: "Figure 4a: r_c = 0 (uniform), r_f = 0.65"
scenario: ../uniform.yaml
replicates: 20
seed: 4
set:
  comms.layout: uniform
  features.fill_ratio: 0.65
axes:
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
