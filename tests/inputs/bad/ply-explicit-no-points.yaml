# Method explicit without points.
name: bad-explicit
dimensions:
  size_x: 0.300
  size_y: 0.150
  corner: [0.0, 0.0]
material:
  EI: 9.0e-5
  mg: 12.26
grippers:
  nx: 3
  ny: 2
  pitch_x: 0.150
targets:
  method: explicit
