# expect-field: random.orientation
# expect-value: 'sideways'
# expect-problem: must be one of: upright, any
version: 1
random:
  count: 3
  orientation: sideways
