# TaskConfig for the shelf tasks: Place pushes in at 300 N/m along the approach (world x),
# stiff across and up, and its later phases start from where the hand stopped. The authors'
# OSC pushes with kp = 150 s^-2 times the arm's task-space inertia: 300 N/m is that for a
# 2 kg (Panda-like) inertia; our arm's own along x is about 9 kg (1350 N/m, near the robot's
# 1500). Opt-in: without it the tasks are as before (env ids -v1).
params:
  push_stiffness: 300.0
