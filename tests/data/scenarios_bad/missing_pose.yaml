# expect-field: blocks[0].pose
# expect-value: None
# expect-problem: missing required key
version: 1
blocks:
  - {class: X1-Y2-Z2}
