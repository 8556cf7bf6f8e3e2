# expect-field: random.count
# expect-value: 10
# expect-problem: could not place 10 blocks
version: 1
random:
  count: 10
  classes: [X2-Y2-Z2]
  region: {x: [0.04, 0.40], y: [0.50, 0.76]}
  min_spacing: 0.03
