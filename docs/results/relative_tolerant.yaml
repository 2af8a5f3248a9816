# A trial for Table II: the relative shelf observation (relative_obs.yaml) with a 3 mm dead
# band on the finger opening less the held half-width: "held or not", not the object's exact
# width, which a box-trained policy otherwise reads as a new state on a can (docs/results
# "Table II"). 3 mm: a held box, can or bottle reads within 2 mm of its model's half-width
# (a bottle wider than the 68 mm stroke reads under it), a dropped one centimetres under.
params:
  observe_relative: true
  opening_tolerance: 0.003
