# expect-field: version
# expect-value: 2
# expect-problem: unsupported scenario version
version: 2
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
