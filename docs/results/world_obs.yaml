# The shelf's observation of version 3, in the world frame (the cluttered shelf's default):
# the TCP's position, the finger opening and the target's observed position as read, not
# less the nominal model's place TCP, held half-width and place target, and no dead band.
# Version 4 of the shelf defaults to observe_relative: true, opening_tolerance: 0.003.
params:
  observe_relative: false
  opening_tolerance: 0.0
