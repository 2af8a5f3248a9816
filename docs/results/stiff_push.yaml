# TaskConfig for the shelf tasks: version 1's Place, a push at the robot's own 1500 N/m along
# an interpolated path (the protocol's v1 shelf rows, docs/results/v1/). The dynamics are
# version 1's, but datasets and runs record the installed task version (2).
params:
  push_stiffness: null
