# CA-Co's own design (docs/tuning.md, second example): the window, its areas and the E/D
# periods, for the fastest correct consensus in the distributed layout. A cell without a
# correct replicate counts as run.max_steps, so speed cannot be bought with wrong answers;
# the constraint keeps every CA-Co cell at least as reliable as its RB cell, minus 0.2.
#   swarmsim tune scenarios/tune/caco.yaml --out results/tune-caco
#   swarmsim tune --validate results/tune-caco
description: "CA-Co's design in the distributed layout: fastest correct consensus"
scenario: ../distributed.yaml
set:
  comms.denied_ratio: 0.5
  features.fill_ratio: 0.65
cells:
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, caco]
search:
  planner.window: {low: 6.0, high: 20.0}
  planner.areas: {choices: [4, 9, 16, 25]}
  decision.explore_steps: {low: 20, high: 120}
  decision.disseminate_steps: {low: 40, high: 240}
objective:
  minimize: median_steps
  aggregate: mean
  cells: {planner.movement: [caco]}
constraints:
  - {metric: correct_fraction, at_least: baseline, margin: 0.2, baseline: {planner.movement: rb}}
replicates: 6
trials: 40
seed: 23
race: {block: 2, margin: 0.25, warmup: 8}
