# A wall in running bond (designs/wall.yaml: seven bricks, three layers) built from upright blocks.
version: 1
name: wall
description: Build the running-bond wall of designs/wall.yaml from 7 upright blocks.
seed: 0
construction: designs/wall.yaml
random:
  orientation: upright
  min_spacing: 0.04
