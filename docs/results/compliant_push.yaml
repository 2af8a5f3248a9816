# TaskConfig for the shelf tasks: Place pushes in at 300 N/m along the approach (world x),
# with its goal moved along the path at the approach speed (the first compliant trial,
# docs/results/v1/). The default push (version 2) sets the goal at once instead.
params:
  push_stiffness: 300.0
  push_goal: path
