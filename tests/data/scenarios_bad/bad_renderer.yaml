# expect-field: camera.renderer
# expect-value: 'opengl'
# expect-problem: must be one of: auto, egl, tiny
version: 1
camera:
  renderer: opengl
blocks:
  - {class: X1-Y2-Z2, pose: {x: 0.3, y: 0.5}}
