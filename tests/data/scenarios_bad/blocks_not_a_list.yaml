# expect-field: blocks
# expect-value: 'class'
# expect-problem: expected a list
version: 1
blocks:
  class: X1-Y2-Z2
  pose: {x: 0.3, y: 0.5}
