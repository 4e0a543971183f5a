description: 'paper: best trial 19 (speedup_min 1.03, correct_fraction_mean 0.944)'
scenario: ../../../scenarios/continuous.yaml
replicates: 6
seed: 22
set: {comms.denied_ratio: 0.5, features.fill_ratio: 0.65, robot.max_speed: 0.320320737401903,
  comms.patch_size: 11, comms.patch_shape: square, comms.edge_quality: 0.562309570741667,
  comms.falloff: 1.2539330602474308, gp.length_scale: 3.0726606790919235, gp.nu: 1.5,
  planner.samples: 7, planner.replan_after: 22, planner.include_centre: false, dmmd.tie: keep,
  radio.loss_model: both, swarm.initial_phase: random}
axes:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
