# The authors' slip monitor: a held object turned more than detector.slip_angle (10 deg) in
# the hand is a failure ("slip") without a collision, so a can or bottle that turns over the
# shelf floor's front edge is stopped there (Table II). The shelf tasks' default from their
# version 3; this file turns it on for pick-place and the stack.
detector:
  slip_alone: true
