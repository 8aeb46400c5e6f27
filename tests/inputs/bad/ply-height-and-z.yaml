# Both a start height and an absolute z.
name: bad-ex
dimensions:
  size_x: 0.25
  size_y: 0.25
material:
  EI: 9.0e-5
  mg: 12.26
grippers:
  nx: 2
  ny: 2
  pitch_x: 0.15
targets:
  method: kinematic
  at: [0.225, 0.127]
start:
  height: 0.05
  z: 0.3
