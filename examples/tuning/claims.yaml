# The paper's claims as one number (examples/tuning/paper_claims.py): a study that
# maximises how many (layout, strategy, CA planner) cells are >= 3x faster than RB.
#   swarmsim tune examples/tuning/claims.yaml --out results/tune-claims
description: "How many of the paper's speed claims hold"
scenario: ../../scenarios/continuous.yaml
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
cells:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
search:
  robot.max_speed: {low: 0.2, high: 1.2, log: true}
  gp.length_scale: {low: 1.0, high: 16.0, log: true}
  comms.patch_size: {low: 2, high: 14}
objective: {maximize: "paper_claims:claims_held"}
replicates: 6
trials: 40
seed: 24
