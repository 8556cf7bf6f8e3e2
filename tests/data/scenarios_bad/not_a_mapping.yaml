# expect-field: (top level)
# expect-value: ['X1-Y2-Z2', 'X2-Y2-Z2']
# expect-problem: must be a YAML mapping
- X1-Y2-Z2
- X2-Y2-Z2
