# expect-field: (yaml)
# expect-value: line 6
# expect-problem: duplicate key 'seed'
version: 1
seed: 1
seed: 2
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
