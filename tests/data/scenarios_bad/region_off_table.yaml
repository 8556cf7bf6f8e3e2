# expect-field: random.region.x
# expect-value: [-0.1, 0.5]
# expect-problem: must lie within [0.0, 1.0]
version: 1
random:
  count: 2
  region: {x: [-0.1, 0.5], y: [0.3, 0.7]}
