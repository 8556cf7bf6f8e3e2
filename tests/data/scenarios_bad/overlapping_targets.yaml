# expect-field: targets.X1-Y4-Z2
# expect-value: 'x': 0.85
# expect-problem: overlaps the target of X2-Y2-Z2-FILLET
version: 1
targets:
  X1-Y4-Z2: {x: 0.85, y: 0.60}
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
