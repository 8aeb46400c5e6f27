# A 1 km x 1 km ply: its 5 mm fishnet would not fit in memory.
name: bad-ex
dimensions:
  size_x: 1000.0
  size_y: 1000.0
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
