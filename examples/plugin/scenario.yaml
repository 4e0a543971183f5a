# A small world for the example plug-in's strategy and planner. Load the plug-in in any of
# the three ways of README.md, e.g.: swarmsim run scenario.yaml --plugin swarmsim_example
arena: {size: 32}
swarm: {count: 16}
comms: {layout: continuous, denied_ratio: 0.3}
decision: {strategy: weighted_voter, explore_steps: 40, disseminate_steps: 80}
planner: {movement: homing}
weighted_voter: {exponent: 2.0}
homing: {memory: 150}
run: {max_steps: 3000}
