# expect-field: (yaml)
# expect-value: line 7
# expect-problem: not valid YAML
version: 1
blocks: [
  {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}
