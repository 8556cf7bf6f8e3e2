# expect-field: random.count
# expect-value: 500
# expect-problem: cannot fit in the region
version: 1
random:
  count: 500
