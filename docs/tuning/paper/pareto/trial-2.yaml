description: 'paper: Pareto trial 2 (speedup_min 1, correct_fraction_mean 1)'
scenario: ../../../../scenarios/continuous.yaml
replicates: 6
seed: 22
set: {comms.denied_ratio: 0.5, features.fill_ratio: 0.65, robot.max_speed: 0.3294306830444604,
  comms.patch_size: 6, comms.patch_shape: disc, comms.edge_quality: 0.3468145586833508,
  comms.falloff: 2.2484285207384667, gp.length_scale: 9.200432373947777, gp.nu: 1.5,
  planner.samples: 8, planner.replan_after: 89, planner.include_centre: false, dmmd.tie: one,
  radio.loss_model: both, swarm.initial_phase: zero}
axes:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
