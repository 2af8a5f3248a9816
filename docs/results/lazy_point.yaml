# Lazy RC with the paper's threshold rule (a trial): the threshold is the lowest whose
# precision on the calibration split reaches 0.95 as a point estimate, not as its Wilson
# lower bound one standard error down (the default); the confirmation split gates it as
# before. Otherwise the protocol's settings (protocol.yaml).
eval_every: 25000
lazy:
  threshold_z: 0.0
