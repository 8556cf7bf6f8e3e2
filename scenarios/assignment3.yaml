# Assignment 3 of the course: several blocks of distinct classes in random stable resting poses
# (on a side, upside down, upright), each turned upright and moved to its class target. A block
# that one carry cannot turn upright is put down on a free spot in an intermediate pose and taken
# again (a regrasp). Measured over 20 seeds with `megapick compare scenarios/assignment3.yaml`.
version: 1
name: assignment3
description: Five random blocks of five distinct classes in random stable resting poses, turned upright at their class targets.
seed: 0
random:
  count: 5
  classes: all
  distinct: true
  orientation: any
  min_spacing: 0.05
