# expect-field: colour_scheme
# expect-value: colour_scheme
# expect-problem: unknown key
version: 1
colour_scheme: dark
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
