# A 2D strip (ny = 1): valid on its own, wrong for a 3D mold.
name: bad-strip
dimensions:
  size_x: 0.160
  size_y: 0.0
  corner: [0.0, 0.0]
material:
  EI: 1.0e-5
  mg: 12.0
grippers:
  nx: 3
  ny: 1
  pitch_x: 0.080
  max_tilt_deg: 55
targets:
  method: kinematic
  origin: [0.0, 0.0]
  at: [0.005, 0.0]
