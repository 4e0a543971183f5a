description: 'paper: best trial 92 (speedup_min 1.22, correct_fraction_mean 0.958)'
scenario: ../../../scenarios/continuous.yaml
replicates: 6
seed: 22
set: {comms.denied_ratio: 0.5, features.fill_ratio: 0.65, robot.max_speed: 0.6265491079998892,
  comms.patch_size: 11, comms.patch_shape: disc, comms.edge_quality: 0.3468145586833508,
  comms.falloff: 1.2539330602474308, gp.length_scale: 9.200432373947777, gp.nu: 1.5,
  planner.samples: 7, planner.replan_after: 89, planner.include_centre: false, dmmd.tie: keep,
  radio.loss_model: sender, swarm.initial_phase: random}
axes:
  comms.layout: [continuous, distributed]
  decision.strategy: [dc, dmmd, mfdm]
  planner.movement: [rb, cag, caco]
