# A trial: the paper's shelf observation, no robot state (Sec. IV: the noisy target position
# and the number of actions taken; ours keeps the shelf's floor centre and height). A
# box-trained policy reads a held can's wider finger opening as "not holding", and its TCP
# 5 cm further in at the floor's edge as another state (docs/results "Table II").
params:
  observe_pose: false
  observe_opening: false
