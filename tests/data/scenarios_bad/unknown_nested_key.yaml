# expect-field: random.spacing
# expect-value: spacing
# expect-problem: unknown key
version: 1
random:
  count: 3
  spacing: 0.02
