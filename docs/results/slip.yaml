# The authors' slip monitor: a held object turned more than detector.slip_angle (10 deg) in
# the hand is a failure ("slip") without a collision, so a can or bottle that turns over the
# shelf floor's front edge is stopped there (Table II). The shelf's default from its
# version 3; this file turns it on for the cluttered shelf (still version 2) and pick-place.
detector:
  slip_alone: true
