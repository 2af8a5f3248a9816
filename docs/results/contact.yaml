# The shelf tasks' observation plus what the authors' shelf observation has and ours lacks:
# the box's turn in the hand since the grasp ("slip") and the external wrist force (their
# collision flag and contact direction come from the wrist's F/T signal). A trial of a
# change of the observation (a task-config key, so runs record it), not a protocol setting.
params:
  observe_contact: true
