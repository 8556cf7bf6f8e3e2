# expect-field: random.keep_out.base
# expect-value: 'maybe'
# expect-problem: expected true, false or a mapping
version: 1
random:
  count: 3
  keep_out: {base: maybe}
