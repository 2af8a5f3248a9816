# Extra torsional friction on the movable objects (diagnosis of Table II in simulation):
# Bullet combines it with the pads, 0.01 x 0.8 + 0.03 x 1.2 = 0.044 m against 0.008 m.
sim:
  object_spinning_friction: 0.03
