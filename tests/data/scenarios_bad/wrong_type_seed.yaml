# expect-field: seed
# expect-value: 'zero'
# expect-problem: expected an integer
version: 1
seed: zero
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
