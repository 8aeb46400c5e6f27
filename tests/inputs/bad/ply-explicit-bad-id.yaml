# An explicit target with a malformed id.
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
  points:
    g1_1: [0.100000, 0.100000, 0.0]
    gripper2: [0.250000, 0.100000, 0.0]
    g3_1: [0.400000, 0.100000, 0.0]
    g1_2: [0.151303, 0.240954, 0.0]
    g2_2: [0.301303, 0.240954, 0.0]
    g3_2: [0.451303, 0.240954, 0.0]
