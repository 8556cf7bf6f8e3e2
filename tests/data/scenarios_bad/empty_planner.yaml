# expect-field: planner
# expect-value: ''
# expect-problem: non-empty identifier
version: 1
planner: ""
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
