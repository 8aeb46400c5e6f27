# Latin-1 bytes, not UTF-8: the name holds 0xE6 0xF8
name: bæd-plø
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
