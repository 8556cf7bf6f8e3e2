# Faults injected into assignment 2's task (5 random upright blocks of 5 distinct classes): each kind strikes
# a block's first attempt with probability 0.25. `megapick bench faults` counts what the loop recovers from.
version: 1
name: faults
description: Assignment 2 with injected faults (slips, pushes, weak grasps, lost frames, missed detections, noisy frames, neighbours knocked over).
seed: 0
random:
  count: 5
  distinct: true
  classes: all
  orientation: upright
  min_spacing: 0.04
faults:
  - {kind: slip, probability: 0.25}
  - {kind: nudge, probability: 0.25, distance: [0.01, 0.02]}
  - {kind: weak_grasp, probability: 0.25, gap: 0.004}
  - {kind: drop_frame, probability: 0.25}
  - {kind: miss_detection, probability: 0.25}
  - {kind: noisy_frame, probability: 0.25, distance: [0.003, 0.006]}
  - {kind: knock_over, probability: 0.25}
