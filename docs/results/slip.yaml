# The authors' slip monitor (their shelf runs leave it off): a held object turned more than
# detector.slip_angle (10 deg) in the hand is a failure ("slip") without a collision, so a
# can or bottle that turns over the shelf floor's front edge is stopped there (Table II).
detector:
  slip_alone: true
