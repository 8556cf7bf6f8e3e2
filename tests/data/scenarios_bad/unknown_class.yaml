# expect-field: blocks[1].class
# expect-value: 'X3-Y3-Z3'
# expect-problem: known classes: X1-Y1-Z2, X1-Y2-Z1
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
  - {class: X3-Y3-Z3, pose: {x: 0.5, y: 0.6}}
