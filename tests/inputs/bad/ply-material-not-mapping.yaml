# material is a list.
name: bad-ex
dimensions:
  size_x: 0.25
  size_y: 0.25
material: [9.0e-5, 12.26]
grippers:
  nx: 2
  ny: 2
  pitch_x: 0.15
targets:
  method: kinematic
  at: [0.225, 0.127]
