# Assignment 1 of the course: one block, picked and put at its class target.
version: 1
name: assignment1
description: One X1-Y2-Z2 block upright at a fixed pose, moved to its class target.
seed: 0
blocks:
  - class: X1-Y2-Z2
    pose: {x: 0.30, y: 0.55, yaw: 0.5}
