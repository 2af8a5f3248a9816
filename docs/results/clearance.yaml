# The goal also needs every part of the robot at least 5 cm from the box (a successful
# nominal episode leaves about 9-10 cm): a diagnosis of recoveries that leave the hand at
# the box (RLR's "+pitch, then open"), not a protocol setting.
params:
  goal_clearance: 0.05
