# expect-field: random.classes[1]
# expect-value: 'X1-Y2-Z3'
# expect-problem: unknown block class
version: 1
random:
  count: 2
  classes: [X1-Y2-Z2, X1-Y2-Z3]
