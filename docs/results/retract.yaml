# The authors' retract test: the grip site at least 0.2 m from the box's centre
# (ShelfEnv._check_success); the shelf tasks' default is 0.15 m. A diagnosis of RLR's
# "+pitch, then open" recoveries, not a protocol setting.
params:
  goal_retracted: 0.2
