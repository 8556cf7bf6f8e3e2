# expect-field: random.count
# expect-value: -2
# expect-problem: must be >= 0
version: 1
random:
  count: -2
