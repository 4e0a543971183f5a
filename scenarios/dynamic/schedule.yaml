# Maps from files at given steps (paths relative to this file; images are greyscale q_c
# with the top row at the largest y, as for comms.map_file). The run starts on a
# generated continuous map; the denied band moves from the west to the east side.
comms:
  layout: continuous
  denied_ratio: 0.3
features:
  fill_ratio: 0.65
decision:
  strategy: dmmd
planner:
  movement: caco
dynamics:
  kind: schedule
  schedule:
    - [1500, maps/west.png]
    - [3000, maps/east.png]
