# A fishnet step of 0.5 m (must be at most 0.05 m).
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
  step: 0.5
