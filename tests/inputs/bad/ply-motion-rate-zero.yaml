# A controller rate of 0 Hz.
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
motion:
  rate_hz: 0
