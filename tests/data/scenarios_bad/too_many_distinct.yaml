# expect-field: random.count
# expect-value: 4
# expect-problem: distinct classes need at least 4 classes
version: 1
random:
  count: 4
  distinct: true
  classes: [X1-Y2-Z2, X2-Y2-Z2, X1-Y1-Z2]
