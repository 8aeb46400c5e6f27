# An absurdly large gripper grid.
name: bad-ex
dimensions:
  size_x: 200.0
  size_y: 0.25
material:
  EI: 9.0e-5
  mg: 12.26
grippers:
  nx: 1000
  ny: 2
  pitch_x: 0.15
targets:
  method: kinematic
  at: [0.225, 0.127]
