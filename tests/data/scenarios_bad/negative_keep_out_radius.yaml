# expect-field: random.keep_out.base.radius
# expect-value: -0.1
# expect-problem: must be >= 0.0
version: 1
random:
  count: 3
  keep_out:
    base: {center: [0.5, 0.35], radius: -0.1}
