# A trial for Table II: the shelf observation as the nominal model sees it for the object it
# holds (the TCP less the plan's place TCP, the finger opening less the object's half-width,
# the observed target less the place target). The box's information is unchanged; a can's
# slip states then read like the box's (docs/results "Table II").
params:
  observe_relative: true
