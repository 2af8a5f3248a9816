# A trial for Table II: the relative shelf observation (relative_obs.yaml) with a 3 mm dead
# band on the finger opening less the held half-width: "held or not", not the object's exact
# width, which a box-trained policy otherwise reads as a new state on a can (docs/results
# "Table II"). 3 mm: the objects' widths sit up to 2 mm past the 68 mm stroke's half.
params:
  observe_relative: true
  opening_tolerance: 0.003
