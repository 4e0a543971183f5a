description: 'caco: best trial 27 (median_steps_mean 411)'
scenario: ../../../scenarios/distributed.yaml
replicates: 6
seed: 23
set: {comms.denied_ratio: 0.5, features.fill_ratio: 0.65, planner.window: 17.99384328271726,
  planner.areas: 25, decision.explore_steps: 34, decision.disseminate_steps: 64}
axes:
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, caco]
