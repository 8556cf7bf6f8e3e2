# expect-field: blocks
# expect-value: []
# expect-problem: no blocks
version: 1
name: empty
