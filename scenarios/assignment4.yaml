# Assignment 4: build a known construction. The castle of designs/castle.yaml (14 bricks: ring walls in
# two staggered layers, four corner towers) is built from upright blocks spawned on the table, with two
# spare blocks of its classes.
version: 1
name: assignment4
description: Build the castle of designs/castle.yaml from 14 upright blocks and 2 spares.
seed: 0
construction: designs/castle.yaml
random:
  count: 2                # spares, drawn from the design's classes
  orientation: upright
  min_spacing: 0.03
