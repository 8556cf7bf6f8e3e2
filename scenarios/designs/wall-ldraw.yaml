# The wall of wall.yaml, read from an LDraw model (wall.ldr): LDraw parts 3010 and 3004 are the classes
# X1-Y4-Z2 and X1-Y2-Z2 (docs/designs.md).
version: 1
name: wall-ldraw
description: The running-bond wall of wall.yaml, from the LDraw model wall.ldr.
origin: {x: 0.64, y: 0.60, yaw: 0}
ldraw: wall.ldr
