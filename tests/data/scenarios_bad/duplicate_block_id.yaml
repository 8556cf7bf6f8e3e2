# expect-field: blocks[1].id
# expect-value: 'a'
# expect-problem: duplicate block id
version: 1
blocks:
  - {class: X1-Y2-Z2, id: a, pose: {x: 0.3, y: 0.5}}
  - {class: X2-Y2-Z2, id: a, pose: {x: 0.3, y: 0.7}}
