# expect-field: perception
# expect-value: 'yolo'
# expect-problem: must be one of: oracle, detector
version: 1
perception: yolo
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
