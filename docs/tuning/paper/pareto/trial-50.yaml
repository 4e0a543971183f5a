description: 'paper: Pareto trial 50 (speedup_min 1.14, correct_fraction_mean 1)'
scenario: ../../../../scenarios/continuous.yaml
replicates: 6
seed: 22
set: {comms.denied_ratio: 0.5, features.fill_ratio: 0.65, robot.max_speed: 0.2110914990628628,
  comms.patch_size: 6, comms.patch_shape: square, comms.edge_quality: 0.0015207253007483601,
  comms.falloff: 6.774561168220401, gp.length_scale: 10.894153961415887, gp.nu: 2.5,
  planner.samples: 8, planner.replan_after: 12, planner.include_centre: false, dmmd.tie: one,
  radio.loss_model: both, swarm.initial_phase: zero}
axes:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
