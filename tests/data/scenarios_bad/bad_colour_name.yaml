# expect-field: blocks[0].color
# expect-value: 'chartreuse'
# expect-problem: unknown colour
version: 1
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}, color: chartreuse}
