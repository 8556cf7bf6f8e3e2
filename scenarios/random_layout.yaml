# A random layout: 6 blocks of any classes (repeats allowed), each lying in a random stable
# resting pose of its class (upright, on a side, upside down where stable) at a random yaw.
version: 1
name: random_layout
description: Six random blocks of any class, in random stable resting poses.
seed: 0
random:
  count: 6
  classes: all
  distinct: false
  orientation: any
  min_spacing: 0.04
