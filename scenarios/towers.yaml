# Towers: seven upright blocks of three plain classes with repeats; the blocks of a class are
# stacked at its target, studs on studs (up to four per tower). The three classes' default targets
# stand 0.14 m or more apart, so the gripper's body (11 cm across the fingers) clears the other towers.
version: 1
name: towers
description: Seven upright blocks of three plain classes with repeats, stacked into one tower per class.
seed: 0
random:
  count: 7
  classes: [X1-Y2-Z2, X1-Y4-Z2, X2-Y2-Z2]
  distinct: false
  orientation: upright
  min_spacing: 0.04
