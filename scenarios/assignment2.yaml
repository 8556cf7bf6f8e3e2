# Assignment 2 of the course: several upright blocks of different classes, each moved to its
# class target. The project's main target is this scenario over 20 seeds
# (`megapick compare scenarios/assignment2.yaml --seeds 20 ...`): every seed draws a new layout.
version: 1
name: assignment2
description: Five random upright blocks of five distinct classes, moved to their class targets.
seed: 0
random:
  count: 5
  classes: all
  distinct: true
  orientation: upright
  # region and keep-out rules (the disc below the robot base, the target area): the defaults
  min_spacing: 0.04
